"""Non-parametric impedance: a two-sided impulse response function by least squares.

The torque is modelled as a weighted sum of lagged angles, ``torque[n] = sum_k h[k] q[n-k]``
for lags ``-L..L`` (two-sided, because torque leads angle through the damping and inertia
terms), solved by least squares on the lagged-angle (Toeplitz) matrix, after decimation as
Kearney's group does for intrinsic stiffness (1 kHz -> 100 Hz). No model structure is
assumed; the second-order parameters follow from the IRF's moments, since the IRF of
``K q + B q' + I q''`` is ``K delta + B delta' + I delta''``:

    K = sum_k h[k]            (static gain)
    B = -sum_k tau_k h[k]     (first moment, tau_k = k / rate)
    I = sum_k tau_k^2 h[k] / 2

K is well determined (it is the gain at 0 Hz); B and I depend on the high-frequency part of
the IRF and are noisier.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy import signal

from vdga._errors import ConfigError
from vdga.impedance._base import ImpedanceEstimator, prefilter, vaf_percent
from vdga.impedance._checks import check_signals

__all__ = ["IrfImpedance"]


class IrfImpedance(ImpedanceEstimator):
    """Two-sided impulse response function from angle to torque, by least squares.

    Parameters
    ----------
    target_rate_hz : float or None
        Decimate (FIR anti-alias, zero phase) to about this rate before estimating
        (default 100 Hz; None = keep the input rate).
    irf_length_s : float
        Half-length of the IRF: lags from -irf_length_s to +irf_length_s (default 0.04 s).
    lowpass_hz : float or None
        Optional zero-phase low-pass (before decimation) of angle and torque.
    rcond : float or None
        Relative singular-value cut-off of the least-squares solve (numpy.linalg.lstsq):
        regularises the poorly excited high-frequency directions.

    Attributes
    ----------
    irf_lags_s_ : ndarray (2L+1,)
        Lags tau_k, s (negative: torque before angle).
    irf_nm_per_rad_ : ndarray (2L+1,)
        Discrete IRF weights h[k], N m/rad (divide by the decimated rate for a continuous IRF
        in N m/(rad s)).
    stiffness_nm_per_rad_ : float
        Static gain sum(h), N m/rad.
    damping_nms_per_rad_ : float
        -sum(tau h), N m s/rad.
    inertia_kgm2_ : float
        sum(tau^2 h)/2, kg m^2.
    vaf_ : float
        Percent variance of the (decimated, zero-mean) torque accounted for.
    rate_hz_ : float
        Rate at which the IRF was estimated.
    """

    def __init__(
        self,
        *,
        target_rate_hz: float | None = 100.0,
        irf_length_s: float = 0.04,
        lowpass_hz: float | None = None,
        rcond: float | None = None,
    ) -> None:
        self.target_rate_hz = target_rate_hz
        self.irf_length_s = irf_length_s
        self.lowpass_hz = lowpass_hz
        self.rcond = rcond

    def estimate(self, angle_rad, torque_nm, *, rate_hz: float) -> IrfImpedance:
        """Estimate the IRF from one record.

        Parameters
        ----------
        angle_rad : array_like (N,)
            Ankle angle, rad.
        torque_nm : array_like (N,)
            Torque about the same axis, N m.
        rate_hz : float
            Sampling rate.

        Returns
        -------
        self
        """
        if not self.irf_length_s > 0:
            raise ConfigError(f"irf_length_s must be positive, got {self.irf_length_s}")
        q, tq, rate = check_signals(angle_rad, torque_nm, rate_hz, min_duration_s=0.5)
        q = q - q.mean()
        tq = tq - tq.mean()
        if self.lowpass_hz is not None:
            q = prefilter(q, rate, lowpass_hz=self.lowpass_hz)
            tq = prefilter(tq, rate, lowpass_hz=self.lowpass_hz)
        factor = 1
        if self.target_rate_hz is not None:
            if not self.target_rate_hz > 0:
                raise ConfigError(f"target_rate_hz must be positive, got {self.target_rate_hz}")
            factor = max(1, round(rate / self.target_rate_hz))
        if factor > 1:
            q = signal.decimate(q, factor, ftype="fir", zero_phase=True)
            tq = signal.decimate(tq, factor, ftype="fir", zero_phase=True)
        fs = rate / factor
        n_lag = max(1, round(self.irf_length_s * fs))
        width = 2 * n_lag + 1
        if q.size < 5 * width:
            raise ConfigError(
                f"record too short for a {self.irf_length_s} s IRF at {fs:g} Hz: "
                f"{q.size} samples, need {5 * width}"
            )
        # Row m of the window view is q[m .. m+2L]; it predicts torque[m+L], and column j
        # holds q[n - (L - j)], i.e. lag L - j: reverse to order lags -L..L.
        X = sliding_window_view(q, width)[:, ::-1]
        y = tq[n_lag : q.size - n_lag]
        # Drop the edges the FIR decimator's zero-phase filtering distorts.
        edge = min(n_lag, X.shape[0] // 10)
        X, y = X[edge : X.shape[0] - edge], y[edge : y.size - edge]
        h = np.linalg.lstsq(X, y, rcond=self.rcond)[0]
        lags = np.arange(-n_lag, n_lag + 1) / fs
        self.irf_lags_s_ = lags
        self.irf_nm_per_rad_ = h
        self.stiffness_nm_per_rad_ = float(h.sum())
        self.damping_nms_per_rad_ = float(-(lags * h).sum())
        self.inertia_kgm2_ = float((lags**2 * h).sum() / 2)
        self.vaf_ = vaf_percent(y, X @ h)
        self.rate_hz_ = fs
        return self

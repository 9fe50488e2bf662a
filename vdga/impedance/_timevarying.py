"""Time-varying impedance over an ensemble of repeated trials aligned to an event (ch. 5).

Trials (e.g. stance phases, aligned at heel strike and resampled to a common length) share a
large gait component; subtracting the ensemble mean leaves the reactive part due to each
trial's perturbation (dissertation 5.4). Within a short moving window the second-order model
``torque = K q + B q' + I q''`` is then solved by least squares over the samples of every
trial in that window, giving K(t), B(t), I(t) across the event-locked time.
"""

from __future__ import annotations

import numpy as np

from vdga._errors import ConfigError
from vdga.impedance._base import ImpedanceEstimator, derivatives, prefilter, vaf_percent
from vdga.impedance._checks import check_signals

__all__ = ["EnsembleTimeVaryingImpedance"]


class EnsembleTimeVaryingImpedance(ImpedanceEstimator):
    """Ensemble least squares of ``torque = K(t) q + B(t) q' + I(t) q''`` per time bin.

    Parameters
    ----------
    window_s : float
        Width of each time bin, s (default 0.05; ch. 5 used a 100 ms moving window).
    step_s : float or None
        Spacing of bin centres, s (None = window_s / 2).
    lowpass_hz : float or None
        Zero-phase low-pass of angle and torque along time (ch. 5: 20 Hz; default 40 Hz,
        since the simulated perturbations carry power to ~30 Hz).
    filter_order : int
        Butterworth order.
    remove_ensemble_mean : bool
        Subtract the across-trial mean at every time (removes the common gait curves).
    derivative : {"gradient", "savgol"}
        How q' and q'' are computed (default ``gradient``: on 50 ms bins at 500 Hz it gave
        the lower K(t) error, 2.3 vs 2.8 N m/rad RMSE, in the simulation).

    Attributes
    ----------
    time_s_ : ndarray (M,)
        Bin centres, s since the first sample.
    stiffness_nm_per_rad_ : ndarray (M,)
        K(t), N m/rad.
    damping_nms_per_rad_ : ndarray (M,)
        B(t), N m s/rad.
    inertia_kgm2_ : ndarray (M,)
        I(t), kg m^2.
    vaf_ : ndarray (M,)
        Percent variance of the torque deviations accounted for, per bin.
    """

    def __init__(
        self,
        *,
        window_s: float = 0.05,
        step_s: float | None = None,
        lowpass_hz: float | None = 40.0,
        filter_order: int = 4,
        remove_ensemble_mean: bool = True,
        derivative: str = "gradient",
    ) -> None:
        self.window_s = window_s
        self.step_s = step_s
        self.lowpass_hz = lowpass_hz
        self.filter_order = filter_order
        self.remove_ensemble_mean = remove_ensemble_mean
        self.derivative = derivative

    def estimate(self, angle_rad, torque_nm, *, rate_hz: float) -> EnsembleTimeVaryingImpedance:
        """Estimate K(t), B(t), I(t) from repeated, event-aligned trials.

        Parameters
        ----------
        angle_rad : array_like (R, T)
            Ankle angle of R trials of T samples, aligned at the event, rad.
        torque_nm : array_like (R, T)
            Torque about the same axis, N m.
        rate_hz : float
            Sampling rate.

        Returns
        -------
        self
        """
        if not self.window_s > 0:
            raise ConfigError(f"window_s must be positive, got {self.window_s}")
        step_s = self.window_s / 2 if self.step_s is None else self.step_s
        if not step_s > 0:
            raise ConfigError(f"step_s must be positive, got {self.step_s}")
        q, tq, rate = check_signals(
            angle_rad, torque_nm, rate_hz, min_duration_s=2 * self.window_s, ndim=2
        )
        qf = prefilter(q, rate, lowpass_hz=self.lowpass_hz, order=self.filter_order)
        tf = prefilter(tq, rate, lowpass_hz=self.lowpass_hz, order=self.filter_order)
        if self.remove_ensemble_mean:
            qf = qf - qf.mean(axis=0)
            tf = tf - tf.mean(axis=0)
        dq, ddq = derivatives(qf, rate, method=self.derivative)
        n = qf.shape[1]
        half = max(1, round(self.window_s * rate / 2))
        step = max(1, round(step_s * rate))
        centres = np.arange(half, n - half + 1, step)
        out = np.full((centres.size, 4), np.nan)
        for i, c in enumerate(centres):
            sl = slice(c - half, c + half)
            # Pool every trial's samples in the bin; a per-bin intercept absorbs what the
            # ensemble mean did not remove.
            X = np.column_stack(
                [qf[:, sl].ravel(), dq[:, sl].ravel(), ddq[:, sl].ravel(), np.ones(qf[:, sl].size)]
            )
            y = tf[:, sl].ravel()
            coef = np.linalg.lstsq(X, y, rcond=None)[0]
            out[i, :3] = coef[:3]
            out[i, 3] = vaf_percent(y, X @ coef)
        self.time_s_ = centres / rate
        self.stiffness_nm_per_rad_ = out[:, 0]
        self.damping_nms_per_rad_ = out[:, 1]
        self.inertia_kgm2_ = out[:, 2]
        self.vaf_ = out[:, 3]
        return self

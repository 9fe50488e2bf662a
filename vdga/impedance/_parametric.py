"""Parametric second-order (IBK) ankle impedance: torque = I q'' + B q' + K q + c.

Dissertation 3.4 / 4.4: the ankle is a stiffness K, damping B and inertia I (foot, and what
remains of the plate); angle and torque are pre-filtered, differentiated and the parameters
solved by linear least squares. Ch. 4's outlier rejection (drop samples whose residual exceeds
2.5 standard deviations, refit, until no new outliers) is available with ``outlier_sd``.
"""

from __future__ import annotations

import numpy as np

from vdga._errors import ConfigError
from vdga.impedance._base import ImpedanceEstimator, derivatives, prefilter, vaf_percent
from vdga.impedance._checks import check_signals

__all__ = ["SecondOrderImpedance"]


class SecondOrderImpedance(ImpedanceEstimator):
    """Least-squares fit of ``torque = I q'' + B q' + K q + c`` to one record.

    Parameters
    ----------
    lowpass_hz : float or None
        Zero-phase Butterworth low-pass applied to angle and torque before differentiating
        (default 40 Hz, as the reklab sanity fit; None = off).
    highpass_hz : float or None
        Optional high-pass side (band-pass), removes slow drift / sway (default None).
    filter_order : int
        Butterworth order (default 4).
    derivative : {"gradient", "savgol"}
        How q' and q'' are computed (see :func:`vdga.impedance.derivatives`); default
        ``savgol``, the dissertation's (3.4), whose acceleration is less biased than twice
        applied central differences (I error 0.06 % vs 0.7 % on simulated records).
    savgol_window, savgol_order : int
        Savitzky-Golay settings (dissertation: 11 samples, 5th order).
    trim_s : float
        Seconds dropped at each end from the regression (filter and derivative edge effects).
    outlier_sd : float or None
        Iterative residual outlier rejection threshold in residual standard deviations
        (dissertation ch. 4: 2.5); None = off.
    max_outlier_iter : int
        Cap on the rejection iterations.

    Attributes
    ----------
    stiffness_nm_per_rad_ : float
        K, N m/rad.
    damping_nms_per_rad_ : float
        B, N m s/rad.
    inertia_kgm2_ : float
        I, kg m^2 (= N m s^2/rad).
    offset_nm_ : float
        Constant torque c, N m (torque at zero angle).
    vaf_ : float
        Percent variance of the (filtered) torque accounted for, on the samples used.
    r2_ : float
        Coefficient of determination of the same fit (= vaf_/100 with an intercept).
    torque_pred_nm_ : ndarray (N,)
        Model torque from the filtered angle, every sample, N m.
    used_mask_ : ndarray (N,) bool
        Samples of the final regression (not trimmed, not outliers).
    n_outliers_ : int
        Samples rejected as outliers.
    """

    def __init__(
        self,
        *,
        lowpass_hz: float | None = 40.0,
        highpass_hz: float | None = None,
        filter_order: int = 4,
        derivative: str = "savgol",
        savgol_window: int = 11,
        savgol_order: int = 5,
        trim_s: float = 0.05,
        outlier_sd: float | None = None,
        max_outlier_iter: int = 20,
    ) -> None:
        self.lowpass_hz = lowpass_hz
        self.highpass_hz = highpass_hz
        self.filter_order = filter_order
        self.derivative = derivative
        self.savgol_window = savgol_window
        self.savgol_order = savgol_order
        self.trim_s = trim_s
        self.outlier_sd = outlier_sd
        self.max_outlier_iter = max_outlier_iter

    def estimate(self, angle_rad, torque_nm, *, rate_hz: float) -> SecondOrderImpedance:
        """Fit K, B, I to one record.

        Parameters
        ----------
        angle_rad : array_like (N,)
            Ankle angle about the perturbation axis, rad (any constant offset).
        torque_nm : array_like (N,)
            Torque about the same axis, N m.
        rate_hz : float
            Sampling rate.

        Returns
        -------
        self
        """
        if self.trim_s < 0:
            raise ConfigError(f"trim_s must be >= 0, got {self.trim_s}")
        q, tq, rate = check_signals(
            angle_rad, torque_nm, rate_hz, min_duration_s=max(0.2, 4 * self.trim_s)
        )
        # Remove the means first: the filter then works on the perturbation only, and the
        # offset is put back analytically below.
        q_mean, tq_mean = q.mean(), tq.mean()
        qf = prefilter(q - q_mean, rate, lowpass_hz=self.lowpass_hz,
                       highpass_hz=self.highpass_hz, order=self.filter_order)  # fmt: skip
        tf = prefilter(tq - tq_mean, rate, lowpass_hz=self.lowpass_hz,
                       highpass_hz=self.highpass_hz, order=self.filter_order)  # fmt: skip
        dq, ddq = derivatives(qf, rate, method=self.derivative,
                              savgol_window=self.savgol_window, savgol_order=self.savgol_order)  # fmt: skip
        X = np.column_stack([ddq, dq, qf, np.ones_like(qf)])
        n = qf.size
        trim = round(self.trim_s * rate)
        used = np.zeros(n, dtype=bool)
        used[trim : n - trim] = True
        n_out = 0
        coef = np.linalg.lstsq(X[used], tf[used], rcond=None)[0]
        if self.outlier_sd is not None:
            for _ in range(self.max_outlier_iter):
                res = tf - X @ coef
                sd = float(np.std(res[used]))
                new = used & (np.abs(res) > self.outlier_sd * sd)
                if not new.any():
                    break
                used &= ~new
                n_out += int(new.sum())
                coef = np.linalg.lstsq(X[used], tf[used], rcond=None)[0]
        inertia, damping, stiffness, c = (float(v) for v in coef)
        pred = X @ coef
        self.inertia_kgm2_ = inertia
        self.damping_nms_per_rad_ = damping
        self.stiffness_nm_per_rad_ = stiffness
        # Back to raw units: torque = K (q - q_mean) + c + tq_mean + ... = K q + offset.
        self.offset_nm_ = c + tq_mean - stiffness * q_mean
        self.vaf_ = vaf_percent(tf[used], pred[used])
        ss_res = float(np.sum((tf[used] - pred[used]) ** 2))
        ss_tot = float(np.sum((tf[used] - tf[used].mean()) ** 2))
        self.r2_ = 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan")
        self.torque_pred_nm_ = pred + tq_mean
        self.used_mask_ = used
        self.n_outliers_ = n_out
        return self

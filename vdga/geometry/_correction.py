"""The correction of a fused IMU orientation that every command applies (docs/ground.md).

:class:`OrientationCorrection` fits :class:`vdga.geometry.TiltBiasCorrector` (the fusion's
slowly varying tilt bias, centred or causal) and, offline (centred), the gyro-aided smoother
(:func:`vdga.geometry.smooth_if_consistent`, kept only when the gyro agrees). ``vdga ground``
uses the corrected orientation series before its pass (:meth:`OrientationCorrection.series`);
``vdga process`` rotates the world normals of its pass afterwards
(:meth:`OrientationCorrection.correct_normals`, the same rotation; its gravity prior keeps the
raw orientation).
"""

from __future__ import annotations

import numpy as np

from vdga._errors import InputError

__all__ = ["OrientationCorrection"]

#: Rows per block when the series is corrected or a batch of normals is rotated (bounded
#: transient memory on a long walk).
_BLOCK = 8192


def _interp_window(interpolate, t: np.ndarray, q: np.ndarray, query_ns: np.ndarray):
    """``interpolate(t, q, query_ns)`` on the samples from the one before the earliest query
    to the one after the latest (the same neighbours, so the same slerp)."""
    lo = max(int(np.searchsorted(t, query_ns.min(), side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t, query_ns.max(), side="left")) + 1, t.size)
    return interpolate(t[lo:hi], q[lo:hi], query_ns)


class OrientationCorrection:
    """Tilt-bias correction and gyro smoothing of one IMU orientation series.

    Parameters
    ----------
    mode : {"centred", "causal"}
        The tilt fit's window (:class:`vdga.geometry.TiltBiasCorrector`).
    smoothing : bool
        Also the gyro-aided smoother (offline: only with ``mode="centred"``).
    accel_bias_m_s2 : array-like, shape (3,), optional
        The accelerometer's known bias in S (m/s^2), held fixed by the tilt fit.

    Attributes
    ----------
    tilt_ : TiltBiasCorrector
        The fitted tilt (its ``tilt_rms_deg_``, ``accel_bias_m_s2_``, evidence).
    smoothed_quat_ : ndarray, shape (N, 4), or None
        The smoothed, tilt-corrected ``R_WS`` (None: no smoothing, or the gyro disagreed).
    smoothing_change_deg_ : float
        The smoother's median change (NaN when it did not run).
    smoothing_error_ : InputError or None
        Why the smoother could not run on this series.
    """

    def __init__(self, *, mode: str = "centred", smoothing: bool = True, accel_bias_m_s2=None):
        self.mode = mode
        self.smoothing = smoothing
        self.accel_bias_m_s2 = accel_bias_m_s2

    def fit(self, stamp_ns, quat_xyzw, accel_m_s2, gyro_rad_s) -> OrientationCorrection:
        """Fit the tilt on a series (stamps increasing; finite rows), then smooth.

        Raises
        ------
        InputError
            When the tilt cannot be fitted (too short a series, bad shapes).
        """
        from vdga.geometry._smooth import smooth_if_consistent
        from vdga.geometry._tilt import TiltBiasCorrector

        t, q = np.asarray(stamp_ns), np.asarray(quat_xyzw)
        self.stamp_ns_, self.quat_xyzw_ = t, q
        self.tilt_ = TiltBiasCorrector(
            causal=self.mode == "causal", accel_bias_m_s2=self.accel_bias_m_s2
        ).fit(t, q, accel_m_s2, gyro_rad_s)
        self.smoothed_quat_ = None
        self.smoothing_change_deg_ = float("nan")
        self.smoothing_error_ = None
        if self.mode == "centred" and self.smoothing:
            try:
                q_c = np.empty_like(q, dtype=np.float64)
                for i in range(0, q_c.shape[0], _BLOCK):  # row by row: in blocks
                    sl = slice(i, i + _BLOCK)
                    q_c[sl] = self.tilt_.correct(t[sl], q[sl])
                self.smoothed_quat_, self.smoothing_change_deg_ = smooth_if_consistent(
                    t, q_c, gyro_rad_s, accel_m_s2=accel_m_s2
                )
            except InputError as exc:
                self.smoothing_error_ = exc
        return self

    def series(self) -> tuple[np.ndarray, np.ndarray]:
        """The corrected series ``(stamp_ns (M,), quat_xyzw (M, 4))``: the smoothed one's
        finite rows when smoothed, else the tilt-corrected one (``vdga ground``)."""
        t = self.stamp_ns_
        if self.smoothed_quat_ is not None:
            good = np.all(np.isfinite(self.smoothed_quat_), axis=1)
            return t[good], self.smoothed_quat_[good]
        return t, self.tilt_.correct(t, self.quat_xyzw_)

    def correct_normals(self, stamp_ns: np.ndarray, normal_w: np.ndarray) -> np.ndarray:
        """World normals of frames at IMU-clock ``stamp_ns`` (Q,) measured with the raw
        orientation, brought to the corrected one (Q, 3): ``R_corr(t) R_raw(t)^-1 n_W`` with
        the smoothed orientation, else ``R_delta(t)^-1 n_W``."""
        from scipy.spatial.transform import Rotation

        from vdga.geometry._interp import interpolate_orientation

        st = np.asarray(stamp_ns)
        n = np.array(normal_w, dtype=np.float64)
        if self.smoothed_quat_ is None:
            theta = self.tilt_.tilt_at(st)
            R_delta = Rotation.from_rotvec(np.column_stack([theta, np.zeros(len(theta))]))
            return R_delta.inv().apply(n)
        t, q, q_s = self.stamp_ns_, self.quat_xyzw_, self.smoothed_quat_
        good = np.all(np.isfinite(q_s), axis=1)
        tg, qg = (t, q_s) if good.all() else (t[good], q_s[good])
        # Slerp on the IMU samples around each block of frames only (the same neighbours; a
        # whole-series slerp held ~120 bytes per IMU sample).
        for i in range(0, st.size, _BLOCK):
            sl = slice(i, i + _BLOCK)
            R_fix = (
                _interp_window(interpolate_orientation, tg, qg, st[sl])
                * (_interp_window(interpolate_orientation, t, q, st[sl])).inv()
            )
            n[sl] = R_fix.apply(n[sl])
        return n

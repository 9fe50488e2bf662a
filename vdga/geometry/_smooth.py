"""Gyro-aided smoothing of a fused IMU orientation (removes its white noise, keeps fast motion).

A fused orientation such as the BNO055's carries white noise of a few tenths of a degree per
sample, while its gyro measures the short-term *relative* rotation far more precisely
(0.01 rad/s noise, a few mrad/s bias). Every sample ``j`` near ``k`` therefore gives an
estimate of the orientation at ``k``::

    R_hat_j(k) = R_meas(j) dR(j -> k),   dR(j -> k) = prod exp(omega dt)  (body frame, S)

and their average removes the white noise without lagging the shank's swing (the motion is
carried by ``dR``, not by the average). The estimates are averaged as rotation vectors of the
residuals ``r_j = log(R_meas(k)^-1 R_hat_j(k))`` (residuals of a few tenths of a degree, so
the linearisation costs < 0.01 deg). A symmetric window cancels the gyro bias' drift to first
order (the drift is odd in ``j - k``); so does it the slow tilt bias' variation (kept: the
smoother removes only the white noise, :class:`vdga.geometry.TiltBiasCorrector` the tilt).

Cost: one vectorised pass over the ``N`` samples per window offset (``~window_s * rate``
offsets), no loop per sample.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.base import Estimator, check_is_fitted
from vdga.conventions import NS_PER_S

__all__ = ["GyroOrientationSmoother"]


class GyroOrientationSmoother(Estimator):
    """Remove the white noise of a fused orientation ``R_WS`` using the gyro's relative rotation.

    Parameters
    ----------
    window_s : float
        Full width of the centred averaging window, seconds (``+- window_s / 2`` around each
        sample). The noise falls as ``1 / sqrt(window_s * rate)``; the gyro's bias drift is
        cancelled by the window's symmetry, except near the series' ends and gaps, where the
        window is one-sided. 0.5 s measured best on the simulated walks (1.0 s: no better).
    max_gap_s : float
        Consecutive samples further apart than this, seconds, start a new segment; the
        smoother never averages (or integrates the gyro) across segments.
    min_samples : int
        A sample is smoothed only when at least this many samples (itself included) lie in
        its window within its segment; otherwise its measured orientation is kept.

    Attributes
    ----------
    quat_xyzw_ : ndarray, shape (N, 4)
        Smoothed ``R_WS`` (S into W, ENU), (x, y, z, w) with w >= 0, one row per input row
        in the input's order. Rows with a non-finite or zero quaternion are NaN; rows with a
        non-finite gyro keep their measured orientation (they break the gyro integration,
        like a gap). Repeated stamps get the first such row's result.
    smoothed_ : ndarray, shape (N,), bool
        Whether the row was smoothed (False: kept as measured, or NaN).
    correction_deg_ : ndarray, shape (N,)
        Angle between the measured and the smoothed orientation, degrees (NaN where the
        quaternion was invalid).
    correction_rms_deg_ : float
        RMS of ``correction_deg_`` over the smoothed rows, degrees (~ the orientation's
        white noise).
    n_segments_ : int
        Number of gap-free segments.
    n_samples_ : int
        Samples used (finite quaternion and gyro, unique stamps).
    """

    def __init__(
        self,
        *,
        window_s: float = 0.5,
        max_gap_s: float = 0.1,
        min_samples: int = 3,
    ) -> None:
        self.window_s = window_s
        self.max_gap_s = max_gap_s
        self.min_samples = min_samples

    def _check_settings(self) -> None:
        for name in ("window_s", "max_gap_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.number)) and np.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
        m = self.min_samples
        if not (isinstance(m, (int, np.integer)) and not isinstance(m, bool) and m >= 1):
            raise InputError(f"min_samples must be an integer >= 1, got {m!r}")

    def fit(self, stamp_ns, quat_xyzw, gyro_rad_s) -> GyroOrientationSmoother:
        """Smooth a whole IMU orientation series.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            IMU stamps, nanoseconds (any order).
        quat_xyzw : ndarray, shape (N, 4)
            Fused orientation ``R_WS`` (S into W), (x, y, z, w).
        gyro_rad_s : ndarray, shape (N, 3)
            Angular velocity in S, rad/s (the gyro of the same IMU, same stamps).

        Returns
        -------
        self
        """
        self._check_settings()
        t_in = np.asarray(stamp_ns)
        q_in = np.asarray(quat_xyzw, dtype=np.float64)
        w_in = np.asarray(gyro_rad_s, dtype=np.float64)
        if t_in.ndim != 1 or t_in.size == 0:
            raise InputError(f"need stamps of shape (N,) with N >= 1, got {t_in.shape}")
        if t_in.dtype.kind not in "iu":
            raise InputError(f"stamps must be integer nanoseconds, got dtype {t_in.dtype}")
        n = t_in.size
        if q_in.shape != (n, 4):
            raise InputError(f"need quaternions of shape ({n}, 4), got {q_in.shape}")
        if w_in.shape != (n, 3):
            raise InputError(f"need gyro rates of shape ({n}, 3), got {w_in.shape}")
        t_in = t_in.astype(np.int64)
        q_ok = np.all(np.isfinite(q_in), axis=1) & (
            np.linalg.norm(np.nan_to_num(q_in), axis=1) > 1e-9
        )
        if not q_ok.any():
            raise InputError("no finite, nonzero quaternion in the series")
        w_ok = np.all(np.isfinite(w_in), axis=1)

        # Sorted unique stamps among rows with a valid quaternion; rows without a valid gyro
        # stay in the series (their orientation is kept) but break the integration.
        order = np.argsort(t_in, kind="stable")
        order = order[q_ok[order]]
        ts = t_in[order]
        first = np.concatenate([[True], np.diff(ts) > 0])
        idx = order[first]
        t, q, w, gok = t_in[idx], q_in[idx], w_in[idx], w_ok[idx]
        m = t.size
        R = Rotation.from_quat(q)
        t_s = (t - t[0]) / NS_PER_S
        dt = np.diff(t_s)
        # Segment breaks: a gap, or a sample without a gyro reading on either side.
        brk = (dt > self.max_gap_s) | ~gok[:-1] | ~gok[1:]
        seg = np.concatenate([[0], np.cumsum(brk)])
        w_f = np.where(gok[:, None], w, 0.0)
        # Rotation over each interval from the trapezoidal rate (body frame S):
        # R(k+1) = R(k) exp(0.5 (w_k + w_{k+1}) dt_k).
        step = Rotation.from_rotvec(0.5 * (w_f[:-1] + w_f[1:]) * np.where(brk, 0.0, dt)[:, None])
        half = 0.5 * self.window_s
        fs = 1.0 / float(np.median(dt)) if m > 1 else 1.0
        n_off = int(np.ceil(half * fs)) + 1 if m > 1 else 0
        n_off = min(n_off, m - 1)

        acc = np.zeros((m, 3))
        cnt = np.ones(m)  # the sample itself (residual 0)
        k = np.arange(m)
        fwd = Rotation.identity(m)  # dR(k -> k+o)
        bwd = Rotation.identity(m)  # dR(k-o -> k)
        for o in range(1, n_off + 1):
            # forward neighbour j = k + o: R(k) = R(j) dR(k -> j)^-1
            j = np.minimum(k + o, m - 1)
            fwd = fwd * step[np.minimum(k + o - 1, m - 2)]
            ok = (k + o < m) & (seg[j] == seg[k]) & (t_s[j] - t_s <= half + 1e-9) & gok
            if ok.any():
                r = (R[k[ok]].inv() * R[j[ok]] * fwd[ok].inv()).as_rotvec()
                acc[ok] += r
                cnt[ok] += 1
            # backward neighbour j = k - o: R(k) = R(j) dR(j -> k)
            j = np.maximum(k - o, 0)
            bwd = step[np.maximum(k - o, 0)] * bwd
            ok = (k - o >= 0) & (seg[j] == seg[k]) & (t_s - t_s[j] <= half + 1e-9) & gok
            if ok.any():
                r = (R[k[ok]].inv() * R[j[ok]] * bwd[ok]).as_rotvec()
                acc[ok] += r
                cnt[ok] += 1
        done = (cnt >= self.min_samples) & gok
        mean = np.where(done[:, None], acc / cnt[:, None], 0.0)
        R_s = R * Rotation.from_rotvec(mean)
        q_s = R_s.as_quat(canonical=True)
        corr = np.degrees(np.linalg.norm(mean, axis=1))

        # Back to the input rows: every valid-quaternion row takes its stamp's result.
        out = np.full((n, 4), np.nan)
        sm = np.zeros(n, dtype=bool)
        cd = np.full(n, np.nan)
        rows = np.flatnonzero(q_ok)
        pos = np.searchsorted(t, t_in[rows])
        out[rows] = q_s[pos]
        sm[rows] = done[pos]
        cd[rows] = corr[pos]
        self.quat_xyzw_ = out
        self.smoothed_ = sm
        self.correction_deg_ = cd
        self.correction_rms_deg_ = float(np.sqrt(np.mean(corr[done] ** 2))) if done.any() else 0.0
        self.n_segments_ = int(seg[-1] + 1)
        self.n_samples_ = int(gok.sum())
        return self

    def smooth(self, stamp_ns, quat_xyzw, gyro_rad_s) -> np.ndarray:
        """``fit(...)`` and return the smoothed quaternions.

        Parameters
        ----------
        stamp_ns, quat_xyzw, gyro_rad_s
            As in :meth:`fit`.

        Returns
        -------
        ndarray, shape (N, 4)
            Smoothed ``R_WS`` (x, y, z, w), rows in the input's order (:attr:`quat_xyzw_`).
        """
        self.fit(stamp_ns, quat_xyzw, gyro_rad_s)
        check_is_fitted(self, "quat_xyzw_")
        return self.quat_xyzw_

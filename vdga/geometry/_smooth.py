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
order (the drift is odd in ``j - k``), and the slow tilt bias is kept (a short window removes
only the white noise; :class:`vdga.geometry.TiltBiasCorrector` removes the tilt).

With a long window and a fitted gyro bias (``window_s=20, gyro_bias="fit"``) the average
also removes slow orientation errors that vary within the window, such as what the tilt
corrector leaves: the orientation's variation then comes from the gyro alone, so this mode
relies on a constant gyro bias over each segment.

Cost: short windows, one vectorised pass over the ``N`` samples per window offset
(``~window_s * rate`` offsets); long windows, a prefix product of the gyro steps (log2 N
vectorised compositions) and cumulative sums; no loop per sample.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.base import Estimator, check_is_fitted
from vdga.conventions import NS_PER_S

__all__ = ["GyroOrientationSmoother", "rest_mask", "smooth_if_consistent"]

# Above this many offsets per side the per-offset loop gives way to the drift-free series.
_MAX_OFFSETS = 100
# Shortest segment on which a gyro bias is fitted, seconds.
_MIN_BIAS_SPAN_S = 5.0
# Samples per block of the gyro-bias least squares (bounded memory on long segments).
_BIAS_BLOCK = 4096
# Samples per block of the long-window passes (bounded memory on long segments).
_BLOCK = 8192


def _integrate(gyro_rad_s: np.ndarray, dt_s: np.ndarray) -> Rotation:
    """Gyro-integrated rotation from the first sample, ``Q(k) = prod_{i<k} exp(w_i dt_i)``
    (body frame, trapezoidal rate), for (M, 3) rates and (M-1,) intervals: a prefix product
    by doubling (log2 M vectorised compositions)."""
    step = Rotation.from_rotvec(0.5 * (gyro_rad_s[:-1] + gyro_rad_s[1:]) * dt_s[:, None])
    Q = Rotation.concatenate([Rotation.identity(1), step])
    s = 1
    while s < len(Q):
        # Hillis-Steele scan: Q(k) <- Q(k - s) Q(k), keeping the order of the products.
        Q = Rotation.concatenate([Q[:s], Q[:-s] * Q[s:]])
        s *= 2
    return Q


def _integrate_blocks(gyro_rad_s: np.ndarray, dt_s: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """:func:`_integrate` of ``gyro - bias`` block by block (each block's prefix product
    times the rotation carried from the blocks before): quaternions (M, 4)."""
    m = gyro_rad_s.shape[0]
    out = np.empty((m, 4))
    carry = Rotation.identity()
    for k0 in range(0, m, _BLOCK):
        k1 = min(m, k0 + _BLOCK)
        Qb = carry * _integrate(gyro_rad_s[k0:k1] - bias, dt_s[k0 : k1 - 1])
        out[k0:k1] = Qb.as_quat()
        if k1 < m:
            w = 0.5 * (gyro_rad_s[k1 - 1] + gyro_rad_s[k1]) - bias
            carry = Qb[-1] * Rotation.from_rotvec(w * dt_s[k1 - 1])
    return out


def _drift_free_mean_rotation(qm: np.ndarray, i0: int, Q: np.ndarray) -> Rotation:
    """Mean of ``D(k) = R(i0 + k) Q(k)^-1`` (``R``: the quaternions ``qm``; scipy's quaternion
    mean: the main eigenvector of the summed outer products), accumulated block by block."""
    K = np.zeros((4, 4))
    for k0 in range(0, Q.shape[0], _BLOCK):
        k1 = min(Q.shape[0], k0 + _BLOCK)
        R = Rotation.from_quat(qm[i0 + k0 : i0 + k1])
        d = (R * Rotation.from_quat(Q[k0:k1]).inv()).as_quat()
        K += d.T @ d
    return Rotation.from_quat(np.linalg.eigh(K)[1][:, -1])


def _residual_rotvecs(
    qm: np.ndarray, i0: int, Q: np.ndarray, C: Rotation, out: np.ndarray | None = None
) -> np.ndarray:
    """``log(C^-1 R(i0 + k) Q(k)^-1)`` (M, 3) (``R``: the quaternions ``qm``), block by
    block, into ``out`` when given."""
    r = np.empty((Q.shape[0], 3)) if out is None else out
    Ci = C.inv()
    for k0 in range(0, Q.shape[0], _BLOCK):
        k1 = min(Q.shape[0], k0 + _BLOCK)
        R = Rotation.from_quat(qm[i0 + k0 : i0 + k1])
        r[k0:k1] = (Ci * R * Rotation.from_quat(Q[k0:k1]).inv()).as_rotvec()
    return r


def _bias_step(Q: np.ndarray | Rotation, dt_s: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Least-squares ``(c, db)`` (6,) of ``c + A(k) db = -r(k)`` over the samples k, with
    ``A(k) = sum_{i<k} Q(i) dt_i`` (3x3).

    The (3 M, 6) system is reduced block by block (QR of the previous triangle stacked on the
    next rows, the right-hand side as a 7th column), so its memory does not grow with the
    segment's length; ``A`` is accumulated in the same order as one cumulative sum.
    """
    Q = Q.as_quat() if isinstance(Q, Rotation) else Q
    m = Q.shape[0]
    tri = np.zeros((0, 7))
    carry = np.zeros((1, 3, 3))
    for k0 in range(0, m, _BIAS_BLOCK):
        k1 = min(m, k0 + _BIAS_BLOCK)
        # A(k0 .. k1-1): the carry A(k0), then the running sum of this block's terms.
        T = Rotation.from_quat(Q[k0 : k1 - 1]).as_matrix() * dt_s[k0 : k1 - 1, None, None]
        A = np.cumsum(np.concatenate([carry, T]), axis=0)
        if k1 < m:
            carry = A[-1:] + Rotation.from_quat(Q[k1 - 1]).as_matrix()[None] * dt_s[k1 - 1]
        rows = np.concatenate(
            [np.tile(np.eye(3), (k1 - k0, 1)), A.reshape(-1, 3), -r[k0:k1].reshape(-1, 1)],
            axis=1,
        )
        tri = np.linalg.qr(np.concatenate([tri, rows]), mode="r")
    return np.linalg.lstsq(tri[:6, :6], tri[:6, 6], rcond=None)[0]


class GyroOrientationSmoother(Estimator):
    """Remove the white noise of a fused orientation ``R_WS`` using the gyro's relative rotation.

    Parameters
    ----------
    window_s : float
        Full width of the centred averaging window, seconds (``+- window_s / 2`` around each
        sample). The noise falls as ``1 / sqrt(window_s * rate)``; the gyro's bias drift is
        cancelled by the window's symmetry, except near the series' ends and gaps, where the
        window is one-sided. 0.5 s measured best on the simulated walks (1.0 s: no better).
        ``inf``: one average over each whole segment. Long windows (with
        ``gyro_bias="fit"``) also average out a slow orientation error that varies within
        the window, e.g. what :class:`~vdga.geometry.TiltBiasCorrector` leaves (20 s measured
        best, see ``docs/ground.md``); the orientation then follows the gyro over the window.
    gyro_bias : {"none", "fit"}
        ``"fit"``: before averaging, estimate a constant gyro bias per segment (segments of
        >= 5 s; linear least squares making the drift-free series ``R_meas(k) Q(k)^-1``
        constant, re-linearised twice) and integrate the gyro without it. Needed for long
        windows (a 0.005 rad/s bias drifts 0.3 deg/s); assumes the bias is constant over
        the segment.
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
    gyro_bias_rad_s_ : ndarray, shape (3,)
        Fitted gyro bias in S, rad/s (sample-weighted mean over the fitted segments; zeros
        with ``gyro_bias="none"``).
    n_segments_ : int
        Number of gap-free segments.
    n_samples_ : int
        Samples used (finite quaternion and gyro, unique stamps).
    """

    def __init__(
        self,
        *,
        window_s: float = 0.5,
        gyro_bias: str = "none",
        max_gap_s: float = 0.1,
        min_samples: int = 3,
    ) -> None:
        self.window_s = window_s
        self.gyro_bias = gyro_bias
        self.max_gap_s = max_gap_s
        self.min_samples = min_samples

    def _check_settings(self) -> None:
        for name in ("window_s", "max_gap_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.number)) and not np.isnan(v) and v > 0):
                raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
        if self.gyro_bias not in ("none", "fit"):
            raise InputError(f"gyro_bias must be 'none' or 'fit', got {self.gyro_bias!r}")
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
        t_in = t_in.astype(np.int64, copy=False)
        q_ok = np.all(np.isfinite(q_in), axis=1) & (
            np.linalg.norm(np.nan_to_num(q_in), axis=1) > 1e-9
        )
        if not q_ok.any():
            raise InputError("no finite, nonzero quaternion in the series")
        w_ok = np.all(np.isfinite(w_in), axis=1)

        # Sorted unique stamps among rows with a valid quaternion; rows without a valid gyro
        # stay in the series (their orientation is kept) but break the integration.
        # The usual series (increasing stamps, every quaternion valid) is used as given: the
        # sorted copies of a whole series would only repeat it.
        as_given = bool(q_ok.all()) and bool(np.all(np.diff(t_in) > 0))
        # The measured R_WS as the given quaternions (rows normalised by each block's
        # Rotation.from_quat): a whole series' Rotation would be another copy of it.
        if as_given:
            t, w, gok = t_in, w_in, w_ok
            qm = q_in
        else:
            order = np.argsort(t_in, kind="stable")
            order = order[q_ok[order]]
            first = np.concatenate([[True], np.diff(t_in[order]) > 0])
            idx = order[first]
            del order, first
            t, w, gok = t_in[idx], w_in[idx], w_ok[idx]
            qm = q_in[idx]
            del idx
        m = t.size
        t_s = (t - t[0]) / NS_PER_S
        dt = np.diff(t_s)
        # Segment breaks: a gap, or a sample without a gyro reading on either side.
        brk = (dt > self.max_gap_s) | ~gok[:-1] | ~gok[1:]
        seg = np.concatenate([[0], np.cumsum(brk)])
        w_f = w if gok.all() else np.where(gok[:, None], w, 0.0)
        del w
        half = 0.5 * self.window_s
        fs = 1.0 / float(np.median(dt)) if m > 1 else 1.0
        n_off = m - 1 if not np.isfinite(half * fs) else min(int(np.ceil(half * fs)) + 1, m - 1)

        bias = np.zeros(3)
        if self.gyro_bias == "none" and n_off <= _MAX_OFFSETS:
            # Rotation over each interval from the trapezoidal rate (body frame S):
            # R(k+1) = R(k) exp(0.5 (w_k + w_{k+1}) dt_k).
            step = Rotation.from_rotvec(
                0.5 * (w_f[:-1] + w_f[1:]) * np.where(brk, 0.0, dt)[:, None]
            )
            R_s, cnt = self._offset_mean(Rotation.from_quat(qm), step, seg, t_s, gok, half, n_off)
            quat_s = R_s.as_quat()
            del R_s, step
        else:
            quat_s, cnt, bias = self._drift_free_mean(qm, w_f, dt, seg, t_s, gok, half)
        done = (cnt >= self.min_samples) & gok
        # Kept as measured where not smoothed; the correction's angle; block by block, the
        # result written over quat_s (each block reads only its own rows).
        corr = np.empty(m)
        for k0 in range(0, m, _BLOCK):
            sl = slice(k0, k0 + _BLOCK)
            R_m = Rotation.from_quat(qm[sl])
            R_b = Rotation.from_quat(np.where(done[sl, None], quat_s[sl], R_m.as_quat()))
            quat_s[sl] = R_b.as_quat(canonical=True)
            corr[sl] = np.degrees((R_m.inv() * R_b).magnitude())
        q_s = quat_s
        del quat_s

        if as_given:
            out, sm, cd = q_s, done, corr
        else:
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
        self.gyro_bias_rad_s_ = bias
        return self

    @staticmethod
    def _offset_mean(R, step, seg, t_s, gok, half, n_off):
        """Short window: average, per sample k, the estimates ``R(j) dR(j -> k)`` of every
        neighbour j (one vectorised pass per offset j - k). Returns (Rotation (M), count (M))."""
        m = len(R)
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
                acc[ok] += (R[k[ok]].inv() * R[j[ok]] * fwd[ok].inv()).as_rotvec()
                cnt[ok] += 1
            # backward neighbour j = k - o: R(k) = R(j) dR(j -> k)
            j = np.maximum(k - o, 0)
            bwd = step[np.maximum(k - o, 0)] * bwd
            ok = (k - o >= 0) & (seg[j] == seg[k]) & (t_s - t_s[j] <= half + 1e-9) & gok
            if ok.any():
                acc[ok] += (R[k[ok]].inv() * R[j[ok]] * bwd[ok]).as_rotvec()
                cnt[ok] += 1
        return R * Rotation.from_rotvec(acc / cnt[:, None]), cnt

    def _drift_free_mean(self, qm, w, dt, seg, t_s, gok, half):
        """Long window (and/or gyro-bias fit), per segment: the drift-free series
        ``D(k) = R(k) Q(k)^-1`` (``Q`` the gyro-integrated rotation from the segment's start)
        is constant for a perfect fusion and gyro; its windowed mean (rotation vectors
        relative to the segment's mean, cumulative sums) times ``Q(k)`` is the result.
        Every pass over a segment goes block by block of samples (``Q`` kept as quaternions),
        so the transient memory does not grow with the segment's length.
        Returns (quaternions (M, 4), count (M), sample-weighted mean fitted bias (3,))."""
        m = len(qm)
        quat = np.empty((m, 4))
        for k0 in range(0, m, _BLOCK):  # the measured orientation where nothing is smoothed
            quat[k0 : k0 + _BLOCK] = Rotation.from_quat(qm[k0 : k0 + _BLOCK]).as_quat()
        cnt = np.ones(m)
        biases, weights = [], []
        for s in range(int(seg[-1]) + 1):  # one pass per segment (gaps are rare)
            sl = np.flatnonzero(seg == s)
            if sl.size < 2 or not gok[sl].all():
                continue
            i0, i1 = sl[0], sl[-1] + 1
            ws, dts, ts = w[i0:i1], dt[i0 : i1 - 1], t_s[i0:i1]
            b = np.zeros(3)
            fit = self.gyro_bias == "fit" and ts[-1] - ts[0] >= _MIN_BIAS_SPAN_S
            for _ in range(3 if fit else 1):
                Q = _integrate_blocks(ws, dts, b)
                C = _drift_free_mean_rotation(qm, i0, Q)
                if not fit:
                    break
                # A bias change db turns D(k) into ~ D(k) exp(A(k) db) with
                # A(k) = sum_{i<k} Q(i) dt_i (3x3): linear least squares for a constant
                # c and db making C^-1 D(k) exp(A(k) db) ~ exp(c) for every k.
                r = _residual_rotvecs(qm, i0, Q, C)
                sol = _bias_step(Q, dts, r)
                del r
                b = b + sol[3:]
            if fit:
                Q = _integrate_blocks(ws, dts, b)
                C = _drift_free_mean_rotation(qm, i0, Q)
                biases.append(b)
                weights.append(ts.size)
            # The residuals' cumulative sums, computed in place of the residuals.
            cs = np.empty((ts.size + 1, 3))
            cs[0] = 0.0
            _residual_rotvecs(qm, i0, Q, C, out=cs[1:])
            np.cumsum(cs[1:], axis=0, out=cs[1:])
            for k0 in range(0, ts.size, _BLOCK):
                k1 = min(ts.size, k0 + _BLOCK)
                lo = np.searchsorted(ts, ts[k0:k1] - half - 1e-9, side="left")
                hi = np.searchsorted(ts, ts[k0:k1] + half + 1e-9, side="right")
                rm = (cs[hi] - cs[lo]) / (hi - lo)[:, None]
                quat[i0 + k0 : i0 + k1] = (
                    C * Rotation.from_rotvec(rm) * Rotation.from_quat(Q[k0:k1])
                ).as_quat()
                cnt[i0 + k0 : i0 + k1] = hi - lo
        bias = np.average(biases, axis=0, weights=weights) if biases else np.zeros(3)
        return quat, cnt, bias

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


def rest_mask(accel_m_s2: np.ndarray, rate_hz: float) -> np.ndarray:
    """Samples where the IMU is at rest (a stop), from the accelerometer alone: (N,) bool.

    Over a centred 0.5 s window the magnitude of the specific force has a standard deviation
    under 0.3 m/s^2 and a mean within 0.4 m/s^2 of g (walking moves it by several m/s^2 every
    stride; at rest it is the noise, ~0.1); the runs are then eroded by 0.3 s at each end
    (shorter runs vanish), so that the samples kept read gravity and the gyro's bias cleanly.
    """
    from scipy.ndimage import binary_erosion, uniform_filter1d

    from vdga.conventions import GRAVITY_M_S2

    an = np.linalg.norm(np.asarray(accel_m_s2, dtype=np.float64), axis=1)
    k = max(3, round(0.5 * rate_hz))
    mean = uniform_filter1d(an, k, mode="nearest")
    sd = np.sqrt(np.maximum(uniform_filter1d(an * an, k, mode="nearest") - mean * mean, 0.0))
    rest = (sd < 0.3) & (np.abs(mean - GRAVITY_M_S2) < 0.4) & np.isfinite(an)
    r = max(1, round(0.3 * rate_hz))
    return binary_erosion(rest, structure=np.ones(2 * r + 1, bool), border_value=0)


# Rest needed before the gyro's bias is read off the stops instead of fitted, seconds.
_MIN_REST_S = 1.0


def smooth_if_consistent(
    stamp_ns: np.ndarray,
    quat_xyzw: np.ndarray,
    gyro_rad_s: np.ndarray,
    *,
    window_s: float = 20.0,
    max_median_change_deg: float = 1.5,
    accel_m_s2: np.ndarray | None = None,
) -> tuple[np.ndarray | None, float]:
    """Long-window gyro-aided smoothing, kept only when the gyro agrees with the orientation.

    The smoother trusts the gyro's relative rotation; a gyro that does not match the fused
    orientation (another frame, a scale error, a synthetic stream) would move the
    orientation by degrees instead of the ~0.3-0.6 deg of noise and tilt residual it is meant
    to remove. So the result is returned only when the median angle between the smoothed and
    the given orientation stays under ``max_median_change_deg``.

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        IMU stamps, nanoseconds.
    quat_xyzw : ndarray, shape (N, 4)
        ``R_WS`` (x, y, z, w), e.g. after :class:`TiltBiasCorrector`.
    gyro_rad_s : ndarray, shape (N, 3)
        Angular velocity in S, rad/s.
    window_s : float
        Smoothing window, seconds (centred; offline use).
    max_median_change_deg : float
        Consistency limit, degrees.
    accel_m_s2 : ndarray, shape (N, 3), optional
        Specific force in S, same rows. When it shows >= 1 s of rest (stops,
        :func:`rest_mask`), the gyro's bias is the mean gyro at rest and is subtracted
        instead of fitted: the fit makes the fused orientation's drift-free series constant,
        so it absorbs a drifting tilt bias as a gyro bias (on 10 s walks with stops and a
        3 deg bias the smoothed orientation kept 0.3-1.4 deg RMS of tilt variation; read off
        the stops, 0.5 mrad/s from the truth).

    Returns
    -------
    quat : ndarray, shape (N, 4), or None
        The smoothed orientation (NaN rows where it could not be computed), or None when the
        gyro and the orientation disagree.
    change_deg : float
        Median angle between smoothed and given orientation, degrees (NaN if none).
    """
    gyro = np.asarray(gyro_rad_s, dtype=np.float64)
    mode = "fit"
    if accel_m_s2 is not None:
        t = np.asarray(stamp_ns)
        if t.size > 10 and np.all(np.diff(t) > 0) and np.shape(accel_m_s2) == gyro.shape:
            rate = NS_PER_S / float(np.median(np.diff(t)))
            rest = rest_mask(accel_m_s2, rate) & np.all(np.isfinite(gyro), axis=1)
            if rest.sum() >= _MIN_REST_S * rate:
                gyro = gyro - gyro[rest].mean(axis=0)
                mode = "none"
    q_s = GyroOrientationSmoother(window_s=window_s, gyro_bias=mode).smooth(
        stamp_ns, quat_xyzw, gyro
    )
    quat_xyzw = np.asarray(quat_xyzw, dtype=np.float64)
    good = np.all(np.isfinite(q_s), axis=1) & np.all(np.isfinite(quat_xyzw), axis=1)
    if not good.any():
        return None, float("nan")
    # The angles block by block (the rotations of a whole series are several copies of it).
    angle = np.full(good.size, np.nan)
    for k0 in range(0, good.size, _BLOCK):
        sl = slice(k0, k0 + _BLOCK)
        g = good[sl]
        if g.any():
            d = Rotation.from_quat(q_s[sl][g]) * Rotation.from_quat(quat_xyzw[sl][g]).inv()
            angle[sl][g] = d.magnitude()
    change = float(np.degrees(np.median(angle[good])))
    return (q_s if change <= max_median_change_deg else None), change

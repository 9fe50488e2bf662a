"""Accelerometer bias (and optionally per-axis scale) from a static multi-pose recording.

On a straight walk the accelerometer's constant bias cannot be told from a tilt of the floor:
a horizontal bias component b_h leaves a world-frame inclination error of about |b_h| / g
(0.3 deg for 0.05 m/s^2). Resting the unit in several orientations separates the two: at rest
the accelerometer reads gravity only, so the bias-corrected specific forces of all the rests
lie on a sphere of radius g. This is the classic multi-position ("sphere fit") calibration.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares

from vdga._errors import CalibrationError, InputError
from vdga.base import Estimator
from vdga.conventions import GRAVITY_M_S2, ns_to_s

__all__ = ["AccelBiasCalibrator"]

_AXES = ("x", "y", "z")
#: Length of the moving window of the stillness test, seconds (shorter if min_still_s is).
_WINDOW_S = 0.5
#: Still segments whose mean directions differ by less than this are the same pose.
_SAME_POSE_DEG = 10.0
#: Smallest / largest eigenvalue of the normalised information matrix below which a
#: parameter is not determined (its 1-sigma would exceed ~10x that of the best one) ...
_MIN_CONDITION = 0.01
#: ... and below which a warning says so (~3x).
_WARN_CONDITION = 0.1


class AccelBiasCalibrator(Estimator):
    """Accelerometer bias (and optionally scale) from the unit resting in several orientations.

    ``fit`` finds the still segments (moving-window mean gyro within ``still_gyro_rad_s`` of
    its rate at rest and accelerometer standard deviation below ``still_accel_sd_m_s2`` for at
    least ``min_still_s``), averages the specific force of each, and fits
    ``|s * (f_k - b)| = g`` over the segments with ``scipy.optimize.least_squares`` (``s`` = 1
    unless ``estimate_scale``), each residual weighted by the white-noise standard deviation
    of its segment's mean. The 1-sigma comes from the Jacobian at the solution, scaled by the
    reduced chi-square when the residuals exceed what the noise explains (never below the
    white-noise floor). Distinct poses (segment directions more than 10 deg apart) must number
    at least 4 (7 with scale), and they must point every S axis up and down enough to fix every
    parameter; otherwise :class:`CalibrationError` names what is missing.

    Parameters
    ----------
    still_gyro_rad_s : float
        A moving window (0.5 s) is still when its mean angular velocity differs by less than
        this from the gyro's rate at rest (the median over the windows whose specific force
        is calm: the gyro bias), rad/s (~3 deg/s).
    still_accel_sd_m_s2 : float
        ... and the norm of the per-axis standard deviations of its specific force is below
        this, m/s^2 (above the accelerometer's white noise).
    min_still_s : float
        Shortest still segment used, seconds.
    estimate_scale : bool
        Also fit a per-axis scale factor ``s`` (needs at least 7 poses).
    gravity_m_s2 : float
        Local gravity, m/s^2 (the sphere's radius).

    Attributes
    ----------
    accel_bias_m_s2_ : ndarray, shape (3,)
        Bias in frame S, m/s^2 (measured = true specific force / s + bias).
    accel_bias_sigma_m_s2_ : ndarray, shape (3,)
        Its 1-sigma, m/s^2.
    scale_ : ndarray, shape (3,) or None
        Per-axis factor that maps ``f - b`` to the true specific force (None unless
        ``estimate_scale``); a gain error g_i of the sensor gives ``1 / g_i``.
    scale_sigma_ : ndarray, shape (3,) or None
        Its 1-sigma.
    gyro_bias_rad_s_ : ndarray, shape (3,)
        Mean angular velocity over the still segments, frame S, rad/s (the gyro's bias).
    n_poses_ : int
        Distinct resting orientations found.
    still_segments_ns_ : ndarray, shape (K, 2), int64
        First and last stamp of each still segment used (K >= n_poses_).
    segment_mean_m_s2_ : ndarray, shape (K, 3)
        Mean specific force of each segment, frame S.
    residuals_m_s2_ : ndarray, shape (K,)
        ``|s * (f_k - b)| - g`` at the solution, m/s^2.
    residual_rms_m_s2_ : float
        Their RMS.
    noise_rms_m_s2_ : float
        RMS of the residuals the segments' white noise alone would give (compare with
        ``residual_rms_m_s2_``).
    condition_ : float
        Smallest / largest eigenvalue of the normalised information matrix (1 = ideal spread).
    warnings_ : list of str
        What the data determine poorly (weak axis, residuals above the noise, few poses...).
    """

    def __init__(
        self,
        *,
        still_gyro_rad_s: float = 0.05,
        still_accel_sd_m_s2: float = 0.3,
        min_still_s: float = 1.0,
        estimate_scale: bool = False,
        gravity_m_s2: float = GRAVITY_M_S2,
    ) -> None:
        self.still_gyro_rad_s = still_gyro_rad_s
        self.still_accel_sd_m_s2 = still_accel_sd_m_s2
        self.min_still_s = min_still_s
        self.estimate_scale = estimate_scale
        self.gravity_m_s2 = gravity_m_s2

    # ------------------------------------------------------------------ fit
    def fit(
        self, stamp_ns: np.ndarray, accel_m_s2: np.ndarray, gyro_rad_s: np.ndarray
    ) -> AccelBiasCalibrator:
        """Estimate the bias from a recording of the unit resting in several orientations.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            IMU stamps, nanoseconds (any order; sorted here).
        accel_m_s2 : ndarray, shape (N, 3)
            Specific force, frame S, m/s^2 (+g up at rest). Non-finite samples are dropped.
        gyro_rad_s : ndarray, shape (N, 3)
            Angular velocity, frame S, rad/s.

        Returns
        -------
        self

        Raises
        ------
        InputError
            Wrong shapes or settings, or still samples whose magnitude is far from g (a unit
            mistake).
        CalibrationError
            Too few still poses, or poses too poorly spread to determine every parameter.
        """
        g = float(self.gravity_m_s2)
        if not (g > 0 and self.still_gyro_rad_s > 0 and self.still_accel_sd_m_s2 > 0
                and self.min_still_s > 0):  # fmt: skip
            raise InputError(
                "gravity_m_s2, still_gyro_rad_s, still_accel_sd_m_s2 and min_still_s must be "
                "positive"
            )
        stamp = np.asarray(stamp_ns).ravel()
        accel = np.asarray(accel_m_s2, dtype=np.float64)
        gyro = np.asarray(gyro_rad_s, dtype=np.float64)
        if accel.shape != (stamp.size, 3) or gyro.shape != (stamp.size, 3):
            raise InputError(
                f"accel_m_s2 and gyro_rad_s must have shape (N, 3) with N = {stamp.size} "
                f"stamps, got {accel.shape} and {gyro.shape}"
            )
        stamp = stamp.astype(np.int64)
        good = np.isfinite(accel).all(axis=1) & np.isfinite(gyro).all(axis=1)
        order = np.argsort(stamp[good], kind="stable")
        stamp, accel, gyro = stamp[good][order], accel[good][order], gyro[good][order]
        n_par = 6 if self.estimate_scale else 3
        need = 7 if self.estimate_scale else 4
        what = " with estimate_scale" if self.estimate_scale else ""

        seg = self._still_segments(stamp, accel, gyro)
        means = np.array([accel[a:b].mean(axis=0) for a, b in seg]).reshape(-1, 3)
        still = np.concatenate([np.arange(a, b) for a, b in seg]) if seg else np.zeros(0, int)
        gyro_bias = gyro[still].mean(axis=0) if still.size else np.full(3, np.nan)
        pose_of = _cluster_directions(means)
        n_poses = int(pose_of.max()) + 1 if len(pose_of) else 0
        if n_poses < need:
            raise CalibrationError(
                f"found {n_poses} still pose(s) (orientations held >= {self.min_still_s:g} s "
                f"with the gyro within {self.still_gyro_rad_s:g} rad/s of rest) in "
                f"{stamp.size} IMU samples; need at least {need}{what}: rest the unit in "
                "several orientations"
            )
        norms = np.linalg.norm(means, axis=1)
        if not (0.7 * g < np.median(norms) < 1.3 * g):
            raise InputError(
                f"the still poses read {np.median(norms):.3g} on average, expected about "
                f"g = {g:.4g} m/s^2: is the accelerometer in m/s^2 (not g or mg)?"
            )
        # White-noise standard deviation of each segment mean along its direction (the
        # direction in which it moves the residual); floored for noise-free data.
        u0 = means / norms[:, None]
        sigma = np.empty(len(seg))
        for k, (a, b) in enumerate(seg):
            x = accel[a:b] - means[k]
            var_r = np.mean((x @ u0[k]) ** 2) * (b - a) / max(b - a - 1, 1)
            sigma[k] = np.sqrt(var_r / (b - a))
        sigma = np.maximum(sigma, 1e-6)

        # Identifiability from the geometry alone: the Jacobian at bias 0, scale 1, per
        # m/s^2 of bias and per g of scale, i.e. rows [-u_k, u_k * u_k].
        A = -u0
        if self.estimate_scale:
            A = np.c_[A, u0 * u0]
        info = A.T @ A / len(A)
        ev, vec = np.linalg.eigh(info)
        condition = float(ev[0] / ev[-1]) if ev[-1] > 0 else 0.0
        weak = vec[:, 0]
        j = int(np.argmax(np.abs(weak)))
        axis = _AXES[j % 3]
        param = ("bias", "scale")[j // 3]
        part = weak[3 * (j // 3) : 3 * (j // 3) + 3]  # the weak parameter's own 3 components
        direction = ", ".join(f"{v:+.2f}" for v in part / np.linalg.norm(part))
        if condition < _MIN_CONDITION:
            raise CalibrationError(
                f"the {n_poses} poses are too poorly spread to determine the accelerometer "
                f"{param} along S {axis} (weak direction [{direction}], condition "
                f"{condition:.1e} < {_MIN_CONDITION:g}): rest the unit with its {axis} axis "
                "pointing up and down too"
            )
        warnings: list[str] = []
        if condition < _WARN_CONDITION:
            warnings.append(
                f"the poses determine the {param} along S {axis} poorly (condition "
                f"{condition:.2f}); add poses with the {axis} axis up and down"
            )

        def residual(p: np.ndarray) -> np.ndarray:
            s = p[3:] if self.estimate_scale else 1.0
            return (np.linalg.norm(s * (means - p[:3]), axis=1) - g) / sigma

        def jacobian(p: np.ndarray) -> np.ndarray:
            b = p[:3]
            s = p[3:] if self.estimate_scale else np.ones(3)
            d = means - b
            sd = s * d
            nrm = np.linalg.norm(sd, axis=1)[:, None]
            J = -(s * sd) / nrm
            if self.estimate_scale:
                J = np.c_[J, sd * d / nrm]
            return J / sigma[:, None]

        x0 = np.r_[np.zeros(3), np.ones(3)] if self.estimate_scale else np.zeros(3)
        sol = least_squares(residual, x0, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12)
        J = sol.jac
        dof = len(means) - n_par
        chi2 = float(np.sum(sol.fun**2))
        red = chi2 / dof if dof > 0 else np.nan
        try:
            cov = np.linalg.inv(J.T @ J)
        except np.linalg.LinAlgError as exc:  # pragma: no cover - excluded by the check above
            raise CalibrationError("the accelerometer fit is singular") from exc
        cov *= max(1.0, red) if np.isfinite(red) else 1.0
        sd = np.sqrt(np.diag(cov))
        if dof <= 0:
            warnings.append(
                "as many segments as unknowns: the 1-sigma is the white-noise floor only"
            )
        elif dof < 4:
            warnings.append(f"only {dof} degree(s) of freedom: the 1-sigma itself is uncertain")
        res_m_s2 = sol.fun * sigma
        rms = float(np.sqrt(np.mean(res_m_s2**2)))
        noise_rms = float(np.sqrt(np.mean(sigma**2)))
        if np.isfinite(red) and red > 9.0:
            hint = "" if self.estimate_scale else " (a scale error: try estimate_scale)"
            warnings.append(
                f"residual RMS {rms:.4f} m/s^2 is {np.sqrt(red):.1f}x what the noise explains "
                f"({noise_rms:.4f}): motion during the rests or a sensor error the model "
                f"lacks{hint}; the 1-sigma includes it"
            )
        b = sol.x[:3]
        if np.max(np.abs(b)) > 0.5:
            warnings.append(
                f"bias {np.max(np.abs(b)):.2f} m/s^2 is large for a MEMS accelerometer "
                "(wrong gravity_m_s2, or the unit was not resting?)"
            )

        self.accel_bias_m_s2_ = b.copy()
        self.accel_bias_sigma_m_s2_ = sd[:3].copy()
        self.scale_ = sol.x[3:].copy() if self.estimate_scale else None
        self.scale_sigma_ = sd[3:].copy() if self.estimate_scale else None
        self.gyro_bias_rad_s_ = gyro_bias
        self.n_poses_ = n_poses
        self.still_segments_ns_ = np.array(
            [[stamp[a], stamp[b - 1]] for a, b in seg], dtype=np.int64
        ).reshape(-1, 2)
        self.segment_mean_m_s2_ = means
        self.residuals_m_s2_ = res_m_s2
        self.residual_rms_m_s2_ = rms
        self.noise_rms_m_s2_ = noise_rms
        self.condition_ = condition
        self.warnings_ = warnings
        return self

    # ------------------------------------------------------------------ helpers
    def _still_segments(
        self, stamp: np.ndarray, accel: np.ndarray, gyro: np.ndarray
    ) -> list[tuple[int, int]]:
        """Index ranges [a, b) of the still segments, each at least ``min_still_s`` long."""
        n = stamp.size
        if n < 3:
            return []
        t = ns_to_s(stamp, int(stamp[0]))
        dt = np.diff(t)
        dt_med = float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
        if dt_med <= 0:
            return []
        w = max(3, round(min(_WINDOW_S, self.min_still_s) / dt_med) | 1)
        if w > n:
            return []
        h = w // 2
        # Centred moving statistics (the window mean, not a per-sample test: the gyro's
        # white noise alone would exceed a useful threshold sample by sample).
        g_mean = uniform_filter1d(gyro, w, axis=0, mode="nearest")
        a0 = accel - accel.mean(axis=0)
        a_mean = uniform_filter1d(a0, w, axis=0, mode="nearest")
        a_var = uniform_filter1d(a0 * a0, w, axis=0, mode="nearest") - a_mean**2
        calm = np.sqrt(np.maximum(a_var, 0.0).sum(axis=1)) < self.still_accel_sd_m_s2
        calm[:h] = False
        calm[n - h :] = False
        # The gyro's own bias (up to ~0.05 rad/s on a BNO055) would hide every rest from a
        # fixed threshold: measure rotation from the median rate of the calm windows, most of
        # which are rests in a multi-pose recording.
        gyro_ref = np.median(g_mean[calm], axis=0) if calm.any() else np.zeros(3)
        quiet = calm & (np.linalg.norm(g_mean - gyro_ref, axis=1) < self.still_gyro_rad_s)
        # No window may span a gap in the data (the unit may have moved meanwhile).
        gap = np.r_[0, np.cumsum(dt > max(5 * dt_med, 0.05))]
        idx = np.arange(n)
        lo, hi = np.clip(idx - h, 0, n - 1), np.clip(idx + h, 0, n - 1)
        quiet &= gap[hi] == gap[lo]
        # Runs of quiet window centres: the window reaches half a window beyond each, so
        # the centres themselves lie inside the rest, clear of the turns' slow start.
        edges = np.flatnonzero(np.diff(np.r_[0, quiet.astype(np.int8), 0]))
        out = []
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a >= 10 and t[b - 1] - t[a] >= self.min_still_s:
                out.append((int(a), int(b)))
        return out


def _cluster_directions(means: np.ndarray) -> np.ndarray:
    """Pose index (K,) of each segment: segments whose mean directions lie within
    ``_SAME_POSE_DEG`` of a pose's first segment belong to that pose."""
    if len(means) == 0:
        return np.zeros(0, dtype=int)
    u = means / np.linalg.norm(means, axis=1, keepdims=True)
    cos_lim = np.cos(np.radians(_SAME_POSE_DEG))
    heads: list[np.ndarray] = []
    out = np.empty(len(u), dtype=int)
    for k, v in enumerate(u):
        for i, hd in enumerate(heads):
            if v @ hd > cos_lim:
                out[k] = i
                break
        else:
            out[k] = len(heads)
            heads.append(v)
    return out

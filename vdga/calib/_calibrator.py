"""Camera-IMU mount calibration: the dissertation's model (eqs. 7.3-7.5), closed-form start,
joint robust refinement, uncertainties and an identifiability check."""

from __future__ import annotations

import time
from abc import abstractmethod
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from vdga._errors import CalibrationError, InputError
from vdga._log import logger
from vdga.base import Estimator
from vdga.calib._config import CalibrationConfig
from vdga.calib._detect import BoardPoses
from vdga.calib._rates import _gyro_rates, align_rates, estimate_time_offset
from vdga.calib._trajectory import CameraTrajectory
from vdga.conventions import GRAVITY_M_S2, ns_to_s
from vdga.geometry import MountCalibration, PinholeCamera

__all__ = [
    "CalibrationPrediction",
    "CameraImuCalibrator",
    "MountCalibrator",
    "align_rates",  # (defined in vdga.calib._rates)
    "estimate_time_offset",
]

_AXES = ("x", "y", "z")
# Parameter layout of the joint problem.
_WL, _CS, _P, _TD, _BG, _LAG = slice(0, 3), slice(3, 6), slice(6, 9), 9, slice(10, 13), 13
_NPAR = 14


@dataclass(frozen=True)
class CalibrationPrediction:
    """Measured and predicted IMU signals at the IMU samples used (Figure 22).

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        IMU time, seconds since the first camera frame's stamp.
    quat_meas_xyzw, quat_pred_xyzw : ndarray, shape (N, 4) or None
        IMU orientation R_WS measured (fused) and predicted by eq. 7.3 (sign-aligned).
    gyro_meas_rad_s, gyro_pred_rad_s : ndarray, shape (N, 3)
        Angular velocity in frame S (eq. 7.4; prediction includes the gyro bias).
    accel_meas_m_s2, accel_pred_m_s2 : ndarray, shape (N, 3)
        Specific force in frame S (eq. 7.5).
    """

    t_s: np.ndarray
    quat_meas_xyzw: np.ndarray | None
    quat_pred_xyzw: np.ndarray | None
    gyro_meas_rad_s: np.ndarray
    gyro_pred_rad_s: np.ndarray
    accel_meas_m_s2: np.ndarray
    accel_pred_m_s2: np.ndarray

    @property
    def orientation_error_deg(self) -> np.ndarray | None:
        """Angle between measured and predicted orientation per sample, degrees, (N,)."""
        if self.quat_meas_xyzw is None:
            return None
        err = Rotation.from_quat(self.quat_meas_xyzw).inv() * Rotation.from_quat(
            self.quat_pred_xyzw
        )
        return np.degrees(err.magnitude())


class MountCalibrator(Estimator):
    """Base of camera-IMU mount calibrators: ``fit(poses, imu...)`` sets ``mount_``."""

    @abstractmethod
    def fit(
        self,
        poses: BoardPoses,
        imu_stamp_ns: np.ndarray,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        quat_xyzw: np.ndarray | None = None,
        *,
        camera: PinholeCamera | None = None,
    ) -> MountCalibrator: ...


class CameraImuCalibrator(MountCalibrator):
    """Camera-IMU rotation, lever arm and time offset from board poses and IMU samples.

    The IMU's orientation, angular velocity and specific force are predicted from the camera
    trajectory (:class:`CameraTrajectory`) and the unknowns (dissertation eqs. 7.3-7.5): board
    to world rotation R_WL, R_cam_imu, lever arm p_cam_imu (the IMU origin in frame C), time
    offset (Kalibr's ``timeshift_cam_imu``: IMU stamp = camera stamp + offset), gyro bias and
    the extra lag of the fused orientation. Instead of a multistart, the solver starts from a
    closed form: the time offset from cross-correlating angular-rate magnitudes (raw gyro, not
    the lagging fused orientation), the rotation by aligning gyro and camera rates (Kabsch,
    ``Rotation.align_vectors``) with the gyro bias, R_WL from the fused orientation (or
    gravity), the lever arm by linear least squares; then all are refined jointly by
    ``scipy.optimize.least_squares`` with a robust loss and the dissertation's weights
    (orientation weakest). Uncertainties come from the Jacobian with a Newey-West correction
    for the time-correlated residuals. A lever-arm component whose 1-sigma exceeds
    ``config.max_lever_arm_std_m`` is reported unidentified and held at its prior.

    Parameters
    ----------
    config : CalibrationConfig
        Solver settings and thresholds.
    lever_arm_prior_m : array-like of 3 floats or None
        Lever arm (IMU origin in frame C, metres) used for unidentified components; default 0.

    Attributes
    ----------
    mount_ : MountCalibration
        The result (camera intrinsics included when given to ``fit``).
    R_cam_imu_ : Rotation
        Rotation of IMU-frame vectors into frame C.
    p_cam_imu_m_ : ndarray, shape (3,)
        Lever arm, metres, frame C (prior value in unidentified components).
    lever_arm_identified_ : ndarray, shape (3,), bool
        Which lever-arm components the motion determined.
    timeshift_cam_imu_s_ : float
        Time offset, seconds.
    gyro_bias_rad_s_ : ndarray, shape (3,)
        Gyro bias in frame S.
    orientation_lag_s_ : float
        Delay of the fused orientation behind the raw gyro, seconds.
    R_world_board_ : Rotation
        Board orientation in the world (ENU).
    std_ : dict
        1-sigma uncertainties: ``rotation_deg`` (3,) about camera axes, ``lever_arm_m`` (3,),
        ``timeshift_s``, ``gyro_bias_rad_s`` (3,), ``orientation_lag_s``.
    initial_ : dict
        The closed-form start (``timeshift_s``, ``rate_correlation``, ``R_cam_imu`` quaternion
        xyzw, ``lever_arm_m``).
    warnings_ : list of str
        What the data did not determine well (weak excitation, unidentified lever arm...).
    residuals_ : dict
        Residual statistics at the solution (orientation MAE in degrees, RMS per axis).
    prediction_ : CalibrationPrediction
        Measured and predicted signals (Figure 22).
    excitation_ : dict
        RMS angular rate (rad/s) and angular acceleration (rad/s^2) per camera axis.
    weights_ : tuple of 3 floats
        Weights used for the orientation, gyro and accelerometer residuals.
    closed_form_gap_deg_ : float
        Angle between the joint rotation and the gyro-only closed form (a warning when it
        exceeds three times the rotation's 1-sigma).
    n_imu_used_ : int
        IMU samples inside the tracked segments.
    runtime_s_ : float
        Time ``fit`` took.
    """

    def __init__(
        self,
        *,
        config: CalibrationConfig = CalibrationConfig(),  # noqa: B008 (frozen dataclass)
        lever_arm_prior_m: tuple[float, float, float] | None = None,
    ) -> None:
        self.config = config
        self.lever_arm_prior_m = lever_arm_prior_m

    # ------------------------------------------------------------------ fit
    def fit(
        self,
        poses: BoardPoses,
        imu_stamp_ns: np.ndarray,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        quat_xyzw: np.ndarray | None = None,
        *,
        camera: PinholeCamera | None = None,
    ) -> CameraImuCalibrator:
        """Estimate the mount.

        Parameters
        ----------
        poses : BoardPoses
            Accepted board poses (camera stamps).
        imu_stamp_ns : ndarray, shape (M,), int64
            IMU stamps (IMU clock), nanoseconds.
        gyro_rad_s : ndarray, shape (M, 3)
            Raw angular velocity, frame S.
        accel_m_s2 : ndarray, shape (M, 3)
            Specific force, frame S (includes gravity: +9.81 up at rest).
        quat_xyzw : ndarray, shape (M, 4), optional
            Fused orientation R_WS; without it, R_WL's heading stays arbitrary and only
            gravity fixes it.
        camera : PinholeCamera, optional
            Intrinsics to store in ``mount_``.

        Returns
        -------
        self
        """
        t_start = time.perf_counter()
        cfg = self.config
        if len(poses) < cfg.min_detections:
            raise CalibrationError(
                f"only {len(poses)} usable board views (of {poses.n_views} frames); "
                f"need at least {cfg.min_detections}"
            )
        stamp = np.asarray(imu_stamp_ns, dtype=np.int64).ravel()
        gyro = np.asarray(gyro_rad_s, dtype=np.float64)
        accel = np.asarray(accel_m_s2, dtype=np.float64)
        if stamp.size < 50:
            raise CalibrationError(f"only {stamp.size} IMU samples; need at least 50")
        if gyro.shape != (stamp.size, 3) or accel.shape != (stamp.size, 3):
            raise InputError(
                "gyro_rad_s and accel_m_s2 must have shape (M, 3) matching imu_stamp_ns"
            )
        quat = None
        if quat_xyzw is not None:
            quat = np.asarray(quat_xyzw, dtype=np.float64)
            if quat.shape != (stamp.size, 4):
                raise InputError("quat_xyzw must have shape (M, 4)")
            ok_q = np.isfinite(quat).all(axis=1) & (np.linalg.norm(quat, axis=1) > 0.5)
            if ok_q.mean() < 0.5:
                quat = None
        good = np.isfinite(gyro).all(axis=1) & np.isfinite(accel).all(axis=1)
        if quat is not None:
            good &= np.isfinite(quat).all(axis=1) & (np.linalg.norm(quat, axis=1) > 0.5)
        order = np.argsort(stamp[good], kind="stable")
        stamp, gyro, accel = stamp[good][order], gyro[good][order], accel[good][order]
        quat = quat[good][order] if quat is not None else None

        t0 = int(poses.stamp_ns[0])
        traj = CameraTrajectory(
            ns_to_s(poses.stamp_ns, t0),
            poses.R_board_cam,
            poses.p_board_cam_m,
            knot_spacing_s=cfg.knot_spacing_s,
            max_gap_s=cfg.max_gap_s,
            min_segment_s=cfg.min_segment_s,
        )
        t_imu = ns_to_s(stamp, t0)
        warnings: list[str] = []

        # ---- closed-form start: time offset from rate magnitudes
        td0, corr = estimate_time_offset(traj, t_imu, gyro, cfg.max_timeshift_s)
        if corr < 0.5:
            warnings.append(
                f"camera and gyro angular rates correlate poorly (r = {corr:.2f}); "
                "the time offset may be wrong"
            )
        margin = 0.05
        seg = traj.segment_index(t_imu - td0, margin_s=margin)
        use = seg >= 0
        if use.sum() < 50:
            raise CalibrationError(
                f"only {int(use.sum())} IMU samples fall inside the tracked camera segments "
                f"(time offset {td0 * 1e3:.1f} ms); is the IMU from the same recording?"
            )
        t_imu, gyro, accel, seg = t_imu[use], gyro[use], accel[use], seg[use]
        quat = quat[use] if quat is not None else None
        R_ws_meas = Rotation.from_quat(quat) if quat is not None else None

        m0 = traj.motion(t_imu - td0, seg)
        self.excitation_ = {
            "rate_rms_rad_s": np.sqrt(np.mean(m0.omega_c_rad_s**2, axis=0)).tolist(),
            "angular_accel_rms_rad_s2": np.sqrt(np.mean(m0.alpha_c_rad_s2**2, axis=0)).tolist(),
        }
        rate_rms = np.asarray(self.excitation_["rate_rms_rad_s"])
        for k in range(3):
            if rate_rms[k] < cfg.min_rate_ratio * rate_rms.max():
                warnings.append(
                    f"weak excitation about camera {_AXES[k]} axis (RMS rate {rate_rms[k]:.3f} "
                    f"vs {rate_rms.max():.3f} rad/s): rotate more about it"
                )

        # ---- rotation and gyro bias by aligning rates (Kabsch), bias by alternation
        R_cs, bias = align_rates(m0.omega_c_rad_s, gyro, estimate_bias=cfg.estimate_gyro_bias)

        # ---- board in the world: from the fused orientation, else from gravity
        if R_ws_meas is not None:
            R_wl = (R_ws_meas * R_cs.inv() * m0.R_board_cam.inv()).mean()
        else:
            g_l = m0.R_board_cam.apply(R_cs.apply(accel)) - m0.a_board_m_s2
            g_l = g_l.mean(axis=0)
            R_wl, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [g_l])

        # ---- lever arm by linear least squares (eq. 7.5 is linear in it)
        prior = (
            np.zeros(3)
            if self.lever_arm_prior_m is None
            else np.asarray(self.lever_arm_prior_m, float)
        )
        rates = None
        if cfg.lever_arm_rates == "gyro":
            w_s, a_s = _gyro_rates(t_imu, seg, gyro, cfg.gyro_window_s)
            rates = (R_cs.apply(w_s - bias), R_cs.apply(a_s))
        lever0 = self._lever_arm_lsq(m0, R_cs, R_wl, accel, rates)
        x0 = np.zeros(_NPAR)
        x0[_P] = lever0
        x0[_TD] = td0
        x0[_BG] = bias
        self.initial_ = {
            "timeshift_s": float(td0),
            "rate_correlation": float(corr),
            "R_cam_imu_xyzw": R_cs.as_quat().tolist(),
            "gyro_bias_rad_s": bias.tolist(),
            "lever_arm_m": lever0.tolist(),
        }
        logger.info("closed-form start: timeshift %.2f ms (r=%.3f)", td0 * 1e3, corr)

        problem = _Problem(traj, t_imu, seg, gyro, accel, R_ws_meas, R_cs, R_wl, cfg)
        if cfg.lever_arm_rates == "gyro":
            problem.gyro_rates = _gyro_rates(t_imu, seg, gyro, cfg.gyro_window_s)
        free = np.ones(_NPAR, bool)
        if not cfg.estimate_gyro_bias:
            free[_BG] = False
        if not cfg.estimate_orientation_lag or R_ws_meas is None:
            free[_LAG] = False
        if R_ws_meas is None:
            # Without the fused orientation, the board's heading is free: fix its z-rotation.
            free[2] = False
        if cfg.weights is None:
            problem.auto_weights(x0, cfg.orientation_weight)
        self.weights_ = (problem.w_q, problem.w_g, problem.w_a)
        x, cov = problem.solve(x0, free)
        std = cfg.std_scale * np.sqrt(np.clip(np.diag(cov), 0, None))
        identified = std[_P] <= cfg.max_lever_arm_std_m
        if not identified.all():
            names = ", ".join(_AXES[k] for k in np.flatnonzero(~identified))
            warnings.append(
                f"lever arm {names} unidentified (1-sigma "
                + ", ".join(f"{s * 1e3:.1f}" for s in std[_P][~identified])
                + " mm > "
                + f"{cfg.max_lever_arm_std_m * 1e3:.1f} mm): the motion did not excite it; "
                "reported as the prior; rotate faster / with more angular acceleration"
            )
        # The other parameters come from the fit with the lever arm free (holding it at a
        # wrong prior would bias them); only the reported lever arm falls back to the prior.
        lever = np.where(identified, x[_P], prior)
        R_cs_hat = problem.R_cs(x)
        rot_std_deg = np.degrees(std[_CS])
        for k in range(3):
            if rot_std_deg[k] > cfg.max_rotation_std_deg:
                warnings.append(
                    f"rotation about camera {_AXES[k]} axis poorly determined (1-sigma "
                    f"{rot_std_deg[k]:.3f} deg > {cfg.max_rotation_std_deg} deg)"
                )
        # Consistency of the joint rotation with the gyro-only closed form: they differ when
        # the gravity direction (through slowly varying camera-pose errors) and the rates
        # disagree, which the covariance alone does not show.
        gap = float(np.degrees((R_cs_hat.inv() * R_cs).magnitude()))
        self.closed_form_gap_deg_ = gap
        if gap > max(3.0 * float(np.linalg.norm(rot_std_deg)), 0.1):
            warnings.append(
                f"the joint rotation differs from the gyro-only start by {gap:.2f} deg "
                f"(more than 3 sigma): the result is not trustworthy; record faster motion"
            )
        if std[_TD] > cfg.max_timeshift_std_s:
            warnings.append(
                f"time offset poorly determined (1-sigma {std[_TD] * 1e3:.2f} ms > "
                f"{cfg.max_timeshift_std_s * 1e3:.2f} ms)"
            )
        self.R_cam_imu_ = R_cs_hat
        self.p_cam_imu_m_ = lever
        self.lever_arm_identified_ = identified
        self.timeshift_cam_imu_s_ = float(x[_TD])
        self.gyro_bias_rad_s_ = x[_BG].copy()
        self.orientation_lag_s_ = float(x[_LAG])
        self.R_world_board_ = problem.R_wl(x)
        self.std_ = {
            "rotation_deg": rot_std_deg.tolist(),
            "lever_arm_m": std[_P].tolist(),
            "timeshift_s": float(std[_TD]),
            "gyro_bias_rad_s": std[_BG].tolist(),
            "orientation_lag_s": float(std[_LAG]),
        }
        self.prediction_ = problem.prediction(x)
        self.residuals_ = _residual_stats(self.prediction_)
        self.warnings_ = warnings
        self.n_imu_used_ = int(t_imu.size)
        self.mount_ = MountCalibration.from_rotation(
            R_cs_hat, lever, self.timeshift_cam_imu_s_, camera
        )
        for w in warnings:
            logger.warning(w)
        self.runtime_s_ = time.perf_counter() - t_start
        return self

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _lever_arm_lsq(
        m, R_cs: Rotation, R_wl: Rotation, accel: np.ndarray, rates=None
    ) -> np.ndarray:
        g_l = R_wl.inv().apply([0.0, 0.0, GRAVITY_M_S2])
        lhs = R_cs.apply(accel) - m.R_board_cam.inv().apply(m.a_board_m_s2 + g_l)
        w, al = rates if rates is not None else (m.omega_c_rad_s, m.alpha_c_rad_s2)
        A = _skew(al) + _skew(w) @ _skew(w)
        sol, *_ = np.linalg.lstsq(A.reshape(-1, 3), lhs.reshape(-1), rcond=None)
        return sol


def _skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices of vectors (N, 3) -> (N, 3, 3)."""
    z = np.zeros(len(v))
    return np.stack(
        [
            np.stack([z, -v[:, 2], v[:, 1]], axis=1),
            np.stack([v[:, 2], z, -v[:, 0]], axis=1),
            np.stack([-v[:, 1], v[:, 0], z], axis=1),
        ],
        axis=1,
    )


class _Problem:
    """Residuals of eqs. 7.3-7.5 over the used IMU samples, for least_squares."""

    def __init__(self, traj, t_imu, seg, gyro, accel, R_ws_meas, R_cs0, R_wl0, cfg) -> None:
        self.traj, self.t, self.seg = traj, t_imu, seg
        self.gyro, self.accel, self.R_ws_meas = gyro, accel, R_ws_meas
        self.R_cs0, self.R_wl0, self.cfg = R_cs0, R_wl0, cfg
        self.w_q, self.w_g, self.w_a = cfg.weights if cfg.weights is not None else (1.0, 1.0, 1.0)
        self._cache: dict[float, object] = {}
        self.gyro_rates: tuple[np.ndarray, np.ndarray] | None = None
        self.rate_hz = 1.0 / float(np.median(np.diff(t_imu)))
        self.n_terms = 9 if R_ws_meas is not None else 6

    # Rotations are perturbed on the left, so their parameters are small angles about the
    # world axes (R_WL) and about the camera axes (R_cam_imu).
    def R_cs(self, x: np.ndarray) -> Rotation:
        return Rotation.from_rotvec(x[_CS]) * self.R_cs0

    def R_wl(self, x: np.ndarray) -> Rotation:
        return Rotation.from_rotvec(x[_WL]) * self.R_wl0

    def _motion(self, shift: float):
        m = self._cache.get(shift)
        if m is None:
            if len(self._cache) > 8:
                self._cache.clear()
            m = self.traj.motion(self.t - shift, self.seg)
            self._cache[shift] = m
        return m

    def predict(self, x: np.ndarray):
        R_cs, R_wl = self.R_cs(x), self.R_wl(x)
        R_sc = R_cs.inv()
        m = self._motion(float(x[_TD]))
        gyro = R_sc.apply(m.omega_c_rad_s) + x[_BG]
        g_l = R_wl.inv().apply([0.0, 0.0, GRAVITY_M_S2])
        r = x[_P]
        if self.gyro_rates is not None:
            w = R_cs.apply(self.gyro_rates[0] - x[_BG])
            al = R_cs.apply(self.gyro_rates[1])
        else:
            w, al = m.omega_c_rad_s, m.alpha_c_rad_s2
        f_c = (
            m.R_board_cam.inv().apply(m.a_board_m_s2 + g_l)
            + np.cross(al, r)
            + np.cross(w, np.cross(w, r))
        )
        accel = R_sc.apply(f_c)
        R_ws = None
        if self.R_ws_meas is not None:
            mq = self._motion(float(x[_TD] + x[_LAG]))
            R_ws = R_wl * mq.R_board_cam * R_cs
        return R_ws, gyro, accel

    def auto_weights(self, x: np.ndarray, orientation_weight: float) -> None:
        """Weights = 1 / robust residual scale of each term at ``x`` (the closed-form start).

        The orientation term is further multiplied by ``orientation_weight`` (< 1: it is the
        weakest, the fused orientation lags and freezes).
        """
        R_ws, gyro, accel = self.predict(x)

        def scale(e: np.ndarray) -> float:
            return float(1.4826 * np.median(np.abs(e - np.median(e, axis=0)))) + 1e-9

        self.w_g = 1.0 / scale(gyro - self.gyro)
        self.w_a = 1.0 / scale(accel - self.accel)
        if R_ws is not None:
            self.w_q = orientation_weight / scale((self.R_ws_meas.inv() * R_ws).as_rotvec())

    def residuals(self, x: np.ndarray) -> np.ndarray:
        R_ws, gyro, accel = self.predict(x)
        parts = [self.w_g * (gyro - self.gyro), self.w_a * (accel - self.accel)]
        if R_ws is not None:
            parts.append(self.w_q * (self.R_ws_meas.inv() * R_ws).as_rotvec())
        return np.concatenate(parts, axis=1).ravel()

    def solve(self, x0: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Robust least squares over the free parameters; covariance (full size, 0 if fixed)."""
        x_full = x0.copy()

        def fun(xf: np.ndarray) -> np.ndarray:
            x_full[free] = xf
            return self.residuals(x_full)

        scale = np.array([0.01] * 6 + [0.01] * 3 + [0.001] + [0.001] * 3 + [0.001])[free]
        res = least_squares(
            fun,
            x0[free],
            x_scale=scale,
            loss=self.cfg.loss,
            f_scale=self.cfg.loss_scale,
            method="trf",
            diff_step=1e-7,
            xtol=1e-9,
            ftol=1e-9,
            max_nfev=100,
        )
        logger.debug("least_squares: %d evaluations, %s", res.nfev, res.message)
        x = x0.copy()
        x[free] = res.x
        cov = np.zeros((_NPAR, _NPAR))
        cov[np.ix_(free, free)] = self._covariance(res)
        return x, cov

    def _covariance(self, res) -> np.ndarray:
        # Newey-West (Bartlett) sandwich: the spline makes residuals of nearby samples
        # correlated, so the plain (J^T J)^-1 s^2 would be too optimistic.
        J = res.jac
        n = J.shape[1]
        z = (res.fun / self.cfg.loss_scale) ** 2
        if self.cfg.loss == "soft_l1":
            wr = (1 + z) ** -0.25
        elif self.cfg.loss == "huber":
            wr = np.where(z <= 1, 1.0, z**-0.25)
        elif self.cfg.loss == "cauchy":
            wr = (1 + z) ** -0.5
        elif self.cfg.loss == "arctan":
            wr = (1 + z**2) ** -0.5
        else:
            wr = np.ones_like(z)
        r = res.fun * wr
        m = r.size // self.n_terms
        scores = np.einsum("ikn,ik->in", J.reshape(m, self.n_terms, n), r.reshape(m, self.n_terms))
        H = J.T @ J
        S = scores.T @ scores
        lags = max(int(self.cfg.hac_window_s * self.rate_hz), self._correlation_lags(r, m))
        lags = min(lags, m // 4)
        self.hac_lags = lags
        for lag in range(1, lags + 1):
            c = scores[:-lag].T @ scores[lag:]
            S += (1 - lag / (lags + 1)) * (c + c.T)
        try:
            Hi = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            Hi = np.linalg.pinv(H)
        return Hi @ S @ Hi

    def _correlation_lags(self, r: np.ndarray, m: int) -> int:
        # Slow motion makes the camera-pose errors (which vary with the pose) correlated over
        # seconds: widen the window to twice the lag at which the residuals' autocorrelation
        # (gyro and accel channels, FFT) first falls below 0.1.
        e = r.reshape(m, self.n_terms)[:, :6]
        e = e - e.mean(axis=0)
        nfft = 1 << int(np.ceil(np.log2(2 * m)))
        f = np.fft.rfft(e, nfft, axis=0)
        ac = np.fft.irfft(f * np.conj(f), nfft, axis=0)[:m]
        ac = ac / np.maximum(ac[0], 1e-30)
        below = ac < 0.1
        first = np.where(below.any(axis=0), below.argmax(axis=0), m)
        return int(2 * np.max(first))

    def prediction(self, x: np.ndarray) -> CalibrationPrediction:
        R_ws, gyro, accel = self.predict(x)
        qm = qp = None
        if R_ws is not None:
            qm = self.R_ws_meas.as_quat()
            qp = R_ws.as_quat()
            qp[np.sum(qm * qp, axis=1) < 0] *= -1
        return CalibrationPrediction(self.t, qm, qp, self.gyro, gyro, self.accel, accel)


def _residual_stats(p: CalibrationPrediction) -> dict:
    eg = p.gyro_pred_rad_s - p.gyro_meas_rad_s
    ea = p.accel_pred_m_s2 - p.accel_meas_m_s2
    out = {
        "n_samples": int(p.t_s.size),
        "gyro_rms_rad_s": np.sqrt(np.mean(eg**2, axis=0)).tolist(),
        "gyro_mae_rad_s": float(np.mean(np.linalg.norm(eg, axis=1))),
        "accel_rms_m_s2": np.sqrt(np.mean(ea**2, axis=0)).tolist(),
        "accel_mae_m_s2": float(np.mean(np.linalg.norm(ea, axis=1))),
    }
    e = p.orientation_error_deg
    if e is not None:
        out["orientation_mae_deg"] = float(np.mean(e))
        out["orientation_median_deg"] = float(np.median(e))
        out["orientation_p95_deg"] = float(np.percentile(e, 95))
    return out

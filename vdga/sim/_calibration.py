"""Simulated camera-IMU calibration sequences: a hand-held unit waved in front of a checkerboard.

The camera (pico-flex-like 224x171 amplitude images, radtan distortion) looks at the
dissertation's 5 x 6-corner, 30 mm board hung on a wall, moving like a hand-held calibration:
orbiting the board centre with rotations about all three camera axes (one of them optionally
weak), distance and offset wobble, starting and ending at rest. The IMU (100 Hz) is sampled
from the same trajectory through a known mount: gyro (+ bias + noise), specific force
(gravity and the lever arm's centripetal / tangential terms + noise) and a BNO055-like fused
orientation that lags and freezes under slow rotation. Stamps follow Kalibr's convention: an
instant stamped ``t_cam`` by the camera is stamped ``t_cam + timeshift`` by the IMU.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import ConfigError
from vdga.conventions import GRAVITY_M_S2, R_C_THESISCAM, s_to_ns
from vdga.geometry import CheckerboardTarget, MountCalibration, PinholeCamera

__all__ = ["CalibrationSimConfig", "CalibrationSimResult", "simulate_calibration"]

# The dissertation's q_CS (x, y, z, w) in its camera axes (x up, y right, z forward); by
# eq. 7.4 it maps camera vectors into the IMU frame.
_Q_CS_THESIS = (-0.0123, 0.9997, 0.0213, 0.0016)


def _default_R_cam_imu() -> tuple[float, float, float, float]:
    R_s_thesis = Rotation.from_quat(_Q_CS_THESIS)
    R_c_s = Rotation.from_matrix(R_C_THESISCAM) * R_s_thesis.inv()
    return tuple(float(v) for v in R_c_s.as_quat())


@dataclass(frozen=True)
class CalibrationSimConfig:
    """Settings of a simulated calibration sequence.

    Parameters
    ----------
    duration_s : float
        Length of the sequence (the unit rests for ``rest_s`` at both ends).
    seed : int
        Seed of the motion, the noise and the IMU phase.
    fps : float
        Camera frame rate (Hz).
    imu_rate_hz : float
        IMU rate (BNO055: 100 Hz).
    width, height, fx, fy, cx, cy, dist : camera
        Pico-flex-like intrinsics (pixels) and radtan distortion (k1, k2, p1, p2, k3).
    target : CheckerboardTarget
        The board (dissertation: 5 x 6 internal corners, 30 mm).
    distance_m : float
        Mean camera-to-board distance.
    rotation_amplitude_deg : tuple of 3 floats
        Typical amplitude of the rotation about camera x, y, z.
    weak_axis : {"x", "y", "z"} or None
        Camera axis about which the unit barely rotates (amplitude x 0.05).
    motion_scale : float
        Scales the motion frequencies (1 = brisk hand-held; 0.15 = too gentle to excite the
        lever arm).
    R_cam_imu_xyzw : tuple of 4 floats
        True rotation C <- S (default: the dissertation's q_CS converted to the optical frame).
    p_cam_imu_m : tuple of 3 floats
        True lever arm: IMU origin in frame C, metres.
    timeshift_cam_imu_s : float
        True time offset (dissertation: 34.9 ms).
    gyro_bias_rad_s : tuple of 3 floats
        Constant gyro bias, frame S.
    gyro_noise_rad_s, accel_noise_m_s2 : float
        White noise per sample (BNO055-like).
    fusion_delay_s, fusion_time_constant_s, fusion_freeze_rad_s : float
        Fused orientation: a fixed delay, a first-order lag, and held while the rotation rate
        is below the freeze threshold.
    image_noise : float
        Standard deviation of the image noise, grey levels.
    blur_sigma_px : float
        Gaussian optical blur, pixels.
    board_in_view : bool
        False renders the wall only (a sequence that must fail).
    with_imu : bool
        False writes no IMU messages (a sequence that must fail).
    """

    duration_s: float = 60.0
    seed: int = 1
    fps: float = 30.0
    imu_rate_hz: float = 100.0
    width: int = 224
    height: int = 171
    fx: float = 205.0
    fy: float = 205.0
    cx: float = 112.3
    cy: float = 85.1
    dist: tuple[float, ...] = (-0.12, 0.03, 0.0005, -0.0004, 0.0)
    target: CheckerboardTarget = field(default_factory=CheckerboardTarget)
    distance_m: float = 0.42
    rotation_amplitude_deg: tuple[float, float, float] = (18.0, 18.0, 25.0)
    weak_axis: str | None = None
    motion_scale: float = 1.0
    R_cam_imu_xyzw: tuple[float, float, float, float] = field(default_factory=_default_R_cam_imu)
    p_cam_imu_m: tuple[float, float, float] = (0.035, -0.025, -0.015)
    timeshift_cam_imu_s: float = 0.0349
    gyro_bias_rad_s: tuple[float, float, float] = (0.004, -0.006, 0.003)
    gyro_noise_rad_s: float = 0.003
    accel_noise_m_s2: float = 0.02
    fusion_delay_s: float = 0.02
    fusion_time_constant_s: float = 0.04
    fusion_freeze_rad_s: float = 0.1
    image_noise: float = 2.0
    blur_sigma_px: float = 0.6
    rest_s: float = 1.0
    board_in_view: bool = True
    with_imu: bool = True

    def __post_init__(self) -> None:
        from vdga.sim._config import MAX_SIM_DURATION_S

        if not self.duration_s <= MAX_SIM_DURATION_S:  # inf/NaN too: numpy died on them
            raise ConfigError(
                f"duration_s must be at most {MAX_SIM_DURATION_S:g} s (one hour), got "
                f"{self.duration_s}"
            )
        if self.duration_s < 2 * self.rest_s + 1.0:
            raise ConfigError(f"duration_s must exceed 2*rest_s + 1 s, got {self.duration_s}")
        if self.weak_axis not in (None, "x", "y", "z"):
            raise ConfigError(f"weak_axis must be x, y, z or None, got {self.weak_axis!r}")
        if self.fps <= 0 or self.imu_rate_hz <= 0 or self.motion_scale <= 0:
            raise ConfigError("fps, imu_rate_hz and motion_scale must be positive")

    @property
    def camera(self) -> PinholeCamera:
        return PinholeCamera(self.width, self.height, self.fx, self.fy, self.cx, self.cy,
                             tuple(self.dist))  # fmt: skip

    @property
    def mount(self) -> MountCalibration:
        return MountCalibration.from_rotation(
            Rotation.from_quat(self.R_cam_imu_xyzw),
            np.asarray(self.p_cam_imu_m, float),
            self.timeshift_cam_imu_s,
            self.camera,
        )


@dataclass(frozen=True)
class CalibrationSimResult:
    """What :func:`simulate_calibration` wrote.

    Attributes
    ----------
    path, mount_path : Path
        The recording and the true mount (``<stem>.mount.yaml``, Kalibr camchain-imucam).
    mount : MountCalibration
        The true mount (with the true intrinsics).
    n_frames, n_imu : int
        Messages written on /intensity and /imu.
    gyro_bias_rad_s : ndarray, shape (3,)
        The true gyro bias.
    """

    path: Path
    mount_path: Path
    mount: MountCalibration
    n_frames: int
    n_imu: int
    gyro_bias_rad_s: np.ndarray


class CalibrationSequence:
    """The sequence in memory: truth trajectory, IMU samples, images rendered on demand.

    Times are seconds on the camera clock from the sequence start; ``t0_ns`` is added to
    make stamps. Frames: board L (origin at the first internal corner, z into the board),
    world W (ENU), camera C, IMU S.
    """

    t0_ns = 1_700_000_000_000_000_000

    def __init__(self, config: CalibrationSimConfig) -> None:
        self.config = c = config
        rng = np.random.default_rng(c.seed)
        self.camera = c.camera
        self.target = c.target
        self.mount = c.mount
        tg = c.target
        self.board_centre = np.array(
            [(tg.cols - 1) * tg.col_spacing_m / 2, (tg.rows - 1) * tg.row_spacing_m / 2, 0.0]
        )
        # The board hangs on a wall facing south: board x east, y down, z (into it) north,
        # with a small random tilt.
        R_w_l = Rotation.from_matrix(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]))
        self.R_world_board = Rotation.from_rotvec(rng.normal(0, 0.03, 3)) * R_w_l
        # Sum-of-sines motion: 3 components per rotation axis, 2 per translation axis.
        amp = np.radians(np.asarray(c.rotation_amplitude_deg, float))
        if c.weak_axis is not None:
            amp["xyz".index(c.weak_axis)] *= 0.05
        self._rf = rng.uniform(0.25, 1.1, (3, 3)) * c.motion_scale
        self._ra = amp[:, None] * rng.uniform(0.4, 0.8, (3, 3)) / np.sqrt(3) * 1.3
        self._rp = rng.uniform(0, 2 * np.pi, (3, 3))
        self._tf = rng.uniform(0.15, 0.6, (3, 2)) * c.motion_scale
        self._ta = np.array([[0.03], [0.025], [0.06]]) * rng.uniform(0.5, 1.0, (3, 2))
        self._tp = rng.uniform(0, 2 * np.pi, (3, 2))
        n_f = int(np.floor(c.duration_s * c.fps)) + 1
        self.frame_t = np.arange(n_f) / c.fps
        self.frame_stamp_ns = self.t0_ns + s_to_ns(self.frame_t)
        # IMU stamps on the IMU clock; the instant each one measures is stamp - timeshift.
        phase = rng.uniform(0, 1.0 / c.imu_rate_hz)
        t_imu_stamp = np.arange(c.timeshift_cam_imu_s + phase, c.duration_s + c.timeshift_cam_imu_s,
                                1.0 / c.imu_rate_hz)  # fmt: skip
        self.imu_t = t_imu_stamp - c.timeshift_cam_imu_s
        self.imu_stamp_ns = self.t0_ns + s_to_ns(t_imu_stamp)
        self._make_imu(rng)
        self._render_rng = np.random.default_rng(c.seed + 7919)
        self._setup_renderer()

    # ------------------------------------------------------------------ motion
    def _envelope(self, t: np.ndarray) -> np.ndarray:
        c = self.config
        x = np.clip(np.minimum(t - c.rest_s, c.duration_s - c.rest_s - t) / 1.5, 0.0, 1.0)
        # Smootherstep: start and end at rest with continuous acceleration, as a hand does.
        return x * x * x * (x * (6 * x - 15) + 10)

    def pose_board_cam(self, t: np.ndarray) -> tuple[Rotation, np.ndarray]:
        """Camera orientation R_LC and centre p_LC (metres) at camera times ``t`` (N,)."""
        t = np.atleast_1d(np.asarray(t, float))
        env = self._envelope(t)[:, None]
        arg = 2 * np.pi * self._rf[None] * t[:, None, None] + self._rp[None]
        theta = env * np.sum(self._ra[None] * np.sin(arg), axis=2)
        R = Rotation.from_rotvec(theta)
        arg_t = 2 * np.pi * self._tf[None] * t[:, None, None] + self._tp[None]
        off = env * np.sum(self._ta[None] * np.sin(arg_t), axis=2)
        d = self.config.distance_m + off[:, 2]
        # Orbit about a point near the board centre: the board stays in view.
        look = self.board_centre + np.c_[off[:, :2], np.zeros(len(t))]
        p = look - R.apply(np.c_[np.zeros((len(t), 2)), d])
        return R, p

    def pose_world_cam(self, t: np.ndarray) -> np.ndarray:
        """T_world_cam (N, 4, 4); the world origin is the board's first corner."""
        R, p = self.pose_board_cam(t)
        T = np.tile(np.eye(4), (len(p), 1, 1))
        T[:, :3, :3] = (self.R_world_board * R).as_matrix()
        T[:, :3, 3] = self.R_world_board.apply(p)
        return T

    def _make_imu(self, rng: np.random.Generator) -> None:
        c = self.config
        t = self.imu_t
        h = 1e-4
        R_wc = lambda tt: self.R_world_board * self.pose_board_cam(tt)[0]  # noqa: E731
        R_cs = self.mount.R_cam_imu
        # Central differences of the analytic trajectory (a different path from the
        # calibrator's splines, so the two check each other).
        omega_c = (R_wc(t - h).inv() * R_wc(t + h)).as_rotvec() / (2 * h)
        r = self.mount.p_cam_imu_m

        def p_ws(tt: np.ndarray) -> np.ndarray:
            R, p = self.pose_board_cam(tt)
            return self.R_world_board.apply(p + R.apply(r))

        hp = 2e-3
        a_ws = (p_ws(t + hp) - 2 * p_ws(t) + p_ws(t - hp)) / hp**2
        R_ws = R_wc(t) * R_cs
        f_s = R_ws.inv().apply(a_ws + np.array([0.0, 0.0, GRAVITY_M_S2]))
        gyro = R_cs.inv().apply(omega_c) + np.asarray(c.gyro_bias_rad_s)
        gyro += rng.normal(0, c.gyro_noise_rad_s, gyro.shape)
        accel = f_s + rng.normal(0, c.accel_noise_m_s2, f_s.shape)
        # BNO055 LSBs: 1/900 rad/s, 0.01 m/s^2, 2^-14 per quaternion component.
        self.gyro = np.round(gyro * 900.0) / 900.0
        self.accel = np.round(accel * 100.0) / 100.0
        self.R_world_imu = R_ws
        self.T_world_imu = np.tile(np.eye(4), (len(t), 1, 1))
        self.T_world_imu[:, :3, :3] = R_ws.as_matrix()
        self.T_world_imu[:, :3, 3] = p_ws(t)
        # Fused orientation: delayed, low-passed, frozen while rotating slowly.
        delayed = R_wc(t - c.fusion_delay_s) * R_cs
        rate = np.linalg.norm(omega_c, axis=1)
        dt = 1.0 / c.imu_rate_hz
        alpha = dt / (c.fusion_time_constant_s + dt)
        q = np.empty((len(t), 4))
        cur = delayed[0]
        for i in range(len(t)):
            if rate[i] >= c.fusion_freeze_rad_s or i == 0:
                step = (cur.inv() * delayed[i]).as_rotvec() * alpha
                cur = cur * Rotation.from_rotvec(step)
            q[i] = cur.as_quat()
        q = np.round(q * 16384.0) / 16384.0
        self.quat = q / np.linalg.norm(q, axis=1, keepdims=True)

    # ------------------------------------------------------------------ rendering
    def _setup_renderer(self) -> None:
        import cv2

        c, tg = self.config, self.config.target
        self.ss = ss = 3
        self.ppm = ppm = 2400.0  # texture pixels per metre
        margin = tg.col_spacing_m
        nx, ny = tg.cols + 1, tg.rows + 1  # squares
        w_m = nx * tg.col_spacing_m + 2 * margin
        h_m = ny * tg.row_spacing_m + 2 * margin
        tw, th = round(w_m * ppm), round(h_m * ppm)
        # Texture coordinates -> board metres (first internal corner at the origin).
        u, v = np.meshgrid((np.arange(tw) + 0.5) / ppm, (np.arange(th) + 0.5) / ppm)
        X = u - margin - tg.col_spacing_m
        Y = v - margin - tg.row_spacing_m
        i = np.floor(X / tg.col_spacing_m).astype(int)
        j = np.floor(Y / tg.row_spacing_m).astype(int)
        inside = (i >= -1) & (i < tg.cols) & (j >= -1) & (j < tg.rows)
        dark = inside & ((i + j) % 2 == 0)  # the square at (0, 0)-(1, 1) corners is dark
        tex = np.where(dark, 35, 205).astype(np.uint8)
        alpha = np.full_like(tex, 255 if c.board_in_view else 0)
        # Premultiplied, uint8 (warping uint8 is several times faster than float).
        self.texture = np.dstack([tex if c.board_in_view else np.zeros_like(tex), alpha])
        # Homography texture pixel -> board metres (x, y, 1).
        self.S_tex = np.array(
            [[1 / ppm, 0, 0.5 / ppm - margin - tg.col_spacing_m],
             [0, 1 / ppm, 0.5 / ppm - margin - tg.row_spacing_m],
             [0, 0, 1]]
        )  # fmt: skip
        # The undistorted, supersampled canvas (just big enough for the barrel-distorted
        # field of view) and the fixed distortion map from the final pixels into it.
        cam = self.camera
        uu, vv = np.meshgrid(np.arange(c.width * ss), np.arange(c.height * ss))
        pix = np.stack([(uu + 0.5) / ss - 0.5, (vv + 0.5) / ss - 0.5], axis=-1).reshape(-1, 1, 2)
        und = cv2.undistortPoints(pix.astype(np.float64), cam.K, cam.dist_array).reshape(-1, 2)
        mx = cam.fx * ss * und[:, 0] + (cam.cx + 0.5) * ss - 0.5
        my = cam.fy * ss * und[:, 1] + (cam.cy + 0.5) * ss - 0.5
        ox, oy = 2.0 - np.floor(mx.min()), 2.0 - np.floor(my.min())
        self.canvas_w = int(np.ceil(mx.max() + ox)) + 3
        self.canvas_h = int(np.ceil(my.max() + oy)) + 3
        self.K_canvas = np.array(
            [[cam.fx * ss, 0, (cam.cx + 0.5) * ss - 0.5 + ox],
             [0, cam.fy * ss, (cam.cy + 0.5) * ss - 0.5 + oy],
             [0, 0, 1]]
        )  # fmt: skip
        self.map_x = (mx + ox).reshape(uu.shape).astype(np.float32)
        self.map_y = (my + oy).reshape(uu.shape).astype(np.float32)
        # Background: a wall with an amplitude gradient and vignetting (ToF illumination).
        yy, xx = np.mgrid[0 : c.height, 0 : c.width].astype(np.float32)
        rr = ((xx - cam.cx) / c.width) ** 2 + ((yy - cam.cy) / c.height) ** 2
        self.vignette = (1.0 - 0.9 * rr).astype(np.float32)
        self.wall = (70.0 + 25.0 * xx / c.width).astype(np.float32)

    def render(self, k: int) -> np.ndarray:
        """Intensity image of frame ``k``, (height, width) uint8."""
        import cv2

        c = self.config
        R, p = self.pose_board_cam(self.frame_t[k : k + 1])
        R_cl = R.inv().as_matrix()[0]
        t_cl = -R_cl @ p[0]
        H = self.K_canvas @ np.c_[R_cl[:, :2], t_cl] @ self.S_tex
        warped = cv2.warpPerspective(
            self.texture, H, (self.canvas_w, self.canvas_h), flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0),
        )  # fmt: skip
        big = cv2.remap(warped, self.map_x, self.map_y, cv2.INTER_LINEAR)
        small = cv2.resize(big, (c.width, c.height), interpolation=cv2.INTER_AREA)
        small = small.astype(np.float32)
        a = small[..., 1] / 255.0
        img = (small[..., 0] + (1.0 - a) * self.wall) * self.vignette
        if c.blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), c.blur_sigma_px)
        img = img + self._render_rng.normal(0, c.image_noise, img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def simulate_calibration(
    path: str | Path,
    config: CalibrationSimConfig = CalibrationSimConfig(),
    progress: Callable[[int, int], None] | None = None,
) -> CalibrationSimResult:
    """Write a simulated calibration recording and its true mount beside it.

    Topics: ``/cam_info`` and ``/intensity`` (mono8) per frame, ``/imu`` at 100 Hz,
    ``/truth/camera_pose`` (T_world_cam per frame) and ``/truth/imu_pose`` (T_world_imu of the
    instant each IMU sample measures, stamped with its IMU stamp); the world origin is the
    board's first corner. The true mount goes to ``<stem>.mount.yaml``.

    Parameters
    ----------
    path : str or Path
        Output recording (``.bag``, ``.mcap`` or a ROS2 folder); must not exist.
    config : CalibrationSimConfig
    progress : callable(done, total), optional
        Called after each frame.

    Returns
    -------
    CalibrationSimResult
    """
    from vdga.io import RecordingWriter, sidecar_mount_path, write_mount

    path = Path(path)
    seq = CalibrationSequence(config)
    n_f, n_i = len(seq.frame_t), (len(seq.imu_t) if config.with_imu else 0)
    T_wc = seq.pose_world_cam(seq.frame_t)
    # Merge both streams by stamp: the writer wants non-decreasing time across topics.
    events = sorted(
        [(int(s), 0, k) for k, s in enumerate(seq.frame_stamp_ns)]
        + [(int(s), 1, k) for k, s in enumerate(seq.imu_stamp_ns[:n_i])]
    )
    with RecordingWriter(path) as w:
        for stamp, kind, k in events:
            if kind == 0:
                w.write_camera_info(stamp, seq.camera)
                w.write_intensity(stamp, seq.render(k))
                w.write_truth_camera_pose(stamp, T_wc[k])
                if progress is not None:
                    progress(k + 1, n_f)
            else:
                w.write_imu(stamp, seq.quat[k], seq.gyro[k], seq.accel[k])
                w.write_truth_imu_pose(stamp, seq.T_world_imu[k])
    mount_path = sidecar_mount_path(path)
    write_mount(mount_path, seq.mount)
    return CalibrationSimResult(
        path, mount_path, seq.mount, n_f, n_i, np.asarray(config.gyro_bias_rad_s, float)
    )

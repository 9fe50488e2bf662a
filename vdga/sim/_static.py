"""Simulated static multi-pose recordings: the IMU resting in several orientations.

The classic accelerometer calibration (multi-position / sphere fit): the unit rests in N
orientations spread over the sphere, each for a few seconds, and is turned between them by
hand. At rest the accelerometer reads gravity only, so the measured specific forces lie on a
sphere of radius g centred on the bias; :class:`vdga.calib.AccelBiasCalibrator` fits it.

The IMU is the walk simulator's :class:`~vdga.sim.ImuModel` (same noise, turn-on biases,
fused-orientation error, optional fixed bias and gain), so a static recording and a walk of
"the same device" (the same ``ImuSimConfig.accel_bias_m_s2``) share the accelerometer bias.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import ConfigError
from vdga.conventions import s_to_ns
from vdga.sim._config import ImuSimConfig
from vdga.sim._sensors import ImuModel

__all__ = [
    "StaticPosesConfig",
    "StaticPosesResult",
    "StaticPosesSequence",
    "make_static_poses",
    "pose_directions",
    "simulate_static_poses",
]

_SQ3 = 1.0 / np.sqrt(3.0)
# World up seen in S, in an order whose every prefix of 3 or more spans all three axes: the
# six axis-up poses, then cube corners in opposite pairs (the first six sum to zero).
_DIRECTIONS = np.array(
    [[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, -1], [-1, 0, 0], [0, -1, 0]]
    + [[s * _SQ3 for s in c] for c in
       [(1, 1, -1), (-1, -1, 1), (1, -1, 1), (-1, 1, -1), (-1, 1, 1), (1, -1, -1),
        (1, 1, 1), (-1, -1, -1)]],
    dtype=float,
)  # fmt: skip


def pose_directions(n_poses: int) -> np.ndarray:
    """Directions of world up in frame S for ``n_poses`` resting orientations, (n, 3) unit.

    Up to 14: the six axis-up poses, then cube-corner (diagonal) poses in opposite pairs
    (12 = 6 axis-up + 6 diagonal). More: a Fibonacci lattice over the sphere.
    """
    if n_poses < 1:
        raise ConfigError(f"n_poses must be at least 1, got {n_poses}")
    if n_poses <= len(_DIRECTIONS):
        return _DIRECTIONS[:n_poses].copy()
    k = np.arange(n_poses) + 0.5
    z = 1.0 - 2.0 * k / n_poses
    phi = np.pi * (1.0 + np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


@dataclass(frozen=True)
class StaticPosesConfig:
    """Settings of a simulated static multi-pose recording.

    Parameters
    ----------
    n_poses : int
        Number of resting orientations (default 12: 6 axis-up + 6 diagonal poses).
    hold_s : float
        How long the unit rests in each pose, seconds.
    move_s : float
        Duration of each turn between poses (a smooth, C2 rotation and a small lift).
    lift_m : float
        Height the unit is lifted in the middle of a turn (picked up and put down).
    tilt_jitter_deg : float
        Random tilt of each pose away from its nominal direction (placement by hand), per
        axis, degrees.
    up_s : tuple of 3-tuples or None
        Explicit directions of world up in frame S, one per pose (any length; normalised);
        they override ``n_poses`` (e.g. poses all about one axis, to test what fails).
    seed : int
        Seed of the pose headings, placement jitter and the IMU (noise, turn-on biases).
    start_time_ns : int
        Stamp of the first IMU sample (epoch nanoseconds).
    imu : ImuSimConfig
        The IMU model (as in a walk); ``imu.accel_bias_m_s2`` fixes the device's bias.
    """

    n_poses: int = 12
    hold_s: float = 3.0
    move_s: float = 1.5
    lift_m: float = 0.05
    tilt_jitter_deg: float = 2.0
    up_s: tuple[tuple[float, float, float], ...] | None = None
    seed: int = 1
    start_time_ns: int = 1_700_000_000_000_000_000
    imu: ImuSimConfig = field(default_factory=ImuSimConfig)

    def __post_init__(self) -> None:
        if self.up_s is None and self.n_poses < 1:
            raise ConfigError(f"n_poses must be at least 1, got {self.n_poses}")
        if not (self.hold_s > 0 and self.move_s > 0):
            raise ConfigError(
                f"hold_s and move_s must be positive, got {self.hold_s}, {self.move_s}"
            )
        if self.lift_m < 0 or self.tilt_jitter_deg < 0:
            raise ConfigError("lift_m and tilt_jitter_deg must be >= 0")
        if self.up_s is not None:
            up = np.asarray(self.up_s, dtype=float)
            if up.ndim != 2 or up.shape[1] != 3 or len(up) < 1 or not np.isfinite(up).all():
                raise ConfigError(f"up_s must be a list of 3-vectors, got {self.up_s!r}")
            if np.any(np.linalg.norm(up, axis=1) < 1e-9):
                raise ConfigError("up_s vectors must be non-zero")
            object.__setattr__(self, "up_s", tuple(tuple(float(v) for v in u) for u in up))

    @property
    def directions(self) -> np.ndarray:
        """Nominal world-up directions in S, (n, 3) unit vectors."""
        if self.up_s is None:
            return pose_directions(self.n_poses)
        up = np.asarray(self.up_s, dtype=float)
        return up / np.linalg.norm(up, axis=1, keepdims=True)

    @property
    def duration_s(self) -> float:
        n = len(self.directions)
        return n * self.hold_s + (n - 1) * self.move_s


@dataclass(frozen=True)
class StaticPosesSequence:
    """A static multi-pose recording in memory (what :func:`simulate_static_poses` writes).

    Attributes
    ----------
    t_s : ndarray, shape (M,)
        Sample times, seconds from the first sample.
    stamp_ns : ndarray, shape (M,), int64
        IMU stamps.
    quat_xyzw, gyro_rad_s, accel_m_s2 : ndarray, shape (M, 4), (M, 3), (M, 3)
        The measurements (fused orientation R_WS, angular velocity and specific force in S).
    T_world_imu : ndarray, shape (M, 4, 4)
        True IMU pose.
    up_s : ndarray, shape (n, 3)
        True direction of world up in S in each pose (after the placement jitter).
    hold_s : ndarray, shape (n, 2)
        Start and end of each rest, seconds (same clock as ``t_s``).
    accel_bias_m_s2 : ndarray, shape (3,)
        True accelerometer bias, frame S.
    accel_gain : ndarray, shape (3,)
        True accelerometer gain per axis.
    gyro_bias_rad_s : ndarray, shape (3,)
        True gyro bias, frame S.
    """

    t_s: np.ndarray
    stamp_ns: np.ndarray
    quat_xyzw: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    T_world_imu: np.ndarray
    up_s: np.ndarray
    hold_s: np.ndarray
    accel_bias_m_s2: np.ndarray
    accel_gain: np.ndarray
    gyro_bias_rad_s: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def _smootherstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """s(u) = 6u^5 - 15u^4 + 10u^3 and ds/du: starts and stops with zero rate and zero
    angular acceleration, as a hand turning the unit does."""
    return u**3 * (u * (6 * u - 15) + 10), 30 * u**2 * (1 - u) ** 2


def _bump_accel(u: np.ndarray) -> np.ndarray:
    """Second derivative in u of the lift profile 64 (u (1 - u))^3 (peak 1 at u = 1/2, zero
    value, slope and curvature at both ends)."""
    w = u * (1 - u)
    return 384 * w * ((1 - 2 * u) ** 2 - w)


def _align_to_up(up_s: np.ndarray) -> Rotation:
    """Rotations R_WS (n) that map each unit vector up_s into world +z (shortest arc)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(up_s, z)
    s = np.linalg.norm(axis, axis=1)
    c = up_s @ z
    angle = np.arctan2(s, c)
    axis = np.where(s[:, None] > 1e-12, axis / np.maximum(s, 1e-12)[:, None], [1.0, 0.0, 0.0])
    return Rotation.from_rotvec(axis * angle[:, None])


def make_static_poses(config: StaticPosesConfig = StaticPosesConfig()) -> StaticPosesSequence:
    """Simulate the unit resting in ``config``'s poses (in memory; deterministic by seed).

    Each pose's orientation is the nominal up direction with a random heading about the
    vertical and a small placement tilt; between poses the unit turns along the shortest
    rotation with a smootherstep profile while being lifted and put down.

    Parameters
    ----------
    config : StaticPosesConfig

    Returns
    -------
    StaticPosesSequence
    """
    c = config
    r_pose, r_imu = (np.random.default_rng(s) for s in np.random.SeedSequence(c.seed).spawn(2))
    nominal = c.directions
    n = len(nominal)
    heading = Rotation.from_rotvec(np.c_[np.zeros((n, 2)), r_pose.uniform(-np.pi, np.pi, n)])
    jitter = Rotation.from_rotvec(
        np.c_[r_pose.normal(0.0, np.radians(c.tilt_jitter_deg), (n, 2)), np.zeros(n)]
    )
    R_pose = jitter * heading * _align_to_up(nominal)  # R_WS of each rest
    up_s = R_pose.inv().apply([0.0, 0.0, 1.0])

    imu = ImuModel(c.imu, r_imu)
    period = c.hold_s + c.move_s
    n_s = int(np.floor(c.duration_s * c.imu.rate_hz)) + 1
    t = np.arange(n_s) / c.imu.rate_hz
    k = np.minimum((t // period).astype(int), n - 1)
    u = np.clip((t - k * period - c.hold_s) / c.move_s, 0.0, 1.0)
    u[k == n - 1] = 0.0  # the last pose rests to the end
    s, ds = _smootherstep(u)
    # Turn k -> k+1 as R_k exp(s phi_k): its world angular velocity is R_k phi_k ds/dt
    # (exp(s phi) leaves phi unchanged).
    nxt = np.minimum(np.arange(n) + 1, n - 1)
    phi = (R_pose.inv() * R_pose[nxt]).as_rotvec()  # (n, 3), zero for the last pose
    R_k = R_pose[k]
    R_ws = R_k * Rotation.from_rotvec(phi[k] * s[:, None])
    omega_w = R_k.apply(phi[k]) * (ds / c.move_s)[:, None]
    p_w = np.zeros((n_s, 3))
    p_w[:, 2] = 0.75 + c.lift_m * 64 * (u * (1 - u)) ** 3  # on a table, lifted while turning
    accel_w = np.zeros((n_s, 3))
    accel_w[:, 2] = c.lift_m * _bump_accel(u) / c.move_s**2
    quat, gyro, accel = imu.measure(t, R_ws, omega_w, accel_w)
    T = np.tile(np.eye(4), (n_s, 1, 1))
    T[:, :3, :3] = R_ws.as_matrix()
    T[:, :3, 3] = p_w
    start = np.arange(n) * period
    return StaticPosesSequence(
        t_s=t,
        stamp_ns=c.start_time_ns + s_to_ns(t),
        quat_xyzw=quat,
        gyro_rad_s=gyro,
        accel_m_s2=accel,
        T_world_imu=T,
        up_s=up_s,
        hold_s=np.c_[start, start + c.hold_s],
        accel_bias_m_s2=np.asarray(imu.accel_bias, dtype=float).copy(),
        accel_gain=imu.accel_gain.copy(),
        gyro_bias_rad_s=np.asarray(imu.gyro_bias, dtype=float).copy(),
    )


@dataclass(frozen=True)
class StaticPosesResult:
    """What :func:`simulate_static_poses` wrote.

    Attributes
    ----------
    path : Path
        The recording.
    n_poses, n_imu : int
        Resting poses and IMU messages.
    duration_s : float
        Length of the recording.
    accel_bias_m_s2 : ndarray, shape (3,)
        True accelerometer bias, frame S.
    accel_gain : ndarray, shape (3,)
        True accelerometer gain per axis.
    gyro_bias_rad_s : ndarray, shape (3,)
        True gyro bias, frame S.
    """

    path: Path
    n_poses: int
    n_imu: int
    duration_s: float
    accel_bias_m_s2: np.ndarray
    accel_gain: np.ndarray
    gyro_bias_rad_s: np.ndarray


def simulate_static_poses(
    path: str | Path,
    config: StaticPosesConfig = StaticPosesConfig(),
    progress: Callable[[int, int], None] | None = None,
) -> StaticPosesResult:
    """Write a static multi-pose recording: ``/imu`` and ``/truth/imu_pose`` per sample.

    Parameters
    ----------
    path : str or Path
        Output recording (``.bag``, ``.mcap`` or a ROS2 folder); must not exist.
    config : StaticPosesConfig
    progress : callable(done, total), optional
        Called every 500 IMU samples and at the end.

    Returns
    -------
    StaticPosesResult
    """
    from vdga.io import RecordingWriter

    path = Path(path)
    seq = make_static_poses(config)
    m = len(seq)
    with RecordingWriter(path) as w:
        for i in range(m):
            stamp = int(seq.stamp_ns[i])
            w.write_imu(stamp, seq.quat_xyzw[i], seq.gyro_rad_s[i], seq.accel_m_s2[i])
            w.write_truth_imu_pose(stamp, seq.T_world_imu[i])
            if progress is not None and ((i + 1) % 500 == 0 or i + 1 == m):
                progress(i + 1, m)
    return StaticPosesResult(
        path=path,
        n_poses=len(seq.up_s),
        n_imu=m,
        duration_s=float(seq.t_s[-1]),
        accel_bias_m_s2=seq.accel_bias_m_s2,
        accel_gain=seq.accel_gain,
        gyro_bias_rad_s=seq.gyro_bias_rad_s,
    )

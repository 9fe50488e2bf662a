"""The walk simulator: kinematics + terrain + sensors, generated and written in windows.

Clocks: physical time t (seconds since the start) is the IMU clock. A depth frame stamped
``t_cam`` shows the scene at ``t = t_cam + timeshift_cam_imu`` (Kalibr's convention), so the
recording's mount calibration, including the 34.9 ms offset, is the truth.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import RecordingError
from vdga.conventions import s_to_ns
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.sim._config import WalkConfig
from vdga.sim._depth import DepthRenderer
from vdga.sim._gait import WalkKinematics
from vdga.sim._sensors import FsrModel, ImuModel, R_shank_cam, mount_calibration, p_shank_cam
from vdga.sim._terrain import Terrain, box_mesh, make_terrain

__all__ = [
    "SimImuWalk",
    "SimWalkResult",
    "SimWindow",
    "WalkSimulator",
    "mount_path_for",
    "simulate_imu_walk",
    "simulate_walk",
]

_H = 5e-4  # central-difference step for the IMU's derivatives of the exact trajectory, s


def _T(R: Rotation, p: np.ndarray) -> np.ndarray:
    """Stack rotations (N) and positions (N, 3) into (N, 4, 4) transforms."""
    T = np.tile(np.eye(4), (len(p), 1, 1))
    T[:, :3, :3] = R.as_matrix()
    T[:, :3, 3] = p
    return T


@dataclass(frozen=True)
class SimWindow:
    """All messages of one time window (stamps in [t0, t1) on each sensor's clock).

    Attributes
    ----------
    imu_stamp_ns : ndarray, shape (N,)
        IMU stamps (also the FSR's, gait phase's and IMU pose's).
    quat_xyzw, gyro_rad_s, accel_m_s2 : ndarray, shapes (N, 4), (N, 3), (N, 3)
        IMU measurements (R_WS; frame S).
    voltage_v : ndarray, shape (N,)
        FSR voltage.
    T_world_imu : ndarray, shape (N, 4, 4)
        True IMU pose.
    gait_phase : ndarray, shape (N,)
        True gait phase in [0, 1).
    cam_stamp_ns : ndarray, shape (F,)
        Depth stamps (camera clock).
    depth_m : ndarray, shape (F, H, W), float32
        Depth frames (NaN invalid); empty when rendering is off.
    intensity : ndarray, shape (F, H, W), uint16
        Amplitude frames.
    T_world_cam : ndarray, shape (F, 4, 4)
        True camera pose at each frame's instant.
    ground_plane : ndarray, shape (F, 4)
        True ground [a, b, c, d] under the subject (W, up normal).
    ground_visible : ndarray, shape (F,), bool
        Whether that ground is in view within the crop range.
    heel_strike_ns : ndarray, shape (M,)
        True heel-strike instants (IMU clock).
    """

    imu_stamp_ns: np.ndarray
    quat_xyzw: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    voltage_v: np.ndarray
    T_world_imu: np.ndarray
    gait_phase: np.ndarray
    cam_stamp_ns: np.ndarray
    depth_m: np.ndarray
    intensity: np.ndarray
    T_world_cam: np.ndarray
    ground_plane: np.ndarray
    ground_visible: np.ndarray
    heel_strike_ns: np.ndarray


@dataclass(frozen=True)
class SimWalkResult:
    """What :func:`simulate_walk` wrote.

    Attributes
    ----------
    path, mount_path : Path
        The recording and its ``<stem>.mount.yaml``.
    mount : MountCalibration
        The true camera-IMU mount (intrinsics included).
    config : WalkConfig
        The configuration used.
    duration_s : float
        Length of the recording.
    n_depth, n_imu, n_heel_strikes : int
        Message counts.
    counts : dict
        Messages per topic.
    """

    path: Path
    mount_path: Path
    mount: MountCalibration
    config: WalkConfig
    duration_s: float
    n_depth: int
    n_imu: int
    n_heel_strikes: int
    counts: dict = field(default_factory=dict)

    @property
    def camera(self) -> PinholeCamera:
        assert self.mount.camera is not None
        return self.mount.camera


class WalkSimulator:
    """A configured walk: terrain, exact kinematics, sensors; iterate its windows.

    Parameters
    ----------
    config : WalkConfig
        Everything the walk depends on; deterministic given ``config.seed``.
    """

    def __init__(self, config: WalkConfig = WalkConfig()) -> None:  # noqa: B008 (frozen)
        self.config = config
        ss = np.random.SeedSequence(config.seed)
        r_terrain, r_kin, r_imu, r_fsr, r_depth = (np.random.default_rng(s) for s in ss.spawn(5))
        self._rng_depth = r_depth
        self._fpn_seed = int(r_depth.integers(0, 2**63 - 1))  # the camera's fixed pattern
        g = config.gait
        d = config.depth
        self.camera = PinholeCamera(d.width, d.height, d.fx, d.fy, d.cx, d.cy, tuple(d.dist))
        self.mount = mount_calibration(config.mount, self.camera)
        dur = config.duration_s
        # Long enough for the fastest possible walk (cadence within ~3.5 sd).
        f_max = g.cadence_hz + 3.5 * g.cadence_sd_hz
        speed_max = g.stride_length_m * (f_max / g.cadence_hz) ** g.stride_length_exponent * f_max
        self.terrain: Terrain = make_terrain(
            config, speed_max * (dur if dur is not None else 0.0) + 10.0, r_terrain
        )
        self.kinematics = WalkKinematics(g, self.terrain, dur, r_kin)
        self.duration_s = self.kinematics.duration_s_
        if dur is None and self.terrain.course_length_m is None:
            self.duration_s = 60.0
        self.imu_model = ImuModel(config.imu, r_imu)
        self.fsr_model = FsrModel(config.fsr, len(self.kinematics.t_hs), r_fsr)
        kin = self.kinematics
        # Per stride, contact to heel lift in time (used only by walks with stops).
        self._fsr_lift_time_s = (
            kin._time_of_phase(kin.k0 + np.arange(len(kin.t_hs)) + self.fsr_model.lift_phase)
            - kin.t_hs
            if g.stop_every_s > 0
            else None
        )
        f = g.foot
        self.shoe = box_mesh(
            (f.length_m, f.width_m, f.height_m),
            None,
            f.albedo,
            origin_m=(-f.heel_back_m, -f.width_m / 2, 0.0),
        )
        # The other leg: its shoe and a box shank (albedo of trousers), in view at times.
        self.other_leg = self.kinematics.other_leg() if g.other_leg else None
        self.other_shank = box_mesh(
            (0.10, 0.10, g.shank_length_m - 0.05), None, 0.45, origin_m=(-0.05, -0.05, 0.05)
        )
        self._renderer: DepthRenderer | None = None
        m = config.mount
        self._R_k_c = R_shank_cam(m)
        self._r_k_c = p_shank_cam(m)
        self._R_c_s = self.mount.R_cam_imu
        self._p_c_s = self.mount.p_cam_imu_m

    @property
    def renderer(self) -> DepthRenderer:
        if self._renderer is None:
            moving = [self.shoe] + ([self.shoe, self.other_shank] if self.other_leg else [])
            self._renderer = DepthRenderer(
                self.camera, self.terrain.mesh, moving, self.config.depth, seed=self._fpn_seed
            )
        return self._renderer

    # -- poses ----------------------------------------------------------------------------------
    def camera_and_foot_pose(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """True T_world_cam (N, 4, 4) and T_world_foot (N, 4, 4) at physical times t (N,)."""
        st = self.kinematics.state(t_s)
        R_wc = st.R_w_shank * self._R_k_c
        p_wc = st.ankle_w + st.R_w_shank.apply(self._r_k_c)
        return _T(R_wc, p_wc), _T(st.R_w_foot, st.p_w_foot)

    def body_poses(self, t_s: np.ndarray) -> list[np.ndarray]:
        """Poses (N, 4, 4) of the renderer's moving meshes at physical times t (N,): this
        leg's foot, then (with ``gait.other_leg``) the other foot and the other shank."""
        st = self.kinematics.state(t_s)
        poses = [_T(st.R_w_foot, st.p_w_foot)]
        if self.other_leg is not None:
            so = self.other_leg.state(t_s)
            poses += [_T(so.R_w_foot, so.p_w_foot), _T(so.R_w_shank, so.ankle_w)]
        return poses

    def imu_pose(self, t_s: np.ndarray) -> tuple[Rotation, np.ndarray]:
        """True R_WS (N) and IMU origin p_WS (N, 3) at physical times t (N,)."""
        st = self.kinematics.state(t_s)
        R_wc = st.R_w_shank * self._R_k_c
        p_wc = st.ankle_w + st.R_w_shank.apply(self._r_k_c)
        return R_wc * self._R_c_s, p_wc + R_wc.apply(self._p_c_s)

    def imu_truth(self, t_s: np.ndarray) -> tuple[Rotation, np.ndarray, np.ndarray, np.ndarray]:
        """True R_WS, p_WS (N, 3), angular velocity omega_W (N, 3, rad/s) and acceleration
        a_W (N, 3, m/s^2) of the IMU origin, by central differences of the exact trajectory."""
        t = np.asarray(t_s, dtype=float)
        n = len(t)
        R, p = self.imu_pose(np.concatenate([t - _H, t, t + _H]))
        Rm, R0, Rp = R[:n], R[n : 2 * n], R[2 * n :]
        pm, p0, pp = p[:n], p[n : 2 * n], p[2 * n :]
        omega_w = (Rp * Rm.inv()).as_rotvec() / (2 * _H)
        accel_w = (pp - 2 * p0 + pm) / _H**2
        return R0, p0, omega_w, accel_w

    # -- windows --------------------------------------------------------------------------------
    def n_windows(self) -> int:
        return int(np.ceil(self.duration_s / self.config.window_s))

    def windows(self, render: bool = True) -> Iterator[SimWindow]:
        """Generate the recording window by window (time order, constant memory)."""
        c = self.config
        kin = self.kinematics
        dur = self.duration_s
        tau = c.mount.timeshift_cam_imu_s
        t0_ns = c.start_time_ns
        n_imu = int(np.ceil(dur * c.imu.rate_hz - 1e-9))
        n_cam = int(np.ceil(dur * c.depth.rate_hz - 1e-9))
        H, W = self.camera.height, self.camera.width
        for w in range(self.n_windows()):
            a, b = w * c.window_s, min((w + 1) * c.window_s, dur)
            i = np.arange(
                int(np.ceil(a * c.imu.rate_hz - 1e-9)),
                min(int(np.ceil(b * c.imu.rate_hz - 1e-9)), n_imu),
            )
            t_imu = i / c.imu.rate_hz
            R, p, om, acc = self.imu_truth(t_imu)
            q, gyro, accel = self.imu_model.measure(t_imu, R, om, acc)
            k = kin.stride_index(t_imu)
            if c.gait.stop_every_s > 0:
                # Stops stretch strides in time: the FSR follows the walk's phase instead.
                volts = self.fsr_model.measure(
                    t_imu, kin.t_hs, k, kin.heel_contact_delay_s,
                    kin.phase(t_imu) - (kin.k0 + k), self._fsr_lift_time_s,
                )  # fmt: skip
            else:
                volts = self.fsr_model.measure(t_imu, kin.t_hs, k, kin.heel_contact_delay_s)
            j = np.arange(
                int(np.ceil(a * c.depth.rate_hz - 1e-9)),
                min(int(np.ceil(b * c.depth.rate_hz - 1e-9)), n_cam),
            )
            t_cam = j / c.depth.rate_hz
            T_wc = self.camera_and_foot_pose(t_cam + tau)[0] if len(j) else np.zeros((0, 4, 4))
            planes, plane_id = self.ground_truth(T_wc)
            visible = np.zeros(len(j), dtype=bool)
            if render and len(j):
                bodies = self.body_poses(t_cam + tau)
                depth = np.empty((len(j), H, W), np.float32)
                inten = np.empty((len(j), H, W), np.uint16)
                for f in range(len(j)):
                    fr = self.renderer.render(T_wc[f], [T[f] for T in bodies], self._rng_depth)
                    depth[f], inten[f] = fr.depth_m, fr.intensity
                    visible[f] = self._visible(fr, plane_id[f])
            else:
                depth = np.empty((0, H, W), np.float32)
                inten = np.empty((0, H, W), np.uint16)
            hs = kin.heel_strikes(a, b)
            yield SimWindow(
                imu_stamp_ns=t0_ns + s_to_ns(t_imu),
                quat_xyzw=q,
                gyro_rad_s=gyro,
                accel_m_s2=accel,
                voltage_v=volts,
                T_world_imu=_T(R, p),
                gait_phase=kin.gait_phase(t_imu),
                cam_stamp_ns=t0_ns + s_to_ns(t_cam),
                depth_m=depth,
                intensity=inten,
                T_world_cam=T_wc,
                ground_plane=planes,
                ground_visible=visible,
                heel_strike_ns=t0_ns + s_to_ns(hs),
            )

    def ground_truth(self, T_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ground piece vertically under each camera pose (F, 4, 4): planes [a, b, c, d]
        (F, 4) in W with the up normal, and their index into ``terrain.planes`` (F,)."""
        if len(T_wc) == 0:
            return np.zeros((0, 4)), np.zeros(0, dtype=int)
        _, pid, _ = self.terrain.support(T_wc[:, :2, 3])
        return self.terrain.planes[pid].copy(), pid

    def _visible(self, frame, plane_id: int) -> bool:
        """At least ``visible_min_fraction`` of the pixels see the true ground within crop."""
        d = self.config.depth
        ok = (frame.plane_id == plane_id) & np.isfinite(frame.depth_m) & (frame.depth_m <= d.crop_m)
        return bool(ok.mean() >= d.visible_min_fraction)


@dataclass(frozen=True)
class SimImuWalk:
    """A whole walk's IMU, FSR and truth in memory (:func:`simulate_imu_walk`; no depth).

    Attributes
    ----------
    config : WalkConfig
        The configuration used.
    mount : MountCalibration
        The true camera-IMU mount (what ``simulate_walk`` writes as ``<stem>.mount.yaml``).
    t_s : ndarray, shape (N,)
        IMU sample times, seconds from the start (IMU clock).
    imu_stamp_ns : ndarray, shape (N,)
        The same as stamps (what a recording carries).
    quat_xyzw, gyro_rad_s, accel_m_s2 : ndarray, shapes (N, 4), (N, 3), (N, 3)
        IMU measurements (R_WS, frame S).
    voltage_v : ndarray, shape (N,)
        Heel FSR voltage.
    T_world_imu : ndarray, shape (N, 4, 4)
        True IMU pose.
    gait_phase : ndarray, shape (N,)
        True gait phase in [0, 1).
    heel_strike_s : ndarray, shape (M,)
        True heel-strike instants, seconds from the start.
    toe_off_s : ndarray, shape (M2,)
        True toe-off instants (the end of each stance), seconds from the start.
    stopped : ndarray, shape (N,), bool
        Whether the walker stands still at each IMU sample (``gait.stop_every_s``; the
        truth phase keeps advancing linearly through a stop).
    """

    config: WalkConfig
    mount: MountCalibration
    t_s: np.ndarray
    imu_stamp_ns: np.ndarray
    quat_xyzw: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    voltage_v: np.ndarray
    T_world_imu: np.ndarray
    gait_phase: np.ndarray
    heel_strike_s: np.ndarray
    toe_off_s: np.ndarray
    stopped: np.ndarray


def simulate_imu_walk(config: WalkConfig = WalkConfig()) -> SimImuWalk:  # noqa: B008 (frozen)
    """Simulate a walk's IMU, FSR and truth only, in memory (no depth rendering: a 60 s walk
    in about a second). The values are identical to those :func:`simulate_walk` writes for
    the same config."""
    sim = WalkSimulator(config)
    wins = list(sim.windows(render=False))

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(w, name) for w in wins])

    stamps = cat("imu_stamp_ns")
    t_s = (stamps - config.start_time_ns) / 1e9
    to = sim.kinematics.t_to
    return SimImuWalk(
        config=config,
        mount=sim.mount,
        t_s=t_s,
        imu_stamp_ns=stamps,
        quat_xyzw=cat("quat_xyzw"),
        gyro_rad_s=cat("gyro_rad_s"),
        accel_m_s2=cat("accel_m_s2"),
        voltage_v=cat("voltage_v"),
        T_world_imu=cat("T_world_imu"),
        gait_phase=cat("gait_phase"),
        heel_strike_s=(cat("heel_strike_ns") - config.start_time_ns) / 1e9,
        toe_off_s=to[(to >= 0.0) & (to < sim.duration_s)],
        stopped=sim.kinematics.stopped(t_s),
    )


def _write_window(w, win: SimWindow, camera: PinholeCamera, encoding: str, intensity: bool) -> None:
    """Write one window in non-decreasing stamp order across all topics."""
    ev_t = np.concatenate([win.cam_stamp_ns, win.imu_stamp_ns, win.heel_strike_ns])
    kind = np.concatenate(
        [
            np.zeros(len(win.cam_stamp_ns), int),
            np.ones(len(win.imu_stamp_ns), int),
            np.full(len(win.heel_strike_ns), 2),
        ]
    )
    idx = np.concatenate(
        [
            np.arange(len(win.cam_stamp_ns)),
            np.arange(len(win.imu_stamp_ns)),
            np.arange(len(win.heel_strike_ns)),
        ]
    )
    order = np.lexsort((kind, ev_t))
    rendered = len(win.depth_m) == len(win.cam_stamp_ns)
    for e in order:
        t = int(ev_t[e])
        i = int(idx[e])
        if kind[e] == 0:
            w.write_camera_info(t, camera)
            if rendered:
                w.write_depth(t, win.depth_m[i], encoding=encoding)
                if intensity:
                    w.write_intensity(t, win.intensity[i])
            w.write_truth_camera_pose(t, win.T_world_cam[i])
            w.write_truth_ground_plane(t, win.ground_plane[i])
            if rendered:
                # Visibility is a property of the rendered frame; unknown without one.
                w.write_truth_ground_visible(t, bool(win.ground_visible[i]))
        elif kind[e] == 1:
            w.write_imu(t, win.quat_xyzw[i], win.gyro_rad_s[i], win.accel_m_s2[i])
            w.write_heel_pressure(t, float(win.voltage_v[i]))
            w.write_truth_imu_pose(t, win.T_world_imu[i])
            w.write_truth_gait_phase(t, float(win.gait_phase[i]))
        else:
            w.write_truth_heel_strike(t)


def mount_path_for(path: str | Path) -> Path:
    """``<stem>.mount.yaml`` beside a recording (:func:`vdga.io.sidecar_mount_path`)."""
    from vdga.io import sidecar_mount_path

    return sidecar_mount_path(path)


def simulate_walk(
    path: str | Path,
    config: WalkConfig = WalkConfig(),  # noqa: B008 (frozen)
    progress: Callable[[int, int], None] | None = None,
    *,
    storage: str = "sqlite3",
    render_depth: bool = True,
) -> SimWalkResult:
    """Simulate a walk and write it as a recording with ground truth, plus its mount file.

    Parameters
    ----------
    path : str or Path
        Output recording: ``.bag`` (ROS1), ``.mcap``, or a ROS2 bag folder. Must not exist.
    config : WalkConfig
        The walk (terrain, duration, seed, every physical parameter).
    progress : callable, optional
        Called as ``progress(done_windows, total_windows)`` after each window.
    storage : {"sqlite3", "mcap"}
        Storage of a ROS2 folder.
    render_depth : bool
        Ray-cast and write ``/depth`` and ``/intensity`` (the slow part). False writes the
        IMU, FSR, ``/cam_info`` and every truth topic only (the same values): the fast input
        of IMU-only gait evaluations.

    Returns
    -------
    SimWalkResult
        Paths, the true mount and message counts. The mount (Kalibr camchain-imucam YAML)
        is written as ``<stem>.mount.yaml`` beside the recording.
    """
    from vdga.io import RecordingWriter, write_mount

    path = Path(path)
    sim = WalkSimulator(config)
    mpath = mount_path_for(path)
    if mpath.exists():
        raise RecordingError(mpath, "exists already; remove it or choose another output name")
    total = sim.n_windows()
    n_depth = n_imu = n_hs = 0
    with RecordingWriter(path, storage=storage) as w:
        for k, win in enumerate(sim.windows(render=render_depth)):
            _write_window(w, win, sim.camera, config.depth.encoding, config.depth.write_intensity)
            n_depth += len(win.depth_m)  # 0 without rendering (cam_info and truth only)
            n_imu += len(win.imu_stamp_ns)
            n_hs += len(win.heel_strike_ns)
            if progress is not None:
                progress(k + 1, total)
        counts = dict(w.counts)
    write_mount(mpath, sim.mount)
    return SimWalkResult(
        path, mpath, sim.mount, config, sim.duration_s, n_depth, n_imu, n_hs, counts
    )

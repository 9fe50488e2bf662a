"""Small recordings of known truth for the pipeline tests (independent of vdga.sim).

A camera at height ``height_m`` above a level floor (world z = 0) pitches sinusoidally about
world x while the subject "walks" (no translation: the floor is infinite and level, so every
frame's true world normal is (0, 0, 1) and the true height is ``height_m``). The IMU is fixed
to the camera through a known mount; its orientation is R_WS = R_WC(t_imu - timeshift) R_CS.
The FSR is loaded (3 V) for the first 35 % of each stride and 0 V otherwise, so heel strikes
sit exactly at camera time ``k * stride_s``; FSR and truth strikes are stamped on the IMU clock
(camera time + timeshift), like the IMU.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.geometry import MountCalibration, PinholeCamera

T0_NS = 1_700_000_000_000_000_000  # epoch-sized stamps: exact-integer handling matters


@dataclass(frozen=True)
class Walk:
    duration_s: float = 8.0
    fps: float = 15.0
    imu_hz: float = 100.0
    fsr_hz: float = 100.0
    stride_s: float = 1.0
    height_m: float = 0.45
    pitch_deg: float = 40.0  # optical axis below the horizon
    swing_deg: float = 8.0
    timeshift_s: float = 0.02
    width: int = 48
    height: int = 36
    depth: bool = True
    imu: bool = True
    fsr: bool = True
    truth: bool = True
    depth_until_s: float | None = None  # depth frames only before this camera time
    imu_from_s: float = 0.0  # IMU samples only from this time on


def camera(w: Walk) -> PinholeCamera:
    return PinholeCamera.from_fov(w.width, w.height, 70.0, 55.0)


def mount(w: Walk) -> MountCalibration:
    R_cam_imu = Rotation.from_euler("xyz", [90.0, 0.0, -90.0], degrees=True)
    return MountCalibration.from_rotation(
        R_cam_imu, np.array([0.01, -0.02, 0.03]), w.timeshift_s, camera(w)
    )


def R_WC(w: Walk, t_s: np.ndarray) -> Rotation:
    """Camera orientation at camera time t_s (s since T0): optical z forward-down."""
    # Base: camera C looking along world +y (north), x east, y down -> R_WC columns.
    base = Rotation.from_matrix(np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]))
    pitch = w.pitch_deg + w.swing_deg * np.sin(2 * np.pi * np.asarray(t_s) / w.stride_s)
    return Rotation.from_euler("x", -pitch, degrees=True) * base


def depth_image(w: Walk, R: Rotation, cam: PinholeCamera) -> np.ndarray:
    rays = cam.rays.reshape(-1, 3).astype(np.float64)
    d_w = R.apply(rays)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -w.height_m / d_w[:, 2]
    s[(d_w[:, 2] >= -1e-6) | (s > 4.0)] = np.nan
    return s.reshape(cam.height, cam.width).astype(np.float32)


def depth_stamps(w: Walk) -> np.ndarray:
    return np.array([T0_NS + round(i * 1e9 / w.fps) for i in range(int(w.duration_s * w.fps))])


def imu_stamps(w: Walk) -> np.ndarray:
    shift_ns = round(w.timeshift_s * 1e9)
    return np.array(
        [T0_NS + shift_ns + round(i * 1e9 / w.imu_hz) for i in range(int(w.duration_s * w.imu_hz))]
    )


def write_walk(path: Path, w: Walk = Walk(), topics=None) -> tuple[Path, Path]:
    """Write the recording and its mount (``<stem>.mount.yaml``); returns both paths."""
    from vdga.io import RecordingWriter, write_mount

    path = Path(path)
    cam = camera(w)
    m = mount(w)
    R_CS = m.R_cam_imu
    shift_ns = round(w.timeshift_s * 1e9)
    events = []  # (stamp, order, kind, payload)
    if w.depth:
        for i in range(int(w.duration_s * w.fps)):
            if w.depth_until_s is not None and i / w.fps >= w.depth_until_s:
                break
            t = T0_NS + round(i * 1e9 / w.fps)
            events.append((t, 0, "depth", None))
    if w.imu:
        for i in range(int(w.duration_s * w.imu_hz)):
            if i / w.imu_hz < w.imu_from_s:
                continue
            t = T0_NS + shift_ns + round(i * 1e9 / w.imu_hz)
            events.append((t, 1, "imu", None))
    if w.fsr:
        for i in range(int(w.duration_s * w.fsr_hz)):
            # FSR log time is on the IMU's clock (as the IMU stamps are).
            t = T0_NS + shift_ns + round(i * 1e9 / w.fsr_hz)
            events.append((t, 2, "fsr", None))
    if w.truth:
        k = 1
        while k * w.stride_s < w.duration_s:
            events.append((T0_NS + shift_ns + round(k * w.stride_s * 1e9), 3, "strike", None))
            k += 1
    events.sort(key=lambda e: (e[0], e[1]))
    from vdga.records import TopicMap

    with RecordingWriter(path, topics=topics or TopicMap()) as wr:
        if w.depth:
            wr.write_camera_info(T0_NS, cam)
        for t, _, kind, _ in events:
            ts = (t - T0_NS) / 1e9
            if kind == "depth":
                R = R_WC(w, ts)
                wr.write_depth(t, depth_image(w, R, cam), encoding="32FC1")
                if w.truth:
                    T = np.eye(4)
                    T[:3, :3] = R.as_matrix()
                    T[2, 3] = w.height_m
                    wr.write_truth_camera_pose(t, T)
                    wr.write_truth_ground_plane(t, np.array([0.0, 0.0, 1.0, 0.0]))
                    wr.write_truth_ground_visible(t, True)
            elif kind == "imu":
                tc = ts - w.timeshift_s
                R_WS = R_WC(w, tc) * R_CS
                ph = (tc % w.stride_s) / w.stride_s
                gyro = np.array([np.cos(2 * np.pi * ph), 0.2 * np.sin(2 * np.pi * ph), 0.05])
                accel = R_WS.inv().apply([0.0, 0.0, 9.81]) + 0.5 * np.array(
                    [np.sin(2 * np.pi * ph), np.cos(4 * np.pi * ph), 0.0]
                )
                wr.write_imu(t, R_WS.as_quat(), gyro, accel)
                if w.truth:
                    wr.write_truth_gait_phase(t, ph if tc >= w.stride_s else 0.0)
            elif kind == "fsr":
                ph = ((ts - w.timeshift_s) % w.stride_s) / w.stride_s
                wr.write_heel_pressure(t, 3.0 if ph < 0.35 else 0.0)
            elif kind == "strike":
                wr.write_truth_heel_strike(t)
    mount_path = path.with_name(path.name.removesuffix(path.suffix) + ".mount.yaml")
    write_mount(mount_path, m)
    return path, mount_path

"""A tiny recording with known truth, written with vdga.io (no simulator needed).

The camera stands ``HEIGHT_M`` above level ground, pitched down ``PITCH_DEG``, and sways
about the world x axis; the IMU (rotated in the mount by a known R_cam_imu) reports the
matching orientation; the FSR is a square wave with a heel strike every ``STRIDE_S``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.geometry import MountCalibration, PinholeCamera

HEIGHT_M = 0.45
PITCH_DEG = 35.0
STRIDE_S = 1.0
T0_NS = 1_600_000_000_000_000_000
CAMERA = PinholeCamera.from_fov(40, 30, 62.0, 45.0)
R_CAM_IMU = Rotation.from_euler("zyx", [90.0, 0.0, 180.0], degrees=True)
# Optical frame (x right, y down, z forward) of a camera looking north, level, in ENU.
_R_LEVEL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def R_world_cam(t_s: float) -> np.ndarray:
    sway = 5.0 * np.sin(2 * np.pi * t_s / STRIDE_S)
    return Rotation.from_euler("x", -(PITCH_DEG + sway), degrees=True).as_matrix() @ _R_LEVEL


def depth_of_ground(R_wc: np.ndarray) -> np.ndarray:
    """z-depth (H, W) of the plane z = 0 seen from HEIGHT_M; NaN where a ray misses it."""
    d_w = CAMERA.rays.reshape(-1, 3) @ R_wc.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = HEIGHT_M / -d_w[:, 2]
    s[(d_w[:, 2] >= -1e-6) | (s > 3.0)] = np.nan
    return s.reshape(CAMERA.height, CAMERA.width).astype(np.float32)


def write_walk(path: Path, duration_s: float = 3.0, depth_hz: float = 15.0) -> MountCalibration:
    """Write the recording (and ``<stem>.mount.yaml`` beside it); return the mount."""
    from vdga.io import RecordingWriter, write_mount

    mount = MountCalibration.from_rotation(R_CAM_IMU, camera=CAMERA)
    R_sc = R_CAM_IMU.inv().as_matrix()
    events = []
    for k in range(int(duration_s * depth_hz)):
        events.append((T0_NS + int(k * 1e9 / depth_hz), 1, "depth"))
    for k in range(int(duration_s * 100)):
        events.append((T0_NS + k * 10_000_000, 0, "imu"))
    events.sort()
    with RecordingWriter(path) as w:
        w.write_camera_info(T0_NS, CAMERA)
        for t_ns, _, kind in events:
            t_s = (t_ns - T0_NS) / 1e9
            R_wc = R_world_cam(t_s)
            if kind == "depth":
                w.write_depth(t_ns, depth_of_ground(R_wc), encoding="32FC1")
                w.write_intensity(t_ns, np.full((CAMERA.height, CAMERA.width), 100, np.uint8))
                T = np.eye(4)
                T[:3, :3] = R_wc
                T[2, 3] = HEIGHT_M
                w.write_truth_camera_pose(t_ns, T)
            else:
                q = Rotation.from_matrix(R_wc @ np.linalg.inv(R_sc)).as_quat()
                w.write_imu(t_ns, q, np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, 9.81]))
                loaded = (t_s % STRIDE_S) < 0.6 and t_s >= 0.2
                w.write_heel_pressure(t_ns, 3.0 if loaded else 0.2)
    write_mount(path.with_name(path.stem + ".mount.yaml"), mount)
    return mount

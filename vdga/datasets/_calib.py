"""Calibration sources: Bouguet's left checkerboard images, the alzuhiri ArUco-pose + IMU log."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.datasets._common import (
    DatasetError,
    check_finite,
    check_shape,
    imread,
    loadmat,
    need_file,
    source_dir,
)
from vdga.geometry import CheckerboardTarget, PinholeCamera

__all__ = ["CamImuLog", "CheckerboardImages", "load_alzuhiri_camimu", "load_bouguet_left"]

_BOUGUET_FILES = tuple(f"left{i:02d}.jpg" for i in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 15))
#: The README's board: 9 x 6 inner corners, 30 mm squares.
BOUGUET_TARGET = CheckerboardTarget(cols=9, rows=6, col_spacing_m=0.03, row_spacing_m=0.03)


@dataclass(frozen=True)
class CheckerboardImages:
    """Checkerboard views with the source's published calibration.

    Attributes
    ----------
    names : tuple of str
        File names (``left01.jpg`` ...).
    bouguet_index : tuple of int
        Bouguet's image number of each file (``left15.jpg`` is his image 14).
    images : ndarray, shape (N, H, W), uint8
        Grayscale images.
    target : CheckerboardTarget
        9 x 6 inner corners, 0.03 m.
    reference_camera : PinholeCamera
        Bouguet's stereo calibration, left camera, "after optimization" (rounded): f 533.5,
        cc (341.6, 235.2), kc (-0.288, 0.097, 0.001, -0.0003, 0).
    T_cam_board_mm : dict of int -> ndarray (4, 4)
        Bouguet's individual calibration's board poses by his image number (millimetres).
    reference : dict
        ``reference.json`` as published with the data.
    """

    names: tuple[str, ...]
    bouguet_index: tuple[int, ...]
    images: np.ndarray
    target: CheckerboardTarget
    reference_camera: PinholeCamera
    T_cam_board_mm: dict
    reference: dict


def load_bouguet_left(root: str | Path | None = None) -> CheckerboardImages:
    """The 13 Bouguet / OpenCV left images (640x480 grayscale) and ``reference.json``.

    Raises
    ------
    DatasetError
        A missing or undecodable image, an image not 640x480, a ``reference.json`` without
        the published blocks.
    """
    import cv2

    folder = source_dir("bouguet_left", root)
    ref_path = need_file(folder, "reference.json")
    try:
        ref = json.loads(ref_path.read_text())
        left = ref["bouguet_stereo_after_optimization_rounded"]["left"]
        fc, cc, kc = left["fc"], left["cc"], left["kc"]
        ext = ref["bouguet_left_individual_calibration"]["extrinsics_T_cam_board_mm"]
        poses = {int(k): np.asarray(v, dtype=float) for k, v in ext.items()}
    except (ValueError, KeyError, TypeError) as exc:
        raise DatasetError(ref_path, f"not the published reference blocks ({exc!r})") from None
    for k, T in poses.items():
        check_shape(ref_path, f"extrinsics of image {k}", T, (4, 4))
    images = np.stack([
        check_shape(p, "image", imread(p, cv2.IMREAD_GRAYSCALE, "image"), (480, 640))
        for p in (need_file(folder, n) for n in _BOUGUET_FILES)
    ])  # fmt: skip
    index = tuple(14 if n == "left15.jpg" else int(n[4:6]) for n in _BOUGUET_FILES)
    cam = PinholeCamera(640, 480, fc[0], fc[1], cc[0], cc[1], tuple(float(x) for x in kc))
    return CheckerboardImages(_BOUGUET_FILES, index, images, BOUGUET_TARGET, cam, poses, ref)


@dataclass(frozen=True)
class CamImuLog:
    """The alzuhiri camera (ArUco board poses) + IMU log.

    Attributes
    ----------
    imu_stamp_ns : ndarray, shape (M,), int64
        IMU log time: nanoseconds since midnight of the (unknown) day, from the CSV's
        ``hh:mm:ss`` and ``nsec`` columns.
    gyro_rad_s : ndarray, shape (M, 3)
        Angular velocity, IMU frame S, rad/s (the log has deg/s).
    linear_accel_m_s2 : ndarray, shape (M, 3)
        Acceleration with gravity removed (the IMU's fusion output), frame S, m/s^2.
    euler_deg : ndarray, shape (M, 3)
        Heading, roll, pitch as logged, degrees.
    quat_xyzw : ndarray, shape (M, 4)
        The fused orientation as logged (w x y z columns reordered), not normalised:
        quantised to 0.01 with a few rows far from unit norm (see ``quat_ok``).
    cam_frame : ndarray, shape (K,), int
        Camera frame number of each board pose, 0..K-1 (15 fps).
    cam_rate_hz : float
        15.
    R_cam_board : Rotation, length K
        Board orientation in the camera frame (OpenCV ``rvec``; X_cam = R X_board + t).
    t_cam_board_m : ndarray, shape (K, 3)
        Board origin in the camera frame, metres (the file's ``tvecs`` are centimetres).
    K_fisheye : ndarray (3, 3), D_fisheye : ndarray (4,)
        ``cv2.fisheye`` calibration of the camera.
    K_undistorted : ndarray (3, 3)
        Pinhole matrix of the undistorted images the poses were estimated on (``Knew``).
    """

    imu_stamp_ns: np.ndarray
    gyro_rad_s: np.ndarray
    linear_accel_m_s2: np.ndarray
    euler_deg: np.ndarray
    quat_xyzw: np.ndarray
    cam_frame: np.ndarray
    cam_rate_hz: float
    R_cam_board: Rotation
    t_cam_board_m: np.ndarray
    K_fisheye: np.ndarray
    D_fisheye: np.ndarray
    K_undistorted: np.ndarray

    @property
    def quat_ok(self) -> np.ndarray:
        """Rows (M,) whose logged quaternion is within 5 % of unit norm."""
        return np.abs(np.linalg.norm(self.quat_xyzw, axis=1) - 1.0) < 0.05

    @property
    def cam_time_s(self) -> np.ndarray:
        """Camera time of each pose, ``frame / 15`` s (the camera's own clock)."""
        return self.cam_frame / self.cam_rate_hz

    @property
    def T_board_cam(self) -> np.ndarray:
        """Camera poses in the (static) board frame, (K, 4, 4), metres: T_world_cam with the
        board as the world."""
        R = self.R_cam_board.inv()
        T = np.tile(np.eye(4), (len(R), 1, 1))
        T[:, :3, :3] = R.as_matrix()
        T[:, :3, 3] = -R.apply(self.t_cam_board_m)
        return T


def _read_imu_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    lines = path.read_text().splitlines()
    if not lines or not lines[0].startswith("timestamp,nsec,gyrx"):
        raise DatasetError(path, "expected the header 'timestamp,nsec,gyrx(dps),...'")
    stamps, vals = [], []
    for i, ln in enumerate(lines[1:], start=2):
        parts = [p.strip() for p in ln.split(",")]
        try:
            if len(parts) != 15:
                raise ValueError(f"{len(parts)} columns, expected 15")
            h, m, s = (int(x) for x in parts[0].split(":"))
            stamps.append(((h * 60 + m) * 60 + s) * 1_000_000_000 + int(parts[1]))
            vals.append([float(x) for x in parts[2:]])
        except ValueError as exc:
            raise DatasetError(path, f"line {i}: {exc}") from None
    return np.asarray(stamps, dtype=np.int64), np.asarray(vals, dtype=np.float64)


def load_alzuhiri_camimu(root: str | Path | None = None) -> CamImuLog:
    """``imucam_log_final_cal.csv`` (IMU, ~15 Hz), ``orient.mat`` (648 board poses, cm) and
    ``fisheycal_Demo.npz`` / ``Calresults.mat`` (camera calibration).

    Raises
    ------
    DatasetError
        A missing file, a CSV row that is not 15 columns of numbers after the time string,
        IMU stamps not increasing, pose arrays of the wrong shape or not finite.
    """
    folder = source_dir("alzuhiri_camimu", root)
    csv = need_file(folder, "imucam_log_final_cal.csv")
    stamp, v = _read_imu_csv(csv)
    if stamp.size < 2 or np.any(np.diff(stamp) <= 0):
        raise DatasetError(csv, "IMU time stamps must increase row by row")
    orient = need_file(folder, "orient.mat")
    d = loadmat(orient, "rvecs", "tvecs")
    rv = check_shape(orient, "rvecs", d["rvecs"], (None, 3, 1))[:, :, 0]
    tv = check_shape(orient, "tvecs", d["tvecs"], (rv.shape[0], 3, 1))[:, :, 0]
    check_finite(orient, "rvecs/tvecs", np.concatenate([rv, tv]))
    npz = need_file(folder, "fisheycal_Demo.npz")
    try:
        with np.load(npz, allow_pickle=False) as f:
            K, D = np.asarray(f["K"], float), np.asarray(f["D"], float).ravel()
    except (ValueError, KeyError, OSError) as exc:
        raise DatasetError(npz, f"expected arrays K (3x3) and D (4) ({exc})") from None
    check_shape(npz, "K", K, (3, 3))
    check_shape(npz, "D", D, (4,))
    cal = need_file(folder, "Calresults.mat")
    Knew = check_shape(cal, "Knew", np.asarray(loadmat(cal, "Knew")["Knew"], float), (3, 3))
    return CamImuLog(
        imu_stamp_ns=stamp,
        gyro_rad_s=np.radians(v[:, 0:3]),
        linear_accel_m_s2=v[:, 3:6],
        euler_deg=v[:, 6:9],
        quat_xyzw=v[:, [10, 11, 12, 9]],
        cam_frame=np.arange(rv.shape[0]),
        cam_rate_hz=15.0,
        R_cam_board=Rotation.from_rotvec(rv),
        t_cam_board_m=tv / 100.0,
        K_fisheye=K,
        D_fisheye=D,
        K_undistorted=Knew,
    )

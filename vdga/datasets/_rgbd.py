"""Real RGB-D frames: slambook2's dining room (5 frames with poses) and one TUM Kinect frame."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdga.datasets._common import (
    DatasetError,
    check_finite,
    check_shape,
    imread,
    loadtxt,
    need_file,
    source_dir,
)
from vdga.geometry import PinholeCamera

__all__ = ["RgbdFrames", "load_slambook2_rgbd", "load_tum_depth"]

#: slambook2 ``ch5/rgbd/joinMap.cpp``: fx, fy, cx, cy and depthScale (per metre).
SLAMBOOK2_CAMERA = PinholeCamera(640, 480, 518.0, 519.0, 325.5, 253.5)
SLAMBOOK2_DEPTH_PER_M = 1000.0
#: Open3D's PrimeSenseDefault = TUM's "focalLength 525, centre 319.5, 239.5"; depth / 5000 m.
TUM_CAMERA = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)
TUM_DEPTH_PER_M = 5000.0


@dataclass(frozen=True)
class RgbdFrames:
    """Registered depth + colour frames of one source.

    Attributes
    ----------
    names : tuple of str
        Frame names (file stems).
    depth_raw : ndarray, shape (N, H, W), uint16
        Depth as stored, ``depth_units_per_m`` per metre; 0 = no measurement.
    depth_units_per_m : float
        1000 (slambook2, millimetres) or 5000 (TUM).
    color_bgr : ndarray, shape (N, H, W, 3), uint8
        Colour registered 1:1 to the depth (OpenCV's BGR order).
    camera : PinholeCamera
        Intrinsics the source publishes (no distortion), optical frame C.
    T_world_cam : ndarray, shape (N, 4, 4) or None
        The source's camera poses (C into its world frame, metres); None when it has none.
    """

    names: tuple[str, ...]
    depth_raw: np.ndarray
    depth_units_per_m: float
    color_bgr: np.ndarray
    camera: PinholeCamera
    T_world_cam: np.ndarray | None

    def __len__(self) -> int:
        return len(self.names)

    @property
    def depth_m(self) -> np.ndarray:
        """Depth in metres, float32, shape (N, H, W), NaN where there is no measurement."""
        d = self.depth_raw.astype(np.float32) / np.float32(self.depth_units_per_m)
        d[self.depth_raw == 0] = np.nan
        return d


def _depth(path: Path, shape: tuple[int, int]) -> np.ndarray:
    import cv2

    d = imread(path, cv2.IMREAD_UNCHANGED, "depth image")
    if d.dtype != np.uint16:
        raise DatasetError(path, f"depth image: expected 16-bit, got {d.dtype}")
    return check_shape(path, "depth image", d, shape)


def _color(path: Path, shape: tuple[int, int]) -> np.ndarray:
    import cv2

    c = imread(path, cv2.IMREAD_COLOR, "colour image")
    return check_shape(path, "colour image", c, (*shape, 3))


def poses_from_tum_rows(path: Path, rows: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T from rows ``tx ty tz qx qy qz qw`` (quaternions must be unit within 1e-3)."""
    from scipy.spatial.transform import Rotation

    check_finite(path, "poses", rows)
    norm = np.linalg.norm(rows[:, 3:7], axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
    if bad.size:
        raise DatasetError(
            path, f"line {bad[0] + 1}: quaternion norm {norm[bad[0]]:.4f}, expected 1 (qx qy qz qw)"
        )
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = Rotation.from_quat(rows[:, 3:7]).as_matrix()
    T[:, :3, 3] = rows[:, :3]
    return T


def load_slambook2_rgbd(root: str | Path | None = None) -> RgbdFrames:
    """The 5 slambook2 dining-room frames (``depth/{1..5}.pgm``, ``color/{1..5}.png``,
    ``pose.txt`` = T_W_C as ``tx ty tz qx qy qz qw``), with the intrinsics of ``joinMap.cpp``.

    Parameters
    ----------
    root : path, optional
        The data root or the ``slambook2_rgbd`` folder (default :func:`shared_data_dir`).

    Raises
    ------
    DatasetError
        A missing or undecodable file, a depth image that is not 640x480 16-bit, a pose file
        that is not 5 rows of 7 numbers with unit quaternions.
    """
    folder = source_dir("slambook2_rgbd", root)
    pose_path = need_file(folder, "pose.txt")
    rows = check_shape(pose_path, "pose.txt", loadtxt(pose_path, "pose.txt"), (5, 7))
    shape = (SLAMBOOK2_CAMERA.height, SLAMBOOK2_CAMERA.width)
    names = tuple(str(i) for i in range(1, 6))
    depth = np.stack([_depth(need_file(folder, f"depth/{n}.pgm"), shape) for n in names])
    color = np.stack([_color(need_file(folder, f"color/{n}.png"), shape) for n in names])
    return RgbdFrames(
        names, depth, SLAMBOOK2_DEPTH_PER_M, color, SLAMBOOK2_CAMERA,
        poses_from_tum_rows(pose_path, rows),
    )  # fmt: skip


def load_tum_depth(root: str | Path | None = None) -> RgbdFrames:
    """The one TUM RGB-D Kinect frame (``TUM_depth.png``, value / 5000 = metres;
    ``TUM_color.png``), with TUM's default intrinsics (525, 525, 319.5, 239.5); no pose.

    Raises
    ------
    DatasetError
        A missing or undecodable file, or images that are not 640x480 (depth 16-bit).
    """
    folder = source_dir("tum_depth", root)
    shape = (TUM_CAMERA.height, TUM_CAMERA.width)
    depth = _depth(need_file(folder, "TUM_depth.png"), shape)[None]
    color = _color(need_file(folder, "TUM_color.png"), shape)[None]
    return RgbdFrames(("TUM",), depth, TUM_DEPTH_PER_M, color, TUM_CAMERA, None)

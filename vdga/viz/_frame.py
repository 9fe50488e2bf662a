"""The 3-D views of one depth frame's ground result (``vdga process``, ``view`` and ``live``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from vdga.conventions import FrameStatus
from vdga.viz._base import Visualizer

__all__ = ["log_ground_frame"]


def log_ground_frame(
    viz: Visualizer, frame: Any, row: Any, R_WC: np.ndarray | None, estimator: Any = None
) -> None:
    """Log a depth frame and its ground estimate: camera pose and plane patch (when the
    orientation is known), depth image, cloud with its inliers (when the estimator ran).

    Parameters
    ----------
    viz : Visualizer
    frame : vdga.records.DepthFrame
        ``stamp_ns`` and ``depth_m``.
    row : vdga.ground.GroundRow or None
        The frame's ground result (None: the ground was not estimated; only the depth image
        and, with ``R_WC``, the pose at height 0 are logged).
    R_WC : ndarray, shape (3, 3), or None
        The camera's estimated world orientation (from the IMU through the mount; NaN or None:
        unknown). Never the simulator's truth: that is a trajectory of its own.
    estimator : vdga.ground.NormalRansacGround, optional
        Gives the last frame's cloud (``points_c_``) and ``inlier_mask_``.
    """
    stamp = frame.stamp_ns
    if R_WC is not None and np.isfinite(R_WC[0, 0]):
        ok = row is not None and row.status == FrameStatus.OK
        h = row.height_m if row is not None else float("nan")
        T = np.eye(4)
        T[:3, :3] = R_WC
        # No odometry here: the camera sits at its height above the origin.
        T[2, 3] = h if ok else 0.0
        viz.log_camera_pose(stamp, T)
        viz.log_plane(stamp, row.normal_w if row is not None else np.full(3, np.nan), h, T)
    viz.log_depth(stamp, frame.depth_m)
    if row is not None and row.plane is not None and estimator is not None:
        viz.log_cloud(stamp, estimator.points_c_, estimator.inlier_mask_)

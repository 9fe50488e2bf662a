"""The visualiser protocol and the null visualiser (same methods, does nothing).

A processing loop takes any :class:`Visualizer` and calls it unconditionally; passing a
:class:`NullVisualizer` turns visualisation off without a branch in the loop.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from vdga.geometry import PinholeCamera

__all__ = ["NullVisualizer", "Visualizer"]


@runtime_checkable
class Visualizer(Protocol):
    """What a processing loop may log. See :class:`vdga.viz.RerunVisualizer` for the units."""

    def log_camera(self, camera: PinholeCamera) -> None: ...
    def log_depth(self, stamp_ns: int, depth_m: np.ndarray) -> None: ...
    def log_intensity(self, stamp_ns: int, img: np.ndarray) -> None: ...
    def log_camera_pose(self, stamp_ns: int, T_world_cam: np.ndarray) -> None: ...
    def log_cloud(
        self, stamp_ns: int, points_c: np.ndarray, inlier_mask: np.ndarray | None = None
    ) -> None: ...
    def log_plane(
        self,
        stamp_ns: int,
        normal_w: np.ndarray,
        height_m: float,
        T_world_cam: np.ndarray,
    ) -> None: ...
    def log_imu(
        self,
        stamp_ns: np.ndarray,
        gyro: np.ndarray,
        accel: np.ndarray,
        quat_xyzw: np.ndarray | None = None,
    ) -> None: ...
    def log_fsr(
        self,
        stamp_ns: np.ndarray,
        voltage_v: np.ndarray,
        heel_strike_ns: np.ndarray | None = None,
    ) -> None: ...
    def log_phase(
        self,
        stamp_ns: np.ndarray,
        phase_ref: np.ndarray,
        phase_est: np.ndarray | None = None,
        phase_true: np.ndarray | None = None,
    ) -> None: ...
    def log_ground_series(
        self,
        stamp_ns: np.ndarray,
        incl_x_deg: np.ndarray,
        incl_y_deg: np.ndarray,
        height_m: np.ndarray,
    ) -> None: ...
    def log_trajectory(
        self,
        stamp_ns: np.ndarray,
        T_world_cam: np.ndarray,
        name: str = "odometry",
    ) -> None: ...
    def log_ground_map(self, stamp_ns: int, points_w: np.ndarray) -> None: ...
    def flush(self) -> None: ...
    def close(self) -> None: ...


class NullVisualizer:
    """A visualiser that logs nothing: the processing loop's "viz off" (same methods)."""

    def log_camera(self, camera: PinholeCamera) -> None:
        pass

    def log_depth(self, stamp_ns: int, depth_m: np.ndarray) -> None:
        pass

    def log_intensity(self, stamp_ns: int, img: np.ndarray) -> None:
        pass

    def log_camera_pose(self, stamp_ns: int, T_world_cam: np.ndarray) -> None:
        pass

    def log_cloud(
        self, stamp_ns: int, points_c: np.ndarray, inlier_mask: np.ndarray | None = None
    ) -> None:
        pass

    def log_plane(
        self,
        stamp_ns: int,
        normal_w: np.ndarray,
        height_m: float,
        T_world_cam: np.ndarray,
    ) -> None:
        pass

    def log_imu(
        self,
        stamp_ns: np.ndarray,
        gyro: np.ndarray,
        accel: np.ndarray,
        quat_xyzw: np.ndarray | None = None,
    ) -> None:
        pass

    def log_fsr(
        self,
        stamp_ns: np.ndarray,
        voltage_v: np.ndarray,
        heel_strike_ns: np.ndarray | None = None,
    ) -> None:
        pass

    def log_phase(
        self,
        stamp_ns: np.ndarray,
        phase_ref: np.ndarray,
        phase_est: np.ndarray | None = None,
        phase_true: np.ndarray | None = None,
    ) -> None:
        pass

    def log_ground_series(
        self,
        stamp_ns: np.ndarray,
        incl_x_deg: np.ndarray,
        incl_y_deg: np.ndarray,
        height_m: np.ndarray,
    ) -> None:
        pass

    def log_trajectory(
        self,
        stamp_ns: np.ndarray,
        T_world_cam: np.ndarray,
        name: str = "odometry",
    ) -> None:
        pass

    def log_ground_map(self, stamp_ns: int, points_w: np.ndarray) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> NullVisualizer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""Frame, time and naming conventions of vdga (DESIGN.md, "Frames, rotations, time").

This is the one module that states them; every other module refers here.

Frames
------
- ``W`` world: ENU (x east, y north, z up), the frame of ``sensor_msgs/Imu`` orientation.
- ``C`` camera: ROS optical frame (x right, y down, z forward).
- ``S`` IMU sensor: the sensor's own axes. ``/imu`` orientation is ``R_WS``.
- The dissertation's camera axes (x up, y right, z forward) differ from ``C``; convert with
  :data:`R_C_THESISCAM` once at the boundary.

Transforms
----------
``T_a_b`` (4x4) maps points from frame b into frame a: ``p_a = T_a_b @ p_b`` (Kalibr naming).
``R_a_b`` is its rotation. Quaternions on the wire and in files are ``(x, y, z, w)``; in code use
:class:`scipy.spatial.transform.Rotation`.

Time
----
int64 nanoseconds on the wire (``stamp_ns``), float seconds inside computations. Camera-IMU
offset as in Kalibr: an instant stamped ``t_cam`` by the camera is stamped
``t_imu = t_cam + timeshift_cam_imu`` by the IMU.

Ground plane
------------
A plane is a unit normal ``n`` pointing from the ground toward the camera and the camera's
perpendicular distance ``h >= 0``: ``n_C . x + h = 0`` for points x on the plane (camera frame).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "GAIT_COLUMNS",
    "GRAVITY_M_S2",
    "GROUND_COLUMNS",
    "MAX_ACCEL_BIAS_M_S2",
    "NS_PER_S",
    "R_C_THESISCAM",
    "FrameStatus",
    "ns_to_s",
    "s_to_ns",
]

NS_PER_S = 1_000_000_000
GRAVITY_M_S2 = 9.80665

#: Largest accelerometer bias (any axis, m/s^2) vdga accepts: beyond it the number is a unit
#: mistake (mg, g) or a wrong recording, not a MEMS offset. Files, config and estimators share it.
MAX_ACCEL_BIAS_M_S2 = 2.0

#: Rotation from the dissertation's camera axes (x up, y right, z forward) to the ROS optical
#: frame C (x right, y down, z forward): x_C = y_thesis, y_C = -x_thesis, z_C = z_thesis.
R_C_THESISCAM = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


class FrameStatus:
    """Status of one depth frame's ground estimate (``status`` column of ground.csv)."""

    OK = "ok"
    NO_PLANE = "no_plane"
    INVALID_FRAME = "invalid_frame"
    ALL = (OK, NO_PLANE, INVALID_FRAME)


#: Columns of ``ground.csv`` (DESIGN.md, "Processing outputs"), in order.
GROUND_COLUMNS = (
    "t", "stamp_ns", "status", "nx", "ny", "nz", "height", "incl_x_deg", "incl_y_deg",
    "inliers", "inlier_ratio", "ms",
)  # fmt: skip

#: Columns of ``gait.csv``, in order.
GAIT_COLUMNS = ("t", "stamp_ns", "voltage", "heel_strike", "phase_ref", "phase")


def ns_to_s(stamp_ns: np.ndarray | int, t0_ns: int = 0) -> np.ndarray | float:
    """Nanosecond stamps to float seconds since ``t0_ns``, subtracting in integers first.

    Subtracting before the float conversion keeps sub-microsecond precision for stamps of
    the epoch's magnitude (1.7e18 ns), which float64 alone would not.
    """
    return (np.asarray(stamp_ns, dtype=np.int64) - np.int64(t0_ns)) / NS_PER_S


def s_to_ns(t_s: np.ndarray | float) -> np.ndarray | int:
    """Float seconds to int64 nanoseconds (rounded to the nearest nanosecond)."""
    out = np.rint(np.asarray(t_s, dtype=np.float64) * NS_PER_S).astype(np.int64)
    return int(out) if out.ndim == 0 else out

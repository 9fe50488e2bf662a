"""Whole-recording series (IMU, ground truth): small enough to hold in memory."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["ImuSeries", "StampedArray", "TruthSeries"]


class StampedArray(NamedTuple):
    """A stamped series; unpacks as ``stamp_ns, values = series``.

    Attributes
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Nanosecond stamps in log-time order (header stamp for stamped messages).
    values : ndarray, shape (N, ...)
        The values, one row per stamp.
    """

    stamp_ns: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class ImuSeries:
    """All ``/imu`` samples of a recording, in log-time order (duplicates and out-of-order
    header stamps are kept, never dropped; NaN/inf values are kept as read).

    Attributes
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Header stamps, IMU clock, nanoseconds.
    quat_xyzw : ndarray, shape (N, 4), float64
        Orientation R_WS (frame S into world W, ENU), scalar last.
    gyro_rad_s : ndarray, shape (N, 3), float64
        Angular velocity in frame S, rad/s.
    accel_m_s2 : ndarray, shape (N, 3), float64
        Specific force in frame S, m/s^2.
    """

    stamp_ns: np.ndarray
    quat_xyzw: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def finite(self) -> np.ndarray:
        """Mask (N,) of samples whose orientation, gyro and accel are all finite."""
        return (
            np.isfinite(self.quat_xyzw).all(axis=1)
            & np.isfinite(self.gyro_rad_s).all(axis=1)
            & np.isfinite(self.accel_m_s2).all(axis=1)
        )


@dataclass(frozen=True)
class TruthSeries:
    """Ground truth of a simulator recording (DESIGN.md ``/truth/...``); ``None`` when absent.

    Attributes
    ----------
    camera_pose : StampedArray or None
        ``(stamp_ns (N,), T_world_cam (N, 4, 4))`` at depth stamps.
    imu_pose : StampedArray or None
        ``(stamp_ns (N,), T_world_imu (N, 4, 4))`` at IMU stamps.
    gait_phase : StampedArray or None
        ``(stamp_ns (N,), phase (N,))`` in [0, 1).
    heel_strike_ns : ndarray, shape (M,), int64, or None
        Instants of true heel contact.
    ground_plane : StampedArray or None
        ``(stamp_ns (N,), abcd (N, 4))``: world plane, (a, b, c) the up normal.
    ground_visible : StampedArray or None
        ``(stamp_ns (N,), visible (N,) bool)``.
    """

    camera_pose: StampedArray | None = None
    imu_pose: StampedArray | None = None
    gait_phase: StampedArray | None = None
    heel_strike_ns: np.ndarray | None = None
    ground_plane: StampedArray | None = None
    ground_visible: StampedArray | None = None

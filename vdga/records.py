"""Typed records of a recording's streams (no I/O here, so algorithms may use them too).

Every record carries ``stamp_ns`` (int64 nanoseconds: the message's ``header.stamp`` or, for
unstamped messages, the bag's log time) and arrays with units in their names.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from vdga.geometry import PinholeCamera

__all__ = [
    "CameraInfo",
    "DepthFrame",
    "HeelPressureSample",
    "ImuSample",
    "IntensityFrame",
    "Record",
    "StreamKind",
    "TopicMap",
]


class StreamKind(str, Enum):
    """The streams of a recording, by role (DESIGN.md "Recordings")."""

    DEPTH = "depth"
    CAM_INFO = "cam_info"
    INTENSITY = "intensity"
    IMU = "imu"
    HEEL_PRESSURE = "heel_pressure"


@dataclass(frozen=True)
class TopicMap:
    """Topic name of each stream; defaults are those of the original device."""

    depth: str = "/depth"
    cam_info: str = "/cam_info"
    intensity: str = "/intensity"
    imu: str = "/imu"
    heel_pressure: str = "/heel_pressure"

    def topic(self, kind: StreamKind) -> str:
        return getattr(self, kind.value)

    def kind_of(self, topic: str) -> StreamKind | None:
        for kind in StreamKind:
            if self.topic(kind) == topic:
                return kind
        return None

    def with_overrides(self, overrides: dict[str, str]) -> TopicMap:
        """A copy with ``{"depth": "/camera/depth/image_raw", ...}`` applied."""
        from dataclasses import replace

        from vdga._errors import ConfigError

        unknown = set(overrides) - {k.value for k in StreamKind}
        if unknown:
            raise ConfigError(
                f"unknown stream name(s) {sorted(unknown)} in topic map; "
                f"expected some of {[k.value for k in StreamKind]}"
            )
        return replace(self, **overrides)


@dataclass(frozen=True, slots=True)
class DepthFrame:
    """One depth image.

    Attributes
    ----------
    stamp_ns : int
        Camera time (header stamp), nanoseconds.
    depth_m : ndarray, shape (H, W), float32
        z-depth in metres along the optical axis of frame C; invalid pixels are NaN (0 and
        NaN on the wire both become NaN).
    """

    stamp_ns: int
    depth_m: np.ndarray


@dataclass(frozen=True, slots=True)
class IntensityFrame:
    """One amplitude image, shape (H, W), uint8 (mono8) or uint16 (mono16)."""

    stamp_ns: int
    intensity: np.ndarray


@dataclass(frozen=True, slots=True)
class CameraInfo:
    """Intrinsics from ``sensor_msgs/CameraInfo`` (plumb_bob), at ``stamp_ns``."""

    stamp_ns: int
    camera: PinholeCamera


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One ``sensor_msgs/Imu`` message.

    Attributes
    ----------
    quat_xyzw : ndarray, shape (4,)
        Orientation R_WS (IMU frame S into world W, ENU), scalar last.
    gyro_rad_s : ndarray, shape (3,)
        Angular velocity in frame S, rad/s.
    accel_m_s2 : ndarray, shape (3,)
        Specific force in frame S, m/s^2 (reads +9.81 up when at rest).
    """

    stamp_ns: int
    quat_xyzw: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray


@dataclass(frozen=True, slots=True)
class HeelPressureSample:
    """FSR divider voltage in volts; ``stamp_ns`` is the bag's log time."""

    stamp_ns: int
    voltage_v: float


Record = DepthFrame | IntensityFrame | CameraInfo | ImuSample | HeelPressureSample

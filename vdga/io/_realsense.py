"""Intel RealSense (D435i-class: depth + infrared + gyro/accel) as a live source.

pyrealsense2 is the optional extra ``realsense`` (``pip install 'vdga[realsense]'``), imported
only when this source is entered. Everything that turns the SDK's frames into vdga records is
plain code over duck-typed frame objects, so it is tested without a device.

The D435i has no orientation fusion: its ``ImuSample.quat_xyzw`` is NaN, so frames are fitted
without the IMU's gravity prior and no world-frame normals are produced (the mount's rotation
from the device's depth-to-accel extrinsics is still read, for later use).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from vdga._errors import InputError
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.records import DepthFrame, ImuSample, IntensityFrame, Record

__all__ = [
    "ImuPairer",
    "RealSenseSource",
    "camera_from_intrinsics",
    "depth_to_m",
    "import_pyrealsense2",
]

_NAN_QUAT = np.full(4, np.nan)


def import_pyrealsense2() -> Any:
    """The pyrealsense2 module, or an InputError naming the extra that provides it."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise InputError(
            "--source realsense needs pyrealsense2, the optional extra 'realsense': "
            "pip install 'vdga[realsense]'"
        ) from exc
    return rs


def camera_from_intrinsics(intr: Any) -> PinholeCamera:
    """A :class:`PinholeCamera` from ``rs.intrinsics`` (width, height, fx, fy, ppx, ppy, coeffs).

    RealSense's Brown-Conrady coefficients are OpenCV's (k1, k2, p1, p2, k3).
    """
    coeffs = tuple(float(c) for c in getattr(intr, "coeffs", ()) or ()) or (0.0,) * 5
    return PinholeCamera(
        int(intr.width), int(intr.height), float(intr.fx), float(intr.fy),
        float(intr.ppx), float(intr.ppy), coeffs[:5],
    )  # fmt: skip


def depth_to_m(z16: np.ndarray, depth_scale_m: float) -> np.ndarray:
    """Z16 depth units to float32 metres; 0 (no return) becomes NaN.

    Parameters
    ----------
    z16 : ndarray, shape (H, W), uint16
    depth_scale_m : float
        Metres per unit (the depth sensor's ``get_depth_scale()``, 0.001 on a D435i).
    """
    z = np.asarray(z16)
    if z.ndim != 2 or z.dtype != np.uint16:
        raise InputError(f"RealSense depth must be (H, W) uint16, got {z.dtype} {z.shape}")
    if not depth_scale_m > 0:
        raise InputError(f"depth scale must be > 0 m/unit, got {depth_scale_m}")
    d = z.astype(np.float32) * np.float32(depth_scale_m)
    d[z == 0] = np.nan
    return d


class ImuPairer:
    """Merge the separate gyro and accel streams into :class:`ImuSample` records.

    Each gyro sample is paired with the newest accel sample seen (the D435i's accel runs at
    63-250 Hz, its gyro at 200-400 Hz); gyro samples before the first accel are held back.
    """

    def __init__(self) -> None:
        self._accel: np.ndarray | None = None

    def accel(self, xyz: np.ndarray) -> None:
        self._accel = np.asarray(xyz, dtype=np.float64).reshape(3)

    def gyro(self, stamp_ns: int, xyz: np.ndarray) -> ImuSample | None:
        if self._accel is None:
            return None
        return ImuSample(int(stamp_ns), _NAN_QUAT.copy(),
                         np.asarray(xyz, dtype=np.float64).reshape(3), self._accel.copy())  # fmt: skip


def _ms_to_ns(ms: float) -> int:
    return round(float(ms) * 1e6)


def frameset_to_records(
    frames: Any, rs: Any, depth_scale_m: float, imu: ImuPairer
) -> Iterator[Record]:
    """Records from one RealSense frameset (depth, infrared, motion frames), stamps in ns."""
    for f in frames:
        kind = f.get_profile().stream_type()
        stamp = _ms_to_ns(f.get_timestamp())
        if kind == rs.stream.depth:
            yield DepthFrame(stamp, depth_to_m(np.asanyarray(f.get_data()), depth_scale_m))
        elif kind == rs.stream.infrared:
            yield IntensityFrame(stamp, np.asanyarray(f.get_data()).copy())
        elif kind == rs.stream.accel:
            d = f.as_motion_frame().get_motion_data()
            imu.accel(np.array([d.x, d.y, d.z]))
        elif kind == rs.stream.gyro:
            d = f.as_motion_frame().get_motion_data()
            sample = imu.gyro(stamp, np.array([d.x, d.y, d.z]))
            if sample is not None:
                yield sample


class RealSenseSource:
    """A RealSense camera as a live source (``vdga live --source realsense``).

    Parameters
    ----------
    width, height, fps : int
        Depth/infrared stream mode (the D435i's smallest, 424 x 240 at 30 fps, by default).
    mount : MountCalibration, optional
        Overrides the device's depth-to-accel extrinsics.
    """

    def __init__(
        self,
        *,
        width: int = 424,
        height: int = 240,
        fps: int = 30,
        mount: MountCalibration | None = None,
    ) -> None:
        self.width, self.height, self.fps = width, height, fps
        self.name = "realsense"
        self.mount = mount
        self.camera: PinholeCamera | None = None
        self.series: dict[str, Any] = {}
        self._pipe = None

    def __enter__(self) -> RealSenseSource:
        rs = import_pyrealsense2()
        self._rs = rs
        if len(rs.context().query_devices()) == 0:
            raise InputError("--source realsense: no RealSense device connected")
        pipe = rs.pipeline()
        cfg = rs.config()
        cfg.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, self.fps)
        cfg.enable_stream(rs.stream.infrared, 1, self.width, self.height, rs.format.y8, self.fps)
        cfg.enable_stream(rs.stream.gyro)
        cfg.enable_stream(rs.stream.accel)
        try:
            profile = pipe.start(cfg)
        except RuntimeError as exc:  # the SDK's error for an unsupported mode or busy device
            raise InputError(f"--source realsense: cannot start the camera ({exc})") from exc
        self._pipe = pipe
        self._scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        depth_profile = profile.get_stream(rs.stream.depth).as_video_stream_profile()
        self.camera = camera_from_intrinsics(depth_profile.get_intrinsics())
        if self.mount is None:
            ext = depth_profile.get_extrinsics_to(profile.get_stream(rs.stream.accel))
            T = np.eye(4)
            # rs.extrinsics maps depth-frame points into the accel frame (T_imu_cam),
            # rotation stored column-major.
            T[:3, :3] = np.asarray(ext.rotation, dtype=np.float64).reshape(3, 3).T
            T[:3, 3] = ext.translation
            self.mount = MountCalibration(np.linalg.inv(T), 0.0, self.camera)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pipe is not None:
            self._pipe.stop()
            self._pipe = None

    def records(self) -> Iterator[Record]:
        imu = ImuPairer()
        while self._pipe is not None:
            frames = self._pipe.wait_for_frames()
            yield from frameset_to_records(frames, self._rs, self._scale, imu)

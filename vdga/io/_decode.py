"""Message -> record decoding (numpy views on the message buffers; no per-pixel Python)."""

from __future__ import annotations

from typing import Any

import numpy as np

from vdga._errors import RecordingError
from vdga.geometry import PinholeCamera

__all__ = [
    "DEPTH_ENCODINGS",
    "INTENSITY_ENCODINGS",
    "decode_camera_info",
    "decode_depth",
    "decode_intensity",
    "header_ns",
]

#: Depth encodings and their (numpy dtype, metres per unit).
DEPTH_ENCODINGS: dict[str, tuple[str, float | None]] = {
    "16UC1": ("u2", 1000.0),
    "32FC1": ("f4", None),
}
#: Intensity encodings and their numpy dtype.
INTENSITY_ENCODINGS: dict[str, str] = {"mono8": "u1", "mono16": "u2"}

_DIST_MODELS = ("plumb_bob", "radtan", "")


def header_ns(msg: Any) -> int:
    """``header.stamp`` of a message as int nanoseconds."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def _pixels(msg: Any, dtype: str, path: object, topic: str, stamp_ns: int) -> np.ndarray:
    """The (H, W) pixel array of an Image message as a view on its buffer, native order."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    dt = np.dtype((">" if msg.is_bigendian else "<") + dtype)
    data = msg.data
    if h == 0 or w == 0:
        raise RecordingError(path, f"image at stamp {stamp_ns} ns has size {w}x{h}", topic=topic)
    if step < w * dt.itemsize or len(data) < h * step:
        raise RecordingError(
            path,
            f"image at stamp {stamp_ns} ns is truncated: {len(data)} bytes for {w}x{h} "
            f"{msg.encoding} with step {step} (expected {h * step})",
            topic=topic,
        )
    buf = np.frombuffer(data, dtype=np.uint8, count=h * step)
    # Slice off row padding (step > width * itemsize) before viewing as the pixel type.
    img = buf.reshape(h, step)[:, : w * dt.itemsize]
    img = np.ascontiguousarray(img).view(dt) if step != w * dt.itemsize else img.view(dt)
    return img.reshape(h, w)


def decode_depth(msg: Any, path: object, topic: str, stamp_ns: int) -> np.ndarray:
    """Depth image message -> float32 (H, W) z-depth in metres, NaN where invalid.

    ``16UC1`` is millimetres (0 invalid), ``32FC1`` metres (0, NaN, inf and negatives
    invalid). The byte order follows ``is_bigendian``.

    Raises
    ------
    RecordingError
        On any other encoding, or a buffer shorter than ``height * step``.
    """
    spec = DEPTH_ENCODINGS.get(msg.encoding)
    if spec is None:
        raise RecordingError(
            path,
            f"depth image at stamp {stamp_ns} ns has encoding {msg.encoding!r}; "
            f"expected one of {sorted(DEPTH_ENCODINGS)} (16UC1 millimetres or 32FC1 metres)",
            topic=topic,
        )
    raw = _pixels(msg, spec[0], path, topic, stamp_ns)
    if spec[1] is not None:
        # One pass for cast + scale (float32 division: exact inverse of the writer's rounding).
        out = np.true_divide(raw, np.float32(spec[1]), dtype=np.float32)
        out[raw == 0] = np.nan
    else:
        out = raw.astype(np.float32)  # copy (the message buffer is read-only), native order
        with np.errstate(invalid="ignore"):
            out[~(out > 0) | np.isinf(out)] = np.nan
    return out


def decode_intensity(msg: Any, path: object, topic: str, stamp_ns: int) -> np.ndarray:
    """Amplitude image message -> (H, W) uint8 (mono8) or uint16 (mono16), native order."""
    dtype = INTENSITY_ENCODINGS.get(msg.encoding)
    if dtype is None:
        raise RecordingError(
            path,
            f"intensity image at stamp {stamp_ns} ns has encoding {msg.encoding!r}; "
            f"expected one of {sorted(INTENSITY_ENCODINGS)}",
            topic=topic,
        )
    raw = _pixels(msg, dtype, path, topic, stamp_ns)
    return raw.astype(raw.dtype.newbyteorder("="))


def decode_camera_info(msg: Any, path: object, topic: str) -> PinholeCamera:
    """``sensor_msgs/CameraInfo`` (ROS1 ``K``/``D`` or ROS2 ``k``/``d``) -> PinholeCamera.

    Raises
    ------
    RecordingError
        If the distortion model is not plumb_bob (radtan), D has not 0, 4 or 5 values, or K
        holds no usable intrinsics (e.g. an uncalibrated camera's all-zero K).
    """
    fields = msg.__dataclass_fields__
    K = np.asarray(msg.K if "K" in fields else msg.k, dtype=np.float64)
    D = np.asarray(msg.D if "D" in fields else msg.d, dtype=np.float64)
    model = str(msg.distortion_model)
    if model not in _DIST_MODELS:
        raise RecordingError(
            path, f"camera info has distortion model {model!r}; expected plumb_bob", topic=topic
        )
    if D.size not in (0, 4, 5):
        raise RecordingError(
            path,
            f"camera info has {D.size} distortion coefficients; expected 4 or 5 (plumb_bob)",
            topic=topic,
        )
    if (
        K.size != 9
        or not (K[0] > 0 and K[4] > 0)
        or not np.all(np.isfinite(K))
        or not np.all(np.isfinite(D))
    ):
        raise RecordingError(
            path, f"camera info has no usable intrinsics (K = {K.tolist()})", topic=topic
        )
    if int(msg.width) <= 0 or int(msg.height) <= 0:
        raise RecordingError(path, f"camera info has size {msg.width}x{msg.height}", topic=topic)
    return PinholeCamera.from_K(int(msg.width), int(msg.height), K, D.tolist())

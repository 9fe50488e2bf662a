"""Topic names: the device's defaults, truth topics, YAML topic maps and ``kind=/name`` parsing."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from vdga._errors import ConfigError
from vdga.records import StreamKind, TopicMap

__all__ = [
    "MSGTYPES",
    "TRUTH_MSGTYPES",
    "TRUTH_TOPICS",
    "load_topic_map",
    "parse_topic_overrides",
]

#: Message type of each stream (rosbags' normalised names, the same for ROS1 and ROS2).
MSGTYPES: dict[StreamKind, str] = {
    StreamKind.DEPTH: "sensor_msgs/msg/Image",
    StreamKind.CAM_INFO: "sensor_msgs/msg/CameraInfo",
    StreamKind.INTENSITY: "sensor_msgs/msg/Image",
    StreamKind.IMU: "sensor_msgs/msg/Imu",
    StreamKind.HEEL_PRESSURE: "std_msgs/msg/Float32",
}

#: Ground-truth topics of a simulator recording (DESIGN.md), by field of ``TruthSeries``.
TRUTH_TOPICS: dict[str, str] = {
    "camera_pose": "/truth/camera_pose",
    "imu_pose": "/truth/imu_pose",
    "gait_phase": "/truth/gait_phase",
    "heel_strike": "/truth/heel_strike",
    "ground_plane": "/truth/ground_plane",
    "ground_visible": "/truth/ground_visible",
}

TRUTH_MSGTYPES: dict[str, str] = {
    "camera_pose": "geometry_msgs/msg/PoseStamped",
    "imu_pose": "geometry_msgs/msg/PoseStamped",
    "gait_phase": "std_msgs/msg/Float64",
    "heel_strike": "std_msgs/msg/Header",
    "ground_plane": "shape_msgs/msg/Plane",
    "ground_visible": "std_msgs/msg/Bool",
}

_KINDS = [k.value for k in StreamKind]


def _check_topic(name: str, where: str) -> str:
    if not isinstance(name, str) or not name.startswith("/") or len(name) < 2:
        raise ConfigError(f"{where}: topic must be a name starting with '/', got {name!r}")
    return name


def parse_topic_overrides(items: Iterable[str], base: TopicMap | None = None) -> TopicMap:
    """A topic map from command-line items ``kind=/name`` (e.g. ``depth=/camera/depth``).

    Parameters
    ----------
    items : iterable of str
        Each ``kind=/topic`` with kind one of ``depth, cam_info, intensity, imu,
        heel_pressure``.
    base : TopicMap, optional
        Map to start from (default: the device's topic names).

    Raises
    ------
    ConfigError
        On an item without ``=``, an unknown kind or a topic not starting with ``/``.
    """
    overrides: dict[str, str] = {}
    for item in items:
        kind, sep, name = item.partition("=")
        kind = kind.strip()
        if not sep:
            raise ConfigError(f"--topic {item!r}: expected KIND=/topic, KIND one of {_KINDS}")
        if kind not in _KINDS:
            raise ConfigError(
                f"--topic {item!r}: unknown stream {kind!r}, expected one of {_KINDS}"
            )
        overrides[kind] = _check_topic(name.strip(), f"--topic {item!r}")
    return (base or TopicMap()).with_overrides(overrides)


def load_topic_map(path: str | Path, base: TopicMap | None = None) -> TopicMap:
    """A topic map from a YAML file of ``kind: /topic`` pairs (others keep their defaults).

    The file may also nest the pairs under a top-level ``topics:`` key, so that the topic
    section of a larger configuration file can be given as is.

    Raises
    ------
    ConfigError
        If the file is missing, is not a YAML mapping, or names an unknown stream.
    """
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: topic map file not found") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError, RecursionError) as exc:
        raise ConfigError(f"{path}: cannot read topic map: {str(exc).splitlines()[0]}") from None
    if isinstance(data, dict) and set(data) == {"topics"}:
        data = data["topics"]
    if not isinstance(data, dict):
        raise ConfigError(
            f"{path}: topic map must be a mapping of stream: /topic, e.g. depth: /depth"
        )
    unknown = sorted(str(k) for k in data if k not in _KINDS)
    if unknown:
        raise ConfigError(f"{path}: unknown stream(s) {unknown}, expected some of {_KINDS}")
    overrides = {k: _check_topic(v, f"{path}: key {k!r}") for k, v in data.items()}
    return (base or TopicMap()).with_overrides(overrides)

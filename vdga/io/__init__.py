"""Recording I/O: ROS1 bags, ROS2 bags (sqlite3/mcap), MCAP files; Kalibr calibration files.

Readers stream typed, time-ordered records (:mod:`vdga.records`) with constant memory; the
writer writes the same topics (and the simulator's ground truth).
"""

from vdga.io._imu_bias import read_accel_bias, write_accel_bias
from vdga.io._inspect import inspect_recording
from vdga.io._kalibr import (
    find_sidecar_mount,
    read_camchain,
    read_mount,
    read_target,
    sidecar_mount_path,
    write_mount,
    write_target,
)
from vdga.io._reader import Recording, open_recording, sniff_format
from vdga.io._series import ImuSeries, StampedArray, TruthSeries
from vdga.io._topics import MSGTYPES, TRUTH_TOPICS, load_topic_map, parse_topic_overrides
from vdga.io._writer import RecordingWriter

__all__ = [
    "MSGTYPES",
    "TRUTH_TOPICS",
    "ImuSeries",
    "Recording",
    "RecordingWriter",
    "StampedArray",
    "TruthSeries",
    "find_sidecar_mount",
    "inspect_recording",
    "load_topic_map",
    "open_recording",
    "parse_topic_overrides",
    "read_accel_bias",
    "read_camchain",
    "read_mount",
    "read_target",
    "sidecar_mount_path",
    "sniff_format",
    "write_accel_bias",
    "write_mount",
    "write_target",
]

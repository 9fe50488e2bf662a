"""Test helper: write arbitrary (also malformed) Image / Imu messages with rosbags directly.

RecordingWriter only writes valid data; these helpers let tests build the bad recordings a
real device or a foreign tool can produce (unknown encodings, big-endian buffers, padded
rows, stamps that disagree with the log time).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

T0 = 1_700_000_000_000_000_000


def _writer(path: Path):
    if path.suffix == ".bag":
        from rosbags.rosbag1 import Writer

        return Writer(path), get_typestore(Stores.ROS1_NOETIC), True
    from rosbags.rosbag2 import StoragePlugin, Writer

    return (
        Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3),
        get_typestore(Stores.ROS2_HUMBLE),
        False,
    )


def write_images(path: Path, frames: list[dict], topic: str = "/depth") -> None:
    """Each frame: stamp_ns, width, height, encoding, data (bytes); optional step,
    is_bigendian, log_ns."""
    w, ts, ros1 = _writer(path)
    t = ts.types
    with w:
        conn = w.add_connection(topic, "sensor_msgs/msg/Image", typestore=ts)
        for f in frames:
            stamp = t["builtin_interfaces/msg/Time"](
                sec=f["stamp_ns"] // 10**9, nanosec=f["stamp_ns"] % 10**9
            )
            hdr = t["std_msgs/msg/Header"](
                **({"seq": 0} if ros1 else {}), stamp=stamp, frame_id="camera"
            )
            data = np.frombuffer(f["data"], dtype=np.uint8)
            msg = t["sensor_msgs/msg/Image"](
                header=hdr,
                height=f["height"],
                width=f["width"],
                encoding=f["encoding"],
                is_bigendian=f.get("is_bigendian", 0),
                step=f.get("step", len(f["data"]) // max(1, f["height"])),
                data=data,
            )
            ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
            w.write(conn, f.get("log_ns", f["stamp_ns"]), ser(msg, "sensor_msgs/msg/Image"))

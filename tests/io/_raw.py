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


def write_camera_info(
    path: Path, *, K, D, model="plumb_bob", width=32, height=24, topic="/cam_info"
) -> None:
    """One CameraInfo message with arbitrary (possibly unusable) intrinsics, then one IMU."""
    w, ts, ros1 = _writer(path)
    t = ts.types
    with w:
        conn = w.add_connection(topic, "sensor_msgs/msg/CameraInfo", typestore=ts)
        stamp = t["builtin_interfaces/msg/Time"](sec=T0 // 10**9, nanosec=T0 % 10**9)
        hdr = t["std_msgs/msg/Header"](
            **({"seq": 0} if ros1 else {}), stamp=stamp, frame_id="camera"
        )
        roi = t["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        mats = dict(
            zip(
                ("D", "K", "R", "P") if ros1 else ("d", "k", "r", "p"),
                (np.asarray(D, float), np.asarray(K, float), np.eye(3).ravel(), np.zeros(12)),
                strict=True,
            )
        )
        msg = t["sensor_msgs/msg/CameraInfo"](
            header=hdr,
            height=height,
            width=width,
            distortion_model=model,
            binning_x=0,
            binning_y=0,
            roi=roi,
            **mats,
        )
        ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
        w.write(conn, T0, ser(msg, "sensor_msgs/msg/CameraInfo"))
        imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        V = t["geometry_msgs/msg/Vector3"]
        m = t["sensor_msgs/msg/Imu"](
            header=hdr,
            orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.zeros(9),
            angular_velocity=V(x=0.0, y=0.0, z=1.0),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=V(x=0.0, y=0.0, z=9.81),
            linear_acceleration_covariance=np.zeros(9),
        )
        w.write(imu, T0, ser(m, "sensor_msgs/msg/Imu"))

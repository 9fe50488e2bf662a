"""Writing recordings: ROS1 ``.bag``, ROS2 bag folders (sqlite3 or mcap) and single ``.mcap`` files."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import InputError, RecordingError
from vdga.geometry import PinholeCamera
from vdga.io._topics import MSGTYPES, TRUTH_MSGTYPES, TRUTH_TOPICS
from vdga.records import StreamKind, TopicMap

__all__ = ["RecordingWriter"]

_NS = 1_000_000_000


def _split_ns(stamp_ns: int) -> tuple[int, int]:
    stamp_ns = int(stamp_ns)
    if stamp_ns < 0:
        raise InputError(f"stamps must be non-negative nanoseconds, got {stamp_ns}")
    return stamp_ns // _NS, stamp_ns % _NS


class RecordingWriter:
    """Write a recording with the device's topics (and simulator ground truth).

    The format follows the path: ``*.bag`` is a ROS1 bag, ``*.mcap`` a single MCAP file (ROS2
    CDR messages), anything else a ROS2 bag folder with ``storage`` ``"sqlite3"`` or
    ``"mcap"``. The target must not exist. Use as a context manager; the file is complete
    (indexed) only after the ``with`` block ends. If the block raises, the partial output is
    removed.

    Every message's log time is its stamp (or ``log_ns`` when given, to reproduce devices
    whose header stamps differ from the log time). Write in non-decreasing time order across
    topics, as a logger would; readers return messages in log-time order.

    Parameters
    ----------
    path : str or Path
        Output ``.bag``, ``.mcap`` or folder.
    topics : TopicMap
        Topic names of the device streams.
    storage : {"sqlite3", "mcap"}
        Storage of a ROS2 bag folder (ignored for ``.bag`` and ``.mcap``).
    camera_frame_id, imu_frame_id, world_frame_id : str
        ``header.frame_id`` of camera messages, IMU messages and truth poses.

    Examples
    --------
    >>> with RecordingWriter(tmp / "walk.bag") as w:          # doctest: +SKIP
    ...     w.write_camera_info(t_ns, camera)
    ...     w.write_depth(t_ns, depth_m)
    """

    def __init__(
        self,
        path: str | Path,
        topics: TopicMap = TopicMap(),  # noqa: B008 (frozen dataclass: safe default)
        *,
        storage: str = "sqlite3",
        camera_frame_id: str = "camera",
        imu_frame_id: str = "imu",
        world_frame_id: str = "world",
    ) -> None:
        self.path = Path(path)
        self.topics = topics
        if storage not in ("sqlite3", "mcap"):
            raise InputError(f"storage must be 'sqlite3' or 'mcap', got {storage!r}")
        suffix = self.path.suffix.lower()
        self.format = (
            "ros1" if suffix == ".bag" else "mcap" if suffix == ".mcap" else f"ros2-{storage}"
        )
        self.storage = storage
        self._frame = {"camera": camera_frame_id, "imu": imu_frame_id, "world": world_frame_id}
        self._writer: Any = None
        self._tmpdir: Path | None = None
        self._conns: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    # -- context -----------------------------------------------------------------------------
    def __enter__(self) -> RecordingWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(abort=exc_type is not None)

    def open(self) -> None:
        """Create the output (called by ``with``)."""
        from rosbags.typesys import Stores, get_typestore

        if self.path.exists():
            raise RecordingError(self.path, "exists already; RecordingWriter never overwrites")
        if not self.path.parent.is_dir():
            raise RecordingError(self.path, f"parent folder {self.path.parent} does not exist")
        if self.format == "ros1":
            from rosbags.rosbag1 import Writer

            self._ts = get_typestore(Stores.ROS1_NOETIC)
            self._serialize = self._ts.serialize_ros1
            self._writer = Writer(self.path)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            self._ts = get_typestore(Stores.ROS2_HUMBLE)
            self._serialize = self._ts.serialize_cdr
            plugin = StoragePlugin.SQLITE3 if self.format == "ros2-sqlite3" else StoragePlugin.MCAP
            target = self.path
            if self.format == "mcap":
                # rosbags writes MCAP only as the storage of a ROS2 bag folder; a lone .mcap is
                # that folder's data file (it embeds schemas and the rosbag2 metadata record),
                # so write the folder beside the target and move the file out on close.
                self._tmpdir = Path(tempfile.mkdtemp(prefix=".vdga-", dir=self.path.parent))
                target = self._tmpdir / self.path.stem
            self._writer = Writer(target, version=9, storage_plugin=plugin)
        self._writer.open()
        t = self._ts.types
        self._Time = t["builtin_interfaces/msg/Time"]
        self._Header = t["std_msgs/msg/Header"]
        self._ros1 = self.format == "ros1"

    def close(self, abort: bool = False) -> None:
        """Finish the file (index, metadata); with ``abort`` remove the partial output."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        try:
            if abort:
                writer.abort()
            else:
                writer.close()
        finally:
            if abort:
                if self.path.is_dir():
                    shutil.rmtree(self.path, ignore_errors=True)
                elif self.path.exists():
                    self.path.unlink()
            elif self._tmpdir is not None:
                (self._tmpdir / self.path.stem / f"{self.path.stem}.mcap").replace(self.path)
            if self._tmpdir is not None:
                shutil.rmtree(self._tmpdir, ignore_errors=True)
                self._tmpdir = None

    # -- plumbing ----------------------------------------------------------------------------
    def _header(self, topic: str, stamp_ns: int, frame_id: str) -> Any:
        sec, nsec = _split_ns(stamp_ns)
        stamp = self._Time(sec=sec, nanosec=nsec)
        if self._ros1:
            seq = self._seq.get(topic, 0)
            self._seq[topic] = seq + 1
            return self._Header(seq=seq, stamp=stamp, frame_id=frame_id)
        return self._Header(stamp=stamp, frame_id=frame_id)

    def _write(self, topic: str, msgtype: str, msg: Any, log_ns: int) -> None:
        if self._writer is None:
            raise RecordingError(self.path, "writer is not open (use it in a `with` block)")
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self._ts)
            self._conns[topic] = conn
        elif conn.msgtype != msgtype:
            raise RecordingError(
                self.path,
                f"topic already carries {conn.msgtype}, cannot write {msgtype}",
                topic=topic,
            )
        _split_ns(log_ns)
        self._writer.write(conn, int(log_ns), self._serialize(msg, msgtype))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _msg(self, msgtype: str, **fields: Any) -> Any:
        return self._ts.types[msgtype](**fields)

    def _image(self, stamp_ns: int, img: np.ndarray, encoding: str, topic: str) -> Any:
        img = np.ascontiguousarray(img)
        h, w = img.shape
        return self._msg(
            "sensor_msgs/msg/Image",
            header=self._header(topic, stamp_ns, self._frame["camera"]),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=w * img.itemsize,
            data=img.astype(img.dtype.newbyteorder("<"), copy=False).view(np.uint8).reshape(-1),
        )

    # -- device streams ------------------------------------------------------------------------
    def write_camera_info(
        self, stamp_ns: int, camera: PinholeCamera, *, log_ns: int | None = None
    ) -> None:
        """``sensor_msgs/CameraInfo`` (plumb_bob; ``D`` as the camera holds it, 4 or 5 values)."""
        topic = self.topics.cam_info
        K = camera.K.reshape(-1)
        P = np.zeros(12)
        P[[0, 2, 5, 6, 10]] = [camera.fx, camera.cx, camera.fy, camera.cy, 1.0]
        d = np.asarray(camera.dist, dtype=np.float64)
        roi = self._msg(
            "sensor_msgs/msg/RegionOfInterest",
            x_offset=0,
            y_offset=0,
            height=0,
            width=0,
            do_rectify=False,
        )
        names = ("D", "K", "R", "P") if self._ros1 else ("d", "k", "r", "p")
        mats = dict(zip(names, (d, K, np.eye(3).reshape(-1), P), strict=True))
        msg = self._msg(
            "sensor_msgs/msg/CameraInfo",
            header=self._header(topic, stamp_ns, self._frame["camera"]),
            height=int(camera.height),
            width=int(camera.width),
            distortion_model="plumb_bob",
            binning_x=0,
            binning_y=0,
            roi=roi,
            **mats,
        )
        self._write(
            topic, MSGTYPES[StreamKind.CAM_INFO], msg, stamp_ns if log_ns is None else log_ns
        )

    def write_depth(
        self,
        stamp_ns: int,
        depth_m: np.ndarray,
        encoding: str = "16UC1",
        *,
        log_ns: int | None = None,
    ) -> None:
        """A depth image, z-depth in metres, shape (H, W); NaN / <= 0 are invalid.

        ``"16UC1"`` stores whole millimetres (rounded; invalid -> 0; at most 65.535 m),
        ``"32FC1"`` float32 metres (invalid -> NaN).
        """
        topic = self.topics.depth
        d = np.asarray(depth_m)
        if d.ndim != 2:
            raise InputError(f"depth_m must be (H, W), got shape {d.shape}")
        if encoding == "16UC1":
            mm = np.rint(d.astype(np.float64) * 1000.0)
            valid = np.isfinite(mm) & (mm > 0)
            if np.any(mm[valid] > 65535):
                raise InputError("depth beyond 65.535 m cannot be stored as 16UC1 millimetres")
            img = np.where(valid, mm, 0).astype(np.uint16)
        elif encoding == "32FC1":
            img = d.astype(np.float32)
            img = np.where(np.isfinite(img) & (img > 0), img, np.float32(np.nan)).astype(np.float32)
        else:
            raise InputError(f"depth encoding must be '16UC1' or '32FC1', got {encoding!r}")
        msg = self._image(stamp_ns, img, encoding, topic)
        self._write(topic, MSGTYPES[StreamKind.DEPTH], msg, stamp_ns if log_ns is None else log_ns)

    def write_intensity(
        self, stamp_ns: int, image: np.ndarray, *, log_ns: int | None = None
    ) -> None:
        """An amplitude image (H, W): uint8 as ``mono8``, uint16 as ``mono16``."""
        topic = self.topics.intensity
        img = np.asarray(image)
        enc = {np.dtype(np.uint8): "mono8", np.dtype(np.uint16): "mono16"}.get(img.dtype)
        if enc is None or img.ndim != 2:
            raise InputError(
                f"intensity must be (H, W) uint8 or uint16, got {img.dtype} {img.shape}"
            )
        msg = self._image(stamp_ns, img, enc, topic)
        self._write(
            topic, MSGTYPES[StreamKind.INTENSITY], msg, stamp_ns if log_ns is None else log_ns
        )

    def write_imu(
        self,
        stamp_ns: int,
        quat_xyzw: np.ndarray,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        *,
        log_ns: int | None = None,
    ) -> None:
        """``sensor_msgs/Imu``: orientation R_WS (x, y, z, w), gyro rad/s and specific force
        m/s^2 in frame S (covariances zero = unknown)."""
        topic = self.topics.imu
        q = np.asarray(quat_xyzw, dtype=np.float64).reshape(4)
        g = np.asarray(gyro_rad_s, dtype=np.float64).reshape(3)
        a = np.asarray(accel_m_s2, dtype=np.float64).reshape(3)
        Q = self._ts.types["geometry_msgs/msg/Quaternion"]
        V = self._ts.types["geometry_msgs/msg/Vector3"]
        z9 = np.zeros(9)
        msg = self._msg(
            "sensor_msgs/msg/Imu",
            header=self._header(topic, stamp_ns, self._frame["imu"]),
            orientation=Q(x=q[0], y=q[1], z=q[2], w=q[3]),
            orientation_covariance=z9,
            angular_velocity=V(x=g[0], y=g[1], z=g[2]),
            angular_velocity_covariance=z9,
            linear_acceleration=V(x=a[0], y=a[1], z=a[2]),
            linear_acceleration_covariance=z9,
        )
        self._write(topic, MSGTYPES[StreamKind.IMU], msg, stamp_ns if log_ns is None else log_ns)

    def write_heel_pressure(self, stamp_ns: int, voltage_v: float) -> None:
        """``std_msgs/Float32`` FSR voltage; its time is the log time ``stamp_ns``."""
        msg = self._msg("std_msgs/msg/Float32", data=float(voltage_v))
        self._write(self.topics.heel_pressure, MSGTYPES[StreamKind.HEEL_PRESSURE], msg, stamp_ns)

    def write_event(self, topic: str, stamp_ns: int) -> None:
        """One event on ``topic``: ``std_msgs/Header`` whose stamp is its instant (e.g. a
        data set's reference heel strikes on ``/events/heel_strike``)."""
        self._write(topic, "std_msgs/msg/Header", self._header(topic, stamp_ns, ""), stamp_ns)

    # -- ground truth --------------------------------------------------------------------------
    def _pose(self, key: str, stamp_ns: int, T: np.ndarray) -> None:
        T = np.asarray(T, dtype=np.float64)
        if T.shape != (4, 4):
            raise InputError(f"{key} pose must be 4x4, got {T.shape}")
        topic = TRUTH_TOPICS[key]
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        t = self._ts.types
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
            orientation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
        )
        msg = self._msg(
            "geometry_msgs/msg/PoseStamped",
            header=self._header(topic, stamp_ns, self._frame["world"]),
            pose=pose,
        )
        self._write(topic, TRUTH_MSGTYPES[key], msg, stamp_ns)

    def write_truth_camera_pose(self, stamp_ns: int, T_world_cam: np.ndarray) -> None:
        """True camera pose T_world_cam (4, 4) at a depth stamp."""
        self._pose("camera_pose", stamp_ns, T_world_cam)

    def write_truth_imu_pose(self, stamp_ns: int, T_world_imu: np.ndarray) -> None:
        """True IMU pose T_world_imu (4, 4) at an IMU stamp."""
        self._pose("imu_pose", stamp_ns, T_world_imu)

    def write_truth_gait_phase(self, stamp_ns: int, phase: float) -> None:
        """True gait phase in [0, 1) (``std_msgs/Float64``, log time)."""
        msg = self._msg("std_msgs/msg/Float64", data=float(phase))
        self._write(TRUTH_TOPICS["gait_phase"], TRUTH_MSGTYPES["gait_phase"], msg, stamp_ns)

    def write_truth_heel_strike(self, stamp_ns: int) -> None:
        """One true heel strike: ``std_msgs/Header`` whose stamp is the instant of contact."""
        topic = TRUTH_TOPICS["heel_strike"]
        self._write(
            topic, TRUTH_MSGTYPES["heel_strike"], self._header(topic, stamp_ns, ""), stamp_ns
        )

    def write_truth_ground_plane(self, stamp_ns: int, abcd: np.ndarray) -> None:
        """True ground plane in the world, [a, b, c, d] with (a, b, c) the up normal."""
        coef = np.asarray(abcd, dtype=np.float64).reshape(4).copy()
        msg = self._msg("shape_msgs/msg/Plane", coef=coef)
        self._write(TRUTH_TOPICS["ground_plane"], TRUTH_MSGTYPES["ground_plane"], msg, stamp_ns)

    def write_truth_ground_visible(self, stamp_ns: int, visible: bool) -> None:
        """Whether the true ground is visible within the crop range (``std_msgs/Bool``)."""
        msg = self._msg("std_msgs/msg/Bool", data=bool(visible))
        self._write(TRUTH_TOPICS["ground_visible"], TRUTH_MSGTYPES["ground_visible"], msg, stamp_ns)

"""Reading recordings with rosbags' AnyReader: typed, time-ordered, streaming records."""

from __future__ import annotations

import contextlib
import sqlite3
import struct
from collections.abc import Collection, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from vdga._errors import RecordingError, VdgaError
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.io._decode import decode_camera_info, decode_depth, decode_intensity, header_ns
from vdga.io._series import ImuSeries, StampedArray, TruthSeries
from vdga.io._sniff import sniff_format
from vdga.io._topics import MSGTYPES, TRUTH_MSGTYPES, TRUTH_TOPICS
from vdga.records import (
    CameraInfo,
    DepthFrame,
    HeelPressureSample,
    ImuSample,
    IntensityFrame,
    Record,
    StreamKind,
    TopicMap,
)

__all__ = ["Recording", "open_recording", "sniff_format"]


def _rosbags_errors() -> tuple[type[BaseException], ...]:
    """Exceptions rosbags and its storage back-ends raise on unreadable input."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as ReaderError1
    from rosbags.rosbag2 import ReaderError as ReaderError2
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    errs: list[type[BaseException]] = [
        AnyReaderError, ReaderError1, ReaderError2, SerdeError, TypesysError,
        sqlite3.Error, struct.error, EOFError, UnicodeDecodeError,
        # What rosbags' parsers raise on corrupt bytes (found by fuzzing: an assert on the
        # index/record time, a length too large for an index, bad enum/array values).
        AssertionError, OverflowError, ValueError, IndexError, KeyError,
    ]  # fmt: skip
    with contextlib.suppress(ImportError):  # rosbags' sqlite3 back-end (optional in rosbags)
        import apsw

        errs.append(apsw.Error)
    with contextlib.suppress(ImportError):
        import zstandard

        errs.append(zstandard.ZstdError)
    return tuple(errs)


def _describe(exc: BaseException) -> str:
    text = " ".join(str(a) for a in exc.args).strip()
    text = text.splitlines()[0] if text else f"{type(exc).__name__} while parsing"
    low = text.lower()
    if "index" in low and ("damaged" in low or "header could not" in low):
        return (
            "ROS1 bag is truncated or its index is missing/damaged (was the recorder killed?); "
            f"rebuild the index with `rosbag reindex` ({text})"
        )
    if "end magic" in low:
        return f"MCAP file is truncated (no footer; was the recorder killed?) ({text})"
    if "malformed" in low or "not a database" in low:
        return f"ROS2 sqlite3 storage is corrupt or truncated ({text})"
    return f"recording is corrupt or truncated: {text}"


@contextlib.contextmanager
def _mapped(path: Path, topic: str | None = None) -> Iterator[None]:
    """Turn rosbags' and its back-ends' exceptions into one-line RecordingErrors."""
    try:
        yield
    except VdgaError:
        raise
    except _rosbags_errors() as exc:
        raise RecordingError(path, _describe(exc), topic=topic) from exc
    except MemoryError:
        # rosbags trusts length fields; garbage in one makes it ask for exabytes.
        raise RecordingError(
            path,
            "recording is corrupt: a record length is implausible (out of memory reading it)",
            topic=topic,
        ) from None


def _room(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` itself when it has at least ``n`` rows (axis 0), else a copy with its first
    ``len(a)`` rows and room for at least ``n``: the capacity doubles, so filling row by row
    stays linear when a file's message count (which sizes the arrays) is understated."""
    if n <= len(a):
        return a
    out = np.empty((max(n, 2 * len(a), 64), *a.shape[1:]), dtype=a.dtype)
    out[: len(a)] = a
    return out


def _trimmed(a: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` rows of ``a``; a copy when shorter (a view would keep the buffer)."""
    return a if n == len(a) else a[:n].copy()


def _compact_ros1_index(reader: Any) -> None:
    """Swap AnyReader's (unopened) ROS1 readers for the lazy-index one (vdga.io._rosbag1):
    rosbags' per-message index objects grow with the recording (~70 MB on 10 minutes)."""
    from rosbags.rosbag1 import Reader as Reader1

    from vdga.io._rosbag1 import CompactReader1, compact_index_supported

    if compact_index_supported():
        reader.readers = [
            CompactReader1(r.path) if type(r) is Reader1 else r for r in reader.readers
        ]


def open_recording(path: str | Path, topics: TopicMap = TopicMap()) -> Recording:  # noqa: B008
    """Open a recording for streaming reads.

    Parameters
    ----------
    path : str or Path
        ROS1 ``.bag``, ROS2 bag folder (sqlite3 or mcap storage), ``.mcap`` file (or a ROS2
        ``.db3`` storage file).
    topics : TopicMap
        Topic of each stream (remap non-default names here).

    Returns
    -------
    Recording
        Open; use it as a context manager (``with open_recording(p) as rec:``) so it is
        closed.

    Raises
    ------
    RecordingError
        If the path is missing, not a recording, truncated/corrupt, or holds no messages.
    """
    rec = Recording(path, topics)
    rec.open()
    return rec


class Recording:
    """An open recording; see :func:`open_recording`.

    Attributes
    ----------
    path : Path
        The recording.
    format : str
        ``"ros1"``, ``"ros2"``, ``"mcap"`` or ``"db3"``.
    topic_map : TopicMap
        Topic of each stream.
    topics : dict of str to (str, int)
        Every topic in the file: ``{topic: (msgtype, message count)}``.
    camera : PinholeCamera or None
        Intrinsics of the first camera-info message (None when there is none or it is
        unusable).
    camera_error : str or None
        Why the first camera-info message is unusable (``stream`` raises when it reaches it).
    start_ns, end_ns : int
        Log time of the first and last message, nanoseconds.
    message_count : int
        Number of messages.
    """

    def __init__(self, path: str | Path, topics: TopicMap = TopicMap()) -> None:  # noqa: B008
        self.path = Path(path)
        self.topic_map = topics
        self.format = ""
        self.topics: dict[str, tuple[str, int]] = {}
        self.camera: PinholeCamera | None = None
        self.camera_stamp_ns: int | None = None
        self.camera_error: str | None = None
        self.start_ns = 0
        self.end_ns = 0
        self.message_count = 0
        self._reader: Any = None
        self._released: set[str] = set()

    # -- lifecycle -------------------------------------------------------------------------------
    def open(self) -> None:
        """Open the file and read its summary and first camera info."""
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        self.format = sniff_format(self.path)
        with _mapped(self.path):
            try:
                reader = AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
                if self.format == "ros1":
                    _compact_ros1_index(reader)
                reader.open()
            except FileNotFoundError as exc:  # rosbags: a ROS2 file listed in metadata.yaml is gone
                raise RecordingError(self.path, f"missing part of the recording: {exc}") from None
            except OSError as exc:  # e.g. a storage file without read permission
                raise RecordingError(self.path, f"cannot read: {exc}") from None
        self._reader = reader
        self._released = set()
        try:
            self.topics = {
                t: (info.msgtype or "?", int(info.msgcount)) for t, info in reader.topics.items()
            }
            self.message_count = int(reader.message_count)
            if self.message_count == 0:
                raise RecordingError(self.path, "recording is empty (no messages)")
            self.start_ns, self.end_ns = int(reader.start_time), int(reader.end_time)
            # rosbags' end_time is one past the last message's log time.
            self.end_ns = max(self.start_ns, self.end_ns - 1)
            self._read_first_camera()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Close the file (idempotent)."""
        reader, self._reader = self._reader, None
        if reader is not None:
            with contextlib.suppress(Exception):
                reader.close()

    def __enter__(self) -> Recording:
        if self._reader is None:
            self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"Recording({str(self.path)!r}, format={self.format!r}, messages={self.message_count})"
        )

    # -- helpers ------------------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Seconds between the first and last message's log time."""
        return (self.end_ns - self.start_ns) / 1e9

    def has(self, kind: StreamKind) -> bool:
        """Whether the recording has the stream's topic (with any message type)."""
        return self.topic_map.topic(kind) in self.topics

    def _check_open(self) -> Any:
        if self._reader is None:
            raise RecordingError(
                self.path, "recording is closed (use it inside `with open_recording(...)`)"
            )
        return self._reader

    def _require(self, topic: str, msgtype: str, what: str) -> None:
        if topic not in self.topics:
            present = ", ".join(
                f"{t} ({m.split('/')[-1]})" for t, (m, _) in sorted(self.topics.items())
            )
            raise RecordingError(
                self.path,
                f"no {what} topic {topic} ({msgtype}) in the recording; topics present: {present}; "
                f"remap with --topic {what}=/name",
                topic=topic,
            )
        found = self.topics[topic][0]
        if found != msgtype:
            raise RecordingError(
                self.path, f"topic has type {found}, expected {msgtype}", topic=topic
            )

    def release_index(self, keep: Collection[str]) -> None:
        """Free the message index of every topic not in ``keep``.

        For a long pass that reads only some topics (``vdga process`` streams depth, IMU and
        FSR, and reads the truth after its tilt stage). No format holds a per-message index
        any more (ROS1 bags read theirs per chunk while streaming, ROS2 sqlite3 and MCAP
        storage never held one), so this frees little; it stays as a guard: in every format,
        reading a released topic afterwards raises :class:`RecordingError`.
        """
        from vdga.io._rosbag1 import CompactReader1

        reader = self._check_open()
        keep = set(keep)
        self._released |= set(self.topics) - keep
        for r in reader.readers:
            if isinstance(r, CompactReader1):
                r.release({c.id for c in r.connections if c.topic in keep})

    def messages(
        self,
        topics: Collection[str],
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> Iterator[tuple[str, int, Any]]:
        """Low level: ``(topic, log_ns, message)`` of the given topics, in log-time order.

        Parameters
        ----------
        topics : collection of str
            Topics to read; topics not in the file are skipped.
        start_ns, stop_ns : int, optional
            Log-time window ``[start_ns, stop_ns)``, nanoseconds; default the whole file.
            A window reads only the part of the file that holds it (ROS1 chunks, MCAP chunks,
            an indexed sqlite3 query), not the file from its beginning.

        Yields
        ------
        tuple of (str, int, object)
            Topic, log time (ns) and rosbags' deserialised message (ROS1 and ROS2 field
            names differ for CameraInfo: ``K`` vs ``k``).

        Raises
        ------
        RecordingError
            If a topic's index was released (:meth:`release_index`), the recording is
            closed, or the file is corrupt.
        """
        reader = self._check_open()
        wanted = set(topics)
        if wanted & self._released:
            raise RecordingError(
                self.path,
                f"the index of {sorted(wanted & self._released)} was released "
                "(Recording.release_index); reopen the recording to read them",
            )
        conns = [c for c in reader.connections if c.topic in wanted]
        if not conns:
            return
        it = reader.messages(connections=conns, start=start_ns, stop=stop_ns)
        deserialize = reader.deserialize
        topic: str | None = None
        with _mapped(self.path):
            try:
                for conn, log_ns, raw in it:
                    topic = conn.topic
                    yield topic, int(log_ns), deserialize(raw, conn.msgtype)
            finally:
                it.close()

    def intrinsics(self, mount: MountCalibration | None) -> PinholeCamera | None:
        """The camera the depth frames are read with: the first camera info, else ``mount``'s.

        Without camera info nothing else compares the mount file's resolution with the
        images: a wrong one made every frame ``invalid_frame`` with no reason given, and an
        absurd one (100000x100000) a 74.5 GiB allocation. So it is checked here against the
        first depth message's size (not decoded).

        Parameters
        ----------
        mount : MountCalibration or None
            The mount calibration, whose ``camera`` (or None) is the fallback.

        Raises
        ------
        RecordingError
            The mount's resolution is not the depth images' (names the depth topic).
        """
        cam = mount.camera if mount is not None else None
        if self.camera is not None or cam is None:
            return self.camera
        topic = self.topic_map.depth
        if self.topics.get(topic, ("",))[0] == MSGTYPES[StreamKind.DEPTH]:
            gen = self.messages([topic])
            try:
                for _, _, msg in gen:
                    w, h = int(msg.width), int(msg.height)
                    if (h, w) != (cam.height, cam.width):
                        raise RecordingError(
                            self.path,
                            f"no camera info ({self.topic_map.cam_info}) and the mount file's "
                            f"resolution {cam.width}x{cam.height} is not the depth images' "
                            f"{w}x{h}: correct `resolution` in the mount file (or record "
                            "camera info)",
                            topic=topic,
                        )
                    break
            finally:
                gen.close()
        return cam

    def _read_first_camera(self) -> None:
        topic = self.topic_map.cam_info
        if self.topics.get(topic, ("",))[0] != MSGTYPES[StreamKind.CAM_INFO]:
            return
        gen = self.messages([topic])
        try:
            for _, _, msg in gen:
                self.camera_stamp_ns = header_ns(msg)
                try:
                    self.camera = decode_camera_info(msg, self.path, topic)
                except RecordingError as exc:
                    # Reading IMU/FSR must still work; stream() raises when it meets it.
                    self.camera_error = str(exc)
                break
        finally:
            gen.close()

    # -- streams ------------------------------------------------------------------------------
    def stream(
        self,
        kinds: Collection[StreamKind] | None = None,
        *,
        require: bool = True,
        check_camera: bool = True,
    ) -> Iterator[Record]:
        """Typed records of the requested streams in log-time order, one message in memory.

        Parameters
        ----------
        kinds : collection of StreamKind, optional
            Streams to read; default every device stream present in the recording.
        require : bool
            Raise when a requested stream's topic is absent (default). With False, absent
            streams are skipped.
        check_camera : bool
            Raise when a depth or intensity frame's size differs from the latest camera info
            (or :attr:`camera` before the first one in the stream).

        Yields
        ------
        DepthFrame, IntensityFrame, CameraInfo, ImuSample or HeelPressureSample
            ``stamp_ns`` is ``header.stamp`` (log time for heel pressure). Records keep the
            file's order: duplicated or decreasing header stamps are passed on, not dropped
            (``vdga info`` counts them).

        Raises
        ------
        RecordingError
            On a missing topic (with ``require``), a wrong message type, an unknown image
            encoding, a frame size differing from the camera info, or a corrupt file.
        """
        tm = self.topic_map
        if kinds is None:
            kinds = [k for k in StreamKind if self.has(k)]
            require = False
        kinds = [StreamKind(k) for k in kinds]
        wanted: dict[str, StreamKind] = {}
        for kind in kinds:
            topic = tm.topic(kind)
            if topic not in self.topics and not require:
                continue
            self._require(topic, MSGTYPES[kind], kind.value)
            wanted[topic] = kind
        camera = self.camera
        path = self.path
        for topic, log_ns, msg in self.messages(wanted):
            kind = wanted[topic]
            if kind is StreamKind.HEEL_PRESSURE:
                yield HeelPressureSample(log_ns, float(msg.data))
                continue
            stamp = header_ns(msg)
            if kind is StreamKind.IMU:
                o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
                yield ImuSample(
                    stamp,
                    np.array([o.x, o.y, o.z, o.w]),
                    np.array([g.x, g.y, g.z]),
                    np.array([a.x, a.y, a.z]),
                )
            elif kind is StreamKind.DEPTH or kind is StreamKind.INTENSITY:
                if kind is StreamKind.DEPTH:
                    img = decode_depth(msg, path, topic, stamp)
                else:
                    img = decode_intensity(msg, path, topic, stamp)
                if (
                    check_camera
                    and camera is not None
                    and img.shape != (camera.height, camera.width)
                ):
                    raise RecordingError(
                        path,
                        f"{kind.value} image at stamp {stamp} ns is {img.shape[1]}x{img.shape[0]} but "
                        f"camera info {tm.cam_info} says {camera.width}x{camera.height}",
                        topic=topic,
                    )
                yield (
                    DepthFrame(stamp, img)
                    if kind is StreamKind.DEPTH
                    else IntensityFrame(stamp, img)
                )
            else:
                camera = decode_camera_info(msg, path, topic)
                yield CameraInfo(stamp, camera)

    def read_imu(self) -> ImuSeries:
        """All IMU samples as arrays (log-time order; nothing dropped).

        Raises
        ------
        RecordingError
            If the IMU topic is absent or not ``sensor_msgs/Imu``.
        """
        topic = self.topic_map.imu
        self._require(topic, MSGTYPES[StreamKind.IMU], "imu")
        n = self.topics[topic][1]
        t = np.empty(n, dtype=np.int64)
        v = np.empty((n, 10), dtype=np.float64)
        i = 0
        for _, _, m in self.messages([topic]):
            if i == len(t):  # more messages than the file's count says
                t, v = _room(t, i + 1), _room(v, i + 1)
            s, o, g, a = m.header.stamp, m.orientation, m.angular_velocity, m.linear_acceleration
            t[i] = s.sec * 1_000_000_000 + s.nanosec
            v[i] = (o.x, o.y, o.z, o.w, g.x, g.y, g.z, a.x, a.y, a.z)
            i += 1
        t, v = _trimmed(t, i), v[:i]
        return ImuSeries(t, v[:, 0:4].copy(), v[:, 4:7].copy(), v[:, 7:10].copy())

    def read_heel_pressure(self) -> tuple[np.ndarray, np.ndarray]:
        """Heel FSR voltages: ``(stamp_ns (N,) int64 log time, voltage_v (N,) float64)``.

        Raises
        ------
        RecordingError
            If the heel-pressure topic is absent or not ``std_msgs/Float32``.
        """
        topic = self.topic_map.heel_pressure
        self._require(topic, MSGTYPES[StreamKind.HEEL_PRESSURE], "heel_pressure")
        n = self.topics[topic][1]
        t = np.empty(n, dtype=np.int64)
        v = np.empty(n, dtype=np.float64)
        i = 0
        for _, log_ns, m in self.messages([topic]):
            if i == len(t):  # more messages than the file's count says
                t, v = _room(t, i + 1), _room(v, i + 1)
            t[i] = log_ns
            v[i] = m.data
            i += 1
        return _trimmed(t, i), _trimmed(v, i)

    def _expected_count(self, topic: str, start_ns: int | None, stop_ns: int | None) -> int:
        """The topic's message count in the file, scaled to the window's share of the
        recording's duration when there is a window (an estimate: arrays sized with it grow
        or are trimmed, so a wrong estimate costs a copy, never a message)."""
        n = self.topics[topic][1]
        if start_ns is None and stop_ns is None:
            return n
        lo = self.start_ns if start_ns is None else max(start_ns, self.start_ns)
        hi = self.end_ns + 1 if stop_ns is None else min(stop_ns, self.end_ns + 1)
        span = self.end_ns + 1 - self.start_ns
        return min(n, int(np.ceil(n * max(hi - lo, 0) / span * 1.02)) + 16)

    def read_truth(
        self,
        kinds: Collection[str] | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
    ) -> TruthSeries:
        """Ground truth of a simulator recording; fields are None for absent topics.

        Parameters
        ----------
        kinds : collection of str, optional
            Only these :class:`TruthSeries` fields (e.g. ``{"camera_pose", "gait_phase"}``);
            default all. The others stay None (the IMU's pose alone is 8 MB per 10 minutes).
        start_ns, stop_ns : int, optional
            Only the messages whose log time is in ``[start_ns, stop_ns)``, nanoseconds
            (default the whole file). The window is on log time in every field, also where
            the returned stamps are header stamps (poses, heel strikes); only the part of
            the file holding the window is read.

        Returns
        -------
        TruthSeries
            The requested fields present in the file, in log-time order.

        Notes
        -----
        The values go straight into arrays sized from the topics' message counts (scaled to
        the window's share of the recording), with no per-message Python objects kept, so
        reading holds about what it returns; a count that is wrong in the file costs a
        regrowth or a trim, never a message.
        """
        out: dict[str, Any] = {}
        present = {
            k: topic
            for k, topic in TRUTH_TOPICS.items()
            if self.topics.get(topic, ("",))[0] == TRUTH_MSGTYPES[k]
            and (kinds is None or k in kinds or (k == "heel_strike" and "heel_strike_ns" in kinds))
        }
        if not present:
            return TruthSeries()
        width = {"camera_pose": 7, "imu_pose": 7, "ground_plane": 4}
        n = {k: self._expected_count(topic, start_ns, stop_ns) for k, topic in present.items()}
        stamps = {k: np.empty(n[k], dtype=np.int64) for k in present}
        vals = {
            k: np.empty((n[k], width[k]) if k in width else n[k], dtype=np.float64)
            for k in present
            if k != "heel_strike"
        }
        count = dict.fromkeys(present, 0)
        key_of = {topic: k for k, topic in present.items()}
        for topic, log_ns, m in self.messages(
            list(present.values()), start_ns=start_ns, stop_ns=stop_ns
        ):
            k = key_of[topic]
            i = count[k]
            if i == len(stamps[k]):  # more messages than the file's count says
                stamps[k] = _room(stamps[k], i + 1)
                if k in vals:
                    vals[k] = _room(vals[k], i + 1)
            count[k] = i + 1
            if k in ("camera_pose", "imu_pose"):
                p, q = m.pose.position, m.pose.orientation
                stamps[k][i] = header_ns(m)
                vals[k][i] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
            elif k == "heel_strike":
                stamps[k][i] = int(m.stamp.sec) * 1_000_000_000 + int(m.stamp.nanosec)
            elif k == "ground_plane":
                stamps[k][i] = log_ns
                vals[k][i] = np.asarray(m.coef, dtype=np.float64)
            else:
                stamps[k][i] = log_ns
                vals[k][i] = m.data
        from scipy.spatial.transform import Rotation

        for k in present:
            t = _trimmed(stamps[k], count[k])
            if k == "heel_strike":
                out["heel_strike_ns"] = t
                continue
            v = _trimmed(vals[k], count[k])
            if k in ("camera_pose", "imu_pose"):
                T = np.tile(np.eye(4), (len(v), 1, 1))
                if len(v):
                    T[:, :3, :3] = Rotation.from_quat(v[:, 3:7]).as_matrix()
                T[:, :3, 3] = v[:, :3]
                out[k] = StampedArray(t, T)
            elif k == "ground_visible":
                out[k] = StampedArray(t, v.astype(bool))
            else:
                out[k] = StampedArray(t, v)
        return TruthSeries(**out)

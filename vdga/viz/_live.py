"""Streaming processing with bounded latency: a reader thread, a bounded queue, a processor.

The reader (a recording played back, the simulator, a RealSense camera) puts depth frames into
a queue of ``queue_frames`` slots. In live mode, when processing falls behind, the *oldest*
queued frame is dropped and counted, so the queue never grows and the frame being processed
is at most ``queue_frames`` frames old. In lossless mode (``vdga view``: a recording shown
whole) the reader blocks instead. IMU, FSR, camera-info and intensity records go through a
second bounded queue and are logged in batches.

Per frame the processor fits the ground (:class:`vdga.ground.NormalRansacGround`) with the
IMU's gravity prior and logs depth, cloud, plane, camera pose and the ground series.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from vdga._errors import InputError
from vdga.conventions import NS_PER_S, FrameStatus
from vdga.geometry import MountCalibration, PinholeCamera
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
from vdga.viz._base import Visualizer

__all__ = [
    "BagSource",
    "DropQueue",
    "LiveStats",
    "Source",
    "parse_source",
    "run_stream",
]


# -- the bounded queue -------------------------------------------------------------------


class DropQueue:
    """A bounded FIFO between one producer and one consumer thread.

    ``put`` with ``drop=True`` never blocks: when full, the oldest item is discarded and
    counted in :attr:`dropped` (the freshest data wins, latency stays bounded). With
    ``drop=False`` it blocks until there is room (lossless back-pressure).

    Parameters
    ----------
    maxsize : int
        Capacity (>= 1).
    """

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise InputError(f"queue size must be >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self._items: deque[Any] = deque()
        self._cond = threading.Condition()
        self._closed = False
        self.dropped = 0
        self.put_count = 0
        self.max_depth = 0

    def put(self, item: Any, *, drop: bool) -> None:
        with self._cond:
            if drop:
                if len(self._items) >= self.maxsize:
                    self._items.popleft()
                    self.dropped += 1
            else:
                while len(self._items) >= self.maxsize and not self._closed:
                    self._cond.wait()
            self._items.append(item)
            self.put_count += 1
            self.max_depth = max(self.max_depth, len(self._items))
            self._cond.notify_all()

    def get(self, timeout: float) -> Any | None:
        """The oldest item, or None after ``timeout`` seconds without one."""
        with self._cond:
            if not self._items:
                self._cond.wait(timeout)
            if not self._items:
                return None
            item = self._items.popleft()
            self._cond.notify_all()
            return item

    def drain(self) -> list[Any]:
        """Every queued item, oldest first (empty list when none)."""
        with self._cond:
            items = list(self._items)
            self._items.clear()
            self._cond.notify_all()
            return items

    def close(self) -> None:
        """No more puts; a blocked producer is released."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


# -- sources -----------------------------------------------------------------------------


class Source(Protocol):
    """Where records come from. A context manager; :meth:`records` yields them in time order.

    Attributes
    ----------
    name : str
        Shown in the viewer.
    camera : PinholeCamera or None
        Intrinsics when known before the first record.
    mount : MountCalibration or None
        Camera-IMU mount (world-frame normals need it).
    series : dict
        Whole-recording series read up front (``imu``, ``fsr``, ``truth``); empty for a live
        source, whose IMU and FSR come through :meth:`records`.
    """

    name: str
    camera: PinholeCamera | None
    mount: MountCalibration | None
    series: dict[str, Any]

    def __enter__(self) -> Source: ...
    def __exit__(self, *exc: object) -> None: ...
    def records(self) -> Iterator[Record]: ...


class BagSource:
    """A recording read with :func:`vdga.io.open_recording`.

    Parameters
    ----------
    path : path
        ROS1 ``.bag``, ROS2 bag folder or ``.mcap``.
    mount : MountCalibration or path, optional
        Default: ``<stem>.mount.yaml`` beside the recording when present.
    topics : TopicMap
    preload_series : bool
        Read IMU, FSR and truth whole first (``vdga view``: heel strikes and phase labels need
        the whole FSR series) and stream only camera records; otherwise stream everything.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        mount: MountCalibration | str | Path | None = None,
        topics: TopicMap | None = None,
        preload_series: bool = False,
    ) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self.topics = topics or TopicMap()
        self.preload_series = preload_series
        self._mount_arg = mount
        self.mount: MountCalibration | None = None
        self.camera: PinholeCamera | None = None
        self.series: dict[str, Any] = {}
        self._rec = None

    def __enter__(self) -> BagSource:
        from vdga.io import find_sidecar_mount, open_recording, read_mount

        mount = self._mount_arg
        if mount is None:
            mount = find_sidecar_mount(self.path)
        if mount is not None and not isinstance(mount, MountCalibration):
            mount = read_mount(mount)
        self.mount = mount
        self._rec = open_recording(self.path, topics=self.topics).__enter__()
        self.camera = self._rec.intrinsics(mount)
        if self.preload_series:
            self.series = _read_series(self._rec)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._rec is not None:
            self._rec.__exit__(None, None, None)
            self._rec = None

    def records(self) -> Iterator[Record]:
        kinds = {StreamKind.DEPTH, StreamKind.INTENSITY, StreamKind.CAM_INFO}
        if not self.preload_series:
            kinds |= {StreamKind.IMU, StreamKind.HEEL_PRESSURE}
        present = {k for k in kinds if self._rec.has(k)}
        yield from self._rec.stream(present, require=False)


def _read_series(rec) -> dict[str, Any]:
    """IMU, FSR (+ heel strikes, phase labels) and truth of a recording, as arrays."""
    out: dict[str, Any] = {}
    if rec.has(StreamKind.IMU):
        imu = rec.read_imu()
        ok = imu.finite
        t = np.asarray(imu.stamp_ns, np.int64)[ok]
        order = np.argsort(t, kind="stable")
        keep = order[np.concatenate([[True], np.diff(t[order]) > 0])] if t.size else order
        out["imu"] = (t[keep], imu.gyro_rad_s[ok][keep], imu.accel_m_s2[ok][keep],
                      imu.quat_xyzw[ok][keep])  # fmt: skip
    if rec.has(StreamKind.HEEL_PRESSURE):
        t, v = rec.read_heel_pressure()
        t = np.asarray(t, np.int64)
        v = np.asarray(v, np.float64)
        ok = np.isfinite(v)
        t, v = t[ok], v[ok]
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        out["fsr"] = (t[keep], v[keep])
    out["truth"] = rec.read_truth()
    return out


class SimSource(BagSource):
    """A walk simulated into a temporary recording, then played back (``--source sim``).

    Parameters
    ----------
    terrain : str
        Simulator preset (``level``, ``ramp:<deg>``, ``stairs``, ``clutter``, ``hallway``).
    duration_s : float
    seed : int
    """

    def __init__(
        self, *, terrain: str = "hallway", duration_s: float = 10.0, seed: int = 1, **kw: Any
    ) -> None:
        import tempfile

        self._tmp = tempfile.TemporaryDirectory(prefix="vdga-live-sim-")
        super().__init__(Path(self._tmp.name) / "sim.bag", **kw)
        self.terrain = terrain
        self.duration_s = duration_s
        self.seed = seed
        self.name = f"sim:{terrain}"

    def __enter__(self) -> SimSource:
        from vdga.sim import WalkConfig, simulate_walk

        result = simulate_walk(
            self.path,
            WalkConfig(terrain=self.terrain, duration_s=self.duration_s, seed=self.seed),
        )
        if self._mount_arg is None:
            self._mount_arg = result.mount
        super().__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        super().__exit__(*exc)
        self._tmp.cleanup()


def parse_source(spec: str, **kw: Any) -> Source:
    """A source from ``bag:PATH``, ``sim[:TERRAIN]`` or ``realsense``.

    Keyword arguments go to the source (``mount``, ``duration_s``...).
    """
    kind, _, arg = spec.partition(":")
    if kind == "bag":
        if not arg:
            raise InputError("--source bag needs a path: bag:walk.bag")
        kw.pop("duration_s", None)
        kw.pop("seed", None)
        return BagSource(arg, **kw)
    if kind == "sim":
        return SimSource(terrain=arg or "hallway", **kw)
    if kind == "realsense":
        from vdga.viz._realsense import RealSenseSource

        kw.pop("duration_s", None)
        kw.pop("seed", None)
        kw.pop("preload_series", None)
        return RealSenseSource(**kw)
    raise InputError(f"unknown source {spec!r}: expected bag:PATH, sim[:TERRAIN] or realsense")


# -- orientation -------------------------------------------------------------------------


class _Orientation:
    """Camera orientation R_WC at camera stamps from the IMU samples seen so far.

    Holds either a whole recording's IMU series (``vdga view``) or a bounded history of the
    newest samples (live), and asks the ground pass's
    :func:`vdga.pipeline.camera_orientations` (one frame's cost does not grow with the
    recording). A query up to ``max_extrapolation_s`` outside the samples takes the nearest
    one (live: the newest sample lags the frame); beyond that there is no orientation.
    """

    def __init__(self, maxlen: int = 1024, max_extrapolation_s: float = 0.1) -> None:
        self.maxlen = maxlen
        self.max_extrapolation_s = max_extrapolation_s
        self._t = np.zeros(0, np.int64)
        self._q = np.zeros((0, 4))

    def extend(self, t: np.ndarray, quat_xyzw: np.ndarray) -> None:
        """Append samples (stamps increasing; non-finite or repeated ones are skipped)."""
        t = np.asarray(t, np.int64)
        q = np.asarray(quat_xyzw, np.float64)
        ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
        t, q = t[ok], q[ok]
        if self._t.size:
            newer = t > self._t[-1]
            t, q = t[newer], q[newer]
        if t.size:
            self._t = np.concatenate([self._t, t])[-self.maxlen :]
            self._q = np.concatenate([self._q, q])[-self.maxlen :]

    def R_WC(self, cam_stamp_ns: int, mount: MountCalibration) -> np.ndarray | None:
        from vdga.pipeline import camera_orientations

        if self._t.size == 0:
            return None
        R = camera_orientations(
            self._t, self._q, np.array([cam_stamp_ns], np.int64), mount,
            max_extrapolation_s=self.max_extrapolation_s,
        )[0]  # fmt: skip
        return R if np.isfinite(R[0, 0]) else None


# -- the loop ----------------------------------------------------------------------------


@dataclass
class LiveStats:
    """What a streaming run did (``--json`` output of ``vdga live``).

    Attributes
    ----------
    frames_read, frames_processed, frames_dropped : int
        Depth frames from the source, fitted and logged, and dropped by the bounded queue.
    samples_read, samples_dropped : int
        IMU/FSR/intensity/camera-info records, and those the sample queue dropped.
    frames_ok, frames_no_plane, frames_invalid : int
        Ground status of the processed frames.
    latency_ms_median, latency_ms_max : float
        From a frame's arrival in the queue to the end of its logging.
    process_ms_median : float
        Processing time of one frame (ground fit + logging).
    max_queue_frames : int
        Deepest the frame queue got (never above its size).
    wall_s : float
    realtime, lossless : bool
    """

    frames_read: int = 0
    frames_processed: int = 0
    frames_dropped: int = 0
    samples_read: int = 0
    samples_dropped: int = 0
    frames_ok: int = 0
    frames_no_plane: int = 0
    frames_invalid: int = 0
    latency_ms_median: float = float("nan")
    latency_ms_max: float = float("nan")
    process_ms_median: float = float("nan")
    max_queue_frames: int = 0
    wall_s: float = 0.0
    realtime: bool = False
    lossless: bool = True
    skipped: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and v != v else v) for k, v in d.items()}


class _Reader(threading.Thread):
    """Producer: paces (``realtime``) and queues the source's records."""

    def __init__(
        self,
        records: Iterable[Record],
        frames: DropQueue,
        samples: DropQueue,
        *,
        realtime: bool,
        drop: bool,
        max_frames: int | None,
        speed: float,
    ) -> None:
        super().__init__(name="vdga-live-reader", daemon=True)
        self.records = records
        self.frames = frames
        self.samples = samples
        self.realtime = realtime
        self.drop = drop
        self.max_frames = max_frames
        self.speed = speed
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.n_frames = 0
        self.n_samples = 0

    def run(self) -> None:
        t0_stamp = t0_wall = None
        try:
            for r in self.records:
                if self.stop.is_set():
                    break
                if self.realtime:
                    if t0_stamp is None:
                        t0_stamp, t0_wall = r.stamp_ns, time.monotonic()
                    due = t0_wall + (r.stamp_ns - t0_stamp) / NS_PER_S / self.speed
                    wait = due - time.monotonic()
                    if wait > 0:
                        self.stop.wait(wait)
                if isinstance(r, DepthFrame):
                    self.frames.put((time.monotonic(), r), drop=self.drop)
                    self.n_frames += 1
                    if self.max_frames is not None and self.n_frames >= self.max_frames:
                        break
                else:
                    self.samples.put(r, drop=self.drop)
                    self.n_samples += 1
        except BaseException as exc:  # re-raised in the processing thread
            self.error = exc
        finally:
            self.frames.close()
            self.samples.close()


class _Processor:
    """Consumer: ground fit and logging of each frame; batches of samples."""

    def __init__(
        self,
        viz: Visualizer,
        camera: PinholeCamera | None,
        mount: MountCalibration | None,
        ground: bool,
        stats: LiveStats,
        truth: Any = None,
        imu_series: tuple[np.ndarray, ...] | None = None,
    ) -> None:
        self.viz = viz
        self.camera = camera
        self.mount = mount
        self.stats = stats
        self.orientation = _Orientation()
        self.ground = None
        if ground:
            from vdga.pipeline import GroundPass

            # The ground pass's per-frame part (what vdga ground / process / gait run).
            self.ground = GroundPass(camera=camera, mount=mount, random_state=0)
        self.truth_pose = truth.camera_pose if truth is not None else None
        if imu_series is not None:
            # The whole recording's series: no history bound, and the ground pass's end rule.
            from vdga.pipeline import DEFAULT_MAX_EXTRAPOLATION_S

            self.orientation = _Orientation(
                maxlen=len(imu_series[0]) + 1, max_extrapolation_s=DEFAULT_MAX_EXTRAPOLATION_S
            )
            self.orientation.extend(imu_series[0], imu_series[3])
        if camera is not None:
            viz.log_camera(camera)
        # Bounded: a live session may run for hours.
        self.latencies: deque[float] = deque(maxlen=20_000)
        self.process_ms: deque[float] = deque(maxlen=20_000)

    def samples(self, items: list[Record]) -> None:
        imu = [r for r in items if isinstance(r, ImuSample)]
        fsr = [r for r in items if isinstance(r, HeelPressureSample)]
        for r in items:
            if isinstance(r, CameraInfo):
                if self.camera != r.camera:
                    self.camera = r.camera
                    self.viz.log_camera(r.camera)
            elif isinstance(r, IntensityFrame):
                self.viz.log_intensity(r.stamp_ns, r.intensity)
        if imu:
            t = np.fromiter((r.stamp_ns for r in imu), np.int64, len(imu))
            q = np.stack([r.quat_xyzw for r in imu])
            self.viz.log_imu(t, np.stack([r.gyro_rad_s for r in imu]),
                             np.stack([r.accel_m_s2 for r in imu]), q)  # fmt: skip
            self.orientation.extend(t, q)
        if fsr:
            t = np.fromiter((r.stamp_ns for r in fsr), np.int64, len(fsr))
            self.viz.log_fsr(t, np.fromiter((r.voltage_v for r in fsr), float, len(fsr)))

    def _R_WC(self, stamp_ns: int) -> np.ndarray | None:
        """Camera orientation in W at a camera stamp: IMU orientation through the mount."""
        if self.mount is None:
            return None
        return self.orientation.R_WC(stamp_ns, self.mount)

    def _truth_T(self, stamp_ns: int) -> np.ndarray | None:
        if self.truth_pose is None or len(self.truth_pose.stamp_ns) == 0:
            return None
        t = self.truth_pose.stamp_ns
        k = int(np.clip(np.searchsorted(t, stamp_ns), 0, len(t) - 1))
        if k > 0 and abs(t[k - 1] - stamp_ns) < abs(t[k] - stamp_ns):
            k -= 1
        return self.truth_pose.values[k]

    def frame(self, arrived: float, r: DepthFrame) -> None:
        t_start = time.perf_counter()
        viz = self.viz
        stats = self.stats
        viz.log_depth(r.stamp_ns, r.depth_m)
        R_WC = self._R_WC(r.stamp_ns)
        T_truth = self._truth_T(r.stamp_ns)
        if R_WC is None and T_truth is not None:
            R_WC = T_truth[:3, :3]
        n_w = np.full(3, np.nan)
        h = float("nan")
        if self.ground is not None and self.camera is not None:
            row = self.ground.frame(r, R_WC, camera=self.camera)
            n_w, h = row.normal_w, row.height_m
            if row.status == FrameStatus.OK:
                stats.frames_ok += 1
            elif row.status == FrameStatus.NO_PLANE:
                stats.frames_no_plane += 1
            else:
                stats.frames_invalid += 1
            if row.plane is not None:
                est = self.ground.estimator_
                viz.log_cloud(r.stamp_ns, est.points_c_, est.inlier_mask_)
        T = T_truth
        if T is None and R_WC is not None:
            T = np.eye(4)
            T[:3, :3] = R_WC
            T[2, 3] = h if h == h else 0.0  # no odometry: camera at its height over the origin
        if T is not None:
            viz.log_camera_pose(r.stamp_ns, T)
            viz.log_plane(r.stamp_ns, n_w, h, T)
        ix = float(np.degrees(np.arctan2(-n_w[1], n_w[2])))
        iy = float(np.degrees(np.arctan2(n_w[0], n_w[2])))
        viz.log_ground_series(r.stamp_ns, ix, iy, h)
        stats.frames_processed += 1
        self.process_ms.append((time.perf_counter() - t_start) * 1e3)
        self.latencies.append((time.monotonic() - arrived) * 1e3)


def _log_preloaded(viz: Visualizer, series: dict[str, Any], skipped: list[str]) -> None:
    """Whole-recording series: IMU, FSR with heel strikes, phase labels, truth trajectory."""
    imu = series.get("imu")
    if imu is not None and len(imu[0]):
        viz.log_imu(*imu)
    fsr = series.get("fsr")
    truth = series.get("truth")
    if fsr is not None and len(fsr[0]) >= 2:
        from vdga.gait import HeelStrikeDetector, label_phase

        try:
            strikes = HeelStrikeDetector().detect(*fsr).heel_strikes_ns_
        except InputError as exc:
            skipped.append(f"heel strikes: {exc}")
            strikes = np.zeros(0, np.int64)
        viz.log_fsr(fsr[0], fsr[1], strikes)
        if imu is not None and len(strikes) >= 2:
            ref = label_phase(imu[0], strikes).phase
            true = None
            if truth is not None and truth.gait_phase is not None:
                tp = truth.gait_phase
                # Nearest sample, not linear interpolation: the phase wraps from 1 to 0.
                k = np.clip(np.searchsorted(tp.stamp_ns, imu[0]), 0, len(tp.stamp_ns) - 1)
                true = np.asarray(tp.values, dtype=np.float64)[k]
            viz.log_phase(imu[0], ref, None, true)
    if truth is not None and truth.camera_pose is not None and len(truth.camera_pose.stamp_ns):
        viz.log_trajectory(truth.camera_pose.stamp_ns, truth.camera_pose.values, name="truth")


def run_stream(
    source: Source,
    viz: Visualizer,
    *,
    realtime: bool = False,
    drop: bool | None = None,
    queue_frames: int = 2,
    queue_samples: int = 4096,
    ground: bool = True,
    max_frames: int | None = None,
    speed: float = 1.0,
    progress: Callable[[LiveStats], None] | None = None,
    progress_every_s: float = 1.0,
) -> LiveStats:
    """Process a source's records into a visualiser, frames through a bounded queue.

    Parameters
    ----------
    source : Source
        An entered source (its ``records()`` is read on a second thread).
    viz : Visualizer
    realtime : bool
        Pace the reader by the records' stamps (a recording behaves like the live sensor).
    drop : bool, optional
        Drop the oldest queued frame when processing falls behind (bounded latency) rather
        than blocking the reader (lossless). Default: ``realtime``.
    queue_frames : int
        Frame-queue size: the bound on how many frames wait.
    queue_samples : int
        Sample-queue size (IMU/FSR/intensity records).
    ground : bool
        Fit the ground per frame (else log the raw streams only).
    max_frames : int, optional
        Stop after this many frames read.
    speed : float
        Playback speed factor with ``realtime`` (2.0 = twice as fast as recorded).
    progress : callable, optional
        ``progress(stats)`` about every ``progress_every_s`` seconds.

    Returns
    -------
    LiveStats
    """
    drop = realtime if drop is None else drop
    stats = LiveStats(realtime=realtime, lossless=not drop)
    series = source.series
    proc = _Processor(
        viz, source.camera, source.mount, ground, stats,
        truth=series.get("truth"), imu_series=series.get("imu"),
    )  # fmt: skip
    if source.mount is None:
        stats.skipped.append("world frame: no mount calibration (no world normals)")
    if series:
        _log_preloaded(viz, series, stats.skipped)
    frames = DropQueue(queue_frames)
    samples = DropQueue(queue_samples)
    reader = _Reader(
        source.records(), frames, samples,
        realtime=realtime, drop=drop, max_frames=max_frames, speed=speed,
    )  # fmt: skip
    t0 = time.monotonic()
    last = t0
    reader.start()
    try:
        while True:
            proc.samples(samples.drain())
            item = frames.get(timeout=0.05)
            if item is None:
                if frames.closed and not len(frames) and not len(samples):
                    break
                continue
            proc.samples(samples.drain())  # what arrived before this frame
            proc.frame(*item)
            if progress is not None and time.monotonic() - last >= progress_every_s:
                last = time.monotonic()
                _fill(stats, reader, frames, samples, proc, t0)
                progress(stats)
    finally:
        reader.stop.set()
        frames.close()
        samples.close()
        reader.join(timeout=5.0)
        viz.flush()
    if reader.error is not None:
        raise reader.error
    _fill(stats, reader, frames, samples, proc, t0)
    return stats


def _fill(stats, reader, frames, samples, proc, t0) -> None:
    stats.frames_read = reader.n_frames
    stats.samples_read = reader.n_samples
    stats.frames_dropped = frames.dropped
    stats.samples_dropped = samples.dropped
    stats.max_queue_frames = frames.max_depth
    stats.wall_s = time.monotonic() - t0
    if proc.latencies:
        with contextlib.suppress(ValueError):
            stats.latency_ms_median = float(np.median(proc.latencies))
            stats.latency_ms_max = float(np.max(proc.latencies))
            stats.process_ms_median = float(np.median(proc.process_ms))

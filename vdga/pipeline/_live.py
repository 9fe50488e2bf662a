"""Streaming processing with bounded latency: a reader thread, a bounded queue, a processor.

The engine of ``vdga view`` and ``vdga live``. The reader (a source of
:mod:`vdga.pipeline._sources`: a recording played back, the simulator, a RealSense camera)
puts depth frames into a queue of ``queue_frames`` slots. In live mode, when processing falls
behind, the *oldest* queued frame is dropped and counted, so the queue never grows and the
frame being processed is at most ``queue_frames`` frames old. In lossless mode (``vdga view``:
a recording shown whole) the reader blocks instead. IMU, FSR, camera-info and intensity records
go through a second bounded queue and are logged in batches.

Per frame the processor fits the ground (:class:`vdga.ground.GroundPass`, the per-frame part
every command runs) with the IMU's gravity prior; the visualizer draws it
(:func:`vdga.viz.log_ground_frame`, the same views as ``vdga process``). The orientation comes
from the IMU through the mount only: without a mount there is no pose and no world normal
(the simulator's true pose is shown as the truth trajectory, never as the estimate).
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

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
)

__all__ = ["DropQueue", "LiveStats", "run_stream"]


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


# -- orientation -------------------------------------------------------------------------


class _Orientation:
    """Camera orientation R_WC at camera stamps from the IMU samples seen so far.

    Holds either a whole recording's IMU series (``vdga view``) or a bounded history of the
    newest samples (live), and asks the ground pass's
    :func:`vdga.geometry.camera_orientations` (one frame's cost does not grow with the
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
        from vdga.geometry import camera_orientations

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
    """Consumer: ground fit and logging of each frame; batches of samples.

    The orientation is the IMU's through the mount only (none without a mount): the
    simulator's truth reaches the viewer as the truth trajectory, never as the estimate.
    """

    def __init__(
        self,
        viz,
        camera: PinholeCamera | None,
        mount: MountCalibration | None,
        ground: bool,
        stats: LiveStats,
        imu_series: tuple[np.ndarray, ...] | None = None,
    ) -> None:
        self.viz = viz
        self.camera = camera
        self.mount = mount
        self.stats = stats
        self.orientation = _Orientation()
        self.ground = None
        if ground:
            from vdga.ground import GroundPass

            # The ground pass's per-frame part (what vdga ground / process / gait run).
            self.ground = GroundPass(camera=camera, mount=mount, random_state=0)
        if imu_series is not None:
            # The whole recording's series: no history bound, and the ground pass's end rule.
            from vdga.geometry import DEFAULT_MAX_EXTRAPOLATION_S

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

    def frame(self, arrived: float, r: DepthFrame) -> None:
        from vdga.ground import inclinations_deg
        from vdga.viz import log_ground_frame

        t_start = time.perf_counter()
        stats = self.stats
        R_WC = self._R_WC(r.stamp_ns)
        row = None
        if self.ground is not None and self.camera is not None:
            row = self.ground.frame(r, R_WC, camera=self.camera)
            if row.status == FrameStatus.OK:
                stats.frames_ok += 1
            elif row.status == FrameStatus.NO_PLANE:
                stats.frames_no_plane += 1
            else:
                stats.frames_invalid += 1
        log_ground_frame(
            self.viz, r, row, R_WC, self.ground.estimator_ if row is not None else None
        )
        n_w = row.normal_w if row is not None else np.full(3, np.nan)
        h = row.height_m if row is not None else float("nan")
        ix, iy = inclinations_deg(n_w)
        self.viz.log_ground_series(r.stamp_ns, float(ix), float(iy), h)
        stats.frames_processed += 1
        self.process_ms.append((time.perf_counter() - t_start) * 1e3)
        self.latencies.append((time.monotonic() - arrived) * 1e3)


def _log_preloaded(viz, series: dict[str, Any], skipped: list[str]) -> None:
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
    source,
    viz,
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
    source : vdga.pipeline.Source
        An entered source (its ``records()`` is read on a second thread).
    viz : vdga.viz.Visualizer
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
    proc = _Processor(viz, source.camera, source.mount, ground, stats, imu_series=series.get("imu"))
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

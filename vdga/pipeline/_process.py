"""One streaming pass over one recording: ground per depth frame, gait per IMU sample.

Order of work (memory stays constant in the recording's length: depth images are never kept,
and the per-sample series go to files in the work folder, docs/pipeline.md "Memory"):

1. inventory of the streams;
2. one streaming pass over depth, IMU and FSR: the IMU and FSR samples and the per-frame
   results are appended to column files (:class:`vdga.pipeline._spill.SpillColumns`); depth
   frames wait in a short queue until the IMU covers them, then are estimated in batches
   (orientation interpolated for a whole batch at once from the IMU samples still in
   memory): ground plane per frame with the IMU's gravity prior, world normal through the
   mount, the 3-D views to Rerun;
3. heel strikes from the FSR (the gait stage's prelude);
4. the whole-walk stages, one time segment at a time (:mod:`vdga.pipeline._segments`; a
   recording up to ``pipeline.segment_s`` long is one segment): the tilt correction of the
   world normals, ground.csv, the simulator's truth (when present) and the errors against
   it, phase labels, the phase model (given, or trained on the first part of the walk and
   evaluated on the rest), gait.csv, the series to Rerun;
5. the statistics of the whole walk from the result columns (one column at a time),
   figures, summary.json, config.yaml.
"""

from __future__ import annotations

import errno
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vdga._errors import InputError, RecordingError, VdgaError
from vdga._log import logger
from vdga.config import VdgaConfig, config_hash, dump_config
from vdga.conventions import GROUND_COLUMNS, NS_PER_S, FrameStatus
from vdga.geometry import MountCalibration
from vdga.pipeline._frames import STATUS_CODES, FrameColumns
from vdga.pipeline._outputs import CsvTable, OutputFolder, file_sha256, input_fingerprint
from vdga.pipeline._segments import Segment, plan_segments, row_edges, stream_ranges
from vdga.pipeline._spill import SpillColumns
from vdga.records import StreamKind

__all__ = ["ProcessResult", "process_recording"]

#: Depth frames whose orientation is interpolated in one call.
_BATCH = 64
#: A depth frame waits at most this long (newest depth stamp minus its own) for the IMU.
_LOOKAHEAD_NS = 500_000_000
#: Samples per block when the series go to Rerun.
_SERIES_BLOCK = 8192
#: Rows per block when ground.csv is formatted (bounded transient memory).
_CSV_BLOCK = 8192
#: The .rrd stream is flushed to its file after this many depth images (2 s of sensor time at
#: the default 5 Hz): Rerun's writer otherwise falls behind a 15x-real-time pass and its queue
#: grows with the recording (~55 MB on a 10-minute walk).
_RRD_FLUSH_EVERY = 10
#: The pass's IMU and FSR columns (the per-frame ones are FrameColumns' spec).
_IMU_SPEC = {"t": (np.int64, ()), "quat": (np.float64, (4,)), "gyro": (np.float64, (3,)),
             "accel": (np.float64, (3,))}  # fmt: skip
_FSR_SPEC = {"t": (np.int64, ()), "v": (np.float64, ())}
#: Seconds of truth read beyond a segment (its stamps are on the camera or the log clock).
_TRUTH_MARGIN_NS = 1_000_000_000
#: The truth fields the metrics and the gait stage use (TruthSeries names).
_TRUTH_USED = ("camera_pose", "gait_phase", "heel_strike_ns", "ground_plane", "ground_visible")


def _interp_window(interpolate, t: np.ndarray, q: np.ndarray, query_ns: np.ndarray):
    """``interpolate(t, q, query_ns)`` on the samples from the one before the earliest query
    to the one after the latest (the same neighbours, so the same slerp)."""
    lo = max(int(np.searchsorted(t, query_ns.min(), side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t, query_ns.max(), side="left")) + 1, t.size)
    return interpolate(t[lo:hi], q[lo:hi], query_ns)


class _PeriodicFlush:
    """A visualizer whose Rerun stream is flushed to its sink every ``every`` depth images
    (bounded queue in the stream's writer); everything else is the wrapped visualizer's."""

    def __init__(self, viz, stream, every: int) -> None:
        self._viz, self._stream, self._every, self._n = viz, stream, every, 0

    def __getattr__(self, name: str):
        return getattr(self._viz, name)

    def log_depth(self, *args, **kwargs) -> None:
        self._viz.log_depth(*args, **kwargs)
        self._n += 1
        if self._n % self._every == 0:
            self._stream.flush()


@dataclass
class ProcessResult:
    """What :func:`process_recording` made.

    Attributes
    ----------
    recording : Path
    out_dir : Path
        Folder holding ground.csv, gait.csv, summary.json, recording.rrd, figures/.
    summary : dict
        The content of summary.json.
    """

    recording: Path
    out_dir: Path
    summary: dict = field(default_factory=dict)

    @property
    def skipped(self) -> list[str]:
        """What could not be done for this recording, one reason each."""
        return list(self.summary.get("skipped", []))


ProgressFn = Callable[[int, int, float], None]
"""``progress(done_frames, total_frames, frames_per_s)``."""


def _mount_digest(mount: MountCalibration | None) -> str | None:
    """SHA-256 of a mount's content (the same whether it came from a file or from code)."""
    if mount is None:
        return None
    import dataclasses
    import hashlib
    import json

    cam = dataclasses.asdict(mount.camera) if mount.camera is not None else None
    blob = json.dumps(
        [np.asarray(mount.T_cam_imu).tolist(), float(mount.timeshift_cam_imu_s), cam],
        sort_keys=True,
        default=float,
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def run_fingerprint(
    recording: Path,
    config: VdgaConfig,
    mount: MountCalibration | str | Path | None,
    gait_model: Path | None,
) -> dict[str, Any]:
    """What a recording's outputs are made from (the completion marker's content)."""
    from vdga import __version__

    if mount is not None and not isinstance(mount, MountCalibration):
        from vdga.io import read_mount

        mount = read_mount(mount)
    return {
        "input": input_fingerprint(recording),
        "config_sha256": config_hash(config),
        "mount_sha256": _mount_digest(mount),
        "gait_model_sha256": file_sha256(gait_model),
        "vdga_version": __version__,
    }


def process_recording(
    recording: str | Path,
    out_dir: str | Path,
    *,
    mount: MountCalibration | str | Path | None = None,
    config: VdgaConfig | None = None,
    gait_model: str | Path | None = None,
    progress: ProgressFn | None = None,
) -> ProcessResult:
    """Process one recording into ``out_dir`` (DESIGN.md "Processing outputs").

    Parameters
    ----------
    recording : path
        ROS1 ``.bag``, ROS2 bag folder or ``.mcap`` file.
    out_dir : path
        Output folder; files appear in it only when all are complete (see
        :class:`vdga.pipeline.OutputFolder`), the completion marker last.
    mount : MountCalibration or path, optional
        Camera-IMU mount (Kalibr camchain-imucam.yaml). Without one, ground normals stay
        out of the world frame (nx, ny, nz and inclinations empty) and that is reported.
    config : VdgaConfig, optional
        Settings; defaults everywhere when omitted.
    gait_model : path, optional
        A saved phase model (``vdga gait fit``); without one, and with an FSR, a model is
        trained on the first part of this walk and evaluated on the rest.
    progress : callable, optional
        ``progress(done, total, fps)`` called during the depth pass.

    Returns
    -------
    ProcessResult

    Raises
    ------
    RecordingError, ConfigError, CalibrationError
        On an unreadable recording or unusable settings (nothing is published then).
    """
    recording = Path(recording)
    config = config or VdgaConfig()
    if mount is not None and not isinstance(mount, MountCalibration):
        from vdga.io import read_mount

        mount = read_mount(mount)
    model_path = Path(gait_model) if gait_model is not None else None
    if not recording.exists():
        raise RecordingError(recording, "no such file or folder")
    if model_path is not None:
        from vdga.gait import load_model

        load_model(model_path)  # a bad model fails now, not after the depth pass
    marker = run_fingerprint(recording, config, mount, model_path)
    folder = OutputFolder(out_dir)
    try:
        with folder as work:
            summary = _Run(recording, work, mount, config, model_path, progress).run()
            marker["summary"] = {
                k: summary.get(k) for k in ("duration_s", "counts", "skipped", "timing")
            }
            folder.commit(marker)
    except OSError as exc:
        # The output side failing (a full disk: the run also spills its series there) is
        # one line for the user, like a bad input; nothing was published.
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EROFS):
            raise
        raise VdgaError(
            f"{out_dir}: cannot write the outputs of {recording.name} ({exc.strerror}); "
            "nothing was published (the run needs ~90 MB of free space per hour of recording "
            "for its work files, besides its outputs)"
        ) from None
    return ProcessResult(recording, Path(out_dir), summary)


# --------------------------------------------------------------------------------------


def _fmt(x: float, digits: int) -> str:
    """A float with fixed decimals; empty for NaN (CSV cells that are undefined)."""
    return "" if x != x else f"{x:.{digits}f}"


def _clean(stamp_ns: np.ndarray, ok: np.ndarray) -> bool:
    """Whether a collected series needs no cleaning: every row usable (``ok``) and the
    stamps strictly increasing (at least 2 rows)."""
    return bool(ok.all()) and stamp_ns.size >= 2 and bool(np.all(np.diff(stamp_ns) > 0))


def _usable_order(stamp_ns: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, int]:
    """Rows to keep of a series that is not clean, in stamp order: the ``ok`` rows sorted
    (stably) by stamp, the later of repeated stamps dropped (interpolation needs strictly
    increasing stamps); and how many repeated stamps were dropped. In memory: only a
    recording whose stamps need it pays for it."""
    idx = np.flatnonzero(ok)[np.argsort(stamp_ns[ok], kind="stable")]
    ts = stamp_ns[idx]
    keep = np.concatenate([[True], np.diff(ts) > 0]) if ts.size else np.zeros(0, bool)
    return idx[keep], int((~keep).sum())


def _gaps(stamp_ns: np.ndarray, factor: float) -> dict[str, Any]:
    """Rate and gaps of a stream from its stamps."""
    if stamp_ns.size < 2:
        return {"n": int(stamp_ns.size)}
    dt = np.diff(stamp_ns) / NS_PER_S
    med = float(np.median(dt))
    big = dt > factor * med if med > 0 else np.zeros(dt.shape, bool)
    return {
        "n": int(stamp_ns.size),
        "rate_hz": (1.0 / med) if med > 0 else None,
        "duration_s": float((stamp_ns[-1] - stamp_ns[0]) / NS_PER_S),
        "gaps": int(big.sum()),
        "max_gap_s": float(dt.max()),
        "non_increasing": int((dt <= 0).sum()),
    }


class _Run:
    """State of one processing run (one recording, one work folder)."""

    def __init__(
        self,
        recording: Path,
        work: Path,
        mount: MountCalibration | None,
        config: VdgaConfig,
        model_path: Path | None,
        progress: ProgressFn | None,
    ) -> None:
        self.recording = recording
        self.work = work
        self.mount = mount
        self.config = config
        self.model_path = model_path
        self.progress = progress
        self.skipped: list[str] = []
        self.notes: list[str] = []
        self.timing: dict[str, float] = {}
        self.summary: dict[str, Any] = {}
        self.imu_stats: dict | None = None  # rates and gaps of the streams (summary.json)
        self.fsr_stats: dict | None = None
        self.frame_stats: dict | None = None
        self.gait_stage = None  # GaitStage, from the gait prelude on
        self.frame_errors = None  # FrameErrors, from the segments on
        self.figures: list[str] = []
        self.shift_ns = round(mount.timeshift_cam_imu_s * NS_PER_S) if mount else 0

    def skip(self, what: str) -> None:
        logger.info("%s: skipped %s", self.recording.name, what)
        self.skipped.append(what)

    def _tick(self, name: str, t0: float) -> float:
        now = time.perf_counter()
        self.timing[name] = self.timing.get(name, 0.0) + (now - t0)
        return now

    # -- orchestration -------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        t_start = time.perf_counter()
        self._spill = self.work / ".spill"  # removed before the folder is published
        self._stores: list[SpillColumns] = []
        try:
            self._run()
            self._metrics()
            self._figures()
            self.timing["total"] = time.perf_counter() - t_start
            return self._write_summary()
        finally:
            if self.gait_stage is not None:
                self.gait_stage.close()  # gait.csv, when the run failed before its end
            for store in self._stores:
                store.close()
            import shutil

            shutil.rmtree(self._spill, ignore_errors=True)

    def _store(self, name: str, spec: dict) -> SpillColumns:
        store = SpillColumns(self._spill / name, spec)
        self._stores.append(store)
        return store

    def _run(self) -> None:
        from vdga.io import TRUTH_TOPICS, open_recording

        cfg = self.config
        with open_recording(self.recording, topics=cfg.topics) as rec:
            counts = {
                k.value: int(rec.topics.get(cfg.topics.topic(k), (None, 0))[1]) for k in StreamKind
            }
            self.counts = counts
            has_truth = any(str(topic).startswith("/truth/") for topic in rec.topics)
            want_truth = has_truth and cfg.pipeline.truth_metrics
            # The truth is read segment by segment after the pass; until then only its
            # topics' index is held.
            truth_topics = (
                {TRUTH_TOPICS[k] for k in (*_TRUTH_USED, "heel_strike") if k in TRUTH_TOPICS}
                if want_truth
                else set()
            )
            try:
                self.camera, cam_problem = rec.intrinsics(self.mount), None
            except RecordingError as exc:  # the IMU and FSR are still worth processing
                self.camera, cam_problem = None, str(exc)
            self.frames = self._store("frames", FrameColumns._SPEC)
            self.viz = self._open_viz()
            try:
                kinds = set()
                if counts["imu"]:
                    kinds.add(StreamKind.IMU)
                else:
                    self.skip("IMU: no messages on " + cfg.topics.imu)
                if counts["heel_pressure"]:
                    kinds.add(StreamKind.HEEL_PRESSURE)
                else:
                    self.skip("FSR: no messages on " + cfg.topics.heel_pressure)
                if counts["depth"] == 0:
                    self.skip("ground: no depth frames on " + cfg.topics.depth)
                elif self.camera is None:
                    self.skip("ground: " + (cam_problem or "no camera intrinsics (no /cam_info, no mount camera)"))
                else:
                    kinds.add(StreamKind.DEPTH)
                # Only these are read from now on: the other topics' index goes (the truth
                # the metrics do not use, camera info, intensity).
                rec.release_index({cfg.topics.topic(k) for k in kinds} | truth_topics)
                self._pass(rec, kinds, counts["depth"])
                rec.release_index(truth_topics)  # the streamed topics' index goes now
                self.frames.flush()
                self.frame_stats = (
                    _gaps(self.frames.column("stamp_ns"), cfg.pipeline.gap_factor)
                    if self.frames.n
                    else None
                )
                self.imu = self._finish_imu()
                self.fsr = self._finish_fsr()
                self._rec = rec if want_truth else None
                if not want_truth:
                    rec.close()  # nothing more is read: the bag's message index goes now
                self.has_depth = StreamKind.DEPTH in kinds
                self._plan_ranges()
                self._gait()
                self._whole_walk()
            finally:
                self._close_viz()

    # -- inputs --------------------------------------------------------------------------

    def _finish_imu(self) -> SpillColumns | None:
        """The IMU series collected by the pass, cleaned for interpolation and features
        (its statistics in ``self.imu_stats``)."""
        buf = self._imu_buf
        buf.flush()
        if buf.n == 0:
            return None
        t = buf.column("t")
        self.imu_stats = _gaps(t, self.config.pipeline.gap_factor)
        ok = np.empty(buf.n, bool)
        for lo, b in buf.blocks(("quat", "gyro", "accel")):
            ok[lo : lo + len(b["quat"])] = (
                np.isfinite(b["quat"]).all(axis=1)
                & np.isfinite(b["gyro"]).all(axis=1)
                & np.isfinite(b["accel"]).all(axis=1)
            )
        self.summary["imu_nonfinite"] = int((~ok).sum())
        if _clean(t, ok):
            # Already clean (the usual case): the pass's columns are used as they are.
            self.summary["imu_duplicate_stamps"] = 0
            return buf
        idx, n_dup = _usable_order(t, ok)
        self.summary["imu_duplicate_stamps"] = n_dup
        if idx.size < 2:
            self.skip("IMU: fewer than 2 usable samples")
            return None
        return self._reordered(buf, "imu_clean", idx)

    def _reordered(self, buf: SpillColumns, name: str, idx: np.ndarray) -> SpillColumns:
        """A new store of the rows ``idx`` of ``buf`` (the old one's files are removed)."""
        out = self._store(name, buf.spec)
        whole = buf.read(0, buf.n)
        out.extend(**{k: v[idx] for k, v in whole.items()})
        del whole
        out.flush()
        buf.close()
        return out

    def _finish_fsr(self) -> SpillColumns | None:
        buf = self._fsr_buf
        buf.flush()
        if buf.n == 0:
            return None
        t, v = buf.column("t"), buf.column("v")
        stats = _gaps(t, self.config.pipeline.gap_factor)
        self.fsr_stats = stats
        ok = np.isfinite(v)
        if _clean(t, ok):
            # Already clean (the usual case): the pass's columns are used as they are.
            stats["nonfinite"] = 0
            return buf
        idx, _ = _usable_order(t, ok)
        if idx.size < 2:
            self.skip("FSR: fewer than 2 usable samples")
            return None
        stats["nonfinite"] = int((~ok).sum())
        return self._reordered(buf, "fsr_clean", idx)

    # -- visualisation -------------------------------------------------------------------

    def _open_viz(self):
        from vdga.viz import NullVisualizer

        self._rr_stream = None
        if not self.config.pipeline.rrd:
            return NullVisualizer()
        import hashlib

        from vdga.viz import RerunVisualizer, open_recording_stream

        # One id per recording file: recordings of a study that share a name (s1/walk.bag,
        # s2/walk.bag) must not merge when opened together in the viewer. The stream carries
        # vdga's blueprint (the viz area's layout).
        digest = hashlib.sha1(str(self.recording.resolve()).encode()).hexdigest()[:8]
        stream, _ = open_recording_stream(
            save=self.work / "recording.rrd",
            recording_name=self.recording.name,
            recording_id=f"{self.recording.stem}-{digest}",
        )
        self._rr_stream = stream
        return _PeriodicFlush(RerunVisualizer(stream), stream, _RRD_FLUSH_EVERY)

    def _close_viz(self) -> None:
        self.viz.close()
        if self._rr_stream is not None:
            self._rr_stream.flush()
            self._rr_stream.disconnect()
            self._rr_stream = None

    # -- the pass ------------------------------------------------------------------------

    def _orientations(self, stamps_ns: np.ndarray) -> np.ndarray:
        """R_WC (B, 3, 3) of a batch of depth stamps; NaN where the IMU does not cover it.

        The ground pass's orientation (:func:`vdga.pipeline.camera_orientations`: slerp on a
        window of the IMU samples collected so far; clamped within 0.05 s of their ends, none
        beyond; IMU gaps > 0.1 s are not bridged). The window is the samples the IMU store
        still holds in memory (its last one or two blocks, >= 80 s at 100 Hz); frames older
        than that (an IMU far ahead of the depth stream) read theirs from its files.

        One known difference from ``vdga ground`` (which sees the whole series): a batch is
        released when the IMU is late by more than the 0.5 s lookahead, so if the IMU drops
        out for longer than that and then resumes, the (at most ~3) frames within 0.05 s
        after its last sample before the dropout are clamped here and have no orientation in
        ``vdga ground``. Holding them would need an unbounded queue during the dropout; the
        common case, an IMU that ends before the depth stream, is the same in both.
        """
        buf = self._imu_buf
        if self.mount is None or buf.n < 2:
            return np.full((len(stamps_ns), 3, 3), np.nan)
        b = buf.tail(("t", "quat"))
        earliest = int(stamps_ns.min()) + self.shift_ns - _LOOKAHEAD_NS
        if b["t"].size < 2 or (buf.tail_first_row() > 0 and b["t"][0] > earliest):
            lo = max(buf.searchsorted("t", earliest) - 2, 0)
            b = buf.read(lo, buf.n, ("t", "quat"))
        return self._gp.orientations(b["t"], b["quat"], stamps_ns)

    def _pass(self, rec, kinds: set, total: int) -> None:
        """The one streaming pass: IMU/FSR collected, depth frames estimated as they are ready.

        A depth frame waits (in a short queue) until an IMU sample at or after its instant
        on the IMU clock has arrived, so that its orientation is interpolated, not
        extrapolated; frames are estimated in batches (one slerp per batch). The queue holds
        at most ``_BATCH`` frames plus ``_LOOKAHEAD_NS`` of lookahead: memory stays constant.
        """
        from vdga.records import DepthFrame, HeelPressureSample, ImuSample

        # To files, a block at a time: the series of a long recording are not held.
        self._imu_buf = self._store("imu", _IMU_SPEC)
        self._fsr_buf = self._store("fsr", _FSR_SPEC)
        if StreamKind.DEPTH in kinds:
            self._start_depth(total)
        self.t0_ns = None
        imu_buf, fsr_buf = self._imu_buf, self._fsr_buf
        pending: list = []
        wait_imu = StreamKind.IMU in kinds and self.mount is not None
        shift = self.shift_ns
        perf = time.perf_counter
        t_read = 0.0
        a = perf()
        for r in rec.stream(kinds):
            if self.t0_ns is None:
                self.t0_ns = r.stamp_ns - (0 if isinstance(r, DepthFrame) else shift)
            if isinstance(r, DepthFrame):
                pending.append(r)
            elif isinstance(r, ImuSample):
                imu_buf.append(
                    t=r.stamp_ns, quat=r.quat_xyzw, gyro=r.gyro_rad_s, accel=r.accel_m_s2
                )
            elif isinstance(r, HeelPressureSample):
                fsr_buf.append(t=r.stamp_ns, v=r.voltage_v)
            if len(pending) >= _BATCH:
                # The batch is ready when its last frame is covered by the IMU (or the IMU is
                # late by more than the lookahead, e.g. it stopped).
                f = pending[_BATCH - 1]
                if (
                    not wait_imu
                    or (imu_buf.n and imu_buf.last("t") - shift >= f.stamp_ns)
                    or pending[-1].stamp_ns - f.stamp_ns > _LOOKAHEAD_NS
                ):
                    t_read += perf() - a
                    self._frames(pending[:_BATCH])
                    del pending[:_BATCH]
                    a = perf()
        t_read += perf() - a
        if pending:
            self._frames(pending)
        if self.t0_ns is None:
            self.t0_ns = 0
        # Reading and decoding every streamed message (depth, IMU, FSR) is the "read" stage.
        self.timing["read"] = t_read
        if StreamKind.DEPTH in kinds:
            self._end_depth()

    def _start_depth(self, total: int) -> None:
        from vdga.pipeline._ground_pass import GroundPass

        cfg = self.config
        self._gp = GroundPass(
            camera=self.camera, mount=self.mount, config=cfg.ground, random_state=0
        )
        if self.mount is None:
            self.skip("world frame: no mount calibration (nx, ny, nz and inclinations empty)")
        elif self.counts["imu"] == 0:
            self.skip("world frame: no IMU orientation (nx, ny, nz and inclinations empty)")
        self.viz.log_camera(self.camera)
        hz = cfg.pipeline.viz_frame_rate_hz
        self._viz_period_ns = int(NS_PER_S / hz) if hz > 0 else 0
        self._next_viz_ns = -(2**62)
        self._n_exc = 0
        self._n_no_orientation = 0
        self._done = 0
        self._total = total
        self._t_pass = time.perf_counter()
        self._last_report = self._t_pass
        self._st = dict.fromkeys(("orientation", "ground", "viz", "ground_csv"), 0.0)

    def _frames(self, batch: list) -> None:
        """Estimate the ground of a batch of depth frames, write their rows, log them."""
        perf = time.perf_counter
        cfg = self.config
        st = self._st
        gp, viz, frames = self._gp, self.viz, self.frames
        b = perf()
        stamps = np.fromiter((r.stamp_ns for r in batch), np.int64, len(batch))
        R_WC_all = self._orientations(stamps)
        c = perf()
        st["orientation"] += c - b
        t_ground = t_viz = t_write = 0.0
        for k, r in enumerate(batch):
            f0 = perf()
            R_WC = R_WC_all[k]
            # The ground pass's per-frame part: gravity prior, estimate, world normal.
            row = gp.frame(r, R_WC)
            plane, has_R = row.plane, row.has_orientation
            n_c, n_w, h = row.normal_c, row.normal_w, row.height_m
            f1 = perf()
            ok = row.status == FrameStatus.OK
            if plane is None:
                self._n_exc += 1
            if not has_R:
                self._n_no_orientation += 1
            # The 3-D views (pose, plane patch, depth image, cloud) at most viz_hz of sensor
            # time: each Rerun log costs 0.3-1.7 ms here; the series are complete.
            if r.stamp_ns >= self._next_viz_ns:
                self._next_viz_ns = r.stamp_ns + self._viz_period_ns
                if has_R:
                    T = np.eye(4)
                    T[:3, :3] = R_WC
                    # No odometry here: the camera sits at its height above the origin.
                    T[2, 3] = h if ok else 0.0
                    viz.log_camera_pose(r.stamp_ns, T)
                    viz.log_plane(r.stamp_ns, n_w, h, T)
                viz.log_depth(r.stamp_ns, r.depth_m)
                if plane is not None:
                    viz.log_cloud(r.stamp_ns, gp.estimator_.points_c_, gp.estimator_.inlier_mask_)
            f2 = perf()
            frames.append(
                stamp_ns=r.stamp_ns, status=STATUS_CODES[row.status], normal_w=n_w, normal_c=n_c,
                height_m=h, inliers=row.inliers, inlier_ratio=row.inlier_ratio,
                quality=row.quality, ms=(f2 - f0) * 1e3,
            )  # fmt: skip
            f3 = perf()
            t_ground += f1 - f0
            t_viz += f2 - f1
            t_write += f3 - f2
        st["ground"] += t_ground
        st["viz"] += t_viz
        st["ground_csv"] += t_write
        self._done += len(batch)
        now = perf()
        if self.progress is not None and now - self._last_report >= cfg.pipeline.progress_every_s:
            self._last_report = now
            self.progress(self._done, self._total, self._done / max(now - self._t_pass, 1e-9))

    def _end_depth(self) -> None:
        wall = time.perf_counter() - self._t_pass
        done = self._done
        if self.progress is not None:
            self.progress(done, self._total, done / max(wall, 1e-9))
        self.timing.update(self._st)
        self.timing["depth_pass"] = wall
        self.summary["depth_frames_with_exception"] = self._n_exc
        self.summary["depth_frames_without_orientation"] = self._n_no_orientation
        if done == 0:
            self.skip("ground: the depth topic has no readable frames")

    # -- the whole-walk stages, one segment at a time -------------------------------------

    def _plan(self) -> list[Segment]:
        """The run's segments: equal numbers of rows of its main stream (the IMU, else the
        depth frames, else the FSR), at most ``pipeline.segment_s`` of its samples each."""
        pc = self.config.pipeline
        for store, col, shift, stats in (
            (self.imu, "t", 0, self.imu_stats),
            (self.frames if self.has_depth else None, "stamp_ns", self.shift_ns, self.frame_stats),
            (self.fsr, "t", 0, self.fsr_stats),
        ):
            if store is None or store.n < 2 or not (stats or {}).get("rate_hz"):
                continue
            rate = stats["rate_hz"]
            rows = row_edges(store.n, rate, pc.segment_s)
            # Boundaries at those rows' stamps (non-decreasing even where stamps go back).
            edges = [int(store.read(r, r + 1, [col])[col][0]) + shift for r in rows]
            return plan_segments(list(np.maximum.accumulate(edges)) if edges else [],
                                 pc.segment_margin_s)  # fmt: skip
        return plan_segments([], pc.segment_margin_s)

    def _plan_ranges(self) -> None:
        """The run's segments and each stream's rows in them."""
        segs = self._plan()
        self.segments = segs
        if len(segs) > 1:
            self.notes.append(
                f"processed in {len(segs)} segments of <= {self.config.pipeline.segment_s / 60:.3g} "
                "min of samples (pipeline.segment_s; docs/pipeline.md, 'Long recordings in "
                "segments')"
            )
        self.ranges = {}
        for name, store, col, shift in (
            ("imu", self.imu, "t", 0),
            ("fsr", self.fsr, "t", 0),
            ("frames", self.frames if self.has_depth else None, "stamp_ns", self.shift_ns),
        ):
            if store is not None and store.n:
                self.ranges[name] = stream_ranges(
                    lambda v, side, st=store, c=col: st.searchsorted(c, v, side),
                    store.n, segs, shift,
                )  # fmt: skip

    def _whole_walk(self) -> None:
        """Tilt correction, ground.csv, truth, gait, gait.csv and the series to Rerun, one
        segment at a time (one segment, the whole walk, up to ``pipeline.segment_s``)."""
        from vdga.pipeline._metrics import FrameErrors
        from vdga.pipeline._segments import SegmentData

        segs, ranges = self.segments, self.ranges
        self.frame_errors = FrameErrors(self)
        self._tilt_begin()
        table = CsvTable(self.work / "ground.csv", GROUND_COLUMNS) if self.has_depth else None
        try:
            for seg in segs:
                if not seg.whole:
                    logger.info(
                        "%s: whole-walk stages, segment %d of %d",
                        self.recording.name, seg.index + 1, seg.count,
                    )  # fmt: skip
                data = SegmentData(seg)
                for name, store in (("imu", self.imu), ("fsr", self.fsr), ("frames", self.frames)):
                    if name not in ranges:
                        continue
                    (lo, hi), (c0, c1) = ranges[name][seg.index]
                    setattr(data, name, store.read(lo, hi))
                    setattr(data, f"{name}_core", slice(c0 - lo, c1 - lo))
                    setattr(data, f"{name}_row0", c0)
                self._write_corrected()
                if data.frames is not None:
                    self._tilt_correction(data)
                    self._write_ground_rows(data, table)
                self.skipped.extend(self._gait_skips)
                self._gait_skips = []
                if self._rec is not None:
                    data.truth = self._read_truth(seg)
                self._segment_metrics(data)
                self._gait_segment(data)
                self._log_series(data)
                del data
        finally:
            if table is not None:
                table.close()
        self._write_corrected()
        self._tilt_end()
        self._gait_finish()
        if self._rec is not None:
            self._rec.close()
            self._rec = None

    def _read_truth(self, seg: Segment):
        """The truth the metrics use around one segment (None fields where absent)."""
        t0 = time.perf_counter()
        if seg.whole:
            truth = self._rec.read_truth(_TRUTH_USED)
        else:
            truth = self._rec.read_truth(
                _TRUTH_USED,
                start_ns=max(seg.lo_ns - _TRUTH_MARGIN_NS, 0),
                stop_ns=seg.hi_ns + _TRUTH_MARGIN_NS,
            )
        self._tick("read_truth", t0)
        return truth

    def _tilt_begin(self) -> None:
        """Whether the tilt correction runs (what it cannot do is said once)."""
        mode = self.config.pipeline.tilt_correction
        given_bias = self.config.pipeline.accel_bias_m_s2 is not None
        self._tilt_parts: list[dict] = []
        self._corrected: tuple[int, np.ndarray] | None = None
        self._segment_skips: dict[str, tuple[str, list[int]]] = {}
        self._tilt_on = False
        if not self.has_depth:
            return
        if mode == "none":
            if given_bias:
                self.skip(
                    "accelerometer bias: given, but not used (pipeline.tilt_correction: none)"
                )
            return
        if self.imu is None or self.mount is None or self.frames.n == 0:
            self.skip(
                "tilt correction: needs the IMU, a mount and depth frames"
                + ("; the given accelerometer bias is not used" if given_bias else "")
            )
            return
        self._tilt_on = True

    def _tilt_correction(self, data) -> None:
        """Remove the IMU fusion's slowly varying tilt bias from one segment's world normals.

        ``vdga.geometry.TiltBiasCorrector`` fits R_delta(t) on the segment's IMU series with
        its margins (the whole series when the run is one segment; or causally);
        R_WC_corr = R_delta^-1 R_WC, so n_W_corr = R_delta^-1 n_W. Applied after the pass,
        when the IMU series is complete; the gravity prior used during the pass and the
        .rrd's plane patches keep the uncorrected orientation. Every frame the segment read
        is corrected (the gait features use them), its own ones are written back.
        """
        if not self._tilt_on or data.imu is None or data.imu["t"].size < 2:
            return
        from scipy.spatial.transform import Rotation

        from vdga.geometry import TiltBiasCorrector

        t0 = time.perf_counter()
        mode = self.config.pipeline.tilt_correction
        seg = data.seg
        imu = data.imu
        try:
            corr = TiltBiasCorrector(
                causal=mode == "causal", accel_bias_m_s2=self.config.pipeline.accel_bias_m_s2
            ).fit(imu["t"], imu["quat"], imu["accel"])
        except InputError as exc:
            self._segment_skip(seg, "tilt correction", str(exc))
            return
        nw = data.frames["normal_w"]  # corrected in place
        ok = np.all(np.isfinite(nw), axis=1)
        smoothed = False
        if ok.any():
            st = data.frames["stamp_ns"][ok] + self.shift_ns
            if mode == "centred" and self.config.pipeline.orientation_smoothing:
                # Offline only (a centred 20 s window): the gyro-aided smoother averages the
                # orientation's noise and what the tilt fit leaves (docs/ground.md).
                from vdga.geometry import interpolate_orientation, smooth_if_consistent

                try:
                    q_c = np.empty_like(imu["quat"])
                    for i in range(0, q_c.shape[0], _SERIES_BLOCK):  # row by row: in blocks
                        sl = slice(i, i + _SERIES_BLOCK)
                        q_c[sl] = corr.correct(imu["t"][sl], imu["quat"][sl])
                    q_s, change = smooth_if_consistent(imu["t"], q_c, imu["gyro"])
                    del q_c
                except InputError as exc:
                    q_s, change = None, float("nan")
                    self._segment_skip(seg, "orientation smoothing", str(exc))
                if q_s is not None:
                    good = np.all(np.isfinite(q_s), axis=1)
                    tg, qg = (imu["t"], q_s) if good.all() else (imu["t"][good], q_s[good])
                    n_ok = nw[ok]
                    # Slerp on the IMU samples around each block of frames only (the same
                    # neighbours; a whole-series slerp held ~120 bytes per IMU sample).
                    for i in range(0, st.size, _SERIES_BLOCK):
                        sl = slice(i, i + _SERIES_BLOCK)
                        R_fix = (
                            _interp_window(interpolate_orientation, tg, qg, st[sl])
                            * (
                                _interp_window(
                                    interpolate_orientation, imu["t"], imu["quat"], st[sl]
                                )
                            ).inv()
                        )
                        n_ok[sl] = R_fix.apply(n_ok[sl])
                    nw[ok] = n_ok
                    smoothed = True
                elif np.isfinite(change):
                    self._segment_skip(
                        seg,
                        "orientation smoothing",
                        f"the gyro disagrees with the orientation (median change {change:.1f} "
                        "deg); tilt correction only",
                    )
            if not smoothed:
                theta = corr.tilt_at(st)
                R_delta = Rotation.from_rotvec(np.column_stack([theta, np.zeros(len(theta))]))
                nw[ok] = R_delta.inv().apply(nw[ok])
        # Written back once the next segment has read its frames: its margin must see the
        # pass's normals, not this segment's corrected ones.
        self._corrected = (data.frames_row0, nw[data.frames_core].copy())
        self._tilt_parts.append(
            {
                "samples": int(imu["t"].size),
                "smoothed": smoothed,
                "tilt_rms_deg": float(corr.tilt_rms_deg_),
                "accel_bias_m_s2": np.asarray(corr.accel_bias_m_s2_, dtype=float),
            }
        )
        self._tick("tilt_correction", t0)

    def _segment_skip(self, seg: Segment, what: str, why: str) -> None:
        """A step skipped in a segment: said once, with the first segment's reason and, on a
        run in segments, in how many of them (at the end of the segments)."""
        if seg.whole:
            self.skip(f"{what}: {why}")
            return
        self._segment_skips.setdefault(what, (why, []))[1].append(seg.index + 1)

    def _segment_skips_end(self) -> None:
        for what, (why, segs) in self._segment_skips.items():
            n = self.segments[0].count
            where = (
                "every segment"
                if len(segs) == n
                else f"segment{'s' if len(segs) > 1 else ''} {', '.join(map(str, segs))} of {n}"
            )
            self.skip(f"{what} ({where}; the first's reason): {why}")
        self._segment_skips = {}

    def _write_corrected(self) -> None:
        """The last segment's corrected world normals into the per-frame columns."""
        if self._corrected is not None:
            row0, nw = self._corrected
            self.frames.write("normal_w", row0, nw)
            self._corrected = None

    def _tilt_end(self) -> None:
        """The tilt correction's summary (over the segments: the rms of their tilts, the
        sample-weighted mean of their bias estimates, and the estimates one by one)."""
        self._segment_skips_end()
        parts = self._tilt_parts
        if not parts:
            return
        w = np.array([p["samples"] for p in parts], dtype=float)
        rms = float(np.sqrt(np.sum(w * np.square([p["tilt_rms_deg"] for p in parts])) / w.sum()))
        bias = np.array([p["accel_bias_m_s2"] for p in parts])
        out = {
            "mode": self.config.pipeline.tilt_correction,
            "orientation_smoothing": all(p["smoothed"] for p in parts),
            "tilt_rms_deg": parts[0]["tilt_rms_deg"] if len(parts) == 1 else rms,
            "accel_bias_m_s2": (
                bias[0] if len(parts) == 1 else (w[:, None] * bias).sum(axis=0) / w.sum()
            ).tolist(),
            "accel_bias_source": (
                "given" if self.config.pipeline.accel_bias_m_s2 is not None else "estimated"
            ),
        }
        if len(parts) > 1:
            out["segments"] = len(parts)
            out["accel_bias_m_s2_by_segment"] = bias.tolist()
            out["tilt_rms_deg_by_segment"] = [p["tilt_rms_deg"] for p in parts]
        self.summary["tilt_correction"] = out

    def _write_ground_rows(self, data, table: CsvTable) -> None:
        """ground.csv rows of one segment's own frames (formatted per column, in blocks)."""
        t0 = time.perf_counter()
        fr = data.core("frames")
        status_names = np.array(FrameStatus.ALL, dtype=object)

        def col(x: np.ndarray, d: int) -> list[str]:
            return [_fmt(v, d) for v in x.tolist()]

        for i in range(0, fr["stamp_ns"].size, _CSV_BLOCK):
            b = {k: v[i : i + _CSV_BLOCK] for k, v in fr.items()}
            n = b["normal_w"]
            with np.errstate(invalid="ignore"):
                ix = np.degrees(np.arctan2(-n[:, 1], n[:, 2]))
                iy = np.degrees(np.arctan2(n[:, 0], n[:, 2]))
            names = status_names[b["status"].astype(int)]
            cols = [
                col((b["stamp_ns"] - self.t0_ns) / NS_PER_S, 6), b["stamp_ns"].tolist(),
                names.tolist(), col(n[:, 0], 6), col(n[:, 1], 6), col(n[:, 2], 6),
                col(b["height_m"], 5), col(ix, 4), col(iy, 4), b["inliers"].tolist(),
                col(b["inlier_ratio"], 4), col(b["ms"], 3),
            ]  # fmt: skip
            table.add_many(list(zip(*cols, strict=True)))
        self._tick("ground_csv", t0)

    # -- gait ----------------------------------------------------------------------------

    def _gait(self) -> None:
        """The gait stage's prelude: heel strikes over the whole FSR (segment by segment)."""
        from vdga.pipeline._gait_stage import GaitStage

        t0 = time.perf_counter()
        self.gait_stage = GaitStage(self)
        i0 = len(self.skipped)
        self.gait_stage.prelude()
        # What the gait stage could not do is said after the first segment's tilt step (the
        # order of a whole-walk run: ground first, then gait).
        self._gait_skips = self.skipped[i0:]
        del self.skipped[i0:]
        self._tick("gait", t0)

    def _gait_segment(self, data) -> None:
        t0 = time.perf_counter()
        self.gait_stage.segment(data)
        self._tick("gait", t0)

    def _gait_finish(self) -> None:
        t0 = time.perf_counter()
        self.gait = self.gait_stage.finish()
        self._tick("gait", t0)

    def _segment_metrics(self, data) -> None:
        """Per-frame errors of one segment's own frames against the truth (when present)."""
        t0 = time.perf_counter()
        self.frame_errors.add(data)
        self._tick("metrics", t0)

    def _log_series(self, data) -> None:
        """One segment's own rows of the time series, in blocks (bounded transient memory
        in Rerun)."""
        t0 = time.perf_counter()
        viz = self.viz
        blk = _SERIES_BLOCK

        def blocks(n: int):
            return [slice(i, min(i + blk, n)) for i in range(0, n, blk)]

        imu = data.core("imu") if self.imu is not None else None
        if imu is not None:
            for sl in blocks(len(imu["t"])):
                viz.log_imu(imu["t"][sl], imu["gyro"][sl], imu["accel"][sl], imu["quat"][sl])
        fsr = data.core("fsr") if self.fsr is not None else None
        if fsr is not None:
            strikes = self.gait_stage.strikes if data.seg.first else None
            for k, sl in enumerate(blocks(len(fsr["t"]))):
                viz.log_fsr(fsr["t"][sl], fsr["v"][sl], strikes if k == 0 else None)
        g = self.gait_stage.series_
        if g is not None and g.get("phase_t") is not None and g.get("phase_ref") is not None:
            est = g.get("phase_est")
            for sl in blocks(len(g["phase_t"])):
                viz.log_phase(
                    g["phase_t"][sl], g["phase_ref"][sl], None if est is None else est[sl]
                )
        if data.frames is not None:
            fr = data.core("frames")
            for sl in blocks(fr["stamp_ns"].size):
                n = fr["normal_w"][sl]
                ix = np.degrees(np.arctan2(-n[:, 1], n[:, 2]))
                iy = np.degrees(np.arctan2(n[:, 0], n[:, 2]))
                viz.log_ground_series(fr["stamp_ns"][sl], ix, iy, fr["height_m"][sl])
        self._tick("viz_series", t0)

    # -- after the pass ------------------------------------------------------------------

    def _metrics(self) -> None:
        from vdga.pipeline._metrics import ground_metrics

        t0 = time.perf_counter()
        self.ground_summary = ground_metrics(self)
        self._tick("metrics", t0)

    def _figures(self) -> None:
        if not self.config.pipeline.figures:
            return
        from vdga.pipeline._figures import write_figures

        t0 = time.perf_counter()
        self.figures = write_figures(self, self.work / "figures")
        self._tick("figures", t0)

    def _write_summary(self) -> dict[str, Any]:
        from vdga.pipeline._outputs import write_json_atomic

        dump_config(self.config, self.work / "config.yaml")
        counts = dict(self.counts)
        frames = self.frames
        status = frames.column("status")
        for s, code in STATUS_CODES.items():
            counts[f"frames_{s}"] = int((status == code).sum())
        del status
        streams = {}
        nframes = int(frames.n)
        if nframes:
            streams["depth"] = self.frame_stats
        if self.imu is not None:
            streams["imu"] = self.imu_stats
        if self.fsr is not None:
            streams["heel_pressure"] = self.fsr_stats
        ends = [v.get("duration_s") or 0.0 for v in streams.values()]
        depth_wall = self.timing.get("depth_pass", 0.0)
        timing = {k: round(v, 4) for k, v in self.timing.items()}
        if nframes:
            # frames_per_s: the depth pass; end_to_end_frames_per_s: the whole run (reading,
            # gait, figures, summary included).
            timing["frames_per_s"] = round(nframes / depth_wall, 1) if depth_wall > 0 else None
            total = self.timing.get("total", 0.0)
            timing["end_to_end_frames_per_s"] = round(nframes / total, 1) if total > 0 else None
            ms = frames.column("ms")
            timing["ms_per_frame"] = {
                "median": round(float(np.median(ms)), 4),
                "p95": round(float(np.percentile(ms, 95)), 4),
            }
            del ms
            per = {}
            for k in ("read", "orientation", "ground", "viz", "ground_csv"):
                per[k] = round(1e3 * self.timing.get(k, 0.0) / nframes, 4)
            timing["ms_per_frame_by_stage"] = per
        summary = {
            "recording": str(self.recording),
            "duration_s": max(ends) if ends else 0.0,
            "t0_ns": int(self.t0_ns),
            "counts": counts,
            "streams": streams,
            "failures": {
                "frames_invalid": counts.get("frames_invalid_frame", 0),
                "frames_no_plane": counts.get("frames_no_plane", 0),
                "frames_with_exception": self.summary.get("depth_frames_with_exception", 0),
                "frames_without_orientation": self.summary.get(
                    "depth_frames_without_orientation", 0
                ),
                "imu_nonfinite": self.summary.get("imu_nonfinite", 0),
                "imu_duplicate_stamps": self.summary.get("imu_duplicate_stamps", 0),
            },
            "ground": self.ground_summary,
            "gait": self.gait.get("summary", {}),
            "mount": None
            if self.mount is None
            else {
                "timeshift_cam_imu_s": self.mount.timeshift_cam_imu_s,
                "T_cam_imu": self.mount.T_cam_imu.tolist(),
            },
            "tilt_correction": self.summary.get("tilt_correction"),
            "figures": sorted(self.figures),
            "skipped": self.skipped,
            "notes": self.notes,
            "timing_s": timing,
        }
        summary["timing"] = timing
        del summary["timing_s"]
        write_json_atomic(self.work / "summary.json", summary)
        return summary

"""``vdga process``: one recording through the streaming pass and the whole-walk stages.

The orchestrator (:func:`_run`), in order (docs/pipeline.md opens with the diagram):

1. inventory of the streams (:func:`_inventory`);
2. the streaming pass (:class:`vdga.pipeline._pass.StreamingPass`): IMU and FSR to column
   files, each depth frame's ground plane (:class:`vdga.ground.GroundPass`) to the per-frame
   columns, the 3-D views to Rerun;
3. the plan: time segments (:mod:`vdga.pipeline._segments`; a recording up to
   ``pipeline.segment_s`` long is one segment) and the frozen :class:`RunContext`;
4. for each segment, each stage in order (:mod:`vdga.pipeline._stages`,
   :mod:`vdga.pipeline._gait_stage`): tilt correction, ground.csv, truth metrics, gait
   (heel strikes, labels, phase model, gait.csv), the series to Rerun; then each stage's
   ``finish`` gives its section of summary.json;
5. figures, summary.json, config.yaml (:func:`_write_summary`).

Memory stays constant in the recording's length: depth images are never kept, and the
per-sample series go to files in the work folder (docs/pipeline.md "Memory").
"""

from __future__ import annotations

import errno
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vdga._errors import RecordingError, VdgaError
from vdga._log import logger
from vdga.config import VdgaConfig, config_hash, dump_config
from vdga.geometry import MountCalibration
from vdga.ground import STATUS_CODES, FrameColumns
from vdga.pipeline._context import RunContext, RunReport
from vdga.pipeline._outputs import OutputFolder, file_sha256, input_fingerprint
from vdga.pipeline._pass import PassResult, StreamingPass
from vdga.pipeline._segments import Segment, SegmentData, plan_segments, row_edges, stream_ranges
from vdga.pipeline._spill import SpillColumns
from vdga.records import StreamKind

__all__ = ["ProcessResult", "process_recording"]

#: The .rrd stream is flushed to its file after this many depth images (2 s of sensor time at
#: the default 5 Hz): Rerun's writer otherwise falls behind a 15x-real-time pass and its queue
#: grows with the recording (~55 MB on a 10-minute walk).
_RRD_FLUSH_EVERY = 10
#: Seconds of truth read beyond a segment (its stamps are on the camera or the log clock).
_TRUTH_MARGIN_NS = 1_000_000_000
#: The truth fields the metrics and the gait stage use (TruthSeries names).
_TRUTH_USED = ("camera_pose", "gait_phase", "heel_strike_ns", "ground_plane", "ground_visible")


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
            summary = _run(recording, work, mount, config, model_path, progress)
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


# -- the orchestrator --------------------------------------------------------------------


def _run(
    recording: Path,
    work: Path,
    mount: MountCalibration | None,
    config: VdgaConfig,
    model_path: Path | None,
    progress: ProgressFn | None,
) -> dict[str, Any]:
    """Pass, plan, each stage on each segment, summary; returns summary.json's content."""
    from vdga.io import open_recording
    from vdga.pipeline._gait_stage import GaitStage
    from vdga.pipeline._stages import GroundCsvStage, SeriesStage, TiltStage, TruthStage

    t_start = time.perf_counter()
    report = RunReport(recording.name)
    spill = work / ".spill"  # removed before the folder is published
    stores: list[SpillColumns] = []

    def store(name: str, spec: dict) -> SpillColumns:
        s = SpillColumns(spill / name, spec)
        stores.append(s)
        return s

    stages: list = []
    try:
        with open_recording(recording, topics=config.topics) as rec:
            inv = _inventory(rec, config, mount, report)
            frames = store("frames", FrameColumns._SPEC)
            with _visualizer(recording, work, config) as viz:
                # 1. the streaming pass (only the streamed topics' and the truth's index kept)
                rec.release_index({config.topics.topic(k) for k in inv.kinds} | inv.truth_topics)
                sp = StreamingPass(
                    config=config, mount=mount, camera=inv.camera, frames=frames, viz=viz,
                    store=store, report=report, progress=progress,
                )  # fmt: skip
                sp.run(rec, inv.kinds, inv.counts["depth"], inv.counts["imu"])
                rec.release_index(inv.truth_topics)  # the streamed topics' index goes now
                res = sp.finish()
                truth_rec = rec if inv.want_truth else None
                if truth_rec is None:
                    rec.close()  # nothing more is read: the bag's message index goes now
                # 2. the plan: segments, the frozen context
                ctx = _context(
                    recording, work, config, mount, model_path, res, frames,
                    StreamKind.DEPTH in inv.kinds, sp.shift_ns, store, report,
                )  # fmt: skip
                # 3. for each segment, each stage
                gait, truth = GaitStage(), TruthStage()
                stages = [TiltStage(), GroundCsvStage(), truth, gait, SeriesStage(viz, gait)]
                sections = _run_stages(ctx, stages, truth_rec)
        # 4. figures, summary.json (the stages' sections), config.yaml
        figures: list[str] = []
        if config.pipeline.figures:
            from vdga.pipeline._figures import write_figures

            with report.timed("figures"):
                figures = write_figures(
                    work / "figures", title=recording.name, bins=config.pipeline.phase_bins,
                    gait=gait, frames=frames, frame_errors=truth.errors,
                )  # fmt: skip
        report.timing["total"] = time.perf_counter() - t_start
        summary = _summary(ctx, inv.counts, res, sections, figures)
        _write_summary(work, config, summary)
        return summary
    finally:
        for stage in stages:
            close = getattr(stage, "close", None)
            if close is not None:
                close()  # its files, when the run failed before its end
        for s in stores:
            s.close()
        import shutil

        shutil.rmtree(spill, ignore_errors=True)


def _context(
    recording, work, config, mount, model_path, res: PassResult, frames, has_depth: bool,
    shift_ns: int, store, report: RunReport,
) -> RunContext:  # fmt: skip
    """The plan (the segments and each stream's rows in them) and the frozen context."""
    segments = _plan(config, res, frames if has_depth else None, shift_ns)
    if len(segments) > 1:
        report.note(
            f"processed in {len(segments)} segments of <= "
            f"{config.pipeline.segment_s / 60:.3g} min of samples (pipeline.segment_s;"
            " docs/pipeline.md, 'Long recordings in segments')"
        )
    streams = {"imu": res.imu, "fsr": res.fsr, "frames": frames if has_depth else None}
    return RunContext(
        recording=recording, work=work, config=config, mount=mount, model_path=model_path,
        shift_ns=shift_ns, t0_ns=res.t0_ns, imu=res.imu, fsr=res.fsr, frames=frames,
        has_depth=has_depth, segments=segments, ranges=_ranges(streams, segments, shift_ns),
        store=store, report=report,
    )  # fmt: skip


def _run_stages(ctx: RunContext, stages: list, truth_rec) -> dict[str, Any]:
    """Each stage on each segment, in order; returns the stages' sections by name."""
    streams = {"imu": ctx.imu, "fsr": ctx.fsr, "frames": ctx.frames if ctx.has_depth else None}
    for stage in stages:
        stage.begin(ctx)
    for seg in ctx.segments:
        if not seg.whole:
            logger.info(
                "%s: whole-walk stages, segment %d of %d",
                ctx.recording.name, seg.index + 1, seg.count,
            )  # fmt: skip
        truth = _read_truth(truth_rec, seg, ctx.report) if truth_rec is not None else None
        data = SegmentData.read(seg, streams, ctx.ranges, truth)
        for stage in stages:
            stage.segment(data)
        del data
    ctx.report.end_segments(len(ctx.segments))
    sections = {}
    for stage in stages:
        out = stage.finish()
        if stage.section is not None:
            sections[stage.section] = out
    return sections


@dataclass
class _Inventory:
    """What the recording has: messages per stream (``counts``), the streams the pass reads
    (``kinds``), whether the truth is read after it (its ``truth_topics``), the camera."""

    counts: dict[str, int]
    kinds: set
    want_truth: bool
    truth_topics: set
    camera: Any


def _inventory(rec, config: VdgaConfig, mount, report: RunReport) -> _Inventory:
    """Messages per stream, which streams the pass reads, which truth topics are kept."""
    from vdga.io import TRUTH_TOPICS

    topics = config.topics
    counts = {k.value: int(rec.topics.get(topics.topic(k), (None, 0))[1]) for k in StreamKind}
    has_truth = any(str(topic).startswith("/truth/") for topic in rec.topics)
    # The truth is read segment by segment after the pass; until then only its topics'
    # index is held.
    want_truth = has_truth and config.pipeline.truth_metrics
    truth_topics = (
        {TRUTH_TOPICS[k] for k in (*_TRUTH_USED, "heel_strike") if k in TRUTH_TOPICS}
        if want_truth
        else set()
    )
    try:
        camera, cam_problem = rec.intrinsics(mount), None
    except RecordingError as exc:  # the IMU and FSR are still worth processing
        camera, cam_problem = None, str(exc)
    kinds = set()
    if counts["imu"]:
        kinds.add(StreamKind.IMU)
    else:
        report.skip("IMU: no messages on " + topics.imu)
    if counts["heel_pressure"]:
        kinds.add(StreamKind.HEEL_PRESSURE)
    else:
        report.skip("FSR: no messages on " + topics.heel_pressure)
    if counts["depth"] == 0:
        report.skip("ground: no depth frames on " + topics.depth)
    elif camera is None:
        report.skip(
            "ground: " + (cam_problem or "no camera intrinsics (no /cam_info, no mount camera)")
        )
    else:
        kinds.add(StreamKind.DEPTH)
    return _Inventory(counts, kinds, want_truth, truth_topics, camera)


@contextmanager
def _visualizer(recording: Path, work: Path, config: VdgaConfig) -> Iterator[Any]:
    """recording.rrd's visualizer (a no-op one without ``pipeline.rrd``), closed at the end."""
    from vdga.viz import NullVisualizer

    if not config.pipeline.rrd:
        viz = NullVisualizer()
        try:
            yield viz
        finally:
            viz.close()
        return
    import hashlib

    from vdga.viz import RerunVisualizer, open_recording_stream

    # One id per recording file: recordings of a study that share a name (s1/walk.bag,
    # s2/walk.bag) must not merge when opened together in the viewer. The stream carries
    # vdga's blueprint (the viz area's layout).
    digest = hashlib.sha1(str(recording.resolve()).encode()).hexdigest()[:8]
    stream, _ = open_recording_stream(
        save=work / "recording.rrd",
        recording_name=recording.name,
        recording_id=f"{recording.stem}-{digest}",
    )
    viz = _PeriodicFlush(RerunVisualizer(stream), stream, _RRD_FLUSH_EVERY)
    try:
        yield viz
    finally:
        viz.close()
        stream.flush()
        stream.disconnect()


def _plan(config: VdgaConfig, res: PassResult, frames, shift_ns: int) -> list[Segment]:
    """The run's segments: equal numbers of rows of its main stream (the IMU, else the
    depth frames, else the FSR), at most ``pipeline.segment_s`` of its samples each."""
    pc = config.pipeline
    for store, col, shift, stats in (
        (res.imu, "t", 0, res.imu_stats),
        (frames, "stamp_ns", shift_ns, res.frame_stats),
        (res.fsr, "t", 0, res.fsr_stats),
    ):
        if store is None or store.n < 2 or not (stats or {}).get("rate_hz"):
            continue
        rows = row_edges(store.n, stats["rate_hz"], pc.segment_s)
        # Boundaries at those rows' stamps (non-decreasing even where stamps go back).
        edges = [int(store.read(r, r + 1, [col])[col][0]) + shift for r in rows]
        return plan_segments(list(np.maximum.accumulate(edges)) if edges else [],
                             pc.segment_margin_s)  # fmt: skip
    return plan_segments([], pc.segment_margin_s)


def _ranges(streams: dict, segments: list[Segment], shift_ns: int) -> dict[str, list]:
    """Each stream's rows in each segment (streams without rows have none)."""
    ranges = {}
    for name, col, shift in (("imu", "t", 0), ("fsr", "t", 0), ("frames", "stamp_ns", shift_ns)):
        store = streams[name]
        if store is not None and store.n:
            ranges[name] = stream_ranges(
                lambda v, side, st=store, c=col: st.searchsorted(c, v, side),
                store.n, segments, shift,
            )  # fmt: skip
    return ranges


def _read_truth(rec, seg: Segment, report: RunReport):
    """The truth the metrics use around one segment (None fields where absent)."""
    with report.timed("read_truth"):
        if seg.whole:
            return rec.read_truth(_TRUTH_USED)
        return rec.read_truth(
            _TRUTH_USED,
            start_ns=max(seg.lo_ns - _TRUTH_MARGIN_NS, 0),
            stop_ns=seg.hi_ns + _TRUTH_MARGIN_NS,
        )


# -- summary.json ------------------------------------------------------------------------


def _timing(report: RunReport, frames: SpillColumns) -> dict[str, Any]:
    """The ``timing`` section: seconds per step, and the rates of the depth pass."""
    t = report.timing
    nframes = int(frames.n)
    timing: dict[str, Any] = {k: round(v, 4) for k, v in t.items()}
    if nframes:
        # frames_per_s: the depth pass; end_to_end_frames_per_s: the whole run (reading,
        # gait, figures, summary included).
        depth_wall = t.get("depth_pass", 0.0)
        timing["frames_per_s"] = round(nframes / depth_wall, 1) if depth_wall > 0 else None
        total = t.get("total", 0.0)
        timing["end_to_end_frames_per_s"] = round(nframes / total, 1) if total > 0 else None
        ms = frames.column("ms")
        timing["ms_per_frame"] = {
            "median": round(float(np.median(ms)), 4),
            "p95": round(float(np.percentile(ms, 95)), 4),
        }
        del ms
        timing["ms_per_frame_by_stage"] = {
            k: round(1e3 * t.get(k, 0.0) / nframes, 4)
            for k in ("read", "orientation", "ground", "viz", "ground_csv")
        }
    return timing


def _summary(
    ctx: RunContext, counts: dict, res: PassResult, sections: dict, figures: list[str]
) -> dict[str, Any]:
    """summary.json's content, assembled from the pass and the stages' sections."""
    counts = dict(counts)
    status = ctx.frames.column("status")
    for s, code in STATUS_CODES.items():
        counts[f"frames_{s}"] = int((status == code).sum())
    del status
    streams = {}
    if ctx.frames.n:
        streams["depth"] = res.frame_stats
    if ctx.imu is not None:
        streams["imu"] = res.imu_stats
    if ctx.fsr is not None:
        streams["heel_pressure"] = res.fsr_stats
    ends = [v.get("duration_s") or 0.0 for v in streams.values()]
    fail = res.failures
    mount = ctx.mount
    return {
        "recording": str(ctx.recording),
        "duration_s": max(ends) if ends else 0.0,
        "t0_ns": int(ctx.t0_ns),
        "counts": counts,
        "streams": streams,
        "failures": {
            "frames_invalid": counts.get("frames_invalid_frame", 0),
            "frames_no_plane": counts.get("frames_no_plane", 0),
            "frames_with_exception": fail.get("frames_with_exception", 0),
            "frames_without_orientation": fail.get("frames_without_orientation", 0),
            "imu_nonfinite": fail.get("imu_nonfinite", 0),
            "imu_duplicate_stamps": fail.get("imu_duplicate_stamps", 0),
        },
        "ground": sections["ground"],
        "gait": sections["gait"],
        "mount": None
        if mount is None
        else {
            "timeshift_cam_imu_s": mount.timeshift_cam_imu_s,
            "T_cam_imu": mount.T_cam_imu.tolist(),
        },
        "tilt_correction": sections["tilt_correction"],
        "figures": sorted(figures),
        "skipped": ctx.report.skipped,
        "notes": ctx.report.notes,
        "timing": _timing(ctx.report, ctx.frames),
    }


def _write_summary(work: Path, config: VdgaConfig, summary: dict[str, Any]) -> None:
    from vdga.pipeline._outputs import write_json_atomic

    dump_config(config, work / "config.yaml")
    write_json_atomic(work / "summary.json", summary)

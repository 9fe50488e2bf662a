"""What every stage of a run sees: the frozen run context, its report, the stage protocol.

``vdga process`` (:mod:`vdga.pipeline._process`) is a streaming pass followed by stages over
time segments. After the pass, the orchestrator freezes what the stages may read into a
:class:`RunContext` (the recording, the work folder, the settings, the mount and its time
offset, the pass's series, the segments, a factory of column files, and a
:class:`RunReport`), calls every stage's :meth:`Stage.begin` with it, then
:meth:`Stage.segment` for each segment in order, then :meth:`Stage.finish`, whose return value
is the stage's section of summary.json. No stage receives the orchestrator; what a stage
needs of another is passed to its constructor.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from vdga._log import logger

if TYPE_CHECKING:
    from vdga.config import VdgaConfig
    from vdga.geometry import MountCalibration
    from vdga.pipeline._segments import Segment, SegmentData
    from vdga.pipeline._spill import SpillColumns

__all__ = ["RunContext", "RunReport", "Stage"]


class RunReport:
    """What a run could not do (``skipped``), what the user should know (``notes``) and where
    the time went (``timing``, seconds per step), in the order they happened.

    Parameters
    ----------
    name : str
        The recording's file name (log lines).
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.skipped: list[str] = []
        self.notes: list[str] = []
        self.timing: dict[str, float] = {}
        self._segment_skips: dict[str, tuple[str, list[int]]] = {}

    def skip(self, what: str) -> None:
        """A step that could not be done, and why (one line)."""
        logger.info("%s: skipped %s", self.name, what)
        self.skipped.append(what)

    def note(self, text: str) -> None:
        self.notes.append(text)

    def segment_skip(self, seg: Segment, what: str, why: str) -> None:
        """A step skipped in a segment: said once, with the first segment's reason and, on a
        run in segments, in how many of them (at :meth:`end_segments`)."""
        if seg.whole:
            self.skip(f"{what}: {why}")
            return
        self._segment_skips.setdefault(what, (why, []))[1].append(seg.index + 1)

    def end_segments(self, count: int) -> None:
        """The segment skips of a run of ``count`` segments, one line per step."""
        for what, (why, segs) in self._segment_skips.items():
            where = (
                "every segment"
                if len(segs) == count
                else f"segment{'s' if len(segs) > 1 else ''} {', '.join(map(str, segs))} of {count}"
            )
            self.skip(f"{what} ({where}; the first's reason): {why}")
        self._segment_skips = {}

    def add_time(self, name: str, seconds: float) -> None:
        self.timing[name] = self.timing.get(name, 0.0) + seconds

    @contextmanager
    def timed(self, name: str) -> Iterator[None]:
        """Charge the wall time of the block to step ``name`` (added up over calls)."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add_time(name, time.perf_counter() - t0)


@dataclass(frozen=True)
class RunContext:
    """The run as the stages see it (read-only; the column files' contents are not).

    Attributes
    ----------
    recording : Path
    work : Path
        The work folder; its files are published together at the end.
    config : VdgaConfig
    mount : MountCalibration or None
    model_path : Path or None
        A given phase model (``--gait-model``).
    shift_ns : int
        The mount's time offset: IMU clock = camera clock + ``shift_ns``.
    t0_ns : int
        The run's time origin (camera clock): the first message's stamp.
    imu, fsr : SpillColumns or None
        The pass's IMU (``t``, ``quat``, ``gyro``, ``accel``) and FSR (``t``, ``v``) series,
        cleaned (usable rows, increasing stamps); None without usable samples.
    frames : SpillColumns
        The per-frame results (:class:`vdga.ground.FrameColumns`' names).
    has_depth : bool
        Whether the depth stream was estimated (False: ``frames`` is empty).
    segments : list of Segment
    ranges : dict
        Per stream (``imu``, ``fsr``, ``frames``) the rows of each segment
        (:func:`vdga.pipeline._segments.stream_ranges`).
    store : callable
        ``store(name, spec)``: a new column file in the work folder, closed with the run.
    report : RunReport
    """

    recording: Path
    work: Path
    config: VdgaConfig
    mount: MountCalibration | None
    model_path: Path | None
    shift_ns: int
    t0_ns: int
    imu: SpillColumns | None
    fsr: SpillColumns | None
    frames: SpillColumns
    has_depth: bool
    segments: list[Segment]
    ranges: dict[str, list]
    store: Callable[[str, dict], SpillColumns]
    report: RunReport

    @property
    def timeshift_cam_imu_s(self) -> float:
        return self.mount.timeshift_cam_imu_s if self.mount is not None else 0.0


class Stage(Protocol):
    """One whole-walk step of a run, fed one time segment at a time.

    ``section`` is the key of summary.json that :meth:`finish` returns (None: the stage has
    none). A stage holding open files has a ``close()`` too (called also when the run fails).
    """

    section: ClassVar[str | None]

    def begin(self, ctx: RunContext) -> None:
        """Before the first segment (what the stage cannot do is reported here)."""

    def segment(self, data: SegmentData) -> None:
        """One segment's rows (stages run in order; an earlier one may have corrected
        ``data``'s arrays in place, e.g. the tilt correction's world normals)."""

    def finish(self) -> Any:
        """After the last segment: the stage's section of summary.json (None: none)."""

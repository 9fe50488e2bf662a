"""Time segments of a run: the whole-walk stages read one segment (plus margins) at a time.

A recording up to ``pipeline.segment_s`` long is one segment, whose data are the whole
series: every stage then computes exactly what it computes on the whole walk. A longer one
is cut into ``ceil(duration / segment_s)`` equal segments; each stage reads a segment's
rows with ``segment_margin_s`` on either side (its filters and features see the same
neighbourhood as on the whole walk) and keeps the results of the segment's own rows (its
*core*). Every row belongs to exactly one core: the first starts at -inf, the last ends at
+inf. Times are on the IMU clock (camera stamps plus the mount's timeshift).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vdga.conventions import NS_PER_S

__all__ = ["Segment", "core_mask", "plan_segments", "stream_ranges"]

_INF_NS = 2**62


@dataclass(frozen=True)
class Segment:
    """One segment: its own rows are ``core_lo_ns <= t < core_hi_ns``; it reads
    ``lo_ns <= t < hi_ns`` (nanoseconds, IMU clock)."""

    index: int
    count: int
    core_lo_ns: int
    core_hi_ns: int
    lo_ns: int
    hi_ns: int

    @property
    def whole(self) -> bool:
        """Whether this is the only segment (it reads and keeps everything)."""
        return self.count == 1

    @property
    def first(self) -> bool:
        return self.index == 0


def plan_segments(start_ns: int, end_ns: int, segment_s: float, margin_s: float) -> list[Segment]:
    """Equal segments of at most ``segment_s`` covering ``[start_ns, end_ns]``.

    Returns
    -------
    list of Segment
        One segment (reading everything) when the span is at most ``segment_s``.
    """
    span = max(int(end_ns) - int(start_ns), 0)
    n = max(1, math.ceil(span / (segment_s * NS_PER_S) - 1e-9))
    edges = [int(start_ns) + (span * k) // n for k in range(n + 1)]
    margin = round(margin_s * NS_PER_S)
    out = []
    for k in range(n):
        lo = -_INF_NS if k == 0 else edges[k]
        hi = _INF_NS if k == n - 1 else edges[k + 1]
        out.append(
            Segment(
                index=k, count=n, core_lo_ns=lo, core_hi_ns=hi,
                lo_ns=-_INF_NS if k == 0 else lo - margin,
                hi_ns=_INF_NS if k == n - 1 else hi + margin,
            )
        )  # fmt: skip
    return out


def stream_ranges(
    stamps_at, n: int, segments: list[Segment], shift_ns: int = 0
) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Row ranges of one stream for every segment.

    Parameters
    ----------
    stamps_at : callable
        ``stamps_at(value_ns, side)``: ``np.searchsorted`` on the stream's stamp column (e.g.
        :meth:`vdga.pipeline._spill.SpillColumns.searchsorted`).
    n : int
        Rows in the stream.
    segments : list of Segment
    shift_ns : int
        Added to the stream's stamps to bring them onto the IMU clock (camera frames: the
        mount's timeshift).

    Returns
    -------
    list of ((lo, hi), (core_lo, core_hi))
        Per segment, the rows it reads and the rows it keeps. The kept ranges partition
        ``0..n`` in order even when the stamps are not sorted everywhere (a recording with
        stamps that go back): the bounds are made non-decreasing.
    """

    def at(t: int) -> int:
        if t <= -_INF_NS:
            return 0
        if t >= _INF_NS:
            return n
        return int(stamps_at(t - shift_ns, "left"))

    bounds = np.maximum.accumulate([0] + [at(s.core_hi_ns) for s in segments[:-1]] + [n])
    out = []
    for k, s in enumerate(segments):
        c0, c1 = int(bounds[k]), int(bounds[k + 1])
        out.append(((min(at(s.lo_ns), c0), max(at(s.hi_ns), c1)), (c0, c1)))
    return out


def core_mask(stamp_ns: np.ndarray, seg: Segment, shift_ns: int = 0) -> np.ndarray:
    """Which of some stamps (IMU clock after ``shift_ns``) lie in the segment's core."""
    t = np.asarray(stamp_ns, dtype=np.int64) + shift_ns
    return (t >= seg.core_lo_ns) & (t < seg.core_hi_ns)


@dataclass
class SegmentData:
    """What one segment reads: arrays of its rows with the margins, and which are its own.

    Attributes
    ----------
    seg : Segment
    imu : dict or None
        ``t`` (n,) int64 ns, ``quat`` (n, 4) xyzw R_WS, ``gyro`` (n, 3) rad/s, ``accel``
        (n, 3) m/s^2 (frame S).
    imu_core : slice
        The segment's own rows of ``imu``; ``imu_row0`` is the first one's index in the run.
    fsr : dict or None
        ``t`` (k,) int64 ns, ``v`` (k,) volts; ``fsr_core`` its own rows.
    frames : dict or None
        The per-frame columns (:class:`vdga.pipeline._frames.FrameColumns`' names), camera
        clock; ``frames_core`` its own rows, ``frames_row0`` the first one's index in the run.
    truth : TruthSeries or None
        The simulator's truth around the segment.
    """

    seg: Segment
    imu: dict | None = None
    imu_core: slice = field(default_factory=lambda: slice(0, 0))
    imu_row0: int = 0
    fsr: dict | None = None
    fsr_core: slice = field(default_factory=lambda: slice(0, 0))
    fsr_row0: int = 0
    frames: dict | None = None
    frames_core: slice = field(default_factory=lambda: slice(0, 0))
    frames_row0: int = 0
    truth: object | None = None

    def core(self, name: str) -> dict | None:
        """The segment's own rows of ``imu``, ``fsr`` or ``frames`` (views)."""
        arrays = getattr(self, name)
        if arrays is None:
            return None
        sl = getattr(self, f"{name}_core")
        return {k: v[sl] for k, v in arrays.items()}

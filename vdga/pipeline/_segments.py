"""Time segments of a run: the whole-walk stages read one segment (plus margins) at a time.

A recording up to ``pipeline.segment_s`` long is one segment, whose data are the whole
series: every stage then computes exactly what it computes on the whole walk. A longer one
is cut into equal segments of at most ``segment_s`` of its main stream's samples (the IMU's,
else the depth frames', else the FSR's); each stage reads a segment's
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

__all__ = ["Segment", "SegmentData", "core_mask", "plan_segments", "row_edges", "stream_ranges"]

_INF_NS = 2**62
#: Rows read beyond a segment's margins on either side.
_EXTRA_ROWS = 2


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


def plan_segments(edges_ns: list[int], margin_s: float) -> list[Segment]:
    """Segments between the given inner boundaries (IMU clock, increasing).

    Parameters
    ----------
    edges_ns : list of int
        Where one segment's own rows end and the next one's begin, nanoseconds; empty: one
        segment that reads and keeps everything.
    margin_s : float
        Seconds read beyond each inner boundary.

    Returns
    -------
    list of Segment
    """
    margin = round(margin_s * NS_PER_S)
    bounds = [-_INF_NS, *(int(e) for e in edges_ns), _INF_NS]
    n = len(bounds) - 1
    return [
        Segment(
            index=k, count=n, core_lo_ns=bounds[k], core_hi_ns=bounds[k + 1],
            lo_ns=-_INF_NS if k == 0 else bounds[k] - margin,
            hi_ns=_INF_NS if k == n - 1 else bounds[k + 1] + margin,
        )
        for k in range(n)
    ]  # fmt: skip


def row_edges(n: int, rate_hz: float, segment_s: float) -> list[int]:
    """Rows at which a stream of ``n`` rows at ``rate_hz`` is cut into equal segments of at
    most ``segment_s`` of samples (none when it fits in one).

    Cutting by rows (not by the span of the stamps) keeps every segment's size bounded by
    its samples: a stray stamp years away or a clock that jumps cannot make millions of
    empty segments, and a pause in the recording does not make a segment larger.
    """
    per = max(int(segment_s * rate_hz), 1)
    k = max(1, math.ceil(n / per - 1e-9))
    return [round(i * n / k) for i in range(1, k)]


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
        stamps that go back): the bounds are made non-decreasing. The rows read reach
        ``_EXTRA_ROWS`` beyond the margins, so that a stream with a gap longer than a margin
        still has the neighbours of the segment's own rows (interpolation, nearest rows).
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
        lo = max(min(at(s.lo_ns), c0) - _EXTRA_ROWS, 0)
        hi = min(max(at(s.hi_ns), c1) + _EXTRA_ROWS, n)
        out.append(((lo, hi), (c0, c1)))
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
        The per-frame columns (:class:`vdga.ground.FrameColumns`' names), camera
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

    @classmethod
    def read(cls, seg: Segment, stores: dict, ranges: dict, truth=None) -> SegmentData:
        """The rows of ``seg`` (with its margins) of each of ``stores`` (``imu``, ``fsr``,
        ``frames``: SpillColumns) that has ``ranges`` (:func:`stream_ranges`)."""

        def rows(name: str) -> tuple[dict | None, slice, int]:
            if name not in ranges or stores.get(name) is None:
                return None, slice(0, 0), 0
            (lo, hi), (c0, c1) = ranges[name][seg.index]
            return stores[name].read(lo, hi), slice(c0 - lo, c1 - lo), c0

        imu, imu_core, imu_row0 = rows("imu")
        fsr, fsr_core, fsr_row0 = rows("fsr")
        frames, frames_core, frames_row0 = rows("frames")
        return cls(
            seg, imu=imu, imu_core=imu_core, imu_row0=imu_row0, fsr=fsr, fsr_core=fsr_core,
            fsr_row0=fsr_row0, frames=frames, frames_core=frames_core, frames_row0=frames_row0,
            truth=truth,
        )  # fmt: skip

    def core(self, name: str) -> dict | None:
        """The segment's own rows of ``imu``, ``fsr`` or ``frames`` (views)."""
        arrays = getattr(self, name)
        if arrays is None:
            return None
        sl = getattr(self, f"{name}_core")
        return {k: v[sl] for k, v in arrays.items()}

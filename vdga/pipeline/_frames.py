"""Per-depth-frame results kept as growable columns (a few numbers a frame, never images)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from vdga.conventions import FrameStatus

__all__ = ["STATUS_CODES", "FrameColumns"]

#: Integer code of each status in the columns (index into FrameStatus.ALL).
STATUS_CODES = {s: i for i, s in enumerate(FrameStatus.ALL)}


class FrameColumns:
    """Columns of per-frame results, grown by doubling (amortised O(1) appends).

    Attributes (after :meth:`arrays`)
    ---------------------------------
    stamp_ns : (N,) int64, camera time of each frame.
    status : (N,) int8, index into ``FrameStatus.ALL``.
    normal_w : (N, 3) float64, world normal (NaN without a plane or without orientation).
    normal_c : (N, 3) float64, camera-frame normal (NaN without a plane).
    height_m : (N,) float64.
    inliers : (N,) int64; inlier_ratio : (N,) float64; quality : (N,) float64.
    ms : (N,) float64, compute time of the frame's work, milliseconds.
    """

    _SPEC: ClassVar[dict] = {
        "stamp_ns": (np.int64, ()),
        "status": (np.int8, ()),
        "normal_w": (np.float64, (3,)),
        "normal_c": (np.float64, (3,)),
        "height_m": (np.float64, ()),
        "inliers": (np.int64, ()),
        "inlier_ratio": (np.float64, ()),
        "quality": (np.float64, ()),
        "ms": (np.float64, ()),
    }

    def __init__(self, capacity: int = 1024) -> None:
        self.n = 0
        self._capacity = capacity
        self._cols = {
            k: np.empty((capacity, *shape), dtype) for k, (dtype, shape) in self._SPEC.items()
        }

    def _grow(self) -> None:
        for k, a in self._cols.items():
            b = np.empty((2 * a.shape[0], *a.shape[1:]), a.dtype)
            b[: self.n] = a[: self.n]
            self._cols[k] = b
        self._capacity *= 2

    def append(self, **values: object) -> int:
        """Add one frame's values (every column); returns its index."""
        if self.n == self._capacity:
            self._grow()
        i = self.n
        for k, v in values.items():
            self._cols[k][i] = v
        self.n += 1
        return i

    def arrays(self) -> dict[str, np.ndarray]:
        """Views of the filled part of each column."""
        return {k: a[: self.n] for k, a in self._cols.items()}

"""Columns of a run's series kept in files, not in memory (constant memory on long recordings).

The streaming pass appends its per-sample rows (IMU, FSR, per-frame results) to one raw
file per column in the run's work folder, a block of rows at a time; the whole-walk stages
then read back a time segment at a time (``docs/pipeline.md`` "Memory"). Only the block
being filled and the one before it stay in memory, so that the pass can interpolate the
IMU's latest samples without reading the file.

Reads use ``os.preadv`` into fresh arrays (anonymous memory, freed with the array): a memory
map would keep every page it touched resident for as long as it is mapped.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from pathlib import Path

import numpy as np

__all__ = ["SpillColumns"]

#: Rows per block written to the files.
BLOCK_ROWS = 8192


class SpillColumns:
    """Fixed-width columns appended row by row (or block by block) to raw files.

    Parameters
    ----------
    folder : Path
        Folder of the column files (created; :meth:`close` removes it).
    spec : dict of str to (dtype, shape)
        Columns: ``{"t": (np.int64, ()), "quat": (np.float64, (4,))}``.
    block_rows : int
        Rows held in memory before they are written.

    Attributes
    ----------
    n : int
        Rows appended.
    """

    def __init__(self, folder: Path, spec: dict, *, block_rows: int = BLOCK_ROWS) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._spec = {k: (np.dtype(d), tuple(s)) for k, (d, s) in spec.items()}
        self._block = int(block_rows)
        self._fd: dict[str, int] = {}
        try:
            for k in self._spec:
                self._fd[k] = os.open(
                    self.folder / f"{k}.bin", os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o600
                )
        except OSError:
            self.close()  # the files opened so far
            raise
        self._row_bytes = {k: d.itemsize * int(np.prod(s)) for k, (d, s) in self._spec.items()}
        self._buf = self._new_block()
        self._prev: dict[str, np.ndarray] | None = None  # the last block written
        self._nbuf = 0
        self._nfile = 0  # rows in the files
        self.n = 0

    @property
    def spec(self) -> dict:
        return dict(self._spec)

    def _new_block(self) -> dict[str, np.ndarray]:
        return {k: np.empty((self._block, *s), d) for k, (d, s) in self._spec.items()}

    # -- writing ---------------------------------------------------------------------------

    def append(self, **values: object) -> None:
        """Add one row (every column)."""
        i = self._nbuf
        buf = self._buf
        for k, v in values.items():
            buf[k][i] = v
        self._nbuf = i + 1
        self.n += 1
        if self._nbuf == self._block:
            self._write_block()

    def extend(self, **cols: np.ndarray) -> None:
        """Add rows given as arrays of equal length (every column)."""
        m = len(next(iter(cols.values())))
        done = 0
        while done < m:
            take = min(m - done, self._block - self._nbuf)
            for k, v in cols.items():
                self._buf[k][self._nbuf : self._nbuf + take] = v[done : done + take]
            self._nbuf += take
            self.n += take
            done += take
            if self._nbuf == self._block:
                self._write_block()

    def _write_block(self) -> None:
        n = self._nbuf
        for k, a in self._buf.items():
            os.pwritev(self._fd[k], [memoryview(a[:n]).cast("B")], self._nfile * self._row_bytes[k])
        self._nfile += n
        self._nbuf = 0
        if n == self._block:
            # The written block stays readable in memory (the pass's orientation window);
            # its arrays become the next block's.
            self._prev, self._buf = self._buf, self._prev or self._new_block()
        else:
            self._prev = None  # a part block was written: the tail is the new block only

    def flush(self) -> None:
        """Write the rows still in memory (reads work either way)."""
        if self._nbuf:
            self._write_block()

    def write(self, name: str, lo: int, values: np.ndarray) -> None:
        """Overwrite rows ``lo .. lo + len(values)`` of one column."""
        self.flush()
        a = np.ascontiguousarray(values, dtype=self._spec[name][0])
        hi = lo + len(a)
        if lo < 0 or hi > self.n:
            raise IndexError(f"rows {lo}..{hi} outside 0..{self.n}")
        if lo == hi:
            return  # (a zero-size memoryview cannot be cast)
        os.pwritev(self._fd[name], [memoryview(a).cast("B")], lo * self._row_bytes[name])
        if self._prev is not None:
            # Keep the in-memory copy of the last written block in step.
            p0 = self._nfile - self._block
            a0, a1 = max(lo, p0), min(hi, self._nfile)
            if a0 < a1:
                self._prev[name][a0 - p0 : a1 - p0] = a[a0 - lo : a1 - lo]

    # -- reading ---------------------------------------------------------------------------

    def last(self, name: str):
        """The value of the last row appended."""
        if self._nbuf:
            return self._buf[name][self._nbuf - 1]
        if self._prev is not None:
            return self._prev[name][-1]
        return self.read(self.n - 1, self.n, [name])[name][0]

    def read(self, lo: int, hi: int, names: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Rows ``lo:hi`` of some columns (all by default), as new arrays."""
        lo, hi = max(0, int(lo)), min(self.n, int(hi))
        hi = max(lo, hi)
        out = {}
        for k in self._spec if names is None else names:
            d, s = self._spec[k]
            a = np.empty((hi - lo, *s), d)
            f_hi = min(hi, self._nfile)
            if f_hi > lo:
                nb = (f_hi - lo) * self._row_bytes[k]
                got = os.preadv(self._fd[k], [memoryview(a[: f_hi - lo]).cast("B")],
                                lo * self._row_bytes[k])  # fmt: skip
                if got != nb:
                    raise OSError(f"{self.folder / k}.bin: short read ({got} of {nb} bytes)")
            if hi > self._nfile:
                b0 = max(lo, self._nfile)
                a[b0 - lo :] = self._buf[k][b0 - self._nfile : hi - self._nfile]
            out[k] = a
        return out

    def column(self, name: str) -> np.ndarray:
        """One whole column (a transient copy: the end-of-run statistics read one at a time)."""
        return self.read(0, self.n, [name])[name]

    def tail(self, names: Iterable[str]) -> dict[str, np.ndarray]:
        """The rows still in memory (the last written block and the one being filled), as
        views valid until the next append; ``first_row`` says where they start."""
        names = list(names)
        if self._prev is None:
            return {k: self._buf[k][: self._nbuf] for k in names}
        return {k: np.concatenate([self._prev[k], self._buf[k][: self._nbuf]]) for k in names}

    def tail_first_row(self) -> int:
        """Index of the first row :meth:`tail` returns."""
        return self._nfile - (self._block if self._prev is not None else 0)

    def searchsorted(self, name: str, value: int, side: str = "left") -> int:
        """``np.searchsorted`` on a one-dimensional, sorted column, reading a few rows."""
        lo, hi = 0, self.n
        # Bisection on the file: ~log2(n) reads of one row each.
        while lo < hi:
            mid = (lo + hi) // 2
            x = self.read(mid, mid + 1, [name])[name][0]
            if x < value or (side == "right" and x == value):
                lo = mid + 1
            else:
                hi = mid
        return lo

    def blocks(self, names: Iterable[str] | None = None, rows: int = 65536):
        """``(lo, arrays)`` of consecutive row blocks of some columns."""
        names = list(self._spec if names is None else names)
        for lo in range(0, self.n, rows):
            yield lo, self.read(lo, lo + rows, names)

    def close(self) -> None:
        """Close and delete the files (idempotent)."""
        fds, self._fd = self._fd, {}
        for fd in fds.values():
            os.close(fd)
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> SpillColumns:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

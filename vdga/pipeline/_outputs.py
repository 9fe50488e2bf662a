"""Output folders that are never half-written: a work folder, atomic renames, a marker last.

A run writes every file into ``OUT/.partial-<token>/``. When all of it is there, each file is
moved into ``OUT`` with :func:`os.replace` (atomic on one file system) and then the completion
marker ``OUT/.vdga-complete.json`` is written, last, through a temporary name. The marker
holds what the outputs were made from (the recording's size and modification time, the hash
of the configuration, mount and model); a later run skips the recording only when the marker
is there and matches. An interrupted run (Ctrl-C, a crash, a killed worker) leaves at most a
``.partial-*`` folder, which the next run on that folder removes, and never a marker.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "MARKER_NAME",
    "CsvTable",
    "OutputFolder",
    "file_sha256",
    "input_fingerprint",
    "read_marker",
    "write_json_atomic",
]

MARKER_NAME = ".vdga-complete.json"
_PARTIAL_PREFIX = ".partial-"


def file_sha256(path: str | Path | None) -> str | None:
    """SHA-256 (hex) of a file's bytes, or ``None`` for no file."""
    if path is None:
        return None
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def input_fingerprint(path: str | Path) -> dict[str, Any]:
    """Size and modification time of a recording (a file, or every file of a bag folder).

    Returns
    -------
    dict
        ``{"path": str, "size": int (bytes), "mtime_ns": int (latest), "files": int}``.
    """
    path = Path(path)
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    stats = [p.stat() for p in files]
    return {
        "path": str(path.resolve()),
        "size": int(sum(s.st_size for s in stats)),
        "mtime_ns": int(max((s.st_mtime_ns for s in stats), default=0)),
        "files": len(files),
    }


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write JSON through a temporary name and :func:`os.replace` (readers never see half)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n")
    os.replace(tmp, path)
    return path


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def read_marker(out_dir: str | Path) -> dict | None:
    """The completion marker of an output folder, or ``None`` when absent or unreadable."""
    try:
        return json.loads((Path(out_dir) / MARKER_NAME).read_text())
    except (OSError, ValueError):
        return None


class OutputFolder:
    """Build one recording's outputs in a work folder, then publish them (marker last).

    Parameters
    ----------
    out_dir : path
        The recording's output folder (created when missing).

    Examples
    --------
    >>> folder = OutputFolder(out)                 # doctest: +SKIP
    >>> with folder as work:                       # work: Path of the .partial-* folder
    ...     (work / "ground.csv").write_text(...)
    ...     folder.commit(marker={...})            # move files, then write the marker
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.out_dir = Path(out_dir)
        self.work: Path | None = None
        self.committed = False

    def __enter__(self) -> Path:
        self._created = not self.out_dir.exists()
        self.out_dir.mkdir(parents=True, exist_ok=True)
        # Left-overs of interrupted runs on this folder: never published, safe to drop.
        for stale in self.out_dir.glob(_PARTIAL_PREFIX + "*"):
            shutil.rmtree(stale, ignore_errors=True)
        self.work = self.out_dir / f"{_PARTIAL_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.work.mkdir()
        return self.work

    def __exit__(self, *exc: object) -> None:
        if self.work is not None:
            shutil.rmtree(self.work, ignore_errors=True)
            self.work = None
            if not self.committed and self._created:
                # A failed or interrupted first run leaves no empty folder behind.
                with contextlib.suppress(OSError):
                    self.out_dir.rmdir()

    def commit(self, marker: dict[str, Any]) -> None:
        """Move every file of the work folder into the output folder, then write the marker.

        The old marker goes first, so that a run interrupted while moving files leaves a
        folder that a rerun redoes. Figures of an older run that this one did not make are
        removed (a folder holds one run's outputs).
        """
        assert self.work is not None, "commit() inside the with block"
        with contextlib.suppress(FileNotFoundError):
            (self.out_dir / MARKER_NAME).unlink()
        new_files = sorted(p for p in self.work.rglob("*") if p.is_file())
        rel = {p.relative_to(self.work) for p in new_files}
        old_figures = self.out_dir / "figures"
        if old_figures.is_dir():
            for p in old_figures.glob("*.png"):
                if p.relative_to(self.out_dir) not in rel:
                    p.unlink()
        for src in new_files:
            dst = self.out_dir / src.relative_to(self.work)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        with contextlib.suppress(FileNotFoundError):
            (self.out_dir / "vdga-error.txt").unlink()  # an earlier run's failure report
        marker = dict(marker, outputs=sorted(str(r) for r in rel))
        write_json_atomic(self.out_dir / MARKER_NAME, marker)
        self.committed = True


class CsvTable:
    """A CSV file written in blocks of rows (buffered: one write per block, not per row).

    Parameters
    ----------
    path : path
        The file to create.
    columns : sequence of str
        Header.
    block_rows : int
        Rows buffered before one write.
    """

    def __init__(self, path: str | Path, columns: tuple[str, ...], block_rows: int = 4096) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.block_rows = int(block_rows)
        self._f = open(self.path, "w", newline="", encoding="utf-8")
        self._buf = io.StringIO()
        self._writer = csv.writer(self._buf, lineterminator="\n")
        self._writer.writerow(self.columns)
        self._rows = 0
        self.n_rows = 0

    def add(self, row: tuple | list) -> None:
        """Append one row (already formatted strings or numbers)."""
        self._writer.writerow(row)
        self._rows += 1
        self.n_rows += 1
        if self._rows >= self.block_rows:
            self._flush()

    def add_many(self, rows: list) -> None:
        """Append many rows at once."""
        self._writer.writerows(rows)
        self._rows += len(rows)
        self.n_rows += len(rows)
        if self._rows >= self.block_rows:
            self._flush()

    def _flush(self) -> None:
        self._f.write(self._buf.getvalue())
        self._buf.seek(0)
        self._buf.truncate()
        self._rows = 0

    def close(self) -> None:
        if not self._f.closed:
            self._flush()
            self._f.close()

    def __enter__(self) -> CsvTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

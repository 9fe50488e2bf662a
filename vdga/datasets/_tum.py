"""TUM trajectories: ``timestamp tx ty tz qx qy qz qw`` per line (seconds, T_world_cam)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from vdga.datasets._common import DatasetError, check_finite

__all__ = ["read_tum_trajectory", "write_tum_trajectory"]


def read_tum_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """A TUM trajectory file (evo's format; ``#`` comments and blank lines allowed).

    Returns
    -------
    stamp_ns : ndarray, shape (N,), int64
        Time stamps (the file's seconds, rounded to nanoseconds).
    T_world_cam : ndarray, shape (N, 4, 4)
        Poses, metres.

    Raises
    ------
    DatasetError
        A line that is not 8 numbers, a quaternion not of unit norm (1e-3), time stamps that
        do not increase, fewer than 2 poses.
    """
    from vdga.datasets._rgbd import poses_from_tum_rows

    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "no such trajectory file")
    rows, t_ns = [], []
    for i, ln in enumerate(path.read_text().splitlines(), start=1):
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.replace(",", " ").split()
        try:
            if len(parts) != 8:
                raise ValueError(f"{len(parts)} values")
            vals = [float(x) for x in parts]
        except ValueError as exc:
            raise DatasetError(
                path, f"line {i}: expected 'timestamp tx ty tz qx qy qz qw' ({exc})"
            ) from None
        t_ns.append(round(vals[0] * 1e9))
        rows.append(vals[1:])
    if len(rows) < 2:
        raise DatasetError(path, f"{len(rows)} poses; a trajectory needs at least 2")
    stamp = np.asarray(t_ns, dtype=np.int64)
    if np.any(np.diff(stamp) <= 0):
        i = int(np.argmax(np.diff(stamp) <= 0))
        raise DatasetError(path, f"time stamps must increase (pose {i + 2} is not after {i + 1})")
    arr = check_finite(path, "poses", np.asarray(rows))
    return stamp, poses_from_tum_rows(path, arr)


def write_tum_trajectory(path: str | Path, stamp_ns: np.ndarray, T_world_cam: np.ndarray) -> None:
    """Write poses (N, 4, 4) at ``stamp_ns`` (N,) as a TUM file, atomically."""
    from scipy.spatial.transform import Rotation

    path = Path(path)
    T = np.asarray(T_world_cam, dtype=np.float64)
    q = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    s = np.asarray(stamp_ns, dtype=np.int64)
    lines = [
        f"{t // 1_000_000_000}.{t % 1_000_000_000:09d} "
        + " ".join(f"{v:.9f}" for v in (*p[:3, 3], *qq))
        for t, p, qq in zip(s.tolist(), T, q, strict=True)
    ]
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write("\n".join(lines) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

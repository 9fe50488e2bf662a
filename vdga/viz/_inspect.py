"""Read a ``.rrd`` back with Rerun's own chunk reader: what entities, how many samples.

Used by the tests (the written file is the truth of what was logged) and by ``vdga view
FILE.rrd --json``-style checks. Rerun 0.41 reads files with ``rerun.chunk.RrdReader`` (the
older ``rerun.dataframe.load_recording`` is gone; its successor, ``ChunkStore.reader``,
needs the optional ``datafusion`` package, which vdga does not depend on).
"""

from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vdga._errors import InputError
from vdga.viz._layout import TIMELINE

__all__ = ["RrdSummary", "read_rrd_series", "read_rrd_summary"]


def _entity(path: str) -> str:
    return path.lstrip("/")


@dataclass
class RrdSummary:
    """Contents of one recording in a ``.rrd``.

    Attributes
    ----------
    application_id, recording_id : str
    rows : dict of str to int
        Temporal rows per entity path (no leading slash): one per logged sample.
    component_rows : dict of (str, str) to int
        Non-null temporal rows per (entity, component), e.g. ``("world/ground/plane",
        "Mesh3D:vertex_positions")``: rows where that component was logged.
    static : dict of str to set of str
        Static components per entity.
    time_range_ns : dict of str to (int, int)
        First and last stamp per entity on the ``sensor_time`` timeline, ns.
    timelines : set of str
    has_blueprint : bool
        The file carries a default blueprint.
    """

    application_id: str
    recording_id: str
    rows: dict[str, int] = field(default_factory=dict)
    component_rows: dict[tuple[str, str], int] = field(default_factory=dict)
    static: dict[str, set[str]] = field(default_factory=dict)
    time_range_ns: dict[str, tuple[int, int]] = field(default_factory=dict)
    timelines: set[str] = field(default_factory=set)
    has_blueprint: bool = False

    @property
    def entities(self) -> set[str]:
        """Every entity with temporal or static data."""
        return set(self.rows) | set(self.static)


def _open(path: str | os.PathLike[str]):
    import rerun as rr

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such .rrd file")
    try:
        return rr.chunk.RrdReader(p)
    except Exception as exc:  # Rerun raises plain ValueError/IOError for unreadable files
        raise InputError(f"{p}: not a readable .rrd file ({exc})") from exc


def read_rrd_summary(path: str | os.PathLike[str]) -> RrdSummary:
    """Entities and sample counts of the (first) recording in a ``.rrd`` file.

    Raises
    ------
    InputError
        The file is missing or not an ``.rrd`` this Rerun version reads.
    """
    reader = _open(path)
    stores = reader.recordings()
    if not stores:
        raise InputError(f"{path}: the .rrd holds no recording")
    store = stores[0]
    out = RrdSummary(application_id=store.application_id, recording_id=store.recording_id)
    out.has_blueprint = bool(reader.blueprints())
    rows: dict[str, int] = defaultdict(int)
    comp_rows: dict[tuple[str, str], int] = defaultdict(int)
    static: dict[str, set[str]] = defaultdict(set)
    t_lo: dict[str, int] = {}
    t_hi: dict[str, int] = {}
    for chunk in reader.stream(store=store):
        ent = _entity(chunk.entity_path)
        if ent.startswith("__"):  # recording properties
            continue
        batch = chunk.to_record_batch()
        data_cols = [
            f.name for f in batch.schema if (f.metadata or {}).get(b"rerun:kind") == b"data"
        ]
        if chunk.is_static:
            static[ent].update(data_cols)
            continue
        out.timelines.update(chunk.timeline_names)
        rows[ent] += chunk.num_rows
        for name in data_cols:
            comp_rows[(ent, name)] += chunk.num_rows - batch.column(name).null_count
        if TIMELINE in batch.schema.names and chunk.num_rows:
            t = batch.column(TIMELINE).cast("int64").to_numpy(zero_copy_only=False)
            t_lo[ent] = min(int(t.min()), t_lo.get(ent, int(t.min())))
            t_hi[ent] = max(int(t.max()), t_hi.get(ent, int(t.max())))
    out.rows = dict(rows)
    out.component_rows = dict(comp_rows)
    out.static = dict(static)
    out.time_range_ns = {e: (t_lo[e], t_hi[e]) for e in t_lo}
    return out


def read_rrd_series(
    path: str | os.PathLike[str], entity: str, component: str = "Scalars:scalars"
) -> tuple[np.ndarray, np.ndarray]:
    """One scalar entity's samples from a ``.rrd``, in time order.

    Returns
    -------
    stamp_ns : ndarray of int64, shape (N,)
        ``sensor_time`` of each sample, ns.
    values : ndarray of float64, shape (N, K)
        The K scalars of each sample.
    """
    reader = _open(path)
    ent = _entity(entity)
    stamps: list[np.ndarray] = []
    values: list[np.ndarray] = []
    for chunk in reader.stream():
        if _entity(chunk.entity_path) != ent or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        col = batch.column(component)
        keep = ~np.asarray(col.is_null().to_numpy(zero_copy_only=False), dtype=bool)
        t = batch.column(TIMELINE).cast("int64").to_numpy(zero_copy_only=False)[keep]
        v = [np.asarray(x, dtype=np.float64) for x in col.to_pylist() if x is not None]
        stamps.append(t)
        values.append(np.stack(v) if v else np.empty((0, 0)))
    if not stamps:
        raise InputError(f"{path}: no samples of {entity} ({component})")
    t = np.concatenate(stamps)
    v = np.concatenate([x for x in values if x.size], axis=0) if t.size else np.empty((0, 0))
    order = np.argsort(t, kind="stable")
    return t[order], v[order]

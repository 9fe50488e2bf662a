"""A study: every recording of a folder, one output folder each, in parallel, resumable.

Each recording is one task (:func:`run_task`) that never raises: its outcome is one row of the
study table ``study.csv``. Tasks run in this process (``jobs=1``), in worker processes
(``concurrent.futures.ProcessPoolExecutor``) or on a Dask cluster (``scheduler=ADDRESS``);
the task is the same in all three. A recording whose output folder holds a completion marker
that matches its input, configuration, mount and model is skipped (its row is read back from
the marker), so a rerun after a crash or Ctrl-C picks up where the last one stopped.
"""

from __future__ import annotations

import csv
import io
import os
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vdga._errors import InputError, VdgaError

__all__ = [
    "STUDY_COLUMNS",
    "RecordingTask",
    "StudyResult",
    "find_recordings",
    "is_recording",
    "process_study",
    "run_task",
]

#: Columns of study.csv, one row per recording.
STUDY_COLUMNS = (
    "recording", "status", "reason", "out_dir", "duration_s", "depth_frames", "ok_share",
    "imu_samples", "fsr_samples", "heel_strikes", "cadence_strides_per_min",
    "incl_x_deg_mean", "incl_y_deg_mean", "normal_error_deg_median", "phase_rmse_pct_honest",
    "phase_within_10_pct_honest", "frames_per_s", "seconds", "skipped",
)  # fmt: skip

_SUFFIXES = (".bag", ".mcap")
#: File holding a failed recording's full error, in its output folder.
ERROR_NAME = "vdga-error.txt"
#: Seconds to wait for a Dask scheduler before giving up.
DASK_CONNECT_TIMEOUT_S = 10.0


def is_recording(path: Path) -> bool:
    """A ROS1 .bag, a .mcap file, or a ROS2 bag folder (holding metadata.yaml)."""
    if path.is_file():
        return path.suffix in _SUFFIXES
    return path.is_dir() and (path / "metadata.yaml").is_file()


def find_recordings(path: str | Path) -> list[Path]:
    """The recordings under ``path`` (itself when it is one), sorted; ROS2 bag folders are
    not searched inside, and folders starting with ``.`` are ignored."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file or folder")
    if is_recording(path):
        return [path]
    if path.is_file():
        raise InputError(f"{path}: not a recording (.bag, .mcap or ROS2 bag folder)")
    found: list[Path] = []
    for root, dirs, files in os.walk(path):
        r = Path(root)
        keep = []
        for d in sorted(dirs):
            if d.startswith("."):
                continue
            if (r / d / "metadata.yaml").is_file():
                found.append(r / d)
            else:
                keep.append(d)
        dirs[:] = keep
        found += [r / f for f in files if Path(f).suffix in _SUFFIXES and not f.startswith(".")]
    return sorted(found)


@dataclass(frozen=True)
class RecordingTask:
    """Everything one recording's processing needs (picklable: sent to workers/clusters).

    Attributes
    ----------
    recording : Path
    out_dir : Path
    mount : Path or None
        Mount file; None means ``<stem>.mount.yaml`` beside the recording when it exists.
    config : VdgaConfig
    gait_model : Path or None
    force : bool
        Process even when the outputs are up to date.
    """

    recording: Path
    out_dir: Path
    mount: Path | None
    config: Any
    gait_model: Path | None = None
    force: bool = False

    def mount_path(self) -> Path | None:
        if self.mount is not None:
            return self.mount
        from vdga.io import find_sidecar_mount

        return find_sidecar_mount(self.recording)


def _row_from_summary(task: RecordingTask, summary: dict, status: str, seconds: float) -> dict:
    counts = summary.get("counts") or {}
    gait = summary.get("gait") or {}
    ground = summary.get("ground") or {}
    incl = ground.get("inclination_deg") or {}
    vs = (ground.get("vs_truth") or {}).get("normal_error_deg") or {}
    honest = {}
    st = gait.get("self_trained_model") or {}
    by = st.get("by_features") or {}
    main = by.get(st.get("phase_column") or "", {})
    if isinstance(main, dict) and isinstance(main.get("honest_pct"), dict):
        honest = main["honest_pct"]
    elif isinstance((gait.get("phase_model") or {}).get("vs_labels_pct"), dict):
        honest = gait["phase_model"]["vs_labels_pct"]
    timing = summary.get("timing") or {}
    return {
        "recording": str(task.recording),
        "status": status,
        "reason": "",
        "out_dir": str(task.out_dir),
        "duration_s": summary.get("duration_s"),
        "depth_frames": counts.get("depth"),
        "ok_share": ground.get("ok_share"),
        "imu_samples": counts.get("imu"),
        "fsr_samples": counts.get("heel_pressure"),
        "heel_strikes": gait.get("heel_strikes"),
        "cadence_strides_per_min": gait.get("cadence_strides_per_min"),
        "incl_x_deg_mean": (incl.get("x") or {}).get("mean"),
        "incl_y_deg_mean": (incl.get("y") or {}).get("mean"),
        "normal_error_deg_median": vs.get("median"),
        "phase_rmse_pct_honest": honest.get("rmse"),
        "phase_within_10_pct_honest": honest.get("within_10"),
        "frames_per_s": timing.get("frames_per_s"),
        "seconds": round(seconds, 3),
        "skipped": "; ".join(summary.get("skipped") or []),
    }


def up_to_date(task: RecordingTask) -> dict | None:
    """The marker of ``task.out_dir`` when it matches this task's inputs, else None."""
    from vdga.pipeline._outputs import read_marker
    from vdga.pipeline._process import run_fingerprint

    marker = read_marker(task.out_dir)
    if marker is None or not task.recording.exists():
        return None
    want = run_fingerprint(task.recording, task.config, task.mount_path(), task.gait_model)
    if any(marker.get(k) != v for k, v in want.items()):
        return None
    if not all((task.out_dir / p).is_file() for p in marker.get("outputs", [])):
        return None
    return marker


def run_task(task: RecordingTask) -> dict:
    """Process one recording; returns its study row and never raises (except Ctrl-C).

    The row's ``status`` is ``done``, ``up_to_date`` or ``failed`` (with ``reason``).
    """
    from vdga.pipeline._process import process_recording

    t0 = time.perf_counter()
    try:
        if not task.force:
            marker = up_to_date(task)
            if marker is not None:
                return _row_from_summary(task, _read_summary(task, marker), "up_to_date", 0.0)
        res = process_recording(
            task.recording,
            task.out_dir,
            mount=task.mount_path(),
            config=task.config,
            gait_model=task.gait_model,
        )
        return _row_from_summary(task, res.summary, "done", time.perf_counter() - t0)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # one recording's failure must not stop the study
        reason = str(exc) if isinstance(exc, VdgaError) else f"{type(exc).__name__}: {exc}"
        row = {c: "" for c in STUDY_COLUMNS}
        row.update(
            recording=str(task.recording),
            status="failed",
            reason=reason.splitlines()[0] if reason else type(exc).__name__,
            out_dir=str(task.out_dir),
            seconds=round(time.perf_counter() - t0, 3),
        )
        if not isinstance(exc, VdgaError):
            row["traceback"] = traceback.format_exc()
        # The full reason beside the (unpublished) outputs; a later success removes it.
        try:
            task.out_dir.mkdir(parents=True, exist_ok=True)
            (task.out_dir / ERROR_NAME).write_text(row.get("traceback") or reason + "\n")
        except OSError:
            pass
        return row


def _read_summary(task: RecordingTask, marker: dict) -> dict:
    import json

    try:
        return json.loads((task.out_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return marker.get("summary") or {}


@dataclass
class StudyResult:
    """Outcome of :func:`process_study`.

    Attributes
    ----------
    rows : list of dict
        One study row per recording (``STUDY_COLUMNS``), in input order.
    study_csv : Path or None
        The study table (written when processing a folder).
    """

    rows: list[dict] = field(default_factory=list)
    study_csv: Path | None = None

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "failed"]


def _out_dir_for(rec: Path, root: Path, out: Path) -> Path:
    rel = rec.relative_to(root) if root.is_dir() and rec != root else Path(rec.name)
    name = rel.name.removesuffix(rel.suffix) if rec.is_file() else rel.name
    return out / rel.parent / name


def make_tasks(
    inputs: Path,
    out: Path,
    *,
    mount: Path | None,
    config: Any,
    gait_model: Path | None = None,
    force: bool = False,
) -> list[RecordingTask]:
    """One task per recording under ``inputs``; output folders mirror the input tree.

    A recording's folder is named after it without its extension (``walk.bag`` ->
    ``walk/``), except where that name is shared (``walk.bag`` beside ``walk.mcap`` or a ROS2
    bag folder ``walk``): those files keep their extension (``walk.bag/``, ``walk.mcap/``),
    so that no two recordings write into one folder.
    """
    recs = find_recordings(inputs)
    if not recs:
        raise InputError(f"{inputs}: no recordings found (.bag, .mcap or ROS2 bag folders)")
    dirs = [_out_dir_for(r, inputs, out) for r in recs]
    seen: dict[Path, int] = {}
    for d in dirs:
        seen[d] = seen.get(d, 0) + 1
    dirs = [
        d.with_name(r.name) if seen[d] > 1 and r.is_file() else d
        for r, d in zip(recs, dirs, strict=True)
    ]
    return [
        RecordingTask(r, d, mount, config, gait_model, force)
        for r, d in zip(recs, dirs, strict=True)
    ]


#: Worker side of :func:`_run_pool`: one byte per task of the study in shared memory, set
#: to 1 by the worker that starts it.
_STARTED = None


_IN_TASK = False
_STOPPED = False
_STOPPING = None  # the parent's shared flag: set before it stops the workers


def _stop(signum, frame) -> None:
    """A pool worker's SIGTERM.

    From the parent (its shared flag set: Ctrl-C): stop the running recording (its outputs
    are not published, OutputFolder removes the partial folder) and start no other (the pool
    may already have queued one to this worker); once only, so that the cleanup itself is not
    interrupted. From anything else (an OOM killer, an administrator): die of it as before, so
    the pool's recovery reports this recording and the study goes on.
    """
    import signal

    global _STOPPED
    if _STOPPING is None or not _STOPPING.value:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _STOPPED = True
    if _IN_TASK:
        raise KeyboardInterrupt
    # Between tasks (still importing, or waiting for the next): nothing to clean up, and the
    # pool would keep this worker waiting for a task until the grace period killed it.
    os._exit(130)


def _pool_init(started, stopping) -> None:
    import signal

    global _STARTED, _STOPPING
    _STARTED, _STOPPING = started, stopping
    # Ctrl-C is the parent's to handle: it stops the workers with one SIGTERM each (below),
    # whether the SIGINT reached the whole process group (a terminal) or only the parent
    # (kill -INT, a job scheduler), and a worker never sees two interrupts.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop)


def _pool_task(i: int, task: RecordingTask) -> dict:
    global _IN_TASK
    # In the task before the check: a stop arriving in between then interrupts the task
    # instead of only setting the flag.
    _IN_TASK = True
    try:
        if _STOPPED:
            raise KeyboardInterrupt
        # A store into shared memory: visible to the parent even when this worker dies
        # right after it, and it never blocks (a queue read only after the pool ends would
        # fill its pipe after a few thousand notes and stall every worker).
        _STARTED[i] = 1
        return run_task(task)
    except KeyboardInterrupt:
        if _STOPPED:
            # Stopped by the parent: the recording's work folder is gone (OutputFolder);
            # end now, since the pool would keep this worker waiting for its next task
            # until the grace period killed it (Ctrl-C took 20 s).
            os._exit(130)
        raise
    finally:
        _IN_TASK = False


#: Seconds a stopped worker has to clean up before it is killed.
_STOP_GRACE_S = 20.0


def _stop_workers(pool: ProcessPoolExecutor, stopping) -> None:
    """Stop every live worker of ``pool``: one SIGTERM each (see :func:`_stop`), then SIGKILL
    for any still alive after :data:`_STOP_GRACE_S` (stuck in a long C call)."""
    stopping.value = 1
    # The executor has no public handle on its processes; _processes is the stable
    # attribute (Python 3.8-3.13) and is read only here.
    procs = [p for p in (getattr(pool, "_processes", None) or {}).values() if p.is_alive()]
    for proc in procs:
        proc.terminate()
    deadline = time.monotonic() + _STOP_GRACE_S
    for proc in procs:
        proc.join(max(deadline - time.monotonic(), 0.0))
        if proc.is_alive():
            proc.kill()


def _died_row(task: RecordingTask, exitcode: int | None, seconds: float) -> dict:
    import signal

    if exitcode is not None and exitcode < 0:
        try:
            how = f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            how = f"killed by signal {-exitcode}"
    else:
        how = f"exit code {exitcode}"
    row = {c: "" for c in STUDY_COLUMNS}
    row.update(
        recording=str(task.recording), status="failed",
        reason=f"worker process died ({how}) while processing it", out_dir=str(task.out_dir),
        seconds=round(seconds, 3),
    )  # fmt: skip
    return row


def _solo_main(task: RecordingTask, conn, stopping) -> None:
    global _IN_TASK
    _pool_init(None, stopping)  # the same signals as a pool worker (see _stop)
    _IN_TASK = True
    try:
        conn.send(run_task(task))
    except KeyboardInterrupt:
        pass  # stopped by the parent (Ctrl-C): the parent reports it
    finally:
        _IN_TASK = False
        conn.close()


def _run_alone(task: RecordingTask, ctx) -> dict:
    """One task in a process of its own: its row, or a failed row if the process died."""
    t0 = time.perf_counter()
    recv, send = ctx.Pipe(duplex=False)
    stopping = ctx.RawValue("b", 0)
    proc = ctx.Process(target=_solo_main, args=(task, send, stopping), name="vdga-solo")
    proc.start()
    send.close()
    try:
        try:
            row = recv.recv()
        except EOFError:  # died before sending its row
            row = None
        proc.join()
    except KeyboardInterrupt:
        stopping.value = 1
        proc.terminate()
        proc.join(_STOP_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()
        raise
    finally:
        recv.close()
    return row if row is not None else _died_row(task, proc.exitcode, time.perf_counter() - t0)


def _run_pool(tasks: list[RecordingTask], jobs: int, on_row: Callable[[int, dict], None]) -> None:
    """Tasks in ``jobs`` worker processes; a worker dying outright fails only its own task.

    A worker that dies (segfault, OOM kill, ``os._exit``) breaks the whole pool: every task
    not finished then gets ``BrokenProcessPool``. The tasks that had started (each worker
    notes its task's index before running it) are each rerun alone in a fresh process, which
    identifies the culprit (reported failed with its exit code or signal); those that had
    not started go on in a new pool of ``jobs`` workers.
    """
    import multiprocessing

    # spawn: workers start clean (no inherited threads of Rerun/Open3D from this process).
    ctx = multiprocessing.get_context("spawn")
    todo = list(range(len(tasks)))
    while todo:
        # Unsynchronised: each byte has one writer (the worker running that task) and the
        # parent reads them only once the pool has shut down.
        started_flags = ctx.RawArray("b", len(tasks))
        stopping = ctx.RawValue("b", 0)
        broken: list[int] = []
        with ProcessPoolExecutor(
            max_workers=min(jobs, len(todo)), mp_context=ctx,
            initializer=_pool_init, initargs=(started_flags, stopping),
        ) as pool:  # fmt: skip
            try:
                futures = {pool.submit(_pool_task, i, tasks[i]): i for i in todo}
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        broken.append(i)
                        continue
                    on_row(i, row)
            except KeyboardInterrupt:
                _stop_workers(pool, stopping)
                pool.shutdown(wait=True, cancel_futures=True)
                raise
        if not broken:
            return
        started = {i for i in broken if started_flags[i]}
        # A worker that died outside any task leaves no suspect: isolate every broken task.
        suspects = sorted(i for i in broken if i in started) or sorted(broken)
        for i in suspects:
            on_row(i, _run_alone(tasks[i], ctx))
        todo = sorted(set(broken) - set(suspects))


def _run_dask(
    tasks: list[RecordingTask], scheduler: str, on_row: Callable[[int, dict], None]
) -> None:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise InputError(
            "--scheduler needs Dask distributed: pip install 'vdga[cluster]'"
        ) from None
    try:
        client = Client(scheduler, timeout=f"{DASK_CONNECT_TIMEOUT_S}s", set_as_default=False)
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        futures = {}
        for i, t in enumerate(tasks):
            futures[client.submit(run_task, t, pure=False, key=f"vdga-{i}-{t.recording.name}")] = i
        try:
            for fut in dask_completed(list(futures), loop=client.loop):
                i = futures[fut]
                if fut.status == "error":
                    row = {c: "" for c in STUDY_COLUMNS}
                    row.update(
                        recording=str(tasks[i].recording),
                        status="failed",
                        reason=f"dask task failed: {fut.exception()}",
                        out_dir=str(tasks[i].out_dir),
                    )
                    on_row(i, row)
                else:
                    on_row(i, fut.result())
        except KeyboardInterrupt:
            # Tasks already running finish or die with their workers; none is marked done
            # unless it published its outputs (marker last).
            client.cancel(list(futures))
            raise
    finally:
        client.close()


def write_study_csv(path: Path, rows: Iterable[dict]) -> Path:
    """Write the study table through a temporary name (atomic)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=STUDY_COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in STUDY_COLUMNS})
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)
    return path


def process_study(
    inputs: str | Path,
    out: str | Path,
    *,
    mount: str | Path | None = None,
    config: Any = None,
    gait_model: str | Path | None = None,
    jobs: int = 1,
    scheduler: str | None = None,
    force: bool = False,
    on_row: Callable[[int, int, dict], None] | None = None,
) -> StudyResult:
    """Process every recording under ``inputs`` into ``out/<name>/``, then ``out/study.csv``.

    Parameters
    ----------
    inputs : path
        A folder of recordings (searched recursively) or one recording.
    out : path
        Root of the output folders.
    mount : path, optional
        One mount file for all; otherwise each recording's ``<stem>.mount.yaml``.
    config : VdgaConfig, optional
    gait_model : path, optional
    jobs : int
        Worker processes (1: in this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); overrides ``jobs``.
    force : bool
        Reprocess recordings whose outputs are up to date.
    on_row : callable, optional
        ``on_row(done, total, row)`` after each recording.

    Returns
    -------
    StudyResult
    """
    from vdga.config import VdgaConfig

    if jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {jobs}")
    inputs, out = Path(inputs), Path(out)
    tasks = make_tasks(
        inputs,
        out,
        mount=Path(mount) if mount else None,
        config=config or VdgaConfig(),
        gait_model=Path(gait_model) if gait_model else None,
        force=force,
    )
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict | None] = [None] * len(tasks)
    study_csv = out / "study.csv"
    done = 0

    def got(i: int, row: dict) -> None:
        nonlocal done
        rows[i] = row
        done += 1
        # The table is rewritten after every recording: an interrupted study still has one.
        write_study_csv(study_csv, [r for r in rows if r is not None])
        if on_row is not None:
            on_row(done, len(tasks), row)

    if scheduler:
        _run_dask(tasks, scheduler, got)
    elif jobs == 1 or len(tasks) == 1:
        for i, t in enumerate(tasks):
            got(i, run_task(t))
    else:
        _run_pool(tasks, min(jobs, len(tasks)), got)
    final = [r for r in rows if r is not None]
    write_study_csv(study_csv, final)
    return StudyResult(final, study_csv)

"""Folders of recordings: study table, failures, resuming, worker processes, Dask."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from tests.pipeline._make import Walk, write_walk
from vdga import InputError
from vdga.config import VdgaConfig
from vdga.pipeline import (
    STUDY_COLUMNS,
    PipelineConfig,
    find_recordings,
    process_study,
    read_marker,
)

CFG = VdgaConfig().replace(pipeline=PipelineConfig(rrd=False, figures=False))
SHORT = Walk(duration_s=3.0)


def _study(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        assert tuple(r.fieldnames) == STUDY_COLUMNS
        return {row["recording"].rsplit("/", 1)[-1]: row for row in r}


@pytest.fixture
def study_dir(tmp_path):
    d = tmp_path / "study"
    (d / "s2").mkdir(parents=True)
    write_walk(d / "a.bag", SHORT)
    write_walk(d / "s2" / "b.bag", Walk(duration_s=3.0, pitch_deg=50.0))
    (d / "broken.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 64)
    (d / "notes.txt").write_text("not a recording")
    return d


def test_find_recordings_walks_the_tree(study_dir, tmp_path):
    found = [p.relative_to(study_dir).as_posix() for p in find_recordings(study_dir)]
    assert found == ["a.bag", "broken.bag", "s2/b.bag"]
    with pytest.raises(InputError, match="no such file"):
        find_recordings(tmp_path / "nothing")
    with pytest.raises(InputError, match="not a recording"):
        find_recordings(study_dir / "notes.txt")


def test_a_crash_does_not_stop_the_others_and_a_rerun_resumes(study_dir, tmp_path):
    out = tmp_path / "results"
    res = process_study(study_dir, out, config=CFG)
    rows = _study(out / "study.csv")
    assert set(rows) == {"a.bag", "b.bag", "broken.bag"}
    assert rows["a.bag"]["status"] == "done" and rows["b.bag"]["status"] == "done"
    assert rows["broken.bag"]["status"] == "failed"
    assert "broken.bag" in rows["broken.bag"]["reason"]
    assert len(res.failed) == 1
    # One output folder per recording, mirroring the input tree.
    assert read_marker(out / "a") is not None and read_marker(out / "s2" / "b") is not None
    assert read_marker(out / "broken") is None
    assert "broken.bag" in (out / "broken" / "vdga-error.txt").read_text()
    assert int(rows["a.bag"]["depth_frames"]) == 45
    assert float(rows["b.bag"]["ok_share"]) == 1.0

    # Rerun: finished recordings are skipped, the failed one is tried again.
    mtime = (out / "a" / "ground.csv").stat().st_mtime_ns
    process_study(study_dir, out, config=CFG)
    rows = _study(out / "study.csv")
    assert rows["a.bag"]["status"] == "up_to_date" and rows["b.bag"]["status"] == "up_to_date"
    assert rows["a.bag"]["depth_frames"] == "45"  # the row is rebuilt from the summary
    assert (out / "a" / "ground.csv").stat().st_mtime_ns == mtime
    assert rows["broken.bag"]["status"] == "failed"

    # Fix the broken recording: only it is processed.
    (study_dir / "broken.bag").unlink()
    write_walk(study_dir / "broken.bag", SHORT)
    process_study(study_dir, out, config=CFG)
    rows = _study(out / "study.csv")
    assert rows["broken.bag"]["status"] == "done"
    assert not (out / "broken" / "vdga-error.txt").exists()
    assert rows["a.bag"]["status"] == "up_to_date"

    # A changed setting makes every output stale.
    cfg2 = CFG.replace(pipeline=PipelineConfig(rrd=False, figures=False, phase_bins=10))
    process_study(study_dir, out, config=cfg2)
    assert {r["status"] for r in _study(out / "study.csv").values()} == {"done"}


def test_changed_input_is_reprocessed(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    write_walk(d / "a.bag", SHORT)
    out = tmp_path / "out"
    process_study(d, out, config=CFG)
    (d / "a.bag").unlink()
    write_walk(d / "a.bag", Walk(duration_s=2.0))
    process_study(d, out, config=CFG)
    row = _study(out / "study.csv")["a.bag"]
    assert row["status"] == "done" and row["depth_frames"] == "30"


def test_worker_processes_give_the_same_outputs(study_dir, tmp_path):
    shutil.rmtree(study_dir / "s2")
    (study_dir / "broken.bag").unlink()
    write_walk(study_dir / "c.bag", Walk(duration_s=3.0, pitch_deg=45.0))
    one = process_study(study_dir, tmp_path / "one", config=CFG, jobs=1)
    two = process_study(study_dir, tmp_path / "two", config=CFG, jobs=2)
    assert [r["status"] for r in two.rows] == ["done", "done"]
    for name in ("a", "c"):
        a = (tmp_path / "one" / name / "ground.csv").read_text().splitlines()
        b = (tmp_path / "two" / name / "ground.csv").read_text().splitlines()
        # Same rows except the compute-time column.
        assert [r.rsplit(",", 1)[0] for r in a] == [r.rsplit(",", 1)[0] for r in b]
    assert [r["recording"] for r in one.rows] == [r["recording"] for r in two.rows]


def test_dask_local_cluster_runs_the_same_tasks(study_dir, tmp_path):
    distributed = pytest.importorskip(
        "distributed", reason="Dask distributed not installed (pip install 'vdga[cluster]')"
    )
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        res = process_study(
            study_dir, tmp_path / "out", config=CFG, scheduler=cluster.scheduler_address
        )
    rows = _study(tmp_path / "out" / "study.csv")
    assert rows["a.bag"]["status"] == "done" and rows["b.bag"]["status"] == "done"
    assert rows["broken.bag"]["status"] == "failed"
    assert len(res.rows) == 3
    s = json.loads((tmp_path / "out" / "a" / "summary.json").read_text())
    assert s["counts"]["frames_ok"] == 45


def test_unreachable_scheduler_is_one_clear_error(study_dir, tmp_path, monkeypatch):
    pytest.importorskip("distributed", reason="Dask distributed not installed")
    monkeypatch.setattr("vdga.pipeline._batch.DASK_CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        process_study(study_dir, tmp_path / "o", config=CFG, scheduler="tcp://127.0.0.1:1")


def test_bad_jobs_is_an_input_error(study_dir, tmp_path):
    with pytest.raises(InputError, match="--jobs"):
        process_study(study_dir, tmp_path / "o", jobs=0)


def test_every_recording_format_in_a_study(tmp_path):
    """ROS1 .bag, .mcap and a ROS2 bag folder side by side: all found, all processed alike."""
    d = tmp_path / "formats"
    d.mkdir()
    walk = Walk(duration_s=2.0)
    write_walk(d / "one.bag", walk)
    write_walk(d / "two.mcap", walk)
    write_walk(d / "three", walk)  # a ROS2 bag folder (sqlite3)
    assert [p.name for p in find_recordings(d)] == ["one.bag", "three", "two.mcap"]
    res = process_study(d, tmp_path / "out", config=CFG)
    assert [r["status"] for r in res.rows] == ["done"] * 3, [r["reason"] for r in res.rows]
    csvs = [
        (tmp_path / "out" / n / "ground.csv").read_text().splitlines()
        for n in ("one", "two", "three")
    ]
    strip = [[row.rsplit(",", 1)[0] for row in c] for c in csvs]  # all but the ms column
    assert strip[0] == strip[1] == strip[2]


def test_recordings_sharing_a_name_get_folders_of_their_own(tmp_path):
    """walk.bag beside walk.mcap and a ROS2 bag folder walk/: three output folders, each
    with its own recording's outputs (before: all three wrote into out/walk/)."""
    d = tmp_path / "same"
    d.mkdir()
    write_walk(d / "walk.bag", Walk(duration_s=2.0))
    write_walk(d / "walk.mcap", Walk(duration_s=3.0))
    write_walk(d / "walk", Walk(duration_s=4.0))
    write_walk(d / "other.bag", Walk(duration_s=2.0))
    out = tmp_path / "out"
    res = process_study(d, out, config=CFG)
    assert [r["status"] for r in res.rows] == ["done"] * 4, [r["reason"] for r in res.rows]
    want = {"walk.bag": 2.0, "walk.mcap": 3.0, "walk": 4.0, "other": 2.0}
    for name, duration in want.items():
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["recording"].endswith(name if name != "other" else "other.bag")
        assert summary["duration_s"] == pytest.approx(duration, abs=0.2), name


_CRASH_HOOK = """
import os
import signal

_how = os.environ.get("VDGA_TEST_WORKER_DEATH")
if _how:
    # Test hook (tests/pipeline/test_batch.py): the worker processing "crash.bag" dies
    # outright in the middle of its task, after the depth pass wrote its partial outputs.
    import vdga.pipeline._gait_stage as _g

    _begin = _g.GaitStage.begin

    def _die(self, ctx):
        if ctx.recording.name == "crash.bag":
            if _how == "exit":
                os._exit(3)
            os.kill(os.getpid(), signal.SIGKILL)
        return _begin(self, ctx)

    _g.GaitStage.begin = _die
"""


@pytest.mark.parametrize("how", ["exit", "sigkill"])
def test_a_worker_dying_outright_does_not_stop_the_others(tmp_path, monkeypatch, how):
    """os._exit / SIGKILL inside one recording's task (--jobs 2): the others are processed,
    study.csv says which one failed and why, and the rerun processes it."""
    import os

    d = tmp_path / "in"
    d.mkdir()
    for name in ("a", "b", "crash", "c"):
        write_walk(d / f"{name}.bag", SHORT)
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_CRASH_HOOK)
    # Spawned workers start a fresh interpreter: the hook reaches them through PYTHONPATH.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("VDGA_TEST_WORKER_DEATH", how)
    out = tmp_path / "out"
    res = process_study(d, out, config=CFG, jobs=2)
    rows = _study(out / "study.csv")
    assert set(rows) == {"a.bag", "b.bag", "crash.bag", "c.bag"}
    assert rows["crash.bag"]["status"] == "failed"
    # A task that finished just as the pool broke is rerun and finds its own marker.
    for name in ("a", "b", "c"):
        assert rows[f"{name}.bag"]["status"] in ("done", "up_to_date"), rows
    want = "exit code 3" if how == "exit" else "killed by SIGKILL"
    assert rows["crash.bag"]["reason"] == f"worker process died ({want}) while processing it"
    assert [r["recording"].rsplit("/", 1)[-1] for r in res.failed] == ["crash.bag"]
    for name in ("a", "b", "c"):
        assert read_marker(out / name) is not None
        assert int(rows[f"{name}.bag"]["depth_frames"]) == 45
    # The dead worker published nothing (at most a partial folder, never a marker).
    assert read_marker(out / "crash") is None
    if (out / "crash").exists():
        assert not [f for f in (out / "crash").iterdir() if not f.name.startswith(".")]
    # Rerun without the fault: only the failed recording is processed.
    monkeypatch.delenv("VDGA_TEST_WORKER_DEATH")
    process_study(d, out, config=CFG, jobs=2)
    rows = _study(out / "study.csv")
    assert rows["crash.bag"]["status"] == "done" and read_marker(out / "crash") is not None
    assert {rows[f"{n}.bag"]["status"] for n in ("a", "b", "c")} == {"up_to_date"}
    assert not [p.name for p in (out / "crash").iterdir() if p.name.startswith(".partial-")]


_MANY_TASKS = """
import sys
from pathlib import Path

from vdga.config import VdgaConfig
from vdga.pipeline._batch import RecordingTask, _run_pool

root = Path(sys.argv[1])
(root / "not-a-folder").write_text("")
n = int(sys.argv[2])
# Missing recordings fail at once; their error file cannot be written (its folder would be
# under a regular file), so the run writes nothing.
tasks = [
    RecordingTask(root / f"missing-{i}.bag", root / "not-a-folder" / str(i), None,
                  VdgaConfig(), None, True)
    for i in range(n)
]
got = {}
_run_pool(tasks, 2, lambda i, row: got.setdefault(i, row))
assert sorted(got) == list(range(n)), len(got)
assert all(
    r["status"] == "failed" and r["reason"] == f"{tasks[i].recording}: no such file or folder"
    for i, r in got.items()
)
print("rows", len(got))
"""


def test_thousands_of_tasks_in_worker_processes_all_finish(tmp_path):
    """5,000 fast tasks under --jobs 2: every one gets its row. The workers' notes of which
    task they start must not back up (a pipe read only at the end filled after ~3,500 notes
    and hung the study); run in a subprocess so that a hang fails instead of stalling."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-c", _MANY_TASKS, str(tmp_path), "5000"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["rows", "5000"]


def test_ctrl_c_while_a_task_runs_alone_stops_it_with_its_cleanup(tmp_path):
    """The parent's Ctrl-C while a suspect task runs alone (after a worker died): the child is
    stopped through its own cleanup (no partial folder left, nothing published), not killed."""
    import multiprocessing
    import os
    import signal
    import threading
    import time

    from vdga.pipeline._batch import RecordingTask, _run_alone

    bag, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=30.0, fps=20.0))
    out = tmp_path / "out"
    task = RecordingTask(bag, out, mount, VdgaConfig())

    def interrupt_when_started():
        deadline = time.monotonic() + 60
        while not any(out.glob(".partial-*")) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGINT)  # KeyboardInterrupt in the main thread

    threading.Thread(target=interrupt_when_started, daemon=True).start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        _run_alone(task, multiprocessing.get_context("spawn"))
    assert time.monotonic() - t0 < 60
    assert read_marker(out) is None
    assert not out.exists() or list(out.iterdir()) == []


@pytest.mark.parametrize("when", ["starting", "running"])
def test_ctrl_c_of_a_pool_stops_its_workers_within_a_second(tmp_path, when):
    """Ctrl-C of `vdga process DIR --jobs 2`: the workers stop (through their cleanup) at
    once, whether still starting (importing) or in a recording; they used to wait in the pool
    for the 20 s grace period. No partial or empty folder is left."""
    import os
    import signal
    import threading
    import time

    from vdga.pipeline._batch import RecordingTask, _run_pool

    bag, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=30.0, fps=20.0))
    out = tmp_path / "out"
    tasks = [RecordingTask(bag, out / n, mount, VdgaConfig()) for n in "ab"]
    sent: list[float] = []

    def interrupt():
        deadline = time.monotonic() + 90
        if when == "running":
            while not list(out.glob("*/.partial-*")) and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.3)
        else:
            time.sleep(0.5)
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        _run_pool(tasks, 2, lambda i, row: None)
    stop_s = time.monotonic() - sent[0]
    assert stop_s < 5.0, stop_s  # ~1 s alone; margin for a loaded machine
    assert not list(out.glob("**/.partial-*"))
    assert not out.exists() or list(out.iterdir()) == []

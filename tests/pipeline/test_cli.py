"""`vdga process` on the command line: one recording, a folder, options, one-line errors."""

from __future__ import annotations

import csv
import json

import pytest

from tests.pipeline._make import Walk, write_walk
from vdga.cli import main
from vdga.pipeline import read_marker


def _run(capsys, *argv):
    with pytest.raises(SystemExit) as exc:
        main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return exc.value.code, out, err


@pytest.fixture(scope="module")
def rec(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    return write_walk(d / "walk.bag", Walk(duration_s=4.0))


def test_process_one_recording_json(rec, tmp_path, capsys):
    bag, mount = rec
    code, out, err = _run(
        capsys, "process", bag, "--mount", mount, "--out", tmp_path / "o", "--no-rrd", "--json",
        "--fsr-threshold", "1.5",
    )  # fmt: skip
    assert code in (0, None), err
    s = json.loads(out)
    assert s["counts"]["frames_ok"] == 60
    assert s["gait"]["fsr_threshold_v"] == 1.5
    assert not (tmp_path / "o" / "recording.rrd").exists()
    assert read_marker(tmp_path / "o") is not None
    # Unchanged inputs and options: the second run is a no-op.
    code, out, err = _run(capsys, "process", bag, "--mount", mount, "--out", tmp_path / "o",
                          "--no-rrd", "--fsr-threshold", "1.5")  # fmt: skip
    assert "up to date" in err
    assert "ground     ok 60" in out  # the terminal page, from the stored summary


def test_process_page_and_mount_beside_the_recording(rec, tmp_path, capsys):
    bag, _ = rec
    code, out, _ = _run(capsys, "process", bag, "--out", tmp_path / "o", "--no-rrd")
    assert code in (0, None)
    assert "recording" in out and "heel strikes 3" in out and "frames/s" in out


def test_process_folder_writes_the_study_table(tmp_path, capsys):
    d = tmp_path / "study"
    d.mkdir()
    write_walk(d / "x.bag", Walk(duration_s=2.0))
    (d / "y.bag").write_bytes(b"garbage")
    code, out, err = _run(capsys, "process", d, "--out", tmp_path / "r", "--no-rrd", "--jobs", "1")
    assert "study table" in out
    assert code == 1  # one recording failed: reported, not fatal to the others
    assert "1 of 2 recordings failed" in err
    with open(tmp_path / "r" / "study.csv") as f:
        rows = {r["recording"].rsplit("/", 1)[-1]: r for r in csv.DictReader(f)}
    assert rows["x.bag"]["status"] == "done" and rows["y.bag"]["status"] == "failed"


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["process", "{tmp}/none.bag", "--out", "{tmp}/o"], "no such file"),
        (["process", "{bag}", "--out", "{tmp}/o", "--mount", "{tmp}/m.yaml"], "no such mount"),
        (["process", "{bag}", "--out", "{tmp}/o", "--topic", "dept=/x"], "unknown stream"),
        (["process", "{bag}", "--out", "{tmp}/o", "--fsr-threshold", "-1"], "FSR threshold"),
        (
            ["process", "{bag}", "--out", "{tmp}/o", "--config", "{tmp}/bad.yaml"],
            "unknown key 'nope'",
        ),
        (
            ["process", "{bag}", "--out", "{tmp}/o", "--gait-model", "{tmp}/bad.yaml"],
            "not a JSON phase model",
        ),
        (["process", "{nomount}", "--out", "{tmp}/o"], "no mount calibration"),
    ],
    ids=["missing", "mount", "topic", "threshold", "config", "model", "no-mount"],
)
def test_bad_input_is_one_line_and_exit_1(rec, tmp_path, capsys, args, match):
    bag, _ = rec
    (tmp_path / "bad.yaml").write_text("ground:\n  nope: 1\n")
    nomount = tmp_path / "nomount.bag"
    nomount.write_bytes(bag.read_bytes())
    argv = [a.format(tmp=tmp_path, bag=bag, nomount=nomount) for a in args]
    code, _, err = _run(capsys, *argv)
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vdga: error:") and match in lines[0], err


def test_bench_times_every_stage_of_a_recording(rec, capsys):
    bag, mount = rec
    code, out, err = _run(capsys, "bench", "--recording", bag, "--mount", mount, "--json")
    assert code in (0, None), err
    res = json.loads(out)
    stages = {r["stage"].split(" (")[0].split(",")[0]: r for r in res["stages"]}
    for name in ("read+decode depth", "orientation", "ground", "end to end"):
        assert stages[name]["frames_per_s"] > 0, name
    assert stages["ground"]["frames"] == 60
    assert res["real_time_fps"] == pytest.approx(15.0, rel=1e-3)
    assert set(res["end_to_end"]) == {"with .rrd", "without .rrd"}


def _interrupt(cmd, started, *, group: bool):
    """Run ``cmd``, send SIGINT once ``started()`` holds (and a little later), return it.

    ``group``: to the whole process group, as a terminal's Ctrl-C does (workers too).
    """
    import os
    import signal
    import subprocess
    import time

    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + 60
    while not started() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)  # inside the work (depth pass, gait, figures take seconds)
    assert proc.poll() is None, "finished before it could be interrupted"
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def _assert_interrupted(code, err):
    # One clear line, the shell's exit status for SIGINT, no traceback. A shell reports 130
    # both for exit(130) and for a death by SIGINT (-2 here): under `python -m`, CPython
    # ended the process by the signal when the interrupt had landed in a string exec (a lazy
    # import), after our cleanup and message (~1 in 30 late interrupts; vdga.cli clears that
    # now, and the status a user's shell sees was 130 either way).
    assert code in (130, -2), err
    assert err.strip().splitlines()[-1] == "vdga: interrupted", err
    assert err.count("vdga: interrupted") == 1 and "Traceback" not in err, err


def test_ctrl_c_leaves_nothing_a_rerun_takes_as_done(tmp_path, capsys):
    """A real SIGINT in the middle of `vdga process`: "vdga: interrupted", exit 130, no
    marker, no partial, no output file; the rerun processes the recording."""
    import sys

    bag, mount = write_walk(tmp_path / "long.bag", Walk(duration_s=20.0, fps=20.0))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vdga", "process", str(bag), "--mount", str(mount),
           "--out", str(out)]  # fmt: skip
    code, err = _interrupt(cmd, lambda: any(out.glob(".partial-*")), group=False)
    _assert_interrupted(code, err)
    assert read_marker(out) is None
    assert not out.exists() or list(out.iterdir()) == []  # nothing published, no partial folder
    code, _, _ = _run(capsys, "process", bag, "--mount", mount, "--out", out, "--no-rrd")
    assert code == 0 and read_marker(out) is not None
    assert (out / "ground.csv").exists()


def _study_with_two_workers(tmp_path):
    """Three 30 s walks (each takes seconds to process) and `vdga process DIR --jobs 2`."""
    import sys

    study = tmp_path / "study"
    study.mkdir()
    for i in range(3):
        write_walk(study / f"w{i}.bag", Walk(duration_s=30.0, fps=20.0))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vdga", "process", str(study), "--out", str(out), "--jobs",
           "2", "--no-rrd"]  # fmt: skip
    return study, out, cmd


@pytest.mark.parametrize("group", [True, False], ids=["ctrl_c_to_group", "sigint_to_parent"])
def test_ctrl_c_of_a_folder_with_workers_reruns_what_was_not_finished(tmp_path, capsys, group):
    """Ctrl-C during `vdga process DIR --jobs 2`, as a terminal sends it (SIGINT to the
    process group) or as `kill -INT` does (to the parent only: it stops the workers): one
    line, exit 130; on rerun every recording is done, and only those whose marker was
    published count as up to date."""
    study, out, cmd = _study_with_two_workers(tmp_path)
    code, err = _interrupt(cmd, lambda: any(out.glob("*/.partial-*")), group=group)
    _assert_interrupted(code, err)
    published = {p.name for p in out.iterdir() if read_marker(p) is not None}
    # Interrupted within a second of the first recording's start (each takes several):
    # the running ones were stopped, not waited for, and none was published.
    assert published == set()
    for p in out.iterdir():
        if p.name not in published:  # nothing but left-overs the rerun drops
            assert not [f for f in p.iterdir() if not f.name.startswith(".")], p
    code, _, _ = _run(capsys, "process", study, "--out", out, "--jobs", "1", "--no-rrd", "--json")
    assert code == 0
    with open(out / "study.csv", newline="") as f:
        rows = {r["recording"].rsplit("/", 1)[-1]: r["status"] for r in csv.DictReader(f)}
    for name in ("w0", "w1", "w2"):
        want = "up_to_date" if name in published else "done"
        assert rows[f"{name}.bag"] == want, rows
        assert read_marker(out / name) is not None


def _spawned_workers(parent_pid: int) -> list[int]:
    """Pids of the multiprocessing workers (spawn) whose parent is ``parent_pid``."""
    import os

    pids = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == parent_pid and b"spawn_main" in cmd and b"resource_tracker" not in cmd:
            pids.append(int(d))
    return pids


def test_a_worker_killed_by_someone_else_fails_only_its_task_not_the_study(tmp_path):
    """SIGTERM to one worker from outside (an OOM killer, an administrator) is not a Ctrl-C:
    the study goes on, the task is retried alone, every recording ends done, exit 0."""
    import os
    import signal
    import subprocess
    import time

    _, out, cmd = _study_with_two_workers(tmp_path)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any(out.glob("*/.partial-*")) and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = _spawned_workers(proc.pid)
    assert workers and proc.poll() is None
    os.kill(workers[0], signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "interrupted" not in err
    with open(out / "study.csv", newline="") as f:
        rows = {r["recording"].rsplit("/", 1)[-1]: r["status"] for r in csv.DictReader(f)}
    assert rows == {f"w{i}.bag": "done" for i in range(3)}, rows

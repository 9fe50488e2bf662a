"""Bad inputs a new user tries (issue 19), each through the command line in-process.

Each case builds its bad input, runs ``vdga ...`` and asserts the exit code, the one stderr
line (naming the file or topic and the way out), that no traceback appears and that no file
that existed before changed (a hash of every file in the data folder, before and after).
docs/bad_inputs.md lists the cases and what each gives.

Unwritable folders: the tests run as root, for whom permission bits do not stop a write. A
folder is made unwritable in-process by wrapping ``os.open`` so that creating a file in it
fails with ``EROFS`` (what a read-only mount gives), and once for real with ``/sys`` (sysfs
refuses new files even to root; skipped where it does not).
"""

from __future__ import annotations

import errno
import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from tests._cli import run_cli
from tests.io import _raw
from tests.pipeline._make import Walk, write_walk
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.io import RecordingWriter, open_recording, write_mount
from vdga.records import CameraInfo, DepthFrame, HeelPressureSample, ImuSample

TARGET = Path(__file__).resolve().parents[2] / "calibration/targets/checkerboard_5x6_30mm.yaml"


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _copy(src: Path, dst: Path, *, nan_imu=False, zero_depth=False, cam_info=True,
          depth_back_at=None) -> Path:  # fmt: skip
    """``src`` rewritten with one fault (log times kept, so the file order is the original)."""
    n_depth = 0
    with open_recording(src) as r, RecordingWriter(dst) as w:
        for rec in r.stream(check_camera=False):
            if isinstance(rec, CameraInfo):
                if cam_info:
                    w.write_camera_info(rec.stamp_ns, rec.camera)
            elif isinstance(rec, DepthFrame):
                n_depth += 1
                d = np.zeros_like(rec.depth_m) if zero_depth else rec.depth_m
                back = 500_000_000 if n_depth == depth_back_at else 0
                w.write_depth(rec.stamp_ns - back, d, encoding="32FC1", log_ns=rec.stamp_ns)
            elif isinstance(rec, ImuSample):
                g, a = rec.gyro_rad_s, rec.accel_m_s2
                if nan_imu:
                    g = a = np.full(3, np.nan)
                w.write_imu(rec.stamp_ns, rec.quat_xyzw, g, a)
            elif isinstance(rec, HeelPressureSample):
                w.write_heel_pressure(rec.stamp_ns, rec.voltage_v)
    return dst


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The data folder: a good recording, its faulty copies, and other bad files."""
    d = tmp_path_factory.mktemp("bad_inputs")
    rec, mount = write_walk(d / "w.bag", Walk(duration_s=3.0, fps=10.0))
    f = {"dir": d, "rec": rec, "mount": mount}
    f["nan_imu"] = _copy(rec, d / "nan_imu.bag", nan_imu=True)
    f["zero_depth"] = _copy(rec, d / "zero_depth.bag", zero_depth=True)
    f["depth_back"] = _copy(rec, d / "depth_back.bag", depth_back_at=8)
    f["nocam"] = _copy(rec, d / "nocam.bag", cam_info=False)
    text = mount.read_text()
    res = next(ln for ln in text.splitlines() if "resolution" in ln)
    (d / "huge.mount.yaml").write_text(text.replace(res, "  resolution: [100000, 100000]"))
    (d / "other.mount.yaml").write_text(text.replace(res, "  resolution: [64, 48]"))
    # A recording that turns bad after 6 good frames (unknown encoding), and its mount.
    frames = [
        dict(stamp_ns=_raw.T0 + i * 50_000_000, width=16, height=12,
             encoding="16UC1" if i < 6 else "weird",
             data=np.full((12, 16), 800, np.uint16).tobytes())
        for i in range(12)
    ]  # fmt: skip
    _raw.write_images(d / "badenc.bag", frames)
    cam = PinholeCamera(16, 12, 12.0, 12.0, 7.5, 5.5)
    write_mount(d / "badenc.mount.yaml", MountCalibration(np.eye(4), 0.0, cam, "/depth"))
    # vdga info: truncated image buffers; a device topic with no messages.
    frames = [dict(f, data=f["data"][:100], encoding="16UC1") for f in frames]
    _raw.write_images(d / "truncated.bag", frames)
    wr, ts, _ = _raw._writer(d / "empty_imu.bag")
    with wr:
        wr.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        c = wr.add_connection("/heel_pressure", "std_msgs/msg/Float32", typestore=ts)
        for i in range(5):
            msg = ts.types["std_msgs/msg/Float32"](data=1.0)
            wr.write(c, _raw.T0 + i * 10**7, ts.serialize_ros1(msg, "std_msgs/msg/Float32"))
    # Hostile model/config files.
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (d / "bad.yaml").write_text("ground:\n  max_iterations: [1\n")
    # impedance records
    np.save(d / "one.npy", np.arange(10.0))
    os.replace(d / "one.npy", d / "renamed.npz")
    np.savez(d / "strings.npz", angle_rad=np.array(["a", "b"]), torque_nm=np.array(["c", "d"]))
    (d / "zero_rows.csv").write_text("t,angle_rad,torque_nm\n")
    t = np.arange(2000) / 1000.0
    np.savez(d / "good.npz", t=t, angle_rad=np.sin(t), torque_nm=np.cos(t))
    raw = (d / "good.npz").read_bytes()
    (d / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    np.savez(d / "mismatched.npz", t=t, angle_rad=np.sin(t), torque_nm=np.cos(t)[:1500])
    (d / "old.rrd").write_bytes(b"an older good recording " * 1000)
    (d / "study").mkdir()
    os.link(rec, d / "study" / "w.bag")
    os.link(mount, d / "study" / "w.mount.yaml")
    return f


def _check(argv, capsys, data, code, words, *, changes_ok=False, warnings_ok=False):
    before = _snapshot(data["dir"])
    got, out, err = run_cli(argv, capsys)
    assert got == code, (argv, out, err)
    assert "Traceback" not in err + out
    if code == 1:
        lines = err.splitlines()
        if warnings_ok:  # "vdga: warning: ..." lines may come first
            lines = [ln for ln in lines if not ln.startswith("vdga: warning: ")]
        assert len(lines) == 1 and lines[0].startswith("vdga: error: "), err
    for w in words:
        assert w in (err if code else out + err), (w, err, out)
    after = _snapshot(data["dir"])
    if not changes_ok:
        assert after == before
    else:  # files that existed are unchanged (new ones may be written)
        assert {k: after.get(k) for k in before} == before
    return out, err


# -- view --save: nothing lost -------------------------------------------------------------------
def test_view_save_failing_run_keeps_the_old_file(data, capsys):
    d = data["dir"]
    argv = ["view", d / "badenc.bag", "--mount", d / "badenc.mount.yaml", "--save", d / "old.rrd"]
    _check(argv, capsys, data, 1, ["badenc.bag [/depth]", "encoding 'weird'"])
    assert not list(d.glob(".*partial*"))


def test_view_save_interrupted_keeps_the_old_file(data, capsys, monkeypatch):
    import vdga.pipeline as live

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(live, "run_stream", interrupted)
    argv = ["view", data["rec"], "--save", data["dir"] / "old.rrd"]
    _check(argv, capsys, data, 130, [])  # (the message needs a real SIGINT: tests/cli)
    assert not list(data["dir"].glob(".*partial*"))


def test_view_save_fresh_path_failing_leaves_no_file(data, capsys):
    d = data["dir"]
    argv = ["view", d / "badenc.bag", "--mount", d / "badenc.mount.yaml", "--save", d / "new.rrd"]
    _check(argv, capsys, data, 1, ["encoding 'weird'"])
    assert not (d / "new.rrd").exists()


# -- unwritable output folders -------------------------------------------------------------------
@pytest.fixture
def read_only(tmp_path, monkeypatch):
    """A folder in which creating a file fails with EROFS (see the module docstring)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    real_open = os.open

    def fake_open(path, flags, *a, **k):
        p = Path(os.fsdecode(path))
        if flags & os.O_CREAT and (p.parent == ro or ro in p.parents):
            raise OSError(errno.EROFS, "Read-only file system", str(p))
        return real_open(path, flags, *a, **k)

    monkeypatch.setattr(os, "open", fake_open)
    return ro


def _unwritable_cases(f, ro):
    d = f["dir"]
    return [
        ["process", f["rec"], "--out", ro / "out"],
        ["process", d / "study", "--out", ro / "out"],
        ["view", f["rec"], "--save", ro / "v.rrd"],
        ["calibrate", f["rec"], "--target", TARGET, "-o", ro / "m.yaml"],
        ["gait", "fit", f["rec"], "--features", "imu", "-o", ro / "p.json"],
        ["gait", "eval", f["rec"], "--model", d / "deep.json", "--figure", ro / "f.png"],
        ["simulate", "walk", "--duration", "2", "-o", ro / "x.bag"],
        ["simulate", "calibration", "--duration", "4", "-o", ro / "x.bag"],
        ["impedance", "simulate", ro / "s.npz"],
    ]


@pytest.mark.parametrize("k", range(9))
def test_unwritable_output_is_one_line_before_any_work(k, data, read_only, capsys):
    argv = _unwritable_cases(data, read_only)[k]
    _check(argv, capsys, data, 1, [str(read_only), "cannot write in folder", "Read-only"])
    assert list(read_only.iterdir()) == []


def test_really_unwritable_folder_sysfs(data, capsys):
    probe = Path("/sys/vdga-write-test")
    try:
        probe.write_bytes(b"")
    except OSError:
        pass
    else:  # pragma: no cover - a system where /sys takes files
        probe.unlink()
        pytest.skip("/sys is writable here")
    _check(["process", data["rec"], "--out", "/sys/out"], capsys, data, 1,
           ["/sys", "cannot write in folder"])  # fmt: skip


def test_process_out_is_the_recording(data, capsys):
    _check(["process", data["rec"], "--out", data["rec"]], capsys, data, 1,
           ["--out", "is the input", "choose another folder"])  # fmt: skip


# -- absurd inputs -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv_words",
    [
        (["gait", "fit", "nan_imu.bag", "--features", "imu", "-o", "p.json"],
         ["nan_imu.bag [/imu]", "0 of 30", "finite"]),
        (["gait", "eval", "w.bag", "--model", "deep.json"], ["deep.json", "nested too deeply"]),
        (["process", "w.bag", "--out", "o", "--gait-model", "deep.json"], ["nested too deeply"]),
        (["simulate", "walk", "--duration", "inf", "-o", "x.bag"], ["at most 3600 s", "inf"]),
        (["simulate", "walk", "--duration", "1e9", "-o", "x.bag"], ["at most 3600 s"]),
        (["simulate", "calibration", "--duration", "inf", "-o", "x.bag"], ["at most 3600 s"]),
        (["view", "nocam.bag", "--mount", "huge.mount.yaml", "--save", "h.rrd"],
         ["nocam.bag [/depth]", "100000x100000", "48x36", "resolution"]),
        (["impedance", "fit", "renamed.npz"], ["renamed.npz", "single .npy array"]),
        (["impedance", "fit", "strings.npz"], ["strings.npz", "'angle_rad' is not numeric"]),
        (["impedance", "fit", "zero_rows.csv"], ["zero_rows.csv", "no samples"]),
        (["impedance", "fit", "truncated.npz"], ["truncated.npz", "cannot read"]),
        (["impedance", "fit", "good.npz", "--rate-hz", "nan"], ["--rate-hz", "nan"]),
        (["impedance", "fit", "good.npz", "--duration-s", "-1"], ["--duration-s", "-1"]),
        (["impedance", "fit", "mismatched.npz", "--duration-s", "0.5"],
         ["mismatched.npz", "(2000,)", "(1500,)"]),
        (["process", "w.bag", "--out", "o", "--config", "bad.yaml"],
         ["bad.yaml", "not valid YAML", "line 3, column 1"]),
        (["map", "zero_depth.bag", "-o", "m.ply"],
         ["zero_depth.bag", "no ground points", "/depth", "m.ply not written"]),
    ],
    ids=lambda a: " ".join(a[0][:3]),
)  # fmt: skip
def test_absurd_input_is_one_line(argv_words, data, capsys, monkeypatch):
    argv, words = argv_words
    monkeypatch.chdir(data["dir"])
    _check(argv, capsys, data, 1, words)


# -- silent results and messages -----------------------------------------------------------------
def _outputs_line(out: str) -> str:
    return next(ln for ln in out.splitlines() if ln.startswith("outputs"))


def test_mount_resolution_mismatch_says_why_ground_was_skipped(data, capsys, tmp_path):
    out, _ = _check(
        ["process", data["nocam"], "--mount", data["dir"] / "other.mount.yaml",
         "--out", tmp_path / "o", "--no-rrd"],
        capsys, data, 0, ["skipped", "64x48 is not the depth images' 48x36", "[/depth]"],
    )  # fmt: skip
    line = _outputs_line(out)
    assert "recording.rrd" not in line and "gait.csv" in line  # only the files written


def test_stamp_going_back_is_said_on_the_console(data, capsys, tmp_path):
    out, _ = _check(["process", data["depth_back"], "--mount", data["mount"], "--out",
                     tmp_path / "o", "--no-rrd"],
                    capsys, data, 0, ["1 stamp(s) not after the previous one"])  # fmt: skip
    assert "recording.rrd" not in _outputs_line(out)


def test_map_skips_a_depth_stamp_going_back(data, capsys, tmp_path):
    _check(["map", data["depth_back"], "-o", tmp_path / "m.ply"], capsys, data, 0,
           ["skipped 1 depth frames of /depth"])  # fmt: skip
    assert (tmp_path / "m.ply").stat().st_size > 0


@pytest.mark.parametrize(
    ("name", "words"),
    [("truncated.bag", ["/depth", "truncated buffers"]),
     ("empty_imu.bag", ["/imu: no messages"])],
)  # fmt: skip
def test_info_reports_what_it_used_to_call_no_problems(name, words, data, capsys):
    out, _ = _check(["info", data["dir"] / name], capsys, data, 0, words)
    assert "no problems found" not in out


def test_view_without_depth_prints_no_nan(data, capsys, tmp_path):
    rec, _ = write_walk(tmp_path / "imu_only.bag", Walk(duration_s=2.0, depth=False))
    out, err = _check(["view", rec, "--save", tmp_path / "v.rrd"], capsys, data, 0,
                      ["no depth frames"])  # fmt: skip
    assert "nan" not in out + err


def test_all_bad_depth_walk_falls_back_to_the_imu_phase(tmp_path, data, capsys):
    """Every depth frame zero: the ground features are unusable, gait.csv's phase comes from
    the IMU-only model (it was empty) and the console says so."""
    import csv

    rec, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=14.0, fps=10.0))
    bad = _copy(rec, tmp_path / "zero.bag", zero_depth=True)
    _check(["process", bad, "--mount", mount, "--out", tmp_path / "o", "--no-rrd"],
           capsys, data, 0, ["could not be fitted", "gait.csv phase from the 'imu'"])  # fmt: skip
    with open(tmp_path / "o" / "gait.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] and r["phase_ref"]]
    assert len(rows) > 1000
    err = np.array([float(r["phase"]) - float(r["phase_ref"]) for r in rows])
    err = (err + 0.5) % 1.0 - 0.5  # wrapped, cycles
    assert np.median(np.abs(err)) < 0.05


def test_view_without_a_viewer_failing_keeps_the_old_fallback_file(data, capsys, tmp_path,
                                                                   monkeypatch):  # fmt: skip
    """No display and no --save: the stream goes to ./<stem>.rrd, through the same temporary
    name (an older one there was replaced by a partial one)."""
    monkeypatch.chdir(tmp_path)
    old = tmp_path / "badenc.rrd"
    old.write_bytes(b"an older recording " * 100)
    d = data["dir"]
    _check(["view", d / "badenc.bag", "--mount", d / "badenc.mount.yaml"], capsys, data, 1,
           ["encoding 'weird'"], warnings_ok=True)  # fmt: skip
    assert old.read_bytes() == b"an older recording " * 100
    assert sorted(p.name for p in tmp_path.iterdir()) == ["badenc.rrd"]


def test_view_without_a_viewer_in_an_unwritable_folder(data, capsys, read_only, monkeypatch):
    """No display, no --save and a working folder that cannot be written: one line naming the
    fallback file and the way out (--save), not the recorder's traceback."""
    monkeypatch.chdir(read_only)
    _check(["view", data["rec"]], capsys, data, 1,
           ["no viewer, so", data["rec"].stem + ".rrd", "cannot write in folder", "--save PATH"],
           warnings_ok=True)  # fmt: skip
    assert list(read_only.iterdir()) == []

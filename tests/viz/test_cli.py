"""`vdga view` and `vdga live` end to end on a tiny recording; sinks and their warnings."""

from __future__ import annotations

import json

import pytest
import rerun as rr

from vdga.cli import main
from vdga.viz import Paths, open_recording_stream, read_rrd_summary

from ._walk import write_walk


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "walk.bag"
    write_walk(path, duration_s=2.0, depth_hz=10.0)
    return path


def _run(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_view_saves_and_reports(walk, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "v.rrd"
    code, out, _ = _run(capsys, ["view", str(walk), "--save", str(rrd), "--json"])
    assert code in (0, None)
    rep = json.loads(out)
    assert rep["frames_processed"] == rep["frames_read"] == 20 and rep["frames_dropped"] == 0
    assert rep["viewer_spawned"] is False and "no display" in rep["warnings"][0]
    s = read_rrd_summary(rrd)
    # The 3-D views at the default 5 Hz of a 10 Hz camera; series complete.
    assert s.rows[Paths.DEPTH] == s.rows[Paths.CAMERA] == 10 and s.rows[Paths.GYRO] == 200
    assert s.rows[Paths.HEIGHT] == 20
    # A saved .rrd opens again: without a display, `vdga view FILE.rrd` summarises it.
    code, out, _ = _run(capsys, ["view", str(rrd), "--json"])
    assert json.loads(out)["rows"][Paths.CLOUD] == 10


def test_view_without_any_sink_falls_back_to_a_file(walk, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(capsys, ["view", str(walk), "--raw"])
    assert code in (0, None)
    assert "no viewer; writing" in err
    s = read_rrd_summary(tmp_path / "walk.rrd")
    assert s.rows[Paths.DEPTH] == 10 and Paths.CLOUD not in s.rows  # --raw: no ground fit


def test_live_realtime_counts(walk, tmp_path, capsys):
    rrd = tmp_path / "l.rrd"
    argv = ["live", "--source", f"bag:{walk}", "--realtime", "--speed", "4",
            "--max-rate", "0", "--save", str(rrd), "--json"]  # fmt: skip
    code, out, _ = _run(capsys, argv)
    assert code in (0, None)
    rep = json.loads(out)
    assert rep["realtime"] and not rep["lossless"]
    assert rep["frames_processed"] + rep["frames_dropped"] == rep["frames_read"] == 20
    assert read_rrd_summary(rrd).rows[Paths.DEPTH] == rep["frames_processed"]


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["view", "missing.bag", "--save", "x.rrd"], "missing.bag"),
        (["live", "--source", "kinect"], "unknown source"),
        (["live", "--source", "bag:"], "needs a path"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(capsys, argv)
    assert code == 1
    assert err.startswith("vdga: error:") and match in err and err.count("\n") == 1


def test_save_needs_rrd_suffix(walk, tmp_path, capsys):
    code, _, err = _run(capsys, ["view", str(walk), "--save", str(tmp_path / "x.txt")])
    assert code == 1 and "needs a .rrd file name" in err


def test_missing_viewer_binary_is_a_warning_and_the_file_is_still_written(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":99")
    rrd = tmp_path / "w.rrd"
    rec, setup = open_recording_stream(save=rrd, spawn=True, executable_name="no-such-rerun-viewer")
    assert not setup.spawned and "not found" in setup.warnings[0]
    rec.log("x", rr.Scalars(1.0))
    rec.disconnect()
    assert read_rrd_summary(rrd).rows["x"] == 1


def test_no_display_skips_the_viewer(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    _, setup = open_recording_stream(spawn=True)
    assert not setup.spawned and not setup.has_sink and "no display" in setup.warnings[0]


def test_serve_hosts_the_web_viewer_and_still_saves(tmp_path):
    import socket
    import urllib.request

    def free_port():
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    web, grpc = free_port(), free_port()
    rrd = tmp_path / "served.rrd"
    rec, setup = open_recording_stream(save=rrd, serve=True, web_port=web, grpc_port=grpc)
    assert setup.served_url.startswith(f"http://127.0.0.1:{web}/?url=rerun+http://127.0.0.1:{grpc}")
    with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as resp:
        assert resp.status == 200 and b"rerun" in resp.read().lower()
    rec.log("x", rr.Scalars(2.0))
    rec.disconnect()
    assert read_rrd_summary(rrd).rows["x"] == 1

"""`vdga info`: report on good recordings, one line + exit 1 on unreadable ones."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from vdga.cli import main
from vdga.geometry import PinholeCamera
from vdga.io import RecordingWriter

T0 = 1_700_000_000_000_000_000
W, H = 16, 12


def _run(argv, capsys):
    with pytest.raises(SystemExit) as ei:
        main(argv)
    out = capsys.readouterr()
    return ei.value.code or 0, out.out, out.err


@pytest.fixture
def walk(tmp_path):
    """45 fps depth with one dropped second, 100 Hz IMU with one NaN sample and a duplicate."""
    p = tmp_path / "walk.bag"
    cam = PinholeCamera(W, H, 20.0, 20.0, 7.5, 5.5)
    with RecordingWriter(p) as w:
        w.write_camera_info(T0, cam)
        events = []
        for i in range(90):
            if not 30 <= i < 75:
                events.append((T0 + round(i * 1e9 / 45), "d", i))
        for j in range(200):
            events.append((T0 + j * 10_000_000, "i", j))
        events.append((T0 + 50 * 10_000_000, "i", -1))  # duplicate IMU stamp
        for t, k, j in sorted(events):
            if k == "d":
                w.write_depth(t, np.ones((H, W), np.float32))
            else:
                gyro = [np.nan, 0, 0] if j == 7 else [0, 0, 1]
                w.write_imu(t, [0, 0, 0, 1], gyro, [0, 0, 9.81])
                w.write_heel_pressure(t, 1.2)
    return p


def test_info_text_report(walk, capsys):
    code, out, err = _run(["info", str(walk)], capsys)
    assert code == 0, err
    assert "(ros1)" in out and "camera 16x12" in out
    depth_row = next(
        line.split() for line in out.splitlines() if line.strip().startswith("/depth ")
    )
    assert depth_row[3:6] == ["45", "45.00", "22.25"]  # count, median rate, mean rate over the gap
    assert "warning: /imu: 1 IMU samples with NaN/inf values" in out
    assert "warning: /imu: 1 duplicated stamps (kept, not dropped)" in out
    assert (
        "warning: /depth: 1 gaps longer than 3x the median period 22.2 ms; largest 1.022 s" in out
    )
    assert "warning: no intensity topic /intensity" in out


def test_info_json_counts_rates_gaps(walk, capsys):
    code, out, _ = _run(["info", str(walk), "--json"], capsys)
    assert code == 0
    rep = json.loads(out)
    d, i = rep["topics"]["/depth"], rep["topics"]["/imu"]
    assert d["count"] == 45 and i["count"] == 201
    assert d["median_period_s"] == pytest.approx(1 / 45, abs=1e-9)
    assert d["gap_ratio"] == pytest.approx(46.0, abs=1e-6)
    assert i["duplicated"] == 1 and i["nonfinite"] == 1 and i["non_monotonic"] == 0
    assert i["rate_hz"] == pytest.approx(200 / 1.99)
    assert d["nominal_rate_hz"] == pytest.approx(45.0, rel=1e-6)
    assert rep["topics"]["/heel_pressure"]["stamps"] == "log_time"
    assert d["stamps"] == "header" and d["encodings"] == {"16UC1": 45}
    assert rep["camera"]["width"] == W
    assert rep["streams"]["intensity"] == {"topic": "/intensity", "present": False}


def test_info_topic_remap(walk, capsys):
    code, out, _ = _run(["info", str(walk), "--json", "--topic", "imu=/other"], capsys)
    rep = json.loads(out)
    assert code == 0
    assert rep["topics"]["/imu"]["stream"] is None  # no longer the IMU stream: not decoded
    assert "nonfinite" not in rep["topics"]["/imu"]
    assert any("no imu topic /other" in w for w in rep["warnings"])


def _truncated(tmp_path):
    p = tmp_path / "cut.bag"
    with RecordingWriter(p) as w:
        for i in range(30):
            w.write_depth(T0 + i * 22_000_000, np.ones((H, W), np.float32))
    p.write_bytes(p.read_bytes()[:-3000])
    return p


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda tmp: tmp / "missing.bag", "no such file or folder"),
        (lambda tmp: (tmp / "a.txt").write_text("hello") and tmp / "a.txt", "file is a text file"),
        (
            lambda tmp: (tmp / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n0000") and tmp / "a.png",
            "PNG image",
        ),
        (_truncated, "truncated or its index is missing"),
        (
            lambda tmp: RecordingWriter(tmp / "e.mcap").__enter__().close() or tmp / "e.mcap",
            "recording is empty",
        ),
    ],
)
def test_info_unreadable_is_one_line_exit_1(tmp_path, capsys, make, match):
    p = make(tmp_path)
    code, out, err = _run(["info", str(p)], capsys)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("vdga: error: ") and match in err
    assert str(p) in err


def test_info_bad_topic_option(walk, capsys):
    code, _, err = _run(["info", str(walk), "--topic", "rgb=/x"], capsys)
    assert code == 1 and "unknown stream 'rgb'" in err and err.count("\n") == 1


def test_cli_subprocess_truncated_no_traceback_and_no_heavy_imports(tmp_path):
    p = _truncated(tmp_path)
    r = subprocess.run(
        [sys.executable, "-m", "vdga", "info", str(p)], capture_output=True, text=True, check=False
    )
    assert r.returncode == 1
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1
    # `vdga info` must start fast: no Open3D / scikit-learn / Rerun / OpenCV / matplotlib.
    code = (
        "import sys; from vdga.cli import main\n"
        "try:\n    main(['info', sys.argv[1], '--json'])\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('open3d', 'sklearn', 'rerun', 'cv2', 'matplotlib') if m in sys.modules]\n"
        "print('HEAVY', heavy, file=sys.stderr)"
    )
    good = tmp_path / "good.bag"
    with RecordingWriter(good) as w:
        w.write_imu(T0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    r = subprocess.run(
        [sys.executable, "-c", code, str(good)], capture_output=True, text=True, check=False
    )
    assert "HEAVY []" in r.stderr, r.stderr

"""`vdga simulate calibration` + `vdga calibrate` end to end, and their one-line failures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests._cli import run_cli
from vdga.cli import main
from vdga.io import RecordingWriter, read_mount
from vdga.sim._calibration import CalibrationSequence, CalibrationSimConfig, simulate_calibration

TARGET = (
    Path(__file__).resolve().parents[2] / "calibration" / "targets" / "checkerboard_5x6_30mm.yaml"
)


def _run(argv, capsys):
    return run_cli(argv, capsys)


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    bag = d / "calib.bag"
    main_args = ["simulate", "calibration", "-o", bag, "--duration", "10", "--seed", "3", "--json"]
    try:
        main([str(a) for a in main_args])
    except SystemExit as exc:
        assert not exc.code
    return bag


def test_simulate_then_calibrate(sim_bag, tmp_path, capsys):
    truth = read_mount(sim_bag.with_name("calib.mount.yaml"))
    out, rep = tmp_path / "mount.yaml", tmp_path / "report"
    code, stdout, err = _run(
        ["calibrate", sim_bag, "--target", TARGET, "-o", out, "--report", rep, "--json"], capsys
    )
    assert code == 0, err
    s = json.loads(stdout)
    m = read_mount(out)  # the Kalibr file loads back
    err_deg = np.degrees((m.R_cam_imu.inv() * truth.R_cam_imu).magnitude())
    assert err_deg < 0.15
    assert abs(m.timeshift_cam_imu_s - truth.timeshift_cam_imu_s) < 1e-3
    assert m.camera == truth.camera  # intrinsics from /cam_info
    assert s["camera"]["source"] == "given"
    assert s["detections"]["accepted"] > 250
    assert (rep / "calibration.json").is_file()
    assert (rep / "figure22_imu_prediction.png").stat().st_size > 10_000
    assert json.loads((rep / "calibration.json").read_text())[
        "timeshift_cam_imu_s"
    ] == pytest.approx(m.timeshift_cam_imu_s)


def test_calibrate_with_estimated_intrinsics(sim_bag, tmp_path, capsys):
    out = tmp_path / "mount.yaml"
    code, stdout, err = _run(
        ["calibrate", sim_bag, "--target", TARGET, "-o", out, "--calibrate-intrinsics"], capsys
    )
    assert code == 0, err
    assert "intrinsics: calibrateCamera" in stdout
    truth = read_mount(sim_bag.with_name("calib.mount.yaml"))
    m = read_mount(out)
    assert abs(m.camera.fx / truth.camera.fx - 1) < 0.02
    assert np.degrees((m.R_cam_imu.inv() * truth.R_cam_imu).magnitude()) < 0.3


def _bag(tmp_path, name, **kw):
    cfg = CalibrationSimConfig(duration_s=3.5, seed=2, **kw)
    return simulate_calibration(tmp_path / name, cfg).path


def _few_detections_bag(tmp_path):
    seq = CalibrationSequence(CalibrationSimConfig(duration_s=4.0, seed=2))
    path = tmp_path / "few.bag"
    with RecordingWriter(path) as w:
        events = sorted([(int(s), 0, k) for k, s in enumerate(seq.frame_stamp_ns[:10])]
                        + [(int(s), 1, k) for k, s in enumerate(seq.imu_stamp_ns)])  # fmt: skip
        for stamp, kind, k in events:
            if kind == 0:
                w.write_camera_info(stamp, seq.camera)
                w.write_intensity(stamp, seq.render(k))
            else:
                w.write_imu(stamp, seq.quat[k], seq.gyro[k], seq.accel[k])
    return path


@pytest.mark.parametrize(
    ("case", "match"),
    [
        ("no_board", "no 5x6-corner checkerboard found in any of"),
        ("no_imu", "no IMU topic /imu"),
        ("few", "found in only 10 of 10 frames"),
        ("missing", "no such file"),
    ],
)
def test_failures_are_one_line(case, match, tmp_path, capsys):
    if case == "no_board":
        rec = _bag(tmp_path, "empty.bag", board_in_view=False)
    elif case == "no_imu":
        rec = _bag(tmp_path, "noimu.bag", with_imu=False)
    elif case == "few":
        rec = _few_detections_bag(tmp_path)
    else:
        rec = tmp_path / "nothing.bag"
    code, _, err = _run(["calibrate", rec, "--target", TARGET, "-o", tmp_path / "m.yaml"], capsys)
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vdga: error:"), err
    assert match in lines[0], lines[0]
    assert not (tmp_path / "m.yaml").exists()


def test_help_has_examples(capsys):
    for cmd in (["calibrate", "--help"], ["simulate", "calibration", "--help"]):
        code, out, _ = _run(cmd, capsys)
        assert code == 0 and "Example: vdga" in out


def test_bench_tool_runs_on_a_short_recording(capsys):
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "tools" / "bench_calib.py"
    spec = importlib.util.spec_from_file_location("bench_calib", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--duration", "6", "--seeds", "4", "--scenarios", "normal", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["result"]["rotation_deg"] < 0.5
    assert rows[0]["runtime_s"]["total"] > 0 and rows[0]["frames"] == 181


def test_calibrate_with_a_kalibr_camchain_of_intrinsics_only(sim_bag, tmp_path, capsys):
    """Kalibr's camchain.yaml (intrinsics, no T_cam_imu: its --cams input) as --mount."""
    import yaml

    from vdga.io import read_camchain

    truth = read_mount(sim_bag.with_name("calib.mount.yaml"))
    c = truth.camera
    chain = tmp_path / "camchain.yaml"
    chain.write_text(yaml.safe_dump({"cam0": {
        "camera_model": "pinhole", "intrinsics": [c.fx, c.fy, c.cx, c.cy],
        "distortion_model": "radtan", "distortion_coeffs": [float(v) for v in c.dist[:4]],
        "resolution": [c.width, c.height], "rostopic": "/depth", "cam_overlaps": [],
    }}))  # fmt: skip
    cam, mount, topic = read_camchain(chain)
    assert cam == c and mount is None and topic == "/depth"
    out = tmp_path / "mount.yaml"
    code, _, err = _run(
        ["calibrate", sim_bag, "--target", TARGET, "-o", out, "--mount", chain, "--json"], capsys
    )
    assert code == 0, err
    m = read_mount(out)
    assert m.camera == c
    assert np.degrees((m.R_cam_imu.inv() * truth.R_cam_imu).magnitude()) < 0.15
    assert abs(m.timeshift_cam_imu_s - truth.timeshift_cam_imu_s) < 1e-3
    # A camchain with neither intrinsics nor T_cam_imu: one line naming the key.
    chain.write_text("cam0:\n  rostopic: /depth\n")
    code, _, err = _run(["calibrate", sim_bag, "--target", TARGET, "-o", out, "--mount", chain],
                        capsys)  # fmt: skip
    assert code == 1 and err.count("\n") == 1 and "cam0.intrinsics missing" in err, err

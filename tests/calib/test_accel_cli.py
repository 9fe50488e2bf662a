"""`vdga simulate static` + `vdga calibrate-accel` end to end, and their one-line failures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests._cli import run_cli
from vdga.cli import main
from vdga.io import RecordingWriter, read_accel_bias
from vdga.sim import WalkConfig, WalkSimulator

BIAS = (0.04, -0.03, 0.02)


def _run(argv, capsys):
    return run_cli(argv, capsys)


@pytest.fixture(scope="module")
def static_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("accel") / "static.bag"
    bias = ",".join(str(v) for v in BIAS)
    try:
        main(["simulate", "static", str(bag), "--seed", "2", "--accel-bias", bias, "--json"])
    except SystemExit as exc:
        assert not exc.code
    return bag


def test_round_trip_writes_a_bias_file(static_bag, tmp_path, capsys):
    out = tmp_path / "accel_bias.yaml"
    code, stdout, err = _run(["calibrate-accel", static_bag, "-o", out, "--json"], capsys)
    assert code == 0, err
    s = json.loads(stdout)
    bias, sigma = read_accel_bias(out)
    np.testing.assert_allclose(bias, s["accel_bias_m_s2"])
    np.testing.assert_allclose(sigma, s["accel_bias_sigma_m_s2"])
    assert np.all(np.abs(bias - BIAS) < 0.005) and np.all(np.abs(bias - BIAS) < 3 * sigma)
    assert s["poses"] == 12 and s["warnings"] == [] and s["scale"] is None
    assert "12 static poses" in out.read_text()
    # The human-readable form says the same.
    code, stdout, err = _run(["calibrate-accel", static_bag, "-o", out], capsys)
    assert code == 0, err
    assert "accelerometer bias" in stdout and "12 poses" in stdout and f"wrote {out}" in stdout


def test_estimate_scale_option(static_bag, tmp_path, capsys):
    out = tmp_path / "b.yaml"
    code, stdout, err = _run(
        ["calibrate-accel", static_bag, "-o", out, "--estimate-scale", "--json"], capsys
    )
    assert code == 0, err
    s = json.loads(stdout)
    np.testing.assert_allclose(s["scale"], 1.0, atol=2e-3)  # the simulated gain is ideal
    assert "scale also fitted" in out.read_text()


def test_no_imu_topic_is_one_line(static_bag, tmp_path, capsys):
    code, _, err = _run(
        ["calibrate-accel", static_bag, "-o", tmp_path / "b.yaml", "--imu-topic", "/imu2"], capsys
    )
    assert code == 1 and err.count("\n") == 1
    assert "no IMU topic /imu2" in err and "IMU topics present: /imu" in err
    assert not (tmp_path / "b.yaml").exists()


def test_walking_recording_has_no_poses(tmp_path, capsys):
    bag = tmp_path / "walk.bag"
    sim = WalkSimulator(WalkConfig(duration_s=8.0, seed=4))
    with RecordingWriter(bag) as w:
        for win in sim.windows(render=False):
            for k in range(len(win.imu_stamp_ns)):
                w.write_imu(int(win.imu_stamp_ns[k]), win.quat_xyzw[k], win.gyro_rad_s[k],
                            win.accel_m_s2[k])  # fmt: skip
    code, _, err = _run(["calibrate-accel", bag, "-o", tmp_path / "b.yaml"], capsys)
    assert code == 1 and err.count("\n") == 1
    assert "found 0 still pose" in err and "rest the unit in several orientations" in err


def test_help_has_examples(capsys):
    for cmd in (["calibrate-accel", "--help"], ["simulate", "static", "--help"]):
        code, stdout, _ = _run(cmd, capsys)
        assert code == 0 and "Example: vdga" in stdout


@pytest.mark.parametrize(("bias_x", "ok"), [(1.5, True), (5.0, False)])
def test_a_bias_the_reader_refuses_is_not_written(bias_x, ok, tmp_path, capsys):
    """5 m/s^2 is a unit or recording mistake: one line naming the recording and the bias
    found, no file (read_accel_bias would refuse it); 1.5 m/s^2 is written and reads back."""
    bag = tmp_path / "static.bag"
    code, _, err = _run(
        ["simulate", "static", bag, "--seed", "2", "--accel-bias", f"{bias_x},0,0"], capsys
    )
    assert code == 0, err
    out = tmp_path / "b.yaml"
    code, _, err = _run(["calibrate-accel", bag, "-o", out], capsys)
    if ok:
        assert code == 0, err
        bias, _ = read_accel_bias(out)
        assert abs(bias[0] - bias_x) < 0.01
        return
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert str(bag) in err and "accelerometer bias found [+5.00" in err
    assert "not mg or g" in err and "resting in several poses" in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["static.bag"]

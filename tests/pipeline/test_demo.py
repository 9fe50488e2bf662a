"""`vdga demo`: simulate, calibrate the accelerometer, process -- the main job end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdga.cli import main


def test_demo_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    with pytest.raises(SystemExit) as ex:
        main(["demo", "--out", str(out), "--duration", "6", "--no-rrd", "--json"])
    assert ex.value.code in (0, None)
    captured = capsys.readouterr()
    s = json.loads(captured.out)
    for name in ("hallway_walk.bag", "static_poses.bag", "accel_bias.yaml"):
        assert (out / name).exists(), name
    assert (out / "results" / "ground.csv").exists() and (out / "results" / "gait.csv").exists()
    assert "vdga calibrate-accel" in captured.err
    # The calibration found the walk's device bias, and the processing used it.
    from vdga.io import read_accel_bias
    from vdga.sim import WalkConfig, WalkSimulator

    true_b = WalkSimulator(
        WalkConfig(terrain="hallway", duration_s=6.0, seed=1)
    ).imu_model.accel_bias
    bias, sigma = read_accel_bias(out / "accel_bias.yaml")
    assert np.max(np.abs(bias - true_b)) < 0.01 and sigma is not None
    assert s["tilt_correction"]["accel_bias_source"] == "given"
    np.testing.assert_allclose(s["tilt_correction"]["accel_bias_m_s2"], bias)
    assert s["ground"]["ok_share"] > 0.8


def _demo(out, seed, capsys):
    from tests._cli import run_cli

    code, stdout, err = run_cli(
        ["demo", "--out", out, "--duration", "6", "--seed", seed, "--no-rrd", "--json"], capsys
    )
    assert code == 0, err
    return json.loads(stdout), err


def _true_bias(seed):
    from vdga.sim import WalkConfig, WalkSimulator

    cfg = WalkConfig(terrain="hallway", duration_s=6.0, seed=seed)
    return WalkSimulator(cfg).imu_model.accel_bias


def test_demo_recalibrates_for_another_walk(tmp_path, capsys):
    """The cached walk and bias belong to one --seed/--duration: another seed re-simulates
    both (the bias file then holds the new device's bias), the same seed reuses them."""
    from vdga.io import read_accel_bias

    out = tmp_path / "demo"
    _demo(out, 1, capsys)
    b1, _ = read_accel_bias(out / "accel_bias.yaml")
    assert np.max(np.abs(b1 - _true_bias(1))) < 0.01
    s2, err = _demo(out, 2, capsys)
    assert "simulating 6 s of hallway walking" in err and "accelerometer calibration" in err
    b2, _ = read_accel_bias(out / "accel_bias.yaml")
    assert np.max(np.abs(b2 - _true_bias(2))) < 0.01
    assert np.max(np.abs(_true_bias(2) - _true_bias(1))) > 0.03  # the devices differ
    np.testing.assert_allclose(s2["tilt_correction"]["accel_bias_m_s2"], b2)
    assert json.loads((out / "demo.json").read_text())["walk"]["seed"] == 2
    # The same parameters again: nothing re-simulated, the results are up to date.
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()}
    s3, err = _demo(out, 2, capsys)
    assert "simulating" not in err and "up to date" in err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.is_file()} == mtimes
    assert s3 == s2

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
    for name in ("hallway_walk.bag", "static_poses.bag", "imu_bias.yaml"):
        assert (out / name).exists(), name
    assert (out / "results" / "ground.csv").exists() and (out / "results" / "gait.csv").exists()
    assert "vdga calibrate-accel" in captured.err
    # The calibration found the walk's device bias, and the processing used it.
    from vdga.io import read_accel_bias
    from vdga.sim import WalkConfig, WalkSimulator

    true_b = WalkSimulator(
        WalkConfig(terrain="hallway", duration_s=6.0, seed=1)
    ).imu_model.accel_bias
    bias, sigma = read_accel_bias(out / "imu_bias.yaml")
    assert np.max(np.abs(bias - true_b)) < 0.01 and sigma is not None
    assert s["tilt_correction"]["accel_bias_source"] == "given"
    np.testing.assert_allclose(s["tilt_correction"]["accel_bias_m_s2"], bias)
    assert s["ground"]["ok_share"] > 0.8

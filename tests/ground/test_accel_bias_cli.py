"""`vdga ground --accel-bias`: the known accelerometer bias reaches the world frame."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from vdga.io import write_accel_bias


def _world_err_deg(path) -> float:
    """Median angle of the ok frames' world normals from vertical (the walk is level)."""
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok" and r["nx"] != ""]
    n = np.array([[float(r[k]) for k in ("nx", "ny", "nz")] for r in rows])
    return float(np.median(np.degrees(np.arccos(np.clip(n[:, 2], -1.0, 1.0)))))


def test_ground_with_the_devices_bias(sim_walk_level, tmp_path):
    from vdga.cli import main
    from vdga.sim import WalkSimulator

    path, res = sim_walk_level
    bias = tmp_path / "bias.yaml"
    write_accel_bias(bias, WalkSimulator(res.config).imu_model.accel_bias)
    errs = []
    for name, extra in (("est.csv", []), ("given.csv", ["--accel-bias", str(bias)])):
        with pytest.raises(SystemExit) as ex:
            main(["ground", str(path), "-o", str(tmp_path / name), *extra])
        assert ex.value.code in (0, None)
        errs.append(_world_err_deg(tmp_path / name))
    assert errs[1] < errs[0], errs


def test_ground_bias_file_missing_key(sim_walk_level, tmp_path, capsys):
    from vdga.cli import main

    path, _ = sim_walk_level
    bad = tmp_path / "bad.yaml"
    bad.write_text("bias: [0, 0, 0]\n")
    with pytest.raises(SystemExit) as ex:
        main(["ground", str(path), "-o", str(tmp_path / "g.csv"), "--accel-bias", str(bad)])
    assert ex.value.code == 1
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "accelerometer_bias_m_s2" in err
    assert not (tmp_path / "g.csv").exists()

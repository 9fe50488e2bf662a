"""`vdga ground --accel-bias`: the known accelerometer bias reaches the world frame."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from tests._cli import run_cli
from vdga.io import write_accel_bias


def _world_err_deg(path) -> float:
    """Median angle of the ok frames' world normals from vertical (the walk is level)."""
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok" and r["nx"] != ""]
    n = np.array([[float(r[k]) for k in ("nx", "ny", "nz")] for r in rows])
    return float(np.median(np.degrees(np.arccos(np.clip(n[:, 2], -1.0, 1.0)))))


def test_ground_with_the_devices_bias(sim_walk_level, tmp_path, capsys):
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
        assert "not used" not in capsys.readouterr().err  # mount and IMU: the bias is used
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


def test_bias_without_tilt_correction_is_refused(sim_walk_level, tmp_path, capsys):
    path, _ = sim_walk_level
    bias = tmp_path / "bias.yaml"
    write_accel_bias(bias, [0.04, -0.03, 0.02])
    before = bias.read_bytes()
    argv = ["ground", path, "-o", tmp_path / "g.csv", "--no-tilt-correction", "--accel-bias", bias]
    code, _, err = run_cli(argv, capsys)
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert f"--accel-bias {bias} needs the tilt correction" in err
    assert not (tmp_path / "g.csv").exists() and bias.read_bytes() == before


def _world_columns_empty(path) -> bool:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return len(rows) > 0 and all(r["nx"] == "" for r in rows)


@pytest.mark.parametrize("case", ["no_mount", "no_imu"])
def test_unused_bias_is_a_note(case, sim_walk_level, tmp_path, capsys):
    """Without a mount (no sidecar beside a link to the walk) or without IMU messages (the
    IMU topic remapped to an absent one) the bias cannot be used: one note, exit 0."""
    path, _ = sim_walk_level
    bias = tmp_path / "bias.yaml"
    write_accel_bias(bias, [0.04, -0.03, 0.02])
    if case == "no_mount":
        rec = tmp_path / "alone.bag"
        rec.symlink_to(path)
        extra, why = [], "no mount calibration"
    else:
        rec, extra, why = path, ["--topic", "imu=/absent_imu"], "no IMU messages on /absent_imu"
    out = tmp_path / "g.csv"
    code, stdout, err = run_cli(["ground", rec, "-o", out, "--accel-bias", bias, *extra], capsys)
    assert code == 0, err
    assert err.startswith(f"vdga: note: --accel-bias {bias} not used: {why}"), err
    assert err.count("\n") == 1 and "no world frame" in stdout
    assert _world_columns_empty(out)

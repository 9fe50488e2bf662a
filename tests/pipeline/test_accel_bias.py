"""`vdga process --accel-bias`: a known accelerometer bias reaches the tilt correction.

The world-frame floor tilt on a straight walk is limited by the accelerometer bias (it cannot
be told from a tilt); given the device's bias, the world normal is as good as the camera's."""

from __future__ import annotations

import json

import numpy as np

from tests._cli import run_cli
from vdga.config import VdgaConfig
from vdga.io import write_accel_bias
from vdga.pipeline import PipelineConfig, process_recording


def _true_bias(sim) -> np.ndarray:
    from vdga.sim import WalkSimulator

    return WalkSimulator(sim.config).imu_model.accel_bias  # deterministic given the seed


def _cfg(bias=None) -> VdgaConfig:
    return VdgaConfig().replace(
        pipeline=PipelineConfig(rrd=False, figures=False, accel_bias_m_s2=bias)
    )


def test_known_bias_is_used_and_lowers_the_world_error(sim_walk_level, tmp_path):
    path, sim = sim_walk_level
    b = _true_bias(sim)
    est = process_recording(path, tmp_path / "est", mount=sim.mount, config=_cfg()).summary
    given = process_recording(
        path, tmp_path / "given", mount=sim.mount, config=_cfg(tuple(b))
    ).summary
    assert est["tilt_correction"]["accel_bias_source"] == "estimated"
    assert given["tilt_correction"]["accel_bias_source"] == "given"
    np.testing.assert_allclose(given["tilt_correction"]["accel_bias_m_s2"], b)
    e_est = est["ground"]["vs_truth"]["normal_error_deg"]["median"]
    e_given = given["ground"]["vs_truth"]["normal_error_deg"]["median"]
    # A 5 s walk is too short for the tilt fit to reach its floor (tests/geometry holds the
    # accuracy tests); the given bias must still not do worse than the estimated one.
    assert e_given < e_est, (e_est, e_given)


def _run(capsys, *argv):
    return run_cli(argv, capsys)


def test_cli_accel_bias_file(sim_walk_level, tmp_path, capsys):
    path, sim = sim_walk_level
    f = tmp_path / "bias.yaml"
    write_accel_bias(f, _true_bias(sim), source="test")
    code, out, err = _run(
        capsys, "process", path, "--out", tmp_path / "o", "--no-rrd", "--accel-bias", f, "--json"
    )
    assert code in (0, None), err
    s = json.loads(out)
    assert s["tilt_correction"]["accel_bias_source"] == "given"


def test_cli_accel_bias_in_wrong_units(sim_walk_level, tmp_path, capsys):
    path, _ = sim_walk_level
    f = tmp_path / "mg.yaml"
    f.write_text("accelerometer_bias_m_s2: [50, -20, 10]\n")  # mg, not m/s^2
    code, _, err = _run(capsys, "process", path, "--out", tmp_path / "o", "--accel-bias", f)
    assert code == 1
    assert "mg.yaml" in err and "m/s^2" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bias_given_with_the_tilt_correction_off_is_reported_unused(sim_walk_level, tmp_path):
    path, sim = sim_walk_level
    cfg = VdgaConfig().replace(
        pipeline=PipelineConfig(
            rrd=False, figures=False, tilt_correction="none", accel_bias_m_s2=(0.01, 0.0, 0.0)
        )
    )
    res = process_recording(path, tmp_path / "o", mount=sim.mount, config=cfg)
    assert any("not used" in s and "accelerometer bias" in s for s in res.skipped)

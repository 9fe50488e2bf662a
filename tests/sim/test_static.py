"""Static multi-pose recordings and the IMU's fixed bias / gain: truth consistency, seeds
unchanged by a fixed bias, the recording on disk, the `vdga simulate static` command."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests._cli import run_cli
from vdga._errors import ConfigError
from vdga.conventions import GRAVITY_M_S2
from vdga.io import open_recording
from vdga.sim import (
    ImuModel,
    ImuSimConfig,
    StaticPosesConfig,
    WalkConfig,
    make_static_poses,
    pose_directions,
    simulate_static_poses,
)

QUIET = ImuSimConfig(
    gyro_noise_sd_rad_s=0.0,
    accel_noise_sd_m_s2=0.0,
    orientation_noise_deg=0.0,
    inclination_bias_deg=0.0,
)


def _run(argv, capsys):
    return run_cli(argv, capsys)


def test_fixed_bias_changes_only_the_bias():
    n = 200
    R = Rotation.random(n, random_state=3)
    t = np.arange(n) / 100.0
    om, acc = np.full((n, 3), 0.3), np.full((n, 3), 0.5)
    free = ImuModel(ImuSimConfig(), np.random.default_rng(7))
    fixed_cfg = ImuSimConfig(accel_bias_m_s2=(0.04, -0.03, 0.02))
    fixed = ImuModel(fixed_cfg, np.random.default_rng(7))
    q0, g0, a0 = free.measure(t, R, om, acc)
    q1, g1, a1 = fixed.measure(t, R, om, acc)
    # Same random streams: the gyro, the orientation and the accel noise are bit-identical.
    assert np.array_equal(q0, q1) and np.array_equal(g0, g1)
    assert np.array_equal(free.gyro_bias, fixed.gyro_bias)
    np.testing.assert_allclose(a1 - a0, np.tile([0.04, -0.03, 0.02] - free.accel_bias, (n, 1)),
                               atol=1e-12)  # fmt: skip
    assert not np.allclose(free.accel_bias, fixed.accel_bias)


def test_gain_scales_the_true_specific_force():
    cfg = dataclasses.replace(QUIET, accel_bias_sd_m_s2=0.0, accel_gain=(1.01, 0.99, 1.002))
    R = Rotation.random(20, random_state=1)
    _, _, a = ImuModel(cfg, np.random.default_rng(0)).measure(
        np.arange(20) / 100.0, R, np.zeros((20, 3)), np.zeros((20, 3))
    )
    truth = R.inv().apply([0.0, 0.0, GRAVITY_M_S2])
    np.testing.assert_allclose(a, truth * [1.01, 0.99, 1.002], atol=1e-12)


def test_fixed_bias_in_yaml_round_trip_and_bad_values():
    cfg = WalkConfig(imu=ImuSimConfig(accel_bias_m_s2=(0.01, 0.02, -0.03)))
    assert WalkConfig.from_dict(cfg.to_dict()) == cfg
    assert WalkConfig.from_dict(WalkConfig().to_dict()).imu.accel_bias_m_s2 is None
    with pytest.raises(ConfigError, match="accel_bias_m_s2"):
        WalkConfig.from_dict({"imu": {"accel_bias_m_s2": [0.1, 0.2]}})
    with pytest.raises(ConfigError, match="accel_gain"):
        ImuSimConfig(accel_gain=(1.0, 2.0, 1.0))
    with pytest.raises(ConfigError, match="accel_bias_m_s2"):
        ImuSimConfig(accel_bias_m_s2=(0.0, float("nan"), 0.0))


def test_pose_directions_spread_over_the_sphere():
    d = pose_directions(12)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.sum(np.isclose(np.abs(d).max(axis=1), 1.0)) == 6  # the axis-up poses
    np.testing.assert_allclose(d.sum(axis=0), 0.0, atol=1e-12)  # balanced
    for n in range(3, 30):  # every prefix points all three axes up or down
        assert np.linalg.matrix_rank(pose_directions(n)) == 3
    angles = np.degrees(np.arccos(np.clip(d @ d.T, -1, 1)))[np.triu_indices(12, 1)]
    assert angles.min() > 50  # no two poses alike


def test_kinematics_match_the_measurements():
    """Noise-free IMU: gyro = derivative of the true orientation, accel = R^T (p'' + g z)."""
    seq = make_static_poses(StaticPosesConfig(n_poses=4, seed=2, imu=QUIET))
    dt = 1.0 / QUIET.rate_hz
    R = Rotation.from_matrix(seq.T_world_imu[:, :3, :3])
    omega_s = (R[:-1].inv() * R[1:]).as_rotvec() / dt
    mid = 0.5 * (seq.gyro_rad_s[:-1] + seq.gyro_rad_s[1:]) - seq.gyro_bias_rad_s
    assert np.abs(omega_s - mid).max() < 2e-3 * np.abs(mid).max()
    assert np.abs(mid).max() > 1.0  # the turns are real
    p = seq.T_world_imu[:, :3, 3]
    a_w = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    f = R[1:-1].inv().apply(a_w + np.array([0.0, 0.0, GRAVITY_M_S2]))
    err = np.abs(seq.accel_m_s2[1:-1] - f - seq.accel_bias_m_s2)
    # The second difference errs by ~jerk * dt / 6 where the C2 lift starts and stops.
    assert err.max() < 0.015 and np.median(err) < 1e-6
    assert np.abs(a_w).max() > 0.5
    assert np.ptp(p[:, 2]) == pytest.approx(0.05, rel=1e-3)  # lifted while turning


def test_recording_truth_orientation_matches_its_gravity(tmp_path):
    cfg = StaticPosesConfig(seed=4)
    res = simulate_static_poses(tmp_path / "static.bag", cfg)
    seq = make_static_poses(cfg)
    with open_recording(res.path) as r:
        imu = r.read_imu()
        truth = r.read_truth()
    assert len(imu) == res.n_imu == len(seq) and res.n_poses == 12
    assert np.array_equal(imu.stamp_ns, truth.imu_pose.stamp_ns)
    np.testing.assert_allclose(imu.accel_m_s2, seq.accel_m_s2)
    R = Rotation.from_matrix(truth.imu_pose.values[:, :3, :3])
    t = (imu.stamp_ns - imu.stamp_ns[0]) / 1e9
    for (a, b), up in zip(seq.hold_s, seq.up_s, strict=True):
        rest = (t >= a) & (t <= b)
        # The truth holds still during a rest, and its up vector is the measured gravity.
        assert np.degrees((R[rest][0].inv() * R[rest]).magnitude()).max() < 1e-6
        f = imu.accel_m_s2[rest].mean(axis=0) - res.accel_bias_m_s2
        up_truth = R[rest][0].inv().apply([0.0, 0.0, 1.0])
        angle = np.degrees(np.arccos(np.clip(f @ up_truth / np.linalg.norm(f), -1, 1)))
        assert angle < 0.15  # white noise of a ~3 s mean
        assert np.linalg.norm(up_truth - up) < 1e-9
    # Each pose is its nominal direction up to the placement jitter.
    nominal = pose_directions(12)
    dev = np.degrees(np.arccos(np.clip(np.sum(seq.up_s * nominal, axis=1), -1, 1)))
    assert dev.max() < 4 * cfg.tilt_jitter_deg * np.sqrt(2)
    assert 0.5 < np.median(dev) / cfg.tilt_jitter_deg < 2.5


def test_explicit_directions_and_bad_config():
    seq = make_static_poses(StaticPosesConfig(up_s=((0, 0, 2), (1, 0, 0)), tilt_jitter_deg=0))
    np.testing.assert_allclose(seq.up_s, [[0, 0, 1], [1, 0, 0]], atol=1e-12)
    assert seq.t_s[-1] == pytest.approx(2 * 3.0 + 1.5)
    with pytest.raises(ConfigError, match="up_s"):
        StaticPosesConfig(up_s=((0, 0, 0),))
    with pytest.raises(ConfigError, match="n_poses"):
        StaticPosesConfig(n_poses=0)
    with pytest.raises(ConfigError, match="hold_s"):
        StaticPosesConfig(hold_s=0)


def test_cli_simulate_static(tmp_path, capsys):
    out = tmp_path / "s.bag"
    argv = ["simulate", "static", out, "--poses", "6", "--seed", "3",
            "--accel-bias", "0.04,-0.03,0.02", "--json"]  # fmt: skip
    code, stdout, err = _run(argv, capsys)
    assert code == 0, err
    info = json.loads(stdout)
    assert info["poses"] == 6 and info["accel_bias_m_s2"] == [0.04, -0.03, 0.02]
    with open_recording(out) as r:
        assert len(r.read_imu()) == info["imu_samples"]
    code, _, err = _run(["simulate", "static", out], capsys)  # exists
    assert code == 1 and err.count("\n") == 1 and "exists" in err
    code, _, err = _run(["simulate", "static", "-o", tmp_path / "b.bag", "--accel-bias", "1,2"],
                        capsys)  # fmt: skip
    assert code == 1 and "--accel-bias takes three" in err


def test_cli_walk_accel_bias_option(tmp_path, capsys):
    code, stdout, err = _run(
        ["simulate", "walk", "-o", tmp_path / "w.bag", "--accel-bias", "0.01,0,-0.02",
         "--print-config"], capsys,
    )  # fmt: skip
    assert code == 0, err
    import yaml

    assert yaml.safe_load(stdout)["walk"]["imu"]["accel_bias_m_s2"] == [0.01, 0.0, -0.02]

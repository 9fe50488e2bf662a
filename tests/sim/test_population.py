"""The simulated population: reproducible people in their documented ranges, donnings that
rotate the unit on the shank but not T_cam_imu, FSR dynamics against true heel strikes, an
unbiased IMU draw, the elderly pattern, the IMU/FSR-only path and the CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga._errors import ConfigError, InputError
from vdga.sim import (
    WalkConfig,
    WalkSimulator,
    draw_donning,
    draw_subject,
    population_ranges,
    population_walk_configs,
    simulate_imu_walk,
    simulate_walk,
    subject_walk_config,
)


def test_same_seed_same_person_other_seed_other_person():
    a = draw_subject(3, population_seed=5)
    assert a == draw_subject(3, population_seed=5)
    assert a != draw_subject(4, population_seed=5)
    assert a != draw_subject(3, population_seed=6)
    # Forcing the group the person was drawn with gives the identical person.
    assert draw_subject(3, population_seed=5, group=a.group) == a
    assert subject_walk_config(a, donning=1) == subject_walk_config(a, donning=1)
    assert draw_donning(a, 0) != draw_donning(a, 1)
    # Walk seeds differ between people and donnings (independent noise and cadence).
    seeds = {subject_walk_config(draw_subject(s), donning=d).seed for s in range(5) for d in (0, 1)}
    assert len(seeds) == 10


@pytest.mark.parametrize("group", ["young", "elderly"])
def test_drawn_parameters_fall_in_the_documented_ranges(group):
    ranges = population_ranges(group)
    people = [draw_subject(s, population_seed=1, group=group) for s in range(150)]
    for name, (lo, hi) in ranges.items():
        v = np.array([getattr(p, name) for p in people])
        assert np.all((v >= lo - 1e-12) & (v <= hi + 1e-12)), name
        # The draws spread over the range (not stuck at one value).
        assert v.max() - v.min() > 0.3 * (hi - lo), name
    for p in people:
        d = draw_donning(p, 2)
        assert all(abs(x) <= 10.0 for x in d.rpy_deg)
        assert abs(d.camera_height_m - p.camera_height_m) <= 0.025 + 1e-12
        cfg = subject_walk_config(p, donning=2)  # validated by WalkConfig
        assert cfg.gait.toe_off_phase == p.stance_fraction
    # About a quarter of the IMUs have no inclination bias; others up to 3.5 deg.
    incl = np.array([p.inclination_bias_deg for p in people])
    assert 0.12 < np.mean(incl == 0) < 0.4 and incl.max() > 3.0
    rise = np.array([p.fsr_rise_time_s for p in people])
    assert rise.min() < 0.003 and rise.max() > 0.025


def test_groups_and_bad_input():
    groups = {draw_subject(s).group for s in range(20)}
    assert groups == {"young", "elderly"}
    with pytest.raises(ConfigError, match="group"):
        draw_subject(0, group="old")
    with pytest.raises(ConfigError, match="subject"):
        draw_subject(-1)
    with pytest.raises(ConfigError, match="donning"):
        draw_donning(draw_subject(0), -2)


def _stride_truth(cfg: WalkConfig) -> dict:
    """True cadence, stance fraction and shank sagittal excursion of a walk."""
    sim = WalkSimulator(cfg)
    kin = sim.kinematics
    hs = kin.t_hs[(kin.t_hs > 0.5) & (kin.t_hs < sim.duration_s - 0.5)]
    to = kin.t_to[(kin.t_to > hs[0]) & (kin.t_to < hs[-1])][: len(hs) - 1]
    t = np.arange(hs[0], hs[-1], 0.005)
    axis = kin.state(t).R_w_shank.apply([0.0, 0.0, 1.0])
    theta = np.degrees(np.arctan2(-axis[:, 0], axis[:, 2]))  # level walk along x
    u = kin.gait_phase(t)
    k = np.searchsorted(hs, t, side="right") - 1
    trough = [u[k == i][np.argmin(theta[k == i])] for i in range(len(hs) - 1)]
    return {
        "cadence_hz": 1.0 / np.mean(np.diff(hs)),
        "stance": np.mean((to - hs[:-1]) / np.diff(hs)),
        "range_deg": theta.max() - theta.min(),
        "trough_phase": np.median(trough),
    }


def test_elderly_walk_slower_with_a_longer_stance_and_a_smaller_swing():
    # The same person (same quantiles) young and elderly: measured on the true kinematics.
    young, old = (
        _stride_truth(subject_walk_config(draw_subject(2, group=g), duration_s=12.0, seed=4))
        for g in ("young", "elderly")
    )
    assert old["cadence_hz"] < young["cadence_hz"] - 0.03
    assert old["stance"] > young["stance"] + 0.015
    # The in-memory walk carries the same true toe-offs: stance as drawn.
    p = draw_subject(2, group="elderly")
    w = simulate_imu_walk(subject_walk_config(p, duration_s=8.0, seed=4))
    hs, to = w.heel_strike_s, w.toe_off_s
    k = np.searchsorted(hs, to) - 1
    ok = (k >= 0) & (k < len(hs) - 1)
    stance = (to[ok] - hs[k[ok]]) / (hs[k[ok] + 1] - hs[k[ok]])
    assert np.median(stance) == pytest.approx(p.stance_fraction, abs=0.01)
    assert not w.stopped.any()
    assert old["range_deg"] < young["range_deg"] - 4.0
    # The template's trough follows each person's toe-off (the timing warp).
    for g, r in (("young", young), ("elderly", old)):
        assert abs(r["trough_phase"] - draw_subject(2, group=g).stance_fraction) < 0.04


def test_redonning_rotates_the_imu_on_the_shank_but_not_t_cam_imu(tmp_path):
    from vdga.io import read_mount

    person = draw_subject(6).replace(inclination_bias_deg=0.0, orientation_noise_deg=0.0)
    R_ks, R_meas = {}, {}
    for d in (0, 1):
        cfg = subject_walk_config(person, donning=d, duration_s=3.0)
        sim = WalkSimulator(cfg)
        # What the simulated IMU reports (noise-free orientation here), relative to the shank.
        w = simulate_imu_walk(cfg)
        t = w.t_s[50:250:5]
        R_wk = sim.kinematics.state(t).R_w_shank
        R_ws, _ = sim.imu_pose(t)
        R_ks[d] = R_wk.inv() * R_ws
        R_meas[d] = R_wk.inv() * Rotation.from_quat(w.quat_xyzw[50:250:5])
        # The camera-IMU transform of the truth is the unit's: R_WC^-1 R_WS = R_cam_imu.
        T_wc, _ = sim.camera_and_foot_pose(t)
        R_cs = Rotation.from_matrix(T_wc[:, :3, :3]).inv() * R_ws
        assert np.degrees((R_cs * sim.mount.R_cam_imu.inv()).magnitude()).max() < 1e-6
        res = simulate_walk(tmp_path / f"d{d}.bag", cfg.replace(duration_s=0.3), render_depth=False)
        written = read_mount(res.mount_path)
        default = WalkSimulator(WalkConfig(duration_s=1.0)).mount
        np.testing.assert_allclose(written.T_cam_imu, default.T_cam_imu, atol=1e-9)
        assert written.timeshift_cam_imu_s == pytest.approx(default.timeshift_cam_imu_s)
    # The documented convention: R_K_unit = Rz(yaw) Ry(pitch) Rx(roll) of (roll, pitch, yaw).
    don = {d: draw_donning(person, d).rpy_deg for d in (0, 1)}
    R_don = {d: Rotation.from_euler("ZYX", don[d][::-1], degrees=True) for d in (0, 1)}
    expected = R_don[1] * R_don[0].inv()
    assert np.degrees(expected.magnitude()) > 3.0
    for R in (R_ks, R_meas):
        err = (R[1] * R[0].inv()) * expected.inv()
        assert np.degrees(err.magnitude()).max() < 1e-3


def _fsr_lag_ms(person, rise_s: float) -> np.ndarray:
    p = person.replace(fsr_rise_time_s=rise_s, fsr_loaded_v=3.2, fsr_plateau_droop=0.0)
    w = simulate_imu_walk(subject_walk_config(p, duration_s=12.0, seed=2))
    v = w.voltage_v
    up = w.t_s[np.flatnonzero((v[1:] > 2.1) & (v[:-1] <= 2.1)) + 1]
    hs = w.heel_strike_s[w.heel_strike_s < w.t_s[-1] - 0.2]
    i = np.searchsorted(up, hs)
    assert np.all(i < len(up))
    return 1e3 * (up[i] - hs)


def test_a_30_ms_fsr_rise_is_measurably_later_than_2_ms():
    person = draw_subject(1)
    fast, slow = _fsr_lag_ms(person, 0.002), _fsr_lag_ms(person, 0.030)
    assert len(fast) >= 8 and len(fast) == len(slow)
    assert np.all(fast >= 0) and np.median(fast) < 10.0
    # First order: above 2.1 V of a ~0.6 -> 3.2 V rise after tau ln(2.6 / 1.1) ~ 26 ms.
    assert 15.0 < np.median(slow) - np.median(fast) < 35.0


def test_an_unbiased_draw_gives_an_orientation_within_noise_of_the_truth():
    people = [draw_subject(s, population_seed=0) for s in range(40)]
    person = next(p for p in people if p.inclination_bias_deg == 0.0)
    biased = next(p for p in people if p.inclination_bias_deg > 2.5)
    for p, unbiased in ((person, True), (biased, False)):
        w = simulate_imu_walk(subject_walk_config(p, duration_s=10.0))
        err = Rotation.from_quat(w.quat_xyzw) * Rotation.from_matrix(w.T_world_imu[:, :3, :3]).inv()
        rv = np.degrees(err.as_rotvec())
        sd = p.orientation_noise_deg
        if unbiased:
            # White noise only: per axis sd as drawn, mean zero (no tilt).
            np.testing.assert_allclose(rv.std(axis=0), sd, rtol=0.1)
            assert np.all(np.abs(rv.mean(axis=0)) < 5 * sd / np.sqrt(len(rv)) + 1e-3)
        else:
            # The drawn bias shows as a mean tilt far outside the noise.
            assert np.linalg.norm(rv.mean(axis=0)[:2]) > 0.3


def test_imu_only_path_equals_the_recording(tmp_path):
    from vdga.io import open_recording

    cfg = subject_walk_config(draw_subject(4), donning=1, duration_s=1.5)
    w = simulate_imu_walk(cfg)
    res = simulate_walk(tmp_path / "p.bag", cfg, render_depth=False)
    assert res.n_depth == 0 and res.n_imu == len(w.t_s)
    with open_recording(res.path) as rec:
        imu = rec.read_imu()
        _, volts = rec.read_heel_pressure()
        assert "/depth" not in rec.topics
    np.testing.assert_array_equal(imu.stamp_ns, w.imu_stamp_ns)
    np.testing.assert_allclose(imu.gyro_rad_s, w.gyro_rad_s, atol=1e-6)
    np.testing.assert_allclose(volts, w.voltage_v, atol=1e-6)


def test_population_walk_configs_iterates_people_and_donnings():
    got = list(population_walk_configs(3, population_seed=2, donnings=2, duration_s=5.0))
    assert [(p.subject, d) for p, d, _ in got] == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)]
    assert all(c.duration_s == 5.0 for _, _, c in got)
    assert got[0][2].mount.donning_rpy_deg != got[1][2].mount.donning_rpy_deg
    assert got[0][2].gait == got[1][2].gait  # same person, same gait
    # The mean walk is untouched: the population only changes configs it builds.
    base = WalkConfig()
    assert base.gait.shank_amplitude_scale == 1.0 and base.mount.donning_rpy_deg == (0, 0, 0)
    assert dataclasses.replace(base) == WalkConfig()


def test_cli_simulates_a_person(tmp_path):
    from typer.testing import CliRunner

    from vdga.cli import app

    out = tmp_path / "p.bag"
    args = ["simulate", "walk", "-o", str(out), "--subject", "5", "--donning", "1",
            "--group", "elderly", "--duration", "0.5", "--no-depth", "--json"]  # fmt: skip
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    info = json.loads(r.output.strip().splitlines()[-1])
    person = draw_subject(5, group="elderly")
    assert info["group"] == "elderly" and info["subject"] == 5 and info["donning"] == 1
    assert info["depth_frames"] == 0 and info["imu_samples"] == 50
    assert tuple(info["donning_rpy_deg"]) == draw_donning(person, 1).rpy_deg
    assert info["seed"] == subject_walk_config(person, donning=1).seed
    r2 = CliRunner().invoke(
        app, ["simulate", "walk", "-o", str(tmp_path / "q.bag"), "--donning", "1"]
    )
    # A one-line VdgaError (the vdga entry point prints it without a traceback).
    assert r2.exit_code != 0 and isinstance(r2.exception, InputError)
    assert "--subject" in str(r2.exception) and not (tmp_path / "q.bag").exists()

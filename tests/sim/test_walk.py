"""The walk: FSR against true heel strikes, kinematics without foot sliding, truth topics,
mount file, determinism, configuration and CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from vdga._errors import ConfigError
from vdga.sim import WalkConfig, WalkSimulator, mount_calibration, parse_terrain


# -- recording (shared session fixture) ----------------------------------------------------------
def res_fsr_clean(res, hs_ns):
    """Seconds from each true heel strike to the noise-free voltage crossing 2.1 V."""
    sim = WalkSimulator(res.config)
    kin = sim.kinematics
    t_hs = (hs_ns - res.config.start_time_ns) / 1e9
    out = []
    for t0 in t_hs:
        t = t0 + np.arange(0, 0.02, 1e-4)
        v = sim.fsr_model.clean_voltage(t, kin.t_hs, kin.stride_index(t))
        out.append(t[np.argmax(v > 2.1)] - t0)
    return np.array(out)


def test_fsr_crossings_match_true_heel_strikes(sim_walk_level):
    from vdga.io import open_recording

    path, res = sim_walk_level
    with open_recording(path) as rec:
        t_ns, v = rec.read_heel_pressure()
        truth = rec.read_truth()
    hs = truth.heel_strike_ns
    assert len(hs) == res.n_heel_strikes >= 4
    up = np.flatnonzero((v[1:] > 2.1) & (v[:-1] <= 2.1)) + 1
    assert len(up) == len(hs)
    lag_ms = (t_ns[up] - hs) / 1e6
    # Above 2.1 V within a few ms of contact, so at the first or second 100 Hz sample.
    assert np.all((lag_ms >= 0) & (lag_ms <= 10.0 + 5.0)), lag_ms
    clean = res_fsr_clean(res, hs)
    assert np.all(clean < 0.005), clean
    # 0 V unloaded (early swing), ~3.2 V loaded, 12-bit steps of 3.3 V.
    phase = truth.gait_phase.values
    assert np.median(v[(phase > 0.1) & (phase < 0.3)]) == pytest.approx(3.2, abs=0.15)
    assert np.median(v[(phase > 0.5) & (phase < 0.75)]) < 0.05
    steps = np.unique(np.round(v / (3.3 / 4095), 6))
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)


def test_truth_topics_and_mount_file(sim_walk_level):
    from vdga.io import open_recording, read_mount

    path, res = sim_walk_level
    mount = read_mount(res.mount_path)
    np.testing.assert_allclose(mount.T_cam_imu, res.mount.T_cam_imu, atol=1e-9)
    assert mount.timeshift_cam_imu_s == pytest.approx(0.0349)
    with open_recording(path) as rec:
        truth = rec.read_truth()
        imu = rec.read_imu()
        cam = rec.camera
    assert (cam.width, cam.height) == (224, 171)
    n_depth = len(truth.camera_pose.stamp_ns)
    assert n_depth == res.n_depth == pytest.approx(5.0 * 45, abs=1)
    assert len(imu.stamp_ns) == res.n_imu == 500
    np.testing.assert_array_equal(truth.imu_pose.stamp_ns, imu.stamp_ns)
    # Level floor: the true plane is z = 0 and it is visible within 1 m most of the cycle.
    np.testing.assert_allclose(
        truth.ground_plane.values, np.tile([0, 0, 1, 0], (n_depth, 1)), atol=1e-12
    )
    assert truth.ground_visible.values.mean() > 0.8
    # Camera looks at the floor: its optical axis points below the horizon all the time.
    z_axis = truth.camera_pose.values[:, :3, 2]
    assert np.all(z_axis[:, 2] < 0.0)
    # Phase: 0 at each true heel strike, increasing in between.
    ph = truth.gait_phase.values
    assert np.all((ph >= 0) & (ph < 1))


def test_camera_and_imu_truth_agree_with_the_mount():
    sim = WalkSimulator(WalkConfig(duration_s=2.0, seed=4))
    t = np.linspace(0.2, 1.8, 37)
    T_wc, _ = sim.camera_and_foot_pose(t)
    R_ws, p_ws = sim.imu_pose(t)
    T_cs = np.linalg.inv(T_wc) @ np.concatenate(
        [
            np.concatenate([R_ws.as_matrix(), p_ws[:, :, None]], axis=2),
            np.tile([[[0, 0, 0, 1]]], (len(t), 1, 1)),
        ],
        axis=1,
    )
    np.testing.assert_allclose(T_cs, np.tile(sim.mount.T_cam_imu, (len(t), 1, 1)), atol=1e-9)


def test_default_mount_is_the_dissertations_qcs():
    from vdga.sim import MountSimConfig

    m = mount_calibration(MountSimConfig())
    R_cs = m.R_cam_imu.as_matrix()
    # q_CS ~ 180 deg about the dissertation camera's y (right): the IMU's y is the image's
    # right (x_C), its z points backwards (-z_C) and its x down the image (+y_C).
    assert R_cs[:, 1] @ [1, 0, 0] > 0.99
    assert R_cs[:, 2] @ [0, 0, -1] > 0.99
    assert R_cs[:, 0] @ [0, 1, 0] > 0.99
    assert m.timeshift_cam_imu_s == pytest.approx(0.0349)


# -- kinematics -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kin():
    return WalkSimulator(WalkConfig(duration_s=12.0, seed=2)).kinematics


def test_no_foot_sliding_in_stance(kin):
    g = kin.gait
    for k in range(3, 8):
        k_abs = kin.k0 + k
        flat = kin._time_of_phase(
            np.linspace(k_abs + g.foot_flat_phase + 0.01, k_abs + g.heel_off_phase - 0.01, 20)
        )
        st = kin.state(flat)
        # Foot flat: the ankle does not move (apart from the heel-strike transient, decayed).
        late = flat > kin.t_hs[k] + 0.15
        assert np.ptp(st.ankle_w[late], axis=0).max() < 1e-4
        # Heel rocker: the heel contact point stays put while the foot rotates about it.
        heel = kin._time_of_phase(np.linspace(k_abs, k_abs + g.foot_flat_phase, 15))
        sh = kin.state(heel)
        assert np.ptp(sh.p_w_foot, axis=0).max() < 1e-9
        # Toe rocker: the metatarsal pivot (on the sole) stays put while the heel rises.
        toe = kin._time_of_phase(np.linspace(k_abs + g.heel_off_phase, k_abs + g.toe_off_phase, 15))
        stt = kin.state(toe)
        pivot = stt.p_w_foot + stt.R_w_foot.apply([g.foot.toe_pivot_x_m, 0.0, 0.0])
        assert np.ptp(pivot, axis=0).max() < 1e-9
        assert stt.p_w_foot[-1, 2] > 0.08  # the heel is up at toe-off


def test_shank_angle_shape(kin):
    """~+20 deg at heel strike, ~-45 deg near toe-off (60 %), swing forward."""
    g = kin.gait
    k_abs = kin.k0 + 5
    phases = np.linspace(0, 0.999, 200)
    st = kin.state(kin._time_of_phase(k_abs + phases))
    shank_axis = st.R_w_shank.apply([0, 0, 1])  # ankle -> knee
    fwd = np.array([np.cos(kin.yaw[5]), np.sin(kin.yaw[5]), 0.0])
    theta = np.degrees(np.arctan2(-(shank_axis * fwd).sum(axis=1), shank_axis[:, 2]))
    assert theta[0] == pytest.approx(g.heel_strike_shank_deg, abs=3.0)
    i_min = np.argmin(theta)
    assert 0.55 < phases[i_min] < 0.7
    assert -55 < theta[i_min] < -38
    assert theta[np.argmin(np.abs(phases - 0.9))] > 15


def test_cadence_varies_smoothly_and_never_stops():
    sim = WalkSimulator(WalkConfig(duration_s=300.0, seed=7))
    kin = sim.kinematics
    f = 1.0 / np.diff(kin.t_hs)
    assert np.mean(f) == pytest.approx(1.02, abs=0.05)
    assert np.std(f) == pytest.approx(0.11, rel=0.4)
    assert f.min() > 0.6
    # Smooth from stride to stride: consecutive strides are strongly correlated.
    fc = f - f.mean()
    assert (fc[1:] @ fc[:-1]) / (fc @ fc) > 0.85
    speed = np.diff(kin.s_heel) / np.diff(kin.t_hs)
    assert speed.min() > 0.5


def test_hallway_course_turns():
    sim = WalkSimulator(WalkConfig(terrain="hallway", duration_s=None, seed=1))
    path = sim.terrain.path
    course = sim.terrain.course_length_m
    s = path.s[path.s <= course]
    h = path.heading[: len(s)]
    # Count 90 deg corners: runs of same-sign heading change along the fillet arcs (corners
    # whose arcs touch turn opposite ways, so a sign change separates them).
    dh = np.diff(h)
    sgn = np.where(np.abs(dh) > 1e-5, np.sign(dh), 0.0)
    change = np.flatnonzero(np.diff(sgn) != 0) + 1
    runs = np.split(np.arange(len(dh)), change)
    turns = np.array([dh[r].sum() for r in runs if sgn[r[0]] != 0])
    right = int(np.sum(np.abs(turns + np.pi / 2) < 0.05))
    left = int(np.sum(np.abs(turns - np.pi / 2) < 0.05))
    assert right == 18 and left == 18
    assert 80 < sim.duration_s < 130
    assert course == pytest.approx(124.0, abs=3.0)  # 2 x 68 m minus the corners cut


# -- determinism, config ---------------------------------------------------------------------
def _first_window(cfg):
    return next(WalkSimulator(cfg).windows(render=True))


def test_deterministic_by_seed():
    cfg = WalkConfig(duration_s=0.3, seed=11, window_s=0.3)
    a, b = _first_window(cfg), _first_window(cfg)
    c = _first_window(cfg.replace(seed=12))
    for f in ("gyro_rad_s", "accel_m_s2", "quat_xyzw", "voltage_v", "depth_m", "intensity"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.allclose(a.gyro_rad_s, c.gyro_rad_s)
    assert np.nanmax(np.abs(a.depth_m - c.depth_m)) > 0.01


def test_window_length_does_not_change_the_walk():
    a = WalkConfig(duration_s=2.0, seed=5, window_s=2.0)
    wa = list(WalkSimulator(a).windows(render=False))
    wb = list(WalkSimulator(a.replace(window_s=0.5)).windows(render=False))
    for f in ("gyro_rad_s", "accel_m_s2", "voltage_v", "imu_stamp_ns"):
        np.testing.assert_allclose(
            np.concatenate([getattr(w, f) for w in wa]),
            np.concatenate([getattr(w, f) for w in wb]),
            rtol=1e-9,
            atol=1e-9,
        )


def test_yaml_round_trip(tmp_path):
    import yaml

    cfg = WalkConfig(terrain="ramp:4", seed=9)
    cfg = cfg.replace(gait=dataclasses.replace(cfg.gait, cadence_hz=0.9))
    p = tmp_path / "sim.yaml"
    p.write_text(yaml.safe_dump(cfg.to_dict()))
    assert WalkConfig.from_yaml(p) == cfg
    assert WalkConfig.from_yaml(p).ramp_deg == 4.0


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"terrain": "mud"}, "unknown terrain"),
        ({"terrain": "stairs:3"}, "takes no parameter"),
        ({"duration_s": -1}, "duration_s must be positive"),
        ({"gait": {"cadence_hz": 5.0}}, "cadence_hz"),
        ({"gait": {"cadence_hz": "fast"}}, "expected a number"),
        ({"gait": {"cadence_sd_hz": 0.6}}, "cadence_sd_hz"),
        ({"gait": {"stride": 1.0}}, "unknown key"),
        ({"depth": {"encoding": "png"}}, "encoding"),
        ({"mount": {"p_cam_imu_m": [0, 1]}}, "list of 3"),
        ({"fsr": {"heel_lift_phase": [0.7, 0.8]}}, "heel_lift_phase"),
        ({"imu": 3}, "expected a mapping"),
        ({"depth": {"dropout_prob": 1.5}}, "probability"),
        ({"imu": {"gyro_noise_sd_rad_s": -0.1}}, "must be >= 0"),
    ],
)
def test_bad_config_raises(data, match):
    with pytest.raises(ConfigError, match=match):
        WalkConfig.from_dict(data)


def test_parse_terrain():
    assert parse_terrain("ramp:-8") == ("ramp", -8.0)
    assert parse_terrain("hallway") == ("hallway", None)


def test_cli_writes_a_recording(tmp_path):
    from typer.testing import CliRunner

    from vdga.cli import app

    out = tmp_path / "w.bag"
    r = CliRunner().invoke(
        app,
        [
            "simulate",
            "walk",
            "-o",
            str(out),
            "--duration",
            "0.5",
            "--seed",
            "2",
            "--cadence-hz",
            "0.9",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    info = json.loads(r.output.strip().splitlines()[-1])
    assert info["depth_frames"] == 23 and info["imu_samples"] == 50
    assert (tmp_path / "w.mount.yaml").exists()
    r2 = CliRunner().invoke(app, ["simulate", "walk", "-o", str(out), "--duration", "0.5"])
    assert r2.exit_code != 0
    # --print-config writes a template that --config reads back unchanged.
    r3 = CliRunner().invoke(app, ["simulate", "walk", "-o", str(tmp_path / "x.bag"), "--terrain", "ramp:3",
                                  "--cadence-sd", "0.05", "--print-config"])  # fmt: skip
    assert r3.exit_code == 0, r3.output
    (tmp_path / "sim.yaml").write_text(r3.output)
    cfg = WalkConfig.from_yaml(tmp_path / "sim.yaml")
    assert cfg.terrain == "ramp:3" and cfg.gait.cadence_sd_hz == 0.05
    assert not (tmp_path / "x.bag").exists()


def test_recorded_clocks_follow_kalibrs_timeshift(sim_walk_level):
    """Camera pose at t_cam equals the IMU pose at t_cam + timeshift composed with the mount."""
    from scipy.spatial.transform import Rotation, Slerp

    from vdga.io import open_recording

    path, res = sim_walk_level
    with open_recording(path) as rec:
        truth = rec.read_truth()
    t_imu, T_wi = truth.imu_pose
    t_cam, T_wc = truth.camera_pose
    T_ic = res.mount.T_imu_cam

    def err(shift_s):
        ti = (t_imu - t_imu[0]) / 1e9
        q = (t_cam - t_imu[0]) / 1e9 + shift_s
        ok = (q > ti[0]) & (q < ti[-1])
        slerp = Slerp(ti, Rotation.from_matrix(T_wi[:, :3, :3]))
        R = slerp(q[ok])
        p = np.stack([np.interp(q[ok], ti, T_wi[:, i, 3]) for i in range(3)], axis=1)
        T = np.tile(np.eye(4), (ok.sum(), 1, 1))
        T[:, :3, :3], T[:, :3, 3] = R.as_matrix(), p
        pred = T @ T_ic
        dp = np.linalg.norm(pred[:, :3, 3] - T_wc[ok][:, :3, 3], axis=1)
        dr = np.degrees(
            Rotation.from_matrix(
                np.einsum("nji,njk->nik", pred[:, :3, :3], T_wc[ok][:, :3, :3])
            ).magnitude()
        )
        return np.percentile(dp, 99), np.percentile(dr, 99)

    dp, dr = err(res.mount.timeshift_cam_imu_s)
    assert dp < 0.003 and dr < 0.3  # only the 100 Hz interpolation error
    dp0, dr0 = err(0.0)
    assert dp0 > 10 * dp and dr0 > 10 * dr  # ignoring the 34.9 ms offset is clearly wrong


def test_other_leg_half_a_cycle_later_between_footfalls_and_sometimes_in_view():
    sim = WalkSimulator(WalkConfig(duration_s=10.0, seed=1))
    k, o = sim.kinematics, sim.other_leg
    # Heel strikes alternate: each of the other leg's falls mid-stride of this one.
    i = np.searchsorted(k.t_hs, o.t_hs[2:-2]) - 1
    mid = (o.t_hs[2:-2] - k.t_hs[i]) / (k.t_hs[i + 1] - k.t_hs[i])
    np.testing.assert_allclose(mid, 0.5, atol=0.02)
    # Its feet land between this leg's footfalls, on the other side of the walking line.
    s_mid = 0.5 * (k.s_heel[i] + k.s_heel[i + 1])
    np.testing.assert_allclose(o.s_heel[2:-2], s_mid, atol=0.05)
    assert np.all(o.heel_w[:, 1] > 0) and np.all(k.heel_w[:, 1] < 0)  # left vs right of +x
    # Its shank enters the view at times (as an outlier for the ground fit), not always.
    t = np.arange(1.0, 9.0, 0.1)
    T_wc, _ = sim.camera_and_foot_pose(t)
    bodies = sim.body_poses(t)
    far = np.eye(4)
    far[2, 3] = -100.0  # move a mesh out of sight
    share = []
    for n in range(len(t)):
        z_all = sim.renderer.true_depth(T_wc[n], [T[n] for T in bodies])[0]
        z_own = sim.renderer.true_depth(T_wc[n], [bodies[0][n], far, far])[0]
        share.append(np.mean(z_all < z_own - 1e-3))
    share = np.array(share)
    assert 0.02 < np.mean(share > 0.01) < 0.6

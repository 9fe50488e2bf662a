"""IMU physics: gravity at rest, gyro = derivative of orientation, accel = second derivative
of position (lever arm included), noise statistics, orientation bias."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.sim._helpers import quiet_config
from vdga.conventions import GRAVITY_M_S2
from vdga.sim import ImuModel, ImuSimConfig, WalkSimulator


def test_gravity_in_accelerometer_at_rest():
    rng = np.random.default_rng(0)
    R = Rotation.random(50, random_state=1)
    cfg = ImuSimConfig(
        gyro_noise_sd_rad_s=0,
        accel_noise_sd_m_s2=0,
        gyro_bias_sd_rad_s=0,
        accel_bias_sd_m_s2=0,
        orientation_noise_deg=0,
        inclination_bias_deg=0,
    )
    t = np.arange(50) / 100.0
    q, gyro, accel = ImuModel(cfg, rng).measure(t, R, np.zeros((50, 3)), np.zeros((50, 3)))
    np.testing.assert_allclose(np.linalg.norm(accel, axis=1), GRAVITY_M_S2, atol=1e-9)
    # The specific force points up: rotated into the world it is +g z.
    np.testing.assert_allclose(R.apply(accel), np.tile([0, 0, GRAVITY_M_S2], (50, 1)), atol=1e-9)
    np.testing.assert_allclose(gyro, 0.0, atol=1e-12)
    assert np.allclose((Rotation.from_quat(q).inv() * R).magnitude(), 0.0, atol=1e-9)


def test_noise_and_bias_statistics_match_settings():
    n = 20000
    cfg = ImuSimConfig(
        gyro_noise_sd_rad_s=0.02,
        accel_noise_sd_m_s2=0.1,
        gyro_bias_sd_rad_s=0.0,
        accel_bias_sd_m_s2=0.0,
        orientation_noise_deg=0.5,
        inclination_bias_deg=0.0,
    )
    model = ImuModel(cfg, np.random.default_rng(5))
    R = Rotation.identity(n)
    q, gyro, accel = model.measure(np.arange(n) / 100.0, R, np.zeros((n, 3)), np.zeros((n, 3)))
    assert np.std(gyro, axis=0) == pytest.approx([0.02] * 3, rel=0.03)
    assert np.std(accel - [0, 0, GRAVITY_M_S2], axis=0) == pytest.approx([0.1] * 3, rel=0.03)
    ang = np.degrees(Rotation.from_quat(q).as_rotvec())
    assert np.std(ang, axis=0) == pytest.approx([0.5] * 3, rel=0.05)


def test_inclination_bias_is_slow_and_a_few_degrees():
    cfg = ImuSimConfig(inclination_bias_deg=3.0, orientation_noise_deg=0.0)
    model = ImuModel(cfg, np.random.default_rng(2))
    t = np.arange(0, 600, 0.01)
    tilt = model.tilt_bias(t)
    z = tilt.apply([0.0, 0.0, 1.0])
    incl = np.degrees(np.arccos(np.clip(z[:, 2], -1, 1)))
    assert 1.5 < np.sqrt(np.mean(incl**2)) < 4.5
    # Slow: within one gait cycle (1 s) it changes by far less than its size.
    step = np.degrees((tilt[100:] * tilt[:-100].inv()).magnitude())
    assert step.max() < 1.5
    assert np.median(step) < 0.5
    # Only tilt: the heading (about world z) is unbiased.
    assert np.allclose(tilt.as_rotvec()[:, 2], 0.0)


@pytest.fixture(scope="module")
def quiet_walk():
    sim = WalkSimulator(quiet_config())
    wins = list(sim.windows(render=False))
    cat = {
        f: np.concatenate([getattr(w, f) for w in wins])
        for f in ("imu_stamp_ns", "gyro_rad_s", "accel_m_s2", "T_world_imu", "quat_xyzw")
    }
    return sim, cat


def test_gyro_equals_derivative_of_orientation(quiet_walk):
    _, w = quiet_walk
    R = Rotation.from_matrix(w["T_world_imu"][:, :3, :3])
    dt = np.diff(w["imu_stamp_ns"]) * 1e-9
    # Body-frame rate from consecutive truth orientations vs the mean of the two gyro samples.
    fd = (R[:-1].inv() * R[1:]).as_rotvec() / dt[:, None]
    mid = 0.5 * (w["gyro_rad_s"][:-1] + w["gyro_rad_s"][1:])
    err = np.linalg.norm(fd - mid, axis=1)
    scale = np.linalg.norm(mid, axis=1)
    assert scale.max() > 3.0  # a real swing happened
    assert np.median(err) < 0.02
    assert np.sqrt(np.mean(err**2)) < 0.1 * np.sqrt(np.mean(scale**2))
    # The reported orientation is the truth when its errors are switched off.
    assert np.degrees((Rotation.from_quat(w["quat_xyzw"]).inv() * R).magnitude()).max() < 1e-6


def test_accel_is_specific_force_of_the_imu_origin():
    cfg = quiet_config()
    cfg = cfg.replace(gait=dataclasses.replace(cfg.gait, impact_accel_m_s2=0.0))
    sim = WalkSimulator(cfg)
    t = np.arange(0.5, 3.5, 0.002)
    R, p, omega_w, accel_w = sim.imu_truth(t)
    _, _, accel = sim.imu_model.measure(t, R, omega_w, accel_w)
    # World acceleration from the truth positions (2 ms second differences).
    a_fd = (p[2:] - 2 * p[1:-1] + p[:-2]) / 0.002**2
    a_meas = R[1:-1].apply(accel[1:-1]) - [0.0, 0.0, GRAVITY_M_S2]
    err = np.linalg.norm(a_fd - a_meas, axis=1)
    assert np.abs(a_fd).max() > 5.0
    assert np.percentile(err, 99) < 0.5


def test_lever_arm_changes_the_specific_force():
    """An IMU displaced from the camera feels extra centripetal/tangential acceleration."""
    cfg = quiet_config()
    far = cfg.replace(mount=dataclasses.replace(cfg.mount, p_cam_imu_m=(0.0, 0.2, 0.0)))
    t = np.arange(0.5, 3.5, 0.01)
    a0 = WalkSimulator(cfg).imu_truth(t)[3]
    a1 = WalkSimulator(far).imu_truth(t)[3]
    assert np.sqrt(np.mean(np.sum((a1 - a0) ** 2, axis=1))) > 0.5

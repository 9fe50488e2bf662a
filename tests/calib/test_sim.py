"""The calibration-sequence simulator: consistent IMU, truth and mount file."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga._errors import ConfigError
from vdga.conventions import GRAVITY_M_S2
from vdga.io import open_recording, read_mount
from vdga.sim._calibration import CalibrationSequence, CalibrationSimConfig, simulate_calibration

from .conftest import sequence


def test_imu_is_consistent_with_the_truth():
    seq = sequence(seed=4, duration_s=8.0)
    cfg = seq.config
    rest = seq.imu_t < 0.8  # the unit rests at the start
    assert np.allclose(np.linalg.norm(seq.accel[rest], axis=1), GRAVITY_M_S2, atol=0.1)
    # At rest the gyro reads its bias.
    np.testing.assert_allclose(seq.gyro[rest].mean(axis=0), cfg.gyro_bias_rad_s, atol=1e-3)
    # At rest the accelerometer points up in the world: R_WS f_S = +g z.
    up = seq.R_world_imu[rest].apply(seq.accel[rest]).mean(axis=0)
    np.testing.assert_allclose(up / np.linalg.norm(up), [0, 0, 1], atol=0.01)
    # The fused orientation lags the truth while moving, matches it at rest.
    err = np.degrees((Rotation.from_quat(seq.quat).inv() * seq.R_world_imu).magnitude())
    assert np.median(err[rest]) < 0.1
    assert 0.2 < np.median(err[seq.imu_t > 2.0]) < 10.0
    # IMU stamps are camera time + timeshift.
    t_stamp = (seq.imu_stamp_ns - seq.t0_ns) / 1e9
    np.testing.assert_allclose(t_stamp - seq.imu_t, cfg.timeshift_cam_imu_s, atol=1e-9)


def test_weak_axis_is_weak():
    seq = sequence(seed=3, weak_axis="x", duration_s=8.0)
    R, _ = seq.pose_board_cam(seq.frame_t)
    w = (R[:-1].inv() * R[1:]).as_rotvec() * seq.config.fps
    rms = np.sqrt(np.mean(w**2, axis=0))
    assert rms[0] < 0.2 * rms[1:].min()


def test_written_recording(tmp_path):
    cfg = CalibrationSimConfig(duration_s=3.5, seed=1)
    calls = []
    res = simulate_calibration(tmp_path / "c.bag", cfg, progress=lambda d, n: calls.append((d, n)))
    assert calls[-1] == (res.n_frames, res.n_frames)
    assert res.mount_path == tmp_path / "c.mount.yaml"
    m = read_mount(res.mount_path)
    np.testing.assert_allclose(m.T_cam_imu, cfg.mount.T_cam_imu, atol=1e-9)
    assert m.timeshift_cam_imu_s == pytest.approx(0.0349)
    with open_recording(res.path) as rec:
        assert rec.camera == cfg.camera
        imu = rec.read_imu()
        truth = rec.read_truth()
    assert len(imu) == res.n_imu and res.n_imu == pytest.approx(350, abs=2)
    assert truth.camera_pose.stamp_ns.size == res.n_frames
    assert truth.imu_pose.stamp_ns.size == res.n_imu
    seq = CalibrationSequence(cfg)
    np.testing.assert_allclose(
        truth.imu_pose.values[:, :3, 3], seq.T_world_imu[:, :3, 3], atol=1e-6
    )
    # T_world_imu = T_world_cam(at the same instant) @ T_cam_imu.
    T_wc = seq.pose_world_cam(seq.imu_t[100:101])[0]
    np.testing.assert_allclose(T_wc @ cfg.mount.T_cam_imu, seq.T_world_imu[100], atol=1e-6)


def test_config_validation():
    with pytest.raises(ConfigError, match="weak_axis"):
        CalibrationSimConfig(weak_axis="w")
    with pytest.raises(ConfigError, match="duration_s"):
        CalibrationSimConfig(duration_s=1.0)

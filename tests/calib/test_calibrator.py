"""The mount solver against simulated sequences with a known mount."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests._contract import EstimatorContract
from vdga._errors import CalibrationError, ConfigError, InputError
from vdga.calib import BoardPoses, CalibrationConfig, CameraImuCalibrator, calibrate_mount

from .conftest import sequence, truth_poses


def _rot_err_deg(est_R: Rotation, true_R: Rotation) -> float:
    return float(np.degrees((est_R.inv() * true_R).magnitude()))


def _fit_truth_poses(seq, **kw):
    poses = truth_poses(seq, **kw)
    return CameraImuCalibrator().fit(poses, seq.imu_stamp_ns, seq.gyro, seq.accel, seq.quat)


class TestContract(EstimatorContract):
    estimator_class = CameraImuCalibrator

    def run_action(self, est):
        seq = sequence(seed=4, duration_s=6.0)
        return est.fit(truth_poses(seq, 0.05, 3e-4), seq.imu_stamp_ns, seq.gyro, seq.accel)


def test_exact_poses_recover_the_mount():
    # Noise-free camera poses: what is left is the IMU noise and the spline.
    seq = sequence(seed=4, duration_s=8.0)
    est = _fit_truth_poses(seq)
    m = seq.mount
    assert _rot_err_deg(est.R_cam_imu_, m.R_cam_imu) < 0.03
    assert abs(est.timeshift_cam_imu_s_ - m.timeshift_cam_imu_s) < 2e-4
    assert np.all(est.lever_arm_identified_)
    assert np.abs(est.p_cam_imu_m_ - m.p_cam_imu_m).max() < 2e-3
    assert np.abs(est.gyro_bias_rad_s_ - np.asarray(seq.config.gyro_bias_rad_s)).max() < 5e-4
    # The fused orientation lags the gyro by the simulated delay + first-order lag.
    lag = seq.config.fusion_delay_s + seq.config.fusion_time_constant_s
    assert abs(est.orientation_lag_s_ - lag) < 0.02
    assert est.warnings_ == []


def test_rendered_sequence_meets_targets(normal_seq, normal_det):
    """Images -> detections -> poses -> mount: rotation < 0.1 deg, offset < 1 ms, lever < 5 mm."""
    seq, det = normal_seq, normal_det
    res = calibrate_mount(
        det, seq.imu_stamp_ns, seq.gyro, seq.accel, seq.quat, seq.target, camera=seq.camera
    )
    est, m = res.calibrator, seq.mount
    assert _rot_err_deg(est.R_cam_imu_, m.R_cam_imu) < 0.1
    assert abs(est.timeshift_cam_imu_s_ - m.timeshift_cam_imu_s) < 1e-3
    assert np.all(est.lever_arm_identified_)
    assert np.abs(est.p_cam_imu_m_ - m.p_cam_imu_m).max() < 5e-3
    # The closed-form start alone is already close.
    assert abs(est.initial_["timeshift_s"] - m.timeshift_cam_imu_s) < 3e-3
    assert _rot_err_deg(Rotation.from_quat(est.initial_["R_cam_imu_xyzw"]), m.R_cam_imu) < 0.5
    # Uncertainties are small and the report fields are filled.
    assert max(est.std_["rotation_deg"]) < 0.1 and est.std_["timeshift_s"] < 1e-3
    s = res.summary()
    assert s["detections"]["accepted"] == len(res.poses)
    assert 0 < s["residuals"]["orientation_mae_deg"] < 2.0
    assert est.mount_.camera == seq.camera


def test_gentle_motion_flags_lever_arm_unidentified():
    seq = sequence(seed=1, motion_scale=0.15, duration_s=8.0)
    prior = (0.01, 0.02, 0.03)
    est = CameraImuCalibrator(lever_arm_prior_m=prior).fit(
        truth_poses(seq, 0.05, 5e-4), seq.imu_stamp_ns, seq.gyro, seq.accel, seq.quat
    )
    assert not est.lever_arm_identified_.any()
    # The user's prior is reported (and written), not a meaningless number.
    np.testing.assert_allclose(est.p_cam_imu_m_, prior)
    np.testing.assert_allclose(est.mount_.p_cam_imu_m, prior)
    assert any("lever arm" in w and "unidentified" in w for w in est.warnings_)
    assert np.all(np.asarray(est.std_["lever_arm_m"]) > 1.7e-3)


@pytest.mark.parametrize("axis", ["x", "z"])
def test_weak_axis_is_right_or_warned(axis):
    seq = sequence(seed=3, weak_axis=axis, duration_s=8.0)
    est = _fit_truth_poses(seq, rot_noise_deg=0.1, pos_noise_m=8e-4)
    err = _rot_err_deg(est.R_cam_imu_, seq.mount.R_cam_imu)
    assert any(f"camera {axis} axis" in w for w in est.warnings_), est.warnings_
    # Never silently wrong: an error beyond the target comes with a warning about it.
    assert err < 0.1 or any("poorly determined" in w for w in est.warnings_)
    assert abs(est.timeshift_cam_imu_s_ - seq.mount.timeshift_cam_imu_s) < 1e-3


def test_without_fused_orientation():
    seq = sequence(seed=4, duration_s=8.0)
    est = CameraImuCalibrator().fit(truth_poses(seq, 0.05, 3e-4), seq.imu_stamp_ns, seq.gyro,
                                    seq.accel, None)  # fmt: skip
    assert _rot_err_deg(est.R_cam_imu_, seq.mount.R_cam_imu) < 0.1
    assert abs(est.timeshift_cam_imu_s_ - seq.mount.timeshift_cam_imu_s) < 1e-3
    assert "orientation_mae_deg" not in est.residuals_
    assert est.prediction_.quat_meas_xyzw is None


def test_large_time_offset_found_by_correlation():
    seq = sequence(seed=4, duration_s=8.0, timeshift_cam_imu_s=-0.4)
    est = _fit_truth_poses(seq, rot_noise_deg=0.05, pos_noise_m=3e-4)
    assert abs(est.timeshift_cam_imu_s_ + 0.4) < 1e-3
    assert est.initial_["rate_correlation"] > 0.9


def _poses(seq, n):
    p = truth_poses(seq)
    return BoardPoses(p.stamp_ns[:n], p.R_cam_board[:n], p.t_cam_board_m[:n],
                      p.reprojection_px[:n], n, n)  # fmt: skip


@pytest.mark.parametrize(
    ("case", "exc", "match"),
    [
        ("few_poses", CalibrationError, "usable board views"),
        ("few_imu", CalibrationError, "IMU samples"),
        ("other_clock", CalibrationError, "do not overlap|same recording"),
        ("bad_shape", InputError, "shape"),
        ("short_segments", CalibrationError, "no stretch"),
    ],
)
def test_bad_inputs(case, exc, match):
    seq = sequence(seed=4, duration_s=6.0)
    poses, st, g, a = truth_poses(seq), seq.imu_stamp_ns, seq.gyro, seq.accel
    if case == "few_poses":
        poses = _poses(seq, 8)
    elif case == "few_imu":
        st, g, a = st[:20], g[:20], a[:20]
    elif case == "other_clock":
        st = st + 3_600_000_000_000
    elif case == "bad_shape":
        g = g[:, :2]
    elif case == "short_segments":
        keep = np.arange(len(poses)) % 10 == 0  # 3 Hz: every gap > max_gap_s
        poses = BoardPoses(poses.stamp_ns[keep], poses.R_cam_board[keep],
                           poses.t_cam_board_m[keep], poses.reprojection_px[keep],
                           len(poses), len(poses))  # fmt: skip
    with pytest.raises(exc, match=match):
        CameraImuCalibrator(config=CalibrationConfig(min_detections=10)).fit(poses, st, g, a)


def test_config_validation():
    with pytest.raises(ConfigError, match="weights"):
        CalibrationConfig(weights=(1.0, -1.0, 1.0))
    with pytest.raises(ConfigError, match="loss"):
        CalibrationConfig(loss="l7")
    # The dissertation's fixed weights work too.
    seq = sequence(seed=4, duration_s=8.0)
    est = CameraImuCalibrator(config=CalibrationConfig(weights=(0.2, 5.0, 10.0))).fit(
        truth_poses(seq, 0.05, 3e-4), seq.imu_stamp_ns, seq.gyro, seq.accel, seq.quat
    )
    assert _rot_err_deg(est.R_cam_imu_, seq.mount.R_cam_imu) < 0.2
    assert est.weights_ == (0.2, 5.0, 10.0)


def test_pipeline_checks_before_solving(normal_seq, normal_det):
    from dataclasses import replace

    from vdga.calib import BoardDetections

    seq, det = normal_seq, normal_det
    args = (seq.imu_stamp_ns, seq.gyro, seq.accel, seq.quat, seq.target)
    with pytest.raises(CalibrationError, match="no 5x6-corner checkerboard"):
        calibrate_mount(BoardDetections(det.stamp_ns[:0], [], 50, (224, 171)), *args)
    with pytest.raises(CalibrationError, match="only 5 of"):
        calibrate_mount(BoardDetections(det.stamp_ns[:5], det.corners_px[:5], 50, (224, 171)),
                        *args)  # fmt: skip
    with pytest.raises(CalibrationError, match="no IMU samples"):
        calibrate_mount(det, np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), None,
                        seq.target)  # fmt: skip
    with pytest.raises(CalibrationError, match="intrinsics are for 448x342"):
        big = replace(seq.camera, width=448, height=342)
        calibrate_mount(det, *args, camera=big)

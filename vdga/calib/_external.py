"""Camera-IMU calibration from external camera poses (motion capture, ArUco, SLAM)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import CalibrationError, InputError
from vdga.calib._calibrator import CameraImuCalibrator
from vdga.calib._config import CalibrationConfig
from vdga.calib._detect import BoardPoses

__all__ = ["board_poses_from_trajectory", "calibrate_from_poses", "repeatability_over_halves"]


def board_poses_from_trajectory(stamp_ns: np.ndarray, T_world_cam: np.ndarray) -> BoardPoses:
    """External camera poses as the calibrator's board poses (the static world as the board).

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Camera stamps, increasing.
    T_world_cam : ndarray, shape (N, 4, 4)
        Camera poses in a static frame, metres.

    Returns
    -------
    BoardPoses
        With zero reprojection error (there are no images) and every pose accepted.
    """
    stamp = np.asarray(stamp_ns, dtype=np.int64).ravel()
    T = np.asarray(T_world_cam, dtype=np.float64)
    if T.shape != (stamp.size, 4, 4):
        raise InputError(f"T_world_cam must have shape ({stamp.size}, 4, 4), got {T.shape}")
    if stamp.size < 2 or np.any(np.diff(stamp) <= 0):
        raise InputError("pose stamps must increase")
    if not np.isfinite(T).all():
        raise InputError("camera poses must be finite")
    R_wc = Rotation.from_matrix(T[:, :3, :3])
    R_cw = R_wc.inv()
    return BoardPoses(
        stamp_ns=stamp,
        R_cam_board=R_cw,
        t_cam_board_m=-R_cw.apply(T[:, :3, 3]),
        reprojection_px=np.zeros(stamp.size),
        n_views=int(stamp.size),
        n_detected=int(stamp.size),
    )


def calibrate_from_poses(
    stamp_ns: np.ndarray,
    T_world_cam: np.ndarray,
    imu_stamp_ns: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    quat_xyzw: np.ndarray | None = None,
    *,
    config: CalibrationConfig | None = None,
    lever_arm_prior_m: tuple[float, float, float] | None = None,
) -> CameraImuCalibrator:
    """Fit :class:`CameraImuCalibrator` to external camera poses instead of board views.

    Without ``config``, the trajectory's spline knots and the largest gap follow the pose
    rate (knots at least 4 pose intervals apart, gaps up to 3 intervals): the defaults are
    for a 45 fps camera and would fit the noise of a 15 fps pose stream.

    Parameters
    ----------
    stamp_ns, T_world_cam
        See :func:`board_poses_from_trajectory` (camera clock).
    imu_stamp_ns, gyro_rad_s, accel_m_s2, quat_xyzw
        IMU arrays (M,), (M, 3), (M, 3), (M, 4) or None; frame S, IMU clock.
    config : CalibrationConfig, optional
    lever_arm_prior_m : 3 floats, optional

    Returns
    -------
    CameraImuCalibrator
        Fitted (``mount_``, ``timeshift_cam_imu_s_``, ``residuals_``, ``std_`` ...).
    """
    poses = board_poses_from_trajectory(stamp_ns, T_world_cam)
    if config is None:
        dt = float(np.median(np.diff(poses.stamp_ns))) * 1e-9
        base = CalibrationConfig()
        knots = max(base.knot_spacing_s, 4.0 * dt)
        config = replace(
            base,
            knot_spacing_s=knots,
            max_gap_s=max(base.max_gap_s, 3.0 * dt),
            min_segment_s=max(base.min_segment_s, 2.5 * knots),
            min_detections=min(base.min_detections, max(4, len(poses))),
        )
    if len(poses) < config.min_detections:
        raise CalibrationError(f"only {len(poses)} camera poses; need {config.min_detections}")
    est = CameraImuCalibrator(config=config, lever_arm_prior_m=lever_arm_prior_m)
    return est.fit(poses, imu_stamp_ns, gyro_rad_s, accel_m_s2, quat_xyzw)


def repeatability_over_halves(
    stamp_ns: np.ndarray,
    T_world_cam: np.ndarray,
    imu_stamp_ns: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    quat_xyzw: np.ndarray | None = None,
    *,
    config: CalibrationConfig | None = None,
) -> dict:
    """The calibration of each half of the poses (by count) and how far the halves differ.

    Each half is fitted with :func:`calibrate_from_poses` on all IMU samples (the solver uses
    those inside the half's tracked segments).

    Returns
    -------
    dict
        ``halves``: per half its ``R_cam_imu_xyzw``, ``timeshift_cam_imu_s``,
        ``gyro_mae_rad_s``, ``poses``; ``rotation_diff_deg`` (angle between the halves'
        rotations) and ``timeshift_diff_s`` (second minus first).
    """
    stamp = np.asarray(stamp_ns, dtype=np.int64)
    half = stamp.size // 2
    out = []
    fits = []
    for sl in (slice(0, half), slice(half, None)):
        c = calibrate_from_poses(
            stamp[sl], np.asarray(T_world_cam)[sl], imu_stamp_ns, gyro_rad_s, accel_m_s2,
            quat_xyzw, config=config,
        )  # fmt: skip
        fits.append(c)
        out.append({
            "poses": int(stamp[sl].size),
            "R_cam_imu_xyzw": c.R_cam_imu_.as_quat().tolist(),
            "timeshift_cam_imu_s": c.timeshift_cam_imu_s_,
            "gyro_mae_rad_s": c.residuals_["gyro_mae_rad_s"],
        })  # fmt: skip
    return {
        "halves": out,
        "rotation_diff_deg": float(
            np.degrees((fits[0].R_cam_imu_.inv() * fits[1].R_cam_imu_).magnitude())
        ),
        "timeshift_diff_s": fits[1].timeshift_cam_imu_s_ - fits[0].timeshift_cam_imu_s_,
    }

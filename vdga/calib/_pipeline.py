"""The whole calibration of a sequence: detect, (intrinsics), poses, mount."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from vdga._errors import CalibrationError
from vdga.calib._calibrator import CameraImuCalibrator
from vdga.calib._config import CalibrationConfig
from vdga.calib._detect import (
    BoardPoses,
    calibrate_intrinsics,
    detect_checkerboard,
    estimate_board_poses,
)
from vdga.geometry import CheckerboardTarget, MountCalibration, PinholeCamera

__all__ = ["BoardDetections", "MountCalibrationResult", "calibrate_mount", "detect_sequence"]


@dataclass(frozen=True)
class BoardDetections:
    """Checkerboard corners found in a sequence of images.

    Attributes
    ----------
    stamp_ns : ndarray, shape (K,), int64
        Stamps of the frames with a board.
    corners_px : list of K ndarray, each (rows*cols, 2)
        Sub-pixel corners, pixels.
    n_views : int
        Frames examined.
    image_size : tuple (width, height) or None
    """

    stamp_ns: np.ndarray
    corners_px: list[np.ndarray]
    n_views: int
    image_size: tuple[int, int] | None


def detect_sequence(
    frames: Iterable[tuple[int, np.ndarray]],
    target: CheckerboardTarget,
    progress: Callable[[int], None] | None = None,
    *,
    sb_fallback: bool = False,
) -> BoardDetections:
    """Detect the board in every frame of a stream, keeping only the corners (constant memory).

    Parameters
    ----------
    frames : iterable of (stamp_ns, image (H, W) uint8/uint16)
    target : CheckerboardTarget
    progress : callable(n_done), optional
    sb_fallback : bool
        Also try ``cv2.findChessboardCornersSB`` where the classic detector fails.
    """
    stamps: list[int] = []
    corners: list[np.ndarray] = []
    n = 0
    size = None
    for stamp, img in frames:
        n += 1
        size = (int(img.shape[1]), int(img.shape[0]))
        c = detect_checkerboard(img, target, sb_fallback=sb_fallback)
        if c is not None:
            stamps.append(int(stamp))
            corners.append(c)
        if progress is not None:
            progress(n)
    return BoardDetections(np.asarray(stamps, dtype=np.int64), corners, n, size)


@dataclass
class MountCalibrationResult:
    """Everything a calibration run produced.

    Attributes
    ----------
    mount : MountCalibration
    calibrator : CameraImuCalibrator
        The fitted estimator (uncertainties, warnings, residuals, prediction).
    poses : BoardPoses
    camera : PinholeCamera
    intrinsics_source : str
        ``"given"`` or ``"calibrateCamera"``.
    intrinsics_rms_px : float or None
        RMS of ``calibrateCamera`` when the intrinsics were estimated.
    timings_s : dict
        Seconds spent per stage.
    """

    mount: MountCalibration
    calibrator: CameraImuCalibrator
    poses: BoardPoses
    camera: PinholeCamera
    intrinsics_source: str
    intrinsics_rms_px: float | None
    timings_s: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """A JSON-ready summary (parameters, uncertainties, identifiability, residuals)."""
        c = self.calibrator
        R = self.mount.R_cam_imu
        lever = [
            float(v) if ok else "unidentified"
            for v, ok in zip(c.p_cam_imu_m_, c.lever_arm_identified_, strict=True)
        ]
        return {
            "R_cam_imu_xyzw": R.as_quat().tolist(),
            "R_cam_imu_rotvec_deg": np.degrees(R.as_rotvec()).tolist(),
            "T_cam_imu": self.mount.T_cam_imu.tolist(),
            "p_cam_imu_m": lever,
            "lever_arm_identified": [bool(v) for v in c.lever_arm_identified_],
            "timeshift_cam_imu_s": c.timeshift_cam_imu_s_,
            "gyro_bias_rad_s": c.gyro_bias_rad_s_.tolist(),
            "orientation_lag_s": c.orientation_lag_s_,
            "R_world_board_xyzw": c.R_world_board_.as_quat().tolist(),
            "std": c.std_,
            "initial": c.initial_,
            "weights": list(c.weights_),
            "excitation": c.excitation_,
            "residuals": c.residuals_,
            "warnings": list(c.warnings_),
            "camera": {
                "source": self.intrinsics_source,
                "rms_px": self.intrinsics_rms_px,
                "width": self.camera.width,
                "height": self.camera.height,
                "intrinsics": [self.camera.fx, self.camera.fy, self.camera.cx, self.camera.cy],
                "distortion": list(self.camera.dist[:4]),
            },
            "detections": {
                "frames": self.poses.n_views,
                "detected": self.poses.n_detected,
                "accepted": len(self.poses),
                "reprojection_px_median": float(np.median(self.poses.reprojection_px)),
                "reprojection_px_p95": float(np.percentile(self.poses.reprojection_px, 95)),
            },
            "n_imu_used": c.n_imu_used_,
            "timings_s": self.timings_s,
        }


def calibrate_mount(
    detections: BoardDetections,
    imu_stamp_ns: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    quat_xyzw: np.ndarray | None,
    target: CheckerboardTarget,
    *,
    camera: PinholeCamera | None = None,
    config: CalibrationConfig = CalibrationConfig(),  # noqa: B008 (frozen dataclass)
    lever_arm_prior_m: tuple[float, float, float] | None = None,
) -> MountCalibrationResult:
    """From board detections and IMU arrays to a mount (see :class:`CameraImuCalibrator`).

    Parameters
    ----------
    detections : BoardDetections
        From :func:`detect_sequence`.
    imu_stamp_ns, gyro_rad_s, accel_m_s2, quat_xyzw
        IMU arrays (M,), (M, 3), (M, 3), (M, 4) or None; frame S, IMU clock.
    target : CheckerboardTarget
    camera : PinholeCamera, optional
        Intrinsics; without them, ``cv2.calibrateCamera`` estimates them from the views.
    config : CalibrationConfig
    lever_arm_prior_m : 3 floats, optional
        Reported for lever-arm components the motion does not determine.

    Raises
    ------
    CalibrationError
        No board in any frame, too few usable views, too few IMU samples.
    """
    timings: dict[str, float] = {}
    n_det = len(detections.corners_px)
    board = f"{target.cols}x{target.rows}-corner checkerboard"
    if n_det == 0:
        raise CalibrationError(
            f"no {board} found in any of {detections.n_views} intensity frames "
            "(wrong --target, or the board never in view)"
        )
    if n_det < config.min_detections:
        raise CalibrationError(
            f"the {board} was found in only {n_det} of {detections.n_views} frames; "
            f"need at least {config.min_detections}"
        )
    if imu_stamp_ns is None or len(imu_stamp_ns) == 0:
        raise CalibrationError("no IMU samples: a camera-IMU calibration needs the /imu stream")
    if (
        camera is not None
        and detections.image_size is not None
        and detections.image_size != (camera.width, camera.height)
    ):
        raise CalibrationError(
            f"the intrinsics are for {camera.width}x{camera.height} images but the frames are "
            f"{detections.image_size[0]}x{detections.image_size[1]}"
        )
    rms = None
    source = "given"
    t = time.perf_counter()
    if camera is None:
        if detections.image_size is None:
            raise CalibrationError("no image size known for intrinsic calibration")
        camera, rms = calibrate_intrinsics(
            detections.corners_px, target, *detections.image_size,
            max_views=config.intrinsics_views,
        )  # fmt: skip
        source = "calibrateCamera"
        timings["intrinsics"] = time.perf_counter() - t
        t = time.perf_counter()
    poses = estimate_board_poses(
        detections.stamp_ns, detections.corners_px, camera, target,
        n_views=detections.n_views, max_reprojection_px=config.max_reprojection_px,
        outlier_mad=config.outlier_mad,
    )  # fmt: skip
    timings["poses"] = time.perf_counter() - t
    if len(poses) < config.min_detections:
        raise CalibrationError(
            f"only {len(poses)} of {n_det} board detections have a pose with reprojection "
            f"error <= {config.max_reprojection_px} px; need at least {config.min_detections} "
            "(wrong intrinsics?)"
        )
    t = time.perf_counter()
    est = CameraImuCalibrator(config=config, lever_arm_prior_m=lever_arm_prior_m)
    est.fit(poses, imu_stamp_ns, gyro_rad_s, accel_m_s2, quat_xyzw, camera=camera)
    timings["mount"] = time.perf_counter() - t
    return MountCalibrationResult(est.mount_, est, poses, camera, source, rms, timings)

"""Camera-IMU mount calibration from a checkerboard sequence (dissertation 6.4-6.5).

Detection and board poses (:func:`detect_checkerboard`, :func:`estimate_board_poses`,
:func:`calibrate_intrinsics`), a smooth camera trajectory (:class:`CameraTrajectory`), the
mount solver (:class:`CameraImuCalibrator`: closed-form start + robust joint refinement of
eqs. 7.3-7.5, uncertainties, identifiability) and the report (:func:`write_report`). The
accelerometer's bias (and scale) from the unit resting in several orientations:
:class:`AccelBiasCalibrator` (multi-position sphere fit).
"""

from vdga.calib._accel import AccelBiasCalibrator
from vdga.calib._calibrator import (
    CalibrationPrediction,
    CameraImuCalibrator,
    MountCalibrator,
    align_rates,
    estimate_time_offset,
)
from vdga.calib._config import CalibrationConfig
from vdga.calib._detect import (
    BoardPoses,
    calibrate_intrinsics,
    detect_checkerboard,
    estimate_board_poses,
)
from vdga.calib._external import (
    board_poses_from_trajectory,
    calibrate_from_poses,
    repeatability_over_halves,
)
from vdga.calib._pipeline import (
    BoardDetections,
    MountCalibrationResult,
    calibrate_mount,
    detect_sequence,
)
from vdga.calib._report import plot_prediction, write_report
from vdga.calib._trajectory import CameraMotion, CameraTrajectory

__all__ = [
    "AccelBiasCalibrator",
    "BoardDetections",
    "BoardPoses",
    "CalibrationConfig",
    "CalibrationPrediction",
    "CameraImuCalibrator",
    "CameraMotion",
    "CameraTrajectory",
    "MountCalibrationResult",
    "MountCalibrator",
    "align_rates",
    "board_poses_from_trajectory",
    "calibrate_from_poses",
    "calibrate_intrinsics",
    "calibrate_mount",
    "detect_checkerboard",
    "detect_sequence",
    "estimate_board_poses",
    "estimate_time_offset",
    "plot_prediction",
    "repeatability_over_halves",
    "write_report",
]

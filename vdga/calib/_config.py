"""Settings of the camera-IMU calibration (dissertation 6.4 values as defaults)."""

from __future__ import annotations

from dataclasses import dataclass

from vdga._errors import ConfigError

__all__ = ["CalibrationConfig"]


@dataclass(frozen=True)
class CalibrationConfig:
    """Settings of checkerboard detection, the camera trajectory and the mount solver.

    Parameters
    ----------
    max_reprojection_px : float
        A detection whose PnP reprojection RMS exceeds this is rejected (pixels).
    outlier_mad : float
        A detection whose reprojection RMS exceeds the median by more than this many MADs
        (scaled to a standard deviation) is rejected too.
    min_detections : int
        Fewer accepted board views than this is a :class:`~vdga.CalibrationError`.
    intrinsics_views : int
        Views (spread over the sequence) given to ``cv2.calibrateCamera`` when intrinsics
        must be estimated.
    max_gap_s : float
        Camera poses further apart than this split the trajectory into segments; IMU samples
        in the gaps are not used.
    min_segment_s : float
        Shorter segments are dropped (a spline needs a few frames to smooth over).
    knot_spacing_s : float
        Knot spacing of the least-squares quintic splines smoothing the camera poses (the
        dissertation's Savitzky-Golay window spanned 0.2 s).
    lever_arm_rates : {"gyro", "camera"}
        Where the angular velocity and acceleration of the lever-arm terms of eq. 7.5 come
        from: the gyro (smoothed, differentiated; default) or the camera trajectory (noisier:
        its angular acceleration is a second derivative of poses, which biases the lever arm
        toward zero).
    gyro_window_s : float
        Savitzky-Golay window (cubic) for the gyro rates (dissertation: 21 samples at 100 Hz).
    max_timeshift_s : float
        Search range of the time offset, +/- seconds.
    weights : tuple of 3 floats or None
        Weights of the orientation (rad), angular velocity (rad/s) and specific force (m/s^2)
        residuals, eqs. 7.3-7.5. The dissertation used (0.2, 5.0, 10.0). None (default):
        each term is divided by its robust residual scale at the closed-form start, so that
        the weights follow the actual noise (camera-derived acceleration is far noisier
        than the gyro at low resolution), and the orientation term is further multiplied
        by ``orientation_weight``.
    orientation_weight : float
        Extra factor of the orientation term under automatic weights (the weakest term:
        the BNO055 fusion lags and freezes).
    loss, loss_scale : str, float
        Robust loss of ``scipy.optimize.least_squares`` and its ``f_scale`` (weighted units:
        with automatic weights, in robust standard deviations).
    estimate_gyro_bias : bool
        Estimate a constant gyro bias (frame S).
    estimate_orientation_lag : bool
        Estimate the extra delay of the IMU's fused orientation relative to its raw gyro.
    hac_window_s : float
        Window of the Newey-West estimate of the parameter covariance: residuals closer in
        time than this are treated as correlated (camera pose errors vary slowly with the
        pose, so they are correlated over a good part of a second).
    std_scale : float
        Factor applied to the Newey-West standard deviations: on simulated sequences with a
        known mount the errors divided by the raw estimates had an RMS of 1.55 (rotation),
        1.1 (time offset), 1.3 (lever arm), so the reported 1-sigma is scaled by 1.5.
    max_rotation_std_deg : float
        A rotation axis whose 1-sigma uncertainty exceeds this gets a warning (default: a
        third of the 0.1 deg target).
    max_lever_arm_std_m : float
        A lever-arm component whose 1-sigma uncertainty exceeds this is "unidentified": it is
        reported as its prior (0, or the input mount's) instead of a meaningless value
        (default: a third of 5 mm).
    max_timeshift_std_s : float
        A time offset with larger 1-sigma uncertainty gets a warning (a third of 1 ms).
    min_rate_ratio : float
        Warn when the RMS angular rate about one camera axis is below this fraction of the
        largest axis's (weak excitation).
    """

    max_reprojection_px: float = 1.0
    outlier_mad: float = 6.0
    min_detections: int = 30
    intrinsics_views: int = 40
    max_gap_s: float = 0.2
    min_segment_s: float = 1.0
    knot_spacing_s: float = 0.15
    lever_arm_rates: str = "gyro"
    gyro_window_s: float = 0.21
    max_timeshift_s: float = 1.0
    weights: tuple[float, float, float] | None = None
    orientation_weight: float = 0.2
    loss: str = "soft_l1"
    loss_scale: float = 3.0
    estimate_gyro_bias: bool = True
    estimate_orientation_lag: bool = True
    hac_window_s: float = 1.0
    std_scale: float = 1.5
    max_rotation_std_deg: float = 0.033
    max_lever_arm_std_m: float = 0.0017
    max_timeshift_std_s: float = 0.00033
    min_rate_ratio: float = 0.15

    def __post_init__(self) -> None:
        if self.max_reprojection_px <= 0 or self.outlier_mad <= 0:
            raise ConfigError("max_reprojection_px and outlier_mad must be positive")
        if self.min_detections < 4:
            raise ConfigError(f"min_detections must be >= 4, got {self.min_detections}")
        if not (0 < self.knot_spacing_s < self.min_segment_s):
            raise ConfigError("need 0 < knot_spacing_s < min_segment_s")
        if self.max_gap_s <= 0 or self.max_timeshift_s <= 0:
            raise ConfigError("max_gap_s and max_timeshift_s must be positive")
        if self.weights is not None and (
            len(self.weights) != 3 or min(self.weights) < 0 or max(self.weights) <= 0
        ):
            raise ConfigError(f"weights must be three non-negative numbers, got {self.weights}")
        if self.lever_arm_rates not in ("gyro", "camera"):
            raise ConfigError(
                f"lever_arm_rates must be 'gyro' or 'camera', got {self.lever_arm_rates!r}"
            )
        if self.loss not in ("linear", "soft_l1", "huber", "cauchy", "arctan"):
            raise ConfigError(f"unknown loss {self.loss!r}")

"""Depth odometry: KISS-ICP on ToF depth clouds, IMU rotation as the guess, ground map.

Example
-------
>>> from vdga.odometry import KissIcpOdometry
>>> odo = KissIcpOdometry().estimate(stamps_ns, depths_m, camera, R_world_cam)  # doctest: +SKIP
>>> odo.T_world_cam_.shape, odo.ground_map_.shape  # doctest: +SKIP
"""

from vdga.odometry._config import OdometryConfig
from vdga.odometry._eval import relative_pose_error, trajectory_errors
from vdga.odometry._kiss import KissIcpOdometry, OdometryEstimator, depth_to_points

__all__ = [
    "KissIcpOdometry",
    "OdometryConfig",
    "OdometryEstimator",
    "depth_to_points",
    "relative_pose_error",
    "trajectory_errors",
]

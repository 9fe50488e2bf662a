"""Settings of the depth odometry (frozen dataclass, documented defaults)."""

from __future__ import annotations

from dataclasses import dataclass

from vdga._errors import ConfigError

__all__ = ["OdometryConfig"]


@dataclass(frozen=True)
class OdometryConfig:
    """Settings of :class:`vdga.odometry.KissIcpOdometry`.

    The dissertation has no odometry; these values were chosen on the simulated walks of
    ``tools/eval_odometry.py`` (numbers in ``docs/odometry.md``). KISS-ICP's own defaults are
    for 100 m automotive LiDAR; a ToF camera sees 0.1-4 m, so the voxel, the correspondence
    kernel and the map radius are scaled down accordingly.

    Parameters
    ----------
    min_range_m, max_range_m : float
        Keep depth pixels whose z-depth (frame C) lies in this range, metres. The near limit
        drops the user's own shoe, which moves with the camera and pulls ICP toward no motion.
    pixel_stride : int
        Use every ``pixel_stride``-th row and column of the depth image (the 224 x 171 pico
        flex image has ~38k pixels; KISS-ICP's voxel filter makes the rest redundant).
    voxel_m : float
        KISS-ICP's map voxel, metres; frames are downsampled at 0.5x (map update) and 1.5x
        (registration source) of it, as KISS-ICP does.
    max_points_per_voxel : int
        Points kept per map voxel (KISS-ICP's default, 20).
    map_radius_m : float
        Map points farther than this from the current camera are dropped, metres.
    kernel_m : float
        Fixed robust-kernel scale of the point-to-point ICP, metres; correspondences farther
        than ``3 kernel_m`` are ignored. Fixed rather than KISS-ICP's adaptive threshold,
        whose estimate needs tens of frames of steady motion.
    max_iterations : int
        ICP iterations per frame.
    convergence : float
        ICP stops when the update's norm falls below this.
    velocity_damping : float
        The translation guess is the previous position plus ``velocity_damping`` times the
        last frame-to-frame displacement (1: KISS-ICP's constant velocity; 0: no motion).
    use_imu_rotation : bool
        Replace the guess's rotation by the IMU's ``R_WC`` when one is given (IMU-aided).
    fix_imu_rotation : bool
        Keep the IMU rotation after ICP as well (ICP then only moves the camera); otherwise
        ICP refines all six degrees of freedom from the IMU guess.
    point_to_plane : bool
        Refine KISS-ICP's point-to-point result by point-to-plane ICP (Open3D) against the
        same local map. Point-to-point ICP between two samplings of the same pixel grid
        sticks to zero motion along planes (each point finds its own earlier sample); the
        point-to-plane residual has no such pull, so the few non-planar surfaces decide.
    refine_iterations : int
        Gauss-Newton iterations of the point-to-plane refinement.
    point_sigma_m : float
        Scale of the refinement's Cauchy weight on point-to-plane residuals, metres.
    imu_rotation_sigma_deg : float
        Standard deviation of the IMU rotation prior in the refinement, degrees (the
        simulated BNO055 drifts by ~1-4 deg in tilt over 5 s; yaw on a flat floor is
        otherwise unobservable).
    normal_knn : int
        Neighbours of the map's normal estimation (Open3D KNN search).
    ground_map_voxel_m : float
        Voxel of the accumulated ground map, metres.
    ground_every : int
        Run the ground estimator (and add to the ground map) every this many frames.
    max_threads : int
        Threads of KISS-ICP's registration (0: all cores).
    """

    min_range_m: float = 0.15
    max_range_m: float = 3.0
    pixel_stride: int = 2
    voxel_m: float = 0.05
    max_points_per_voxel: int = 20
    map_radius_m: float = 6.0
    kernel_m: float = 0.1
    max_iterations: int = 50
    convergence: float = 1e-4
    velocity_damping: float = 1.0
    use_imu_rotation: bool = True
    fix_imu_rotation: bool = False
    point_to_plane: bool = True
    refine_iterations: int = 10
    point_sigma_m: float = 0.01
    imu_rotation_sigma_deg: float = 2.0
    normal_knn: int = 12
    ground_map_voxel_m: float = 0.03
    ground_every: int = 1
    max_threads: int = 1

    def __post_init__(self) -> None:
        positive = ("max_range_m", "voxel_m", "map_radius_m", "kernel_m", "convergence",
                    "ground_map_voxel_m", "point_sigma_m", "imu_rotation_sigma_deg")  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 < v < float("inf")):
                raise ConfigError(f"odometry.{name} must be a positive finite number, got {v!r}")
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise ConfigError(
                f"odometry.min_range_m must be in [0, max_range_m), got {self.min_range_m!r}"
            )
        ints = {"pixel_stride": 1, "max_points_per_voxel": 1, "max_iterations": 1,
                "ground_every": 1, "max_threads": 0, "refine_iterations": 1, "normal_knn": 3}  # fmt: skip
        for name, lo in ints.items():
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ConfigError(f"odometry.{name} must be an integer >= {lo}, got {v!r}")
        if not 0.0 <= self.velocity_damping <= 1.0:
            raise ConfigError(
                f"odometry.velocity_damping must be in [0, 1], got {self.velocity_damping!r}"
            )

"""Walk and sensor simulator with ground truth (terrain meshes, ToF depth, IMU, heel FSR).

``simulate_walk(path, WalkConfig(terrain="hallway", seed=1))`` writes a recording in the
device's format (DESIGN.md) with the truth on ``/truth/...`` topics and the true mount as
``<stem>.mount.yaml``. The pieces are reusable: :class:`WalkSimulator` yields the same data
window by window in memory, :func:`render_depth` / :class:`DepthRenderer` ray-cast ToF depth
of any mesh. ``simulate_calibration`` (the calibration area's module) simulates a hand-held
checkerboard sequence; ``simulate_static_poses`` the unit resting in several orientations
(the accelerometer-bias calibration's input).

A population of people (:func:`draw_subject`, :func:`subject_walk_config`,
:func:`population_walk_configs`) varies gait, shank, how the unit is worn (each donning),
the IMU's errors, the FSR's dynamics and the depth noise; :func:`simulate_imu_walk` gives a
walk's IMU, FSR and truth in memory without rendering depth.
"""

from vdga.sim._calibration import CalibrationSimConfig, CalibrationSimResult, simulate_calibration
from vdga.sim._config import (
    DepthSimConfig,
    FootConfig,
    FsrSimConfig,
    GaitConfig,
    ImuSimConfig,
    MountSimConfig,
    TerrainConfig,
    WalkConfig,
    parse_terrain,
)
from vdga.sim._depth import DepthRenderer, RenderedFrame, render_depth
from vdga.sim._population import (
    GROUPS,
    Donning,
    SubjectParams,
    draw_donning,
    draw_subject,
    population_ranges,
    population_walk_configs,
    subject_walk_config,
)
from vdga.sim._sensors import FsrModel, ImuModel, mount_calibration, specific_force
from vdga.sim._static import (
    StaticPosesConfig,
    StaticPosesResult,
    StaticPosesSequence,
    make_static_poses,
    pose_directions,
    simulate_static_poses,
)
from vdga.sim._template import (
    REAL_ACCEL_STATS,
    REAL_GYRO_PROFILE_RAD_S,
    REAL_GYRO_STATS,
    REAL_PROFILE_CADENCE_HZ,
    cycle_profile,
    shank_template,
)
from vdga.sim._terrain import MeshPart, Terrain, WalkPath, box_mesh, make_terrain
from vdga.sim._walk import (
    SimImuWalk,
    SimWalkResult,
    SimWindow,
    WalkSimulator,
    mount_path_for,
    simulate_imu_walk,
    simulate_walk,
)

__all__ = [
    "GROUPS",
    "REAL_ACCEL_STATS",
    "REAL_GYRO_PROFILE_RAD_S",
    "REAL_GYRO_STATS",
    "REAL_PROFILE_CADENCE_HZ",
    "CalibrationSimConfig",
    "CalibrationSimResult",
    "DepthRenderer",
    "DepthSimConfig",
    "Donning",
    "FootConfig",
    "FsrModel",
    "FsrSimConfig",
    "GaitConfig",
    "ImuModel",
    "ImuSimConfig",
    "MeshPart",
    "MountSimConfig",
    "RenderedFrame",
    "SimImuWalk",
    "SimWalkResult",
    "SimWindow",
    "StaticPosesConfig",
    "StaticPosesResult",
    "StaticPosesSequence",
    "SubjectParams",
    "Terrain",
    "TerrainConfig",
    "WalkConfig",
    "WalkPath",
    "WalkSimulator",
    "box_mesh",
    "cycle_profile",
    "draw_donning",
    "draw_subject",
    "make_static_poses",
    "make_terrain",
    "mount_calibration",
    "mount_path_for",
    "parse_terrain",
    "population_ranges",
    "population_walk_configs",
    "pose_directions",
    "render_depth",
    "shank_template",
    "simulate_calibration",
    "simulate_imu_walk",
    "simulate_static_poses",
    "simulate_walk",
    "specific_force",
    "subject_walk_config",
]

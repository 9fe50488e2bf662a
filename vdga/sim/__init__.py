"""Walk and sensor simulator with ground truth (terrain meshes, ToF depth, IMU, heel FSR).

``simulate_walk(path, WalkConfig(terrain="hallway", seed=1))`` writes a recording in the
device's format (DESIGN.md) with the truth on ``/truth/...`` topics and the true mount as
``<stem>.mount.yaml``. The pieces are reusable: :class:`WalkSimulator` yields the same data
window by window in memory, :func:`render_depth` / :class:`DepthRenderer` ray-cast ToF depth
of any mesh. ``simulate_calibration`` (the calibration area's module) simulates a hand-held
checkerboard sequence; ``simulate_static_poses`` the unit resting in several orientations
(the accelerometer-bias calibration's input).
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
from vdga.sim._walk import SimWalkResult, SimWindow, WalkSimulator, mount_path_for, simulate_walk

__all__ = [
    "REAL_ACCEL_STATS",
    "REAL_GYRO_PROFILE_RAD_S",
    "REAL_GYRO_STATS",
    "REAL_PROFILE_CADENCE_HZ",
    "CalibrationSimConfig",
    "CalibrationSimResult",
    "DepthRenderer",
    "DepthSimConfig",
    "FootConfig",
    "FsrModel",
    "FsrSimConfig",
    "GaitConfig",
    "ImuModel",
    "ImuSimConfig",
    "MeshPart",
    "MountSimConfig",
    "RenderedFrame",
    "SimWalkResult",
    "SimWindow",
    "StaticPosesConfig",
    "StaticPosesResult",
    "StaticPosesSequence",
    "Terrain",
    "TerrainConfig",
    "WalkConfig",
    "WalkPath",
    "WalkSimulator",
    "box_mesh",
    "cycle_profile",
    "make_static_poses",
    "make_terrain",
    "mount_calibration",
    "mount_path_for",
    "parse_terrain",
    "pose_directions",
    "render_depth",
    "shank_template",
    "simulate_calibration",
    "simulate_static_poses",
    "simulate_walk",
    "specific_force",
]

"""Ground plane from depth: crop, voxel grid, normals, normal-constrained RANSAC (ch. 7.2.1).

Example
-------
>>> from vdga.ground import NormalRansacGround
>>> est = NormalRansacGround(random_state=0).estimate(depth_m, camera, gravity_c=g_c)  # doctest: +SKIP
>>> est.plane_.status, est.plane_.normal_c, est.plane_.height_m  # doctest: +SKIP

:class:`GroundPass` is the per-frame ground of a stream of depth frames with the world frame
from the IMU (every command's ground loop).
"""

from vdga.ground._config import GroundConfig
from vdga.ground._estimator import GroundEstimator, NormalRansacGround
from vdga.ground._pass import STATUS_CODES, FrameColumns, GroundPass, GroundRow
from vdga.ground._plane import PlaneEstimate, inclinations_deg, plane_to_world
from vdga.ground._synthetic import Box, Scene, camera_looking_down, render_depth_scene

__all__ = [
    "STATUS_CODES",
    "Box",
    "FrameColumns",
    "GroundConfig",
    "GroundEstimator",
    "GroundPass",
    "GroundRow",
    "NormalRansacGround",
    "PlaneEstimate",
    "Scene",
    "camera_looking_down",
    "inclinations_deg",
    "plane_to_world",
    "render_depth_scene",
]

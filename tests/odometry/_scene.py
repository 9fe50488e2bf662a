"""A small synthetic scene with known camera motion: a floor and boxes, rendered depth."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def structured_scene():
    """Floor (top at z = 0) with three boxes and a wall: every direction is constrained."""
    from vdga.sim import MeshPart, box_mesh

    parts = [
        box_mesh((8.0, 6.0, 0.1), origin_m=(-2.0, -3.0, -0.1)),  # floor
        box_mesh((0.4, 0.3, 0.25), origin_m=(1.2, 0.2, 0.0)),
        box_mesh((0.3, 0.5, 0.4), origin_m=(1.6, -0.7, 0.0)),
        box_mesh((0.2, 0.2, 0.15), origin_m=(0.8, -0.35, 0.0)),
        box_mesh((0.1, 6.0, 1.0), origin_m=(2.6, -3.0, 0.0)),  # wall ahead
    ]
    return MeshPart.concat(parts)


def camera_path(n: int = 30, step_m: float = 0.02, seed: int = 0):
    """Camera 0.5 m above the floor looking ahead and 40 deg down, moving along +x.

    Returns T_world_cam (n, 4, 4): forward steps of ``step_m`` with a small lateral sway and
    a pitch/yaw wobble of a few degrees (rotation known exactly).
    """
    rng = np.random.default_rng(seed)
    # Optical frame looking along +x of W: z_C = +x_W, x_C = -y_W, y_C = -z_W; then pitch down.
    R0 = Rotation.from_matrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]))
    k = np.arange(n)
    wobble = np.stack(
        [np.zeros(n), 3.0 * np.sin(0.3 * k), 4.0 * np.sin(0.2 * k + 1.0)], axis=1
    )  # deg about W x, y, z
    T = np.tile(np.eye(4), (n, 1, 1))
    for i in range(n):
        R_pitch = Rotation.from_euler("y", 40.0 + wobble[i, 1], degrees=True)
        R_yaw = Rotation.from_euler("z", wobble[i, 2], degrees=True)
        T[i, :3, :3] = (R_yaw * R_pitch * R0).as_matrix()
        T[i, :3, 3] = [step_m * i, 0.03 * np.sin(0.25 * i), 0.5 + 0.005 * rng.standard_normal()]
    return T


def render(n: int = 30, step_m: float = 0.02):
    """Depth frames (n, H, W), camera, stamps (n,) ns and the true poses (n, 4, 4)."""
    from vdga.geometry import PinholeCamera
    from vdga.sim import DepthRenderer

    camera = PinholeCamera.from_fov(112, 86, 62.0, 45.0)
    mesh = structured_scene()
    T = camera_path(n, step_m)
    renderer = DepthRenderer(camera, mesh, None)
    rng = np.random.default_rng(3)
    depths = np.stack([renderer.render(T[i], None, rng, True).depth_m for i in range(n)])
    stamps = (np.arange(n) * (1e9 / 45)).astype(np.int64) + 10**9
    return depths, camera, stamps, T

"""Analytic depth images of planes and boxes, for tests, benchmarks and evaluation.

Not a simulator (that is :mod:`vdga.sim`): a small ray caster with exact truth, so that the
ground estimator can be tested against a plane of known normal and height without any other
part of vdga.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.geometry import PinholeCamera

__all__ = ["Box", "Scene", "camera_looking_down", "render_depth_scene", "stairs_scene"]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the world frame W, corners in metres, shape (3,) each."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass(frozen=True)
class Scene:
    """Infinite planes and boxes in the world frame W (z up).

    Parameters
    ----------
    floor_normal_w : tuple of float
        Unit up normal of the floor plane through the world origin, shape (3,).
    boxes : tuple of Box
        Obstacles (and the foot), axis-aligned in W.
    """

    floor_normal_w: tuple[float, float, float] = (0.0, 0.0, 1.0)
    floor: bool = True
    boxes: tuple[Box, ...] = field(default_factory=tuple)


def camera_looking_down(
    height_m: float, pitch_deg: float, roll_deg: float = 0.0, yaw_deg: float = 0.0
) -> np.ndarray:
    """``T_world_cam`` (4, 4) of a camera at ``height_m`` above the origin.

    ``pitch_deg`` is the angle of the optical axis below the horizontal (90 = straight down);
    the camera's x axis stays horizontal for ``roll_deg = 0``. The optical axis points along
    world +y (rotated by ``yaw_deg`` about z).
    """
    # Optical frame looking along +y, level: x_C = +x_W, y_C = -z_W, z_C = +y_W.
    R_level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    R = (
        Rotation.from_euler("z", yaw_deg, degrees=True)
        * Rotation.from_matrix(R_level)
        * Rotation.from_euler("x", -pitch_deg, degrees=True)
        * Rotation.from_euler("z", roll_deg, degrees=True)
    )
    T = np.eye(4)
    T[:3, :3] = R.as_matrix()
    T[2, 3] = height_m
    return T


def stairs_scene(
    rise_m: float = 0.17, run_m: float = 0.28, n_steps: int = 6, y0_m: float = 0.35
) -> Scene:
    """A staircase going up along +y: step k occupies y in [y0 + k run, ...) at height (k+1) rise."""
    boxes = tuple(
        Box((-2.0, y0_m + k * run_m, -0.01), (2.0, 20.0, (k + 1) * rise_m)) for k in range(n_steps)
    )
    return Scene(boxes=boxes)


def render_depth_scene(
    camera: PinholeCamera,
    T_world_cam: np.ndarray,
    scene: Scene,
    *,
    noise_m: float = 0.0,
    noise_quadratic: float = 0.0,
    dropout: float = 0.0,
    max_range_m: float = 8.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Z-depth image (H, W) float32 in metres of ``scene`` seen by ``camera`` (NaN = no return).

    Parameters
    ----------
    camera : PinholeCamera
        Intrinsics (distortion handled through its cached rays).
    T_world_cam : ndarray, shape (4, 4)
        Camera pose in W.
    noise_m, noise_quadratic : float
        Depth noise standard deviation ``noise_m + noise_quadratic * z**2`` (metres).
    dropout : float
        Fraction of pixels randomly set invalid.
    max_range_m : float
        Returns beyond this z-depth are invalid.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    rays_c = camera.rays.reshape(-1, 3).astype(np.float64)
    R = np.asarray(T_world_cam)[:3, :3]
    o = np.asarray(T_world_cam)[:3, 3]
    d_w = rays_c @ R.T  # (P, 3): a step of 1 along d_w is a step of 1 in z-depth
    t = np.full(len(d_w), np.inf)
    if scene.floor:
        n = np.asarray(scene.floor_normal_w, dtype=float)
        n = n / np.linalg.norm(n)
        denom = d_w @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            tp = -(o @ n) / denom
        t = np.where((tp > 0) & np.isfinite(tp), tp, t)
    for box in scene.boxes:
        lo = np.asarray(box.lo, dtype=float)
        hi = np.asarray(box.hi, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d_w
            t1 = (lo - o) * inv
            t2 = (hi - o) * inv
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmax > 0)
        tb = np.where(tmin > 0, tmin, np.inf)
        t = np.where(hit & (tb < t), tb, t)
    z = t.reshape(camera.height, camera.width)
    if noise_m > 0 or noise_quadratic > 0:
        finite = np.isfinite(z)
        sigma = noise_m + noise_quadratic * np.where(finite, z, 0.0) ** 2
        z = z + rng.standard_normal(z.shape) * sigma
    z = np.where((z > 0) & (z <= max_range_m), z, np.nan)
    if dropout > 0:
        z[rng.random(z.shape) < dropout] = np.nan
    return z.astype(np.float32)

"""Analytic test scenes with known ground truth (shared by the ground tests)."""

from __future__ import annotations

import numpy as np

from vdga.geometry import PinholeCamera
from vdga.ground._synthetic import Box, Scene, camera_looking_down, render_depth_scene

PICO = PinholeCamera.from_fov(224, 171, 62.0, 45.0)
PICO_DISTORTED = PinholeCamera(
    224, 171, 190.0, 190.0, 111.2, 86.1, (-0.12, 0.03, 0.001, -0.0005, 0.0)
)


def frame(camera, T, scene, seed=0, noise=0.003, quad=0.01, dropout=0.02):
    """Depth (float32, NaN invalid), true camera-frame normal, true height, gravity in C."""
    z = render_depth_scene(
        camera, T, scene, noise_m=noise, noise_quadratic=quad, dropout=dropout,
        rng=np.random.default_rng(seed),
    )  # fmt: skip
    n_w = np.asarray(scene.floor_normal_w, dtype=float)
    n_w = n_w / np.linalg.norm(n_w)
    R = T[:3, :3]
    n_c = R.T @ n_w
    h = float(T[:3, 3] @ n_w)
    g_c = R.T @ np.array([0.0, 0.0, -1.0])
    return z, n_c, h, g_c


def angle_deg(a, b):
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


def ramp(deg):
    a = np.radians(deg)
    return Scene(floor_normal_w=(0.0, -np.sin(a), np.cos(a)))


def clutter(rng):
    boxes = [Box((-0.06, -0.12, 0.0), (0.06, 0.15, 0.09))]  # the foot, in view below the camera
    for _ in range(4):
        c = rng.uniform([-0.5, 0.2], [0.5, 1.0])
        s = rng.uniform(0.05, 0.2, 2)
        boxes.append(
            Box((c[0] - s[0], c[1] - s[1], 0.0), (c[0] + s[0], c[1] + s[1], rng.uniform(0.03, 0.3)))
        )
    return Scene(boxes=tuple(boxes))


def random_pose(rng):
    return camera_looking_down(
        rng.uniform(0.25, 0.5), rng.uniform(25, 75), roll_deg=rng.uniform(-8, 8)
    )

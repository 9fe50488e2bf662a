"""Depth rendering: analytic depth of known planes, noise statistics, dropouts, flying
pixels, range limits, the shoe in view."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga.geometry import PinholeCamera
from vdga.sim import DepthRenderer, DepthSimConfig, MeshPart, box_mesh, render_depth


def _floor(half: float = 20.0) -> MeshPart:
    v = np.array(
        [[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], np.float32
    )
    t = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    return MeshPart(v, t, np.full(2, 0.6, np.float32), np.zeros(2, np.int32))


def _pose_looking_down(height: float, pitch_deg: float) -> np.ndarray:
    """Camera at (0, 0, height) looking along +x, pitched down by pitch_deg (optical frame)."""
    base = np.array(
        [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float
    )  # columns: x_C=-y_W, y_C=-z_W, z_C=x_W
    R = Rotation.from_euler("y", pitch_deg, degrees=True).as_matrix() @ base
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = (0.0, 0.0, height)
    return T


CAM = PinholeCamera.from_fov(224, 171, 62.0, 45.0)
#: Only random noise (no systematic errors), to compare statistics with settings.
RANDOM_ONLY = {"fixed_pattern_sd_m": 0.0, "wiggle_amplitude_m": 0.0, "multipath_bias_m": 0.0}


@pytest.mark.parametrize(("height", "pitch"), [(0.4, 30.0), (0.5, 60.0), (0.3, 89.0)])
def test_rendered_depth_of_a_plane_is_analytic(height, pitch):
    T = _pose_looking_down(height, pitch)
    fr = render_depth(CAM, _floor(), T, noise=False)
    rays = CAM.rays.reshape(-1, 3).astype(float)
    d_w = rays @ T[:3, :3].T
    # Plane z = 0: t = -o_z / d_z; t is the z-depth because the rays have z = 1 in C.
    with np.errstate(divide="ignore"):
        t = np.where(d_w[:, 2] < 0, -height / d_w[:, 2], np.inf).reshape(CAM.height, CAM.width)
    in_range = np.isfinite(t) & (t * np.linalg.norm(CAM.rays, axis=2) <= 4.0)
    assert in_range.mean() > 0.3
    np.testing.assert_allclose(fr.true_depth_m[in_range], t[in_range], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(fr.depth_m[in_range], t[in_range], rtol=1e-5, atol=1e-5)
    assert np.all(np.isnan(fr.depth_m[~in_range]))
    # The floor's pixels carry its plane id; the sky none.
    assert np.all(fr.plane_id[in_range] == 0)
    # Amplitude falls with range.
    near, far = fr.intensity[-1, CAM.width // 2], fr.intensity[in_range].min()
    assert near > far


def test_depth_noise_matches_its_model():
    cfg = DepthSimConfig(
        noise_sigma0_m=0.004,
        noise_sigma_per_m2=0.003,
        dropout_prob=0.0,
        flying_pixel_prob=0.0,
        **RANDOM_ONLY,
    )
    T = _pose_looking_down(0.8, 89.9)  # nearly normal incidence
    ren = DepthRenderer(CAM, _floor(), None, cfg)
    rng = np.random.default_rng(0)
    res = []
    for _ in range(20):
        fr = ren.render(T, None, rng)
        res.append(fr.depth_m - fr.true_depth_m)
    res = np.stack(res)
    # Radial noise: sigma(r) / sqrt(cos); compare in the image centre (r ~ 0.8 m, cos ~ 1).
    c = res[:, 75:95, 100:124].ravel() * 1.0
    r = 0.8
    expected = 0.004 + 0.003 * r**2  # along the central ray z-depth = range
    assert np.std(c) == pytest.approx(expected, rel=0.08)
    assert abs(np.mean(c)) < 0.1 * expected


def test_dropouts_and_range_limits():
    cfg = DepthSimConfig(dropout_prob=0.05, flying_pixel_prob=0.0, min_range_m=0.1, max_range_m=1.0)
    T = _pose_looking_down(0.5, 40.0)
    ren = DepthRenderer(CAM, _floor(), None, cfg)
    fr = ren.render(T, None, np.random.default_rng(1))
    r_true = fr.true_depth_m * np.linalg.norm(CAM.rays, axis=2)
    inside = np.isfinite(r_true) & (r_true < 0.97)
    # ~5 % of the in-range pixels drop out; beyond the range limit everything is invalid.
    drop = np.isnan(fr.depth_m[inside]).mean()
    assert 0.035 < drop < 0.065
    assert np.all(np.isnan(fr.depth_m[r_true > 1.03]))


def test_flying_pixels_lie_between_foreground_and_background():
    box = box_mesh((0.2, 0.2, 0.3), None, 0.5, origin_m=(0.5, -0.1, 0.0))
    scene = MeshPart.concat([_floor(), box])
    T = _pose_looking_down(0.5, 35.0)
    cfg = DepthSimConfig(
        flying_pixel_prob=1.0,
        dropout_prob=0.0,
        noise_sigma0_m=0.0,
        noise_sigma_per_m2=0.0,
        **RANDOM_ONLY,
    )
    fr = DepthRenderer(CAM, scene, None, cfg).render(T, None, np.random.default_rng(2))
    z = fr.true_depth_m
    moved = np.isfinite(fr.depth_m) & np.isfinite(z) & (np.abs(fr.depth_m - z) > 1e-4)
    assert moved.sum() > 20  # the box's silhouette has flying pixels
    # Each lies between its own depth and a neighbour's: not in front of the nearest surface.
    pad = np.pad(np.where(np.isfinite(z), z, 8.0), 1, mode="edge")
    lo = np.minimum.reduce([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:], z])
    hi = np.maximum.reduce([pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:], z])
    assert np.all(fr.depth_m[moved] >= lo[moved] - 1e-5)
    assert np.all(fr.depth_m[moved] <= hi[moved] + 1e-5)
    # Away from edges the ideal-noise depth is exact.
    np.testing.assert_allclose(
        fr.depth_m[~moved & np.isfinite(fr.depth_m)], z[~moved & np.isfinite(fr.depth_m)], atol=1e-5
    )


def test_moving_mesh_occludes_and_is_not_ground():
    shoe = box_mesh((0.27, 0.1, 0.09), None, 0.25, origin_m=(-0.02, -0.05, 0.0))
    T = _pose_looking_down(0.4, 60.0)
    T_foot = np.eye(4)
    T_foot[:3, 3] = (0.25, 0.0, 0.0)
    ren = DepthRenderer(CAM, _floor(), shoe, DepthSimConfig())
    with_shoe = ren.render(T, T_foot, noise=False)
    without = ren.render(T, None, noise=False)
    on_shoe = with_shoe.true_depth_m < without.true_depth_m - 1e-3
    assert on_shoe.sum() > 100
    assert np.all(with_shoe.plane_id[on_shoe] == -1)
    # The shoe's top (z = 0.09) seen along each ray: depth = t where o_z + t d_z = 0.09.
    d_w = CAM.rays.reshape(-1, 3) @ T[:3, :3].T
    t_top = ((0.09 - 0.4) / d_w[:, 2]).reshape(CAM.height, CAM.width)
    top = on_shoe & (np.abs(with_shoe.true_depth_m - t_top) < 1e-4)
    assert top.sum() > 50


def test_systematic_errors_fixed_pattern_and_wiggling():
    """Fixed-pattern offsets repeat frame after frame; wiggling follows the range."""
    base = {"dropout_prob": 0.0, "flying_pixel_prob": 0.0, "multipath_bias_m": 0.0}
    T = _pose_looking_down(0.8, 89.9)
    fpn = DepthSimConfig(noise_sigma0_m=0.002, noise_sigma_per_m2=0.0, fixed_pattern_sd_m=0.003,
                         wiggle_amplitude_m=0.0, **base)  # fmt: skip
    ren = DepthRenderer(CAM, _floor(), None, fpn, seed=4)
    rng = np.random.default_rng(0)
    res = np.stack(
        [(lambda f: f.depth_m - f.true_depth_m)(ren.render(T, None, rng)) for _ in range(16)]
    )
    centre = res[:, 60:110, 80:144]  # near-normal incidence: range ~ z-depth
    per_pixel = centre.mean(axis=0)
    # Temporal mean keeps the fixed pattern (sd 3 mm) and averages the 2 mm noise by 1/4.
    assert np.std(per_pixel) == pytest.approx(np.sqrt(0.003**2 + 0.002**2 / 16), rel=0.1)
    # A second camera (seed) has another pattern.
    other = DepthRenderer(CAM, _floor(), None, fpn, seed=5).render(T, None, rng)
    assert (
        abs(
            np.corrcoef(
                per_pixel.ravel(), (other.depth_m - other.true_depth_m)[60:110, 80:144].ravel()
            )[0, 1]
        )
        < 0.2
    )
    # Wiggling: the mean error of a tilted floor follows A sin(2 pi r / period).
    wig = DepthSimConfig(noise_sigma0_m=0.0, noise_sigma_per_m2=0.0, fixed_pattern_sd_m=0.0,
                         wiggle_amplitude_m=0.004, wiggle_period_m=0.5, **base)  # fmt: skip
    fr = DepthRenderer(CAM, _floor(), None, wig).render(_pose_looking_down(0.5, 30.0), None, rng)
    ok = np.isfinite(fr.depth_m)
    norm = np.linalg.norm(CAM.rays, axis=2)
    r = (fr.true_depth_m * norm)[ok]
    dr = ((fr.depth_m - fr.true_depth_m) * norm)[ok]
    np.testing.assert_allclose(dr, 0.004 * np.sin(2 * np.pi * r / 0.5), atol=2e-5)

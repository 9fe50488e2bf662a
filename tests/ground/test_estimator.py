"""NormalRansacGround against analytic depth images of known planes."""

from __future__ import annotations

import numpy as np
import pytest

from tests._contract import EstimatorContract
from tests.ground._scenes import PICO, PICO_DISTORTED, angle_deg, clutter, frame, ramp, random_pose
from vdga._errors import ConfigError, InputError
from vdga.conventions import FrameStatus
from vdga.geometry import PinholeCamera
from vdga.ground import GroundConfig, NormalRansacGround
from vdga.ground._synthetic import Box, Scene, camera_looking_down, stairs_scene


class TestContract(EstimatorContract):
    estimator_class = NormalRansacGround

    def run_action(self, est):
        z, *_ = frame(PICO, camera_looking_down(0.4, 45), Scene())
        return est.estimate(z, PICO)


@pytest.mark.parametrize("camera", [PICO, PICO_DISTORTED], ids=["pinhole", "distorted"])
@pytest.mark.parametrize(
    "scene", [Scene(), ramp(6.0), ramp(-10.0)], ids=["level", "ramp6", "ramp-10"]
)
def test_plane_matches_truth(camera, scene):
    rng = np.random.default_rng(3)
    est = NormalRansacGround(random_state=0)
    for k in range(6):
        T = random_pose(rng)
        z, n_c, h, g_c = frame(camera, T, scene, seed=k)
        p = est.estimate(z, camera, gravity_c=g_c).plane_
        assert p.status == FrameStatus.OK, p.reason
        assert angle_deg(p.normal_c, n_c) < 0.3
        assert abs(p.height_m - h) < 0.004
        # Convention: n_C . x + h = 0 on the plane, n toward the camera, h >= 0.
        assert p.height_m > 0 and p.normal_c @ (
            -p.height_m * p.normal_c
        ) + p.height_m == pytest.approx(0)
        pts = est.points_c_[est.inlier_mask_]
        assert np.abs(pts @ n_c + h).max() < 0.02
        assert 0 < p.quality <= 1 and p.inliers == est.inlier_mask_.sum()


def test_clutter_and_foot_do_not_bias_the_floor():
    rng = np.random.default_rng(5)
    errs, herrs = [], []
    for k in range(12):
        T = random_pose(rng)
        z, n_c, h, g_c = frame(PICO, T, clutter(rng), seed=k)
        p = NormalRansacGround(random_state=k).estimate(z, PICO, gravity_c=g_c).plane_
        assert p.ok, p.reason
        errs.append(angle_deg(p.normal_c, n_c))
        herrs.append(abs(p.height_m - h))
    assert np.median(errs) < 0.3 and np.max(errs) < 1.0
    assert np.median(herrs) < 0.003


def test_stairs_give_one_horizontal_tread():
    rng = np.random.default_rng(8)
    rise = 0.17
    for k in range(8):
        T = camera_looking_down(rng.uniform(0.3, 0.5), rng.uniform(20, 60))
        scene = stairs_scene(rise_m=rise, y0_m=rng.uniform(0.0, 0.5))
        z, n_c, _, g_c = frame(PICO, T, scene, seed=k)
        p = NormalRansacGround(random_state=k).estimate(z, PICO, gravity_c=g_c).plane_
        assert p.ok
        # Horizontal (not the ~31 deg slope across the step noses) ...
        assert angle_deg(p.normal_c, n_c) < 1.5
        # ... and at the height of one tread (or the floor): camera z minus a multiple of rise.
        tread = (T[2, 3] - p.height_m) / rise
        assert abs(tread - round(tread)) < 0.05


def test_wall_only_is_no_plane_with_gravity_prior():
    T = camera_looking_down(0.45, 0.0)  # looking straight ahead
    wall = Scene(floor=True, boxes=(Box((-3, 0.5, -0.1), (3, 0.6, 3)),))
    z, _, _, g_c = frame(PICO, T, wall)
    est = NormalRansacGround(random_state=0)
    p = est.estimate(z, PICO, gravity_c=g_c).plane_
    assert p.status == FrameStatus.NO_PLANE and p.inliers == 0 and p.inlier_ratio == 0
    assert len(est.points_c_) > 100 and not est.inlier_mask_.any()
    # Without the prior the wall is a good plane: that is what the prior is for.
    p = est.estimate(z, PICO).plane_
    assert p.ok and angle_deg(p.normal_c, [0, 0, -1]) < 1.0


def test_floor_beyond_crop_is_no_plane():
    T = camera_looking_down(1.3, 20.0)  # floor at >= 1.3 m: outside the 1 m crop
    z, *_ = frame(PICO, T, Scene(), quad=0.002)
    assert np.isfinite(z).mean() > 0.5
    p = NormalRansacGround(random_state=0).estimate(z, PICO).plane_
    assert p.status == FrameStatus.NO_PLANE and np.all(np.isnan(p.normal_c))
    # ... and found with a longer crop.
    p = NormalRansacGround(random_state=0, config=GroundConfig(crop_m=4.0)).estimate(z, PICO).plane_
    assert p.ok and abs(p.height_m - 1.3) < 0.02


def test_uint16_millimetres_equal_float_metres():
    T = camera_looking_down(0.4, 50.0)
    z, n_c, _h, _ = frame(PICO, T, Scene(), noise=0.0, quad=0.0, dropout=0.0)
    mm = np.nan_to_num(np.round(z * 1000.0), nan=0.0).astype(np.uint16)
    a = NormalRansacGround(random_state=0).estimate(mm, PICO).plane_
    b = NormalRansacGround(random_state=0).estimate(mm.astype(np.float32) / 1000.0, PICO).plane_
    assert a.ok and b.ok
    assert angle_deg(a.normal_c, b.normal_c) < 1e-3 and a.height_m == pytest.approx(
        b.height_m, abs=1e-5
    )
    assert angle_deg(a.normal_c, n_c) < 0.1


def test_same_seed_same_result_and_state_reset():
    T = camera_looking_down(0.4, 45.0)
    z, *_ = frame(PICO, T, clutter(np.random.default_rng(1)))
    a = NormalRansacGround(random_state=4).estimate(z, PICO).plane_
    b = NormalRansacGround(random_state=4).estimate(z, PICO).plane_
    np.testing.assert_array_equal(a.normal_c, b.normal_c)
    est = NormalRansacGround(random_state=4).estimate(z, PICO)
    assert est._prev is not None and est.reset()._prev is None


def test_pcl_rule_and_dissertation_preset_find_the_floor():
    T = camera_looking_down(0.4, 45.0)
    z, n_c, h, _ = frame(PICO, T, Scene())
    for cfg in (GroundConfig(inlier_rule="pcl"), GroundConfig.dissertation()):
        p = NormalRansacGround(config=cfg, random_state=0).estimate(z, PICO).plane_
        assert p.ok and angle_deg(p.normal_c, n_c) < 0.3 and abs(p.height_m - h) < 0.004
    assert GroundConfig.dissertation().normal_radius_m == 0.1
    assert GroundConfig.dissertation().distance_threshold_m == 0.05


_BAD = {
    "all_zero": np.zeros((171, 224), np.float32),
    "all_zero_u16": np.zeros((171, 224), np.uint16),
    "all_nan": np.full((171, 224), np.nan, np.float32),
    "all_inf": np.full((171, 224), np.inf, np.float32),
    "all_neg": np.full((171, 224), -1.0, np.float32),
    "tiny": np.ones((1, 1), np.float32),
    "wrong_size": np.ones((170, 224), np.float32),
    "huge": np.broadcast_to(np.float32(0.5), (5000, 5000)),
    "one_d": np.ones(224 * 171, np.float32),
    "strings": np.full((171, 224), "x"),
    "complex": np.ones((171, 224), np.complex64),
    "none": None,
    "list": [[1.0, 2.0]],
}


@pytest.mark.parametrize("name", list(_BAD))
def test_bad_frames_are_invalid_not_exceptions(name):
    est = NormalRansacGround(random_state=0)
    est.estimate(_BAD[name], PICO)
    assert est.plane_.status == FrameStatus.INVALID_FRAME
    assert est.plane_.reason and np.all(np.isnan(est.plane_.normal_c))
    assert est.points_c_.shape == (0, 3) and est.inlier_mask_.shape == (0,)
    # The estimator keeps working after a bad frame.
    z, _n_c, _, _ = frame(PICO, camera_looking_down(0.4, 45.0), Scene())
    assert est.estimate(z, PICO).plane_.ok


def test_mixed_non_finite_pixels_are_ignored():
    z, n_c, _h, _ = frame(PICO, camera_looking_down(0.4, 45.0), Scene())
    z = z.copy()
    z[::3, ::5] = np.inf
    z[1::4, ::7] = -np.inf
    z[2::5] = -3.0
    p = NormalRansacGround(random_state=0).estimate(z, PICO).plane_
    assert p.ok and angle_deg(p.normal_c, n_c) < 0.3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"crop_m": 0.0}, "crop_m"),
        ({"voxel_m": -0.01}, "voxel_m"),
        ({"distance_threshold_m": float("nan")}, "distance_threshold_m"),
        ({"inlier_rule": "or"}, "inlier_rule"),
        ({"max_iterations": 0, "normal_hypotheses": 0}, "at least one hypothesis"),
        ({"min_inliers": 1.5}, "min_inliers"),
        ({"normal_angle_threshold_deg": 120.0}, "at most 90"),
        ({"voxel_m": 1e-5}, "grid size"),
    ],
)
def test_bad_config_raises(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        GroundConfig(**kwargs)


@pytest.mark.parametrize(
    ("gravity", "match"),
    [([0, 0, 0], "gravity_c"), ([np.nan, 1, 0], "gravity_c"), ([1, 2], "gravity_c")],
)
def test_bad_gravity_raises(gravity, match):
    z, *_ = frame(PICO, camera_looking_down(0.4, 45.0), Scene())
    with pytest.raises(InputError, match=match):
        NormalRansacGround().estimate(z, PICO, gravity_c=gravity)


def test_not_a_camera_raises():
    with pytest.raises(InputError, match="PinholeCamera"):
        NormalRansacGround().estimate(np.ones((4, 4)), "camera")


def test_vga_resolution_and_stride():
    cam = PinholeCamera.from_fov(640, 480, 62.0, 48.5)
    T = camera_looking_down(0.45, 40.0)
    z, n_c, _h, _ = frame(cam, T, Scene())
    est = NormalRansacGround(random_state=0).estimate(z, cam)
    assert est.stride_ > 1 and est.plane_.ok and angle_deg(est.plane_.normal_c, n_c) < 0.2
    full = NormalRansacGround(random_state=0, config=GroundConfig(pixel_stride=1)).estimate(z, cam)
    assert full.stride_ == 1 and full.n_points_ > 20 * est.n_points_ / (est.stride_**2)
    assert angle_deg(full.plane_.normal_c, n_c) < 0.2


def test_oversized_voxel_grid_is_a_config_error():
    z, *_ = frame(PICO, camera_looking_down(0.4, 45.0), Scene())
    est = NormalRansacGround(config=GroundConfig(method="voxel", voxel_m=0.002, crop_m=4.0))
    with pytest.raises(ConfigError, match="voxel grid"):
        est.estimate(z, PICO)

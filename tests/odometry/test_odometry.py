"""KissIcpOdometry on a rendered scene of known camera motion (floor, boxes, a wall)."""

from __future__ import annotations

import numpy as np
import pytest

from tests._contract import EstimatorContract
from tests.odometry._scene import render
from vdga._errors import ConfigError, InputError
from vdga.geometry import PinholeCamera
from vdga.odometry import KissIcpOdometry, OdometryConfig, relative_pose_error, trajectory_errors


@pytest.fixture(scope="module")
def scene():
    """30 frames, 2 cm forward steps with sway and a few degrees of wobble (0.62 m path)."""
    return render(30, 0.02)


class TestKissIcpOdometry(EstimatorContract):
    estimator_class = KissIcpOdometry

    def run_action(self, est):
        depths, camera, stamps, T = render(4, 0.02)
        return est.estimate(stamps, depths, camera, T[:, :3, :3])


def test_recovers_known_motion_with_imu_prior(scene):
    depths, camera, stamps, T = scene
    odo = KissIcpOdometry(random_state=0).estimate(stamps, depths, camera, T[:, :3, :3])
    assert odo.T_world_cam_.shape == (30, 4, 4)
    assert np.array_equal(odo.stamp_ns_, stamps)
    # Origin at the first camera centre, rotation from the prior.
    assert np.allclose(odo.T_world_cam_[0, :3, 3], 0.0)
    e = trajectory_errors(odo.T_world_cam_, T)
    # Measured: final 3.5 mm, max 8.2 mm, rotation max 0.41 deg over 0.62 m.
    assert e["final_error_m"] < 0.015
    assert e["position_error_m"].max() < 0.025
    assert e["rotation_error_deg"].max() < 1.5
    r = relative_pose_error(odo.T_world_cam_, T, 0.3)
    assert 0.95 < r["scale_ratio"] < 1.05  # measured 0.997
    # Ground map: floor inliers in W; the true floor is z = 0, camera 0.5 m above it.
    gm = odo.ground_map_ + T[0, :3, 3]
    assert odo.ground_ok_.all()
    assert len(gm) > 500
    assert np.percentile(np.abs(gm[:, 2]), 95) < 0.02  # measured 7 mm


def test_recovers_known_motion_without_imu(scene):
    depths, camera, stamps, T = scene
    odo = KissIcpOdometry(random_state=0).estimate(stamps, depths, camera)
    # Without an IMU the world frame is the first camera frame.
    assert np.allclose(odo.T_world_cam_[0], np.eye(4))
    e = trajectory_errors(T[0] @ odo.T_world_cam_, T)
    assert e["final_error_m"] < 0.02  # measured 3.1 mm
    assert e["rotation_error_deg"].max() < 2.0  # measured 0.59 deg


def test_point_to_point_alone_sticks(scene):
    """KISS-ICP's point-to-point step alone drifts far more (why the refinement exists)."""
    depths, camera, stamps, T = scene
    cfg = OdometryConfig(point_to_plane=False)
    odo = KissIcpOdometry(config=cfg).estimate(stamps, depths, camera, T[:, :3, :3])
    r = relative_pose_error(odo.T_world_cam_, T, 0.3)
    # Measured: 11% RPE and 0.10 m final error, against 0.9% and 3.5 mm with the refinement.
    assert r["translation_pct"] > 5.0
    assert trajectory_errors(odo.T_world_cam_, T)["final_error_m"] > 0.05


def test_streaming_equals_batch(scene):
    depths, camera, stamps, T = scene
    batch = KissIcpOdometry(random_state=0).estimate(stamps[:8], depths[:8], camera, T[:8, :3, :3])
    odo = KissIcpOdometry(random_state=0)
    for k in range(8):
        odo.update(stamps[k], depths[k], camera, T[k, :3, :3])
        assert np.allclose(odo.pose_, batch.T_world_cam_[k])
    odo.finish()
    assert np.allclose(odo.T_world_cam_, batch.T_world_cam_)
    assert np.allclose(odo.ground_map_, batch.ground_map_)


def test_empty_frames_extrapolate(scene):
    depths, camera, stamps, T = scene
    d = depths[:6].copy()
    d[3] = np.nan  # a frame with no valid pixel: pose extrapolated, nothing raised
    odo = KissIcpOdometry().estimate(stamps[:6], d, camera, T[:6, :3, :3])
    assert odo.n_points_[3] == 0 and not odo.ground_ok_[3]
    assert np.all(np.isfinite(odo.T_world_cam_))


def test_bad_inputs(scene):
    depths, camera, stamps, _ = scene
    odo = KissIcpOdometry()
    with pytest.raises(InputError, match="camera must be"):
        odo.update(0, depths[0], "cam")
    with pytest.raises(InputError, match="depth image is"):
        odo.update(0, depths[0][:10], camera)
    with pytest.raises(InputError, match="float metres"):
        odo.update(0, (depths[0] * 1000).astype(np.uint16), camera)
    with pytest.raises(InputError, match=r"\(3, 3\)"):
        odo.update(0, depths[0], camera, np.eye(4))
    odo.update(100, depths[0], camera)
    with pytest.raises(InputError, match="must not decrease"):
        odo.update(50, depths[1], camera)
    with pytest.raises(InputError, match="stamps but"):
        odo.estimate(stamps[:3], depths[:2], camera)
    with pytest.raises(InputError, match="integer nanoseconds"):
        odo.estimate(stamps[:2].astype(float), depths[:2], camera)
    with pytest.raises(ConfigError, match="OdometryConfig"):
        KissIcpOdometry(config={"voxel_m": 0.05}).estimate(stamps[:1], depths[:1], camera)
    small = PinholeCamera.from_fov(8, 6, 60, 45)
    with pytest.raises(InputError, match="depth image is"):
        KissIcpOdometry().estimate(stamps[:1], depths[:1], small)

"""OdometryConfig validation and the trajectory metrics on trajectories of known error."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga._errors import ConfigError, InputError
from vdga.odometry import OdometryConfig, relative_pose_error, trajectory_errors


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"max_range_m": 0.0}, "max_range_m"),
        ({"voxel_m": float("nan")}, "voxel_m"),
        ({"min_range_m": 5.0}, "min_range_m"),
        ({"pixel_stride": 0}, "pixel_stride"),
        ({"refine_iterations": 0}, "refine_iterations"),
        ({"velocity_damping": 1.5}, "velocity_damping"),
        ({"ground_every": True}, "ground_every"),
        ({"imu_rotation_sigma_deg": -1.0}, "imu_rotation_sigma_deg"),
    ],
)
def test_bad_config(kw, match):
    with pytest.raises(ConfigError, match=match):
        OdometryConfig(**kw)


def _line(n=200, step=0.02, yaw_deg=0.0):
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 0, 3] = step * np.arange(n)
    T[:, :3, :3] = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    return T


def test_perfect_estimate_has_no_error():
    T = _line()
    e = trajectory_errors(T, T)
    r = relative_pose_error(T, T, 1.0)
    assert e["final_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert e["rotation_median_deg"] == pytest.approx(0.0, abs=1e-6)
    assert r["translation_pct"] == pytest.approx(0.0, abs=1e-9)
    assert r["scale_ratio"] == pytest.approx(1.0)


def test_half_scale_and_offset_are_measured():
    ref = _line()
    est = _line(step=0.01)  # moves half as far
    est[:, :3, 3] += [5.0, -2.0, 1.0]  # another origin: anchored away at the first pose
    e = trajectory_errors(est, ref)
    assert e["path_m"] == pytest.approx(0.02 * 199)
    assert e["final_error_m"] == pytest.approx(0.01 * 199)
    assert e["final_drift_pct"] == pytest.approx(50.0)
    r = relative_pose_error(est, ref, 1.0)
    assert r["scale_ratio"] == pytest.approx(0.5)
    assert r["translation_pct"] == pytest.approx(50.0, rel=0.05)


def test_constant_rotation_offset():
    ref = _line()
    est = _line(yaw_deg=2.0)
    e = trajectory_errors(est, ref)
    assert e["rotation_median_deg"] == pytest.approx(2.0)
    assert e["tilt_median_deg"] == pytest.approx(0.0, abs=1e-6)  # yaw does not tilt the up vector
    # Relative motions seen in each start frame differ by the 2 deg heading: 3.5% of 1 m.
    r = relative_pose_error(est, ref, 1.0)
    assert r["translation_pct"] == pytest.approx(100 * 2 * np.sin(np.radians(1.0)), rel=0.05)


def test_short_path_gives_no_segments():
    T = _line(n=10)
    assert relative_pose_error(T, T, 1.0)["segments"] == 0


@pytest.mark.parametrize(
    ("a", "b", "match"),
    [
        (np.eye(4)[None], np.eye(4)[None], "N >= 2"),
        (np.zeros((5, 3, 3)), np.zeros((5, 3, 3)), r"\(N, 4, 4\)"),
        (np.tile(np.eye(4), (5, 1, 1)), np.tile(np.eye(4), (6, 1, 1)), "same N"),
    ],
)
def test_bad_trajectories(a, b, match):
    with pytest.raises(InputError, match=match):
        trajectory_errors(a, b)

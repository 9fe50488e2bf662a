"""Real depth frames (TUM RGB-D Kinect frame, slambook2 dining room): the floor is found.

References are the datasets' READMEs (their own RANSAC floor fits, not ground truth). Skips
when ../shared/data is absent.
"""

from __future__ import annotations

import numpy as np
import pytest

from vdga.datasets import load_slambook2_rgbd, load_tum_depth
from vdga.ground import GroundConfig, NormalRansacGround

DATA = __import__("pathlib").Path(__file__).resolve().parents[2] / ".." / "shared" / "data"

# Room cameras 1.3-1.8 m above the floor: crop 3 m, a 50 mm band (Kinect noise at 2-3 m),
# "camera roughly upright" prior (gravity along +y of C, 45 deg tolerance), and the floor is
# the lowest of parallel planes (a table top is another large horizontal plane); two refits
# (structured-light noise at 2-3 m leaves the first refit a degree off now and then).
ROOM = dict(
    crop_m=3.0,
    distance_threshold_m=0.05,
    gravity_max_tilt_deg=45.0,
    prefer_lowest=True,
    refit_iterations=2,
    # Kinect at 2-3 m scatters ~1-2 cm: the shank default (8 mm, for a ToF within 1 m)
    # would cut real floor; the band follows the sensor's noise.
    refit_distance_threshold_m=0.02,
)
UPRIGHT = np.array([0.0, 1.0, 0.0])


def _need(name):
    if not (DATA / name).is_dir():
        pytest.skip(f"{name} not available")
    return DATA


def _angle(a, b):
    b = np.asarray(b) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(np.asarray(a) @ b, -1, 1))))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tum_kinect_floor(seed):
    tum = load_tum_depth(_need("tum_depth"))
    depth, cam = tum.depth_raw[0], tum.camera  # uint16, 5000 per m; 525/525/319.5/239.5
    cfg = GroundConfig(depth_units_per_m=tum.depth_units_per_m, **ROOM)
    p = (
        NormalRansacGround(config=cfg, random_state=seed)
        .estimate(depth, cam, gravity_c=UPRIGHT)
        .plane_
    )
    assert p.ok
    assert _angle(p.normal_c, [0.017, -0.875, -0.484]) < 2.5
    assert abs(p.height_m - 1.775) < 0.05


_SLAM = {
    1: ((-0.062, -0.961, -0.270), 1.424),
    2: ((-0.090, -0.967, -0.239), 1.413),
    3: ((-0.098, -0.964, -0.248), 1.371),
    4: ((-0.114, -0.957, -0.266), 1.338),
    5: ((-0.163, -0.947, -0.277), 1.302),
}


def test_slambook2_floor_not_table_and_consistent_in_world():
    slam = load_slambook2_rgbd(_need("slambook2_rgbd"))
    cam = slam.camera  # joinMap.cpp: 518, 519, 325.5, 253.5
    est = NormalRansacGround(config=GroundConfig(**ROOM), random_state=0)
    n_w = []
    for i, (n_ref, h_ref) in _SLAM.items():
        depth = slam.depth_raw[i - 1]
        est.reset()
        p = est.estimate(depth, cam, gravity_c=UPRIGHT).plane_
        assert p.ok
        assert _angle(p.normal_c, n_ref) < 2.0, i
        assert abs(p.height_m - h_ref) < 0.06, i  # the table top is 0.77 m higher
        n_w.append(slam.T_world_cam[i - 1, :3, :3] @ p.normal_c)
    n_w = np.asarray(n_w)
    worst = max(_angle(a, b) for a in n_w for b in n_w)
    assert worst < 3.0  # README: its own fits agree within 2.15 deg through the poses

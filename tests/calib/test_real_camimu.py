"""Closed-form start on real data: alzuhiri_camimu (ArUco board poses + ~15 Hz IMU log).

No published answer exists; the README's observations (camera frame 0 at IMU row 67, rate
correlation 0.947, R_CS about 76.6 deg about z) are estimates, so tolerances are loose.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga.calib import CameraTrajectory, align_rates, estimate_time_offset

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "alzuhiri_camimu"


def _load():
    if not (DATA / "orient.mat").is_file():
        pytest.skip("shared data alzuhiri_camimu absent")
    from vdga.datasets import load_alzuhiri_camimu

    log = load_alzuhiri_camimu(DATA)
    t_imu = (log.imu_stamp_ns - log.imu_stamp_ns[0]) * 1e-9
    return log.cam_time_s, log.R_cam_board, log.t_cam_board_m, t_imu, log.gyro_rad_s


def test_time_offset_and_rotation_start_on_real_data():
    t_cam, R_cl, tv, t_imu, gyro = _load()
    R_lc = R_cl.inv()
    traj = CameraTrajectory(t_cam, R_lc, -R_lc.apply(tv), knot_spacing_s=0.3, max_gap_s=0.5)
    shift, r = estimate_time_offset(traj, t_imu, gyro, max_shift_s=8.0)
    # Camera frame 0 falls at IMU row 67 (README): the offset is that row's time, within one
    # IMU sample interval (~67 ms).
    assert abs(shift - t_imu[67]) < 0.07, (shift, t_imu[67])
    assert r > 0.9
    seg = traj.segment_index(t_imu - shift, margin_s=0.2)
    use = seg >= 0
    m = traj.motion(t_imu[use] - shift, seg[use])
    R_cs, _ = align_rates(m.omega_c_rad_s, gyro[use], estimate_bias=False)
    readme = Rotation.from_matrix(
        [[0.234, -0.972, -0.021], [0.971, 0.232, 0.055], [-0.049, -0.033, 0.998]]
    )
    assert np.degrees((R_cs.inv() * readme).magnitude()) < 5.0

"""The calibration files shipped in calibration/ load and say what their comments claim."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.conventions import R_C_THESISCAM
from vdga.io import read_mount, read_target

ROOT = Path(__file__).resolve().parents[2] / "calibration"


def test_dissertation_mount_is_q_cs_in_ros_optical_frame():
    mount = read_mount(ROOT / "mounts" / "vdga_dissertation_picoflex.yaml")
    q_cs = Rotation.from_quat([-0.0123, 0.9997, 0.0213, 0.0016])
    expected = R_C_THESISCAM @ q_cs.as_matrix().T
    angle = Rotation.from_matrix(mount.T_cam_imu[:3, :3] @ expected.T).magnitude()
    assert np.degrees(angle) < 0.05
    assert mount.timeshift_cam_imu_s == 0.0349
    np.testing.assert_array_equal(mount.p_cam_imu_m, 0.0)
    assert (mount.camera.width, mount.camera.height) == (224, 171)


def test_dissertation_checkerboard_target():
    t = read_target(ROOT / "targets" / "checkerboard_5x6_30mm.yaml")
    assert (t.cols, t.rows, t.col_spacing_m, t.row_spacing_m) == (5, 6, 0.03, 0.03)

"""World frame: slerped IMU orientation, the mount, normals and inclinations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.geometry import MountCalibration, camera_orientation, interpolate_orientation
from vdga.ground import inclinations_deg, plane_to_world

T0 = 1_700_000_000_000_000_000  # epoch-sized stamps: float64 seconds alone would lose ns


def _imu(rate_hz=100.0, seconds=2.0):
    t = T0 + np.arange(int(rate_hz * seconds)) * int(1e9 / rate_hz)
    # A known smooth rotation: constant rate about a fixed axis.
    rotvec = np.outer((t - T0) / 1e9, np.array([0.3, -0.2, 0.9]))
    return t.astype(np.int64), Rotation.from_rotvec(rotvec)


def test_interpolation_recovers_constant_rate_rotation():
    t, R = _imu()
    q = (t[10] + t[11]) // 2 + 1234  # between samples, off the midpoint
    got = interpolate_orientation(t, R.as_quat(), q)
    want = Rotation.from_rotvec((q - T0) / 1e9 * np.array([0.3, -0.2, 0.9]))
    assert (got.inv() * want).magnitude() < 1e-9
    many = interpolate_orientation(t, R.as_quat(), t[:5])
    assert len(many) == 5 and np.max((many.inv() * R[:5]).magnitude()) < 1e-12


def test_unsorted_duplicates_and_clamping():
    t, R = _imu()
    q = R.as_quat()
    order = np.random.default_rng(0).permutation(len(t))
    tt = np.concatenate([t[order], t[:3]])
    qq = np.concatenate([q[order], q[:3]])
    got = interpolate_orientation(tt, qq, np.array([t[0] - 10**9, t[50], t[-1] + 10**9]))
    assert (got[0].inv() * R[0]).magnitude() < 1e-12
    assert (got[1].inv() * R[50]).magnitude() < 1e-12
    assert (got[2].inv() * R[-1]).magnitude() < 1e-12


def test_camera_orientation_uses_mount_and_timeshift():
    t, R_ws = _imu()
    R_cs = Rotation.from_euler("xyz", [90, -5, 170], degrees=True)
    shift = 0.0349
    mount = MountCalibration.from_rotation(R_cs, np.array([0.01, 0.02, 0.0]), shift)
    cam_t = t[20:30] - round(shift * 1e9)  # camera stamps whose IMU instants are samples
    R_wc, valid = camera_orientation(t, R_ws.as_quat(), cam_t, mount)
    assert valid.all()
    want = R_ws[20:30] * R_cs.inv()
    assert np.max((R_wc.inv() * want).magnitude()) < 1e-9
    # Outside the IMU's range, or across a gap, the orientation is not valid.
    _, v = camera_orientation(t, R_ws.as_quat(), np.array([t[0] - 10**9, t[-1] + 10**9]), mount)
    assert not v.any()
    gap_t = np.concatenate([t[:50], t[80:]])
    _, v = camera_orientation(
        gap_t, R_ws.as_quat()[np.r_[0:50, 80 : len(t)]], np.array([t[60]]) - int(shift * 1e9), mount
    )
    assert not v[0]


def test_world_normal_and_inclinations():
    # A floor tilted 4 deg about world x (up normal leans toward -y) seen by a pitched camera.
    n_w = Rotation.from_euler("x", 4, degrees=True).apply([0, 0, 1])
    R_wc = Rotation.from_euler("xyz", [-120, 3, 10], degrees=True)
    n_c = R_wc.inv().apply(n_w)
    np.testing.assert_allclose(plane_to_world(n_c, R_wc), n_w, atol=1e-12)
    ix, iy = inclinations_deg(n_w)
    assert ix == pytest.approx(4.0) and iy == pytest.approx(0.0, abs=1e-12)
    ix, iy = inclinations_deg(Rotation.from_euler("y", -2.5, degrees=True).apply([0, 0, 1]))
    assert ix == pytest.approx(0.0, abs=1e-12) and iy == pytest.approx(-2.5)
    many = plane_to_world(np.tile(n_c, (4, 1)), R_wc)
    assert many.shape == (4, 3)


@pytest.mark.parametrize(
    ("t", "q", "query", "match"),
    [
        (np.array([1, 2]), np.zeros((2, 4)), 1, "nonzero"),
        (np.array([1.0, 2.0]), np.tile([0, 0, 0, 1.0], (2, 1)), 1, "integer"),
        (np.array([1, 2]), np.tile([0, 0, 0, 1.0], (3, 1)), 1, r"\(N, 4\)"),
        (np.array([1, 2]), np.tile([0, 0, 0, 1.0], (2, 1)), 1.5, "integer"),
        (np.array([], dtype=np.int64), np.zeros((0, 4)), 1, "N >= 1"),
    ],
)
def test_bad_interpolation_inputs(t, q, query, match):
    with pytest.raises(InputError, match=match):
        interpolate_orientation(t, q, query)

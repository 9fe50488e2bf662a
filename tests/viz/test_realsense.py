"""RealSense source without a device: the missing extra, no device, frame conversion."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pytest

from vdga._errors import InputError
from vdga.io._realsense import (
    ImuPairer,
    RealSenseSource,
    camera_from_intrinsics,
    depth_to_m,
    frameset_to_records,
    import_pyrealsense2,
)
from vdga.pipeline import parse_source
from vdga.records import DepthFrame, ImuSample, IntensityFrame

# Stream ids of a fake pyrealsense2 (the SDK's are enum members compared by ==).
_RS = SimpleNamespace(stream=SimpleNamespace(depth=1, infrared=2, accel=3, gyro=4))


class _Frame:
    def __init__(self, kind, t_ms, data=None, xyz=None):
        self.kind, self.t_ms, self.data, self.xyz = kind, t_ms, data, xyz

    def get_profile(self):
        return SimpleNamespace(stream_type=lambda: self.kind)

    def get_timestamp(self):
        return self.t_ms

    def get_data(self):
        return self.data

    def as_motion_frame(self):
        x, y, z = self.xyz
        return SimpleNamespace(get_motion_data=lambda: SimpleNamespace(x=x, y=y, z=z))


def test_missing_extra_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import fails as if not installed
    with pytest.raises(InputError, match=r"pip install 'vdga\[realsense\]'"):
        import_pyrealsense2()
    with pytest.raises(InputError, match="optional extra 'realsense'"), parse_source("realsense"):
        pass


def test_no_device_is_a_clear_error(monkeypatch):
    fake = SimpleNamespace(context=lambda: SimpleNamespace(query_devices=lambda: []))
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake)
    with pytest.raises(InputError, match="no RealSense device connected"), RealSenseSource():
        pass


def test_intrinsics_become_a_pinhole_camera():
    intr = SimpleNamespace(width=424, height=240, fx=210.5, fy=211.0, ppx=212.1, ppy=119.8,
                           coeffs=[0.01, -0.02, 0.0, 0.001, 0.0])  # fmt: skip
    cam = camera_from_intrinsics(intr)
    assert (cam.width, cam.height) == (424, 240)
    np.testing.assert_allclose(cam.K, [[210.5, 0, 212.1], [0, 211.0, 119.8], [0, 0, 1]])
    assert cam.dist == (0.01, -0.02, 0.0, 0.001, 0.0)


def test_depth_units_to_metres_with_holes_as_nan():
    z = np.array([[0, 1000], [2500, 65535]], dtype=np.uint16)
    d = depth_to_m(z, 0.001)
    assert d.dtype == np.float32 and np.isnan(d[0, 0])
    np.testing.assert_allclose(d[0, 1:], [1.0])
    np.testing.assert_allclose(d[1], [2.5, 65.535], rtol=1e-6)


@pytest.mark.parametrize(
    ("z", "scale", "match"),
    [
        (np.zeros((2, 2), np.float32), 0.001, "uint16"),
        (np.zeros(4, np.uint16), 0.001, r"\(H, W\)"),
        (np.zeros((2, 2), np.uint16), 0.0, "depth scale must be > 0"),
    ],
)
def test_depth_bad_inputs(z, scale, match):
    with pytest.raises(InputError, match=match):
        depth_to_m(z, scale)


def test_frameset_conversion_pairs_gyro_with_latest_accel():
    z = np.full((3, 4), 800, np.uint16)
    ir = np.full((3, 4), 7, np.uint8)
    frames = [
        _Frame(4, 999.0, xyz=(9.0, 9.0, 9.0)),  # gyro before any accel: held back
        _Frame(3, 1000.0, xyz=(0.0, 0.0, 9.81)),
        _Frame(4, 1000.5, xyz=(0.1, 0.2, 0.3)),
        _Frame(1, 1001.25, data=z),
        _Frame(2, 1001.25, data=ir),
    ]
    out = list(frameset_to_records(frames, _RS, 0.001, ImuPairer()))
    assert [type(r) for r in out] == [ImuSample, DepthFrame, IntensityFrame]
    imu, depth, inten = out
    assert imu.stamp_ns == 1_000_500_000  # ms -> ns
    np.testing.assert_allclose(imu.gyro_rad_s, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(imu.accel_m_s2, [0.0, 0.0, 9.81])
    assert np.all(np.isnan(imu.quat_xyzw))  # no orientation fusion on a D435i
    assert depth.stamp_ns == 1_001_250_000
    np.testing.assert_allclose(depth.depth_m, 0.8)
    np.testing.assert_array_equal(inten.intensity, ir)

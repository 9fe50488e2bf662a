"""A real depth frame (TUM RGB-D, Kinect; ../shared/data/tum_depth) through the writer and reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vdga._errors import RecordingError
from vdga.geometry import PinholeCamera
from vdga.io import RecordingWriter, open_recording
from vdga.records import DepthFrame, StreamKind

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "tum_depth"
PNG = DATA / "TUM_depth.png"
T0 = 1_305_031_102_175_304_000  # a TUM-like epoch stamp


@pytest.fixture(scope="module")
def tum_depth_raw():
    if not PNG.is_file():
        pytest.skip("shared TUM depth frame not available")
    from vdga.datasets import load_tum_depth

    raw = load_tum_depth(DATA).depth_raw[0]
    assert raw.dtype == np.uint16 and raw.shape == (480, 640)
    return raw  # value / 5000 = metres, 0 = no data


@pytest.mark.parametrize("name", ["tum.bag", "tum.mcap"])
def test_real_frame_roundtrip_both_encodings(tmp_path, tum_depth_raw, name):
    raw = tum_depth_raw
    depth_m = np.where(raw > 0, raw.astype(np.float32) / np.float32(5000), np.float32(np.nan))
    cam = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)  # PrimeSense default
    p = tmp_path / name
    with RecordingWriter(p) as w:
        w.write_camera_info(T0, cam)
        w.write_depth(T0, depth_m, encoding="32FC1")
        w.write_depth(T0 + 33_333_333, depth_m, encoding="16UC1")
    with open_recording(p) as rec:
        assert rec.camera == cam
        f32, f16 = [r for r in rec.stream({StreamKind.DEPTH}) if isinstance(r, DepthFrame)]
    np.testing.assert_array_equal(f32.depth_m, depth_m)  # metres kept bit for bit
    # 16UC1 keeps whole millimetres: TUM's 0.2 mm steps round to the nearest mm.
    mm = np.rint(raw / 5.0)
    want = np.where(mm > 0, mm.astype(np.float32) / np.float32(1000), np.nan)
    np.testing.assert_array_equal(f16.depth_m, want)
    assert np.nanmax(np.abs(f16.depth_m - depth_m)) <= 0.0005 + 1e-7
    assert np.isnan(f16.depth_m).sum() == np.count_nonzero(raw == 0)


def test_real_png_is_not_a_recording():
    if not PNG.is_file():
        pytest.skip("shared TUM depth frame not available")
    with pytest.raises(RecordingError, match=r"file is a PNG image \(suffix '\.png'\)"):
        open_recording(PNG)

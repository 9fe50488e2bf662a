"""Kalibr camchain-imucam.yaml and checkerboard target files, both directions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from vdga._errors import ConfigError
from vdga.geometry import CheckerboardTarget, MountCalibration, PinholeCamera
from vdga.io import read_mount, read_target, write_mount, write_target

REPO = Path(__file__).resolve().parents[2]

# As Kalibr's kalibr_calibrate_imu_camera writes it (keys sorted, two cameras, cam_overlaps,
# T_cn_cnm1 on cam1); EuRoC-like numbers, rotations orthonormal to Kalibr's printed precision.
KALIBR_FILE = """\
cam0:
  T_cam_imu:
  - [0.014865542981794, 0.999557249008346, -0.025774436697440, 0.065222909535531]
  - [-0.999880929698575, 0.014967550936778, 0.003699098823217, -0.020706086659480]
  - [0.004082608705357, 0.025716454060010, 0.999660946104900, -0.008054229178601]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
  distortion_model: radtan
  intrinsics: [458.654, 457.296, 367.215, 248.375]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
  timeshift_cam_imu: 0.0349
cam1:
  T_cam_imu:
  - [0.012555267089103, 0.999598781151433, -0.025389800891747, -0.044901980682509]
  - [-0.999755099723116, 0.013011905181504, 0.017900583825251, -0.020569771258915]
  - [0.018223771455443, 0.025158836311552, 0.999517347077547, -0.008638135126028]
  - [0.0, 0.0, 0.0, 1.0]
  T_cn_cnm1:
  - [0.999997256477881, 0.002312067192424, 0.000376008102415, -0.110073808127187]
  - [-0.002317135723281, 0.999898048506644, 0.014089835846648, 0.000399121547014]
  - [-0.000343393120525, -0.014090668452714, 0.999900662637729, -0.000853702503357]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05]
  distortion_model: radtan
  intrinsics: [457.587, 456.134, 379.999, 255.238]
  resolution: [752, 480]
  rostopic: /cam1/image_raw
  timeshift_cam_imu: 0.0351
"""


def _mount(k3=0.0, ndist=5):
    rng = np.random.default_rng(7)
    dist = (0.1, -0.2, 0.001, 0.002, k3)[:ndist]
    cam = PinholeCamera(224, 171, 210.123456789, 209.987654321, 112.3, 86.1, dist)
    return MountCalibration.from_rotation(
        Rotation.random(random_state=rng), rng.normal(size=3) * 0.05, 0.0349, cam
    )


@pytest.mark.parametrize("ndist", [4, 5])
def test_mount_roundtrip_exact(tmp_path, ndist):
    m = _mount(ndist=ndist)
    p = tmp_path / "camchain-imucam.yaml"
    write_mount(p, m)
    r = read_mount(p)
    np.testing.assert_array_equal(r.T_cam_imu, m.T_cam_imu)  # shortest round-trip floats
    assert r.timeshift_cam_imu_s == m.timeshift_cam_imu_s
    assert r.rostopic == m.rostopic
    c, rc = m.camera, r.camera
    assert (rc.width, rc.height, rc.fx, rc.fy, rc.cx, rc.cy) == (
        c.width,
        c.height,
        c.fx,
        c.fy,
        c.cx,
        c.cy,
    )
    np.testing.assert_array_equal(rc.dist_array, c.dist_array)


def test_written_mount_has_exactly_kalibrs_keys(tmp_path):
    p = tmp_path / "m.yaml"
    write_mount(p, _mount())
    data = yaml.safe_load(p.read_text())
    assert list(data) == ["cam0"]
    c = data["cam0"]
    assert set(c) == {
        "camera_model", "intrinsics", "distortion_model", "distortion_coeffs", "resolution",
        "T_cam_imu", "timeshift_cam_imu", "rostopic",
    }  # fmt: skip
    assert c["camera_model"] == "pinhole" and c["distortion_model"] == "radtan"
    assert len(c["distortion_coeffs"]) == 4 and c["resolution"] == [224, 171]
    assert np.asarray(c["T_cam_imu"]).shape == (4, 4)


def test_mount_without_camera_roundtrip(tmp_path):
    m = MountCalibration.from_rotation(
        Rotation.from_euler("z", 90, degrees=True), timeshift_cam_imu_s=-0.01
    )
    p = tmp_path / "m.yaml"
    write_mount(p, m)
    r = read_mount(p)
    assert r.camera is None
    np.testing.assert_array_equal(r.T_cam_imu, m.T_cam_imu)


def test_nonzero_k3_cannot_be_written_as_radtan(tmp_path):
    with pytest.raises(ConfigError, match=r"k3 = 0\.05; Kalibr's radtan"):
        write_mount(tmp_path / "m.yaml", _mount(k3=0.05))


def test_kalibr_written_file_loads_unchanged(tmp_path):
    p = tmp_path / "camchain-imucam.yaml"
    p.write_text(KALIBR_FILE)
    m = read_mount(p)
    assert m.rostopic == "/cam0/image_raw"
    assert m.timeshift_cam_imu_s == 0.0349
    assert m.camera.width == 752 and m.camera.fx == 458.654
    assert m.camera.dist == (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05)
    assert m.T_cam_imu[0, 3] == 0.065222909535531
    m1 = read_mount(p, camera="cam1")
    assert m1.rostopic == "/cam1/image_raw" and m1.timeshift_cam_imu_s == 0.0351
    # Extra keys (T_cn_cnm1, cam_overlaps) are ignored; each block's own T_cam_imu is taken.
    raw = yaml.safe_load(KALIBR_FILE)
    np.testing.assert_array_equal(m.T_cam_imu, raw["cam0"]["T_cam_imu"])
    np.testing.assert_array_equal(m1.T_cam_imu, raw["cam1"]["T_cam_imu"])


def test_only_camera_block_is_taken_when_not_cam0(tmp_path):
    data = yaml.safe_load(KALIBR_FILE)
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump({"cam1": data["cam1"]}))
    assert read_mount(p).rostopic == "/cam1/image_raw"


def _edit(tmp_path, fn):
    data = yaml.safe_load(KALIBR_FILE)
    fn(data["cam0"])
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda c: c.pop("T_cam_imu"), r"key cam0\.T_cam_imu missing"),
        (lambda c: c.update(T_cam_imu=[[1, 0, 0, 0]] * 4), r"cam0\.T_cam_imu: .*rotation"),
        (lambda c: c.update(T_cam_imu=[[1, 0, 0]] * 4), r"cam0\.T_cam_imu' must have 4 numbers"),
        (
            lambda c: c.update(camera_model="omni"),
            r"camera_model is 'omni'; vdga handles 'pinhole' only",
        ),
        (lambda c: c.update(distortion_model="equidistant"), r"distortion_model is 'equidistant'"),
        (
            lambda c: c.update(distortion_coeffs=[0.1, 0.2]),
            r"cam0\.distortion_coeffs' must have 4 numbers",
        ),
        (
            lambda c: c.update(intrinsics=[1, 2, "x", 4]),
            r"cam0\.intrinsics' must be a list of numbers",
        ),
        (
            lambda c: c.update(intrinsics=[-1, 2, 3, 4]),
            r"cam0\.intrinsics: camera intrinsics must be",
        ),
        (lambda c: c.pop("resolution"), r"cam0\.resolution missing"),
        (lambda c: c.update(timeshift_cam_imu="soon"), r"timeshift_cam_imu must be a number"),
    ],
)
def test_bad_mount_files_name_file_and_key(tmp_path, edit, match):
    p = _edit(tmp_path, edit)
    with pytest.raises(ConfigError, match=match) as ei:
        read_mount(p)
    assert str(p) in str(ei.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("cam0: [1, 2\n", "not valid YAML"),
        ("- 1\n- 2\n", "must be a YAML mapping"),
        ("imu0: {}\n", r"no camera block 'cam0'"),
    ],
)
def test_unreadable_mount_files(tmp_path, text, match):
    p = tmp_path / "m.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        read_mount(p)
    with pytest.raises(ConfigError, match="file not found"):
        read_mount(tmp_path / "absent.yaml")
    with pytest.raises(ConfigError, match=r"no camera block 'cam3'"):
        p.write_text(KALIBR_FILE)
        read_mount(p, camera="cam3")


def test_yaml_tags_are_not_executed(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("cam0: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        read_mount(p)


def test_shipped_target_is_the_dissertations_board():
    t = read_target(REPO / "calibration" / "targets" / "checkerboard_5x6_30mm.yaml")
    assert t == CheckerboardTarget(cols=5, rows=6, col_spacing_m=0.03, row_spacing_m=0.03)
    assert t.corners_m().shape == (30, 3)


def test_target_roundtrip(tmp_path):
    t = CheckerboardTarget(cols=7, rows=4, col_spacing_m=0.025, row_spacing_m=0.0245)
    p = tmp_path / "target.yaml"
    write_target(p, t)
    assert read_target(p) == t
    assert yaml.safe_load(p.read_text())["target_type"] == "checkerboard"


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"target_type": "aprilgrid", "tagCols": 6}, "target_type is 'aprilgrid'"),
        ({"target_type": "checkerboard", "targetRows": 6, "rowSpacingMeters": 0.03, "colSpacingMeters": 0.03},
         "targetCols must be an integer"),
        ({"target_type": "checkerboard", "targetCols": 5, "targetRows": 6, "rowSpacingMeters": "3cm",
          "colSpacingMeters": 0.03}, "rowSpacingMeters must be a number of metres"),
        ({"target_type": "checkerboard", "targetCols": 1, "targetRows": 6, "rowSpacingMeters": 0.03,
          "colSpacingMeters": 0.03}, "at least 2x2"),
        ({"target_type": "checkerboard", "targetCols": 5, "targetRows": 6, "rowSpacingMeters": 30,
          "colSpacingMeters": 30}, "looks like millimetres"),
    ],
)  # fmt: skip
def test_bad_targets(tmp_path, data, match):
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=match) as ei:
        read_target(p)
    assert str(p) in str(ei.value)


@pytest.mark.parametrize(
    ("recording", "expected"),
    [
        ("walk.bag", "walk.mount.yaml"),
        ("walk.mcap", "walk.mount.yaml"),
        ("walk_ros2", "walk_ros2.mount.yaml"),
    ],
)
def test_sidecar_mount_path_and_lookup(tmp_path, recording, expected):
    from vdga.io import find_sidecar_mount, sidecar_mount_path

    rec = tmp_path / recording
    assert sidecar_mount_path(rec) == tmp_path / expected
    assert find_sidecar_mount(rec) is None
    (tmp_path / expected).write_text("cam0: {}\n")
    assert find_sidecar_mount(rec) == tmp_path / expected

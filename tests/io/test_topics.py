"""Topic remapping: ``--topic kind=/name`` items and YAML topic maps."""

from __future__ import annotations

import pytest

from vdga._errors import ConfigError
from vdga.io import load_topic_map, parse_topic_overrides
from vdga.records import StreamKind, TopicMap


def test_overrides_apply_and_keep_defaults():
    tm = parse_topic_overrides(["depth=/camera/depth/image_raw", " imu = /bno055/imu "])
    assert tm.depth == "/camera/depth/image_raw" and tm.imu == "/bno055/imu"
    assert tm.cam_info == TopicMap().cam_info
    assert tm.kind_of("/bno055/imu") is StreamKind.IMU
    assert parse_topic_overrides([]) == TopicMap()


@pytest.mark.parametrize(
    ("item", "match"),
    [
        ("depth/camera", "expected KIND=/topic"),
        ("rgb=/camera/rgb", "unknown stream 'rgb'"),
        ("depth=camera/depth", "must be a name starting with '/'"),
        ("depth=", "must be a name starting with '/'"),
    ],
)
def test_bad_overrides(item, match):
    with pytest.raises(ConfigError, match=match):
        parse_topic_overrides([item])


def test_yaml_topic_map(tmp_path):
    p = tmp_path / "topics.yaml"
    p.write_text("depth: /royale/depth\nheel_pressure: /fsr\n")
    tm = load_topic_map(p)
    assert (tm.depth, tm.heel_pressure, tm.imu) == ("/royale/depth", "/fsr", "/imu")
    p.write_text("topics:\n  imu: /imu/data\n")
    assert load_topic_map(p).imu == "/imu/data"
    # Command-line items apply on top of the file.
    assert parse_topic_overrides(["imu=/x"], base=load_topic_map(p)).imu == "/x"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("depth: [1, 2\n", "cannot read topic map"),
        ("- /depth\n", "must be a mapping"),
        ("rgb: /rgb\n", r"unknown stream\(s\) \['rgb'\]"),
        ("depth: 5\n", "key 'depth': topic must be a name"),
    ],
)
def test_bad_yaml_topic_maps(tmp_path, text, match):
    p = tmp_path / "t.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match) as ei:
        load_topic_map(p)
    assert str(p) in str(ei.value)


def test_missing_topic_map_file(tmp_path):
    with pytest.raises(ConfigError, match="topic map file not found"):
        load_topic_map(tmp_path / "nope.yaml")

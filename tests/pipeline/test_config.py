"""VdgaConfig: composition of the areas' configs, strict YAML loading, dump round trip."""

from __future__ import annotations

import dataclasses

import pytest

from vdga import ConfigError
from vdga.calib import CalibrationConfig
from vdga.config import VdgaConfig, config_from_dict, config_hash, dump_config, load_config
from vdga.gait import GaitConfig
from vdga.ground import GroundConfig
from vdga.odometry import OdometryConfig
from vdga.pipeline import PipelineConfig
from vdga.records import TopicMap


def test_composes_each_areas_config_with_its_defaults():
    cfg = VdgaConfig()
    assert cfg.ground == GroundConfig()
    assert cfg.gait == GaitConfig()
    assert cfg.pipeline == PipelineConfig()
    assert cfg.calib == CalibrationConfig()
    assert cfg.odometry == OdometryConfig()
    assert cfg.topics == TopicMap()
    # The dissertation's values are the areas' defaults.
    assert cfg.ground.voxel_m == pytest.approx(0.03)
    assert cfg.gait.fsr_threshold == pytest.approx(2.1)


def test_yaml_overrides_only_the_given_keys(tmp_path):
    p = tmp_path / "study.yaml"
    p.write_text(
        "ground:\n  voxel_m: 0.02\ngait:\n  fsr_threshold: auto\n"
        "pipeline:\n  train_fraction: 0.5\ntopics:\n  depth: /camera/depth\n"
    )
    cfg = load_config(p)
    assert cfg.ground.voxel_m == 0.02
    assert cfg.ground.crop_m == GroundConfig().crop_m
    assert cfg.gait.fsr_threshold == "auto"
    assert cfg.pipeline.train_fraction == 0.5
    assert cfg.topics.depth == "/camera/depth"
    assert cfg.topics.imu == "/imu"


def test_dump_round_trips_exactly(tmp_path):
    cfg = VdgaConfig().replace(
        ground=dataclasses.replace(GroundConfig(), voxel_m=0.025),
        pipeline=PipelineConfig(viz_frame_rate_hz=2.5),
    )
    p = dump_config(cfg, tmp_path / "config.yaml")
    back = load_config(p)
    assert back == cfg
    assert config_hash(back) == config_hash(cfg)
    assert config_hash(back) != config_hash(VdgaConfig())


def test_int_is_accepted_for_a_float_but_never_rewritten_otherwise():
    cfg = config_from_dict({"ground": {"crop_m": 2}})
    assert cfg.ground.crop_m == 2.0 and isinstance(cfg.ground.crop_m, float)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("ground:\n  voxel_mm: 30\n", r"bad\.yaml: ground: unknown key 'voxel_mm'"),
        ("grond:\n  voxel_m: 0.03\n", r"bad\.yaml: unknown section 'grond'"),
        ("ground:\n  voxel_m: '0.03'\n", r"bad\.yaml: ground\.voxel_m: expected a number"),
        ("pipeline:\n  figures: 1\n", r"bad\.yaml: pipeline\.figures: expected true or false"),
        ("pipeline:\n  phase_bins: 2.5\n", r"bad\.yaml: pipeline\.phase_bins: expected an integer"),
        ("pipeline:\n  train_fraction: 1.5\n", r"bad\.yaml: pipeline: train_fraction must lie"),
        ("gait: [1, 2]\n", r"bad\.yaml: gait: expected a mapping"),
        ("- just\n- a list\n", r"bad\.yaml: expected a mapping of sections"),
        ("ground: {voxel_m: [\n", r"bad\.yaml: not valid YAML"),
        ("topics:\n  depth: 5\n", r"bad\.yaml: topics\.depth: expected a string"),
    ],
)
def test_bad_files_name_the_file_and_the_key(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_config(p)


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_empty_file_means_defaults(tmp_path):
    p = tmp_path / "empty.yaml"
    p.write_text("")
    assert load_config(p) == VdgaConfig()

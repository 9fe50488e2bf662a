"""Commands that write one output file refuse one that would destroy an input or cannot be
written: exit 1, one stderr line naming the file and what was expected, inputs untouched.

The refusal comes before any input is read, so the inputs here are placeholder bytes: a
command that did not refuse would overwrite them (or fail on them with another message),
and both fail these tests.
"""

from __future__ import annotations

import hashlib
import os

import pytest

from tests._cli import run_cli
from vdga._errors import InputError
from vdga.cli._paths import atomic_output, check_output


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def inputs(tmp_path):
    """Placeholder input files: a recording, its sidecar mount, a target, a bias file."""
    files = {
        "rec": tmp_path / "w.bag",
        "mount": tmp_path / "w.mount.yaml",
        "target": tmp_path / "target.yaml",
        "bias": tmp_path / "bias.yaml",
    }
    for k, p in files.items():
        p.write_bytes(f"placeholder {k} ".encode() * 50)
    return files


def _commands(f, tmp):
    """(argv, offending output, words the message must hold)."""
    rec, mount, target, bias = f["rec"], f["mount"], f["target"], f["bias"]
    nowhere = tmp / "no_such_folder"
    return [
        (["calibrate-accel", rec, "-o", rec], rec, "accelerometer-bias YAML"),
        (["calibrate-accel", rec, "-o", nowhere / "b.yaml"], nowhere, "does not exist"),
        (["ground", rec, "-o", rec], rec, "ground CSV"),
        (["ground", rec, "-o", mount], mount, "ground CSV"),  # the sidecar mount it reads
        (["ground", rec, "--accel-bias", bias, "-o", bias], bias, "ground CSV"),
        (["ground", rec, "-o", nowhere / "g.csv"], nowhere, "does not exist"),
        (["ground", rec, "-o", tmp], tmp, "is a folder"),
        (["calibrate", rec, "--target", target, "-o", rec], rec, "mount calibration YAML"),
        (["calibrate", rec, "--target", target, "-o", target], target, "mount calibration"),
        (["calibrate", rec, "--target", target, "-o", nowhere / "m.yaml"], nowhere, "not exist"),
        (["gait", "fit", rec, "--features", "imu", "-o", rec], rec, "phase model JSON"),
        (["gait", "fit", rec, "--features", "imu", "-o", mount], mount, "phase model JSON"),
        (["gait", "fit", rec, "--features", "imu", "-o", nowhere / "p.json"], nowhere, "exist"),
        (["map", rec, "-o", nowhere / "map.ply"], nowhere, "does not exist"),
        (["map", rec, "-o", tmp / "m.ply", "--trajectory", rec], rec, "trajectory CSV"),
        (["view", rec, "--save", rec], rec, "Rerun recording"),
        (["view", rec, "--save", nowhere / "v.rrd"], nowhere, "does not exist"),
        (["live", "--source", f"bag:{rec}", "--save", rec], rec, "Rerun recording"),
        (["simulate", "walk", "-o", nowhere / "x.bag"], nowhere, "does not exist"),
        (["simulate", "static", nowhere / "x.bag"], nowhere, "does not exist"),
        (["simulate", "calibration", "-o", nowhere / "x.bag"], nowhere, "does not exist"),
        (["simulate", "walk", "-o", rec], rec, "exists; choose a new output path"),
        (["simulate", "static", rec], rec, "exists; choose a new output path"),
        (["simulate", "calibration", "-o", rec], rec, "exists; choose a new output path"),
    ]


@pytest.mark.parametrize("k", range(24))
def test_command_refuses_the_output(k, inputs, tmp_path, capsys):
    cases = _commands(inputs, tmp_path)
    assert len(cases) == 24
    argv, bad, words = cases[k]
    before = {p: _digest(p) for p in inputs.values()}
    names = set(os.listdir(tmp_path))
    code, _, err = run_cli(argv, capsys)
    assert code == 1, (argv, err)
    assert err.count("\n") == 1 and err.startswith("vdga: error: "), err
    assert "Traceback" not in err
    assert str(bad) in err and words in err, err
    assert {p: _digest(p) for p in inputs.values()} == before
    assert set(os.listdir(tmp_path)) == names  # nothing new, no temporary left


def test_same_file_through_a_link_and_inside_an_input_folder(tmp_path):
    rec = tmp_path / "w.bag"
    rec.write_bytes(b"x")
    link = tmp_path / "link.bag"
    link.symlink_to(rec)
    hard = tmp_path / "hard.bag"
    os.link(rec, hard)
    for out in (link, hard, tmp_path / "." / "w.bag"):
        with pytest.raises(InputError, match=r"is the input .*w\.bag: choose another path"):
            check_output(out, rec, what="bias YAML")
    ros2 = tmp_path / "walk_ros2"
    ros2.mkdir()
    (ros2 / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with pytest.raises(InputError, match="inside the input folder"):
        check_output(ros2 / "metadata.yaml", None, ros2, what="ground CSV")
    # A new file beside the inputs is fine, and so is overwriting an old output.
    old = tmp_path / "g.csv"
    assert check_output(old, rec, ros2, what="ground CSV") == old
    old.write_text("old\n")
    assert check_output(old, rec, ros2, what="ground CSV") == old
    with pytest.raises(InputError, match="exists; choose a new output path"):
        check_output(old, rec, what="recording", exist_ok=False)


def test_atomic_output_replaces_on_success_and_keeps_the_old_file_on_failure(tmp_path):
    out = tmp_path / "map.ply"
    out.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_output(out) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".ply" and tmp != out
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert out.read_text() == "old\n" and os.listdir(tmp_path) == ["map.ply"]
    with atomic_output(out) as tmp:
        tmp.write_text("new\n")
        assert out.read_text() == "old\n"  # readers see the old file until the move
    assert out.read_text() == "new\n" and os.listdir(tmp_path) == ["map.ply"]


def test_calibrate_accel_writes_beside_and_leaves_no_temporary(tmp_path, capsys):
    bag = tmp_path / "static.bag"
    code, _, err = run_cli(["simulate", "static", bag, "--seed", "3", "--poses", "6"], capsys)
    assert code == 0, err
    out = tmp_path / "accel_bias.yaml"
    out.write_text("an older file\n")
    code, _, err = run_cli(["calibrate-accel", bag, "-o", out], capsys)
    assert code == 0, err
    assert "accelerometer_bias_m_s2" in out.read_text()
    assert sorted(os.listdir(tmp_path)) == ["accel_bias.yaml", "static.bag"]

"""End to end on simulated walks: accuracy against the simulator's truth, and `vdga ground`."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from vdga.conventions import GROUND_COLUMNS, FrameStatus

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))


def _evaluate(walk):
    import eval_ground

    path, _ = walk
    r = eval_ground.run(Path(path))
    return r, eval_ground.metrics(r)


@pytest.mark.parametrize("name", ["sim_walk_level", "sim_walk_ramp", "sim_walk_clutter"])
def test_accuracy_on_visible_floor(name, request):
    _r, m = _evaluate(request.getfixturevalue(name))
    assert m["invalid_frame"] == 0
    assert m["ok_on_visible"] > 0.97
    cam = m["camera_normal_err_deg"]
    # The estimator's own error (true camera pose): the targets.
    assert cam["median"] < 0.5 and cam["p95"] < 1.5, cam
    assert m["height_err_mm"]["median"] < 5.0
    # Through the IMU the world error is the IMU's inclination bias plus ours, no more.
    assert m["world_normal_err_deg"]["median"] < m["imu_orientation_err_deg"]["median"] + 0.5


def test_stairs_planes_are_horizontal_treads(sim_walk_stairs):
    r, _m = _evaluate(sim_walk_stairs)
    ok = r["status"] == FrameStatus.OK
    assert ok.mean() > 0.5
    # Every ok plane (visible tread under the subject or another tread) is horizontal in the
    # true camera frame, not the ~30 deg plane across the step noses.
    up_c = np.einsum("nji,j->ni", r["T_wc_true"][:, :3, :3], np.array([0.0, 0.0, 1.0]))
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", r["normal_c"][ok], up_c[ok]), -1, 1)))
    assert np.percentile(err, 95) < 2.0 and err.max() < 5.0, np.sort(err)[-5:]


def test_cli_writes_ground_csv(sim_walk_level, tmp_path, capsys):
    from vdga.cli import main

    path, res = sim_walk_level
    out = tmp_path / "ground.csv"
    with pytest.raises(SystemExit) as ex:
        main(["ground", str(path), "--mount", str(res.mount_path), "-o", str(out), "--json"])
    assert ex.value.code in (0, None)
    summary = json.loads(capsys.readouterr().out)
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == GROUND_COLUMNS
    assert len(rows) == summary["frames"] == res.n_depth
    assert summary["ok"] == sum(r["status"] == "ok" for r in rows) > 0.95 * len(rows)
    # Integer stamps round-trip exactly; world normals are unit and up.
    assert int(rows[3]["stamp_ns"]) > 10**18 and rows[0]["t"] == "0.000000"
    # World normals wherever the IMU covers the frame (t_cam + timeshift inside its range).
    world = [r for r in rows if r["status"] == "ok" and r["nx"] != ""]
    assert len(world) > 0.9 * summary["ok"]
    n = np.array([[float(r["nx"]), float(r["ny"]), float(r["nz"])] for r in world])
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    assert n[:, 2].min() > 0.98  # level floor, IMU bias of a few degrees
    ix = np.array([float(r["incl_x_deg"]) for r in world])
    np.testing.assert_allclose(ix, np.degrees(np.arctan2(-n[:, 1], n[:, 2])), atol=1e-3)


def test_cli_without_mount_leaves_world_empty(sim_walk_level, tmp_path, capsys):
    from vdga.cli import main

    path, _ = sim_walk_level
    rec = tmp_path / "copy.bag"  # no <stem>.mount.yaml beside it
    rec.write_bytes(Path(path).read_bytes())
    out = tmp_path / "g.csv"
    with pytest.raises(SystemExit) as ex:
        main(["ground", str(rec), "-o", str(out)])
    assert ex.value.code in (0, None)
    assert "no world frame" in capsys.readouterr().out
    rows = list(csv.DictReader(open(out, newline="")))
    assert rows and all(r["nx"] == "" for r in rows)
    assert sum(r["status"] == "ok" for r in rows) > 0.95 * len(rows)


def test_cli_bad_recording_is_one_line_error(tmp_path, capsys):
    from vdga.cli import main

    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"not a bag")
    with pytest.raises(SystemExit) as ex:
        main(["ground", str(bad), "-o", str(tmp_path / "g.csv")])
    assert ex.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vdga: error:")

"""tools/bench_ground.py and tools/eval_ground.py run on small inputs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))


def test_bench_ground_small(capsys, tmp_path):
    import os

    import open3d as o3d

    # The bench pins every library to one thread; give the rest of the session its threads back.
    env = {
        k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    }
    threads = o3d.utility.get_max_threads() if hasattr(o3d.utility, "get_max_threads") else None
    try:
        import bench_ground

        args = ["--frames", "6", "--repeats", "1", "--duration", "3", "--walks", "clutter",
                "--sizes", "224x171", "--work", str(tmp_path), "--json"]  # fmt: skip
        assert bench_ground.main(args) == 0
    finally:
        for k, v in env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        if threads is not None:
            o3d.utility.set_max_threads(threads)
    res = json.loads(capsys.readouterr().out)
    assert [(r["size"], r["walk"]) for r in res] == [("224x171", "clutter")]
    r = res[0]
    assert r["frames"] == 6 and r["stride"] == 3
    for k in ("open3d full", "open3d stride", "vdga voxel", "vdga image"):
        assert r[k]["cpu_ms"] > 0
    # Every pipeline finds the simulated floor (truth: the simulator's plane in C); vdga's
    # two methods are within a degree of it on every frame.
    assert r["open3d full"]["err_median_deg"] < 10
    for k in ("vdga voxel", "vdga image"):
        assert r[k]["failed"] == 0 and r[k]["err_p95_deg"] < 1.0, (k, r[k])


def test_eval_no_floor_frames_are_no_plane():
    import eval_ground

    res = eval_ground.no_floor_frames(n=6)
    assert res == {"frames": 6, "ok": 0, "no_plane": 6, "invalid_frame": 0}


def test_eval_table4_and_figure(sim_walk_hallway, tmp_path):
    import eval_ground

    path, _ = sim_walk_hallway
    r = eval_ground.run(Path(path))
    rows = eval_ground.table4([r])
    assert [row["lap"] for row in rows] == ["CW", "CCW"]
    assert rows[0]["dissertation_x"] == [0.67, 3.28]
    fig = eval_ground.figure28([r], tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    assert 0 <= fig["angle_to_mean_deg"]["mean"] < 10


def test_eval_tilt_bias_small(tmp_path, capsys):
    """tools/eval_tilt_bias.py on one 20 s level walk: the calibrated bias is found to a few
    mm/s^2 and its world-frame error is well below the walk-estimated one (seed 1's lateral
    bias, -0.066 m/s^2, is unobservable on a straight walk)."""
    import eval_tilt_bias

    out = tmp_path / "tb.json"
    args = ["--seeds", "1", "--terrains", "level", "--duration", "20", "--json", str(out)]
    assert eval_tilt_bias.main(args) == 0
    d = json.loads(out.read_text())
    assert d["rows"][0]["calibrated_error_m_s2"] < 0.01
    est, cal = d["pooled"]["level/estimated"], d["pooled"]["level/calibrated"]
    assert cal["median"] < 0.7 * est["median"], (est, cal)
    assert "pooled median" in capsys.readouterr().out

"""The gait area on the simulator's recordings (the session's short sim walks)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vdga.gait import build_features, evaluate_phase, evaluate_strike_timing, label_walk

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sim_walk(sim_walk_level):
    from vdga.cli._gait import load_walk

    path, _ = sim_walk_level
    return load_walk(path, ground="depth")


def test_heel_strikes_match_simulator_truth(sim_walk):
    strikes, labels = label_walk(sim_walk)
    r = evaluate_strike_timing(strikes, sim_walk.truth_heel_strike_ns)
    assert r["n_missed"] == 0 and r["n_false"] == 0 and r["n_matched"] >= 4
    assert r["median_abs_ms"] < 10.0  # the target
    err, _ = evaluate_phase(sim_walk.truth_phase, labels.phase)
    assert abs(err.mean) < 0.01 and err.rmse < 0.01


def test_ground_series_from_depth_is_on_imu_clock_and_plausible(sim_walk, sim_walk_level):
    from vdga.io import read_mount

    path, res = sim_walk_level
    g = sim_walk.ground
    assert g.ok.mean() > 0.9
    np.testing.assert_allclose(np.linalg.norm(g.normal_c[g.ok], axis=1), 1.0, atol=1e-6)
    assert 0.1 < np.nanmedian(g.height_m) < 0.8
    # level ground: the world normal is up within the IMU's inclination bias
    tilt = np.degrees(np.arccos(np.clip(g.normal_w[g.ok, 2], -1, 1)))
    assert np.median(tilt) < 8.0
    shift = read_mount(res.mount_path).timeshift_cam_imu_s
    from vdga.io import open_recording
    from vdga.records import StreamKind

    with open_recording(path) as rec:
        cam_t = np.array([r.stamp_ns for r in rec.stream({StreamKind.DEPTH})], dtype=np.int64)
    np.testing.assert_array_equal(g.stamp_ns, cam_t + round(shift * 1e9))
    X, _ = build_features(
        sim_walk.stamp_ns, sim_walk.gyro_rad_s, sim_walk.accel_m_s2, ground=g, features="imu+ground"
    )
    assert X.shape == (sim_walk.stamp_ns.size, 10) and np.isfinite(X[-100:]).all()


def test_bench_tool_runs(tmp_path):
    out = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "bench_gait.py"), "--samples", "300", "--json"],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    rows = json.loads(out.stdout)
    for r in rows.values():
        assert r["online_median_us"] > 0 and r["features"] > 0
        assert r["sklearn_single_predict_us"] > 0

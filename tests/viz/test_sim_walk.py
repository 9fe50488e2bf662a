"""`vdga view`'s loop on a simulated walk: the .rrd holds every stream, against the truth."""

from __future__ import annotations

import numpy as np

from vdga.io import open_recording
from vdga.pipeline import BagSource, run_stream
from vdga.viz import (
    Paths,
    RerunVisualizer,
    open_recording_stream,
    read_rrd_series,
    read_rrd_summary,
)


def test_level_walk_views_match_the_simulator(sim_walk_level, tmp_path):
    path, sim = sim_walk_level
    rrd = tmp_path / "level.rrd"
    rec, _ = open_recording_stream(save=rrd)
    viz = RerunVisualizer(rec, max_visual_rate_hz=5.0)
    with BagSource(path, preload_series=True) as src:
        stats = run_stream(src, viz)
    viz.close()
    rec.disconnect()
    assert stats.frames_processed == sim.n_depth and stats.frames_dropped == 0
    s = read_rrd_summary(rrd)
    # Time series complete; 3-D views at 5 Hz of sensor time.
    assert s.rows[Paths.GYRO] == s.rows[Paths.FSR] == s.rows[Paths.PHASE_TRUE] == sim.n_imu
    assert s.rows[Paths.HEIGHT] <= sim.n_depth and s.rows[Paths.HEIGHT] >= 0.9 * stats.frames_ok
    duration_s = sim.n_depth / 45.0
    for ent in (Paths.DEPTH, Paths.CLOUD, Paths.CAMERA):
        assert abs(s.rows[ent] - 5.0 * duration_s) <= 2, ent
    # Heel strikes from the FSR against the simulator's: the same number, within 30 ms.
    t_hs, _ = read_rrd_series(rrd, Paths.HEEL_STRIKE)
    with open_recording(path) as r:
        true_hs = r.read_truth().heel_strike_ns
    inside = true_hs[(true_hs > t_hs[0] - 1e8) & (true_hs < t_hs[-1] + 1e8)]
    assert len(t_hs) == len(inside)
    assert np.max(np.abs(t_hs - inside)) < 30e6
    # Reference phase (from detected strikes) follows the true phase: wrapped error small.
    t_ref, ref = read_rrd_series(rrd, Paths.PHASE_REF)
    t_true, true = read_rrd_series(rrd, Paths.PHASE_TRUE)
    k = np.searchsorted(t_true, t_ref)
    err = (ref[:, 0] - true[k, 0] + 0.5) % 1.0 - 0.5
    assert np.median(np.abs(err)) < 0.03
    # Level ground: inclinations near 0 deg (the IMU's simulated inclination bias is ~3 deg).
    _, ix = read_rrd_series(rrd, Paths.INCL_X)
    _, iy = read_rrd_series(rrd, Paths.INCL_Y)
    assert abs(np.median(ix)) < 5.0 and abs(np.median(iy)) < 5.0

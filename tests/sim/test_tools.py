"""The sim tools run on small inputs (realism figure, benchmark)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"


def test_sim_realism_tool_writes_figure_and_passes(tmp_path):
    out = tmp_path / "fig.png"
    r = subprocess.run(
        [sys.executable, str(TOOLS / "sim_realism.py"), "--duration", "20", "--out", str(out), "--json"],
        capture_output=True, text=True, check=True, timeout=300,
    )  # fmt: skip
    res = json.loads(r.stdout)
    assert res["pass"] and res["profile_correlation"] >= 0.95
    assert res["dissertation_cadence"]["fsr_lag_ms_max"] < 15.0
    assert out.stat().st_size > 10_000


def test_bench_sim_tool_reports_ratios():
    r = subprocess.run(
        [sys.executable, str(TOOLS / "bench_sim.py"), "--duration", "1", "--json"],
        capture_output=True, text=True, check=True, timeout=300,
    )  # fmt: skip
    res = json.loads(r.stdout)
    assert res["depth_frames"] == 45 and res["imu_samples"] == 100
    assert res["simulate_walk_s"] > 0 and res["ratio_to_raycast"] > 0
    # simulate_walk_s is rounded to 0.01 s, real_time_factor to 0.001: compare within that.
    assert res["real_time_factor"] == pytest.approx(res["simulate_walk_s"] / 1.0, abs=0.006)

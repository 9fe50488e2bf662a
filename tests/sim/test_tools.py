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
        [sys.executable, str(TOOLS / "sim_realism.py"), "--duration", "20", "--out", str(out), "--json",
         "--population", "2", "--population-duration", "12"],
        capture_output=True, text=True, check=True, timeout=300,
    )  # fmt: skip
    res = json.loads(r.stdout)
    assert res["pass"] and res["profile_correlation"] >= 0.95
    assert res["dissertation_cadence"]["fsr_lag_ms_max"] < 15.0
    assert out.stat().st_size > 10_000
    # The population table: the real data read as their READMEs state (gatk: 46 strides of
    # 1.201 s mean, stance 62 %; ipol trial 1-1: median right stride 1.11 s).
    pop = res["population"]
    assert pop["gatk"]["cadence_hz"] == pytest.approx(1 / 1.201, abs=0.01)
    assert pop["gatk"]["stance_pct"] == pytest.approx(62.0, abs=1.5)
    assert pop["gatk"]["shank_strides"] == 2
    trial = {t["trial"]: t for t in pop["ipol_trials"]}
    assert len(trial) == 20 and trial["1-1"]["cadence_hz"] == pytest.approx(1 / 1.11, abs=0.01)
    table = pop["table"]
    assert set(table) >= {"stride frequency (cycles/s)", "stance (% of the stride)"}
    cols = list(table["stride frequency (cycles/s)"])
    assert len(cols) == 7 and cols[1].startswith("simulated young (n=2)")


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

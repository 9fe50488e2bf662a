"""tools/bench_io.py runs end to end on a tiny recording and reports consistent numbers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[2] / "tools" / "bench_io.py"


def test_bench_io_small_run():
    r = subprocess.run(
        [sys.executable, str(TOOL), "--minutes", "0.02", "--format", "mcap", "--json"],
        capture_output=True, text=True, check=False, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)["results"]["mcap"]
    assert res["depth_frames"] == round(0.02 * 60 * 45) == res["decoded_frames"]
    assert res["imu_samples"] == round(0.02 * 60 * 100)
    assert res["decode_fps"] > 0 and res["raw_fps"] > 0
    assert res["peak_rss_mb"] >= res["rss_after_import_mb"] > 0

"""tools/eval_odometry.py runs on a short simulated walk and reports truth-based errors."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

_TOOL = Path(__file__).resolve().parents[2] / "tools" / "eval_odometry.py"


def test_eval_odometry_small(sim_walk_level, capsys):
    spec = importlib.util.spec_from_file_location("eval_odometry", _TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    bag, _ = sim_walk_level
    assert mod.main([str(bag), "--methods", "kiss+imu", "imu-still", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {r["method"]: r for r in out["results"]}
    assert set(rows) == {"kiss+imu", "imu-still"}
    assert out["config"]["point_to_plane"] is True
    k, s = rows["kiss+imu"], rows["imu-still"]
    assert k["frames"] == s["frames"] > 200
    # The floor corrects the drifting IMU tilt and the map lies closer to the floor.
    assert k["tilt_median_deg"] < 0.7 * s["tilt_median_deg"]
    assert k["ground_map_z_p95_m"] < s["ground_map_z_p95_m"]
    assert k["vertical_rms_m"] < 0.03

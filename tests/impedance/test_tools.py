"""tools/eval_impedance.py runs on small inputs and reports accurate synthetic recovery."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))


def test_eval_impedance_quick(capsys):
    import eval_impedance

    assert eval_impedance.main(["--quick", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert len(res["synthetic"]) == 18
    for row in res["synthetic"]:
        assert row["K_err_pct"] < 3.0
    (tv,) = res["time_varying"]
    assert tv["K_rmse"] < 0.03 * tv["K_peak"]
    for row in res["real"]:  # empty when the data is absent
        assert 55 < row["parametric"][0] < 190

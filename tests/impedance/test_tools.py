"""tools/eval_impedance.py runs on small inputs and reports accurate synthetic recovery."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))


def test_eval_impedance_quick(capsys):
    import eval_impedance

    assert eval_impedance.main(["--quick", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert len(res["synthetic"]) == 18
    for row in res["synthetic"]:
        # 5 s records: within 2 % at up to 0.5 N m noise, 10 % at 2 N m (VAF ~80 %).
        assert row["K_err_pct"] < (2.0 if row["noise_nm"] <= 0.5 else 10.0), row
    (tv,) = res["time_varying"]
    assert tv["K_rmse"] < 0.03 * tv["K_peak"]
    fp = res["force_plate"]
    np.testing.assert_allclose(fp["mean"][:3], fp["truth"][:3], rtol=0.02)  # moments, g m^2
    for row in res["walking"]:  # empty when the data is absent
        assert 3.5 < row["quasi_stiffness_nm_per_rad_kg"] < 6.0
    for row in res["real"]:  # empty when the data is absent
        assert 55 < row["parametric"][0] < 190

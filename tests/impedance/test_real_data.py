"""Real ankle perturbation records (reklab_ankle): K, B, I in the README's observed bands."""

from __future__ import annotations

from pathlib import Path

import pytest

from vdga.datasets import load_reklab_ankle
from vdga.impedance import IrfImpedance, SecondOrderImpedance

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "reklab_ankle"

# README "sanity fit" (40 Hz 4th-order Butterworth, central differences): |K| N m/rad, %VAF.
README_K = {"z_pf": 106.0, "z_pf2": 183.4, "z_df": 104.5, "z_df2": 60.0, "z_df3": 158.6}
README_VAF = {"z_pf": 57.6, "z_pf2": 68.1, "z_df": 84.1, "z_df2": 92.6, "z_df3": 86.0}


def _load(name):
    path = DATA / f"{name}.npz"
    if not path.exists():
        pytest.skip(f"reklab_ankle data not present at {DATA}")
    r = load_reklab_ankle(name, DATA.parent)
    return r.position_rad, r.torque_nm, r.rate_hz


@pytest.mark.parametrize("name", list(README_K))
def test_second_order_fit_in_observed_range(name):
    q, tq, rate = _load(name)
    assert rate == pytest.approx(1000.0)
    est = SecondOrderImpedance().estimate(q, tq, rate_hz=rate)
    # Torque is anti-correlated with angle in these records: K, B, I come out negative.
    k = -est.stiffness_nm_per_rad_
    assert 55.0 <= k <= 190.0  # README: observed |K| 60-185
    assert k == pytest.approx(README_K[name], rel=0.03)
    assert 0.2 <= -est.damping_nms_per_rad_ <= 1.3  # README |B| 0.25-1.25
    assert 0.012 <= -est.inertia_kgm2_ <= 0.021  # README |I| 0.014-0.019
    assert est.vaf_ == pytest.approx(README_VAF[name], abs=2.0)


@pytest.mark.parametrize("name", ["z_df2", "z_pf2"])
def test_irf_static_gain_agrees_with_parametric(name):
    q, tq, rate = _load(name)
    irf = IrfImpedance().estimate(q, tq, rate_hz=rate)
    ibk = SecondOrderImpedance().estimate(q, tq, rate_hz=rate)
    assert irf.stiffness_nm_per_rad_ == pytest.approx(ibk.stiffness_nm_per_rad_, rel=0.1)
    assert irf.vaf_ >= ibk.vaf_ - 2.0

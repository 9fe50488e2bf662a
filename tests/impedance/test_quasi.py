"""Quasi-stiffness: known synthetic slopes, and the gatk_gait walking data (skipped if absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vdga import InputError
from vdga.impedance import controlled_dorsiflexion, quasi_stiffness

GATK = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "gatk_gait"


def _synthetic_gait(n_strides=3, rate_hz=100.0, k=-5.0):
    """Strides of 1.2 s: stance 0.7 s with the angle falling then recovering, swing 0.5 s."""
    t = np.arange(round(n_strides * 1.2 * rate_hz)) / rate_hz
    phase = (t % 1.2) / 1.2
    stance = (phase > 0.05) & (phase < 0.62)
    # Dorsiflexion (angle down, plantarflexion positive) to 0.45, then push-off.
    angle = np.where(phase < 0.45, -0.3 * np.sin(np.pi * phase / 0.9), -0.3 + 0.5 * (phase - 0.45))
    moment = k * angle + 0.01 * np.random.default_rng(0).standard_normal(t.size)
    return angle, moment, stance


def test_segments_and_slope_on_synthetic_gait():
    angle, moment, stance = _synthetic_gait()
    segs = controlled_dorsiflexion(angle, stance)
    assert len(segs) == 3
    for s in segs:
        assert stance[s].all()
        assert angle[s.stop - 1] == pytest.approx(angle[s].min())
        qs = quasi_stiffness(angle[s], moment[s])
        assert qs.slope_nm_per_rad == pytest.approx(-5.0, rel=0.02)
        assert qs.r2 > 0.99


def test_incomplete_stance_at_end_is_dropped():
    angle, _, stance = _synthetic_gait()
    cut = np.flatnonzero(stance)[-10]  # record ends inside the last stance
    assert len(controlled_dorsiflexion(angle[:cut], stance[:cut])) == 2


def test_bad_inputs():
    with pytest.raises(InputError, match="same shape"):
        quasi_stiffness(np.zeros(10) + np.arange(10) * 0.01, np.zeros(9))
    with pytest.raises(InputError, match="too short"):
        quasi_stiffness([0.0, 0.1], [1.0, 2.0])
    with pytest.raises(InputError, match="degrees"):
        quasi_stiffness(np.linspace(-100, -60, 20), np.linspace(0, 1, 20))
    with pytest.raises(InputError, match="alike"):
        controlled_dorsiflexion(np.zeros(5), np.ones(4, bool))


def test_gatk_gait_quasi_stiffness():
    """Real treadmill walking (67.2 kg subject): 2 complete stances in 3 s."""
    if not (GATK / "refresults.mat").exists():
        pytest.skip(f"gatk_gait data not present at {GATK}")
    from scipy.io import loadmat

    ref = loadmat(GATK / "refresults.mat")["refresults"]
    raw = np.loadtxt(GATK / "rawdata.txt", comments="%")
    angle, moment = ref[:, 2], ref[:, 8]  # ankle angle rad, moment N m/kg (PF positive)
    segs = controlled_dorsiflexion(angle, raw[:, 14] > 20.0)  # FP2.ForY > 20 N
    assert len(segs) == 2
    for s in segs:
        qs = quasi_stiffness(angle[s], moment[s])
        # Dorsiflexing (angle falling) raises the plantarflexor moment: negative slope of
        # ~5 N m/rad/kg, the top of the dissertation's 1.2-5.0 static-pose DP range.
        assert -6.0 < qs.slope_nm_per_rad < -3.5
        assert qs.r2 > 0.95

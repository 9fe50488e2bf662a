import numpy as np
import pytest

from vdga._errors import InputError
from vdga.gait import TrackerConfig, phase_to_phasor, track_phase, wrap_phase_error


def test_locks_to_cadence_and_smooths_noise():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 30.0, 0.01)
    f_true = 1.0 + 0.1 * np.sin(2 * np.pi * t / 20.0)
    phase = np.cumsum(f_true) * 0.01 % 1.0
    noisy = (phase + rng.normal(0, 0.04, t.size)) % 1.0
    # a slow loop for heavy white noise (4% of the cycle per sample)
    cfg = TrackerConfig(gain_phase=6.0, gain_cadence=4.0, cadence0_hz=0.8)
    ph, f = track_phase(np.rint(t * 1e9).astype(np.int64), phase_to_phasor(noisy), cfg)
    late = t > 5.0
    e_raw = wrap_phase_error(noisy[late], phase[late])
    e_trk = wrap_phase_error(ph[late], phase[late])
    assert np.sqrt(np.mean(e_trk**2)) < 0.5 * np.sqrt(np.mean(e_raw**2))
    assert np.median(np.abs(f[late] - f_true[late])) < 0.03


def test_default_loop_follows_cadence_changes():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 30.0, 0.01)
    f_true = 1.0 + 0.15 * np.sin(2 * np.pi * t / 6.0)
    phase = np.cumsum(f_true) * 0.01 % 1.0
    noisy = (phase + rng.normal(0, 0.01, t.size)) % 1.0
    ph, f = track_phase(np.rint(t * 1e9).astype(np.int64), phase_to_phasor(noisy))
    late = t > 3.0
    assert np.sqrt(np.mean(wrap_phase_error(ph[late], phase[late]) ** 2)) < 0.01
    assert np.median(np.abs(f[late] - f_true[late])) < 0.03


def test_nan_rows_skipped_and_confidence_weighting():
    t = np.rint(np.arange(0.0, 5.0, 0.01) * 1e9).astype(np.int64)
    P = phase_to_phasor(np.arange(500) * 0.01 % 1.0)
    P[:10] = np.nan
    ph, _ = track_phase(t, P)
    assert np.all(np.isnan(ph[:10])) and np.all(np.isfinite(ph[10:]))
    # a zero-length phasor (no information) leaves the prediction untouched
    P2 = P.copy()
    P2[200:] = 0.0
    ph2, f2 = track_phase(t, P2)
    d = np.diff(ph2[201:]) % 1.0
    np.testing.assert_allclose(d, f2[200] * 0.01, atol=1e-9)


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"gain_phase": 0.0}, "gain_phase"), ({"cadence0_hz": 5.0}, "cadence")],
)
def test_bad_config(kw, match):
    with pytest.raises(InputError, match=match):
        TrackerConfig(**kw)

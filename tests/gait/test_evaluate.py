import numpy as np
import pytest

from vdga._errors import InputError
from vdga.gait import (
    evaluate_phase,
    evaluate_strike_prediction,
    evaluate_strike_timing,
    plot_phase_error_histogram,
    wrap_phase_error,
)


def test_wrap_to_half_open_interval():
    e = wrap_phase_error(
        np.array([0.99, 0.01, 0.5, 0.25, 0.0]), np.array([0.0, 0.99, 0.0, 0.75, 0.5])
    )
    np.testing.assert_allclose(e, [-0.01, 0.02, -0.5, -0.5, -0.5], atol=1e-12)
    assert np.all((e >= -0.5) & (e < 0.5))


def test_wrap_scalars_and_leaves_its_inputs_alone():
    assert float(wrap_phase_error(0.9, 0.1)) == pytest.approx(-0.2, abs=1e-12)
    assert float(wrap_phase_error(0.1, 0.9)) == pytest.approx(0.2, abs=1e-12)
    pred, true = np.array([0.95, 0.2]), np.array([0.05, 0.1])
    np.testing.assert_allclose(wrap_phase_error(pred, true), [-0.1, 0.1], atol=1e-12)
    np.testing.assert_array_equal(pred, [0.95, 0.2])  # the in-place steps work on a copy


def test_summary_of_known_errors():
    rng = np.random.default_rng(0)
    y = rng.uniform(0, 1, 20000)
    err = rng.normal(0.02, 0.05, y.size)
    p = (y + err) % 1.0
    y[:100] = np.nan  # unlabelled: ignored
    p[100:150] = np.nan  # labelled, no estimate: counted
    s, e = evaluate_phase(y, p)
    assert s.n == y.size - 150 and s.n_missing == 50 and e.size == s.n
    assert s.mean == pytest.approx(0.02, abs=0.002)
    assert s.std == pytest.approx(0.05, abs=0.002)
    assert s.rmse == pytest.approx(np.sqrt(0.02**2 + 0.05**2), abs=0.002)
    assert s.within_10 == pytest.approx(np.mean(np.abs(err[150:]) <= 0.1), abs=1e-9)
    assert s.as_percent()["mean"] == pytest.approx(100 * s.mean)


def test_no_overlap_raises():
    with pytest.raises(InputError, match="no sample"):
        evaluate_phase(np.array([np.nan, 0.1]), np.array([0.2, np.nan]))


def test_strike_prediction_exact_for_exact_phase_and_cadence():
    t = np.arange(0.0, 20.0, 0.01)
    f = 0.9
    phase = (t * f) % 1.0
    strikes = np.arange(1, 18) / f
    r = evaluate_strike_prediction(
        np.rint(t * 1e9).astype(np.int64), phase, np.full(t.size, f),
        np.rint(strikes * 1e9).astype(np.int64), horizons_s=(0.1, 0.3, 0.5),
    )  # fmt: skip
    for h in (0.1, 0.3, 0.5):
        assert r[h]["n"] == 17
        assert r[h]["median_abs_ms"] < 1e-3
    # a 10% cadence error shows as a growing error with the horizon
    r2 = evaluate_strike_prediction(
        np.rint(t * 1e9).astype(np.int64), phase, np.full(t.size, 1.1 * f),
        np.rint(strikes * 1e9).astype(np.int64),
    )  # fmt: skip
    assert r2[0.1]["median_abs_ms"] < r2[0.3]["median_abs_ms"] < r2[0.5]["median_abs_ms"]
    assert r2[0.5]["mean_ms"] == pytest.approx(-500 * (1 - 1 / 1.1), abs=10)


def test_strike_timing_matches_and_counts():
    truth = np.arange(10) * 1_000_000_000
    det = np.concatenate([truth[:8] + 4_000_000, [8_500_000_000]])
    r = evaluate_strike_timing(det, truth)
    assert r["n_matched"] == 8 and r["n_missed"] == 2
    assert r["median_abs_ms"] == pytest.approx(4.0)


def test_histogram_figure(tmp_path):
    rng = np.random.default_rng(0)
    fig = plot_phase_error_histogram(
        {"IMU": rng.normal(0, 0.15, 500), "IMU + ground": rng.normal(0, 0.07, 500)}
    )
    fig.savefig(tmp_path / "fig29.png")
    assert (tmp_path / "fig29.png").stat().st_size > 1000
    assert len(fig.axes[0].patches) == 2

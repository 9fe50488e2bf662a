import pytest

from tests.gait._synth import synth_walk
from vdga._errors import InputError
from vdga.gait import (
    GaitConfig,
    MlpPhasorRegressor,
    PhasorRegressor,
    TrackerConfig,
    fit_phase_model,
    label_walk,
    run_protocol,
)


@pytest.fixture(scope="module")
def walks():
    train = [
        synth_walk(duration_s=30.0, seed=s, cadence_hz=c, name=f"tr{s}")
        for s, c in [(11, 0.9), (12, 1.1)]
    ]
    test = [synth_walk(duration_s=30.0, seed=13, cadence_hz=1.0, cadence_swing_hz=0.15, name="te")]
    return train, test


def _fit(features, reg, tracker=None):
    return lambda ws, rows: fit_phase_model(
        ws, features=features, regressor=reg, tracker=tracker, rows=rows
    )


@pytest.mark.parametrize("protocol", ["thesis", "honest"])
def test_ground_beats_imu_with_the_dissertations_model(walks, protocol):
    train, test = walks
    a = run_protocol(train, protocol=protocol, fit=_fit("imu", PhasorRegressor()), test_walks=test)
    b = run_protocol(
        train, protocol=protocol, fit=_fit("imu+ground", PhasorRegressor()), test_walks=test
    )
    assert b.errors.rmse < 0.7 * a.errors.rmse
    assert b.errors.within_10 > a.errors.within_10


def test_thesis_split_sizes(walks):
    train, test = walks
    r = run_protocol(train, protocol="thesis", fit=_fit("imu", PhasorRegressor()), test_walks=test)
    n_lab = sum(int(label_walk(w)[1].valid.sum()) for w in train + test)
    assert r.errors.n == pytest.approx(0.3 * n_lab, abs=2)
    assert r.strike_timing["n_missed"] == 0


def test_honest_causal_model_with_tracker_and_strike_prediction(walks):
    train, test = walks
    r = run_protocol(
        train, protocol="honest", test_walks=test,
        fit=_fit("imu+orient+ground+lags", MlpPhasorRegressor(max_iter=60), TrackerConfig()),
    )  # fmt: skip
    assert r.errors.rmse < 0.05 and r.errors.within_10 > 0.95
    assert set(r.strike_prediction) == {0.1, 0.3, 0.5}
    assert r.strike_prediction[0.1]["median_abs_ms"] < 60


def test_honest_blocks_within_one_walk_leave_a_gap(walks):
    seen = []

    def fit(ws, rows):
        seen.append(rows[0].copy())
        return fit_phase_model(ws, features="imu+ground", regressor=PhasorRegressor(), rows=rows)

    w = walks[0][0]
    r = run_protocol([w], protocol="honest", fit=fit, n_blocks=4, gap_s=2.0)
    assert len(r.folds) == 4 and len(seen) == 4
    t = (w.stamp_ns - w.stamp_ns[0]) / 1e9
    for rows, fold in zip(seen, r.folds, strict=True):
        a, b = fold["block"]
        near = (t >= t[a] - 2.0) & (t <= t[b - 1] + 2.0)
        assert not rows[near].any() and rows[~near].all()


def test_leave_one_walk_out(walks):
    train, _ = walks
    r = run_protocol(train, protocol="honest", fit=_fit("imu", PhasorRegressor()))
    assert [f["test"] for f in r.folds] == ["tr11", "tr12"]


def test_bad_protocol(walks):
    with pytest.raises(InputError, match="protocol"):
        run_protocol(walks[0], protocol="random", fit=_fit("imu", PhasorRegressor()))


def test_too_few_labels_is_a_clear_error(walks):
    w = walks[0][0]
    cfg = GaitConfig(fsr_threshold=5.0)  # above the loaded level: no strikes
    with pytest.raises(InputError, match="fsr-threshold"):
        fit_phase_model([w], features="imu", regressor=PhasorRegressor(), config=cfg)

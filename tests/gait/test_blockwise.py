"""Row subsets and row blocks give what the whole-walk computation gives.

fit_phase_model, predict_walk, the thesis protocol and label_phase work on the rows they need
(a block at a time) so that vdga process's memory does not grow with the walk; these tests
hold them to the whole-walk results on a simulated walk with known phase.
"""

from __future__ import annotations

import numpy as np
import pytest

import vdga.gait._labels as labels_mod
import vdga.gait._walks as walks_mod
from tests.gait._synth import synth_walk
from vdga.gait import (
    FeatureSpec,
    GaitWalk,
    GroundSeries,
    PhasorRegressor,
    TrackerConfig,
    evaluate_phase,
    fit_phase_model,
    label_phase,
    label_walk,
    phasor_to_phase,
    predict_walk,
    track_phase,
)
from vdga.gait._models import phase_to_phasor
from vdga.gait._tracker import PhaseTracker, track_block
from vdga.gait._walks import predict_rows_raw, rows_features, walk_features

SPECS = [
    "imu",
    "imu+ground",
    "imu+orient+ground",
    "imu+ground_w",
    "quat+ground_n",
    FeatureSpec(("gyro", "ground_normal", "ground_height"), ground_interp="linear", name="lin"),
    "imu+ground+lags",  # not row-local: built on the whole walk, then indexed
]


@pytest.fixture(scope="module")
def walk():
    w = synth_walk(duration_s=40.0, seed=3)
    # The ground from 2 s on (the first rows have no ground predictors: NaN, no estimate),
    # no plane from 5 to 9 s and in scattered frames (the last known plane stands in).
    g = w.ground
    k = int(np.searchsorted(g.stamp_ns, w.stamp_ns[0] + 2_000_000_000))
    t, n, h = g.stamp_ns[k:], g.normal_c[k:].copy(), g.height_m[k:].copy()
    s = (t - w.stamp_ns[0]) / 1e9
    n[(s > 5.0) & (s < 9.0)] = np.nan
    h[np.random.default_rng(4).random(t.size) < 0.05] = np.nan
    return GaitWalk(
        w.name, w.stamp_ns, w.gyro_rad_s, w.accel_m_s2, w.quat_xyzw, w.fsr_stamp_ns, w.fsr_v,
        GroundSeries(t, n, h, g.normal_c[k:]), w.truth_phase, w.truth_heel_strike_ns,
    )  # fmt: skip


@pytest.mark.parametrize("features", SPECS)
def test_rows_features_equal_the_whole_walks_rows(walk, features):
    spec = FeatureSpec.parse(features)
    whole = walk_features(walk, spec)
    rng = np.random.default_rng(0)
    idx = np.sort(rng.choice(walk.stamp_ns.size, 700, replace=False))
    np.testing.assert_array_equal(rows_features(walk, spec, idx), whole[idx])
    # Blocks: from before the first plane, inside the 4 s without one, a single row.
    for a, b in [(0, 150), (123, 2000), (650, 850), (700, 701), (3000, 4000)]:
        np.testing.assert_array_equal(rows_features(walk, spec, slice(a, b)), whole[a:b])
    # Rows before the first plane have no ground predictors, in a block as in the walk.
    assert np.isnan(whole[0]).any() == spec.uses_ground


def test_row_local_is_no_lags_and_no_filters():
    assert FeatureSpec.parse("imu+ground").row_local
    assert not FeatureSpec.parse("imu+lags").row_local


def _whole_walk_prediction(model, walk, track=True):
    # The whole-walk computation that predict_walk replaced (all rows at once).
    X = walk_features(walk, model.features)
    ok = np.all(np.isfinite(X), axis=1)
    P = np.full((X.shape[0], 2), np.nan)
    P[ok] = model.predict_phasor(X[ok])
    raw = np.full(X.shape[0], np.nan)
    raw[ok] = phasor_to_phase(P[ok])
    if not track:
        return raw, raw, np.full(raw.shape, np.nan)
    phase, f = track_phase(walk.stamp_ns, P, model.tracker)
    return raw, phase, f


@pytest.mark.parametrize("features", ["imu+ground", "imu+ground+lags"])
def test_predict_walk_in_blocks_equals_the_whole_walk(walk, features, monkeypatch):
    model = fit_phase_model(
        [walk], features=features, regressor=PhasorRegressor(), tracker=TrackerConfig()
    )
    want = _whole_walk_prediction(model, walk)
    monkeypatch.setattr(walks_mod, "_PREDICT_BLOCK", 333)  # many blocks, a ragged last one
    got = predict_walk(model, walk)
    for key, w in zip(("raw_phase", "phase", "cadence_hz"), want, strict=True):
        np.testing.assert_allclose(got[key], w, rtol=0, atol=1e-12, err_msg=key)
        assert np.array_equal(np.isnan(got[key]), np.isnan(w))
    # And the estimate is a real one: near the truth after the tracker locks in.
    late = slice(walk.stamp_ns.size // 2, None)
    err, _ = evaluate_phase(walk.truth_phase[late], got["phase"][late])
    assert err.rmse < 0.05


def test_predict_rows_raw_equals_the_whole_walks_raw_phase(walk, monkeypatch):
    model = fit_phase_model([walk], features="imu+ground", regressor=PhasorRegressor())
    raw, _, _ = _whole_walk_prediction(model, walk, track=False)
    monkeypatch.setattr(walks_mod, "_PREDICT_BLOCK", 250)
    idx = np.flatnonzero(np.random.default_rng(1).random(walk.stamp_ns.size) < 0.3)
    got = predict_rows_raw(model, walk, idx)
    np.testing.assert_allclose(got, raw[idx], rtol=0, atol=1e-12)
    assert np.array_equal(np.isnan(got), np.isnan(raw[idx]))
    # Before the first plane (2 s, ~200 rows): no ground predictors, no estimate.
    early, late = idx < 150, idx > 250
    assert early.any() and np.isnan(got[early]).all() and np.isfinite(got[late]).all()


def test_track_block_in_pieces_equals_track_phase():
    rng = np.random.default_rng(2)
    t_ns = np.cumsum(rng.integers(9_000_000, 11_000_000, 3000)).astype(np.int64)
    P = phase_to_phasor((t_ns - t_ns[0]) / 1e9 % 1.0) * rng.uniform(0.5, 1.2, (t_ns.size, 1))
    P[rng.random(t_ns.size) < 0.05] = np.nan
    want_ph, want_f = track_phase(t_ns, P)
    tr = PhaseTracker(TrackerConfig())
    ph, f = np.full(t_ns.size, np.nan), np.full(t_ns.size, np.nan)
    t_s = (t_ns - t_ns[0]) / 1e9
    for a, b in [(0, 1), (1, 700), (700, 701), (701, 3000)]:
        track_block(tr, t_s[a:b], P[a:b], ph[a:b], f[a:b])
    np.testing.assert_array_equal(ph, want_ph)
    np.testing.assert_array_equal(f, want_f)


def test_label_phase_in_blocks_equals_one_block(walk, monkeypatch):
    strikes = walk.truth_heel_strike_ns
    one = label_phase(walk.stamp_ns, strikes)
    monkeypatch.setattr(labels_mod, "_BLOCK", 97)
    blocks = label_phase(walk.stamp_ns, strikes)
    np.testing.assert_array_equal(blocks.phase, one.phase)
    np.testing.assert_array_equal(blocks.stride_index, one.stride_index)
    # Labelled from the true strikes, the labels are the true phase (linear within a stride
    # while the simulated cadence drifts slowly: within 1% of the cycle).
    ok = np.isfinite(one.phase)
    assert ok.mean() > 0.9
    assert np.abs((one.phase[ok] - walk.truth_phase[ok] + 0.5) % 1 - 0.5).max() < 0.01


def test_fit_on_allowed_rows_equals_a_fit_on_the_whole_walks_rows(walk):
    spec = FeatureSpec.parse("imu+ground", rate_hz=100.0)
    _, labels = label_walk(walk)
    allowed = np.zeros(walk.stamp_ns.size, bool)
    allowed[::3] = True
    allowed[: walk.stamp_ns.size // 4] = False
    model = fit_phase_model([walk], [allowed], features="imu+ground", regressor=PhasorRegressor())
    X = walk_features(walk, spec)
    m = labels.valid & np.all(np.isfinite(X), axis=1) & allowed
    ref = PhasorRegressor().fit(X[m], labels.phase[m])
    assert model.meta["n_samples"] == int(m.sum())
    np.testing.assert_array_equal(model.x_mean, ref.x_mean_)
    np.testing.assert_array_equal(model.layers[0]["W"], ref.coef_.T)


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_fit_consuming_equals_fit_and_fit_leaves_its_input_alone(walk, alpha):
    X = rows_features(walk, FeatureSpec.parse("imu+ground"), slice(300, None))
    y = walk.truth_phase[300:]
    X0 = X.copy()
    ref = PhasorRegressor(alpha=alpha).fit(X, y)
    np.testing.assert_array_equal(X, X0)  # the public fit copies
    got = PhasorRegressor(alpha=alpha)._fit_consuming(X, y)
    assert not np.array_equal(X, X0)  # standardised in place: the copy it spares
    np.testing.assert_array_equal(got.coef_, ref.coef_)
    np.testing.assert_array_equal(got.intercept_, ref.intercept_)
    np.testing.assert_array_equal(got.x_scale_, ref.x_scale_)
    err, _ = evaluate_phase(y, got.predict(X0))
    assert err.rmse < 0.1  # and it is a fit: X_b predicts the phase

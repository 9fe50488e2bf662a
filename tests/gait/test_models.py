import json

import numpy as np
import pytest
from sklearn.model_selection import cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from tests._contract import EstimatorContract
from vdga._errors import ConfigError, InputError
from vdga.gait import (
    FeatureSpec,
    MlpPhasorRegressor,
    PhaseModel,
    PhasorRegressor,
    TrackerConfig,
    load_model,
    phase_to_phasor,
    save_model,
    wrap_phase_error,
)


def _linear_phasor_data(n=2000, seed=0):
    """Predictors that are a known linear mix of the phasor: OLS must recover phase exactly."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(0, 1, n)
    M = rng.normal(size=(2, 5))
    X = phase_to_phasor(y) @ M + rng.normal(size=5)
    return X, y


class TestPhasorRegressor(EstimatorContract):
    estimator_class = PhasorRegressor

    def run_action(self, est):
        X, y = _linear_phasor_data(200)
        return est.fit(X, y)

    def test_recovers_phase_from_linear_phasor_mix(self):
        X, y = _linear_phasor_data()
        est = PhasorRegressor().fit(X, y)
        assert np.max(np.abs(wrap_phase_error(est.predict(X), y))) < 1e-9
        assert est.score(X, y) > -1e-9
        assert est.coef_.shape == (2, 5)

    def test_works_in_pipeline_and_cross_validation(self):
        X, y = _linear_phasor_data(600)
        rng = np.random.default_rng(1)
        Xn = X + rng.normal(0, 0.05, X.shape)
        pipe = make_pipeline(StandardScaler(), PhasorRegressor(alpha=1.0))
        scores = cross_val_score(pipe, Xn, y, cv=3)
        assert scores.shape == (3,) and np.all(scores < 0) and np.all(scores > -0.05)
        assert pipe.get_params()["phasorregressor__alpha"] == 1.0

    @pytest.mark.parametrize(
        ("X", "y", "match"),
        [
            (np.zeros((3, 2)), np.array([0.1, 0.2]), "rows"),
            (np.zeros((3, 2)), np.array([0.1, 0.2, 1.5]), r"\[0, 1\)"),
            (np.full((3, 2), np.nan), np.array([0.1, 0.2, 0.3]), "NaN"),
            (np.zeros(3), np.array([0.1, 0.2, 0.3]), "2-D"),
        ],
    )
    def test_bad_inputs(self, X, y, match):
        with pytest.raises(InputError, match=match):
            PhasorRegressor().fit(X, y)


class TestMlpPhasorRegressor(EstimatorContract):
    estimator_class = MlpPhasorRegressor

    def make_estimator(self):
        return MlpPhasorRegressor(max_iter=20)

    def run_action(self, est):
        X, y = _linear_phasor_data(300)
        return est.fit(X, y)

    def test_learns_a_nonlinear_map(self):
        rng = np.random.default_rng(3)
        y = rng.uniform(0, 1, 3000)
        a = 2 * np.pi * y
        # features nonlinear in the phase: a linear phasor fit cannot unpack them well
        X = np.stack([np.cos(a) ** 3, np.sin(2 * a), np.tanh(3 * np.sin(a)), np.cos(3 * a)], 1)
        lin = PhasorRegressor().fit(X[:2000], y[:2000])
        mlp = MlpPhasorRegressor(max_iter=300, random_state=0).fit(X[:2000], y[:2000])
        e_lin = -lin.score(X[2000:], y[2000:])
        e_mlp = -mlp.score(X[2000:], y[2000:])
        assert e_mlp < 0.03 and e_mlp < 0.5 * e_lin


def _model(kind="mlp"):
    X, y = _linear_phasor_data(500)
    spec = FeatureSpec(("gyro", "ground_normal"), name="custom")
    X = np.hstack([X, X[:, :1]])
    reg = (MlpPhasorRegressor(max_iter=30) if kind == "mlp" else PhasorRegressor()).fit(X, y)
    return (
        PhaseModel.from_regressor(reg, spec, tracker=TrackerConfig(), meta={"walks": ["a"]}),
        reg,
        X,
    )


@pytest.mark.parametrize("kind", ["mlp", "phasor"])
def test_json_round_trip_predicts_identically(tmp_path, kind):
    model, reg, X = _model(kind)
    path = save_model(tmp_path / "m.json", model)
    loaded = load_model(path)
    np.testing.assert_allclose(loaded.predict_phasor(X), reg.predict_phasor(X), atol=1e-12)
    assert loaded.features == model.features
    assert loaded.tracker == model.tracker
    d = json.loads(path.read_text())
    assert d["version"] == 1 and d["feature_names"] == model.features.names
    assert d["regressor"]["x_mean"] and d["regressor"]["layers"]


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.pop("format"), "format tag"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d["regressor"].update(kind="pickle"), "unknown regressor"),
        (lambda d: d["regressor"]["x_mean"].pop(), "scaler"),
        (lambda d: d["regressor"]["layers"][0].update(W=[[1.0]]), "chain"),
        (lambda d: d.update(feature_names=["x"]), "feature_names"),
        (lambda d: d["features"].update(groups=["os.system"]), "features/tracker"),
    ],
)
def test_load_rejects_malformed(tmp_path, mutate, match):
    model, _, _ = _model("phasor")
    d = model.to_dict()
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=match):
        load_model(p)


def test_load_refuses_pickle_and_missing(tmp_path):
    import pickle

    p = tmp_path / "m.pkl"
    p.write_bytes(pickle.dumps({"format": "vdga-gait-phase-model"}))
    with pytest.raises(ConfigError, match="not a JSON"):
        load_model(p)
    with pytest.raises(ConfigError, match="no such"):
        load_model(tmp_path / "absent.json")

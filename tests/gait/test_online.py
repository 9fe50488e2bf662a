import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests._contract import EstimatorContract
from tests.gait._synth import synth_walk
from vdga._errors import InputError
from vdga.gait import (
    MlpPhasorRegressor,
    OnlinePhaseEstimator,
    PhasorRegressor,
    TrackerConfig,
    fit_phase_model,
    predict_walk,
)
from vdga.gait._online import _up_in_sensor


@pytest.fixture(scope="module")
def walk():
    return synth_walk(duration_s=20.0, seed=5)


@pytest.fixture(scope="module")
def lag_model(walk):
    return fit_phase_model(
        [walk], features="imu+orient+ground+lags", regressor=MlpPhasorRegressor(max_iter=40),
        tracker=TrackerConfig(),
    )  # fmt: skip


def _run_online(model, walk, **kw):
    est = OnlinePhaseEstimator(model=model, **kw).reset()
    g = walk.ground
    k = 0
    out = np.full((walk.stamp_ns.size, 3), np.nan)
    for i, t in enumerate(walk.stamp_ns):
        while k < g.stamp_ns.size and g.stamp_ns[k] <= t:
            est.update_plane(int(g.stamp_ns[k]), g.normal_c[k], float(g.height_m[k]))
            k += 1
        est.estimate(int(t), walk.gyro_rad_s[i], walk.accel_m_s2[i], walk.quat_xyzw[i])
        out[i] = est.raw_phase_, est.phase_, est.cadence_hz_
    return out


class TestOnlinePhaseEstimator(EstimatorContract):
    estimator_class = OnlinePhaseEstimator

    def make_estimator(self):
        w = synth_walk(duration_s=6.0, seed=1)
        model = fit_phase_model([w], features="imu", regressor=PhasorRegressor())
        return OnlinePhaseEstimator(model=model)

    def run_action(self, est):
        return est.estimate(0, np.zeros(3), np.array([0.0, 0.0, 9.8]))

    def test_online_equals_batch(self, walk, lag_model):
        batch = predict_walk(lag_model, walk)
        online = _run_online(lag_model, walk)
        np.testing.assert_allclose(online[:, 0], batch["raw_phase"], atol=1e-9, equal_nan=True)
        np.testing.assert_allclose(online[:, 1], batch["phase"], atol=1e-9, equal_nan=True)
        np.testing.assert_allclose(online[:, 2], batch["cadence_hz"], atol=1e-9, equal_nan=True)
        first = int(np.argmax(np.isfinite(online[:, 1])))
        assert walk.stamp_ns[first] >= walk.ground.stamp_ns[0]  # waits for the first plane

    def test_time_to_strike(self, walk, lag_model):
        est = OnlinePhaseEstimator(model=lag_model).reset()
        est.update_plane(0, walk.ground.normal_c[0], float(walk.ground.height_m[0]))
        est.estimate(
            int(walk.stamp_ns[0]), walk.gyro_rad_s[0], walk.accel_m_s2[0], walk.quat_xyzw[0]
        )
        assert est.time_to_heel_strike_s_ == pytest.approx((1 - est.phase_) / est.cadence_hz_)

    def test_needs_model_and_orientation(self, lag_model):
        with pytest.raises(InputError, match="needs model"):
            OnlinePhaseEstimator().estimate(0, np.zeros(3), np.zeros(3))
        with pytest.raises(InputError, match="orientation"):
            OnlinePhaseEstimator(model=lag_model).estimate(0, np.zeros(3), np.zeros(3))


def test_up_in_sensor_matches_scipy():
    q = Rotation.random(50, random_state=0).as_quat()
    ref = Rotation.from_quat(q).inv().apply([0, 0, 1.0])
    got = np.array([_up_in_sensor(qi) for qi in q])
    np.testing.assert_allclose(got, ref, atol=1e-12)
    assert math.isclose(np.linalg.norm(got[0]), 1.0)

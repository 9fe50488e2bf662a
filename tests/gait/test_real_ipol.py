"""Phase labels from hand-checked heel strikes and phase models on real foot-IMU walks."""

from functools import partial
from pathlib import Path

import numpy as np
import pytest

from vdga.datasets import load_ipol_gait
from vdga.gait import GaitWalk, PhasorRegressor, fit_phase_model, label_walk, run_protocol

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "ipol_gait" / "GaitData"


def _walk(code: str) -> GaitWalk:
    t = load_ipol_gait(code, "right", DATA.parents[1])  # packet time, hand-checked events
    sl = t.walking()
    return GaitWalk(
        code, t.stamp_ns[sl], t.gyro_rad_s[sl], t.accel_m_s2[sl], None, np.zeros(0, np.int64),
        np.zeros(0), heel_strike_ns=t.heel_strike_ns,
    )  # fmt: skip


@pytest.fixture(scope="module")
def walks():
    if not DATA.exists():
        pytest.skip("ipol_gait data not available")
    return [_walk(c) for c in ("1-1", "3-1", "5-1")], [_walk(c) for c in ("12-1", "14-1")]


def test_labels_from_hand_checked_strikes(walks):
    train, test = walks
    for w in train + test:
        strikes, labels = label_walk(w)
        np.testing.assert_array_equal(strikes, w.heel_strike_ns)  # given events, no FSR
        stride = labels.stride_s[labels.stride_ok]
        assert 0.9 < np.median(stride) < 1.4  # the README's median right strides 0.99-1.23 s
        assert labels.valid.mean() > 0.8  # the U-turn / start-stop strides may be excluded
        assert labels.n_excluded <= 2


def test_lags_halve_the_error_on_new_subjects(walks):
    train, test = walks
    res = {}
    for name, feats, alpha in (("X_a", "imu", 0.0), ("lags", "imu+lags", 1.0)):
        fit = partial(fit_phase_model, features=feats, regressor=PhasorRegressor(alpha=alpha))
        res[name] = run_protocol(train, protocol="honest", fit=fit, test_walks=test).errors
    # Instantaneous foot-IMU least squares is about as poor as the dissertation's X_a
    # (15.6% sd); causal lags of the same signals roughly halve the error.
    assert 0.10 < res["X_a"].rmse < 0.25
    assert res["lags"].rmse < 0.6 * res["X_a"].rmse
    assert res["lags"].within_10 > res["X_a"].within_10 + 0.2

"""TiltBiasCorrector with a known accelerometer bias (``accel_bias_m_s2``), against truth.

On a straight walk the accelerometer bias cannot be told from a tilt (the shank swings about
its lateral axis, so that axis' bias component looks exactly like a roll of the world): the
fit without a known bias keeps an error of about |b_horizontal| / g. Given the bias (e.g. from
``vdga calibrate-accel``), the tilt is recovered to the orientation noise's floor."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.geometry.test_tilt import TRUE_BIAS, inclination_err_deg, synthetic_imu
from vdga._errors import InputError
from vdga.geometry import TiltBiasCorrector

INNER = slice(300, -300)  # the first/last 3 s see half the low-pass


@pytest.fixture(scope="module")
def straight():
    return synthetic_imu(turning=False, seed=4)


def _tilt_err_deg(est, t, tilt):
    return np.degrees(np.linalg.norm(est.tilt_at(t) - tilt, axis=1))[INNER]


def test_straight_walk_bias_is_unobservable_without_it(straight):
    """Without the bias the straight walk's tilt is off by about the bias' angle (> 0.3 deg
    here: TRUE_BIAS has 0.05 m/s^2 along the swing axis alone)."""
    t, q, a, _, tilt = straight
    err = _tilt_err_deg(TiltBiasCorrector().fit(t, q, a), t, tilt)
    assert np.median(err) > 0.25, np.median(err)


@pytest.mark.parametrize("bias_error_m_s2", [0.0, 0.01])
def test_straight_walk_with_known_bias(straight, bias_error_m_s2):
    """With the bias known exactly, or to 1 mg (0.01 m/s^2, what a static multi-pose
    calibration gives), the tilt is recovered to < 0.15 deg median (0.01 / g = 0.06 deg)."""
    t, q, a, R_true, tilt = straight
    known = TRUE_BIAS + bias_error_m_s2 * np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
    est = TiltBiasCorrector(accel_bias_m_s2=known).fit(t, q, a)
    err = _tilt_err_deg(est, t, tilt)
    assert np.median(err) < 0.15, np.median(err)
    assert np.percentile(err, 95) < 0.3
    # The known bias is held fixed, not re-estimated.
    np.testing.assert_allclose(est.accel_bias_m_s2_, known)
    base = _tilt_err_deg(TiltBiasCorrector().fit(t, q, a), t, tilt)
    assert np.median(err) < 0.5 * np.median(base)
    fixed = inclination_err_deg(est.correct(t, q), R_true)[INNER]
    assert np.median(fixed) < 0.45  # 0.3 deg orientation noise per axis sets the floor


def test_simulated_straight_walk_with_the_devices_bias():
    """A 30 s simulated level walk (seed 3: lateral bias -0.09 m/s^2, the worst case): the
    orientation's inclination error through the corrector falls from ~0.7 deg to ~0.45 deg
    median (the 0.3 deg per-axis orientation noise is not smoothed here: ~0.35 deg floor)
    when the device's bias is given to 1 mg."""
    from vdga.sim import WalkConfig, WalkSimulator

    sim = WalkSimulator(WalkConfig(terrain="level", duration_s=30.0, seed=3))
    ws = list(sim.windows(render=False))
    t = np.concatenate([w.imu_stamp_ns for w in ws])
    q = np.concatenate([w.quat_xyzw for w in ws])
    a = np.concatenate([w.accel_m_s2 for w in ws])
    R_true = Rotation.from_matrix(np.concatenate([w.T_world_imu for w in ws])[:, :3, :3])
    b_true = sim.imu_model.accel_bias
    assert abs(b_true[1]) > 0.05  # the case this test is about
    est0 = TiltBiasCorrector().fit(t, q, a)
    est1 = TiltBiasCorrector(accel_bias_m_s2=b_true + np.array([0.01, 0.0, -0.005])).fit(t, q, a)
    e0 = np.median(inclination_err_deg(est0.correct(t, q), R_true)[INNER])
    e1 = np.median(inclination_err_deg(est1.correct(t, q), R_true)[INNER])
    assert e1 < 0.5 and e1 < 0.7 * e0, (e0, e1)


@pytest.mark.parametrize("bad", [[0.1, 0.2], [0.0, np.nan, 0.0], [0.0, 0.0, 9.81], "abc"])
def test_bad_known_bias_raises(straight, bad):
    t, q, a, _, _ = straight
    with pytest.raises(InputError, match="accel_bias_m_s2"):
        TiltBiasCorrector(accel_bias_m_s2=bad).fit(t[:1000], q[:1000], a[:1000])

"""Force-plate inertia (ch. 2): recover a known plate from an unloaded run, then compensate."""

from __future__ import annotations

import numpy as np
import pytest

from tests._contract import EstimatorContract
from vdga import InputError
from vdga.impedance import ForcePlateInertia, inertia_tensor, simulate_force_plate


def _kin(run):
    return (run.angular_velocity_rad_s, run.angular_acceleration_rad_s2, run.velocity_m_s,
            run.acceleration_m_s2)  # fmt: skip


def _fit(run, **kw):
    return ForcePlateInertia(**kw).estimate(*_kin(run), run.force_n, run.torque_nm)


@pytest.fixture(scope="module")
def run():
    return simulate_force_plate(duration_s=20.0, random_state=2)


class TestForcePlateContract(EstimatorContract):
    estimator_class = ForcePlateInertia

    def run_action(self, est):
        r = simulate_force_plate(duration_s=2.0)
        return est.estimate(*_kin(r), r.force_n, r.torque_nm)


def test_recovers_table1_plate(run):
    est = _fit(run)
    true = run.theta
    np.testing.assert_allclose(est.moments_kgm2_, true[0:3], rtol=0.02)
    np.testing.assert_allclose(est.products_kgm2_, true[3:6], atol=5e-4)  # kg m^2
    np.testing.assert_allclose(est.com_m_, true[6:9], atol=3e-4)  # m
    np.testing.assert_allclose(est.torque_bias_nm_, true[9:12], atol=0.01)
    np.testing.assert_allclose(est.force_bias_n_, true[12:15], atol=0.05)
    assert (est.vaf_torque_ > 95).all() and (est.vaf_force_ > 95).all()


def test_compensation_leaves_the_subject_wrench(run):
    est = _fit(run)
    trial = simulate_force_plate(duration_s=5.0, random_state=9, torque_noise_nm=0.0,
                                 force_noise_n=0.0)  # fmt: skip
    rng = np.random.default_rng(1)
    subject_t = rng.normal(0, 5.0, trial.torque_nm.shape)
    f_i, t_i = est.inertial_wrench(*_kin(trial))
    residual = trial.torque_nm + subject_t - t_i
    # What is left is the subject's torque, to well under 1 % of the plate's own torque.
    err = np.abs(residual - subject_t).max()
    assert err < 0.01 * np.abs(trial.torque_nm).max() + 0.02
    np.testing.assert_allclose(f_i, trial.force_n, atol=0.1)


def test_inertia_tensor_is_symmetric():
    inertia = inertia_tensor([1.0, 2.0, 3.0], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(inertia, inertia.T)
    assert inertia[1, 2] == 0.1 and inertia[0, 2] == 0.2 and inertia[0, 1] == 0.3


def test_bad_inputs(run):
    w, dw, v, a = _kin(run)
    with pytest.raises(InputError, match=r"shape \(N, 3\)"):
        ForcePlateInertia().estimate(w[:, :2], dw, v, a, run.force_n, run.torque_nm)
    with pytest.raises(InputError, match="expected"):
        ForcePlateInertia().estimate(w, dw[:-1], v, a, run.force_n, run.torque_nm)
    bad = run.torque_nm.copy()
    bad[3, 1] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        ForcePlateInertia().estimate(w, dw, v, a, run.force_n, bad)
    with pytest.raises(InputError, match="too few"):
        ForcePlateInertia().estimate(w[:10], dw[:10], v[:10], a[:10], run.force_n[:10],
                                     run.torque_nm[:10])  # fmt: skip
    with pytest.raises(InputError, match="call estimate"):
        ForcePlateInertia().inertial_wrench(w, dw, v, a)

"""Impedance estimators against simulated ankles with known K, B, I (and K(t))."""

from __future__ import annotations

import numpy as np
import pytest

from tests._contract import EstimatorContract
from vdga import ConfigError, InputError
from vdga.impedance import (
    EnsembleTimeVaryingImpedance,
    ImpedanceEstimator,
    IrfImpedance,
    SecondOrderImpedance,
    simulate_ankle,
    simulate_ankle_ensemble,
)

TRUTH = dict(stiffness_nm_per_rad=150.0, damping_nms_per_rad=1.1, inertia_kgm2=0.017)


@pytest.fixture(scope="module")
def record():
    return simulate_ankle(**TRUTH, duration_s=20.0, torque_noise_nm=0.5, random_state=3)


@pytest.fixture(scope="module")
def ensemble():
    return simulate_ankle_ensemble(n_trials=50, random_state=4)


class TestSecondOrderContract(EstimatorContract):
    estimator_class = SecondOrderImpedance

    def run_action(self, est):
        rec = simulate_ankle(duration_s=2.0, random_state=0)
        return est.estimate(rec.angle_rad, rec.torque_nm, rate_hz=rec.rate_hz)


class TestIrfContract(EstimatorContract):
    estimator_class = IrfImpedance

    def run_action(self, est):
        rec = simulate_ankle(duration_s=3.0, random_state=0)
        return est.estimate(rec.angle_rad, rec.torque_nm, rate_hz=rec.rate_hz)


class TestTimeVaryingContract(EstimatorContract):
    estimator_class = EnsembleTimeVaryingImpedance

    def run_action(self, est):
        ens = simulate_ankle_ensemble(n_trials=5, random_state=0)
        return est.estimate(ens.angle_rad, ens.torque_nm, rate_hz=ens.rate_hz)


def test_one_family():
    for cls in (SecondOrderImpedance, IrfImpedance, EnsembleTimeVaryingImpedance):
        assert issubclass(cls, ImpedanceEstimator)


@pytest.mark.parametrize("derivative", ["gradient", "savgol"])
def test_second_order_recovers_k_b_i(record, derivative):
    est = SecondOrderImpedance(derivative=derivative).estimate(
        record.angle_rad, record.torque_nm, rate_hz=record.rate_hz
    )
    assert est.stiffness_nm_per_rad_ == pytest.approx(150.0, rel=0.01)
    assert est.damping_nms_per_rad_ == pytest.approx(1.1, rel=0.05)
    assert est.inertia_kgm2_ == pytest.approx(0.017, rel=0.05)
    assert est.vaf_ > 98.0
    assert est.r2_ == pytest.approx(est.vaf_ / 100, abs=1e-6)
    assert est.torque_pred_nm_.shape == record.torque_nm.shape


def test_second_order_offset_and_angle_offset():
    rec = simulate_ankle(**TRUTH, duration_s=5.0, offset_nm=-7.0, random_state=5)
    angle = rec.angle_rad + 0.2  # the model's K q + offset absorbs a neutral-angle shift
    est = SecondOrderImpedance().estimate(angle, rec.torque_nm, rate_hz=rec.rate_hz)
    assert est.stiffness_nm_per_rad_ == pytest.approx(150.0, rel=0.02)
    assert est.offset_nm_ == pytest.approx(-7.0 - 150.0 * 0.2, abs=0.5)


def test_outlier_rejection_removes_torque_spikes():
    rec = simulate_ankle(**TRUTH, duration_s=10.0, random_state=6)
    torque = rec.torque_nm.copy()
    rng = np.random.default_rng(0)
    # Sudden contractions: 2 % of samples get a large torque burst.
    idx = rng.choice(torque.size, torque.size // 50, replace=False)
    torque[idx] += rng.choice([-1, 1], idx.size) * 25.0
    plain = SecondOrderImpedance(lowpass_hz=None).estimate(
        rec.angle_rad, torque, rate_hz=rec.rate_hz
    )
    robust = SecondOrderImpedance(lowpass_hz=None, outlier_sd=2.5).estimate(
        rec.angle_rad, torque, rate_hz=rec.rate_hz
    )
    assert robust.n_outliers_ >= idx.size * 0.9
    assert robust.vaf_ > plain.vaf_ + 10
    assert (
        abs(robust.inertia_kgm2_ - 0.017) < abs(plain.inertia_kgm2_ - 0.017)
        or abs(robust.inertia_kgm2_ - 0.017) < 0.002
    )


def test_irf_static_gain_and_moments(record):
    est = IrfImpedance().estimate(record.angle_rad, record.torque_nm, rate_hz=record.rate_hz)
    assert est.rate_hz_ == pytest.approx(100.0)
    assert est.irf_lags_s_.size == est.irf_nm_per_rad_.size == 9
    assert est.stiffness_nm_per_rad_ == pytest.approx(150.0, rel=0.02)
    assert est.damping_nms_per_rad_ == pytest.approx(1.1, rel=0.15)
    assert est.inertia_kgm2_ == pytest.approx(0.017, rel=0.25)
    assert est.vaf_ > 95.0


def test_irf_of_pure_spring_is_a_delta():
    rec = simulate_ankle(stiffness_nm_per_rad=80.0, damping_nms_per_rad=0.0, inertia_kgm2=0.0,
                         duration_s=10.0, torque_noise_nm=0.1, random_state=7)  # fmt: skip
    est = IrfImpedance().estimate(rec.angle_rad, rec.torque_nm, rate_hz=rec.rate_hz)
    h = est.irf_nm_per_rad_
    centre = h.size // 2
    # Lags off zero are small (not zero: the decimated input barely excites the band near
    # Nyquist, where least squares is free to put some weight).
    assert h[centre] == pytest.approx(80.0, rel=0.05)
    assert np.abs(np.delete(h, centre)).max() < 0.05 * 80.0
    assert est.stiffness_nm_per_rad_ == pytest.approx(80.0, rel=0.01)
    assert abs(est.damping_nms_per_rad_) < 0.1
    assert abs(est.inertia_kgm2_) < 0.003


def test_time_varying_recovers_stiffness_profile(ensemble):
    est = EnsembleTimeVaryingImpedance().estimate(
        ensemble.angle_rad, ensemble.torque_nm, rate_hz=ensemble.rate_hz
    )
    idx = np.round(est.time_s_ * ensemble.rate_hz).astype(int)
    k_true = ensemble.stiffness_nm_per_rad[idx]
    inner = slice(1, -1)  # first/last bins sit on the filter edges
    err = est.stiffness_nm_per_rad_[inner] - k_true[inner]
    assert np.sqrt(np.mean(err**2)) < 0.03 * k_true.max()
    assert np.abs(err).max() < 0.05 * k_true.max()
    assert np.median(est.damping_nms_per_rad_) == pytest.approx(1.0, rel=0.1)
    # The profile's shape: low at the event, peak in mid-stance.
    assert est.time_s_[np.argmax(est.stiffness_nm_per_rad_)] == pytest.approx(0.36, abs=0.05)


def test_time_varying_needs_mean_removal(ensemble):
    # Without removing the common gait curves the fit mistakes them for impedance.
    raw = EnsembleTimeVaryingImpedance(remove_ensemble_mean=False).estimate(
        ensemble.angle_rad, ensemble.torque_nm, rate_hz=ensemble.rate_hz
    )
    idx = np.round(raw.time_s_ * ensemble.rate_hz).astype(int)
    err = raw.stiffness_nm_per_rad_ - ensemble.stiffness_nm_per_rad[idx]
    assert np.abs(err).max() > 20.0


def _good(n=2000):
    rec = simulate_ankle(duration_s=n / 1000.0, random_state=0)
    return rec.angle_rad, rec.torque_nm


def _with_nan():
    a, t = _good()
    t = t.copy()
    t[100] = np.nan
    return a, t, 1000.0


BAD = {
    "nan": (_with_nan, "non-finite"),
    "mismatched": (lambda: (_good()[0], _good()[1][:-5], 1000.0), "same shape"),
    "too short": (lambda: (*_good(100), 1000.0), "too short"),
    "degrees": (lambda: (np.rad2deg(_good()[0]), _good()[1], 1000.0), "degrees"),
    "2-D": (lambda: (_good()[0][None], _good()[1][None], 1000.0), r"shape \(N,\)"),
    "rate": (lambda: (*_good(), 0.0), "rate_hz must be positive"),
    "constant": (lambda: (np.zeros(2000), _good()[1], 1000.0), "constant"),
}


@pytest.mark.parametrize("cls", [SecondOrderImpedance, IrfImpedance])
@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_bad_inputs_raise_one_clear_error(cls, case):
    make, match = BAD[case]
    a, t, rate = make()
    with pytest.raises(InputError, match=match):
        cls().estimate(a, t, rate_hz=rate)


def test_time_varying_bad_inputs(ensemble):
    with pytest.raises(InputError, match=r"shape \(trials, samples\)"):
        EnsembleTimeVaryingImpedance().estimate(
            ensemble.angle_rad[0], ensemble.torque_nm[0], rate_hz=500.0
        )
    with pytest.raises(InputError, match="at least 2 trials"):
        EnsembleTimeVaryingImpedance().estimate(
            ensemble.angle_rad[:1], ensemble.torque_nm[:1], rate_hz=500.0
        )
    with pytest.raises(InputError, match="degrees"):
        EnsembleTimeVaryingImpedance().estimate(
            np.rad2deg(ensemble.angle_rad), ensemble.torque_nm, rate_hz=500.0
        )


@pytest.mark.parametrize(
    "est, match",
    [
        (SecondOrderImpedance(lowpass_hz=600.0), "lowpass_hz"),
        (SecondOrderImpedance(highpass_hz=50.0, lowpass_hz=40.0), "highpass_hz"),
        (SecondOrderImpedance(derivative="spline"), "derivative"),
        (SecondOrderImpedance(derivative="savgol", savgol_window=10), "savgol_window"),
        (IrfImpedance(irf_length_s=0.0), "irf_length_s"),
    ],
)
def test_bad_settings_raise_config_error(record, est, match):
    with pytest.raises(ConfigError, match=match):
        est.estimate(record.angle_rad, record.torque_nm, rate_hz=record.rate_hz)

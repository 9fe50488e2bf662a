from pathlib import Path

import numpy as np
import pytest

from tests._contract import EstimatorContract
from tests.gait._synth import fsr_voltage, synth_walk
from vdga._errors import ConfigError, InputError
from vdga.gait import HeelStrikeDetector, evaluate_strike_timing
from vdga.gait._heel_strike import ImuHeelStrikeDetector

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
T0 = 1_700_000_000_000_000_000


def _ramp_signal(strikes_s, rate_hz=100.0, duration_s=10.0, rise_s=0.02):
    """A piecewise-linear FSR trace whose threshold crossings are known exactly."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    v = np.zeros_like(t)
    for s in strikes_s:
        up = np.clip((t - s) / rise_s, 0, 1) * 3.2
        down = np.clip((s + 0.45 - t) / 0.05, 0, 1)
        v = np.maximum(v, up * down)
    return T0 + np.rint(t * 1e9).astype(np.int64), v


class TestHeelStrikeDetector(EstimatorContract):
    estimator_class = HeelStrikeDetector

    def run_action(self, est):
        t, v = _ramp_signal([1.0, 2.1, 3.3])
        return est.detect(t, v)

    def test_sub_sample_crossing_is_exact_on_linear_rise(self):
        strikes = np.array([1.0031, 2.1077, 3.2549, 4.4012])
        t, v = _ramp_signal(strikes, rise_s=0.05)
        det = HeelStrikeDetector(timing="crossing").detect(t, v)
        expected = strikes + 0.05 * 2.1 / 3.2  # crossing of 2.1 V on a linear 0 -> 3.2 V rise
        got = (det.heel_strikes_ns_ - T0) / 1e9
        np.testing.assert_allclose(got, expected, atol=1e-6)
        assert det.threshold_v_ == 2.1
        # The default times the onset: the linear rise's line back to 0 V is its start.
        onset = HeelStrikeDetector().detect(t, v)
        np.testing.assert_allclose((onset.heel_strikes_ns_ - T0) / 1e9, strikes, atol=1e-6)
        np.testing.assert_array_equal(onset.crossing_ns_, det.heel_strikes_ns_)

    def test_noise_mid_stance_drop_and_swing_recontact(self):
        w = synth_walk(duration_s=40.0, seed=4)
        det = HeelStrikeDetector().detect(w.fsr_stamp_ns, w.fsr_v)
        r = evaluate_strike_timing(det.heel_strikes_ns_, w.truth_heel_strike_ns)
        assert r["n_missed"] == 0 and r["n_false"] == 0
        assert r["n_detected"] == w.truth_heel_strike_ns.size
        # 1.5%-of-cycle rise: the 2.1 V crossing lags contact by ~10 ms, sampling adds < 10 ms.
        assert r["median_abs_ms"] < 15.0

    def test_hysteresis_absorbs_chatter_at_threshold(self):
        rng = np.random.default_rng(0)
        t = T0 + np.arange(400) * 10_000_000
        v = np.zeros(400)
        v[100:140] = 2.1 + rng.normal(0, 0.08, 40)  # hovers at the threshold
        v[250:290] = 3.0
        hyst = HeelStrikeDetector(refractory_s=0.0).detect(t, v)
        none = HeelStrikeDetector(hysteresis_v=0.0, refractory_s=0.0, min_low_s=0.0).detect(t, v)
        assert hyst.heel_strikes_ns_.size == 2
        assert none.heel_strikes_ns_.size > 4

    def test_single_sample_spikes_in_swing_are_rejected(self):
        strikes = np.array([1.0, 2.05, 3.1, 4.2])
        t, v = _ramp_signal(strikes)
        clean = HeelStrikeDetector().detect(t, v).heel_strikes_ns_
        spiky = v.copy()
        for s in strikes[:-1]:
            k = round((s + 0.55) * 100)  # swing, after the refractory period
            spiky[k] = 3.3
        det = HeelStrikeDetector().detect(t, spiky)
        np.testing.assert_array_equal(det.heel_strikes_ns_, clean)
        assert det.n_rejected_ == 3
        # without the check the spikes fire (a 0.3 s refractory period keeps the true strikes
        # that follow them 0.5 s later)
        loose = HeelStrikeDetector(min_high_s=0.0, refractory_s=0.3).detect(t, spiky)
        assert loose.heel_strikes_ns_.size == clean.size + 3

    def test_refractory_rejects_early_second_crossing(self):
        t, v = _ramp_signal([1.0, 1.6, 3.0])  # 0.6 s apart: the second is a re-contact
        det = HeelStrikeDetector(refractory_s=0.8).detect(t, v)
        np.testing.assert_allclose((det.heel_strikes_ns_ - T0) / 1e9, [1.01, 3.01], atol=0.011)
        assert det.n_rejected_ == 1

    @pytest.mark.parametrize(("scale", "offset"), [(1.0, 0.0), (100.0, 0.0), (0.4, 0.5)])
    def test_auto_threshold_is_scale_free(self, scale, offset):
        rng = np.random.default_rng(1)
        t = T0 + np.arange(3000) * 10_000_000
        phase = (np.arange(3000) * 0.01 / 1.05) % 1.0
        v = fsr_voltage(phase, rng)
        ref = HeelStrikeDetector().detect(t, v).heel_strikes_ns_
        det = HeelStrikeDetector(threshold_v="auto").detect(t, v * scale + offset)
        assert det.heel_strikes_ns_.size == ref.size
        assert np.max(np.abs(det.heel_strikes_ns_ - ref)) < 5_000_000  # 5 ms
        assert det.threshold_v_ == pytest.approx(offset + scale * 2.1, rel=0.1)

    def test_trace_starting_loaded_has_no_strike_at_start(self):
        t, v = _ramp_signal([2.0])
        v[:20] = 3.2
        det = HeelStrikeDetector().detect(t, v)
        assert det.heel_strikes_ns_.size == 1

    @pytest.mark.parametrize(
        ("kwargs", "t", "v", "exc", "match"),
        [
            ({}, np.arange(5), np.zeros(4), InputError, "equal length"),
            ({}, np.arange(5.0), np.zeros(5), InputError, "integer"),
            ({}, np.array([0, 2, 1]), np.zeros(3), InputError, "increasing"),
            ({}, np.arange(3), np.array([0.0, np.nan, 1.0]), InputError, "NaN"),
            ({}, np.arange(1), np.zeros(1), InputError, "at least 2"),
            ({"threshold_v": -1.0}, np.arange(3), np.zeros(3), ConfigError, "positive"),
            ({"threshold_v": "high"}, np.arange(3), np.zeros(3), ConfigError, "auto"),
            ({"threshold_v": "auto"}, np.arange(3), np.zeros(3), InputError, "no loaded level"),
        ],
    )
    def test_bad_inputs(self, kwargs, t, v, exc, match):
        with pytest.raises(exc, match=match):
            HeelStrikeDetector(**kwargs).detect(t, v)


def test_real_vertical_grf_gatk():
    path = DATA / "gatk_gait" / "example_vertical_grf.csv"
    if not path.exists():
        pytest.skip("gatk_gait data not available")
    data = np.loadtxt(path, delimiter=",")
    t_ns = np.rint(data[:, 0] * 1e9).astype(np.int64)
    force_n = data[:, 1]
    # The README's count with a 50 N threshold: 46 strikes, first at 534.624 s, 1.201 s strides.
    det = HeelStrikeDetector(threshold_v=50.0, hysteresis_v=10.0, timing="crossing").detect(
        t_ns, force_n
    )
    hs = det.heel_strikes_ns_ / 1e9
    assert hs.size == 46
    np.testing.assert_allclose(hs[:5], [534.624, 535.833, 537.033, 538.203, 539.403], atol=0.011)
    stride = np.diff(hs)
    assert stride.mean() == pytest.approx(1.201, abs=0.005)
    assert 1.14 < stride.min() and stride.max() < 1.24
    # "auto" (a share of the loaded level) finds the same strides, a little later on the rise.
    auto = HeelStrikeDetector(threshold_v="auto", timing="crossing").detect(t_ns, force_n)
    assert auto.heel_strikes_ns_.size == 46
    lag_ms = (auto.heel_strikes_ns_ - det.heel_strikes_ns_) / 1e6
    assert np.all((lag_ms > 0) & (lag_ms < 150))
    # The onset (the default timing) precedes the 50 N crossing by less than a sample or two
    # (the force leaves 0 N one sample before it passes 50 N).
    on50 = HeelStrikeDetector(threshold_v=50.0, hysteresis_v=10.0).detect(t_ns, force_n)
    lead_ms = (det.heel_strikes_ns_ - on50.heel_strikes_ns_) / 1e6
    assert np.all((lead_ms >= 0) & (lead_ms < 15.0))


def _sim_walk(seed, duration_s=20.0, **fsr):
    from vdga.sim import WalkConfig, WalkSimulator
    from vdga.sim._config import FsrSimConfig

    cfg = WalkConfig(duration_s=duration_s, seed=seed, fsr=FsrSimConfig(**fsr))
    ws = list(WalkSimulator(cfg).windows(render=False))
    return {k: np.concatenate([getattr(w, k) for w in ws])
            for k in ("imu_stamp_ns", "voltage_v", "heel_strike_ns", "gyro_rad_s", "accel_m_s2")}  # fmt: skip


@pytest.mark.parametrize("rise_s", [0.002, 0.03])
@pytest.mark.parametrize("threshold", [2.1, "auto"])
def test_onset_timing_against_simulated_truth(rise_s, threshold):
    """Within 10 ms median of the simulator's true contacts at a 2 ms and a 30 ms FSR rise
    (the 2.1 V crossing alone lags a 30 ms rise by ~26 ms)."""
    w = _sim_walk(seed=3, rise_time_s=rise_s)
    det = HeelStrikeDetector(threshold_v=threshold).detect(w["imu_stamp_ns"], w["voltage_v"])
    # (A contact in the recording's last 50 ms has no loaded samples after it.)
    truth = w["heel_strike_ns"][w["heel_strike_ns"] < w["imu_stamp_ns"][-1] - 50_000_000]
    r = evaluate_strike_timing(det.heel_strikes_ns_, truth)
    assert r["n_missed"] == 0 and r["n_false"] == 0
    assert r["median_abs_ms"] < 10.0 and r["p95_abs_ms"] < 15.0
    cross = evaluate_strike_timing(det.crossing_ns_, truth)
    if rise_s > 0.01:
        assert cross["median_abs_ms"] > 20.0  # what the onset removes


def test_imu_fallback_against_simulated_truth():
    """The FSR-less fallback: within its documented bounds (docs/gait.md) of the true
    contacts, from the accelerometer's impact (< 5 ms median) and the gyro alone (< 20 ms)."""
    w = _sim_walk(seed=2, duration_s=20.0)
    t, g, a = w["imu_stamp_ns"], w["gyro_rad_s"], w["accel_m_s2"]
    det = ImuHeelStrikeDetector().detect(t, g, a)
    r = evaluate_strike_timing(det.heel_strikes_ns_, w["heel_strike_ns"])
    assert r["n_missed"] <= 1 and r["n_false"] == 0  # the first contact has no swing before it
    assert r["median_abs_ms"] < 5.0
    assert np.all(det.source_ == "impact")
    gyro = ImuHeelStrikeDetector().detect(t, g)
    rg = evaluate_strike_timing(gyro.heel_strikes_ns_, w["heel_strike_ns"])
    assert rg["n_missed"] <= 1 and rg["n_false"] == 0 and rg["median_abs_ms"] < 20.0
    # Mounted the other way round (the sagittal axis flipped) it finds the same strikes.
    flip = ImuHeelStrikeDetector().detect(t, -g, a)
    np.testing.assert_array_equal(flip.heel_strikes_ns_, det.heel_strikes_ns_)


def test_imu_fallback_bad_input():
    with pytest.raises(InputError, match="gyro"):
        ImuHeelStrikeDetector().detect(np.arange(20), np.zeros((20, 2)))

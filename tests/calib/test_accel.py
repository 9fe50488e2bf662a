"""AccelBiasCalibrator against the static-pose simulator's true bias (and scale)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from tests._contract import EstimatorContract
from vdga._errors import CalibrationError, InputError
from vdga.calib import AccelBiasCalibrator
from vdga.conventions import GRAVITY_M_S2
from vdga.sim import ImuSimConfig, StaticPosesConfig, WalkConfig, WalkSimulator, make_static_poses


@cache
def poses(**kw):
    return make_static_poses(StaticPosesConfig(**kw))


def _fit(seq, **kw):
    return AccelBiasCalibrator(**kw).fit(seq.stamp_ns, seq.accel_m_s2, seq.gyro_rad_s)


class TestAccelBiasContract(EstimatorContract):
    estimator_class = AccelBiasCalibrator

    def run_action(self, est):
        seq = poses(n_poses=6, seed=5)
        return est.fit(seq.stamp_ns, seq.accel_m_s2, seq.gyro_rad_s)


def test_bias_recovered_on_the_default_recording():
    seq = poses()  # 12 poses, seed 1, the walk's IMU model
    cal = _fit(seq)
    err = cal.accel_bias_m_s2_ - seq.accel_bias_m_s2
    assert cal.n_poses_ == 12 and len(cal.still_segments_ns_) == 12
    assert np.all(np.abs(err) < 0.005)
    assert np.all(np.abs(err) < 3 * cal.accel_bias_sigma_m_s2_)
    assert np.all(cal.accel_bias_sigma_m_s2_ < 0.005)
    assert cal.scale_ is None and cal.warnings_ == []
    # The residuals are what the white noise of ~3 s means explains.
    assert 0.5 < cal.residual_rms_m_s2_ / cal.noise_rms_m_s2_ < 2.0
    # Every rest found lies inside a true rest.
    t_rel = (cal.still_segments_ns_ - seq.stamp_ns[0]) / 1e9
    inside = (t_rel[:, None, 0] >= seq.hold_s[None, :, 0]) & (
        t_rel[:, None, 1] <= seq.hold_s[None, :, 1]
    )
    assert inside.any(axis=1).all()


def test_sigma_is_honest_over_seeds():
    z, err = [], []
    for seed in range(10, 40):
        seq = poses(seed=seed)
        cal = _fit(seq)
        e = cal.accel_bias_m_s2_ - seq.accel_bias_m_s2
        err.append(e)
        z.append(e / cal.accel_bias_sigma_m_s2_)
    z = np.asarray(z)
    # Unit-variance errors: never optimistic (the white-noise floor), not far too cautious.
    assert 0.6 < z.std() < 1.2
    assert np.abs(z).max() < 3.5
    assert np.sqrt(np.mean(np.square(err))) < 0.004


def test_fixed_bias_of_the_device_is_recovered():
    imu = ImuSimConfig(accel_bias_m_s2=(0.12, -0.08, 0.05))
    seq = poses(seed=2, imu=imu)
    cal = _fit(seq)
    np.testing.assert_allclose(seq.accel_bias_m_s2, [0.12, -0.08, 0.05])
    assert np.all(np.abs(cal.accel_bias_m_s2_ - seq.accel_bias_m_s2) < 0.006)


def test_large_gyro_bias_does_not_hide_the_rests():
    seq = poses(seed=9, imu=ImuSimConfig(gyro_bias_sd_rad_s=0.06))
    assert np.linalg.norm(seq.gyro_bias_rad_s) > 0.05  # above the stillness threshold
    cal = _fit(seq)
    assert cal.n_poses_ == 12
    np.testing.assert_allclose(cal.gyro_bias_rad_s_, seq.gyro_bias_rad_s, atol=1e-3)
    assert np.all(
        np.abs(cal.accel_bias_m_s2_ - seq.accel_bias_m_s2) < 3 * cal.accel_bias_sigma_m_s2_
    )


def test_scale_error_estimated_and_flagged_without_scale():
    imu = ImuSimConfig(accel_gain=(1.01, 0.995, 1.004), accel_bias_m_s2=(0.04, -0.03, 0.02))
    seq = poses(seed=3, imu=imu)
    cal = _fit(seq, estimate_scale=True)
    err = cal.accel_bias_m_s2_ - seq.accel_bias_m_s2
    assert np.all(np.abs(err) < 3 * cal.accel_bias_sigma_m_s2_) and np.all(np.abs(err) < 0.01)
    # scale_ maps f - b to the true specific force: the inverse of the sensor's gain.
    s_err = cal.scale_ * seq.accel_gain - 1.0
    assert np.all(np.abs(s_err) < 3 * cal.scale_sigma_) and np.all(np.abs(s_err) < 1.5e-3)
    assert cal.warnings_ == []
    plain = _fit(seq)
    assert any("estimate_scale" in w for w in plain.warnings_)
    # The unmodelled gain shows in the residuals, so the 1-sigma grows to cover it.
    assert np.all(plain.accel_bias_sigma_m_s2_ > 3 * cal.accel_bias_sigma_m_s2_)


@pytest.mark.parametrize(
    ("kw", "fit_kw", "match"),
    [
        ({"n_poses": 3}, {}, "found 3 still pose.*need at least 4"),
        ({"n_poses": 6}, {"estimate_scale": True}, "need at least 7 with estimate_scale"),
        ({"n_poses": 6, "hold_s": 0.8}, {}, "found 0 still pose"),
        # Five rests but the same pose twice, twice: three distinct orientations.
        ({"up_s": ((0, 0, 1), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 0))}, {}, "found 3 still"),
    ],
)
def test_too_few_poses(kw, fit_kw, match):
    with pytest.raises(CalibrationError, match=match):
        _fit(poses(**kw), **fit_kw)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
@pytest.mark.parametrize("estimate_scale", [False, True])
def test_poses_about_one_axis_name_it(axis, estimate_scale):
    j = "xyz".index(axis)
    th = np.linspace(0.0, 2 * np.pi, 10, endpoint=False)
    others = [i for i in range(3) if i != j]
    up = np.zeros((10, 3))
    up[:, others[0]], up[:, others[1]] = np.cos(th), np.sin(th)
    seq = poses(up_s=tuple(map(tuple, up)), seed=6)
    with pytest.raises(CalibrationError, match=f"along S {axis} .*{axis} axis pointing up"):
        _fit(seq, estimate_scale=estimate_scale)


def test_upper_hemisphere_cannot_separate_scale_from_bias():
    """Tilting around one axis-up pose only: bias alone is fine, bias + scale is not."""
    th = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    up = np.c_[np.cos(th), np.sin(th), np.ones(8)]
    seq = poses(up_s=tuple(map(tuple, up)), seed=7, tilt_jitter_deg=0.0)
    _fit(seq)
    with pytest.raises(CalibrationError, match="along S z"):
        _fit(seq, estimate_scale=True)


def test_walk_has_no_still_poses():
    sim = WalkSimulator(WalkConfig(duration_s=12.0, seed=2))
    win = list(sim.windows(render=False))
    cat = {k: np.concatenate([getattr(w, k) for w in win])
           for k in ("imu_stamp_ns", "gyro_rad_s", "accel_m_s2")}  # fmt: skip
    with pytest.raises(CalibrationError, match="found 0 still pose"):
        AccelBiasCalibrator().fit(cat["imu_stamp_ns"], cat["accel_m_s2"], cat["gyro_rad_s"])


def test_order_gaps_and_bad_samples_do_not_matter():
    seq = poses(seed=8)
    ref = _fit(seq)
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(seq))
    accel = seq.accel_m_s2.copy()
    accel[rng.choice(len(seq), 20, replace=False)] = np.nan
    shuffled = AccelBiasCalibrator().fit(seq.stamp_ns[perm], accel[perm], seq.gyro_rad_s[perm])
    assert shuffled.n_poses_ == 12
    np.testing.assert_allclose(shuffled.accel_bias_m_s2_, ref.accel_bias_m_s2_, atol=5e-4)
    # A logging gap in the middle of a rest splits it: two segments, still one pose.
    t = (seq.stamp_ns - seq.stamp_ns[0]) / 1e9
    a = seq.hold_s[0, 0]
    keep = ~((t > a + 1.4) & (t < a + 1.6))
    cut = AccelBiasCalibrator(min_still_s=0.5).fit(
        seq.stamp_ns[keep], seq.accel_m_s2[keep], seq.gyro_rad_s[keep]
    )
    assert cut.n_poses_ == 12 and len(cut.still_segments_ns_) == 13


def test_bad_input():
    seq = poses(n_poses=6, seed=5)
    with pytest.raises(InputError, match="shape"):
        AccelBiasCalibrator().fit(seq.stamp_ns, seq.accel_m_s2[:, :2], seq.gyro_rad_s)
    with pytest.raises(InputError, match="m/s\\^2"):  # accelerometer in g
        AccelBiasCalibrator().fit(seq.stamp_ns, seq.accel_m_s2 / GRAVITY_M_S2, seq.gyro_rad_s)
    with pytest.raises(InputError, match="positive"):
        AccelBiasCalibrator(min_still_s=0).fit(seq.stamp_ns, seq.accel_m_s2, seq.gyro_rad_s)


def test_eval_tool_runs_on_a_few_seeds():
    import json
    import subprocess
    import sys
    from pathlib import Path

    tool = Path(__file__).resolve().parents[2] / "tools" / "eval_accel_bias.py"
    r = subprocess.run(
        [sys.executable, str(tool), "--seeds", "3", "--poses", "8", "--json"],
        capture_output=True, text=True, check=True, timeout=300,
    )  # fmt: skip
    res = json.loads(r.stdout)
    ideal, gain_off, gain_on = res["results"]
    assert ideal["runs"] == 3 and ideal["error_norm_max_m_s2"] < 0.02
    assert gain_off["runs_with_warnings"] == 3  # the gain error shows in the residuals
    assert max(gain_on["scale_error_rms"]) < 2e-3

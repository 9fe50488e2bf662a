"""TiltBiasCorrector applies only the tilt the walk supports (issue 14), against the truth."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga.geometry import TiltBiasCorrector, smooth_if_consistent


def _walk(terrain, seed, duration_s, inclination_deg, stop_every_s=0.0):
    from vdga.sim import WalkConfig, WalkSimulator

    c = WalkConfig(terrain=terrain, duration_s=duration_s, seed=seed)
    c = replace(c, imu=replace(c.imu, inclination_bias_deg=inclination_deg))
    c = replace(c, gait=replace(c.gait, stop_every_s=stop_every_s))
    ws = list(WalkSimulator(c).windows(render=False))

    def cat(k):
        return np.concatenate([getattr(w, k) for w in ws])

    R = Rotation.from_matrix(cat("T_world_imu")[:, :3, :3])
    return cat("imu_stamp_ns"), cat("quat_xyzw"), cat("gyro_rad_s"), cat("accel_m_s2"), R


def _up_err_deg(q, R_true):
    ez = np.array([0.0, 0.0, 1.0])
    a, b = Rotation.from_quat(q).inv().apply(ez), R_true.inv().apply(ez)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1)))


@pytest.mark.parametrize(("terrain", "duration_s"), [("level", 10.0), ("hallway", 60.0)])
def test_unbiased_imu_is_left_unchanged(terrain, duration_s):
    t, q, _, a, R = _walk(terrain, 2, duration_s, 0.0)
    tb = TiltBiasCorrector().fit(t, q, a)
    assert not tb.applied_
    assert tb.tilt_sd_deg_ > 0 and np.isfinite(tb.tilt_estimate_deg_)
    change = np.degrees((Rotation.from_quat(tb.correct(t, q)).inv() * Rotation.from_quat(q)).magnitude())
    assert change.max() < 0.05
    # The old behaviour (always applied) invents a tilt the truth does not have.
    always = TiltBiasCorrector(apply="always").fit(t, q, a)
    assert np.median(_up_err_deg(always.correct(t, q), R)) > np.median(_up_err_deg(q, R)) + 0.1


def test_biased_imu_is_corrected_on_a_long_walk():
    """3 deg RMS inclination bias, 60 s with turns: applied, world up within the issue's
    p95 < 1.2 deg after the offline chain (tilt correction + 20 s gyro smoothing)."""
    t, q, g, a, R = _walk("hallway", 1, 60.0, 3.0)
    tb = TiltBiasCorrector().fit(t, q, a)
    assert tb.applied_
    q_s, _ = smooth_if_consistent(t, tb.correct(t, q), g)
    e = _up_err_deg(q_s, R)
    raw = _up_err_deg(q, R)
    assert np.median(raw) > 2.0
    assert np.median(e) < 0.4 and np.percentile(e, 95) < 1.2


def test_biased_imu_short_walk_is_reduced():
    """10 s: one constant tilt; applied and the error reduced by more than half (the issue's
    0.3 deg is not reached on 10 s walks: docs/ground.md)."""
    t, q, _, a, R = _walk("level", 1, 10.0, 3.0)
    tb = TiltBiasCorrector().fit(t, q, a)
    assert tb.applied_ and tb.tilt_rad_.shape[0] == 2
    np.testing.assert_allclose(tb.tilt_rad_[0], tb.tilt_rad_[1], atol=1e-4)
    assert np.median(_up_err_deg(tb.correct(t, q), R)) < 0.5 * np.median(_up_err_deg(q, R))


def test_short_walk_with_stops_reads_the_tilt_at_rest():
    """10 s with a 2 s stop after every 3 s of walking: unbiased -> nothing applied; 3 deg
    bias -> applied and, through the offline chain (gyro bias from the stops), the world up
    within p95 < 1.2 deg and less than a quarter of the raw median."""
    t, q, g, a, R = _walk("level", 3, 10.0, 0.0, stop_every_s=3.0)
    tb = TiltBiasCorrector().fit(t, q, a, g)
    assert not tb.applied_
    change = np.degrees((Rotation.from_quat(tb.correct(t, q)).inv() * Rotation.from_quat(q)).magnitude())
    assert change.max() < 0.05
    t, q, g, a, R = _walk("level", 3, 10.0, 3.0, stop_every_s=3.0)
    tb = TiltBiasCorrector().fit(t, q, a, g)
    assert tb.applied_
    q_s, _ = smooth_if_consistent(t, tb.correct(t, q), g, accel_m_s2=a)
    e, raw = _up_err_deg(q_s, R), _up_err_deg(q, R)
    assert np.percentile(e, 95) < 1.2 and np.median(e) < 0.25 * np.median(raw)

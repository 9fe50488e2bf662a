"""Realism: the simulated shank gyro profile against the real one (issue 3's target)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vdga.sim import (
    REAL_ACCEL_STATS,
    REAL_GYRO_PROFILE_RAD_S,
    REAL_GYRO_STATS,
    WalkConfig,
    WalkSimulator,
    cycle_profile,
    shank_template,
)


def test_template_reproduces_the_real_bins():
    T = shank_template()
    edges = np.linspace(0, 1, 11)
    bins = 0.77 * (T.angle(edges[1:]) - T.angle(edges[:-1])) / 0.1
    np.testing.assert_allclose(
        bins, REAL_GYRO_PROFILE_RAD_S - REAL_GYRO_PROFILE_RAD_S.mean(), atol=0.05
    )
    # ~65 deg of shank excursion, minimum near toe-off.
    ph = np.linspace(0, 1, 1001)
    assert 0.6 < ph[np.argmin(T.angle(ph))] < 0.68
    assert 60 < np.degrees(np.ptp(T.angle(ph))) < 75


@pytest.fixture(scope="module")
def slow_walk():
    cfg = WalkConfig(duration_s=40.0, seed=1)
    cfg = cfg.replace(gait=dataclasses.replace(cfg.gait, cadence_hz=0.77, cadence_sd_hz=0.04))
    sim = WalkSimulator(cfg)
    wins = list(sim.windows(render=False))
    t = (np.concatenate([w.imu_stamp_ns for w in wins]) - cfg.start_time_ns) / 1e9
    g = np.concatenate([w.gyro_rad_s for w in wins])
    a = np.concatenate([w.accel_m_s2 for w in wins])
    v = np.concatenate([w.voltage_v for w in wins])
    return t, g, a, v


def test_gyro_profile_matches_real_data(slow_walk):
    t, g, a, v = slow_walk
    # Heel strikes from the FSR, as the dissertation segments its data.
    up = np.flatnonzero((v[1:] > 2.1) & (v[:-1] <= 2.1)) + 1
    axis = int(np.argmax(g.var(axis=0)))
    assert axis == 1  # the sagittal axis is the IMU's y (dissertation Fig. 27)
    prof = cycle_profile(t, g[:, axis], t[up])
    prof = prof if prof[6:9].sum() > 0 else -prof
    assert np.corrcoef(prof, REAL_GYRO_PROFILE_RAD_S)[0, 1] >= 0.95
    gm = np.linalg.norm(g, axis=1)
    assert gm.mean() == pytest.approx(REAL_GYRO_STATS["mean"], rel=0.2)
    assert gm.max() == pytest.approx(REAL_GYRO_STATS["peak"], rel=0.2)
    am = np.linalg.norm(a, axis=1)
    assert am.mean() == pytest.approx(REAL_ACCEL_STATS["mean"], rel=0.1)
    assert np.percentile(am, 95) == pytest.approx(REAL_ACCEL_STATS["p95"], rel=0.2)


def test_cycle_profile_of_a_known_signal():
    hs = np.arange(0, 20.0, 1.25)
    t = np.arange(0, 20.0, 0.01)
    phase = (t % 1.25) / 1.25
    prof = cycle_profile(t, phase, hs)
    np.testing.assert_allclose(prof, np.arange(0.05, 1.0, 0.1), atol=0.01)

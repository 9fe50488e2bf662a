"""Walks with stops: the walker stands still in mid-stance (IMU at rest, heel loaded), eases
in and out without acceleration spikes, and walks on with strides of normal length."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vdga._errors import ConfigError
from vdga.sim import WalkConfig, WalkSimulator, simulate_imu_walk


def _stop_config(**kw) -> WalkConfig:
    cfg = WalkConfig(duration_s=12.0, seed=3)
    return cfg.replace(gait=dataclasses.replace(cfg.gait, **{"stop_every_s": 3.0, **kw}))


def test_a_stop_stands_still_in_mid_stance_and_walks_on():
    cfg = _stop_config(stop_duration_s=2.0)
    w = simulate_imu_walk(cfg)
    sim = WalkSimulator(cfg)
    kin = sim.kinematics
    still = kin.stopped(w.t_s)
    assert np.array_equal(w.stopped, still)
    # 12 s with a stop after every 3 s of walking: two full 2 s stops fit (walk 3, stop
    # 2.4 incl. easing, walk 3, stop...).
    runs = np.flatnonzero(np.diff(still.astype(int)) == 1)
    assert len(runs) >= 2 and 0.25 < still.mean() < 0.45
    # At rest: the gyro reads bias + noise only, the specific force is gravity, the truth
    # does not move, the heel FSR stays loaded (mid-stance) and no heel strike happens.
    gm = np.linalg.norm(w.gyro_rad_s[still], axis=1)
    assert gm.max() < 0.08 and np.linalg.norm(w.gyro_rad_s[~still], axis=1).mean() > 1.5
    am = np.linalg.norm(w.accel_m_s2[still], axis=1)
    assert abs(np.median(am) - 9.81) < 0.3
    idx = np.flatnonzero(still)
    first = idx[: np.argmax(np.diff(idx) > 1) + 1]  # the first stop's samples
    assert len(first) > 150
    assert np.ptp(w.T_world_imu[first, :3, 3], axis=0).max() < 1e-6
    assert w.voltage_v[still].min() > 2.5
    hs_still = kin.stopped(w.heel_strike_s)
    assert not hs_still.any()
    u = kin.phase(w.t_s[still]) % 1.0
    g = cfg.gait
    assert np.allclose(u, 0.5 * (g.foot_flat_phase + g.heel_off_phase), atol=1e-6)


def test_stops_do_not_shorten_strides_or_add_acceleration_spikes():
    walk = WalkSimulator(WalkConfig(duration_s=12.0, seed=3))
    stop = WalkSimulator(_stop_config())
    t = np.arange(0.2, 11.8, 0.002)
    a_walk = np.linalg.norm(walk.imu_truth(t)[3], axis=1)
    a_stop = np.linalg.norm(stop.imu_truth(t)[3], axis=1)
    # Easing in and out is C2: the largest acceleration is the walking one (impacts).
    assert a_stop.max() < 1.1 * a_walk.max()
    # Stride length: heel-to-heel distance per stride as without stops (not "slow strides").
    d_walk = np.linalg.norm(np.diff(walk.kinematics.heel_w[:, :2], axis=0), axis=1)
    d_stop = np.linalg.norm(np.diff(stop.kinematics.heel_w[:, :2], axis=0), axis=1)
    assert np.median(d_stop) == pytest.approx(np.median(d_walk), rel=0.1)
    # A stride containing a stop lasts longer in time by about the stop.
    T = np.diff(stop.kinematics.t_hs)
    assert T.max() > 2.0 + np.median(T)


def test_stop_settings_are_checked():
    with pytest.raises(ConfigError, match="stop_every_s"):
        _stop_config(stop_every_s=1.0)
    with pytest.raises(ConfigError, match="stop_transition_s"):
        _stop_config(stop_transition_s=5.0)

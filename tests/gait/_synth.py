"""Synthetic gait signals with a known phase (test inputs; independent of vdga.sim)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.gait import GaitWalk, GroundSeries


def shank_angle(phase: np.ndarray) -> np.ndarray:
    """Shank pitch (rad) across the cycle: a few harmonics, as sagittal shank angles look."""
    a = 2 * np.pi * phase
    return 0.35 * np.sin(a + 0.3) + 0.12 * np.sin(2 * a + 1.0) + 0.04 * np.sin(3 * a)


def fsr_voltage(phase: np.ndarray, rng: np.random.Generator, noise_v: float = 0.05) -> np.ndarray:
    """Heel FSR across the cycle: 0 V in swing, a steep rise at the strike to ~3.2 V, the
    mid-stance drop to 0 V (40-60%), a partial re-contact (1.4 V) late in swing."""
    p = np.asarray(phase)
    v = np.zeros_like(p)
    rise = np.clip(p / 0.015, 0, 1)  # 1.5% of the cycle to full load
    stance = (p < 0.40) * 3.2 * rise * np.clip((0.40 - p) / 0.05, 0, 1)
    recontact = 1.4 * ((p > 0.62) & (p < 0.9))
    v = stance + recontact
    return np.clip(v + rng.normal(0, noise_v, p.shape), 0, 3.3)


def synth_walk(
    *,
    duration_s: float = 30.0,
    cadence_hz: float = 1.0,
    cadence_swing_hz: float = 0.1,
    swing_period_s: float = 17.0,
    rate_hz: float = 100.0,
    fsr_rate_hz: float = 100.0,
    frame_rate_hz: float = 30.0,
    seed: int = 0,
    name: str = "synth",
) -> GaitWalk:
    """A walk whose cadence varies smoothly; returns a GaitWalk with truth phase/strikes."""
    rng = np.random.default_rng(seed)
    t0_ns = 1_700_000_000_000_000_000
    tf = np.arange(0.0, duration_s, 1e-3)  # fine grid for the phase integral
    f = cadence_hz + cadence_swing_hz * np.sin(2 * np.pi * tf / swing_period_s + seed)
    cyc = np.concatenate([[0.0], np.cumsum(f[1:] * np.diff(tf))]) + 0.37

    def phase_at(t):
        return np.interp(t, tf, cyc)

    t = np.arange(0.0, duration_s, 1.0 / rate_hz) + rng.uniform(0, 1e-3)
    c = phase_at(t)
    ph = c % 1.0
    fi = np.interp(t, tf, f)
    theta = shank_angle(ph)
    dtheta = np.gradient(theta, t)
    gyro = np.stack([0.05 * np.sin(2 * np.pi * ph), dtheta, 0.03 * np.cos(4 * np.pi * ph)], 1)
    R = Rotation.from_euler("y", theta[:, None])
    up_s = R.inv().apply([0, 0, 1.0])
    impact = 8.0 * np.exp(-((ph * fi / 0.02) ** 2)) * (fi / cadence_hz)
    acc_lin = np.stack([1.5 * np.cos(2 * np.pi * ph) * fi, np.zeros_like(ph), impact], 1)
    accel = up_s * 9.81 + acc_lin
    gyro += rng.normal(0, 0.05, gyro.shape)
    accel += rng.normal(0, 0.3, accel.shape)
    quat = R.as_quat()
    stamp_ns = t0_ns + np.rint(t * 1e9).astype(np.int64)
    tfsr = np.arange(0.0, duration_s, 1.0 / fsr_rate_hz) + 0.0037
    v = fsr_voltage(phase_at(tfsr) % 1.0, rng)
    fsr_ns = t0_ns + np.rint(tfsr * 1e9).astype(np.int64)
    # true strikes: integer crossings of the cycle count
    k = np.arange(np.ceil(cyc[0]), np.floor(cyc[-1]) + 1)
    strikes_s = np.interp(k, cyc, tf)
    tg = np.arange(0.0, duration_s, 1.0 / frame_rate_hz)
    pg = phase_at(tg) % 1.0
    thg = shank_angle(pg)
    normal_c = np.stack([np.zeros_like(thg), -np.cos(thg), np.sin(thg)], 1)
    height = 0.32 + 0.07 * np.sin(2 * np.pi * pg - 0.5) + rng.normal(0, 0.005, tg.shape)
    normal_c += rng.normal(0, 0.01, normal_c.shape)
    normal_c /= np.linalg.norm(normal_c, axis=1, keepdims=True)
    ground = GroundSeries(t0_ns + np.rint(tg * 1e9).astype(np.int64), normal_c, height)
    return GaitWalk(
        name=name,
        stamp_ns=stamp_ns,
        gyro_rad_s=gyro,
        accel_m_s2=accel,
        quat_xyzw=quat,
        fsr_stamp_ns=fsr_ns,
        fsr_v=v,
        ground=ground,
        truth_phase=ph,
        truth_heel_strike_ns=t0_ns + np.rint(strikes_s * 1e9).astype(np.int64),
    )

"""A tiny ankle simulator with known impedance, for tests, examples and the evaluation script.

The actuator imposes a pseudo-random position perturbation (random levels held for random
times, as the dissertation's PRBS switching every ~0.03 s and the reklab records' steps),
smoothed by a 4th-order Butterworth actuator response. Because the actuator is a linear
system driven by a zero-order-hold input, its exact (ZOH) discretisation gives the angle and its
first two derivatives exactly, so the torque ``K q + B q' + I q''`` has no discretisation error;
only the added noise separates the data from the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from vdga._errors import InputError

__all__ = [
    "AnkleEnsemble",
    "AnkleRecord",
    "simulate_ankle",
    "simulate_ankle_ensemble",
    "stance_stiffness_profile",
]


@dataclass(frozen=True)
class AnkleRecord:
    """A simulated perturbation record.

    Attributes
    ----------
    t_s : ndarray (N,)
        Time, s.
    angle_rad : ndarray (N,)
        Measured ankle angle (with noise), rad.
    torque_nm : ndarray (N,)
        Measured ankle torque (with noise), N m.
    rate_hz : float
        Sampling rate.
    stiffness_nm_per_rad, damping_nms_per_rad, inertia_kgm2 : float
        True K, B, I.
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    torque_nm: np.ndarray
    rate_hz: float
    stiffness_nm_per_rad: float
    damping_nms_per_rad: float
    inertia_kgm2: float


@dataclass(frozen=True)
class AnkleEnsemble:
    """Simulated repeated trials aligned to an event (e.g. heel strike).

    Attributes
    ----------
    t_s : ndarray (T,)
        Time since the event, s.
    angle_rad, torque_nm : ndarray (R, T)
        Measured angle (rad) and torque (N m) of R trials.
    rate_hz : float
        Sampling rate.
    stiffness_nm_per_rad : ndarray (T,)
        True K(t).
    damping_nms_per_rad, inertia_kgm2 : float
        True B and I (constant).
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    torque_nm: np.ndarray
    rate_hz: float
    stiffness_nm_per_rad: np.ndarray
    damping_nms_per_rad: float
    inertia_kgm2: float


def _perturbation(n, rate_hz, amplitude_rad, switch_s, actuator_hz, rng):
    """Angle, velocity, acceleration (n,) of a random-level perturbation through the actuator."""
    # Random hold times around switch_s (0.5-1.5x) and random levels in [-A, A].
    holds = np.maximum(1, np.round(rng.uniform(0.5, 1.5, n) * switch_s * rate_hz).astype(int))
    levels = rng.uniform(-amplitude_rad, amplitude_rad, holds.size)
    u = np.repeat(levels, holds)[:n]
    b, a = signal.butter(4, 2 * np.pi * actuator_hz, analog=True)
    # H(s), s H(s), s^2 H(s): H has relative degree 4, so all three are strictly proper, and
    # their zero-order-hold discretisations are exact at the samples of a held input.
    t = np.arange(n) / rate_hz
    outs = []
    for k in range(3):
        num = np.polymul(b, [1.0] + [0.0] * k) if k else b
        num_d, den_d, _ = signal.cont2discrete((num, a), 1.0 / rate_hz, method="zoh")
        outs.append(signal.lfilter(np.ravel(num_d), den_d, u))
    return t, outs[0], outs[1], outs[2]


def _check_sim(duration_s, rate_hz, actuator_hz):
    if not (duration_s > 0 and rate_hz > 0):
        raise InputError(f"duration_s and rate_hz must be positive, got {duration_s}, {rate_hz}")
    if not 0 < actuator_hz < rate_hz / 2:
        raise InputError(f"actuator_hz must be in (0, rate_hz/2), got {actuator_hz}")


def simulate_ankle(
    *,
    stiffness_nm_per_rad: float = 120.0,
    damping_nms_per_rad: float = 0.8,
    inertia_kgm2: float = 0.015,
    duration_s: float = 20.0,
    rate_hz: float = 1000.0,
    amplitude_rad: float = 0.03,
    switch_s: float = 0.15,
    actuator_hz: float = 25.0,
    torque_noise_nm: float = 0.3,
    angle_noise_rad: float = 0.0,
    offset_nm: float = 0.0,
    random_state: int | None = 0,
) -> AnkleRecord:
    """Simulate a position-perturbation experiment on a second-order ankle.

    Parameters
    ----------
    stiffness_nm_per_rad, damping_nms_per_rad, inertia_kgm2 : float
        True K (N m/rad), B (N m s/rad), I (kg m^2, i.e. N m s^2/rad). Defaults are in the
        range of the reklab records (|K| 60-185, |B| 0.25-1.25, |I| 0.014-0.019).
    duration_s, rate_hz : float
        Record length and sampling rate.
    amplitude_rad : float
        Perturbation levels are uniform in [-amplitude_rad, amplitude_rad].
    switch_s : float
        Mean hold time of a level (held 0.5-1.5 x switch_s).
    actuator_hz : float
        Cut-off of the 4th-order Butterworth actuator response.
    torque_noise_nm, angle_noise_rad : float
        Standard deviations of white measurement noise.
    offset_nm : float
        Constant torque offset (background contraction, sensor zero).
    random_state : int or None
        Seed.

    Returns
    -------
    AnkleRecord
    """
    _check_sim(duration_s, rate_hz, actuator_hz)
    rng = np.random.default_rng(random_state)
    n = round(duration_s * rate_hz)
    t, q, dq, ddq = _perturbation(n, rate_hz, amplitude_rad, switch_s, actuator_hz, rng)
    torque = stiffness_nm_per_rad * q + damping_nms_per_rad * dq + inertia_kgm2 * ddq + offset_nm
    torque = torque + rng.normal(0.0, torque_noise_nm, n)
    angle = q + rng.normal(0.0, angle_noise_rad, n) if angle_noise_rad else q
    return AnkleRecord(
        t, angle, torque, float(rate_hz), stiffness_nm_per_rad, damping_nms_per_rad, inertia_kgm2
    )


def stance_stiffness_profile(t_s: np.ndarray, stance_s: float = 0.72) -> np.ndarray:
    """A known K(t) across stance (N m/rad): low at heel strike, peak late, low at push-off.

    Shaped after the dissertation's ch. 5 finding (stiffness low at heel strike, increasing
    towards mid-stance, decreasing towards push-off); the numbers are illustrative.
    """
    s = np.clip(np.asarray(t_s) / stance_s, 0.0, 1.0)
    return 40.0 + 260.0 * np.sin(np.pi * s) ** 2


def simulate_ankle_ensemble(
    *,
    n_trials: int = 60,
    stance_s: float = 0.72,
    rate_hz: float = 500.0,
    stiffness_profile=stance_stiffness_profile,
    damping_nms_per_rad: float = 1.0,
    inertia_kgm2: float = 0.015,
    amplitude_rad: float = 0.02,
    switch_s: float = 0.03,
    actuator_hz: float = 30.0,
    torque_noise_nm: float = 0.3,
    random_state: int | None = 0,
) -> AnkleEnsemble:
    """Simulate repeated stance phases with a known time-varying stiffness.

    Each trial is a common gait angle/torque curve (the same in every trial, as the average
    step of ch. 5) plus a random perturbation whose torque is ``K(t) dq + B dq' + I dq''``.

    Parameters
    ----------
    n_trials : int
        Number of repeated trials R.
    stance_s, rate_hz : float
        Trial length and sampling rate.
    stiffness_profile : callable
        ``K(t_s) -> (T,)`` in N m/rad; default :func:`stance_stiffness_profile`.
    damping_nms_per_rad, inertia_kgm2 : float
        True constant B and I.
    amplitude_rad, switch_s, actuator_hz : float
        Perturbation as in :func:`simulate_ankle`.
    torque_noise_nm : float
        Measurement noise on the torque.
    random_state : int or None
        Seed.

    Returns
    -------
    AnkleEnsemble
    """
    _check_sim(stance_s, rate_hz, actuator_hz)
    if n_trials < 2:
        raise InputError(f"n_trials must be >= 2, got {n_trials}")
    rng = np.random.default_rng(random_state)
    n = round(stance_s * rate_hz)
    t = np.arange(n) / rate_hz
    k_t = np.asarray(stiffness_profile(t), dtype=np.float64)
    # Common gait curves: dorsiflexion through stance, a push-off torque peak.
    s = t / stance_s
    gait_angle = 0.15 * np.sin(np.pi * s) - 0.05
    gait_torque = 90.0 * np.sin(np.pi * s) ** 3
    angles = np.empty((n_trials, n))
    torques = np.empty((n_trials, n))
    for r in range(n_trials):
        _, q, dq, ddq = _perturbation(n, rate_hz, amplitude_rad, switch_s, actuator_hz, rng)
        angles[r] = gait_angle + q
        torques[r] = (
            gait_torque
            + k_t * q
            + damping_nms_per_rad * dq
            + inertia_kgm2 * ddq
            + rng.normal(0.0, torque_noise_nm, n)
        )
    return AnkleEnsemble(t, angles, torques, float(rate_hz), k_t, damping_nms_per_rad, inertia_kgm2)

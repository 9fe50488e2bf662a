"""A simulated population: people who walk, wear the unit and own sensors differently.

``draw_subject(n, population_seed=s)`` is person n of population s (reproducible; a frozen
:class:`SubjectParams`); ``subject_walk_config(person, donning=k, ...)`` is a
:class:`~vdga.sim.WalkConfig` of that person wearing the unit for the k-th time (each donning
rotates the unit on the shank by up to +-10 deg about each axis and shifts it along the
shank; the unit's own camera-IMU transform never changes). ``WalkConfig()`` itself stays
the mean walk: nothing here changes the simulator's defaults.

Ranges (:func:`population_ranges`) follow published inter-subject variation of normal and
elderly walking: sagittal shank/knee angles vary between people by SDs of 3-5 deg
(Winter 1991, *The Biomechanics and Motor Control of Human Gait*; Kadaba et al. 1990,
*J Orthop Res* 8:383), stride frequency about 0.8-1.0 cycles/s for young adults and
0.75-0.9 for elderly ones, with shorter strides, a smaller swing excursion and a longer
stance (Winter et al. 1990, *Phys Ther* 70:340); the tails of stride frequency and stance
were widened to cover the real subjects of ``../shared/data/ipol_gait`` (0.72-1.04
cycles/s, stance 58-67 %; ``tools/sim_realism.py``). Sensor ranges cover what the
issue measured elsewhere: inclination bias of the fused orientation none to 3.5 deg, FSR rise
time constants 2-30 ms, loaded voltages down to 2.5 V.

Every parameter is drawn from its own random stream, keyed by its name: the draws of one
person do not depend on the group (young or elderly take the same quantile of their group's
range, like the same person aged) nor on parameters added later.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from vdga._errors import ConfigError
from vdga.sim._config import WalkConfig

__all__ = [
    "GROUPS",
    "Donning",
    "SubjectParams",
    "draw_donning",
    "draw_subject",
    "population_ranges",
    "population_walk_configs",
    "subject_walk_config",
]

GROUPS: tuple[str, ...] = ("young", "elderly")

# Distributions per group. ("n", mean, sd, lo, hi): a normal truncated to [lo, hi];
# ("u", lo, hi): uniform; ("lu", lo, hi): log-uniform; ("z", p0, lo, hi): 0 with probability
# p0, else uniform. The draw is the inverse CDF of one uniform per parameter, so the same
# person takes the same quantile in either group.
_YOUNG: dict[str, tuple] = {
    # gait: timing and the shank curve
    "cadence_hz": ("n", 0.91, 0.06, 0.78, 1.05),
    "cadence_sd_hz": ("u", 0.02, 0.10),
    "cadence_timescale_s": ("u", 6.0, 20.0),
    "stride_length_exponent": ("u", 0.6, 1.2),
    "stride_length_m": ("n", 1.40, 0.09, 1.20, 1.60),
    "stance_fraction": ("n", 0.605, 0.017, 0.570, 0.655),
    "shank_amplitude_scale": ("n", 1.00, 0.08, 0.82, 1.18),
    "heel_strike_shank_deg": ("n", 20.0, 4.0, 10.0, 30.0),
    "shank_phase_warp": ("n", 0.0, 0.06, -0.15, 0.15),
    "stride_jitter": ("u", 0.02, 0.07),
    "axial_rotation_deg": ("u", 6.0, 14.0),
    "frontal_rotation_deg": ("u", 3.0, 7.0),
    "heel_strike_foot_deg": ("n", 15.0, 3.0, 8.0, 22.0),
    "toe_off_foot_deg": ("n", -55.0, 5.0, -65.0, -45.0),
    "swing_clearance_m": ("u", 0.07, 0.11),
    "swing_dorsiflexion_deg": ("u", 4.0, 10.0),
    "step_width_m": ("u", 0.07, 0.12),
    "impact_accel_m_s2": ("u", 30.0, 60.0),
    "shank_length_m": ("n", 0.42, 0.025, 0.36, 0.48),
    # where the unit sits (the person's habit; each donning adds a shift)
    "camera_height_m": ("u", 0.20, 0.32),
    "camera_forward_m": ("u", 0.05, 0.08),
    # the IMU
    "inclination_bias_deg": ("z", 0.25, 0.2, 3.5),
    "inclination_bias_timescale_s": ("u", 20.0, 120.0),
    "orientation_noise_deg": ("u", 0.1, 0.5),
    "gyro_noise_sd_rad_s": ("u", 0.005, 0.02),
    "accel_noise_sd_m_s2": ("u", 0.04, 0.15),
    "gyro_bias_sd_rad_s": ("u", 0.002, 0.01),
    "gyro_bias_drift_rad_s": ("z", 0.3, 0.0005, 0.003),
    "gyro_bias_drift_timescale_s": ("u", 30.0, 200.0),
    "accel_bias_sd_m_s2": ("z", 0.2, 0.01, 0.15),
    # the heel FSR
    "fsr_rise_time_s": ("lu", 0.002, 0.030),
    "fsr_loaded_v": ("u", 2.5, 3.25),
    "fsr_loaded_sd_v": ("u", 0.02, 0.10),
    "fsr_plateau_droop": ("z", 0.3, 0.02, 0.25),
    "fsr_heel_lift_phase": ("u", 0.34, 0.50),
    "fsr_fall_time_s": ("u", 0.02, 0.06),
    "fsr_swing_contact_phase": ("u", 0.76, 0.88),
    "fsr_swing_preload_v": ("u", 0.0, 1.0),
    "fsr_noise_sd_v": ("u", 0.005, 0.03),
    # the depth camera
    "depth_noise_scale": ("lu", 0.6, 2.0),
    "depth_dropout_prob": ("lu", 0.002, 0.02),
    "depth_multipath_bias_m": ("u", 0.0, 0.01),
}
_ELDERLY: dict[str, tuple] = {
    **_YOUNG,
    "cadence_hz": ("n", 0.83, 0.05, 0.70, 0.95),
    "cadence_sd_hz": ("u", 0.015, 0.07),
    "stride_length_m": ("n", 1.15, 0.09, 0.95, 1.35),
    "stance_fraction": ("n", 0.630, 0.015, 0.600, 0.670),
    "shank_amplitude_scale": ("n", 0.85, 0.07, 0.70, 1.00),
    "heel_strike_shank_deg": ("n", 17.0, 4.0, 7.0, 27.0),
    "heel_strike_foot_deg": ("n", 10.0, 3.0, 3.0, 17.0),
    "toe_off_foot_deg": ("n", -45.0, 5.0, -55.0, -35.0),
    "swing_clearance_m": ("u", 0.05, 0.09),
    "impact_accel_m_s2": ("u", 20.0, 45.0),
}
_SPECS = {"young": _YOUNG, "elderly": _ELDERLY}

#: Each donning: roll, pitch and yaw of the unit on the shank uniform within +-this, degrees.
DONNING_MAX_DEG = 10.0
#: Each donning: the unit sits this much higher or lower than the person's habit (sd, max), m.
DONNING_HEIGHT_SD_M, DONNING_HEIGHT_MAX_M = 0.01, 0.025


def _key(*parts: int | str) -> list[int]:
    return [p if isinstance(p, int) else zlib.crc32(p.encode()) for p in parts]


def _quantile(u: float, spec: tuple) -> float:
    kind = spec[0]
    if kind == "n":
        _, mu, sd, lo, hi = spec
        a, b = norm.cdf((lo - mu) / sd), norm.cdf((hi - mu) / sd)
        return float(np.clip(mu + sd * norm.ppf(a + u * (b - a)), lo, hi))
    if kind == "u":
        return float(spec[1] + u * (spec[2] - spec[1]))
    if kind == "lu":
        lo, hi = np.log(spec[1]), np.log(spec[2])
        return float(np.exp(lo + u * (hi - lo)))
    if kind == "z":
        _, p0, lo, hi = spec
        return 0.0 if u < p0 else float(lo + (u - p0) / (1.0 - p0) * (hi - lo))
    raise ValueError(kind)  # pragma: no cover - the tables above use only these kinds


def population_ranges(group: str = "young") -> dict[str, tuple[float, float]]:
    """The documented range ``(lo, hi)`` of every :class:`SubjectParams` field drawn for a
    group (``"young"`` or ``"elderly"``); the ``"z"`` kinds include 0 (no error)."""
    spec = _SPECS[_check_group(group)]
    out = {}
    for name, s in spec.items():
        if s[0] == "n":
            out[name] = (s[3], s[4])
        elif s[0] == "z":
            out[name] = (0.0, s[3])
        else:
            out[name] = (s[1], s[2])
    return out


def _check_group(group: str | None) -> str:
    if group not in GROUPS:
        raise ConfigError(f"group must be one of {', '.join(GROUPS)} (or None), got {group!r}")
    return group


@dataclass(frozen=True)
class SubjectParams:
    """One simulated person (and their shoe's FSR, their unit's IMU and camera).

    Drawn by :func:`draw_subject`; every float field lies in :func:`population_ranges` of
    the person's group. Units are in the names (``_hz`` cycles/s, ``_m``, ``_s``, ``_deg``,
    ``_v`` volts, ``_rad_s``, ``_m_s2``); unit-less scales are relative to the mean walk.

    Attributes
    ----------
    subject, population_seed : int
        Who this is: person ``subject`` of population ``population_seed``.
    group : str
        ``"young"`` or ``"elderly"``.
    cadence_hz, cadence_sd_hz, cadence_timescale_s, stride_length_m, stride_length_exponent
        Speed profile: mean stride frequency, its slow variation and the stride length at
        the mean frequency (scaling with frequency by the exponent).
    stance_fraction : float
        Toe-off phase (longer in the elderly); the foot rockers and the template's
        timing follow it.
    shank_amplitude_scale, heel_strike_shank_deg, shank_phase_warp : float
        The person's sagittal shank curve: the template's excursion scaled, shifted by the
        angle at heel strike, its intra-cycle timing warped.
    stride_jitter, axial_rotation_deg, frontal_rotation_deg, heel_strike_foot_deg,
    toe_off_foot_deg, swing_clearance_m, swing_dorsiflexion_deg, step_width_m,
    impact_accel_m_s2, shank_length_m : float
        The other :class:`~vdga.sim.GaitConfig` fields of the same names.
    camera_height_m, camera_forward_m : float
        Where the person habitually straps the unit (camera centre above the ankle along
        the shank, in front of its axis); each donning shifts the height a little.
    inclination_bias_deg ... accel_bias_sd_m_s2 : float
        The IMU's errors (:class:`~vdga.sim.ImuSimConfig` fields of the same names):
        0 inclination bias for about a quarter of the people.
    fsr_* : float
        The heel FSR (:class:`~vdga.sim.FsrSimConfig` fields without the prefix;
        ``fsr_heel_lift_phase`` is the centre of a 0.05-wide lift window at a 0.60 stance,
        scaled with the person's stance: where the sensor sits under the heel).
    depth_noise_scale, depth_dropout_prob, depth_multipath_bias_m : float
        The ToF camera: range noise relative to the default, dropouts, multipath.
    """

    subject: int
    population_seed: int
    group: str
    cadence_hz: float
    cadence_sd_hz: float
    cadence_timescale_s: float
    stride_length_exponent: float
    stride_length_m: float
    stance_fraction: float
    shank_amplitude_scale: float
    heel_strike_shank_deg: float
    shank_phase_warp: float
    stride_jitter: float
    axial_rotation_deg: float
    frontal_rotation_deg: float
    heel_strike_foot_deg: float
    toe_off_foot_deg: float
    swing_clearance_m: float
    swing_dorsiflexion_deg: float
    step_width_m: float
    impact_accel_m_s2: float
    shank_length_m: float
    camera_height_m: float
    camera_forward_m: float
    inclination_bias_deg: float
    inclination_bias_timescale_s: float
    orientation_noise_deg: float
    gyro_noise_sd_rad_s: float
    accel_noise_sd_m_s2: float
    gyro_bias_sd_rad_s: float
    gyro_bias_drift_rad_s: float
    gyro_bias_drift_timescale_s: float
    accel_bias_sd_m_s2: float
    fsr_rise_time_s: float
    fsr_loaded_v: float
    fsr_loaded_sd_v: float
    fsr_plateau_droop: float
    fsr_heel_lift_phase: float
    fsr_fall_time_s: float
    fsr_swing_contact_phase: float
    fsr_swing_preload_v: float
    fsr_noise_sd_v: float
    depth_noise_scale: float
    depth_dropout_prob: float
    depth_multipath_bias_m: float

    def replace(self, **changes) -> SubjectParams:
        """A copy with fields changed (e.g. ``inclination_bias_deg=0`` for an unbiased IMU)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain dict of the fields (JSON-ready)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Donning:
    """How the unit is worn at one donning (:func:`draw_donning`).

    Attributes
    ----------
    index : int
        The donning's number (0 = the first).
    rpy_deg : tuple of 3 floats
        Roll, pitch, yaw of the unit on the shank (``MountSimConfig.donning_rpy_deg``).
    camera_height_m : float
        Camera centre above the ankle along the shank at this donning.
    """

    index: int
    rpy_deg: tuple[float, float, float]
    camera_height_m: float


def draw_subject(
    subject: int, *, population_seed: int = 0, group: str | None = None
) -> SubjectParams:
    """Person ``subject`` of population ``population_seed``, reproducibly.

    Parameters
    ----------
    subject : int
        Index of the person, >= 0.
    population_seed : int
        Which population (>= 0); the same (seed, subject) is always the same person.
    group : {"young", "elderly"} or None
        Force the group; None draws it (half of the people are elderly). Forcing the group
        a person was drawn with gives the identical person.

    Returns
    -------
    SubjectParams
    """
    if not isinstance(subject, int | np.integer) or subject < 0:
        raise ConfigError(f"subject must be an integer >= 0, got {subject!r}")
    if not isinstance(population_seed, int | np.integer) or population_seed < 0:
        raise ConfigError(f"population_seed must be an integer >= 0, got {population_seed!r}")
    subject, population_seed = int(subject), int(population_seed)

    def u(name: str) -> float:
        return float(np.random.default_rng(_key(population_seed, subject, name)).random())

    if group is None:
        group = "elderly" if u("group") < 0.5 else "young"
    spec = _SPECS[_check_group(group)]
    v = {name: _quantile(u(name), s) for name, s in spec.items()}
    # Taller people (a longer shank) take longer strides: the stride draw is about the
    # group's mean at a 0.42 m shank, scaled with the shank and kept in range.
    lo, hi = population_ranges(group)["stride_length_m"]
    v["stride_length_m"] = float(np.clip(v["stride_length_m"] * v["shank_length_m"] / 0.42, lo, hi))
    # The unit is strapped below the knee (at least 8 cm of shank above the camera).
    v["camera_height_m"] = min(v["camera_height_m"], v["shank_length_m"] - 0.08)
    return SubjectParams(subject=subject, population_seed=population_seed, group=group, **v)


def draw_donning(person: SubjectParams, donning: int = 0) -> Donning:
    """The ``donning``-th time ``person`` puts the unit on: uniform +-10 deg roll, pitch
    and yaw on the shank and a height shift (sd 1 cm, at most 2.5 cm) from their habit.
    Reproducible from (population seed, subject, donning)."""
    if not isinstance(donning, int | np.integer) or donning < 0:
        raise ConfigError(f"donning must be an integer >= 0, got {donning!r}")
    rng = np.random.default_rng(
        _key(person.population_seed, person.subject, "donning", int(donning))
    )
    rpy = tuple(float(x) for x in rng.uniform(-DONNING_MAX_DEG, DONNING_MAX_DEG, 3))
    dh = float(
        np.clip(rng.normal(0.0, DONNING_HEIGHT_SD_M), -DONNING_HEIGHT_MAX_M, DONNING_HEIGHT_MAX_M)
    )
    height = min(person.camera_height_m + dh, person.shank_length_m - 0.06)
    return Donning(int(donning), rpy, height)  # type: ignore[arg-type]


def subject_walk_config(
    person: SubjectParams,
    *,
    donning: int = 0,
    duration_s: float | None = 60.0,
    terrain: str = "level",
    seed: int | None = None,
    base: WalkConfig | None = None,
) -> WalkConfig:
    """The :class:`~vdga.sim.WalkConfig` of ``person`` walking with the unit worn the
    ``donning``-th time.

    Parameters
    ----------
    person : SubjectParams
        From :func:`draw_subject`.
    donning : int
        Which donning (:func:`draw_donning`); the unit's T_cam_imu is the same at every one.
    duration_s : float or None
        Length of the walk (None: the terrain's course).
    terrain : str
        Terrain preset (``level``, ``ramp:<deg>``, ``stairs``, ``clutter``, ``hallway``).
    seed : int or None
        Seed of the walk's own randomness (cadence process, noise streams, clutter); None
        derives one from (population seed, subject, donning), so different people's walks
        are independent.
    base : WalkConfig or None
        Start from this config (sensor rates, window length, ...) instead of the defaults;
        the person's fields replace its values.

    Returns
    -------
    WalkConfig
    """
    p = person
    d = draw_donning(p, donning)
    cfg = base if base is not None else WalkConfig()
    if seed is None:
        seed = int(
            np.random.SeedSequence(
                _key(p.population_seed, p.subject, "walk", d.index)
            ).generate_state(1)[0]
            % 2**31
        )
    r = p.stance_fraction / 0.60  # the mean walk's rocker timing, stretched with the stance
    gait = dataclasses.replace(
        cfg.gait,
        cadence_hz=p.cadence_hz,
        cadence_sd_hz=p.cadence_sd_hz,
        cadence_timescale_s=p.cadence_timescale_s,
        stride_length_m=p.stride_length_m,
        stride_length_exponent=p.stride_length_exponent,
        heel_strike_shank_deg=p.heel_strike_shank_deg,
        toe_off_phase=p.stance_fraction,
        foot_flat_phase=0.10 * r,
        heel_off_phase=0.36 * r,
        heel_strike_foot_deg=p.heel_strike_foot_deg,
        toe_off_foot_deg=p.toe_off_foot_deg,
        swing_clearance_m=p.swing_clearance_m,
        swing_dorsiflexion_deg=p.swing_dorsiflexion_deg,
        step_width_m=p.step_width_m,
        axial_rotation_deg=p.axial_rotation_deg,
        frontal_rotation_deg=p.frontal_rotation_deg,
        impact_accel_m_s2=p.impact_accel_m_s2,
        stride_jitter=p.stride_jitter,
        shank_amplitude_scale=p.shank_amplitude_scale,
        shank_phase_warp=p.shank_phase_warp,
        shank_length_m=p.shank_length_m,
    )
    mount = dataclasses.replace(
        cfg.mount,
        camera_height_m=d.camera_height_m,
        camera_forward_m=p.camera_forward_m,
        donning_rpy_deg=d.rpy_deg,
    )
    imu = dataclasses.replace(
        cfg.imu,
        inclination_bias_deg=p.inclination_bias_deg,
        inclination_bias_timescale_s=p.inclination_bias_timescale_s,
        orientation_noise_deg=p.orientation_noise_deg,
        gyro_noise_sd_rad_s=p.gyro_noise_sd_rad_s,
        accel_noise_sd_m_s2=p.accel_noise_sd_m_s2,
        gyro_bias_sd_rad_s=p.gyro_bias_sd_rad_s,
        gyro_bias_drift_rad_s=p.gyro_bias_drift_rad_s,
        gyro_bias_drift_timescale_s=p.gyro_bias_drift_timescale_s,
        accel_bias_sd_m_s2=p.accel_bias_sd_m_s2,
    )
    lift = p.fsr_heel_lift_phase * r
    fsr = dataclasses.replace(
        cfg.fsr,
        rise_time_s=p.fsr_rise_time_s,
        loaded_v=p.fsr_loaded_v,
        loaded_sd_v=p.fsr_loaded_sd_v,
        plateau_droop=p.fsr_plateau_droop,
        heel_lift_phase=(lift - 0.025, lift + 0.025),
        fall_time_s=p.fsr_fall_time_s,
        swing_contact_phase=p.fsr_swing_contact_phase,
        swing_preload_v=p.fsr_swing_preload_v,
        noise_sd_v=p.fsr_noise_sd_v,
    )
    depth = dataclasses.replace(
        cfg.depth,
        noise_sigma0_m=cfg.depth.noise_sigma0_m * p.depth_noise_scale,
        noise_sigma_per_m2=cfg.depth.noise_sigma_per_m2 * p.depth_noise_scale,
        dropout_prob=p.depth_dropout_prob,
        multipath_bias_m=p.depth_multipath_bias_m,
    )
    return cfg.replace(
        terrain=terrain,
        duration_s=duration_s,
        seed=int(seed),
        gait=gait,
        mount=mount,
        imu=imu,
        fsr=fsr,
        depth=depth,
    )


def population_walk_configs(
    n_subjects: int,
    *,
    population_seed: int = 0,
    donnings: int | tuple[int, ...] = 1,
    group: str | None = None,
    first_subject: int = 0,
    **walk: object,
) -> Iterator[tuple[SubjectParams, int, WalkConfig]]:
    """Walk configs of many people: ``(person, donning, config)`` for subjects
    ``first_subject .. first_subject + n_subjects - 1`` and each donning.

    ``donnings`` is a count (0 .. k-1) or explicit indices; ``group`` forces every person's
    group; ``walk`` goes to :func:`subject_walk_config` (``duration_s``, ``terrain``,
    ``base``). Simulate each config with ``WalkSimulator(cfg).windows(render=False)`` (IMU,
    FSR and truth only, no depth: a 60 s walk in about a second) or ``simulate_walk``.
    """
    idx = tuple(range(donnings)) if isinstance(donnings, int) else tuple(donnings)
    for s in range(first_subject, first_subject + n_subjects):
        person = draw_subject(s, population_seed=population_seed, group=group)
        for k in idx:
            yield person, k, subject_walk_config(person, donning=k, **walk)  # type: ignore[arg-type]

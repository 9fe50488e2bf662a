"""Configuration of the walk simulator: frozen dataclasses, every physical parameter a field.

Defaults follow the dissertation (ch. 6-7: pico flex camera, BNO055 IMU, heel FSR, the
estimated mount ``q_CS`` and 34.9 ms offset) and normative walking data. Load from YAML with
:meth:`WalkConfig.from_yaml`; unknown keys are an error (nothing is silently ignored).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from vdga._errors import ConfigError, yaml_problem

#: Longest simulated recording, s (walk and calibration sequence).
MAX_SIM_DURATION_S = 3600.0

__all__ = [
    "MAX_SIM_DURATION_S",
    "DepthSimConfig",
    "FootConfig",
    "FsrSimConfig",
    "GaitConfig",
    "ImuSimConfig",
    "MountSimConfig",
    "TerrainConfig",
    "WalkConfig",
    "parse_terrain",
]


@dataclass(frozen=True)
class FootConfig:
    """Shoe/foot geometry in the foot frame (origin at the heel's ground contact, x forward
    along the sole, z up from the sole), metres.

    Attributes
    ----------
    length_m, width_m, height_m : float
        Shoe box size (rendered in view below the camera).
    ankle_x_m, ankle_z_m : float
        Ankle joint centre relative to the heel contact point.
    toe_pivot_x_m : float
        Metatarsal (toe-rocker) pivot, ahead of the heel along the sole.
    heel_back_m : float
        How far the shoe extends behind the heel contact point.
    albedo : float
        Infrared reflectance of the shoe (0-1), for the intensity image.
    """

    length_m: float = 0.27
    width_m: float = 0.10
    height_m: float = 0.09
    ankle_x_m: float = 0.06
    ankle_z_m: float = 0.08
    toe_pivot_x_m: float = 0.22
    heel_back_m: float = 0.02
    albedo: float = 0.25


@dataclass(frozen=True)
class GaitConfig:
    """Gait kinematics of the instrumented (right) leg.

    The shank's sagittal angle follows a smooth periodic template (a Fourier series fitted to
    a real shank gyro profile, :mod:`vdga.sim._template`); the foot rolls over heel, flat foot
    and toe rockers in stance (no sliding) and swings on a C2 path between footfalls.

    Attributes
    ----------
    cadence_hz : float
        Mean stride frequency, gait cycles per second (the dissertation: 1.02).
    cadence_sd_hz : float
        Standard deviation of the smoothly varying stride frequency (0.11).
    cadence_timescale_s : float
        Typical period of the cadence changes (the subject was asked to vary speed).
    stride_length_m : float
        Stride length at ``cadence_hz`` (about 137 m of course in ~100 strides).
    stride_length_exponent : float
        Stride length scales as ``(f / cadence_hz) ** exponent``.
    heel_strike_shank_deg : float
        Shank angle from the surface normal at heel strike, positive with the ankle ahead
        of the knee (~+20); the template sets the rest of the cycle (~-45 near toe-off).
    toe_off_phase : float
        Phase of toe-off = stance fraction (~0.6).
    foot_flat_phase, heel_off_phase : float
        End of the heel rocker and start of the toe rocker (phase).
    heel_strike_foot_deg, toe_off_foot_deg : float
        Sole angle to the surface at heel strike (toe up, +) and at toe-off (heel up, -).
    step_down_foot_deg : float
        Sole angle at initial contact of a stride that steps down (stairs): negative, the
        forefoot lands first and the foot rolls down onto the heel.
    swing_clearance_m : float
        Extra knee (and so ankle) lift in early swing on top of the smooth swing path.
    stair_lift_m : float
        Extra early-swing lift on stairs (plus half the step height of the stride).
    swing_dorsiflexion_deg : float
        Ankle dorsiflexion reached in early swing (toe clearance).
    step_width_m : float
        Lateral offset of the instrumented foot from the walking path (to the right).
    axial_rotation_deg, frontal_rotation_deg : float
        Amplitudes of the shank's internal/external (about its long axis) and ab/adduction
        rotations over the cycle.
    impact_accel_m_s2, impact_freq_hz, impact_decay_s : float
        Heel-strike transient: a damped oscillation of the shank along its axis with this
        peak acceleration, frequency and decay time (soft-tissue and shoe response).
    shank_length_m : float
        Ankle to knee joint centre.
    other_leg : bool
        Also render the other (left) leg's shoe and shank, half a cycle out of phase.
    stride_jitter : float
        Relative random variation of the template amplitude from stride to stride.
    shank_amplitude_scale : float
        This person's sagittal shank excursion relative to the template (1 = the template;
        the heel-strike angle stays ``heel_strike_shank_deg``, the swing peak and the
        toe-off angle scale).
    shank_phase_warp : float
        Second-harmonic timing warp of the template within the cycle (0 = none): moves
        the mid-stance and mid-swing events earlier (+) or later (-) without moving heel
        strike or toe-off. The template's toe-off (60 %) is also moved to
        ``toe_off_phase`` by a first-harmonic warp, so a longer stance keeps the shank's
        toe-off trough at toe-off.
    turn_radius_m : float
        Radius of the path's corners (hallway turns).
    turn_stride_reduction : float
        Strides shorten through turns by ``1 / (1 + c |heading change over the stride|)``.
    stop_every_s : float
        Walking time between stops (0 = never stops). Each stop comes to rest in mid-stance
        (the instrumented foot flat, halfway between foot flat and heel off), stands for
        ``stop_duration_s`` and walks on; the cadence eases out and in over
        ``stop_transition_s`` (C2: no acceleration steps). The other leg waits mid-swing.
    stop_duration_s, stop_transition_s : float
        How long each stop stands still, and each slowing down / speeding up, seconds.
    foot : FootConfig
        Shoe geometry.
    """

    cadence_hz: float = 1.02
    cadence_sd_hz: float = 0.11
    cadence_timescale_s: float = 12.0
    stride_length_m: float = 1.37
    stride_length_exponent: float = 1.0
    heel_strike_shank_deg: float = 20.0
    toe_off_phase: float = 0.60
    foot_flat_phase: float = 0.10
    heel_off_phase: float = 0.36
    heel_strike_foot_deg: float = 15.0
    toe_off_foot_deg: float = -55.0
    step_down_foot_deg: float = -15.0
    swing_clearance_m: float = 0.09
    swing_dorsiflexion_deg: float = 8.0
    stair_lift_m: float = 0.15
    step_width_m: float = 0.09
    axial_rotation_deg: float = 10.0
    frontal_rotation_deg: float = 5.0
    impact_accel_m_s2: float = 45.0
    impact_freq_hz: float = 20.0
    impact_decay_s: float = 0.012
    stride_jitter: float = 0.04
    shank_amplitude_scale: float = 1.0
    shank_phase_warp: float = 0.0
    shank_length_m: float = 0.42
    other_leg: bool = True
    turn_radius_m: float = 1.0
    turn_stride_reduction: float = 0.3
    stop_every_s: float = 0.0
    stop_duration_s: float = 2.0
    stop_transition_s: float = 0.4
    foot: FootConfig = field(default_factory=FootConfig)


@dataclass(frozen=True)
class MountSimConfig:
    """Where the camera and IMU sit on the shank.

    Attributes
    ----------
    camera_height_m : float
        Camera optical centre above the ankle, along the shank.
    camera_forward_m : float
        Camera optical centre ahead of the shank axis (front of the shin).
    camera_pitch_deg : float
        Optical axis below the shank's forward perpendicular (adjustable adaptor).
    q_cs_xyzw : tuple of float
        The dissertation's IMU rotation relative to the camera, in its camera axes (x up,
        y right, z forward): ``omega_S = q_CS omega_C q_CS*`` (eq. 7.4), i.e. it maps
        dissertation-camera vectors into S.
    p_cam_imu_m : tuple of float
        IMU origin in the camera frame C (optical), metres (the lever arm).
    timeshift_cam_imu_s : float
        Kalibr's offset: an instant stamped ``t_cam`` by the camera is ``t_cam + timeshift``
        on the IMU clock (34.9 ms).
    donning_rpy_deg : tuple of 3 floats
        How this donning wears the unit, degrees: roll (about the shank's forward x), pitch
        (about its left y) and yaw (about its long axis z, which also moves the unit around
        the shank) of the whole unit relative to its nominal pose on the shank,
        ``R_K_unit = Rz(yaw) Ry(pitch) Rx(roll)``. The camera-IMU transform ``T_cam_imu``
        (``q_cs_xyzw``, ``p_cam_imu_m``) is a property of the unit and does not change.
    """

    camera_height_m: float = 0.28
    camera_forward_m: float = 0.06
    camera_pitch_deg: float = 48.0
    q_cs_xyzw: tuple[float, float, float, float] = (-0.0123, 0.9997, 0.0213, 0.0016)
    p_cam_imu_m: tuple[float, float, float] = (0.0, 0.03, -0.02)
    timeshift_cam_imu_s: float = 0.0349
    donning_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class DepthSimConfig:
    """The ToF depth camera (pico flex-like) and its noise model.

    Attributes
    ----------
    width, height : int
        Image size, pixels (224 x 171).
    fx, fy, cx, cy : float
        Intrinsics, pixels (pico flex-like; the same device as the calibration simulator).
    dist : tuple of float
        Radial-tangential distortion (k1, k2, p1, p2, k3); with the defaults the field of
        view is about 61 x 48 deg (the pico flex: 62 x 45).
    rate_hz : float
        Frame rate (45 fps).
    min_range_m, max_range_m : float
        Pixels outside this radial range are invalid (NaN).
    noise_sigma0_m, noise_sigma_per_m2 : float
        Depth noise standard deviation ``sigma0 + k r^2`` (radial range r in metres) at
        normal incidence, divided by ``sqrt(cos(incidence))`` (less light, more noise).
    dropout_prob : float
        Probability of a random invalid pixel.
    min_cos_incidence : float
        Pixels seen at a more grazing angle are invalid (too little returned light).
    edge_threshold_m : float
        Depth step between neighbours that marks a depth edge.
    flying_pixel_prob : float
        Probability that an edge pixel mixes foreground and background depth.
    multipath_bias_m : float
        Multipath bias: pushes surfaces back by ``bias * (1 - cos(incidence))`` (grazing
        floors collect light from other surfaces; 0 disables it).
    fixed_pattern_sd_m : float
        Per-pixel range offset, constant over the recording (fixed-pattern noise).
    wiggle_amplitude_m, wiggle_period_m : float
        Systematic "wiggling" range error of continuous-wave ToF,
        ``A sin(2 pi r / period)`` (residual after the maker's calibration).
    intensity_gain : float
        Amplitude of a unit-albedo surface at 1 m, normal incidence (uint16 counts).
    intensity_noise_rel : float
        Relative noise of the amplitude image.
    encoding : str
        Depth encoding on the wire, ``"16UC1"`` (mm) or ``"32FC1"`` (m).
    write_intensity : bool
        Also write ``/intensity``.
    crop_m : float
        Range of the ground-visibility truth (the dissertation's 1 m crop).
    visible_min_fraction : float
        The ground counts as visible when at least this fraction of pixels sees it within
        ``crop_m``.
    raycast_threads : int
        Open3D ray-casting threads (0 = all).
    """

    width: int = 224
    height: int = 171
    fx: float = 205.0
    fy: float = 205.0
    cx: float = 112.3
    cy: float = 85.1
    dist: tuple[float, float, float, float, float] = (-0.12, 0.03, 0.0005, -0.0004, 0.0)
    rate_hz: float = 45.0
    min_range_m: float = 0.1
    max_range_m: float = 4.0
    noise_sigma0_m: float = 0.002
    noise_sigma_per_m2: float = 0.002
    dropout_prob: float = 0.005
    min_cos_incidence: float = 0.08
    edge_threshold_m: float = 0.05
    flying_pixel_prob: float = 0.5
    multipath_bias_m: float = 0.005
    fixed_pattern_sd_m: float = 0.002
    wiggle_amplitude_m: float = 0.002
    wiggle_period_m: float = 0.625
    intensity_gain: float = 800.0
    intensity_noise_rel: float = 0.03
    encoding: str = "16UC1"
    write_intensity: bool = True
    crop_m: float = 1.0
    visible_min_fraction: float = 0.05
    raycast_threads: int = 0


@dataclass(frozen=True)
class ImuSimConfig:
    """BNO055-like IMU.

    Attributes
    ----------
    rate_hz : float
        Sample rate (100 Hz), on the IMU clock.
    gyro_noise_sd_rad_s, accel_noise_sd_m_s2 : float
        White noise per sample.
    gyro_bias_sd_rad_s, accel_bias_sd_m_s2 : float
        Standard deviation of the constant (turn-on) bias per axis.
    orientation_noise_deg : float
        White noise of the fused orientation, per axis.
    inclination_bias_deg : float
        RMS tilt of the slowly varying inclination bias of the fused orientation (the
        dissertation saw ~3 deg from the magnetometer-aided fusion).
    inclination_bias_timescale_s : float
        Typical period of that bias' variation.
    accel_bias_m_s2 : tuple of 3 floats or None
        This device's accelerometer bias, frame S, m/s^2 (measured = gain * true + bias +
        noise). None draws it at turn-on from ``accel_bias_sd_m_s2``; a tuple fixes it, so
        that a walk and a static multi-pose recording of "the same device" share it (the
        random draw still happens, so other streams of a seed are unchanged).
    accel_gain : tuple of 3 floats
        Per-axis gain (scale factor) of the accelerometer, 1 = ideal.
    gyro_bias_drift_rad_s : float
        RMS per axis of a slow drift of the gyro bias around its turn-on value (0 = a
        constant bias; thermal drift of a MEMS gyro).
    gyro_bias_drift_timescale_s : float
        Typical period of that drift.
    """

    rate_hz: float = 100.0
    gyro_noise_sd_rad_s: float = 0.01
    accel_noise_sd_m_s2: float = 0.08
    gyro_bias_sd_rad_s: float = 0.005
    accel_bias_sd_m_s2: float = 0.05
    orientation_noise_deg: float = 0.3
    inclination_bias_deg: float = 3.0
    inclination_bias_timescale_s: float = 40.0
    accel_bias_m_s2: tuple[float, float, float] | None = None
    accel_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gyro_bias_drift_rad_s: float = 0.0
    gyro_bias_drift_timescale_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("accel_bias_m_s2", "accel_gain"):
            v = getattr(self, name)
            if v is None and name == "accel_bias_m_s2":
                continue
            try:
                t = tuple(float(x) for x in v)
            except (TypeError, ValueError):
                t = ()
            if len(t) != 3 or not all(math.isfinite(x) for x in t):
                raise ConfigError(f"imu.{name} must be 3 finite numbers, got {v!r}")
            # Frozen: store a tuple of floats even when given a list or an array.
            object.__setattr__(self, name, t)
        if not all(0.5 < g < 1.5 for g in self.accel_gain):
            raise ConfigError(f"imu.accel_gain must lie within 0.5-1.5, got {self.accel_gain}")


@dataclass(frozen=True)
class FsrSimConfig:
    """Heel FSR in a voltage divider read by a 12-bit ADC (dissertation Fig. 26).

    Attributes
    ----------
    loaded_v, loaded_sd_v : float
        Voltage under body weight (~3.2 V) and its stride-to-stride variation.
    rise_time_s : float
        Time constant of the rise after heel strike (above 2.1 V within a few ms).
    plateau_droop : float
        Fraction by which the loaded voltage sags linearly from heel contact to heel lift
        (weight moving forward off a sensor placed at the back of the heel; 0 = flat).
    heel_lift_phase : tuple of float
        The voltage falls to 0 V at a phase drawn uniformly from this range (heel lifts).
    fall_time_s : float
        Duration of that fall.
    swing_contact_phase : float
        Phase at which the heel touches the FSR again in swing (the dissertation: contact
        restored as the foot returns to neutral), to ``swing_preload_v``.
    swing_preload_v : float
        Voltage of that swing contact (well below the 2.1 V heel-strike threshold).
    noise_sd_v : float
        White noise, volts.
    vref_v : float
        ADC reference (3.3 V).
    adc_bits : int
        ADC resolution (12).
    """

    loaded_v: float = 3.2
    loaded_sd_v: float = 0.04
    rise_time_s: float = 0.002
    plateau_droop: float = 0.0
    heel_lift_phase: tuple[float, float] = (0.40, 0.45)
    fall_time_s: float = 0.03
    swing_contact_phase: float = 0.80
    swing_preload_v: float = 0.6
    noise_sd_v: float = 0.01
    vref_v: float = 3.3
    adc_bits: int = 12


@dataclass(frozen=True)
class TerrainConfig:
    """Sizes of the terrain presets (metres, degrees).

    Attributes
    ----------
    ramp_deg : float
        Ramp slope of ``ramp`` (``ramp:<deg>`` sets it).
    ramp_length_m, flat_length_m : float
        Length of each ramp and of the level stretches between them.
    lead_in_m : float
        Level floor from the start of the walk to the first ramp or step.
    stair_rise_m, stair_tread_m : float
        Step height and depth.
    stair_steps : int
        Steps per flight (up, landing, down).
    landing_length_m : float
        Level landing between the up and the down flight.
    clutter_boxes_per_m : float
        Boxes per metre of path in ``clutter`` (beside the walking line, never on it).
    hallway_size_m : tuple of float
        Outer rectangle of the hallway loop (x, y).
    hallway_notch_m : tuple of float
        Width and depth of the three notches that make 18 corners per lap.
    hallway_half_width_m : float
        Distance from the walking line to each wall (at least 3 ft in the dissertation).
    wall_height_m : float
        Wall height.
    floor_albedo, wall_albedo : float
        Infrared reflectance.
    """

    ramp_deg: float = 6.0
    ramp_length_m: float = 8.0
    flat_length_m: float = 5.0
    lead_in_m: float = 2.0
    stair_rise_m: float = 0.17
    stair_tread_m: float = 0.30
    stair_steps: int = 6
    landing_length_m: float = 3.0
    clutter_boxes_per_m: float = 0.6
    hallway_size_m: tuple[float, float] = (18.0, 10.0)
    hallway_notch_m: tuple[float, float] = (4.0, 2.0)
    hallway_half_width_m: float = 1.0
    wall_height_m: float = 2.5
    floor_albedo: float = 0.6
    wall_albedo: float = 0.8


_TERRAINS = ("level", "ramp", "stairs", "clutter", "hallway")


def parse_terrain(spec: str) -> tuple[str, float | None]:
    """Split a terrain preset ``"ramp:6"`` into ``("ramp", 6.0)``; ``"level"`` -> ``("level", None)``."""
    m = re.fullmatch(r"\s*([a-z]+)\s*(?::\s*([-+]?\d+(?:\.\d*)?))?\s*", str(spec))
    if not m or m.group(1) not in _TERRAINS:
        raise ConfigError(
            f"unknown terrain {spec!r}; expected one of level, ramp:<deg>, stairs, clutter, hallway"
        )
    name, arg = m.group(1), m.group(2)
    if arg is not None and name != "ramp":
        raise ConfigError(f"terrain {name!r} takes no parameter (got {spec!r})")
    value = float(arg) if arg is not None else None
    if value is not None and not (-25.0 <= value <= 25.0):
        raise ConfigError(f"ramp slope must be within +-25 deg, got {value}")
    return name, value


@dataclass(frozen=True)
class WalkConfig:
    """Everything a simulated walk depends on (deterministic given ``seed``).

    Attributes
    ----------
    terrain : str
        ``level``, ``ramp:<deg>``, ``stairs``, ``clutter`` or ``hallway``.
    duration_s : float or None
        Length of the recording; None walks the preset's course once (hallway: one lap
        clockwise then one counter-clockwise; others 60 s).
    seed : int
        Seed of every random choice (cadence, noise, clutter, biases).
    start_time_ns : int
        IMU-clock stamp of the first sample (epoch nanoseconds).
    window_s : float
        Length of the generate-merge-write windows (memory is constant in the duration).
    gait, mount, depth, imu, fsr, terrain_sizes
        Sub-configurations.
    """

    terrain: str = "level"
    duration_s: float | None = 60.0
    seed: int = 1
    start_time_ns: int = 1_700_000_000_000_000_000
    window_s: float = 2.0
    gait: GaitConfig = field(default_factory=GaitConfig)
    mount: MountSimConfig = field(default_factory=MountSimConfig)
    depth: DepthSimConfig = field(default_factory=DepthSimConfig)
    imu: ImuSimConfig = field(default_factory=ImuSimConfig)
    fsr: FsrSimConfig = field(default_factory=FsrSimConfig)
    terrain_sizes: TerrainConfig = field(default_factory=TerrainConfig)

    def __post_init__(self) -> None:
        parse_terrain(self.terrain)
        if self.duration_s is not None and not (0 < self.duration_s <= MAX_SIM_DURATION_S):
            # The bound: inf or 1e9 s died in numpy (a 1.9 TiB array); a large finite value
            # fills the disk (about 7 MB of recording per simulated second).
            raise ConfigError(
                f"duration_s must be positive and at most {MAX_SIM_DURATION_S:g} s (one hour, "
                f"~25 GB of recording), got {self.duration_s}"
            )
        g = self.gait
        if not (0.3 <= g.cadence_hz <= 2.0):
            raise ConfigError(
                f"gait.cadence_hz must be within 0.3-2.0 cycles/s, got {g.cadence_hz}"
            )
        if g.cadence_sd_hz < 0 or g.cadence_sd_hz > 0.25 * g.cadence_hz:
            # The cadence process peaks at ~3.5 sd; a quarter of the mean keeps it positive.
            raise ConfigError(
                f"gait.cadence_sd_hz must be within 0 and a quarter of the cadence, got {g.cadence_sd_hz}"
            )
        if not (0 < g.foot_flat_phase < g.heel_off_phase < g.toe_off_phase < 0.9):
            raise ConfigError("gait phases must satisfy 0 < foot_flat < heel_off < toe_off < 0.9")
        if self.depth.rate_hz <= 0 or self.imu.rate_hz <= 0:
            raise ConfigError("sensor rates must be positive")
        if not (0 < self.depth.min_range_m < self.depth.max_range_m):
            raise ConfigError("depth ranges must satisfy 0 < min_range_m < max_range_m")
        if self.depth.encoding not in ("16UC1", "32FC1"):
            raise ConfigError(f"depth.encoding must be 16UC1 or 32FC1, got {self.depth.encoding!r}")
        if g.stop_every_s > 0 and (g.stop_every_s < 2.0 or not (0.1 <= g.stop_transition_s <= 1.0)):
            raise ConfigError(
                "gait.stop_every_s must be 0 (no stops) or >= 2 s of walking, and "
                f"gait.stop_transition_s within 0.1-1 s; got {g.stop_every_s}, {g.stop_transition_s}"
            )
        if abs(g.shank_phase_warp) >= 0.5:
            raise ConfigError(
                f"gait.shank_phase_warp must be within +-0.5, got {g.shank_phase_warp}"
            )
        if not (0.3 <= g.shank_amplitude_scale <= 2.0):
            raise ConfigError(
                f"gait.shank_amplitude_scale must be within 0.3-2.0, got {g.shank_amplitude_scale}"
            )
        from vdga.sim._template import warp_coefficients

        c1, c2 = warp_coefficients(g.toe_off_phase, g.shank_phase_warp)
        if abs(c1) + abs(c2) >= 0.95:
            # The warp u + c1 sin(2 pi u)/2 pi + c2 sin(4 pi u)/4 pi must stay monotone.
            raise ConfigError(
                f"gait.toe_off_phase {g.toe_off_phase} with shank_phase_warp "
                f"{g.shank_phase_warp} folds the template's timing over (|c1| + |c2| = "
                f"{abs(c1) + abs(c2):.2f} >= 0.95); keep toe-off within ~0.5-0.7"
            )
        if not all(math.isfinite(x) and abs(x) <= 45.0 for x in self.mount.donning_rpy_deg):
            raise ConfigError(
                f"mount.donning_rpy_deg must be 3 angles within +-45 deg, got {self.mount.donning_rpy_deg}"
            )
        if not (0.0 <= self.fsr.plateau_droop < 1.0):
            raise ConfigError(
                f"fsr.plateau_droop must be within [0, 1), got {self.fsr.plateau_droop}"
            )
        if self.fsr.rise_time_s <= 0:
            raise ConfigError(f"fsr.rise_time_s must be positive, got {self.fsr.rise_time_s}")
        lo, hi = self.fsr.heel_lift_phase
        if not (g.foot_flat_phase < lo <= hi < g.toe_off_phase):
            raise ConfigError("fsr.heel_lift_phase must lie inside stance after foot flat")
        if self.window_s <= 0.2:
            raise ConfigError("window_s must exceed 0.2 s")
        for section in ("depth", "imu", "fsr", "gait"):
            sub = getattr(self, section)
            for f in fields(sub):
                v = getattr(sub, f.name)
                if not isinstance(v, int | float) or isinstance(v, bool):
                    continue
                if f.name.endswith("_prob") and not (0.0 <= v <= 1.0):
                    raise ConfigError(
                        f"{section}.{f.name} must be a probability in [0, 1], got {v}"
                    )
                if ("_sd" in f.name or f.name.endswith(("_noise_rel", "_m", "_s"))) and v < 0:
                    raise ConfigError(f"{section}.{f.name} must be >= 0, got {v}")

    @property
    def terrain_name(self) -> str:
        return parse_terrain(self.terrain)[0]

    @property
    def ramp_deg(self) -> float:
        """The ramp slope in use (``ramp:<deg>`` overrides ``terrain_sizes.ramp_deg``)."""
        value = parse_terrain(self.terrain)[1]
        return self.terrain_sizes.ramp_deg if value is None else value

    # -- (de)serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (tuples as lists), as written to YAML."""

        def conv(v: Any) -> Any:
            if dataclasses.is_dataclass(v):
                return {f.name: conv(getattr(v, f.name)) for f in fields(v)}
            if isinstance(v, tuple):
                return [conv(x) for x in v]
            return v

        return conv(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, where: str = "config") -> WalkConfig:
        """Build from a nested dict; unknown keys and wrong types raise :class:`ConfigError`."""
        return _build(cls, data, where)

    @classmethod
    def from_yaml(cls, path: str | Path) -> WalkConfig:
        """Load a YAML file (the whole file, or its ``sim:`` / ``walk:`` section)."""
        import yaml

        p = Path(path)
        try:
            data = yaml.safe_load(p.read_text())
        except FileNotFoundError as exc:
            raise ConfigError(f"{p}: no such config file") from exc
        except (yaml.YAMLError, RecursionError) as exc:
            raise ConfigError(f"{p}: not valid YAML ({yaml_problem(exc)})") from None
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"{p}: expected a mapping at the top level")
        for key in ("walk", "sim"):
            if key in data and isinstance(data[key], dict):
                data = data[key]
                break
        return cls.from_dict(data, where=str(p))

    def replace(self, **changes: Any) -> WalkConfig:
        """A copy with top-level fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def _build(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(
            f"{where}: expected a mapping for {cls.__name__}, got {type(data).__name__}"
        )
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {sorted(unknown)} for {cls.__name__}; expected some of {sorted(known)}"
        )
    kwargs: dict[str, Any] = {}
    defaults = cls()
    for name, value in data.items():
        default = getattr(defaults, name)
        sub = f"{where}.{name}"
        if dataclasses.is_dataclass(default):
            kwargs[name] = _build(type(default), value, sub)
        elif default is None and name == "accel_bias_m_s2":
            # Optional vector: null keeps the random draw, else 3 numbers (checked by the class).
            if value is not None and (not isinstance(value, list | tuple) or len(value) != 3):
                raise ConfigError(f"{sub}: expected null or a list of 3 numbers, got {value!r}")
            kwargs[name] = None if value is None else tuple(value)
        elif isinstance(default, tuple):
            if not isinstance(value, list | tuple) or len(value) != len(default):
                raise ConfigError(
                    f"{sub}: expected a list of {len(default)} numbers, got {value!r}"
                )
            kwargs[name] = tuple(float(v) for v in value)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{sub}: expected true/false, got {value!r}")
            kwargs[name] = value
        elif isinstance(default, int) and not isinstance(default, bool):
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(f"{sub}: expected an integer, got {value!r}")
            kwargs[name] = value
        elif isinstance(default, float) or (default is None and name == "duration_s"):
            if value is None and name == "duration_s":
                kwargs[name] = None
                continue
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ConfigError(f"{sub}: expected a number, got {value!r}")
            kwargs[name] = float(value)
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ConfigError(f"{sub}: expected a string, got {value!r}")
            kwargs[name] = value
        else:  # pragma: no cover - every field type is handled above
            kwargs[name] = value
    return cls(**kwargs)

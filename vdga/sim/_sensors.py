"""Sensor models: the mount (camera and IMU on the shank), the IMU and the heel FSR."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.conventions import GRAVITY_M_S2, R_C_THESISCAM
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.sim._config import FsrSimConfig, ImuSimConfig, MountSimConfig

__all__ = [
    "FsrModel",
    "ImuModel",
    "R_shank_cam",
    "mount_calibration",
    "p_shank_cam",
    "specific_force",
]


def mount_calibration(
    mount: MountSimConfig, camera: PinholeCamera | None = None
) -> MountCalibration:
    """The camera-IMU calibration (T_cam_imu, timeshift) of a simulated mount.

    The dissertation's ``q_CS`` maps vectors of its camera axes (x up, y right, z forward)
    into S (eq. 7.4); vdga's C is the optical frame, so ``R_C_S = R_C_THESISCAM R(q_CS)^T``.
    """
    q = np.asarray(mount.q_cs_xyzw, dtype=float)
    R_S_thesis = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    R_C_S = R_C_THESISCAM @ R_S_thesis.T
    return MountCalibration.from_rotation(
        Rotation.from_matrix(R_C_S),
        np.asarray(mount.p_cam_imu_m, dtype=float),
        mount.timeshift_cam_imu_s,
        camera,
    )


def R_shank_cam(mount: MountSimConfig) -> Rotation:
    """Rotation of the camera frame C (optical) into the shank frame K (x forward, y left,
    z up the shank): the optical axis looks forward, ``camera_pitch_deg`` below the shank's
    forward perpendicular; image x points to the subject's right."""
    p = np.radians(mount.camera_pitch_deg)
    z_c = np.array([np.cos(p), 0.0, -np.sin(p)])
    x_c = np.array([0.0, -1.0, 0.0])
    y_c = np.cross(z_c, x_c)
    R = Rotation.from_matrix(np.column_stack([x_c, y_c, z_c]))
    if any(mount.donning_rpy_deg):
        # The whole unit is worn rotated (camera and IMU together: T_cam_imu is unchanged).
        R = R_donning(mount) * R
    return R


def R_donning(mount: MountSimConfig) -> Rotation:
    """Rotation of this donning's unit relative to its nominal pose, in the shank frame K:
    ``Rz(yaw) Ry(pitch) Rx(roll)`` of ``mount.donning_rpy_deg`` (roll, pitch, yaw)."""
    r, p, y = mount.donning_rpy_deg
    return Rotation.from_euler("ZYX", [y, p, r], degrees=True)


def p_shank_cam(mount: MountSimConfig) -> np.ndarray:
    """Camera optical centre in the shank frame K (3,), metres: ``camera_height_m`` up the
    shank, ``camera_forward_m`` in front of its axis, turned about the axis by the donning's
    yaw (a strap rotated on the leg moves the unit around the shank)."""
    r = np.array([mount.camera_forward_m, 0.0, mount.camera_height_m])
    yaw = mount.donning_rpy_deg[2]
    if yaw:
        r = Rotation.from_euler("z", yaw, degrees=True).apply(r)
    return r


def specific_force(R_w_s: Rotation, accel_w: np.ndarray) -> np.ndarray:
    """Specific force in S (N, 3), m/s^2, from the world acceleration (N, 3) of the sensor:
    ``R_WS^T (a_W + g z)`` -- reads +9.81 along the sensor's up axis at rest."""
    a = np.asarray(accel_w, dtype=float) + np.array([0.0, 0.0, GRAVITY_M_S2])
    return R_w_s.inv().apply(a)


def _slow_process(rng: np.random.Generator, n_axes: int, timescale_s: float, n_terms: int = 6):
    """Parameters of a unit-variance sum of slow sinusoids per axis."""
    nu = rng.uniform(0.3, 1.7, (n_axes, n_terms)) / timescale_s
    ph = rng.uniform(0.0, 2 * np.pi, (n_axes, n_terms))
    return nu, ph, np.sqrt(2.0 / n_terms)


def _eval_slow(params, t: np.ndarray) -> np.ndarray:
    nu, ph, amp = params
    arg = 2 * np.pi * t[:, None, None] * nu[None] + ph[None]
    return amp * np.cos(arg).sum(axis=-1)  # (N, n_axes)


class ImuModel:
    """BNO055-like measurements from the true kinematics.

    Gyro: truth + constant turn-on bias + white noise; accelerometer: per-axis gain x truth
    + constant bias (drawn at turn-on, or fixed by ``config.accel_bias_m_s2``) + white noise.
    Orientation: truth with a slowly varying tilt (about world x and y; the inclination error
    of a magnetometer-aided fusion) and white noise. Noise streams are per channel so that the
    values do not depend on the window length.
    """

    def __init__(self, config: ImuSimConfig, rng: np.random.Generator) -> None:
        self.config = config
        c = config
        self.gyro_bias = rng.normal(0.0, c.gyro_bias_sd_rad_s, 3)
        self.accel_bias = rng.normal(0.0, c.accel_bias_sd_m_s2, 3)
        if c.accel_bias_m_s2 is not None:
            # Drawn first all the same: the streams below (and so every other value of a
            # seed) stay bit-identical whether or not the bias is fixed.
            self.accel_bias = np.asarray(c.accel_bias_m_s2, dtype=float)
        self.accel_gain = np.asarray(c.accel_gain, dtype=float)
        self._tilt = _slow_process(rng, 2, c.inclination_bias_timescale_s)
        seeds = rng.integers(0, 2**63 - 1, 3)
        self._rng_gyro, self._rng_accel, self._rng_quat = (
            np.random.default_rng(int(s)) for s in seeds
        )
        # Drawn last and only when enabled: a default config's values stay bit-identical.
        self._drift = (
            _slow_process(rng, 3, c.gyro_bias_drift_timescale_s)
            if c.gyro_bias_drift_rad_s > 0
            else None
        )

    def gyro_bias_at(self, t_s: np.ndarray) -> np.ndarray:
        """The gyro bias (N, 3), rad/s, frame S, at times t (N,): turn-on bias plus drift."""
        t = np.asarray(t_s, dtype=float)
        b = np.broadcast_to(self.gyro_bias, (len(t), 3))
        if self._drift is None:
            return b
        return b + self.config.gyro_bias_drift_rad_s * _eval_slow(self._drift, t)

    def tilt_bias(self, t_s: np.ndarray) -> Rotation:
        """The orientation's inclination bias (a world-frame rotation) at times t (N,)."""
        per_axis = np.radians(self.config.inclination_bias_deg) / np.sqrt(2.0)
        v = per_axis * _eval_slow(self._tilt, np.asarray(t_s, dtype=float))
        return Rotation.from_rotvec(np.column_stack([v, np.zeros(len(v))]))

    def measure(
        self, t_s: np.ndarray, R_w_s: Rotation, omega_w: np.ndarray, accel_w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measurements at N instants.

        Parameters
        ----------
        t_s : ndarray, shape (N,)
            Times, seconds.
        R_w_s : Rotation
            True orientation (S into W), N rotations.
        omega_w : ndarray, shape (N, 3)
            True angular velocity in W, rad/s.
        accel_w : ndarray, shape (N, 3)
            True acceleration of the sensor origin in W, m/s^2.

        Returns
        -------
        quat_xyzw : ndarray, shape (N, 4)
            Measured orientation R_WS (w >= 0).
        gyro_rad_s : ndarray, shape (N, 3)
            Angular velocity in S.
        accel_m_s2 : ndarray, shape (N, 3)
            Specific force in S.
        """
        c = self.config
        n = len(t_s)
        R_s_w = R_w_s.inv()
        bias = self.gyro_bias if self._drift is None else self.gyro_bias_at(t_s)
        gyro = (
            R_s_w.apply(omega_w) + bias + self._rng_gyro.normal(0.0, c.gyro_noise_sd_rad_s, (n, 3))
        )
        accel = (
            self.accel_gain * specific_force(R_w_s, accel_w)
            + self.accel_bias
            + self._rng_accel.normal(0.0, c.accel_noise_sd_m_s2, (n, 3))
        )
        noise = Rotation.from_rotvec(
            self._rng_quat.normal(0.0, np.radians(c.orientation_noise_deg), (n, 3))
        )
        q = (self.tilt_bias(t_s) * R_w_s * noise).as_quat(canonical=True)
        return q, gyro, accel


class FsrModel:
    """Heel FSR divider voltage over the gait cycle (dissertation Fig. 26).

    0 V unloaded; at heel strike a first-order rise (time constant ``rise_time_s``) to the
    stride's loaded level (~3.2 V), optionally sagging by ``plateau_droop`` through stance;
    to 0 V as the heel lifts (phase 0.40-0.45); in swing the heel touches the FSR again at a
    low preload; 12-bit ADC quantisation.
    """

    def __init__(self, config: FsrSimConfig, n_strides: int, rng: np.random.Generator) -> None:
        self.config = config
        c = config
        self.loaded_v = np.clip(rng.normal(c.loaded_v, c.loaded_sd_v, n_strides), 0.0, c.vref_v)
        self.lift_phase = rng.uniform(c.heel_lift_phase[0], c.heel_lift_phase[1], n_strides)
        self.preload_v = np.clip(
            rng.normal(c.swing_preload_v, 0.15 * c.swing_preload_v, n_strides), 0.0, None
        )
        self._rng = np.random.default_rng(int(rng.integers(0, 2**63 - 1)))

    def clean_voltage(
        self,
        t_s: np.ndarray,
        t_hs: np.ndarray,
        stride: np.ndarray,
        heel_delay_s: np.ndarray | None = None,
        stride_phase: np.ndarray | None = None,
        lift_time_s: np.ndarray | None = None,
    ) -> np.ndarray:
        """Noise-free voltage (N,) at times t given the initial contacts ``t_hs``, each
        time's stride index and, per stride, the delay from initial contact to heel contact
        (forefoot landings; None = heel first). ``stride_phase`` (N,: the walk's phase within
        the stride) and ``lift_time_s`` (per stride, contact to heel lift, seconds) replace
        the time-proportional phase when the walker stops within strides."""
        c = self.config
        t = np.asarray(t_s, dtype=float)
        k = stride
        period = t_hs[k + 1] - t_hs[k]
        tau = t - t_hs[k]
        u = tau / period if stride_phase is None else stride_phase
        pre_prev = self.preload_v[np.maximum(k - 1, 0)]
        delay = 0.0 if heel_delay_s is None else heel_delay_s[k]
        rise = 1.0 - np.exp(-np.maximum(tau - delay, 0.0) / c.rise_time_s)
        loaded = pre_prev + (self.loaded_v[k] - pre_prev) * rise
        # Heel lift: smooth fall to zero over fall_time_s starting at the stride's lift phase.
        lift_t = self.lift_phase[k] * period if lift_time_s is None else lift_time_s[k]
        if c.plateau_droop > 0:
            # Weight moves forward off the sensor through stance: a linear sag to lift.
            loaded = loaded * (1.0 - c.plateau_droop * np.clip(tau / lift_t, 0.0, 1.0))
        fall = 1.0 - np.clip((tau - lift_t) / c.fall_time_s, 0.0, 1.0)
        fall = fall * fall * (3 - 2 * fall)
        v = loaded * fall
        # Swing: contact restored at a low preload as the foot returns to neutral.
        contact = np.clip((u - c.swing_contact_phase) / 0.08, 0.0, 1.0)
        v = v + self.preload_v[k] * contact * contact * (3 - 2 * contact)
        return v

    def measure(
        self,
        t_s: np.ndarray,
        t_hs: np.ndarray,
        stride: np.ndarray,
        heel_delay_s: np.ndarray | None = None,
        stride_phase: np.ndarray | None = None,
        lift_time_s: np.ndarray | None = None,
    ) -> np.ndarray:
        """ADC voltage (N,): clean + noise, clipped to [0, vref], quantised to ``adc_bits``."""
        c = self.config
        v = self.clean_voltage(t_s, t_hs, stride, heel_delay_s, stride_phase, lift_time_s)
        v = v + self._rng.normal(0.0, c.noise_sd_v, len(t_s))
        levels = 2**c.adc_bits - 1
        return np.rint(np.clip(v, 0.0, c.vref_v) / c.vref_v * levels) * (c.vref_v / levels)

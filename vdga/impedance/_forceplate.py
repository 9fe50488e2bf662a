"""Force-plate inertia (dissertation ch. 2): identify it unloaded, then remove it from trials.

A force plate on a moving platform measures, besides the subject, its own inertial force and
torque. Eq. (2.3), (2.6) give them from the plate's kinematics (about the plate origin P, in
the plate frame):

    F = m (a0 - g) + F_bias,   a0 = a + dw x r + w x (w x r)
    T = I dw + w x (I w) + r x m (a0 - g) - v x m (v + w x r) + T_bias

with mass m (known), inertia tensor I about the CoM, CoM offset r, origin velocity v and
acceleration a, body angular velocity w and acceleration dw, gravity g. The parameters
theta = [Ixx, Iyy, Izz, Iyz, Ixz, Ixy, r, T_bias, F_bias] minimise the squared residual of
both equations over an unloaded calibration run (eq. 2.7-2.9); the model is nonlinear in r,
so this uses ``scipy.optimize.least_squares`` (the dissertation used fmincon).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.optimize import least_squares

from vdga._errors import InputError
from vdga.base import Estimator
from vdga.conventions import GRAVITY_M_S2
from vdga.impedance._base import vaf_percent

__all__ = ["ForcePlateInertia", "ForcePlateRun", "inertia_tensor", "simulate_force_plate"]


def inertia_tensor(moments_kgm2, products_kgm2) -> np.ndarray:
    """Symmetric 3x3 inertia tensor from ``[Ixx, Iyy, Izz]`` and ``[Iyz, Ixz, Ixy]`` (kg m^2)."""
    (xx, yy, zz), (yz, xz, xy) = moments_kgm2, products_kgm2
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=np.float64)


def _wrench(theta, mass_kg, w, dw, v, a, g):
    inertia = inertia_tensor(theta[0:3], theta[3:6])
    r, t_bias, f_bias = theta[6:9], theta[9:12], theta[12:15]
    a0 = a + np.cross(dw, r) + np.cross(w, np.cross(w, r))
    force = mass_kg * (a0 - g) + f_bias
    iw = w @ inertia
    torque = (
        dw @ inertia
        + np.cross(w, iw)
        + np.cross(r, mass_kg * (a0 - g))
        - np.cross(v, mass_kg * (v + np.cross(w, r)))
        + t_bias
    )
    return force, torque


class ForcePlateInertia(Estimator):
    """Force-plate inertial parameters from an unloaded calibration run (eq. 2.7-2.9).

    Parameters
    ----------
    mass_kg : float
        Mass above the force sensors (known, fixed), kg; default 4.64, the manufacturer value
        the dissertation used (2.3).
    gravity_m_s2 : tuple of 3 float
        Gravity in the plate frame, m/s^2 (dissertation: y up, so (0, -9.81, 0)).

    Attributes
    ----------
    moments_kgm2_ : ndarray (3,)
        [Ixx, Iyy, Izz] about the CoM, kg m^2.
    products_kgm2_ : ndarray (3,)
        [Iyz, Ixz, Ixy], kg m^2.
    com_m_ : ndarray (3,)
        CoM relative to the plate origin, m.
    torque_bias_nm_ : ndarray (3,)
        Constant torque offset, N m.
    force_bias_n_ : ndarray (3,)
        Constant force offset, N.
    vaf_torque_, vaf_force_ : ndarray (3,)
        Percent variance of each measured component accounted for by the model.
    """

    def __init__(self, *, mass_kg: float = 4.64, gravity_m_s2=(0.0, -GRAVITY_M_S2, 0.0)) -> None:
        self.mass_kg = mass_kg
        self.gravity_m_s2 = gravity_m_s2

    @staticmethod
    def _check(**arrays):
        shapes = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}
        n = None
        for name, x in shapes.items():
            if x.ndim != 2 or x.shape[1] != 3:
                raise InputError(f"{name} must have shape (N, 3), got {x.shape}")
            if n is None:
                n = x.shape[0]
            elif x.shape[0] != n:
                raise InputError(f"{name} has {x.shape[0]} samples, expected {n} like the others")
            if not np.isfinite(x).all():
                raise InputError(f"{name} has non-finite values (NaN/inf)")
        if n < 50:
            raise InputError(f"too few samples for 15 parameters: {n}, need at least 50")
        return shapes

    def estimate(
        self,
        angular_velocity_rad_s,
        angular_acceleration_rad_s2,
        velocity_m_s,
        acceleration_m_s2,
        force_n,
        torque_nm,
    ) -> ForcePlateInertia:
        """Fit the plate's inertial parameters to an unloaded run.

        Parameters
        ----------
        angular_velocity_rad_s, angular_acceleration_rad_s2 : array_like (N, 3)
            Body angular velocity (rad/s) and acceleration (rad/s^2), plate frame.
        velocity_m_s, acceleration_m_s2 : array_like (N, 3)
            Velocity (m/s) and acceleration (m/s^2) of the plate origin, plate frame.
        force_n, torque_nm : array_like (N, 3)
            Measured force (N) and torque (N m) at the origin, plate frame.

        Returns
        -------
        self
        """
        x = self._check(angular_velocity_rad_s=angular_velocity_rad_s,
                        angular_acceleration_rad_s2=angular_acceleration_rad_s2,
                        velocity_m_s=velocity_m_s, acceleration_m_s2=acceleration_m_s2,
                        force_n=force_n, torque_nm=torque_nm)  # fmt: skip
        if not self.mass_kg > 0:
            raise InputError(f"mass_kg must be positive, got {self.mass_kg}")
        w, dw, v, a, f, t = x.values()
        g = np.asarray(self.gravity_m_s2, dtype=np.float64)

        def residual(theta):
            fp, tp = _wrench(theta, self.mass_kg, w, dw, v, a, g)
            return np.concatenate([(tp - t).ravel(), (fp - f).ravel()])

        sol = least_squares(residual, np.zeros(15), method="lm", x_scale="jac")
        th = sol.x
        self.moments_kgm2_ = th[0:3]
        self.products_kgm2_ = th[3:6]
        self.com_m_ = th[6:9]
        self.torque_bias_nm_ = th[9:12]
        self.force_bias_n_ = th[12:15]
        fp, tp = _wrench(th, self.mass_kg, w, dw, v, a, g)
        self.vaf_torque_ = np.array([vaf_percent(t[:, i], tp[:, i]) for i in range(3)])
        self.vaf_force_ = np.array([vaf_percent(f[:, i], fp[:, i]) for i in range(3)])
        self._theta = th
        return self

    def inertial_wrench(
        self, angular_velocity_rad_s, angular_acceleration_rad_s2, velocity_m_s, acceleration_m_s2
    ) -> tuple[np.ndarray, np.ndarray]:
        """The plate's own force (N) and torque (N m), (N, 3) each, for a trial's kinematics.

        Subtract them from a loaded trial's measurements (eq. 3.4) to get the subject's.
        """
        if getattr(self, "_theta", None) is None:
            raise InputError("ForcePlateInertia: call estimate() on a calibration run first")
        x = self._check(angular_velocity_rad_s=angular_velocity_rad_s,
                        angular_acceleration_rad_s2=angular_acceleration_rad_s2,
                        velocity_m_s=velocity_m_s, acceleration_m_s2=acceleration_m_s2)  # fmt: skip
        g = np.asarray(self.gravity_m_s2, dtype=np.float64)
        return _wrench(self._theta, self.mass_kg, *x.values(), g)


# Dissertation Table 1, mean estimates (g m^2 -> kg m^2, mm -> m).
TABLE1_MOMENTS_KGM2 = (0.0350, 0.1317, 0.1196)
TABLE1_PRODUCTS_KGM2 = (0.0001, 0.0019, 0.0004)
TABLE1_COM_M = (0.0048, -0.0069, 0.0023)


@dataclass(frozen=True)
class ForcePlateRun:
    """A simulated unloaded calibration run (all arrays (N, 3), plate frame).

    Attributes
    ----------
    angular_velocity_rad_s, angular_acceleration_rad_s2, velocity_m_s, acceleration_m_s2
        Plate kinematics.
    force_n, torque_nm
        Measured wrench (with noise).
    rate_hz : float
        Sampling rate.
    theta : ndarray (15,)
        True [moments, products, com, torque bias, force bias].
    """

    angular_velocity_rad_s: np.ndarray
    angular_acceleration_rad_s2: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    force_n: np.ndarray
    torque_nm: np.ndarray
    rate_hz: float
    theta: np.ndarray


def simulate_force_plate(
    *,
    mass_kg: float = 4.64,
    moments_kgm2=TABLE1_MOMENTS_KGM2,
    products_kgm2=TABLE1_PRODUCTS_KGM2,
    com_m=TABLE1_COM_M,
    torque_bias_nm=(0.3, -0.2, 0.1),
    force_bias_n=(1.0, -2.0, 0.5),
    duration_s: float = 30.0,
    rate_hz: float = 350.0,
    bandwidth_hz: float = 15.0,
    omega_rms_rad_s: float = 0.6,
    torque_noise_nm: float = 0.02,
    force_noise_n: float = 0.5,
    gravity_m_s2=(0.0, -GRAVITY_M_S2, 0.0),
    random_state: int | None = 0,
) -> ForcePlateRun:
    """Simulate an unloaded platform run (ch. 2.2.2: random actuation, 30 s, 350 Hz).

    The two-DOF platform mostly rotates the plate about x (IE) and z (DP); rotation about the
    plate normal y is 10x smaller, which is why Iyy is the least certain parameter (as the
    dissertation's Table 1 spread shows). Defaults: Table 1's mean inertia and CoM.
    """
    rng = np.random.default_rng(random_state)
    n = round(duration_s * rate_hz)
    sos = signal.butter(4, bandwidth_hz, fs=rate_hz, output="sos")

    def smooth(rms):
        x = signal.sosfiltfilt(sos, rng.standard_normal((n, 3)), axis=0)
        return x / x.std(axis=0) * np.asarray(rms)

    w = smooth([omega_rms_rad_s, 0.1 * omega_rms_rad_s, omega_rms_rad_s])
    v = smooth([0.02, 0.02, 0.02])
    dt = 1.0 / rate_hz
    dw, a = np.gradient(w, dt, axis=0), np.gradient(v, dt, axis=0)
    theta = np.concatenate([moments_kgm2, products_kgm2, com_m, torque_bias_nm, force_bias_n])
    g = np.asarray(gravity_m_s2, dtype=np.float64)
    f, t = _wrench(theta, mass_kg, w, dw, v, a, g)
    f = f + rng.normal(0.0, force_noise_n, f.shape)
    t = t + rng.normal(0.0, torque_noise_nm, t.shape)
    return ForcePlateRun(w, dw, v, a, f, t, float(rate_hz), theta)

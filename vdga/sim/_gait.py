"""Walking kinematics of the instrumented shank and foot (world frame W, ENU).

Model
-----
- Phase: a continuous cycle count ``Phi(t) = integral f dt`` with a smoothly varying stride
  frequency f(t) (a sum of slow sinusoids, never stopping). Heel strikes are the instants
  where Phi crosses an integer; stride k spans Phi in [k, k+1).
- Footfalls: heel contact points along the walking path, stride length growing with the
  stride frequency, snapped to whole ground pieces on stairs/ramps.
- Stance (phase < toe-off): the foot rolls over three rockers without sliding -- about the
  heel contact (heel strike to foot flat), flat, then about the metatarsal pivot (heel off to
  toe-off). The ankle follows from the foot; the shank rotates about the ankle.
- Swing: the knee moves on a quintic Hermite path from its toe-off state (position,
  velocity, acceleration) to the next heel-strike state, plus a clearance bump; the ankle
  hangs from it along the shank; C2 throughout.
- Shank orientation: ``R_WK = Rz(yaw) Ry(-(slope + theta)) Rx(frontal) Rz(axial)`` (yaw a
  smooth spline through the planted feet's headings) with shank
  frame K (x forward, y left, z up from ankle to knee) and theta the template's sagittal angle
  (positive: ankle ahead of knee).
- Heel-strike transient: a damped oscillation of the shank along its axis after each contact.

Derivatives for the IMU are central differences (h = 0.5 ms) of this exact trajectory.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from vdga.sim._config import GaitConfig
from vdga.sim._template import TEMPLATE_TOE_OFF_PHASE, shank_template, warp_coefficients
from vdga.sim._terrain import Terrain

__all__ = ["ShankState", "WalkKinematics"]


def _smoothstep(u: np.ndarray) -> np.ndarray:
    """Quintic 0->1 with zero first and second derivative at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def _rot_xz(
    beta: np.ndarray, x: float | np.ndarray, z: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate sagittal vectors (x forward, z up) by beta (toe-up positive)."""
    c, s = np.cos(beta), np.sin(beta)
    return x * c - z * s, x * s + z * c


@dataclass(frozen=True)
class ShankState:
    """Kinematic state at N instants (world frame W).

    Attributes
    ----------
    ankle_w : ndarray, shape (N, 3)
        Ankle joint centre (incl. the heel-strike transient), metres.
    R_w_shank : Rotation
        N rotations of the shank frame K into W.
    R_w_foot : Rotation
        N rotations of the foot frame (x along the sole, z up from it) into W.
    p_w_foot : ndarray, shape (N, 3)
        Foot frame origin (heel contact point of the sole), metres.
    phase : ndarray, shape (N,)
        Continuous cycle count Phi(t); its fractional part is the gait phase.
    """

    ankle_w: np.ndarray
    R_w_shank: Rotation
    R_w_foot: Rotation
    p_w_foot: np.ndarray
    phase: np.ndarray


class WalkKinematics:
    """The exact trajectory of a walk; evaluate it at any times with :meth:`state`.

    Parameters
    ----------
    gait : GaitConfig
        Kinematic parameters.
    terrain : Terrain
        Ground and walking path.
    duration_s : float or None
        Walk length; None walks ``terrain.course_length_m`` (then ``duration_s_`` tells).
    rng : numpy.random.Generator
        Source of the cadence process, initial phase and stride-to-stride jitter.
    """

    _T_BEFORE = 4.0  # seconds of walk simulated before t = 0 (camera time offset, splines)
    _T_AFTER = 4.0

    def __init__(
        self, gait: GaitConfig, terrain: Terrain, duration_s: float | None, rng: np.random.Generator
    ) -> None:
        self.gait = gait
        self.terrain = terrain
        self.template = shank_template()
        g = gait
        # This person's timing: the template's toe-off moved to theirs (identity at 0.60).
        self._warp = (
            (0.0, 0.0)
            if g.toe_off_phase == TEMPLATE_TOE_OFF_PHASE and g.shank_phase_warp == 0.0
            else warp_coefficients(g.toe_off_phase, g.shank_phase_warp)
        )
        # Cadence process: unit-variance sum of slow sinusoids.
        n = 6
        self._nu = rng.uniform(0.3, 1.7, n) / g.cadence_timescale_s
        self._ph = rng.uniform(0.0, 2 * np.pi, n)
        self._amp = g.cadence_sd_hz * np.sqrt(2.0 / n)
        self._phi0 = float(rng.uniform(0.0, 1.0))
        self._phi0 -= self._Phi_raw(np.array([0.0]))[0]  # Phi(0) = the drawn initial phase
        self._stops = self._plan_stops(duration_s)
        # Jitter of the template amplitude, smooth in Phi.
        self._jnu = rng.uniform(0.1, 0.4, 4)
        self._jph = rng.uniform(0.0, 2 * np.pi, 4)
        self._jamp = g.stride_jitter * np.sqrt(2.0 / 4)
        self._side = 1.0  # +1 the instrumented right leg, -1 the left
        self._footfalls_of: tuple[np.ndarray, np.ndarray] | None = None
        self._plan(duration_s)

    def other_leg(self) -> WalkKinematics:
        """The contralateral (left) leg: the same cadence process half a cycle later, each
        foot landing halfway between two footfalls of this leg, mirrored sideways. Used to
        render the other shoe and shank when they come into view."""
        other = copy.copy(self)
        other._side = -self._side
        other._phi0 = self._phi0 + 0.5
        other._footfalls_of = (self.t_hs, self.s_heel)
        other._plan(self.duration_s_)
        return other

    # -- phase ----------------------------------------------------------------------------------
    def _Phi_raw(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        w = 2 * np.pi * self._nu
        return self.gait.cadence_hz * t + self._amp * np.sum(
            np.sin(np.multiply.outer(t, w) + self._ph) / w, axis=-1
        )

    def _f_raw(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        w = 2 * np.pi * self._nu
        return self.gait.cadence_hz + self._amp * np.sum(
            np.cos(np.multiply.outer(t, w) + self._ph), axis=-1
        )

    def _plan_stops(self, duration_s: float | None) -> np.ndarray | None:
        """Real-time starts (S,) of each stop's slowing down; None without stops.

        Stop j comes to rest where the walking phase first reaches mid-stance after
        ``j * stop_every_s`` of walking; the slowing down covers half its duration of
        walking time (the quintic ease's mean), so it starts that much earlier.
        """
        g = self.gait
        if g.stop_every_s <= 0:
            return None
        end = (duration_s if duration_s is not None else 3600.0) + self._T_AFTER + 1.0
        dT, D = g.stop_transition_s, g.stop_duration_s
        u_stand = 0.5 * (g.foot_flat_phase + g.heel_off_phase)
        tau = np.arange(0.0, end, 0.005)
        phi = self._phi0 + self._Phi_raw(tau)
        starts = []
        j = 1
        while True:
            tau_j = j * g.stop_every_s
            lost = len(starts) * (dT + D)
            if tau_j + lost > end:
                break
            i0 = int(np.searchsorted(tau, tau_j))
            target = np.floor(phi[i0] - u_stand) + 1.0 + u_stand
            tau_star = float(np.interp(target, phi, tau))
            starts.append(tau_star - 0.5 * dT + lost)
            j += 1
        return np.array(starts)

    def walking_time(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Walking time tau(t) (N,) (real time less the time spent stopping) and its rate
        dtau/dt (N,) in [0, 1]; ``(t, 1)`` without stops."""
        t = np.asarray(t, dtype=float)
        if self._stops is None:
            return t, np.ones_like(t)
        g = self.gait
        dT, D = g.stop_transition_s, g.stop_duration_s
        x = (t[..., None] - self._stops) / dT  # (N, S), in transition widths
        a = np.clip(x, 0.0, 1.0)
        b = np.clip(x - 1.0 - D / dT, 0.0, 1.0)
        ease = a**3 * (10 - 15 * a + 6 * a * a)
        ease_b = b**3 * (10 - 15 * b + 6 * b * b)
        # Integral of the quintic ease from 0 to x: x^6 - 3 x^5 + 2.5 x^4.
        int_a = a**6 - 3 * a**5 + 2.5 * a**4
        int_b = b**6 - 3 * b**5 + 2.5 * b**4
        hold = np.clip(x - 1.0, 0.0, D / dT)
        lost = dT * (int_a + hold + b - int_b)
        rate = 1.0 - np.sum(ease - ease_b, axis=-1)
        return t - lost.sum(axis=-1), rate

    def phase(self, t: np.ndarray) -> np.ndarray:
        """Continuous cycle count Phi(t) (heel strikes at integers)."""
        if self._stops is None:
            return self._phi0 + self._Phi_raw(t)
        return self._phi0 + self._Phi_raw(self.walking_time(t)[0])

    def cadence(self, t: np.ndarray) -> np.ndarray:
        """Stride frequency f(t) = dPhi/dt, cycles/s (0 while stopped)."""
        if self._stops is None:
            return self._f_raw(t)
        tau, rate = self.walking_time(t)
        return self._f_raw(tau) * rate

    def stopped(self, t: np.ndarray) -> np.ndarray:
        """Whether the walker stands still at times t (N,), bool (the cadence is zero)."""
        return self.walking_time(t)[1] <= 0.0

    def _time_of_phase(self, phi: np.ndarray) -> np.ndarray:
        """Invert Phi (monotone) on the planning grid, refined by two Newton steps."""
        t = np.interp(phi, self._grid_phi, self._grid_t)
        if self._stops is not None:
            # Phi is flat while stopped (never at the phases asked for): refine in walking time.
            tau = np.interp(t, self._grid_t, self._grid_tau)
            for _ in range(2):
                tau = tau - (self._phi0 + self._Phi_raw(tau) - phi) / self._f_raw(tau)
            g0, g1 = self._grid_tau[0], self._grid_tau[-1]
            # Beyond the grid (the stride after the end) walking and real time run together.
            return (
                np.interp(tau, self._grid_tau, self._grid_t)
                + np.maximum(tau - g1, 0.0)
                + np.minimum(tau - g0, 0.0)
            )
        for _ in range(2):
            t = t - (self.phase(t) - phi) / self.cadence(t)
        return t

    # -- planning -----------------------------------------------------------------------------
    def _plan(self, duration_s: float | None) -> None:
        g, tr = self.gait, self.terrain
        t_end_guess = (duration_s if duration_s is not None else 3600.0) + self._T_AFTER
        self._grid_t = np.arange(-self._T_BEFORE - 1.0, t_end_guess + 1.0, 0.01)
        self._grid_phi = self.phase(self._grid_t)
        if self._stops is not None:
            self._grid_t = np.arange(-self._T_BEFORE - 1.0, t_end_guess + 1.0, 0.001)
            self._grid_tau = self.walking_time(self._grid_t)[0]
            self._grid_phi = self._phi0 + self._Phi_raw(self._grid_tau)
        k0 = int(np.floor(self._grid_phi[0])) + 1
        k1 = int(np.floor(self._grid_phi[-1]))
        ks = np.arange(k0, k1 + 1)
        t_hs = self._time_of_phase(ks.astype(float))
        # Stride frequency in walking time: a stride with a stop is not a slow one.
        f_stride = 1.0 / np.diff(t_hs if self._stops is None else self.walking_time(t_hs)[0])
        # Footfalls along the path (arc length s of the heel), one per stride.
        foot = g.foot
        intervals = tr.footfall_intervals(foot.heel_back_m, foot.length_m - foot.heel_back_m)
        # The footfall nearest t = 0 is near arc length 0; earlier ones lie behind it.
        n_before = int(np.sum(t_hs < 0.0))
        lengths = g.stride_length_m * (f_stride / g.cadence_hz) ** g.stride_length_exponent
        s_list = np.zeros(len(t_hs))
        s_list[0] = -float(np.sum(lengths[:n_before]))
        prev_step = False
        path = tr.path
        for i in range(1, len(t_hs)):
            if intervals is None:
                # Shorter strides through turns: by 1 / (1 + c |heading change|) over the stride.
                L = lengths[i - 1]
                h = path.evaluate(np.array([s_list[i - 1], s_list[i - 1] + L]))[1]
                s_list[i] = s_list[i - 1] + L / (1.0 + g.turn_stride_reduction * abs(h[1] - h[0]))
            else:
                s_list[i], prev_step = self._snap(
                    intervals, s_list[i - 1], lengths[i - 1], prev_step, tr.tread_m
                )
        if self._footfalls_of is not None:
            # The other leg lands between this leg's footfalls (interpolated in time).
            t_ref, s_ref = self._footfalls_of
            s_list = np.interp(t_hs, t_ref, s_ref)
            if intervals is not None:
                lo, hi = intervals[:, 0], intervals[:, 1]
                cand = np.clip(s_list[:, None], lo[None], hi[None])
                s_list = cand[
                    np.arange(len(s_list)), np.argmin(np.abs(cand - s_list[:, None]), axis=1)
                ]
        if duration_s is None:
            if tr.course_length_m is None:
                duration_s = 60.0
            else:
                i_end = int(np.searchsorted(s_list, tr.course_length_m))
                duration_s = float(t_hs[min(i_end, len(t_hs) - 1)])
            keep = t_hs < duration_s + self._T_AFTER + 2.0
            t_hs, s_list = t_hs[keep], s_list[: keep.sum()]
            ks = ks[: keep.sum()]
        self.duration_s_ = float(duration_s)
        self.k0 = int(ks[0])
        self.t_hs = t_hs
        self.t_to = self._time_of_phase(ks + g.toe_off_phase)
        xy, heading = tr.path.evaluate(s_list)
        left = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        heel_xy = xy - self._side * g.step_width_m * left  # right foot: to the right
        z, plane, slope = tr.support(heel_xy)
        self.heel_w = np.column_stack([heel_xy, z])
        self.yaw = heading  # unwrapped (the path's heading is)
        # The shank turns smoothly through the strides (C2 spline through the foot headings at
        # mid-stance); the ankle's axial freedom takes up the difference to the planted foot.
        t_mid = self._time_of_phase(ks + 0.5 * g.toe_off_phase)
        self._shank_yaw = CubicSpline(t_mid, heading)
        self.slope = slope if tr.profile is not None else np.zeros(len(s_list))
        self.plane_at_heel = plane
        self.s_heel = s_list
        # Stepping down (stairs): land on the forefoot, toe down.
        self.step_down = np.concatenate([[False], np.diff(self.heel_w[:, 2]) < -0.05])
        self.contact_foot_rad = np.radians(
            np.where(self.step_down, g.step_down_foot_deg, g.heel_strike_foot_deg)
        )
        # When the forefoot lands first the heel (and its FSR) touches down at foot flat.
        period = np.diff(self.t_hs, append=self.t_hs[-1] + 1.0 / g.cadence_hz)
        self.heel_contact_delay_s = np.where(self.step_down, g.foot_flat_phase * period, 0.0)
        self._prepare_swing()

    @staticmethod
    def _snap(
        intervals: np.ndarray, s_prev: float, length: float, prev_step: bool, tread_m: float
    ) -> tuple[float, bool]:
        """Next heel position: closest to ``s_prev + length`` with the sole on one piece; on
        stairs at most two treads per stride."""
        target = s_prev + length
        best, best_cost, best_step = target, np.inf, False
        for a, b, is_step in intervals:
            on_stairs = is_step or prev_step
            hi = s_prev + (2.0 * tread_m + 0.05 if on_stairs else 1.25 * length)
            lo_, hi_ = max(a, s_prev + 0.3), min(b, hi)
            if lo_ > hi_:
                continue
            x = float(np.clip(target, lo_, hi_))
            cost = abs(x - target)
            if cost < best_cost:
                best, best_cost, best_step = x, cost, bool(is_step)
        return best, best_step

    # -- stance -------------------------------------------------------------------------------
    def _foot_pitch_and_pivot(
        self, k_idx: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sole angle beta (rad, toe up +) and the pivot x along the sole at stance phase u
        (0 = initial contact) of strides k_idx. Strides that step down land on the forefoot
        and roll down onto the heel (pivot at the metatarsals)."""
        g = self.gait
        b_to = np.radians(g.toe_off_foot_deg)
        b_hs = self.contact_foot_rad[k_idx]
        beta = np.zeros_like(u)
        heel = u < g.foot_flat_phase
        # Foot slap: rotating fast at contact (the ankle moves forward and down about the
        # heel), landing softly at foot flat: 1 - (1 - v)^3 has zero rate and curvature at v = 1.
        v_h = u[heel] / g.foot_flat_phase
        beta[heel] = b_hs[heel] * (1.0 - v_h) ** 3
        toe = u >= g.heel_off_phase
        v = np.clip((u[toe] - g.heel_off_phase) / (g.toe_off_phase - g.heel_off_phase), 0.0, None)
        # Ease-in from flat (C2 at heel off: no jump in acceleration) and still rolling at
        # toe-off (rate 2 b_to / duration).
        beta[toe] = b_to * (2.0 * v**3 - v**4)
        forefoot = heel & self.step_down[k_idx]
        pivot_x = np.where(toe | forefoot, g.foot.toe_pivot_x_m, 0.0)
        return beta, pivot_x, toe

    def _stance_ankle(
        self, k_idx: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ankle (N, 3), foot origin (N, 3) and sole angle (N,) in W during stance."""
        f = self.gait.foot
        beta, px, _ = self._foot_pitch_and_pivot(k_idx, u)
        ax, az = _rot_xz(beta, f.ankle_x_m - px, f.ankle_z_m)
        ax = ax + px
        hx, hz = _rot_xz(beta, -px, 0.0)
        hx = hx + px
        R = self._R_foot_base(k_idx)
        ankle = self.heel_w[k_idx] + R.apply(np.column_stack([ax, np.zeros_like(ax), az]))
        origin = self.heel_w[k_idx] + R.apply(np.column_stack([hx, np.zeros_like(hx), hz]))
        return ankle, origin, beta

    def _R_foot_base(self, k_idx: np.ndarray) -> Rotation:
        """Yaw along the path, pitched with the ground piece (the stance foot frame)."""
        return Rotation.from_euler("ZY", np.column_stack([self.yaw[k_idx], -self.slope[k_idx]]))

    # -- swing ---------------------------------------------------------------------------------
    def _rotation(self, t: np.ndarray) -> Rotation:
        """Shank orientation R_WK at times t (N,) (no transient)."""
        Phi = self.phase(t)
        k_abs = np.floor(Phi).astype(int)
        u = Phi - k_abs
        swing = u >= self.gait.toe_off_phase
        theta, yaw, slope, axial, frontal, _ = self._angles(t, Phi, k_abs - self.k0, u, swing)
        return self._compose(yaw, slope, theta, frontal, axial)

    @staticmethod
    def _compose(yaw, slope, theta, frontal, axial) -> Rotation:
        return Rotation.from_euler("ZYX", np.column_stack([yaw, -(slope + theta), frontal])) * (
            Rotation.from_rotvec(
                np.column_stack([np.zeros_like(axial), np.zeros_like(axial), axial])
            )
        )

    def _stance_knee(self, k_idx: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Knee (N, 3) of stride k's stance model at times t: ankle + R_WK (0, 0, L)."""
        u = self.phase(t) - (k_idx + self.k0)
        ankle = self._stance_ankle(k_idx, u)[0]
        return ankle + self._rotation(t).apply([0.0, 0.0, self.gait.shank_length_m])

    def _prepare_swing(self) -> None:
        """Quintic Hermite coefficients of the knee from toe-off k to heel strike k+1.

        The knee is the smooth, proximal point of the swinging shank: it moves on a C2 path
        matching the stance model's position, velocity and acceleration at both ends, and the
        ankle hangs from it along the template-driven shank (ankle = knee - R_WK (0, 0, L)).
        """
        n = len(self.t_hs) - 1
        k = np.arange(n)
        g = self.gait
        h = 1e-3
        t0 = self.t_to[:n]
        t1 = self.t_hs[1 : n + 1]
        q = [self._stance_knee(k, t0 + d * h) for d in (-1, 0, 1)]
        p0 = q[1]
        v0 = (q[2] - q[0]) / (2 * h)
        a0 = (q[2] - 2 * q[1] + q[0]) / h**2
        # One-sided differences into the next stance (its heel rocker).
        q = [self._stance_knee(k + 1, t1 + d * h) for d in range(4)]
        p1 = q[0]
        v1 = (-3 * q[0] + 4 * q[1] - q[2]) / (2 * h)
        a1 = (2 * q[0] - 5 * q[1] + 4 * q[2] - q[3]) / h**2
        D = (t1 - t0)[:, None]
        # Hermite in normalised time s in [0, 1]: derivatives scale with D.
        P0, V0, A0 = p0, v0 * D, a0 * D**2
        P1, V1, A1 = p1, v1 * D, a1 * D**2
        c0, c1, c2 = P0, V0, 0.5 * A0
        c3 = 10 * (P1 - P0) - 6 * V0 - 4 * V1 - 1.5 * A0 + 0.5 * A1
        c4 = -15 * (P1 - P0) + 8 * V0 + 7 * V1 + 1.5 * A0 - A1
        c5 = 6 * (P1 - P0) - 3 * V0 - 3 * V1 - 0.5 * A0 + 0.5 * A1
        self._swing_coef = np.stack([c0, c1, c2, c3, c4, c5], axis=1)  # (n, 6, 3)
        rise = np.abs(p1[:, 2] - p0[:, 2])
        self._clearance = np.full(n, g.swing_clearance_m)
        # On stairs lift the foot early, clear of the riser and nosing of the step in between.
        stairs = self.terrain.tread_m > 0
        self._early_lift = np.where(stairs & (rise > 0.05), g.stair_lift_m + 0.5 * rise, 0.0)

    def _impact_shape(self, tau: np.ndarray) -> np.ndarray:
        """Displacement of the heel-strike transient per unit peak acceleration, metres:
        ``(tau/td)^2 exp(-tau/td) sin(w tau)``, C2 at contact (no jerk spike), normalised so
        that its second derivative peaks at 1 m/s^2."""
        g = self.gait
        w, td = 2 * np.pi * g.impact_freq_hz, g.impact_decay_s
        if not hasattr(self, "_impact_norm"):
            x = np.linspace(0.0, 10 * td, 20001)
            d = (x / td) ** 2 * np.exp(-x / td) * np.sin(w * x)
            self._impact_norm = 1.0 / np.abs(np.gradient(np.gradient(d, x), x)).max()
        tau = np.maximum(tau, 0.0)
        return self._impact_norm * (tau / td) ** 2 * np.exp(-tau / td) * np.sin(w * tau)

    # -- orientation templates ------------------------------------------------------------------
    def _shank_curve(self, u: np.ndarray) -> np.ndarray:
        """This person's sagittal curve from heel strike (rad): the template scaled and
        timing-warped (the template itself for the default gait)."""
        return self.template.warped_angle(u, self.gait.shank_amplitude_scale, self._warp)

    def _jitter(self, Phi: np.ndarray) -> np.ndarray:
        return self._jamp * np.sum(
            np.cos(2 * np.pi * np.multiply.outer(Phi, self._jnu) + self._jph), axis=-1
        )

    def _angles(
        self, t: np.ndarray, Phi: np.ndarray, k_idx: np.ndarray, u: np.ndarray, swing: np.ndarray
    ):
        g = self.gait
        theta = np.radians(g.heel_strike_shank_deg) + (1.0 + self._jitter(Phi)) * self._shank_curve(
            u
        )
        # Yaw and ground slope: those of the stance foot, blended over the swing.
        w = np.zeros_like(u)
        w[swing] = _smoothstep((u[swing] - g.toe_off_phase) / (1.0 - g.toe_off_phase))
        k1 = np.minimum(k_idx + 1, len(self.yaw) - 1)
        foot_yaw = self.yaw[k_idx] + w * (self.yaw[k1] - self.yaw[k_idx])
        yaw = self._shank_yaw(t)
        slope = self.slope[k_idx] + w * (self.slope[k1] - self.slope[k_idx])
        two_pi_u = 2 * np.pi * u
        # Internal/external rotation: internal through loading, external by push-off, back in swing.
        axial = (
            self._side
            * np.radians(g.axial_rotation_deg)
            * (np.sin(two_pi_u + 0.3) + 0.35 * np.sin(2 * two_pi_u + 1.0))
        )
        frontal = (
            self._side
            * np.radians(g.frontal_rotation_deg)
            * (np.sin(two_pi_u - 0.8) + 0.3 * np.sin(2 * two_pi_u))
        )
        return theta, yaw, slope, axial, frontal, foot_yaw

    # -- evaluation -----------------------------------------------------------------------------
    def state(self, t_s: np.ndarray) -> ShankState:
        """Kinematic state at physical times ``t_s`` (N,), seconds (IMU clock)."""
        g, f = self.gait, self.gait.foot
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        Phi = self.phase(t)
        k_abs = np.floor(Phi).astype(int)
        k_idx = k_abs - self.k0
        if np.any(k_idx < 0) or np.any(k_idx >= len(self.t_hs) - 1):
            raise ValueError("time outside the planned walk")
        u = Phi - k_abs
        swing = u >= g.toe_off_phase
        stance = ~swing
        theta, yaw, slope, axial, frontal, foot_yaw = self._angles(t, Phi, k_idx, u, swing)

        ankle = np.empty((len(t), 3))
        origin = np.empty((len(t), 3))
        beta = np.empty(len(t))
        if stance.any():
            a, o, b = self._stance_ankle(k_idx[stance], u[stance])
            ankle[stance], origin[stance], beta[stance] = a, o, b
        if swing.any():
            ks = k_idx[swing]
            s = (t[swing] - self.t_to[ks]) / (self.t_hs[ks + 1] - self.t_to[ks])
            s = np.clip(s, 0.0, 1.0)
            powers = s[:, None] ** np.arange(6)  # (m, 6)
            knee = np.einsum("mj,mjd->md", powers, self._swing_coef[ks])
            # Lift over the swing (toe clearance); 64 s^3 (1 - s)^3 keeps position, velocity
            # and acceleration at both ends.
            knee[:, 2] += self._clearance[ks] * 64.0 * s**3 * (1.0 - s) ** 3
            # Early lift (stairs): s^3 (1 - s)^6 peaks at s = 1/3, C2 at both ends.
            knee[:, 2] += (
                self._early_lift[ks] * (s**3 * (1.0 - s) ** 6) / ((1 / 3) ** 3 * (2 / 3) ** 6)
            )
            R_sw = self._compose(
                yaw[swing], slope[swing], theta[swing], frontal[swing], axial[swing]
            )
            pos = knee - R_sw.apply([0.0, 0.0, g.shank_length_m])
            ankle[swing] = pos
            # Foot: ankle angle moves from its toe-off to its heel-strike value.
            b_to, b_hs = np.radians(g.toe_off_foot_deg), self.contact_foot_rad[ks + 1]
            jit_to = self._jitter(k_abs[swing] + g.toe_off_phase)
            th_to = (
                np.radians(g.heel_strike_shank_deg)
                + (1.0 + jit_to) * self._shank_curve(np.array([g.toe_off_phase]))[0]
            )
            ank_to, ank_hs = b_to - th_to, b_hs - np.radians(g.heel_strike_shank_deg)
            # Quick dorsiflexion after toe-off (toe clearance), then to the heel-strike angle.
            dorsi = np.radians(g.swing_dorsiflexion_deg)
            early = s < 0.3
            ank = np.where(
                early,
                ank_to + _smoothstep(s / 0.3) * (dorsi - ank_to),
                dorsi + _smoothstep((s - 0.3) / 0.7) * (ank_hs - dorsi),
            )
            beta[swing] = theta[swing] + ank
        # Heel-strike transient along the shank axis (only the latest contact matters).
        tau = t - self.t_hs[k_idx]
        bump = g.impact_accel_m_s2 * self._impact_shape(tau)
        R_shank = self._compose(yaw, slope, theta, frontal, axial)
        axis = R_shank.apply(np.array([0.0, 0.0, 1.0]))
        ankle = ankle + bump[:, None] * axis
        R_foot = Rotation.from_euler("ZY", np.column_stack([foot_yaw, -(slope + beta)]))
        if swing.any():
            origin[swing] = ankle[swing] - R_foot[swing].apply(
                np.array([f.ankle_x_m, 0.0, f.ankle_z_m])
            )
        return ShankState(ankle, R_shank, R_foot, origin, Phi)

    # -- events -------------------------------------------------------------------------------
    def heel_strikes(self, t0: float, t1: float) -> np.ndarray:
        """True heel-strike instants in [t0, t1), seconds."""
        return self.t_hs[(self.t_hs >= t0) & (self.t_hs < t1)]

    def gait_phase(self, t_s: np.ndarray) -> np.ndarray:
        """True gait phase in [0, 1): linear in time between true heel strikes (the
        dissertation's labelling)."""
        t = np.asarray(t_s, dtype=float)
        k = np.searchsorted(self.t_hs, t, side="right") - 1
        k = np.clip(k, 0, len(self.t_hs) - 2)
        ph = (t - self.t_hs[k]) / (self.t_hs[k + 1] - self.t_hs[k])
        return np.clip(ph, 0.0, np.nextafter(1.0, 0.0))

    def stride_index(self, t_s: np.ndarray) -> np.ndarray:
        """Index into ``t_hs`` of the stride containing each time."""
        return np.clip(
            np.searchsorted(self.t_hs, np.asarray(t_s, dtype=float), side="right") - 1,
            0,
            len(self.t_hs) - 2,
        )

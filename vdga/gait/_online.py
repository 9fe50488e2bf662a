"""Online phase estimation: one IMU sample (and the latest plane) at a time."""

from __future__ import annotations

import math

import numpy as np

from vdga._errors import InputError
from vdga.base import Estimator
from vdga.gait._frame import FrameState, rotate_list, world_in_sensor_list
from vdga.gait._models import PhaseModel
from vdga.gait._tracker import PhaseTracker

__all__ = ["OnlinePhaseEstimator"]


def _up_in_sensor(q: np.ndarray) -> np.ndarray:
    # Third row of R_WS for a unit quaternion (x, y, z, w): the world up axis seen in S.
    # Written out because scipy's Rotation costs ~20 us per single sample, most of the online
    # budget; tests check it against Rotation.from_quat(q).inv().apply([0, 0, 1]).
    x, y, z, w = q
    return np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])


_UP = [0.0, 0.0, 1.0]


class OnlinePhaseEstimator(Estimator):
    """Causal, sample-by-sample phase estimate from a fitted :class:`PhaseModel`.

    Produces exactly what the batch path (:func:`build_features` + ``model.predict_phasor``
    + :func:`track_phase`) gives on the same samples. Call :meth:`update_plane` whenever a
    ground plane arrives (stamped on the IMU clock) and :meth:`estimate` for each IMU sample.

    Parameters
    ----------
    model : PhaseModel
        The fitted model (required; None only as scikit-learn's default) (:func:`vdga.gait.load_model`).
    track : bool
        Apply the model's phase-locked loop (when it has one).

    Attributes
    ----------
    phase_ : float
        Phase estimate in [0, 1) after the last sample (NaN until the features are complete,
        e.g. before the first plane for a ground model).
    raw_phase_ : float
        The regression's phase before tracking.
    cadence_hz_ : float
        Running stride frequency (tracker), strides/s; NaN without a tracker.
    time_to_heel_strike_s_ : float
        Predicted time to the next heel strike, (1 - phase) / cadence, seconds.
    """

    def __init__(self, *, model: PhaseModel | None = None, track: bool = True) -> None:
        self.model = model
        self.track = track

    def reset(self) -> OnlinePhaseEstimator:
        """Forget the history (start of a new recording)."""
        if not isinstance(self.model, PhaseModel):
            raise InputError("OnlinePhaseEstimator needs model=PhaseModel (see load_model)")
        spec = self.model.features
        self._groups = spec.groups
        self._frame = FrameState(spec.frame_settings) if spec.uses_frame else None
        self._trees = self.model.trees
        self._lags = spec.lag_samples
        self._ema_a = np.asarray(spec.ema_coefs)
        # Per-sample constants precomputed (each small numpy call costs ~1-3 us here).
        self._ema_ac = self._ema_a[:, None]
        self._ema_bc = 1.0 - self._ema_ac
        self._needs_quat = spec.uses_orientation
        self._nbuf = (max(self._lags) + 1) if self._lags else 1
        # Ring-buffer rows of all lags for each write position: one fancy index per sample.
        self._lag_rows = (np.arange(self._nbuf)[:, None] - np.asarray(self._lags, int)) % self._nbuf
        self._buf = None
        self._pos = 0
        self._ema = None
        self._plane_n = None
        self._plane_nw = None
        self._plane_h = math.nan
        self._t0 = None
        self._mean = self.model.x_mean
        self._iscale = 1.0 / self.model.x_scale
        self._layers = [(L["W"], L["b"]) for L in self.model.layers]
        self._tanh = self.model.regressor["activation"] == "tanh"
        cfg = self.model.tracker if self.track else None
        self._tracker = PhaseTracker(cfg) if cfg is not None else None
        self.phase_ = math.nan
        self.raw_phase_ = math.nan
        self.cadence_hz_ = math.nan
        self.time_to_heel_strike_s_ = math.nan
        return self

    def update_plane(
        self,
        stamp_ns: int,
        normal_c: np.ndarray,
        height_m: float,
        normal_w: np.ndarray | None = None,
    ) -> OnlinePhaseEstimator:
        """Take the latest ground plane (camera-frame unit normal, height in m); a plane
        with NaN (no plane) keeps the previous one, and a NaN ``normal_w`` (no IMU
        orientation at that frame) keeps the previous world normal."""
        if not hasattr(self, "_buf"):
            self.reset()
        n = np.asarray(normal_c, dtype=np.float64)
        if n.shape != (3,):
            raise InputError(f"normal_c must have shape (3,), got {n.shape}")
        if np.all(np.isfinite(n)) and math.isfinite(height_m):
            self._plane_n = n
            self._plane_h = float(height_m)
            # A NaN world normal (no IMU orientation there) is missing: keep the previous one.
            if normal_w is not None and np.all(np.isfinite(normal_w)):
                self._plane_nw = np.asarray(normal_w, dtype=np.float64)
        return self

    def _base(self, gyro, accel, quat) -> np.ndarray | None:
        fr = self._frame
        if fr is not None:
            # Every sample feeds the walk frame, also before the features are complete.
            # The frame in force for this sample: fixed at the last block end, before the
            # sample itself can close a block.
            R, rms, hmean = fr.R_list, fr.rms, fr.height_mean
            fr.push(gyro, accel, self._plane_h)
            if R is None:
                return None
            return self._frame_base(R, rms, hmean, gyro, accel, quat)
        parts = []
        for g in self._groups:
            if g == "gyro":
                parts.append(gyro)
            elif g == "accel":
                parts.append(accel)
            elif g == "gravity":
                parts.append(_up_in_sensor(quat))
            elif g == "quat":
                parts.append(quat)
            elif g == "ground_normal":
                if self._plane_n is None:
                    return None
                parts.append(self._plane_n)
            elif g == "ground_normal_w":
                if self._plane_nw is None:
                    return None
                parts.append(self._plane_nw)
            else:  # ground_height
                if not math.isfinite(self._plane_h):
                    return None
                parts.append((self._plane_h,))
        return np.concatenate(parts)

    def _frame_base(self, R, rms, hmean, gyro, accel, quat) -> np.ndarray | None:
        # Python floats throughout (one array at the end): a handful of 3-vectors through
        # numpy would cost more than the rest of the sample.
        out: list[float] = []
        q = None if quat is None else quat.tolist() if hasattr(quat, "tolist") else list(quat)
        for g in self._groups:
            if g in ("gyro_g", "gyro_gn"):
                v = rotate_list(R, list(gyro.tolist() if hasattr(gyro, "tolist") else gyro))
                out += v if g == "gyro_g" else [c / rms for c in v]
            elif g == "accel_g":
                out += rotate_list(R, list(accel.tolist() if hasattr(accel, "tolist") else accel))
            elif g == "gravity_g":
                out += rotate_list(R, world_in_sensor_list(q, _UP))
            elif g == "ground_normal_g":
                if self._plane_nw is None:
                    return None
                out += rotate_list(R, world_in_sensor_list(q, self._plane_nw.tolist()))
            elif g == "height_rel":
                if not (math.isfinite(self._plane_h) and math.isfinite(hmean)):
                    return None
                out.append(self._plane_h - hmean)
            elif g == "gyro":
                out += list(gyro)
            elif g == "accel":
                out += list(accel)
            elif g == "gravity":
                out += _up_in_sensor(quat).tolist()
            elif g == "quat":
                out += list(quat)
            elif g == "ground_normal":
                if self._plane_n is None:
                    return None
                out += self._plane_n.tolist()
            elif g == "ground_normal_w":
                if self._plane_nw is None:
                    return None
                out += self._plane_nw.tolist()
            else:  # ground_height
                if not math.isfinite(self._plane_h):
                    return None
                out.append(self._plane_h)
        return np.array(out)

    def estimate(
        self,
        stamp_ns: int,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        quat_xyzw: np.ndarray | None = None,
    ) -> OnlinePhaseEstimator:
        """Take one IMU sample (gyro rad/s and accel m/s^2 in S, quat R_WS xyzw) and update
        the estimate (``phase_``, ``cadence_hz_``, ``time_to_heel_strike_s_``)."""
        if not hasattr(self, "_buf"):
            self.reset()
        if quat_xyzw is None and self._needs_quat:
            raise InputError("this model needs the IMU orientation (quat_xyzw)")
        x = self._base(gyro_rad_s, accel_m_s2, quat_xyzw)
        if x is None:
            return self
        if self._buf is None:
            # History starts at the first complete sample, filled with it (as the batch path).
            self._buf = np.tile(x, (self._nbuf, 1))
            # The batch filter's first step (scipy's lfilter settled at the first row):
            # (1 - a) x + a x, which is x only to the last bit; the same numbers keep a tree
            # model's comparisons identical online and offline.
            self._ema = self._ema_bc * x + self._ema_ac * x
            self._pos = 0
        else:
            pos = self._pos + 1
            self._pos = pos = 0 if pos == self._nbuf else pos
            self._buf[pos] = x
            if self._ema_a.size:
                self._ema = self._ema_ac * self._ema + self._ema_bc * x
        if self._lags:
            f = np.concatenate((x, self._buf[self._lag_rows[self._pos]].ravel(), self._ema.ravel()))
        elif self._ema_a.size:
            f = np.concatenate((x, self._ema.ravel()))
        else:
            f = x
        if self._trees is not None:
            h = self._trees.predict_one(f)
        else:
            h = (f - self._mean) * self._iscale
            last = len(self._layers) - 1
            for i, (W, b) in enumerate(self._layers):
                h = h @ W + b
                if self._tanh and i < last:
                    h = np.tanh(h)
        c, s = float(h[0]), float(h[1])
        self.raw_phase_ = math.atan2(s, c) / (2.0 * math.pi) % 1.0
        if self._tracker is None:
            self.phase_ = self.raw_phase_
            return self
        if self._t0 is None:
            self._t0 = int(stamp_ns)
        self.phase_ = self._tracker.update((int(stamp_ns) - self._t0) / 1e9, c, s)
        self.cadence_hz_ = self._tracker.cadence_hz
        self.time_to_heel_strike_s_ = (1.0 - self.phase_) / self.cadence_hz_
        return self

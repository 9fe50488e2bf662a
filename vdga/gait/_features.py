"""Predictor variables of the phase models (dissertation eqs. 7.5, 7.6) and causal expansions."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation

from vdga._errors import InputError

__all__ = ["FeatureSpec", "GroundSeries", "build_features"]

#: Feature groups and their column names.
_GROUPS: dict[str, tuple[str, ...]] = {
    "gyro": ("gyro_x", "gyro_y", "gyro_z"),
    "accel": ("accel_x", "accel_y", "accel_z"),
    "gravity": ("up_s_x", "up_s_y", "up_s_z"),
    "quat": ("quat_x", "quat_y", "quat_z", "quat_w"),
    "ground_normal": ("n_c_x", "n_c_y", "n_c_z"),
    "ground_normal_w": ("n_w_x", "n_w_y", "n_w_z"),
    "ground_height": ("height",),
    # In the walk frame G (vdga.gait._frame): invariant to how the unit was put on.
    "gyro_g": ("gyro_g_fwd", "gyro_g_up", "gyro_g_ml"),
    "accel_g": ("accel_g_fwd", "accel_g_up", "accel_g_ml"),
    "gyro_gn": ("gyro_gn_fwd", "gyro_gn_up", "gyro_gn_ml"),
    "gravity_g": ("up_g_fwd", "up_g_up", "up_g_ml"),
    "ground_normal_g": ("n_g_fwd", "n_g_up", "n_g_ml"),
    "height_rel": ("height_rel",),
}
#: Groups computed in the walk frame (they depend on the walk's history: not row-local).
_FRAME_GROUPS = ("gyro_g", "accel_g", "gyro_gn", "gravity_g", "ground_normal_g", "height_rel")
#: Tokens of a feature string ("imu+ground+lags") and what each adds.
_TOKENS: dict[str, tuple[str, ...]] = {
    "imu": ("gyro", "accel"),
    "orient": ("gravity",),
    "quat": ("quat",),
    "ground": ("ground_normal", "ground_height"),
    "ground_w": ("ground_normal_w", "ground_height"),
    "ground_n": ("ground_normal",),
    "inv": ("gyro_g", "accel_g"),
    "inv_norm": ("gyro_gn",),
    "inv_up": ("gravity_g",),
    "inv_ground": ("ground_normal_g", "height_rel"),
    "inv_ground_n": ("ground_normal_g",),
}
#: Walk frame defaults: 1 s blocks, statistics forgotten over ~60 s, first frame after 2 s.
DEFAULT_FRAME_BLOCK_S = 1.0
DEFAULT_FRAME_TAU_S = 60.0
DEFAULT_FRAME_WARMUP_BLOCKS = 2
#: Defaults of the "lags" token: lagged copies and causal low-passes of every base column.
DEFAULT_LAGS_S = (0.04, 0.08, 0.16, 0.24, 0.32)
DEFAULT_EMA_TAU_S = (0.1, 0.3)


@dataclass(frozen=True)
class GroundSeries:
    """Ground-plane estimates on the IMU clock.

    Attributes
    ----------
    stamp_ns : ndarray, shape (K,), int64
        Frame instants on the IMU clock (camera stamp + timeshift_cam_imu), increasing.
    normal_c : ndarray, shape (K, 3)
        Unit ground normal in the camera frame C (toward the camera); NaN rows = no plane.
    height_m : ndarray, shape (K,)
        Camera's distance to the plane, metres; NaN = no plane.
    normal_w : ndarray, shape (K, 3), optional
        The same normal in the world frame W, when known.
    """

    stamp_ns: np.ndarray
    normal_c: np.ndarray
    height_m: np.ndarray
    normal_w: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.stamp_ns)
        if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
            raise InputError("GroundSeries.stamp_ns must be 1-D integer nanoseconds")
        if np.any(np.diff(t) <= 0):
            raise InputError("GroundSeries.stamp_ns must be strictly increasing")
        n = np.asarray(self.normal_c, dtype=np.float64).reshape(-1, 3)
        h = np.asarray(self.height_m, dtype=np.float64).reshape(-1)
        if n.shape[0] != t.size or h.size != t.size:
            raise InputError("GroundSeries arrays must have one row per stamp")
        object.__setattr__(self, "stamp_ns", t.astype(np.int64, copy=False))
        object.__setattr__(self, "normal_c", n)
        object.__setattr__(self, "height_m", h)
        if self.normal_w is not None:
            w = np.asarray(self.normal_w, dtype=np.float64).reshape(-1, 3)
            if w.shape[0] != t.size:
                raise InputError("GroundSeries.normal_w must have one row per stamp")
            object.__setattr__(self, "normal_w", w)

    @classmethod
    def from_camera_stamps(
        cls,
        stamp_cam_ns: np.ndarray,
        normal_c: np.ndarray,
        height_m: np.ndarray,
        *,
        timeshift_cam_imu_s: float = 0.0,
        normal_w: np.ndarray | None = None,
    ) -> GroundSeries:
        """From per-frame estimates stamped by the camera (Kalibr: t_imu = t_cam + shift)."""
        t = np.asarray(stamp_cam_ns, dtype=np.int64) + np.int64(round(timeshift_cam_imu_s * 1e9))
        return cls(t, normal_c, height_m, normal_w)

    @property
    def ok(self) -> np.ndarray:
        """Rows (K,) holding a plane."""
        return np.all(np.isfinite(self.normal_c), axis=1) & np.isfinite(self.height_m)

    def columns(self, group: str) -> np.ndarray:
        """The array of a ground feature group, shape (K, C)."""
        if group == "ground_normal":
            return self.normal_c
        if group == "ground_height":
            return self.height_m[:, None]
        if group == "ground_normal_w":
            if self.normal_w is None:
                raise InputError("feature 'ground_w' needs world normals in the GroundSeries")
            return self.normal_w
        raise InputError(f"not a ground feature group: {group!r}")


@dataclass(frozen=True)
class FeatureSpec:
    """Which predictors a model uses and how they are expanded in time (all causal).

    Attributes
    ----------
    groups : tuple of str
        Base column groups: ``gyro`` (rad/s, frame S), ``accel`` (m/s^2, S), ``gravity`` (the
        world up direction in S, from the IMU orientation), ``quat`` (R_WS, xyzw),
        ``ground_normal`` (n in C), ``ground_normal_w`` (n in W), ``ground_height`` (m).
    lags_s : tuple of float
        Lagged copies of every base column, seconds in the past (rounded to samples).
    ema_tau_s : tuple of float
        Causal first-order low-passes of every base column, time constants in seconds.
    rate_hz : float
        Nominal IMU rate the lags and filters are counted in.
    ground_interp : {"previous", "linear"}
        Ground at IMU time: the latest plane at or before it (causal, what runs online), or
        linear between frames (the dissertation's "time-interpolated"; offline only).
    """

    groups: tuple[str, ...] = ("gyro", "accel")
    lags_s: tuple[float, ...] = ()
    ema_tau_s: tuple[float, ...] = ()
    rate_hz: float = 100.0
    ground_interp: str = "previous"
    name: str = field(default="imu", compare=False)
    frame_block_s: float = DEFAULT_FRAME_BLOCK_S
    frame_tau_s: float = DEFAULT_FRAME_TAU_S
    frame_warmup_blocks: int = DEFAULT_FRAME_WARMUP_BLOCKS

    def __post_init__(self) -> None:
        unknown = [g for g in self.groups if g not in _GROUPS]
        if unknown or not self.groups:
            raise InputError(f"unknown feature groups {unknown}; known: {sorted(_GROUPS)}")
        if self.ground_interp not in ("previous", "linear"):
            raise InputError(
                f"ground_interp must be 'previous' or 'linear', got {self.ground_interp!r}"
            )
        if not self.rate_hz > 0:
            raise InputError("rate_hz must be positive")
        if not (self.frame_block_s > 0 and self.frame_tau_s > 0 and self.frame_warmup_blocks >= 1):
            raise InputError("walk frame: need frame_block_s > 0, frame_tau_s > 0, warm-up >= 1")
        if any(not lag > 0 for lag in self.lags_s) or any(not tau > 0 for tau in self.ema_tau_s):
            raise InputError("lags_s and ema_tau_s must be positive seconds")

    @classmethod
    def parse(cls, features: str | FeatureSpec, *, rate_hz: float = 100.0) -> FeatureSpec:
        """From a string of ``+``-joined tokens: ``imu`` (X_a), ``ground`` (X_b's additions:
        camera-frame normal and height), ``ground_n`` (the normal only), ``ground_w`` (world
        normal and height), ``orient``, ``quat``, ``lags`` (default lags and low-passes)."""
        if isinstance(features, FeatureSpec):
            return features
        if not isinstance(features, str) or not features.strip():
            raise InputError(f"features must be a string like 'imu+ground', got {features!r}")
        tokens = [tok.strip() for tok in features.lower().split("+")]
        groups: list[str] = []
        lags: tuple[float, ...] = ()
        emas: tuple[float, ...] = ()
        for tok in tokens:
            if tok == "lags":
                lags, emas = DEFAULT_LAGS_S, DEFAULT_EMA_TAU_S
            elif tok in _TOKENS:
                groups += [g for g in _TOKENS[tok] if g not in groups]
            else:
                raise InputError(
                    f"unknown feature token {tok!r} in {features!r}; "
                    f"known: {[*sorted(_TOKENS), 'lags']}"
                )
        return cls(tuple(groups), lags, emas, rate_hz, "previous", "+".join(tokens))

    @property
    def uses_ground(self) -> bool:
        return any(g.startswith("ground") for g in self.groups)

    @property
    def uses_orientation(self) -> bool:
        return any(g in ("gravity", "quat", "gravity_g", "ground_normal_g") for g in self.groups)

    @property
    def uses_frame(self) -> bool:
        """Whether some predictors are in the walk frame (running statistics of the walk)."""
        return any(g in _FRAME_GROUPS for g in self.groups)

    @property
    def frame_settings(self):
        from vdga.gait._frame import FrameSettings

        n = max(1, round(self.frame_block_s * self.rate_hz))
        return FrameSettings(
            n, float(np.exp(-self.frame_block_s / self.frame_tau_s)), self.frame_warmup_blocks
        )

    @property
    def row_local(self) -> bool:
        """Whether a row's predictors depend only on that row's samples (and the ground
        series): no lags, no low-passes, no walk frame. Then any subset of rows can be
        built alone."""
        return not (self.lags_s or self.ema_tau_s or self.uses_frame)

    @property
    def base_names(self) -> list[str]:
        return [c for g in self.groups for c in _GROUPS[g]]

    @property
    def lag_samples(self) -> list[int]:
        return [max(1, round(lag * self.rate_hz)) for lag in self.lags_s]

    @property
    def ema_coefs(self) -> list[float]:
        return [float(np.exp(-1.0 / (tau * self.rate_hz))) for tau in self.ema_tau_s]

    @property
    def names(self) -> list[str]:
        base = self.base_names
        out = list(base)
        for n in self.lag_samples:
            out += [f"{c}@-{n}" for c in base]
        for tau in self.ema_tau_s:
            out += [f"{c}~{tau:g}s" for c in base]
        return out

    def to_dict(self) -> dict:
        return {
            "groups": list(self.groups),
            "lags_s": list(self.lags_s),
            "ema_tau_s": list(self.ema_tau_s),
            "rate_hz": self.rate_hz,
            "ground_interp": self.ground_interp,
            "name": self.name,
            "frame_block_s": self.frame_block_s,
            "frame_tau_s": self.frame_tau_s,
            "frame_warmup_blocks": self.frame_warmup_blocks,
        }

    @classmethod
    def from_dict(cls, d: dict) -> FeatureSpec:
        return cls(
            tuple(str(g) for g in d["groups"]),
            tuple(float(x) for x in d.get("lags_s", ())),
            tuple(float(x) for x in d.get("ema_tau_s", ())),
            float(d.get("rate_hz", 100.0)),
            str(d.get("ground_interp", "previous")),
            str(d.get("name", "")),
            float(d.get("frame_block_s", DEFAULT_FRAME_BLOCK_S)),
            float(d.get("frame_tau_s", DEFAULT_FRAME_TAU_S)),
            int(d.get("frame_warmup_blocks", DEFAULT_FRAME_WARMUP_BLOCKS)),
        )


def _ground_at(ground: GroundSeries, group: str, t: np.ndarray, interp: str) -> np.ndarray:
    vals = ground.columns(group)
    # A NaN value is missing (no plane, or, for the world normal, no IMU orientation at the
    # recording's ends): the latest known value stands in, as online.
    ok = ground.ok & np.all(np.isfinite(vals), axis=1)
    stamps = ground.stamp_ns
    if interp == "previous" and t.size and stamps.size:
        # Only the frames that can be the latest known one at these instants: from the last
        # known one at or before the first instant to the last frame at or before the last
        # (a block of rows then copies a window of the series, not all of it).
        j1 = int(np.searchsorted(stamps, t.max(), side="right"))
        j0 = int(np.searchsorted(stamps, t.min(), side="right")) - 1
        if j0 >= 0:
            back = int(np.argmax(ok[j0::-1]))  # steps back to the last known frame
            j0 = j0 - back if ok[j0 - back] else 0
        stamps, vals, ok = stamps[max(j0, 0) : j1], vals[max(j0, 0) : j1], ok[max(j0, 0) : j1]
    gt, vals = stamps[ok], vals[ok]
    out = np.full((t.size, vals.shape[1]), np.nan)
    if gt.size == 0:
        return out
    if interp == "previous":
        # Latest plane at or before each IMU instant: what an online estimator has.
        k = np.searchsorted(gt, t, side="right") - 1
        has = k >= 0
        out[has] = vals[k[has]]
    else:
        tf = (t - gt[0]).astype(np.float64)
        gf = (gt - gt[0]).astype(np.float64)
        for c in range(vals.shape[1]):
            out[:, c] = np.interp(tf, gf, vals[:, c], left=np.nan, right=vals[-1, c])
        if group != "ground_height" and vals.shape[1] == 3:
            out /= np.linalg.norm(out, axis=1, keepdims=True)
    return out


def _base_columns(
    spec: FeatureSpec,
    stamp_ns: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    quat: np.ndarray | None,
    ground: GroundSeries | None,
) -> np.ndarray:
    cols = []
    frame = _walk_frame(spec, stamp_ns, gyro, accel, quat, ground) if spec.uses_frame else None
    for g in spec.groups:
        if frame is not None and g in frame:
            cols.append(frame[g])
        elif g == "gyro":
            cols.append(gyro)
        elif g == "accel":
            cols.append(accel)
        elif g in ("gravity", "quat"):
            if quat is None:
                raise InputError(f"feature group {g!r} needs the IMU orientation (quat_xyzw)")
            if g == "quat":
                cols.append(quat)
            else:
                cols.append(Rotation.from_quat(quat).inv().apply([0.0, 0.0, 1.0]))
        else:
            if ground is None:
                raise InputError(
                    f"feature set {spec.name!r} needs ground estimates (a GroundSeries)"
                )
            cols.append(_ground_at(ground, g, stamp_ns, spec.ground_interp))
    return np.concatenate(cols, axis=1)


def _walk_frame(
    spec: FeatureSpec,
    stamp_ns: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    quat: np.ndarray | None,
    ground: GroundSeries | None,
) -> dict[str, np.ndarray]:
    """The walk-frame groups of a spec, each (N, C) (NaN before the first frame)."""
    from vdga.gait._frame import frame_series, rotate_rows, world_in_sensor

    height = None
    if any(g in ("ground_normal_g", "height_rel") for g in spec.groups):
        if ground is None:
            raise InputError(f"feature set {spec.name!r} needs ground estimates (a GroundSeries)")
        height = _ground_at(ground, "ground_height", stamp_ns, "previous")[:, 0]
    R, rms, hm = frame_series(gyro, accel, height, spec.frame_settings)
    out = {}
    for g in spec.groups:
        if g == "gyro_g":
            out[g] = rotate_rows(R, gyro)
        elif g == "gyro_gn":
            out[g] = rotate_rows(R, gyro) / rms[:, None]
        elif g == "accel_g":
            out[g] = rotate_rows(R, accel)
        elif g in ("gravity_g", "ground_normal_g"):
            if quat is None:
                raise InputError(f"feature group {g!r} needs the IMU orientation (quat_xyzw)")
            if g == "gravity_g":
                v = world_in_sensor(quat, np.broadcast_to([0.0, 0.0, 1.0], (quat.shape[0], 3)))
            else:
                nw = _ground_at(ground, "ground_normal_w", stamp_ns, "previous")
                bad = ~np.all(np.isfinite(nw), axis=1)
                v = world_in_sensor(quat, np.where(bad[:, None], 0.0, nw))
                v[bad] = np.nan
            out[g] = rotate_rows(R, v)
        elif g == "height_rel":
            out[g] = (height - hm)[:, None]
    return out


def expand_causal(spec: FeatureSpec, base: np.ndarray) -> np.ndarray:
    """Append lagged copies and causal low-passes to base columns (N, B) -> (N, F).

    The expansion starts at the first row where every base column is finite (before it:
    NaN), with the history filled by that row, exactly as :class:`OnlinePhaseEstimator` does
    sample by sample.
    """
    n, b = base.shape
    out = np.full((n, b * (1 + len(spec.lags_s) + len(spec.ema_tau_s))), np.nan)
    finite = np.all(np.isfinite(base), axis=1)
    if not finite.any():
        return out
    s = int(np.argmax(finite))
    x = base[s:]
    if not np.all(np.isfinite(x)):
        raise InputError("base features have NaN after their first complete row")
    parts = [x]
    for lag in spec.lag_samples:
        idx = np.maximum(np.arange(x.shape[0]) - lag, 0)
        parts.append(x[idx])
    for a in spec.ema_coefs:
        # zi = a * x0 starts the filter settled at the first row (y[0] = x[0]).
        y, _ = lfilter([1.0 - a], [1.0, -a], x, axis=0, zi=a * x[:1])
        parts.append(y)
    out[s:] = np.concatenate(parts, axis=1)
    return out


def build_features(
    stamp_ns: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_m_s2: np.ndarray,
    *,
    quat_xyzw: np.ndarray | None = None,
    ground: GroundSeries | None = None,
    features: str | FeatureSpec = "imu",
) -> tuple[np.ndarray, list[str]]:
    """Predictor matrix at each IMU sample.

    ``"imu"`` is the dissertation's X_a (eq. 7.5: angular velocity and specific force in S),
    ``"imu+ground"`` its X_b (eq. 7.6: X_a + the ground normal in the camera frame + the
    camera height, brought to IMU time). Further tokens: ``orient`` (world up in S),
    ``quat``, ``ground_n`` (camera-frame normal without the height), ``ground_w`` (world
    normal and height), ``lags`` (causal lagged copies and low-passes).

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        IMU stamps, nanoseconds, increasing.
    gyro_rad_s, accel_m_s2 : ndarray, shape (N, 3)
        Angular velocity (rad/s) and specific force (m/s^2), frame S.
    quat_xyzw : ndarray, shape (N, 4), optional
        R_WS orientation (needed by ``orient`` and ``quat``).
    ground : GroundSeries, optional
        Ground estimates on the IMU clock (needed by ``ground``).
    features : str or FeatureSpec

    Returns
    -------
    X : ndarray, shape (N, F)
        NaN rows where a predictor is not yet defined (before the first plane).
    names : list of str, length F
    """
    t = np.asarray(stamp_ns)
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.integer):
        raise InputError("stamp_ns must be 1-D integer nanoseconds")
    gyro = np.asarray(gyro_rad_s, dtype=np.float64)
    accel = np.asarray(accel_m_s2, dtype=np.float64)
    if gyro.shape != (t.size, 3) or accel.shape != (t.size, 3):
        raise InputError(
            f"gyro_rad_s and accel_m_s2 must be (N, 3) with N={t.size}, got {gyro.shape}, {accel.shape}"
        )
    quat = None if quat_xyzw is None else np.asarray(quat_xyzw, dtype=np.float64)
    if quat is not None and quat.shape != (t.size, 4):
        raise InputError(f"quat_xyzw must be (N, 4), got {quat.shape}")
    if not (np.all(np.isfinite(gyro)) and np.all(np.isfinite(accel))):
        raise InputError("gyro_rad_s / accel_m_s2 contain NaN or inf")
    spec = FeatureSpec.parse(features)
    base = _base_columns(spec, t.astype(np.int64), gyro, accel, quat, ground)
    if spec.lags_s or spec.ema_tau_s:
        X = expand_causal(spec, base)
    elif spec.uses_frame:
        X = base
    else:
        X = base
    return X, spec.names

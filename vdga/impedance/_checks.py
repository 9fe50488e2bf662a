"""Input validation shared by the impedance estimators: one clear InputError per problem."""

from __future__ import annotations

import math

import numpy as np

from vdga._errors import InputError

__all__ = ["check_rate", "check_signals"]

# An ankle perturbation or a gait cycle spans well under 90 degrees; an angle signal spanning
# more than pi/2 "radians", or reaching beyond one turn, is almost certainly in degrees.
_MAX_SPAN_RAD = math.pi / 2
_MAX_ABS_RAD = 2 * math.pi


def check_rate(rate_hz: float) -> float:
    """Return ``rate_hz`` as a float, or raise InputError if it is not a positive finite rate."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise InputError(f"rate_hz must be a number, got {rate_hz!r}") from None
    if not math.isfinite(rate) or rate <= 0:
        raise InputError(f"rate_hz must be positive and finite, got {rate_hz!r}")
    return rate


def check_signals(
    angle_rad, torque_nm, rate_hz, *, min_duration_s: float, ndim: int = 1, min_samples: int = 20
) -> tuple[np.ndarray, np.ndarray, float]:
    """Validate an angle/torque pair and return them as float64 arrays with the rate.

    Parameters
    ----------
    angle_rad, torque_nm : array_like
        Same shape: (N,) for ``ndim=1``, (R, T) trials x samples for ``ndim=2``. rad, N m.
    rate_hz : float
        Sampling rate.
    min_duration_s : float
        Shortest signal (along time) accepted.
    ndim : int
        Expected number of dimensions.
    min_samples : int
        Fewest samples along time accepted.

    Raises
    ------
    InputError
        Wrong shape, mismatched shapes, non-finite values, too short, angle in degrees (by
        range), constant angle.
    """
    rate = check_rate(rate_hz)
    a = np.asarray(angle_rad, dtype=np.float64)
    t = np.asarray(torque_nm, dtype=np.float64)
    shape_txt = "(N,)" if ndim == 1 else "(trials, samples)"
    for name, x in (("angle_rad", a), ("torque_nm", t)):
        if x.ndim != ndim:
            raise InputError(f"{name} must have shape {shape_txt}, got shape {x.shape}")
    if a.shape != t.shape:
        raise InputError(
            f"angle_rad and torque_nm must have the same shape, got {a.shape} and {t.shape}"
        )
    for name, x in (("angle_rad", a), ("torque_nm", t)):
        bad = int(np.count_nonzero(~np.isfinite(x)))
        if bad:
            raise InputError(f"{name} has {bad} non-finite values (NaN/inf); clean or cut them")
    n = a.shape[-1]
    need = max(min_samples, math.ceil(min_duration_s * rate))
    if n < need:
        raise InputError(
            f"signals too short: {n} samples ({n / rate:.3g} s at {rate:g} Hz), "
            f"need at least {need} ({need / rate:.3g} s)"
        )
    if ndim == 2 and a.shape[0] < 2:
        raise InputError(f"need at least 2 trials, got {a.shape[0]}")
    span = float(np.ptp(a, axis=-1).max())
    peak = float(np.abs(a).max())
    if span > _MAX_SPAN_RAD or peak > _MAX_ABS_RAD:
        raise InputError(
            f"angle_rad spans {span:.3g} (max |angle| {peak:.3g}): looks like degrees, not "
            "radians; convert with numpy.deg2rad"
        )
    if span == 0.0:
        raise InputError("angle_rad is constant: no perturbation to identify from")
    return a, t, rate

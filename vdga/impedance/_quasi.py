"""Quasi-stiffness: the slope of joint moment against joint angle over a phase of gait.

Not an impedance (no perturbation separates the reactive torque from the voluntary one), but
the quantity prosthesis controllers are often tuned to, and the one walking data without
perturbations allows. Over the controlled-dorsiflexion phase of stance (from loading to peak
dorsiflexion) the ankle moment grows nearly linearly with dorsiflexion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdga._errors import InputError
from vdga.impedance._checks import check_signals

__all__ = ["QuasiStiffness", "controlled_dorsiflexion", "quasi_stiffness"]


@dataclass(frozen=True)
class QuasiStiffness:
    """Least-squares line ``moment = slope * angle + intercept`` over one segment.

    Attributes
    ----------
    slope_nm_per_rad : float
        d moment / d angle, in the moment's unit per rad (N m/rad, or N m/rad/kg for
        mass-normalised moments). Its sign follows the data's conventions.
    intercept_nm : float
        Moment at zero angle.
    r2 : float
        Coefficient of determination of the line.
    n_samples : int
        Samples in the segment.
    """

    slope_nm_per_rad: float
    intercept_nm: float
    r2: float
    n_samples: int


def quasi_stiffness(angle_rad, moment_nm) -> QuasiStiffness:
    """Fit a line to moment vs angle over one segment.

    Parameters
    ----------
    angle_rad : array_like (N,)
        Joint angle, rad.
    moment_nm : array_like (N,)
        Joint moment, N m (or N m/kg).

    Returns
    -------
    QuasiStiffness
    """
    # The rate only serves the length check here: a segment needs >= 5 samples.
    q, m, _ = check_signals(angle_rad, moment_nm, 1.0, min_duration_s=0.0, min_samples=5)
    (slope, intercept), res, *_ = np.polyfit(q, m, 1, full=True)
    ss_tot = float(np.sum((m - m.mean()) ** 2))
    r2 = 1.0 - float(res[0]) / ss_tot if res.size and ss_tot > 0 else float("nan")
    return QuasiStiffness(float(slope), float(intercept), r2, int(q.size))


def controlled_dorsiflexion(angle_rad, stance_mask, *, dorsiflexion_sign: float = -1.0) -> list:
    """Index ranges of controlled dorsiflexion: each stance from contact to peak dorsiflexion.

    Parameters
    ----------
    angle_rad : array_like (N,)
        Ankle angle, rad.
    stance_mask : array_like (N,) bool
        True while the foot is loaded (e.g. vertical force above a threshold).
    dorsiflexion_sign : float
        -1 when plantarflexion is positive (so peak dorsiflexion is the angle's minimum),
        +1 when dorsiflexion is positive.

    Returns
    -------
    list of slice
        One slice per complete stance (starts after index 0, ends before the last sample).
    """
    q = np.asarray(angle_rad, dtype=np.float64)
    s = np.asarray(stance_mask, dtype=bool)
    if q.shape != s.shape or q.ndim != 1:
        raise InputError(f"angle_rad and stance_mask must be (N,) alike, got {q.shape}, {s.shape}")
    edges = np.diff(s.astype(np.int8))
    starts = np.flatnonzero(edges == 1) + 1
    ends = np.flatnonzero(edges == -1) + 1
    out = []
    for a in starts:
        later = ends[ends > a]
        if not later.size:
            break  # stance runs past the end of the record: incomplete
        b = later[0]
        peak = a + int(np.argmax(dorsiflexion_sign * q[a:b]))
        if peak - a >= 5:
            out.append(slice(int(a), int(peak) + 1))
    return out

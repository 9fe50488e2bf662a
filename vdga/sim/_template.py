"""The shank's gait template and the realism reference it was fitted to.

The sagittal shank angle over a gait cycle is a Fourier series whose derivative, at 0.77
cycles/s, reproduces a real shank gyro profile averaged in ten 10 % bins from heel strike
(issue 3, from a real shank-IMU walking dataset). Bin averages of the angular rate fix the
angle at the bin edges; the fit is the smoothest 8-harmonic series (least curvature) through
them and through a swing peak of 5.5 rad/s (so that the magnitude's p95 and peak match the
data's too).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = [
    "REAL_ACCEL_STATS",
    "REAL_GYRO_PROFILE_RAD_S",
    "REAL_GYRO_STATS",
    "REAL_PROFILE_CADENCE_HZ",
    "ShankTemplate",
    "cycle_profile",
    "shank_template",
    "warp_coefficients",
]

#: Gyro axis of largest variance (swing positive), mean in ten 10 % bins from heel strike, rad/s.
REAL_GYRO_PROFILE_RAD_S = np.array(
    [-1.41, -0.83, -0.75, -1.07, -1.88, -2.45, 0.80, 4.32, 4.00, -0.45]
)
#: Cadence of that dataset (mean stride 1.3 s).
REAL_PROFILE_CADENCE_HZ = 0.77
#: Gyro magnitude statistics of the same data, rad/s.
REAL_GYRO_STATS = {"mean": 2.4, "p95": 5.5, "peak": 6.2}
#: Specific-force magnitude statistics, m/s^2.
REAL_ACCEL_STATS = {"mean": 11.2, "p95": 17.6}

_HARMONICS = 8
_SMOOTHING = 1e-7
#: Peak of the mean swing rate at 0.77 cycles/s and its phase (between the two swing bins):
#: the real data's 6.2 rad/s peak and 5.5 p95 include stride-to-stride variation.
_SWING_PEAK_RAD_S = 5.5
_SWING_PEAK_PHASE = 0.785


def _basis(phase: np.ndarray, order: int) -> np.ndarray:
    """Fourier basis [cos 2 pi k phi, sin 2 pi k phi], k = 1..K, and its phase derivatives."""
    k = np.arange(1, _HARMONICS + 1)
    arg = 2.0 * np.pi * np.multiply.outer(np.asarray(phase, dtype=float), k)
    w = 2.0 * np.pi * k
    c, s = np.cos(arg), np.sin(arg)
    if order == 0:
        return np.concatenate([c, s], axis=-1)
    if order == 1:
        return np.concatenate([-w * s, w * c], axis=-1)
    if order == 2:
        return np.concatenate([-(w**2) * c, -(w**2) * s], axis=-1)
    raise ValueError(order)


#: Phase of the template's toe-off (the stance fraction of the data it was fitted to).
TEMPLATE_TOE_OFF_PHASE = 0.60


def warp_coefficients(toe_off_phase: float, c2: float = 0.0) -> tuple[float, float]:
    """Coefficients (c1, c2) of the timing warp ``w(u) = u + c1 sin(2 pi u) / 2 pi +
    c2 sin(4 pi u) / 4 pi`` that maps a person's toe-off phase onto the template's.

    ``w(0) = 0``, ``w(1) = 1`` and ``w'`` is periodic, so the warped template stays smooth
    across heel strike; it is monotone while ``|c1| + |c2| < 1``. ``w(toe_off_phase)`` equals
    :data:`TEMPLATE_TOE_OFF_PHASE`: a longer stance moves the shank's toe-off trough with it.
    """
    s = float(toe_off_phase)
    rest = TEMPLATE_TOE_OFF_PHASE - s - c2 * np.sin(4 * np.pi * s) / (4 * np.pi)
    c1 = rest * 2 * np.pi / np.sin(2 * np.pi * s)
    return float(c1), float(c2)


class ShankTemplate:
    """Sagittal shank angle over the cycle, relative to its value at heel strike (radians).

    ``angle(phase)`` is 0 at heel strike; the simulator adds the heel-strike angle.
    ``rate(phase)`` is d angle / d phase (multiply by the cadence for rad/s).
    """

    def __init__(self, coef: np.ndarray) -> None:
        self.coef = np.asarray(coef, dtype=float)
        self._offset = float(_basis(np.array([0.0]), 0)[0] @ self.coef)

    def angle(self, phase: np.ndarray) -> np.ndarray:
        return _basis(phase, 0) @ self.coef - self._offset

    def warped_angle(
        self, phase: np.ndarray, scale: float = 1.0, warp: tuple[float, float] = (0.0, 0.0)
    ) -> np.ndarray:
        """A person's curve: the template at the warped phase (:func:`warp_coefficients`),
        its excursion from heel strike scaled by ``scale``. Identity for the defaults."""
        c1, c2 = warp
        u = np.asarray(phase, dtype=float)
        if c1 != 0.0 or c2 != 0.0:
            u = (
                u
                + c1 * np.sin(2 * np.pi * u) / (2 * np.pi)
                + c2 * np.sin(4 * np.pi * u) / (4 * np.pi)
            )
        a = self.angle(u)
        return a if scale == 1.0 else scale * a

    def rate(self, phase: np.ndarray) -> np.ndarray:
        return _basis(phase, 1) @ self.coef


@lru_cache(maxsize=1)
def shank_template() -> ShankTemplate:
    """Fit the Fourier template to :data:`REAL_GYRO_PROFILE_RAD_S` (cached)."""
    g = (
        REAL_GYRO_PROFILE_RAD_S - REAL_GYRO_PROFILE_RAD_S.mean()
    )  # a periodic angle has zero-mean rate
    edges = np.linspace(0.0, 1.0, 11)
    width = 0.1
    # Mean rate over a bin = cadence * (angle(end) - angle(start)) / bin width.
    A = REAL_PROFILE_CADENCE_HZ * (_basis(edges[1:], 0) - _basis(edges[:-1], 0)) / width
    # One more row: the rate at the swing peak.
    A = np.vstack([A, REAL_PROFILE_CADENCE_HZ * _basis(np.array([_SWING_PEAK_PHASE]), 1)])
    g = np.concatenate([g, [_SWING_PEAK_RAD_S]])
    k = np.arange(1, _HARMONICS + 1)
    curvature = np.concatenate([(2 * np.pi * k) ** 4] * 2)
    coef = np.linalg.solve(A.T @ A + _SMOOTHING * np.diag(curvature), A.T @ g)
    return ShankTemplate(coef)


def cycle_profile(
    t_s: np.ndarray,
    values: np.ndarray,
    heel_strike_s: np.ndarray,
    n_bins: int = 10,
    max_stride_s: float = 2.5,
) -> np.ndarray:
    """Mean of ``values`` in ``n_bins`` equal bins of each stride (heel strike to heel strike).

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Sample times, seconds.
    values : ndarray, shape (N,) or (N, D)
        Samples.
    heel_strike_s : ndarray, shape (M,)
        Heel-strike instants on the same clock, seconds.
    n_bins : int
        Bins per cycle.
    max_stride_s : float
        Strides longer than this are skipped (gaps, stops).

    Returns
    -------
    ndarray, shape (n_bins,) or (n_bins, D)
        Bin means averaged over strides (each stride weighted equally).
    """
    t_s = np.asarray(t_s, dtype=float)
    v = np.asarray(values, dtype=float)
    hs = np.sort(np.asarray(heel_strike_s, dtype=float))
    k = np.searchsorted(hs, t_s, side="right") - 1
    ok = (k >= 0) & (k < len(hs) - 1)
    k = k[ok]
    period = hs[k + 1] - hs[k]
    phase = (t_s[ok] - hs[k]) / period
    keep = period <= max_stride_s
    k, phase, vv = k[keep], phase[keep], v[ok][keep]
    b = np.minimum((phase * n_bins).astype(int), n_bins - 1)
    flat = vv.reshape(len(vv), -1)
    # Per-(stride, bin) means, then the mean over strides.
    key = k * n_bins + b
    uniq, inv = np.unique(key, return_inverse=True)
    sums = np.zeros((len(uniq), flat.shape[1]))
    np.add.at(sums, inv, flat)
    cnt = np.bincount(inv, minlength=len(uniq))[:, None]
    means = sums / cnt
    bins = uniq % n_bins
    out = np.stack([means[bins == i].mean(axis=0) for i in range(n_bins)])
    return out.reshape((n_bins, *v.shape[1:]))

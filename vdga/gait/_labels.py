"""Gait-phase labels from heel strikes (dissertation 7.2.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdga._errors import InputError

__all__ = ["PhaseLabels", "label_phase"]

#: Samples labelled at a time.
_BLOCK = 65_536


@dataclass(frozen=True)
class PhaseLabels:
    """Phase labels of a series of samples.

    Attributes
    ----------
    phase : ndarray, shape (N,)
        Gait phase in [0, 1): 0 at a heel strike, linear in time to the next; NaN before the
        first strike, after the last, and inside excluded strides.
    stride_index : ndarray, shape (N,), int
        Index into ``strides_ns`` of the stride each sample belongs to; -1 where unlabelled.
    strides_ns : ndarray, shape (S, 2), int64
        [start, end] of every stride between consecutive strikes (accepted or not).
    stride_ok : ndarray, shape (S,), bool
        Whether each stride was accepted.
    n_excluded : int
        Strides of implausible length that were excluded (not interpolated through).
    """

    phase: np.ndarray
    stride_index: np.ndarray
    strides_ns: np.ndarray
    stride_ok: np.ndarray
    n_excluded: int

    @property
    def valid(self) -> np.ndarray:
        """Mask (N,) of labelled samples."""
        return np.isfinite(self.phase)

    @property
    def stride_s(self) -> np.ndarray:
        """Stride durations (S,), seconds."""
        return np.diff(self.strides_ns, axis=1)[:, 0] / 1e9


def label_phase(
    stamp_ns: np.ndarray,
    heel_strikes_ns: np.ndarray,
    *,
    min_stride_s: float = 0.4,
    max_stride_s: float = 2.5,
    max_stride_ratio: float = 1.5,
) -> PhaseLabels:
    """Label the gait phase of samples from heel strikes.

    phi[t_i + t] = t / (t_{i+1} - t_i) for 0 <= t < t_{i+1} - t_i (dissertation 7.2.2). A
    stride is excluded (its samples NaN, counted in ``n_excluded``) when it is shorter than
    ``min_stride_s`` or longer than ``max_stride_s``, or differs from the median stride by more
    than the factor ``max_stride_ratio`` (a stop, a missed or a spurious strike): interpolating
    through it would teach a model wrong phases. Next to a too-short stride (a spurious
    strike) the neighbouring strides are excluded too.

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Sample stamps to label, nanoseconds (e.g. IMU stamps).
    heel_strikes_ns : ndarray, shape (M,), int64
        Heel-strike instants on the same clock, increasing.
    min_stride_s, max_stride_s : float
        Absolute bounds of a plausible stride, seconds.
    max_stride_ratio : float
        Relative bound against the median stride (> 1).

    Returns
    -------
    PhaseLabels
    """
    t = np.asarray(stamp_ns)
    hs = np.asarray(heel_strikes_ns)
    if t.ndim != 1 or hs.ndim != 1:
        raise InputError("stamp_ns and heel_strikes_ns must be 1-D")
    if not (np.issubdtype(t.dtype, np.integer) and np.issubdtype(hs.dtype, np.integer)):
        raise InputError("stamp_ns and heel_strikes_ns must be integer nanoseconds")
    if np.any(np.diff(hs) <= 0):
        raise InputError("heel_strikes_ns must be strictly increasing")
    if not (0 <= min_stride_s < max_stride_s) or not max_stride_ratio > 1:
        raise InputError("need 0 <= min_stride_s < max_stride_s and max_stride_ratio > 1")
    t = t.astype(np.int64)
    hs = hs.astype(np.int64)
    strides = np.stack([hs[:-1], hs[1:]], axis=1) if hs.size >= 2 else np.zeros((0, 2), np.int64)
    dur = np.diff(strides, axis=1)[:, 0] / 1e9
    ok = (dur >= min_stride_s) & (dur <= max_stride_s)
    short = dur < min_stride_s
    if ok.any():
        med = np.median(dur[ok])
        short |= dur < med / max_stride_ratio
        ok &= (dur <= med * max_stride_ratio) & ~short
    # A too-short stride means a spurious strike: the strides on either side of it are split
    # at the wrong instant, so they go too.
    ok[1:] &= ~short[:-1]
    ok[:-1] &= ~short[1:]
    phase = np.full(t.shape, np.nan)
    index = np.full(t.shape, -1, dtype=int)
    if strides.shape[0]:
        # Block by block (each sample's label is its own): the temporaries of a whole
        # walk's samples took ~9 arrays of its length (~25 MB per hour at 100 Hz).
        for b0 in range(0, t.size, _BLOCK):
            sl = slice(b0, b0 + _BLOCK)
            tb = t[sl]
            k = np.searchsorted(hs, tb, side="right") - 1  # stride that started at or before t
            inside = (k >= 0) & (k < strides.shape[0])
            inside[inside] &= ok[k[inside]]
            kk = k[inside]
            start = strides[kk, 0]
            phase[sl][inside] = (tb[inside] - start) / (strides[kk, 1] - start)
            index[sl][inside] = kk
    return PhaseLabels(phase, index, strides, ok, int((~ok).sum()))

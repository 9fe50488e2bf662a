"""Heel strikes from the heel FSR voltage (dissertation 7.2.2)."""

from __future__ import annotations

import numpy as np

from vdga._errors import InputError
from vdga.base import Estimator
from vdga.gait._config import NOMINAL_LOADED_V, parse_fsr_threshold

__all__ = ["BaseHeelStrikeDetector", "HeelStrikeDetector"]

# The dissertation's threshold as a share of its loaded level (2.1 V of ~3.2 V); "auto" uses
# the same share of each recording's own level, so circuits with another scale label alike.
_AUTO_FRACTION = 2.1 / NOMINAL_LOADED_V


def _check_series(stamp_ns: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(stamp_ns)
    v = np.asarray(values, dtype=np.float64)
    if t.ndim != 1 or v.shape != t.shape:
        raise InputError(
            f"stamp_ns and voltage_v must be 1-D of equal length, got {t.shape} and {v.shape}"
        )
    if not np.issubdtype(t.dtype, np.integer):
        raise InputError(f"stamp_ns must be integer nanoseconds, got dtype {t.dtype}")
    if t.size < 2:
        raise InputError(f"need at least 2 FSR samples, got {t.size}")
    if np.any(np.diff(t) <= 0):
        raise InputError("stamp_ns must be strictly increasing")
    if not np.all(np.isfinite(v)):
        raise InputError("voltage_v contains NaN or inf")
    return t.astype(np.int64), v


class BaseHeelStrikeDetector(Estimator):
    """Family base: ``detect(stamp_ns, voltage_v) -> self`` sets ``heel_strikes_ns_``."""

    def detect(self, stamp_ns: np.ndarray, voltage_v: np.ndarray) -> BaseHeelStrikeDetector:
        raise NotImplementedError


class HeelStrikeDetector(BaseHeelStrikeDetector):
    """Heel strikes as rising crossings of a voltage threshold, with hysteresis and refractory.

    A strike fires when the voltage rises through ``threshold_v`` after having been below
    ``threshold_v - hysteresis_v`` for at least ``min_low_s`` and stays above that level for at
    least ``min_high_s``; a strike within
    ``refractory_s`` of the previous accepted one is discarded. Hysteresis absorbs noise around
    the threshold; the refractory period absorbs the heel re-contact after the mid-stance drop
    to 0 V (dissertation 7.4, Figure 26). The strike's time is the crossing instant, linearly
    interpolated between the two samples that bracket the threshold (sub-sample timing).

    Parameters
    ----------
    threshold_v : float or "auto"
        Threshold, volts (default 2.1 V, dissertation 7.2.2), or ``"auto"``: the recording's
        unloaded level (5th percentile) plus 2.1/3.2 of the span to its loaded level (95th
        percentile), so an FSR circuit of any scale (or a force in N) labels like the thesis.
    hysteresis_v : float
        Re-arm margin below the threshold, volts. With ``"auto"`` it is scaled by
        (loaded - unloaded) / 3.2 V.
    refractory_s : float
        Minimum interval between strikes, seconds.
    min_low_s : float
        Minimum time below the re-arm level before a new strike, seconds (debounce).
    min_high_s : float
        Minimum time the voltage stays above the re-arm level after the crossing, seconds:
        rejects spikes (offline labelling: it looks this far ahead).

    Attributes
    ----------
    heel_strikes_ns_ : ndarray, shape (M,), int64
        Strike instants, nanoseconds on the FSR's clock (the stamps given).
    strike_index_ : ndarray, shape (M,), int
        Index of the first sample at or above the threshold for each strike.
    threshold_v_ : float
        The threshold used (resolved when ``"auto"``).
    hysteresis_v_ : float
        The hysteresis used.
    n_rejected_ : int
        Rising crossings discarded (debounce, spike or refractory period).
    rejected_ns_ : ndarray, shape (n_rejected_,), int64
        Stamp of the first sample at or above the threshold of each discarded crossing.
    """

    def __init__(
        self,
        *,
        threshold_v: float | str = 2.1,
        hysteresis_v: float = 0.3,
        refractory_s: float = 0.4,
        min_low_s: float = 0.03,
        min_high_s: float = 0.02,
    ) -> None:
        self.threshold_v = threshold_v
        self.hysteresis_v = hysteresis_v
        self.refractory_s = refractory_s
        self.min_low_s = min_low_s
        self.min_high_s = min_high_s

    def resolve_threshold(self, voltage_v: np.ndarray) -> tuple[float, float]:
        """The threshold and hysteresis (volts) :meth:`detect` would use on this signal
        (``"auto"`` resolved from its percentiles), so that pieces of one long signal can be
        detected with the same levels."""
        return self._resolve_threshold(np.asarray(voltage_v, dtype=np.float64))

    def _resolve_threshold(self, v: np.ndarray) -> tuple[float, float]:
        thr = parse_fsr_threshold(self.threshold_v)
        if not all(
            x >= 0 for x in (self.hysteresis_v, self.refractory_s, self.min_low_s, self.min_high_s)
        ):
            raise InputError("hysteresis_v, refractory_s, min_low_s and min_high_s must be >= 0")
        if thr != "auto":
            return float(thr), float(self.hysteresis_v)
        low, high = np.percentile(v, [5.0, 95.0])
        span = high - low
        if not span > 1e-6 * max(1.0, abs(high)):
            raise InputError(
                "FSR threshold 'auto': the signal has no loaded level "
                f"(5th..95th percentile {low:.4g}..{high:.4g}); give the threshold in volts"
            )
        return float(low + _AUTO_FRACTION * span), float(
            self.hysteresis_v * span / NOMINAL_LOADED_V
        )

    def detect(self, stamp_ns: np.ndarray, voltage_v: np.ndarray) -> HeelStrikeDetector:
        """Detect heel strikes.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            Sample stamps, nanoseconds, strictly increasing.
        voltage_v : ndarray, shape (N,)
            FSR divider voltage, volts (any unit with ``threshold_v="auto"``).

        Returns
        -------
        self
        """
        t, v = _check_series(stamp_ns, voltage_v)
        thr, hyst = self._resolve_threshold(v)
        rearm = thr - hyst
        # Schmitt trigger, vectorised: +1 where above, 0 where below the re-arm level, and
        # the last defined state carried through the band in between.
        state = np.full(v.shape, -1, dtype=np.int8)
        state[v >= thr] = 1
        state[v < rearm] = 0
        defined = np.where(state >= 0, np.arange(v.size), 0)
        np.maximum.accumulate(defined, out=defined)
        state = state[defined]
        # A trace that starts inside the band counts as loaded: no strike at its start.
        state[state < 0] = 1
        rising = np.flatnonzero((state[1:] == 1) & (state[:-1] == 0)) + 1
        t_s = (t - t[0]) / 1e9
        # Sub-sample instant: the linear crossing between samples i-1 (< thr) and i (>= thr).
        # The sample just before the rise can sit in the hysteresis band only when the state
        # came from below, so v[i-1] < thr always holds here.
        i = rising
        frac = (thr - v[i - 1]) / (v[i] - v[i - 1])
        t_cross = t_s[i - 1] + frac * (t_s[i] - t_s[i - 1])
        # Debounce: low for at least min_low_s before, loaded for at least min_high_s after
        # (a spike of a sample or two in swing is not a heel strike).
        fell = np.flatnonzero((state[1:] == 0) & (state[:-1] == 1)) + 1
        keep, rejected = [], []
        last = -np.inf
        for k, idx in enumerate(i):
            j = np.searchsorted(fell, idx) - 1
            low_since = t_s[fell[j]] if j >= 0 else -np.inf
            high_until = t_s[fell[j + 1]] if j + 1 < fell.size else np.inf
            if t_s[idx] - low_since < self.min_low_s or high_until - t_s[idx] < self.min_high_s:
                rejected.append(idx)
                continue
            if t_cross[k] - last < self.refractory_s:
                rejected.append(idx)
                continue
            keep.append(k)
            last = t_cross[k]
        keep = np.asarray(keep, dtype=int)
        self.threshold_v_ = thr
        self.hysteresis_v_ = hyst
        self.strike_index_ = i[keep]
        self.heel_strikes_ns_ = t[0] + np.rint(t_cross[keep] * 1e9).astype(np.int64)
        self.rejected_ns_ = t[np.asarray(rejected, dtype=int)]
        self.n_rejected_ = len(rejected)
        return self

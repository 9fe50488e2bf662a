"""Heel strikes from the heel FSR voltage (dissertation 7.2.2)."""

from __future__ import annotations

import numpy as np

from vdga._errors import InputError
from vdga.base import Estimator
from vdga.gait._config import NOMINAL_LOADED_V, parse_fsr_threshold

__all__ = ["BaseHeelStrikeDetector", "HeelStrikeDetector", "ImuHeelStrikeDetector"]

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


def _rising_edge_onset(
    t_s: np.ndarray, v: np.ndarray, idx: np.ndarray, t_cross: np.ndarray, fs_hz: float
) -> np.ndarray:
    """Onset of each detected rising edge: its steepest chord extrapolated to the baseline, s.

    For strike ``k`` (``idx[k]``: first sample at or above the threshold, ``t_cross[k]``: the
    threshold crossing) the loaded level ``P`` is the 90th percentile of the 150 ms from the
    crossing. The edge's foot is found by walking back from the crossing while the signal
    keeps falling (by more than 3 % of the span to the lowest level of the 300 ms before: the
    noise), at most 300 ms; the foot's value is the baseline ``b``. The edge runs from the
    foot to the first sample at or above ``b + 0.9 (P - b)``; the line through its steepest
    pair of samples meets ``b`` at the onset, clamped to [foot, crossing]. No rise time or
    shape is assumed: a slow rise gives the tangent of its steepest part (exact for a linear
    ramp; a first-order rise is steepest at its start), and a rise of more than half the span
    within the foot's own sample interval (faster than the sampling) that interval's
    midpoint (the estimate with the smallest worst case). One pass per strike (a few hundred
    per walk), each over at most ~45 samples at 100 Hz.
    """
    out = np.asarray(t_cross, dtype=float).copy()
    n = v.size
    back = max(3, int(np.ceil(0.3 * fs_hz)))
    ahead = max(3, int(np.ceil(0.15 * fs_hz)))
    for k, i in enumerate(idx):
        i0, i1 = max(i - back, 0), min(i + ahead, n)
        if i - i0 < 1 or i1 - i < 1:
            continue
        top = float(np.percentile(v[i:i1], 90.0))
        tol = 0.03 * (top - float(v[i0:i].min()))
        # Walk back while the signal keeps falling: d[m] = v[i0 + m + 1] - v[i0 + m].
        d = np.diff(v[i0 : i + 1])
        flat = np.flatnonzero(d <= tol)
        foot = i0 + (flat[-1] + 1 if flat.size else 0)
        foot = min(foot, i - 1)
        base = float(v[foot])
        span = top - base
        if not span > 0:
            continue
        hi = np.flatnonzero(v[i:i1] >= base + 0.9 * span)
        end = i + (int(hi[0]) if hi.size else i1 - 1 - i)
        end = max(end, foot + 1)
        seg_t, seg_v = t_s[foot : end + 1], v[foot : end + 1]
        slope = np.diff(seg_v) / np.diff(seg_t)
        j = int(np.argmax(slope))
        if not slope[j] > 0:
            continue
        if j == 0 and seg_v[1] - base >= 0.5 * span:
            onset = 0.5 * (seg_t[0] + seg_t[1])
        else:
            onset = seg_t[j] - (seg_v[j] - base) / slope[j]
        out[k] = min(max(onset, seg_t[0]), t_cross[k])
    return out


class HeelStrikeDetector(BaseHeelStrikeDetector):
    """Heel strikes as rising crossings of a voltage threshold, with hysteresis and refractory.

    A strike fires when the voltage rises through ``threshold_v`` after having been below
    ``threshold_v - hysteresis_v`` for at least ``min_low_s`` and stays above that level for at
    least ``min_high_s``; a strike within
    ``refractory_s`` of the previous accepted one is discarded. Hysteresis absorbs noise around
    the threshold; the refractory period absorbs the heel re-contact after the mid-stance drop
    to 0 V (dissertation 7.4, Figure 26). The strike's time is the crossing instant, linearly
    interpolated between the two samples that bracket the threshold (sub-sample timing), or,
    with ``timing="onset"`` (the default), the start of that rising edge: the line through the
    edge's steepest pair of samples extrapolated back to the unloaded level before it. A
    slower FSR (a rise time of 30 ms puts the 2.1 V crossing ~26 ms after contact) then
    still times the contact within a few ms, without knowing its rise time
    (``tools/eval_heel_strike.py``).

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
    timing : {"onset", "crossing"}
        The strike's instant: the rising edge's onset (back-extrapolated to the baseline; it
        looks 150 ms ahead and 80 ms back) or the threshold crossing itself.

    Attributes
    ----------
    heel_strikes_ns_ : ndarray, shape (M,), int64
        Strike instants, nanoseconds on the FSR's clock (the stamps given).
    strike_index_ : ndarray, shape (M,), int
        Index of the first sample at or above the threshold for each strike.
    crossing_ns_ : ndarray, shape (M,), int64
        The threshold crossing of each strike (equal to ``heel_strikes_ns_`` with
        ``timing="crossing"``).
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
        timing: str = "onset",
    ) -> None:
        self.threshold_v = threshold_v
        self.hysteresis_v = hysteresis_v
        self.refractory_s = refractory_s
        self.min_low_s = min_low_s
        self.min_high_s = min_high_s
        self.timing = timing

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
        if self.timing not in ("onset", "crossing"):
            raise InputError(f"timing must be 'onset' or 'crossing', got {self.timing!r}")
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
        t_hs = t_cross[keep]
        if self.timing == "onset":
            fs = 1.0 / float(np.median(np.diff(t_s)))
            t_hs = _rising_edge_onset(t_s, v, i[keep], t_hs, fs)
        self.threshold_v_ = thr
        self.hysteresis_v_ = hyst
        self.strike_index_ = i[keep]
        self.crossing_ns_ = t[0] + np.rint(t_cross[keep] * 1e9).astype(np.int64)
        self.heel_strikes_ns_ = t[0] + np.rint(t_hs * 1e9).astype(np.int64)
        self.rejected_ns_ = t[np.asarray(rejected, dtype=int)]
        self.n_rejected_ = len(rejected)
        return self


class ImuHeelStrikeDetector(BaseHeelStrikeDetector):
    """Heel strikes from the shank IMU alone: the fallback when the heel FSR is missing or dead.

    The shank's sagittal angular velocity (the gyro's principal axis, signed so that the
    mid-swing peak is positive) peaks in mid-swing, crosses zero in terminal swing and reaches
    a minimum at heel strike (Aminian et al. 2002; Salarian et al. 2004). Per mid-swing peak
    (``scipy.signal.find_peaks``), the strike is that minimum within ``search_s`` after the
    zero crossing; when the accelerometer is given and shows an impact there (a jump of
    ``|a|`` above ``impact_factor`` times its recording-wide median jump), the strike is the
    middle of the sample interval where the impact starts, which is sharper than the flat
    gyro minimum.

    Parameters
    ----------
    lowpass_s : float
        Gaussian smoothing of the sagittal rate before the peak and minimum search, seconds.
    min_peak_fraction : float
        A mid-swing peak must reach this fraction of the rate's 99th percentile.
    min_stride_s : float
        Minimum interval between strikes (and between mid-swing peaks), seconds.
    search_s : float
        Window after the zero crossing searched for the minimum and the impact, seconds.
    impact_factor : float
        An impact is a jump of ``|a|`` between two samples larger than this many times the
        median jump; ``inf`` uses the gyro minimum only.

    Attributes
    ----------
    heel_strikes_ns_ : ndarray, shape (M,), int64
        Strike instants, nanoseconds on the IMU's clock.
    source_ : ndarray, shape (M,), str
        ``"impact"`` or ``"gyro_min"`` per strike.
    axis_s_ : ndarray, shape (3,)
        The sagittal rotation axis in S (unit; the sign makes mid-swing positive).
    """

    def __init__(
        self,
        *,
        lowpass_s: float = 0.02,
        min_peak_fraction: float = 0.4,
        min_stride_s: float = 0.5,
        search_s: float = 0.25,
        impact_factor: float = 6.0,
    ) -> None:
        self.lowpass_s = lowpass_s
        self.min_peak_fraction = min_peak_fraction
        self.min_stride_s = min_stride_s
        self.search_s = search_s
        self.impact_factor = impact_factor

    def detect(  # type: ignore[override]
        self, stamp_ns: np.ndarray, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray | None = None
    ) -> ImuHeelStrikeDetector:
        """Detect heel strikes.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            IMU stamps, nanoseconds, strictly increasing.
        gyro_rad_s : ndarray, shape (N, 3)
            Angular velocity of the shank in S, rad/s.
        accel_m_s2 : ndarray, shape (N, 3), optional
            Specific force in S, m/s^2 (refines the timing by the impact).

        Returns
        -------
        self
        """
        from scipy.ndimage import gaussian_filter1d
        from scipy.signal import find_peaks

        t = np.asarray(stamp_ns)
        g = np.asarray(gyro_rad_s, dtype=np.float64)
        if t.ndim != 1 or g.shape != (t.size, 3):
            raise InputError(f"need stamps (N,) and gyro rates (N, 3), got {t.shape} and {g.shape}")
        if not np.issubdtype(t.dtype, np.integer):
            raise InputError(f"stamp_ns must be integer nanoseconds, got dtype {t.dtype}")
        if t.size < 10 or np.any(np.diff(t) <= 0):
            raise InputError("need >= 10 IMU samples with strictly increasing stamps")
        if not np.all(np.isfinite(g)):
            raise InputError("gyro_rad_s contains NaN or inf")
        a = None
        if accel_m_s2 is not None:
            a = np.asarray(accel_m_s2, dtype=np.float64)
            if a.shape != (t.size, 3) or not np.all(np.isfinite(a)):
                raise InputError(f"need finite accelerations of shape ({t.size}, 3), got {a.shape}")
        t = t.astype(np.int64)
        t_s = (t - t[0]) / 1e9
        fs = 1.0 / float(np.median(np.diff(t_s)))
        # Sagittal axis: the gyro's principal direction (the shank swings about it).
        axis = np.linalg.svd(g - g.mean(axis=0), full_matrices=False)[2][0]
        w = g @ axis
        if abs(np.percentile(w, 1)) > abs(np.percentile(w, 99)):
            axis, w = -axis, -w  # mid-swing is the largest rate: make it positive
        wf = gaussian_filter1d(w, max(self.lowpass_s * fs, 1e-3))
        peaks, _ = find_peaks(
            wf,
            height=self.min_peak_fraction * np.percentile(wf, 99),
            distance=max(1, int(self.min_stride_s * fs)),
        )
        n_search = max(2, round(self.search_s * fs))
        jump = None
        if a is not None and np.isfinite(self.impact_factor):
            jump = np.abs(np.diff(np.linalg.norm(a, axis=1)))  # jump[k]: from k to k+1
            jump_thr = self.impact_factor * max(float(np.median(jump)), 1e-9)
        out, src = [], []
        neg = np.flatnonzero((wf[:-1] > 0) & (wf[1:] <= 0))  # downward zero crossings
        for p in peaks:
            k = np.searchsorted(neg, p)
            if k >= neg.size or t_s[neg[k]] - t_s[p] > 0.5:
                continue
            z = neg[k] + 1
            z1 = min(wf.size, z + n_search)
            if z1 - z < 2:
                continue
            m = z + int(np.argmin(wf[z:z1]))
            hs, how = t_s[m], "gyro_min"
            if jump is not None:
                lo, hi = z, min(jump.size, z1)
                if hi > lo:
                    j = lo + int(np.argmax(jump[lo:hi] > jump_thr)) if np.any(
                        jump[lo:hi] > jump_thr
                    ) else -1
                    if j >= 0:
                        hs, how = 0.5 * (t_s[j] + t_s[j + 1]), "impact"
            if out and hs - out[-1] < self.min_stride_s:
                continue
            out.append(hs)
            src.append(how)
        self.axis_s_ = axis
        self.heel_strikes_ns_ = t[0] + np.rint(np.asarray(out, dtype=float) * 1e9).astype(np.int64)
        self.source_ = np.asarray(src, dtype=str)
        return self

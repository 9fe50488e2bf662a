"""Causal phase tracking: a second-order phase-locked loop on the regressed phasor."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from vdga._errors import InputError

__all__ = ["PhaseTracker", "TrackerConfig", "track_phase"]

#: Samples per block when the tracker runs over a whole walk.
_BLOCK = 8192


@dataclass(frozen=True)
class TrackerConfig:
    """Gains of the phase-locked loop.

    The phase advances at the running cadence; the wrapped innovation e (regressed minus
    predicted phase, cycles) pulls the phase at ``gain_phase * e`` cycles/s and the cadence
    at ``gain_cadence * e`` Hz/s, both weighted by the regressed phasor's length (a short
    phasor means the model is unsure). A continuous-time loop, so the gains do not depend on
    the IMU rate: natural frequency sqrt(gain_cadence) rad/s, damping
    gain_phase / (2 sqrt(gain_cadence)). Heel-strike prediction reads the cadence.

    Attributes
    ----------
    gain_phase : float
        Phase correction rate, 1/s.
    gain_cadence : float
        Cadence correction rate, 1/s^2.
    cadence0_hz, min_cadence_hz, max_cadence_hz : float
        Start cadence and bounds, strides per second (dissertation 7.3: 1.02 +- 0.11).
    """

    # Tuned on simulated walks (tools/eval_gait.py): natural frequency 8 rad/s, damping 0.63;
    # phase error as low as the raw regression's, next-strike prediction 3-17 ms.
    gain_phase: float = 10.0
    gain_cadence: float = 64.0
    cadence0_hz: float = 1.0
    min_cadence_hz: float = 0.3
    max_cadence_hz: float = 2.5

    def __post_init__(self) -> None:
        if not (self.gain_phase > 0 and self.gain_cadence >= 0):
            raise InputError("TrackerConfig: need gain_phase > 0 and gain_cadence >= 0")
        if not (0 < self.min_cadence_hz <= self.cadence0_hz <= self.max_cadence_hz):
            raise InputError("TrackerConfig: need 0 < min <= cadence0 <= max cadence")

    def to_dict(self) -> dict:
        return asdict(self)


class PhaseTracker:
    """Sample-by-sample phase-locked loop (plain Python floats: ~1 us per update).

    ``update(t_s, c, s)`` takes the regressed phasor (cos, sin) at time ``t_s`` (seconds) and
    returns the tracked phase in [0, 1); ``cadence_hz`` holds the running stride frequency.
    """

    __slots__ = ("_cfg", "_t", "cadence_hz", "phase")

    def __init__(self, config: TrackerConfig) -> None:
        self._cfg = config
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None
        self.phase = math.nan
        self.cadence_hz = self._cfg.cadence0_hz

    def update(self, t_s: float, c: float, s: float) -> float:
        cfg = self._cfg
        z = math.atan2(s, c) / (2.0 * math.pi) % 1.0
        w = min(1.0, math.hypot(c, s))
        if self._t is None or not math.isfinite(self.phase):
            self._t = t_s
            self.phase = z
            return z
        dt = t_s - self._t
        self._t = t_s
        pred = self.phase + self.cadence_hz * dt
        e = (z - pred + 0.5) % 1.0 - 0.5
        # min(.., 1): a long gap (dropped samples) must not overshoot the innovation.
        self.phase = (pred + min(1.0, cfg.gain_phase * dt) * w * e) % 1.0
        f = self.cadence_hz + cfg.gain_cadence * dt * w * e
        self.cadence_hz = min(cfg.max_cadence_hz, max(cfg.min_cadence_hz, f))
        return self.phase


def track_phase(
    stamp_ns: np.ndarray, phasor: np.ndarray, config: TrackerConfig | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Run :class:`PhaseTracker` over a sequence (NaN phasor rows are skipped).

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
    phasor : ndarray, shape (N, 2)
        Regressed [cos 2 pi phi, sin 2 pi phi].

    Returns
    -------
    phase : ndarray, shape (N,)
        Tracked phase in [0, 1); NaN before the first valid row.
    cadence_hz : ndarray, shape (N,)
    """
    cfg = config or TrackerConfig()
    tr = PhaseTracker(cfg)
    t = (np.asarray(stamp_ns, dtype=np.int64) - int(stamp_ns[0])) / 1e9
    ph = np.full(t.size, np.nan)
    f = np.full(t.size, np.nan)
    P = np.asarray(phasor, dtype=np.float64)
    # Python floats a block at a time (whole-walk lists took ~100 bytes per sample).
    for b0 in range(0, t.size, _BLOCK):
        sl = slice(b0, b0 + _BLOCK)
        track_block(tr, t[sl], P[sl], ph[sl], f[sl])
    return ph, f


def track_block(
    tracker: PhaseTracker,
    t_s: np.ndarray,
    phasor: np.ndarray,
    phase_out: np.ndarray,
    cadence_out: np.ndarray,
) -> None:
    """Feed one block of rows to a running tracker (NaN phasor rows skipped).

    The blocks of a sequence, fed in order to one tracker, give what :func:`track_phase`
    gives on the whole sequence. ``phase_out`` and ``cadence_out`` (n,) are filled in place
    at the rows with a phasor (views into whole-sequence arrays work).

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Seconds since the sequence's first sample.
    phasor : ndarray, shape (n, 2)
    """
    ok = np.all(np.isfinite(phasor), axis=1)
    tl, cl, sl = t_s.tolist(), phasor[:, 0].tolist(), phasor[:, 1].tolist()
    for i in np.flatnonzero(ok).tolist():
        phase_out[i] = tracker.update(tl[i], cl[i], sl[i])
        cadence_out[i] = tracker.cadence_hz

"""Cyclic phase errors, heel-strike prediction errors, the Figure 29 histogram."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from vdga._errors import InputError

__all__ = [
    "PhaseErrors",
    "evaluate_phase",
    "evaluate_strike_prediction",
    "evaluate_strike_timing",
    "plot_phase_error_histogram",
    "strike_prediction_errors",
    "summarize_strike_prediction",
    "wrap_phase_error",
]


def wrap_phase_error(phase_pred: np.ndarray, phase_true: np.ndarray) -> np.ndarray:
    """Cyclic error pred - true wrapped to [-0.5, 0.5) cycles (dissertation 7.2.2: an error of
    99% is -1%)."""
    d = np.asarray(phase_pred, dtype=np.float64) - np.asarray(phase_true, dtype=np.float64)
    if d.ndim == 0:  # scalars: numpy's in-place operations need an array
        return (d + 0.5) % 1.0 - 0.5
    # In place: (d + 0.5) % 1.0 - 0.5 without two more temporaries as long as d.
    d += 0.5
    np.remainder(d, 1.0, out=d)
    d -= 0.5
    return d


@dataclass(frozen=True)
class PhaseErrors:
    """Summary of cyclic phase errors (fractions of the cycle; ``as_percent`` for %).

    Attributes
    ----------
    n : int
        Samples compared (both phases finite).
    mean, std : float
        Mean and standard deviation of the wrapped error (the dissertation's "1.6 +- 15.6%").
    rmse : float
        Circular RMSE: root mean square of the wrapped error.
    within_10 : float
        Share of samples with |error| <= 0.10 cycle.
    median_abs : float
        Median absolute wrapped error.
    n_missing : int
        Labelled samples without an estimate (NaN prediction), excluded from the above.
    """

    n: int
    mean: float
    std: float
    rmse: float
    within_10: float
    median_abs: float
    n_missing: int = 0

    @classmethod
    def from_wrapped(cls, e: np.ndarray, n_missing: int = 0) -> PhaseErrors:
        """The summary of wrapped errors ``e`` (n,), cycles (:func:`wrap_phase_error`), e.g.
        gathered piece by piece over a long walk."""
        e = np.asarray(e, dtype=np.float64)
        if e.size == 0:
            raise InputError("no sample has both a reference and an estimated phase")
        abs_e = np.abs(e)
        within_10 = float(np.mean(abs_e <= 0.10))
        median_abs = float(np.median(abs_e, overwrite_input=True))  # abs_e is ours: no copy
        del abs_e
        return cls(
            n=int(e.size),
            mean=float(e.mean()),
            std=float(e.std()),
            rmse=float(np.sqrt(np.mean(e**2))),
            within_10=within_10,
            median_abs=median_abs,
            n_missing=int(n_missing),
        )

    def as_percent(self) -> dict:
        d = asdict(self)
        for k in ("mean", "std", "rmse", "within_10", "median_abs"):
            d[k] = 100.0 * d[k]
        return d


def evaluate_phase(
    phase_true: np.ndarray, phase_pred: np.ndarray
) -> tuple[PhaseErrors, np.ndarray]:
    """Compare estimated with reference phases.

    Parameters
    ----------
    phase_true, phase_pred : ndarray, shape (N,)
        Phases in cycles; samples where the reference is NaN are ignored, samples where only
        the prediction is NaN are counted in ``n_missing``.

    Returns
    -------
    errors : PhaseErrors
    error : ndarray, shape (n,)
        The wrapped errors of the compared samples, cycles (for the histogram).
    """
    y = np.asarray(phase_true, dtype=np.float64)
    p = np.asarray(phase_pred, dtype=np.float64)
    if y.shape != p.shape or y.ndim != 1:
        raise InputError(
            f"phase_true and phase_pred must be 1-D of equal length, got {y.shape}, {p.shape}"
        )
    labelled = np.isfinite(y)
    both = labelled & np.isfinite(p)
    if not both.any():
        raise InputError("no sample has both a reference and an estimated phase")
    n, n_missing = int(both.sum()), int((labelled & ~both).sum())
    # Every sample compared: no subset copies (a walk's worth each).
    e = wrap_phase_error(p, y) if n == both.size else wrap_phase_error(p[both], y[both])
    del labelled, both
    return PhaseErrors.from_wrapped(e, n_missing), e


def strike_prediction_errors(
    stamp_ns: np.ndarray,
    phase: np.ndarray,
    cadence_hz: np.ndarray,
    heel_strikes_ns: np.ndarray,
    *,
    horizons_s: tuple[float, ...] = (0.1, 0.3, 0.5),
) -> dict[float, np.ndarray]:
    """Per-strike errors (ms) of the predicted next heel strike; see
    :func:`evaluate_strike_prediction`."""
    t = np.asarray(stamp_ns, dtype=np.int64)
    hs = np.asarray(heel_strikes_ns, dtype=np.int64)
    phase = np.asarray(phase, dtype=np.float64)
    f = np.asarray(cadence_hz, dtype=np.float64)
    out: dict[float, np.ndarray] = {}
    for h in horizons_s:
        q = hs - np.int64(round(h * 1e9))
        k = np.searchsorted(t, q, side="right") - 1
        use = (k >= 0) & (q <= t[-1])
        use[use] &= np.isfinite(phase[k[use]]) & (f[k[use]] > 0)
        kk = k[use]
        pred_ns = t[kk] + (1.0 - phase[kk]) / f[kk] * 1e9
        out[h] = (pred_ns - hs[use]) / 1e6
    return out


def summarize_strike_prediction(errors_ms: dict[float, np.ndarray]) -> dict[float, dict]:
    """horizon -> {"n", "median_abs_ms", "mean_ms", "std_ms", "p90_abs_ms"}."""
    out: dict[float, dict] = {}
    for h, e in errors_ms.items():
        e = np.asarray(e, dtype=np.float64)
        if e.size:
            out[h] = {
                "n": int(e.size),
                "median_abs_ms": float(np.median(np.abs(e))),
                "mean_ms": float(e.mean()),
                "std_ms": float(e.std()),
                "p90_abs_ms": float(np.percentile(np.abs(e), 90)),
            }
        else:
            out[h] = {"n": 0}
    return out


def evaluate_strike_prediction(
    stamp_ns: np.ndarray,
    phase: np.ndarray,
    cadence_hz: np.ndarray,
    heel_strikes_ns: np.ndarray,
    *,
    horizons_s: tuple[float, ...] = (0.1, 0.3, 0.5),
) -> dict[float, dict]:
    """Error of the predicted next heel strike, h seconds before each true strike.

    At the last estimate at or before t_k - h the predicted strike is
    t + (1 - phase) / cadence; its error against t_k is reported in milliseconds.

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Estimate stamps.
    phase : ndarray, shape (N,)
        Running phase estimate, cycles in [0, 1).
    cadence_hz : ndarray, shape (N,)
        Running stride frequency, strides per second.
    heel_strikes_ns : ndarray, shape (M,), int64
        True strikes.
    horizons_s : tuple of float
        Prediction horizons, seconds before the strike.

    Returns
    -------
    dict
        horizon -> {"n", "median_abs_ms", "mean_ms", "std_ms", "p90_abs_ms"}.
    """
    return summarize_strike_prediction(
        strike_prediction_errors(
            stamp_ns, phase, cadence_hz, heel_strikes_ns, horizons_s=horizons_s
        )
    )


def evaluate_strike_timing(
    detected_ns: np.ndarray, truth_ns: np.ndarray, *, match_s: float = 0.2
) -> dict:
    """Heel-strike timing error of detected strikes against true ones, milliseconds.

    Each true strike is matched to the nearest detection within ``match_s``; unmatched true
    strikes are misses, unmatched detections false alarms.
    """
    d = np.asarray(detected_ns, dtype=np.int64)
    tr = np.asarray(truth_ns, dtype=np.int64)
    if d.size == 0 or tr.size == 0:
        return {"n_truth": int(tr.size), "n_detected": int(d.size), "n_matched": 0}
    j = np.clip(np.searchsorted(d, tr), 1, d.size - 1) if d.size > 1 else np.zeros(tr.size, int)
    if d.size > 1:
        left = d[j - 1]
        right = d[j]
        nearest = np.where(np.abs(tr - left) <= np.abs(right - tr), left, right)
    else:
        nearest = np.full(tr.size, d[0])
    err_ms = (nearest - tr) / 1e6
    m = np.abs(err_ms) <= match_s * 1e3
    e = err_ms[m]
    return {
        "n_truth": int(tr.size),
        "n_detected": int(d.size),
        "n_matched": int(m.sum()),
        "n_missed": int((~m).sum()),
        "n_false": int(d.size - np.unique(nearest[m]).size),
        "median_abs_ms": float(np.median(np.abs(e))) if e.size else float("nan"),
        "mean_ms": float(e.mean()) if e.size else float("nan"),
        "p95_abs_ms": float(np.percentile(np.abs(e), 95)) if e.size else float("nan"),
    }


def plot_phase_error_histogram(errors: dict[str, np.ndarray], *, ax=None, bins: int = 100):
    """The dissertation's Figure 29: histogram of phase errors (%), one series per approach.

    Parameters
    ----------
    errors : dict
        Label -> wrapped errors (cycles), e.g. ``{"IMU": e_a, "IMU + ground": e_b}``.
    ax : matplotlib Axes, optional
        Draw into these (the caller then lays its figure out); default a new figure.

    Returns
    -------
    matplotlib Figure
    """
    own = ax is None
    if own:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=120)
    else:
        fig = ax.figure
    edges = np.linspace(-50.0, 50.0, bins + 1)
    for label, e in errors.items():
        e = 100.0 * np.asarray(e)
        ax.hist(
            e,
            bins=edges,
            weights=np.full(e.size, 100.0 / max(e.size, 1)),
            histtype="stepfilled",
            alpha=0.45,
            label=f"{label}: {e.mean():.1f} ± {e.std():.1f}%",
        )
    ax.set_xlabel("gait phase error [%]")
    ax.set_ylabel("share of samples [%]")
    ax.set_xlim(-50, 50)
    ax.legend(frameon=False, fontsize=8)
    if own:
        # A caller's axes are laid out by the caller (once, with all its other artists).
        fig.tight_layout()
    return fig

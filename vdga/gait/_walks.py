"""Walks as arrays, fitting a phase model on walks, and the two evaluation protocols."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from vdga._errors import InputError
from vdga._log import logger
from vdga.gait._config import GaitConfig
from vdga.gait._evaluate import (
    PhaseErrors,
    evaluate_phase,
    evaluate_strike_timing,
    strike_prediction_errors,
    summarize_strike_prediction,
)
from vdga.gait._features import FeatureSpec, GroundSeries, build_features
from vdga.gait._heel_strike import HeelStrikeDetector
from vdga.gait._labels import PhaseLabels, label_phase
from vdga.gait._models import BasePhaseRegressor, PhaseModel, phasor_to_phase
from vdga.gait._tracker import PhaseTracker, TrackerConfig, track_block

__all__ = [
    "GaitWalk",
    "ProtocolResult",
    "fit_phase_model",
    "label_walk",
    "predict_rows",
    "predict_walk",
    "run_protocol",
    "warn_if_rate_differs",
]

#: Rows per block when a model predicts over a whole walk.
_PREDICT_BLOCK = 8192

_DEFAULT_CONFIG = GaitConfig()


@dataclass
class GaitWalk:
    """One recording's gait data as arrays (what ``vdga.io`` reads; no I/O here).

    Attributes
    ----------
    name : str
    stamp_ns : ndarray, shape (N,), int64
        IMU stamps.
    gyro_rad_s, accel_m_s2 : ndarray, shape (N, 3)
        Frame S.
    quat_xyzw : ndarray, shape (N, 4) or None
        R_WS.
    fsr_stamp_ns : ndarray, shape (K,), int64
    fsr_v : ndarray, shape (K,)
        Heel FSR voltage, volts (may be empty when ``heel_strike_ns`` is given).
    ground : GroundSeries or None
        Ground estimates on the IMU clock.
    truth_phase : ndarray, shape (N,) or None
        Simulator's phase at each IMU stamp.
    truth_heel_strike_ns : ndarray, shape (M,) or None
        Simulator's true heel strikes (evaluation only).
    heel_strike_ns : ndarray, shape (M,) or None
        Heel strikes to label from instead of the FSR (force plate, hand-checked events).
    """

    name: str
    stamp_ns: np.ndarray
    gyro_rad_s: np.ndarray
    accel_m_s2: np.ndarray
    quat_xyzw: np.ndarray | None
    fsr_stamp_ns: np.ndarray
    fsr_v: np.ndarray
    ground: GroundSeries | None = None
    truth_phase: np.ndarray | None = None
    truth_heel_strike_ns: np.ndarray | None = None
    heel_strike_ns: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)


def label_walk(
    walk: GaitWalk, config: GaitConfig = _DEFAULT_CONFIG
) -> tuple[np.ndarray, PhaseLabels]:
    """Heel strikes and phase labels at the walk's IMU stamps.

    The strikes are the walk's ``heel_strike_ns`` when given (labels from another source:
    force plate, hand-checked events), else detected on its FSR with ``config``.

    Returns
    -------
    heel_strikes_ns : ndarray, shape (M,), int64
    labels : PhaseLabels
    """
    key = ("labels", config)
    if key not in walk._cache:
        if walk.heel_strike_ns is not None:
            strikes = np.asarray(walk.heel_strike_ns, dtype=np.int64)
        else:
            if walk.fsr_stamp_ns is None or len(walk.fsr_stamp_ns) < 2:
                raise InputError(f"{walk.name}: no FSR samples and no heel strikes to label from")
            strikes = (
                HeelStrikeDetector(
                    threshold_v=config.fsr_threshold,
                    hysteresis_v=config.fsr_hysteresis_v,
                    refractory_s=config.refractory_s,
                )
                .detect(walk.fsr_stamp_ns, walk.fsr_v)
                .heel_strikes_ns_
            )
        labels = label_phase(
            walk.stamp_ns,
            strikes,
            min_stride_s=config.min_stride_s,
            max_stride_s=config.max_stride_s,
            max_stride_ratio=config.max_stride_ratio,
        )
        walk._cache[key] = (strikes, labels)
    return walk._cache[key]


def walk_features(walk: GaitWalk, spec: FeatureSpec) -> np.ndarray:
    """Predictors (N, F) of a walk (cached per spec).

    :func:`fit_phase_model` and :func:`predict_walk` use it (and its cache) only for specs
    with lags or low-passes; row-local specs are built for the rows they need (see
    :func:`rows_features`), so a walk does not keep an (N, F) matrix per spec.
    """
    key = ("X", spec)
    if key not in walk._cache:
        X, _ = build_features(
            walk.stamp_ns,
            walk.gyro_rad_s,
            walk.accel_m_s2,
            quat_xyzw=walk.quat_xyzw,
            ground=walk.ground,
            features=spec,
        )
        walk._cache[key] = X
    return walk._cache[key]


def rows_features(walk: GaitWalk, spec: FeatureSpec, rows: slice | np.ndarray) -> np.ndarray:
    """Predictors of some rows of a walk: ``walk_features(walk, spec)[rows]``.

    For a row-local spec (no lags, no low-passes: :attr:`FeatureSpec.row_local`) only those
    rows are built, so memory follows the rows asked for, not the walk; otherwise the whole
    walk's (cached) matrix is built and indexed.

    Parameters
    ----------
    rows : slice or ndarray of int
        Rows of the walk (a slice or indices; a boolean mask works too).

    Returns
    -------
    X : ndarray, shape (n, F)
    """
    if not spec.row_local:
        return walk_features(walk, spec)[rows]
    quat = walk.quat_xyzw
    X, _ = build_features(
        walk.stamp_ns[rows],
        walk.gyro_rad_s[rows],
        walk.accel_m_s2[rows],
        quat_xyzw=None if quat is None or not spec.uses_orientation else quat[rows],
        ground=walk.ground,
        features=spec,
    )
    return X


def _nominal_rate(walks: Sequence[GaitWalk]) -> float:
    diffs = [np.diff(w.stamp_ns) for w in walks]
    dt = (diffs[0] if len(diffs) == 1 else np.concatenate(diffs)) / 1e9
    del diffs
    return float(1.0 / np.median(dt, overwrite_input=True))  # dt is ours: no sorted copy


def fit_phase_model(
    walks: Sequence[GaitWalk],
    rows: Sequence[np.ndarray] | None = None,
    *,
    features: str | FeatureSpec,
    regressor: BasePhaseRegressor,
    config: GaitConfig = _DEFAULT_CONFIG,
    tracker: TrackerConfig | None = None,
) -> PhaseModel:
    """Fit a regressor on FSR-labelled walks and wrap it as a :class:`PhaseModel`.

    ``functools.partial(fit_phase_model, features=..., regressor=...)`` is the ``fit``
    callable :func:`run_protocol` takes.

    Parameters
    ----------
    walks : sequence of GaitWalk
    rows : sequence of bool arrays, optional
        Per walk, the samples allowed for training (default: all labelled ones).
    features : str or FeatureSpec
        Feature set (``imu``, ``imu+ground``, ``imu+orient+ground+lags``...).
    regressor : BasePhaseRegressor
        Unfitted estimator (cloned, not modified).
    tracker : TrackerConfig, optional
        Phase-locked loop stored with the model.
    """
    from sklearn.base import clone

    if not walks:
        raise InputError("no walks to fit on")
    spec = FeatureSpec.parse(features, rate_hz=round(_nominal_rate(walks), 3))
    Xs, ys = [], []
    n_strides = n_excluded = 0
    for i, w in enumerate(walks):
        _, labels = label_walk(w, config)
        m = labels.valid
        if rows is not None:
            m &= rows[i]
        # Predictors of the allowed rows only (not the walk's whole matrix), then the rows
        # where one is not defined (before the first plane) are dropped.
        idx = np.flatnonzero(m)
        del m
        X = rows_features(w, spec, idx)
        fin = np.all(np.isfinite(X), axis=1)
        if not fin.all():
            X, idx = X[fin], idx[fin]
        Xs.append(X)
        ys.append(labels.phase[idx])
        del X, idx, fin
        n_strides += int(labels.stride_ok.sum())
        n_excluded += labels.n_excluded
    # One walk: its rows as they are (a concatenated copy would double the training matrix).
    X = Xs[0] if len(Xs) == 1 else np.concatenate(Xs)
    y = ys[0] if len(ys) == 1 else np.concatenate(ys)
    del Xs, ys
    if X.shape[0] < 10 * X.shape[1]:
        raise InputError(
            f"too few labelled samples ({X.shape[0]}) for {X.shape[1]} features: "
            "need longer walks or detected heel strikes (check --fsr-threshold)"
        )
    n_samples = int(X.shape[0])
    # X is this function's own copy of the rows: the regressor may overwrite it.
    reg = clone(regressor)._fit_consuming(X, y)
    del X, y
    meta = {
        "walks": [w.name for w in walks],
        "n_samples": n_samples,
        "n_strides": n_strides,
        "n_strides_excluded": n_excluded,
        "regressor_class": type(regressor).__name__,
    }
    return PhaseModel.from_regressor(
        reg, spec, tracker=tracker, fsr_threshold=config.fsr_threshold, meta=meta
    )


def predict_walk(model: PhaseModel, walk: GaitWalk, *, track: bool = True) -> dict:
    """Batch prediction over a whole walk (the same numbers the online estimator gives).

    Returns
    -------
    dict
        ``raw_phase`` (N,), ``phase`` (N,, tracked if the model has a tracker and ``track``),
        ``cadence_hz`` (N,, NaN without tracker).
    """
    warn_if_rate_differs(model, walk)
    tracker = PhaseTracker(model.tracker) if track and model.tracker is not None else None
    t0 = int(walk.stamp_ns[0]) if walk.stamp_ns.size else 0
    return predict_rows(model, walk, slice(None), tracker=tracker, t0_ns=t0)


def warn_if_rate_differs(model: PhaseModel, walk: GaitWalk) -> None:
    """Log a warning when the walk's IMU rate is not the model's (its lags are in samples)."""
    if walk.stamp_ns.size > 10:
        rate = 1e9 / np.median(np.diff(walk.stamp_ns), overwrite_input=True)
        if abs(rate / model.features.rate_hz - 1.0) > 0.05:
            # Lags and low-passes are counted in samples of the training rate.
            logger.warning(
                "%s: IMU rate %.1f Hz differs from the model's %.1f Hz; its lags are off in time",
                walk.name, rate, model.features.rate_hz,
            )  # fmt: skip


def predict_rows(
    model: PhaseModel,
    walk: GaitWalk,
    rows: slice,
    *,
    tracker: PhaseTracker | None,
    t0_ns: int,
) -> dict:
    """Prediction over a contiguous range of a walk's rows, with a running tracker.

    The pieces of a walk predicted in order with one tracker give what :func:`predict_walk`
    gives on the whole walk (its predictors see the rows around each piece, so a piece's
    walk may be a segment of a longer one with margins).

    Parameters
    ----------
    rows : slice
        Rows of the walk, contiguous (``slice(None)``: all).
    tracker : PhaseTracker or None
        Fed the rows in order (its state carries over to the next call); None: untracked.
    t0_ns : int
        The tracker's time origin (the first row of the whole sequence).

    Returns
    -------
    dict
        ``raw_phase``, ``phase`` (tracked, or the raw phase without tracker) and
        ``cadence_hz`` (NaN without tracker), each (n,) for the rows.
    """
    r0, r1, _ = rows.indices(walk.stamp_ns.size)
    n = max(r1 - r0, 0)
    raw = np.full(n, np.nan)
    if tracker is not None:
        phase, f = np.full(n, np.nan), np.full(n, np.nan)
    # Row blocks, each from its predictors to its tracked phase: the regression is row by
    # row and the tracker carries its state across blocks, so only the outputs grow with
    # the walk (the predictors, their standardised copies and the phasors do not).
    for b0 in range(0, n, _PREDICT_BLOCK):
        sl = slice(b0, min(b0 + _PREDICT_BLOCK, n))
        P, ok = _phasors(model, walk, slice(r0 + sl.start, r0 + sl.stop))
        if ok.any():
            raw[sl][ok] = phasor_to_phase(P[ok])
        if tracker is not None:
            t_s = (np.asarray(walk.stamp_ns[r0 + sl.start : r0 + sl.stop], dtype=np.int64)
                   - t0_ns) / 1e9  # fmt: skip
            track_block(tracker, t_s, P, phase[sl], f[sl])
    if tracker is None:
        phase, f = raw, np.full(n, np.nan)
    return {"raw_phase": raw, "phase": phase, "cadence_hz": f}


def predict_rows_raw(model: PhaseModel, walk: GaitWalk, rows: np.ndarray) -> np.ndarray:
    """Raw (untracked) phase at some rows of a walk: ``predict_walk(model, walk,
    track=False)["raw_phase"][rows]``, computed for those rows only (block by block).

    Parameters
    ----------
    rows : ndarray of int, shape (n,)
        Row indices, increasing.

    Returns
    -------
    raw_phase : ndarray, shape (n,)
        Cycles in [0, 1); NaN where a predictor is not defined.
    """
    rows = np.asarray(rows, dtype=np.intp)
    raw = np.full(rows.size, np.nan)
    for b0 in range(0, rows.size, _PREDICT_BLOCK):
        sl = slice(b0, b0 + _PREDICT_BLOCK)
        P, ok = _phasors(model, walk, rows[sl])
        if ok.any():
            raw[sl][ok] = phasor_to_phase(P[ok])
    return raw


def _phasors(
    model: PhaseModel, walk: GaitWalk, rows: slice | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The model's phasors (n, 2) at some rows of a walk, NaN where a predictor is not
    defined, and the mask (n,) of the rows that have one."""
    X = rows_features(walk, model.features, rows)
    ok = np.all(np.isfinite(X), axis=1)
    P = np.full((X.shape[0], 2), np.nan)
    if ok.any():
        P[ok] = model.predict_phasor(X[ok])
    return P, ok


@dataclass
class ProtocolResult:
    """Errors of one model configuration under one protocol.

    Attributes
    ----------
    protocol : str
    errors : PhaseErrors
        Of the final estimate (tracked when a tracker is used, else raw).
    raw_errors : PhaseErrors
        Of the raw regression.
    error : ndarray
        Wrapped errors of the final estimate (cycles) for histograms.
    strike_prediction : dict
        Horizon (s) -> next-heel-strike prediction errors (ms); honest protocol with tracker.
    strike_timing : dict
        Detected vs true heel strikes (ms), when the walks carry truth.
    folds : list of dict
        Per test walk / block errors.
    """

    protocol: str
    errors: PhaseErrors
    raw_errors: PhaseErrors
    error: np.ndarray
    strike_prediction: dict = field(default_factory=dict)
    strike_timing: dict = field(default_factory=dict)
    folds: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "protocol": self.protocol,
            "errors_percent": self.errors.as_percent(),
            "raw_errors_percent": self.raw_errors.as_percent(),
            "strike_prediction_ms": {str(k): v for k, v in self.strike_prediction.items()},
            "strike_timing_ms": self.strike_timing,
            "folds": self.folds,
        }


def _blocks(n: int, n_blocks: int) -> list[tuple[int, int]]:
    edges = np.linspace(0, n, n_blocks + 1).astype(int)
    return list(zip(edges[:-1].tolist(), edges[1:].tolist(), strict=True))


def _thesis_split(
    walks: Sequence[GaitWalk], config: GaitConfig, random_state: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per-walk masks (N,) of the thesis protocol's random 60% training / 30% test samples,
    drawn from the labelled samples of all walks pooled."""
    rng = np.random.default_rng(random_state)
    masks = []
    for w in walks:
        _, labels = label_walk(w, config)
        masks.append(labels.valid)
    n_total = int(sum(m.sum() for m in masks))
    order = rng.permutation(n_total)
    n_train = round(0.6 * n_total)
    n_test = round(0.3 * n_total)
    is_train = np.zeros(n_total, bool)
    is_train[order[:n_train]] = True
    is_test = np.zeros(n_total, bool)
    is_test[order[n_train : n_train + n_test]] = True
    rows_train, rows_test, k = [], [], 0
    for m in masks:
        idx = np.flatnonzero(m)
        tr = np.zeros(m.size, bool)
        te = np.zeros(m.size, bool)
        tr[idx] = is_train[k : k + idx.size]
        te[idx] = is_test[k : k + idx.size]
        k += idx.size
        rows_train.append(tr)
        rows_test.append(te)
    return rows_train, rows_test


def run_protocol(
    walks: Sequence[GaitWalk],
    *,
    protocol: str,
    fit: Callable[[Sequence[GaitWalk], Sequence[np.ndarray] | None], PhaseModel],
    config: GaitConfig = _DEFAULT_CONFIG,
    test_walks: Sequence[GaitWalk] | None = None,
    random_state: int = 0,
    n_blocks: int = 5,
    gap_s: float = 2.0,
    horizons_s: tuple[float, ...] = (0.1, 0.3, 0.5),
) -> ProtocolResult:
    """Evaluate a model configuration under the ``thesis`` or the ``honest`` protocol.

    - ``thesis`` (dissertation 7.2.2): the labelled samples of all walks (and ``test_walks``)
      pooled; 60% drawn at random for training, 30% of the rest for testing. Neighbouring
      samples of one stride fall in both sets, so this overstates accuracy.
    - ``honest``: with ``test_walks``, train on ``walks`` and test on ``test_walks``; else,
      with several walks, leave one walk out; with one walk, ``n_blocks`` contiguous blocks,
      each tested by a model trained on the rest minus ``gap_s`` on either side. Test
      sequences are estimated causally from their start (tracker lock-in included).

    Parameters
    ----------
    fit : callable
        ``fit(walks, rows) -> PhaseModel``; ``rows`` is None or per-walk boolean masks of
        the samples allowed for training (e.g. ``functools.partial(fit_phase_model, ...)``).
    """
    if protocol not in ("thesis", "honest"):
        raise InputError(f"protocol must be 'thesis' or 'honest', got {protocol!r}")
    walks = list(walks)
    tests = list(test_walks or [])
    timing = {}
    all_w = walks + tests
    if all(w.truth_heel_strike_ns is not None for w in all_w):
        det_all = []
        for w in all_w:
            strikes, _ = label_walk(w, config)
            r = evaluate_strike_timing(strikes, w.truth_heel_strike_ns)
            det_all.append(r)
        errs = [r for r in det_all if r.get("n_matched")]
        if errs:
            timing = {
                "median_abs_ms_per_walk": [r["median_abs_ms"] for r in errs],
                "median_abs_ms": float(np.median([r["median_abs_ms"] for r in errs])),
                "n_matched": int(sum(r["n_matched"] for r in errs)),
                "n_missed": int(sum(r["n_missed"] for r in errs)),
                "n_false": int(sum(r["n_false"] for r in errs)),
            }
    if protocol == "thesis":
        rows_train, rows_test = _thesis_split(all_w, config, random_state)
        model = fit(all_w, rows_train)
        del rows_train
        y, p = [], []
        for w, te in zip(all_w, rows_test, strict=True):
            _, labels = label_walk(w, config)
            # The test rows only: a row's raw phase does not depend on the others.
            idx = np.flatnonzero(te)
            y.append(labels.phase[idx])
            p.append(predict_rows_raw(model, w, idx))
        errors, e = evaluate_phase(np.concatenate(y), np.concatenate(p))
        return ProtocolResult("thesis", errors, errors, e, {}, timing, [])
    # honest
    if tests:
        folds = [(walks, None, w, None) for w in tests]
    elif len(walks) >= 2:
        folds = [([v for v in walks if v is not w], None, w, None) for w in walks]
    else:
        w = walks[0]
        folds = []
        t = (w.stamp_ns - w.stamp_ns[0]) / 1e9
        for a, b in _blocks(w.stamp_ns.size, n_blocks):
            ta, tb = t[a], t[b - 1]
            train = (t < ta - gap_s) | (t > tb + gap_s)
            folds.append(([w], [train], w, (a, b)))
    y_all, p_all, r_all, fold_info = [], [], [], []
    sp_rows: dict[float, list] = {h: [] for h in horizons_s}
    for train_walks, rows, test_w, block in folds:
        model = fit(train_walks, rows)
        _, labels = label_walk(test_w, config)
        sl = slice(None) if block is None else slice(*block)
        if block is None:
            pred = predict_walk(model, test_w)
        else:
            # Causal from the block's start: the block alone, as its own walk.
            sub = GaitWalk(
                test_w.name, test_w.stamp_ns[sl], test_w.gyro_rad_s[sl], test_w.accel_m_s2[sl],
                None if test_w.quat_xyzw is None else test_w.quat_xyzw[sl],
                test_w.fsr_stamp_ns, test_w.fsr_v, test_w.ground,
            )  # fmt: skip
            pred = predict_walk(model, sub)
        yt = labels.phase[sl]
        y_all.append(yt)
        p_all.append(pred["phase"])
        r_all.append(pred["raw_phase"])
        fe, _ = evaluate_phase(yt, pred["phase"])
        fold_info.append({"test": test_w.name, "block": block, **fe.as_percent()})
        if model.tracker is not None:
            strikes, _ = label_walk(test_w, config)
            if block is not None:
                ts = test_w.stamp_ns[sl]
                strikes = strikes[(strikes > ts[0]) & (strikes <= ts[-1])]
            sp = strike_prediction_errors(
                test_w.stamp_ns[sl],
                pred["phase"],
                pred["cadence_hz"],
                strikes,
                horizons_s=horizons_s,
            )
            for h, v in sp.items():
                sp_rows[h].append(v)
    errors, e = evaluate_phase(np.concatenate(y_all), np.concatenate(p_all))
    raw_errors, _ = evaluate_phase(np.concatenate(y_all), np.concatenate(r_all))
    strike_pred = {}
    if any(len(v) for v in sp_rows.values()):
        strike_pred = summarize_strike_prediction(
            {h: np.concatenate(v) for h, v in sp_rows.items()}
        )
    return ProtocolResult("honest", errors, raw_errors, e, strike_pred, timing, fold_info)

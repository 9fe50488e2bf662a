"""Phase estimates of a run: a given model, or one trained on the first part of this walk.

Without ``--gait-model`` (and with phase labels from the FSR) the walk is split in time:
the first ``train_fraction`` of its labelled IMU samples train a phasor regression, then
``train_gap_s`` are left out, and the rest tests it. That is the honest protocol within one
walk (contiguous blocks with a gap; no stride is in both sets), reported for the dissertation's
two feature sets (X_a: IMU; X_b: IMU + ground, when the recording has depth) beside the
dissertation's random 60/30 sample split on the same walk, which overstates accuracy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from vdga._errors import VdgaError

if TYPE_CHECKING:
    from vdga.pipeline._process import _Run

__all__ = ["estimate_phase"]

#: Most training rows a self-trained model is fitted on (6.7 minutes at 100 Hz): above it the
#: training rows are thinned evenly (every k-th), so the fit's memory stops growing with the
#: walk. Neighbouring 100 Hz samples carry nearly the same information (a stride is ~110 of
#: them), so on a 10-minute walk (35,000 training rows, not thinned) nothing changes, and
#: thinning a 10-minute walk's rows by 2 moved its errors by < 0.1 % of the cycle (measured,
#: docs/pipeline.md "Memory").
MAX_TRAIN_ROWS = 40_000


def thin_rows(rows: np.ndarray, max_rows: int = MAX_TRAIN_ROWS) -> tuple[np.ndarray, int]:
    """At most ``max_rows`` of the True rows of a mask, evenly (every k-th); returns (mask, k)."""
    idx = np.flatnonzero(rows)
    if idx.size <= max_rows:
        return rows, 1
    k = -(-idx.size // max_rows)
    out = np.zeros_like(rows, dtype=bool)
    out[idx[::k]] = True
    return out, k


def recording_walk(run: _Run, ground, strikes):
    """This recording's gait data as the gait area's GaitWalk (labelled from our strikes).

    Its arrays are the run's (views, no copies); ``label_walk(walk, run.config.gait)`` gives
    the stage's phase labels, cached in the walk so the phase model reuses them.
    """
    from vdga.gait import GaitWalk

    imu, fsr = run.imu, run.fsr
    empty_t, empty_v = np.zeros(0, np.int64), np.zeros(0)
    return GaitWalk(
        name=run.recording.name,
        stamp_ns=imu["t"],
        gyro_rad_s=imu["gyro"],
        accel_m_s2=imu["accel"],
        quat_xyzw=imu["quat"],
        fsr_stamp_ns=fsr["t"] if fsr is not None else empty_t,
        fsr_v=fsr["v"] if fsr is not None else empty_v,
        ground=ground,
        heel_strike_ns=strikes,
    )


def _errors(phase_ref: np.ndarray, phase: np.ndarray, mask: np.ndarray):
    from vdga.gait import evaluate_phase

    # The masked rows only: the same errors as with NaN references elsewhere, without two
    # more arrays as long as the walk.
    err, e = evaluate_phase(phase_ref[mask], phase[mask])
    return err.as_percent(), e


def estimate_phase(run: _Run, out: dict[str, Any], walk) -> np.ndarray | None:
    """Phase estimate per IMU row (or None), metrics into ``out["summary"]``.

    ``walk`` is :func:`recording_walk` of the run (its ``ground`` None without depth).
    """
    from vdga.gait import load_model, predict_walk

    ground = walk.ground
    summ = out["summary"]
    phase_ref = out["phase_ref"]
    labelled = np.isfinite(phase_ref)
    if run.model_path is not None:
        model = load_model(run.model_path)
        spec = model.features
        if spec.uses_ground and ground is None:
            run.skip(
                f"phase estimate: model {run.model_path.name} needs ground features "
                "and the recording has no ground estimates"
            )
            return None
        phase = predict_walk(model, walk)["phase"]
        info: dict[str, Any] = {"source": str(run.model_path), "features": spec.name}
        if labelled.any():
            try:
                info["vs_labels_pct"], e = _errors(phase_ref, phase, labelled)
                out["phase_errors"] = {spec.name: e}
            except VdgaError as exc:
                info["vs_labels_pct"] = f"not computed: {exc}"
        summ["phase_model"] = info
        return phase
    if not labelled.any():
        run.skip("phase estimate: no --gait-model and no phase labels to train one")
        return None
    return _self_trained(run, out, walk)


def _thinned(fit, factors: list[int]):
    """``fit(walks, rows)`` with each walk's training rows thinned to MAX_TRAIN_ROWS."""

    def thinned_fit(walks, rows=None):
        if rows is not None:
            pairs = [thin_rows(r) for r in rows]
            rows = [r for r, _ in pairs]
            factors.extend(k for _, k in pairs)
        return fit(walks, rows)

    return thinned_fit


def _self_trained(run: _Run, out: dict[str, Any], walk) -> np.ndarray | None:
    from functools import partial

    from vdga.gait import (
        FeatureSpec,
        PhasorRegressor,
        TrackerConfig,
        evaluate_strike_prediction,
        fit_phase_model,
        predict_walk,
        run_protocol,
    )

    cfg = run.config
    pc = cfg.pipeline
    ground = walk.ground
    summ = out["summary"]
    phase_ref = out["phase_ref"]
    labels = out["labels"]
    t = run.imu["t"]
    labelled = np.isfinite(phase_ref)
    # Split in time: the first train_fraction of the labelled samples train, a gap, the rest test.
    tl = t[labelled]
    t_split = tl[min(int(pc.train_fraction * tl.size), tl.size - 1)]
    del tl
    gap_ns = int(pc.train_gap_s * 1e9)
    train = labelled & (t < t_split)
    test = labelled & (t >= t_split + gap_ns)
    strides_train = np.unique(labels.stride_index[train]).size
    strides_test = np.unique(labels.stride_index[test]).size
    if strides_train < pc.min_train_strides or strides_test < 1:
        run.skip(
            f"self-trained phase model: {strides_train} training / {strides_test} test strides "
            f"(need >= {pc.min_train_strides} and >= 1)"
        )
        return None
    main_name = cfg.gait.features
    if FeatureSpec.parse(main_name).uses_ground and ground is None:
        run.notes.append(
            f"phase model features {main_name!r} need depth; used 'imu' (no ground estimates)"
        )
        main_name = "imu"
    wanted = ["imu"] + (["imu+ground"] if ground is not None else [])
    if main_name not in wanted:
        wanted.append(main_name)
    report: dict[str, Any] = {
        "protocol": "honest: the first part of the walk trains, the rest (after a gap) tests",
        "regressor": "PhasorRegressor (least squares on the phasor, dissertation 7.2.2); "
        "tracked: the gait area's phase-locked loop on it",
        "train_until_s": float((t_split - t[0]) / 1e9),
        "test_from_s": float((t_split + gap_ns - t[0]) / 1e9),
        "train_strides": int(strides_train),
        "test_strides": int(strides_test),
        "train_samples": int(train.sum()),
        "test_samples": int(test.sum()),
        "by_features": {},
    }
    errors_hist: dict[str, np.ndarray] = {}
    main_phase = None
    # Heel-strike prediction is scored against the true strikes when the recording has them,
    # else against the FSR's; only strikes inside the test part count.
    truth = run.truth
    strikes = (
        np.asarray(truth.heel_strike_ns, dtype=np.int64)
        if truth is not None and truth.heel_strike_ns is not None
        else out.get("heel_strikes_ns")
    )
    t_test0 = t_split + gap_ns
    thinned: list[int] = []  # the thinning factor of each fit (1: all rows)
    for name in wanted:
        # Fitted with the gait area's phase-locked loop: `phase` is the raw regression (the
        # dissertation's estimate, also the gait.csv column), the tracked phase and cadence
        # give the next heel strike.
        fit = _thinned(
            partial(
                fit_phase_model, features=name, regressor=PhasorRegressor(), config=cfg.gait,
                tracker=TrackerConfig(),
            ),
            thinned,
        )  # fmt: skip
        entry: dict[str, Any] = {}
        try:
            model = fit([walk], [train])
            pred = predict_walk(model, walk)
            del model
            phase = pred["raw_phase"]
            entry["honest_pct"], e = _errors(phase_ref, phase, test)
            errors_hist[name] = e
            entry["honest_tracked_pct"] = _errors(phase_ref, pred["phase"], test)[0]
        except VdgaError as exc:
            report["by_features"][name] = f"not computed: {exc}"
            continue
        if strikes is not None and strikes.size:
            # The IMU stamps increase (the run sorts them): the test part is a tail, as views.
            sel = slice(int(np.searchsorted(t, t_test0, side="left")), None)
            hs = strikes[(strikes > t_test0 + 600_000_000) & (strikes <= t[-1])]
            if hs.size and t[sel].size > 1:
                pr = evaluate_strike_prediction(
                    t[sel], pred["phase"][sel], pred["cadence_hz"][sel], hs
                )
                entry["next_strike_error_ms"] = {f"{h:g}s_before": v for h, v in pr.items()}
        if name == main_name:
            main_phase = phase
        # Only the main phase column is kept: the thesis protocol's fit below is the stage's
        # memory peak.
        del pred, phase
        try:
            # The dissertation's protocol on the same walk (random 60/30 sample split).
            entry["thesis_pct"] = run_protocol(
                [walk], protocol="thesis", fit=fit, config=cfg.gait
            ).raw_errors.as_percent()
        except VdgaError as exc:
            entry["thesis_pct"] = f"not computed: {exc}"
        report["by_features"][name] = entry
    report["phase_column"] = main_name if main_phase is not None else None
    if max(thinned, default=1) > 1:
        report["training_rows_thinned_every"] = max(thinned)
        run.notes.append(
            f"self-trained phase model: training rows thinned evenly to at most "
            f"{MAX_TRAIN_ROWS} (every {max(thinned)}th) to bound memory"
        )
    summ["self_trained_model"] = report
    out["phase_errors"] = errors_hist
    return main_phase

"""Phase estimates of a run: a given model, or one trained on the first part of this walk.

Without ``--gait-model`` (and with phase labels from the FSR) the walk is split in time:
the first ``train_fraction`` of its labelled IMU samples train a phasor regression, then
``train_gap_s`` are left out, and the rest tests it. On a recording processed in segments
(longer than ``pipeline.segment_s``) the split is made in the first segment: it trains on
the first ``train_fraction`` of that segment, and the rest of the walk tests. That is the honest protocol within one
walk (contiguous blocks with a gap; no stride is in both sets), reported for the dissertation's
two feature sets (X_a: IMU; X_b: IMU + ground, when the recording has depth) beside the
dissertation's random 60/30 sample split on the same walk, which overstates accuracy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from vdga._errors import VdgaError

if TYPE_CHECKING:
    from collections.abc import Callable

    from vdga.pipeline._context import RunContext

__all__ = ["PhaseModels", "recording_walk"]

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


def recording_walk(name: str, data, ground, strikes):
    """One segment's gait data as the gait area's GaitWalk (labelled from our strikes).

    Its arrays are the segment's (views, no copies); ``label_walk(walk, config.gait)``
    gives the stage's phase labels, cached in the walk so the phase model reuses them.
    """
    from vdga.gait import GaitWalk

    imu, fsr = data.imu, data.fsr
    empty_t, empty_v = np.zeros(0, np.int64), np.zeros(0)
    return GaitWalk(
        name=name,
        stamp_ns=imu["t"],
        gyro_rad_s=imu["gyro"],
        accel_m_s2=imu["accel"],
        quat_xyzw=imu["quat"],
        fsr_stamp_ns=fsr["t"] if fsr is not None else empty_t,
        fsr_v=fsr["v"] if fsr is not None else empty_v,
        ground=ground,
        heel_strike_ns=strikes,
    )


class ErrorColumn:
    """Wrapped phase errors of some rows, gathered a segment at a time into a file, and
    summarised at the end: what ``evaluate_phase`` gives on the whole walk's rows (the same
    errors in the same order), without the walk's reference and estimate in memory."""

    def __init__(self, store: Callable[[str, dict], Any], name: str) -> None:
        self._new_store = store  # store(name, spec): a column file of the run
        self.name = name
        self.store = None
        self.n_missing = 0

    def add(self, phase_true: np.ndarray, phase_pred: np.ndarray) -> None:
        """Add rows: the reference ``phase_true`` and the estimate ``phase_pred`` (n,),
        cycles; rows without a reference are ignored, rows without an estimate counted in
        ``n_missing``."""
        from vdga.gait import wrap_phase_error

        labelled = np.isfinite(phase_true)
        both = labelled & np.isfinite(phase_pred)
        self.n_missing += int((labelled & ~both).sum())
        if self.store is None:
            self.store = self._new_store(self.name, {"e": (np.float64, ())})
        self.store.extend(e=wrap_phase_error(phase_pred[both], phase_true[both]))

    def result(self) -> tuple[dict, np.ndarray]:
        """``(PhaseErrors.as_percent(), wrapped errors (n,))``; InputError without rows."""
        from vdga.gait import PhaseErrors

        e = self.store.column("e") if self.store is not None else np.zeros(0)
        return PhaseErrors.from_wrapped(e, self.n_missing).as_percent(), e


def _thinned(fit, factors: list[int]):
    """``fit(walks, rows)`` with each walk's training rows thinned to MAX_TRAIN_ROWS."""

    def thinned_fit(walks, rows=None):
        if rows is not None:
            pairs = [thin_rows(r) for r in rows]
            rows = [r for r, _ in pairs]
            factors.extend(k for _, k in pairs)
        return fit(walks, rows)

    return thinned_fit


class PhaseModels:
    """The phase models of a run's gait stage: fitted (or loaded) at the first segment with
    (labelled) IMU rows of its own, predicting every segment's own rows with their trackers
    carried over, scored at the end from the column files (per model K: ``pred_K`` with its rows' stamps, tracked phase and
    cadence; its wrapped errors against the labels in ``err_raw_K`` / ``err_tracked_K``)."""

    def __init__(self, ctx: RunContext, stage) -> None:
        self.run = run = ctx
        self.stage = stage
        self.models: list = []  # (name, PhaseModel, PhaseTracker or None)
        self.mode = "none"
        self.report: dict[str, Any] = {}
        self.main: int | None = None
        self.errors: dict[tuple[str, int], ErrorColumn] = {}
        self.pred: dict[int, Any] = {}  # model index -> SpillColumns (t, phase, cadence)
        self._started = False
        if run.imu is None:
            return
        if run.model_path is not None:
            from vdga.gait import load_model

            model = load_model(run.model_path)
            if model.features.uses_ground and not (run.has_depth and run.frames.n >= 2):
                run.report.skip(
                    f"phase estimate: model {run.model_path.name} needs ground features "
                    "and the recording has no ground estimates"
                )
                return
            self.mode = "given"
            self._given = model
        elif not stage.labelling:
            run.report.skip("phase estimate: no --gait-model and no phase labels to train one")
        else:
            self.mode = "self"

    # -- first segment: fit ------------------------------------------------------------------

    def _start(self, data, walk, labels, core: slice) -> None:
        """Load or fit the models, at the first segment with IMU rows of its own (with
        labelled ones, for a self-trained model)."""
        from vdga.gait import PhaseTracker, warn_if_rate_differs

        self._started = True
        # The trackers' time origin: the run's first IMU row (the whole walk's).
        self.t0_ns = int(self.run.imu.read(0, 1)["t"][0])
        if self.mode == "given":
            model = self._given
            del self._given
            warn_if_rate_differs(model, walk)
            tr = PhaseTracker(model.tracker) if model.tracker is not None else None
            self.models = [(model.features.name, model, tr)]
            self.main = 0
            return
        if self.mode == "self":
            self._fit(data, walk, labels, core)

    def _fit(self, data, walk, labels, core: slice) -> None:
        from functools import partial

        from vdga.gait import (
            FeatureSpec,
            PhaseTracker,
            PhasorRegressor,
            TrackerConfig,
            fit_phase_model,
            run_protocol,
        )

        run = self.run
        cfg = run.config
        pc = cfg.pipeline
        t = walk.stamp_ns
        phase_ref = labels.phase
        labelled = np.isfinite(phase_ref)
        # Split in time: the first train_fraction of the labelled samples (of the first
        # segment's own rows) train, a gap, the rest of the walk tests.
        tl = t[core][labelled[core]]
        t_split = tl[min(int(pc.train_fraction * tl.size), tl.size - 1)]
        del tl
        gap_ns = int(pc.train_gap_s * 1e9)
        train = labelled & (t < t_split)
        self.t_split, self.gap_ns = int(t_split), gap_ns
        self._test_strides = np.zeros(labels.stride_ok.size, bool)
        self._n_test = 0
        strides_train = np.unique(labels.stride_index[train]).size
        test0 = labelled & (t >= t_split + gap_ns)
        test0[: core.start] = False
        test0[core.stop :] = False  # (the rows after the core are the next segment's)
        strides_test = np.unique(labels.stride_index[test0]).size
        del test0
        seg = data.seg
        if strides_train < pc.min_train_strides or (seg.whole and strides_test < 1):
            self.mode = "none"
            run.report.skip(
                f"self-trained phase model: {strides_train} training / {strides_test} test "
                f"strides (need >= {pc.min_train_strides} and >= 1)"
            )
            return
        ground = walk.ground
        main_name = cfg.gait.features
        if FeatureSpec.parse(main_name).uses_ground and ground is None:
            run.report.note(
                f"phase model features {main_name!r} need depth; used 'imu' (no ground estimates)"
            )
            main_name = "imu"
        wanted = ["imu"] + (["imu+ground"] if ground is not None else [])
        if main_name not in wanted:
            wanted.append(main_name)
        self.main_name = main_name
        self.report = {
            "protocol": "honest: the first part of the walk trains, the rest (after a gap) tests",
            "regressor": "PhasorRegressor (least squares on the phasor, dissertation 7.2.2); "
            "tracked: the gait area's phase-locked loop on it",
            "train_until_s": float((t_split - t[0]) / 1e9),
            "test_from_s": float((t_split + gap_ns - t[0]) / 1e9),
            "train_strides": int(strides_train),
            "test_strides": 0,
            "train_samples": int(train.sum()),
            "test_samples": 0,
            "by_features": {},
        }
        if not seg.whole:
            self.report["trained_on"] = (
                f"segment {seg.index + 1} of {seg.count} (pipeline.segment_s)"
            )
        self.wanted = wanted
        self.thesis: dict[str, Any] = {}
        self.thinned: list[int] = []  # the thinning factor of each fit (1: all rows)
        for name in wanted:
            # Fitted with the gait area's phase-locked loop: `phase` is the raw regression
            # (the dissertation's estimate, also the gait.csv column), the tracked phase and
            # cadence give the next heel strike.
            fit = _thinned(
                partial(
                    fit_phase_model, features=name, regressor=PhasorRegressor(),
                    config=cfg.gait, tracker=TrackerConfig(),
                ),
                self.thinned,
            )  # fmt: skip
            try:
                model = fit([walk], [train])
            except VdgaError as exc:
                self.report["by_features"][name] = f"not computed: {exc}"
                continue
            try:
                # The dissertation's protocol on the same walk (random 60/30 sample split;
                # on a walk in segments, the first segment).
                self.thesis[name] = run_protocol(
                    [walk], protocol="thesis", fit=fit, config=cfg.gait
                ).raw_errors.as_percent()
            except VdgaError as exc:
                self.thesis[name] = f"not computed: {exc}"
            if name == main_name:
                self.main = len(self.models)
            self.models.append((name, model, PhaseTracker(model.tracker)))
        if self.main is None and self.models and self.models[0][0] == "imu":
            # The ground estimates exist but none is usable (every depth frame zero or NaN):
            # gait.csv's phase was empty while the IMU-only model was fitted and scored.
            why = str(self.report["by_features"].get(main_name, "no ground estimates"))
            run.report.note(
                f"phase model on {main_name!r} could not be fitted (no usable ground estimate: "
                f"{why.removeprefix('not computed: ')}); gait.csv phase from the 'imu' model"
            )
            self.main_name, self.main = "imu", 0

    # -- every segment -----------------------------------------------------------------------

    def segment(self, data, walk, labels, core: slice) -> np.ndarray | None:
        """Predict the segment's own rows; returns gait.csv's phase (None before the models
        exist). The tracked phase and cadence of model K go to its column file ``pred_K``
        (for the next-strike scores), the errors against the labels are gathered here."""
        from vdga.gait import predict_rows

        ref = labels.phase[core] if labels is not None else None
        if not self._started and self.mode != "none":
            ready = core.stop > core.start and (
                self.mode == "given" or (ref is not None and np.isfinite(ref).any())
            )
            if not ready:
                return None
            self._start(data, walk, labels, core)
        if self.mode == "self" and ref is not None:
            t = walk.stamp_ns[core]
            test = np.isfinite(ref) & (t >= self.t_split + self.gap_ns)
            self._test_strides[labels.stride_index[core][test]] = True
            self._n_test += int(test.sum())
        csv_phase = None
        for k, (_, model, tracker) in enumerate(self.models):
            if model.features.uses_ground and walk.ground is None:
                # A segment without depth frames (the camera dropped out): no estimate from
                # a model on ground features; its tracker waits for the next rows it has.
                n = core.stop - core.start
                pred = dict.fromkeys(("raw_phase", "phase", "cadence_hz"), np.full(n, np.nan))
            else:
                pred = predict_rows(model, walk, core, tracker=tracker, t0_ns=self.t0_ns)
            if k not in self.pred:
                self.pred[k] = self.run.store(
                    f"pred_{k}", {"t": (np.int64, ()), "phase": (np.float64, ()),
                                  "cadence": (np.float64, ())},
                )  # fmt: skip
            self.pred[k].extend(t=walk.stamp_ns[core], phase=pred["phase"],
                                cadence=pred["cadence_hz"])  # fmt: skip
            if self.mode == "given":
                if ref is not None:
                    self._errors(("tracked", k)).add(ref, pred["phase"])
            elif ref is not None:
                self._errors(("raw", k)).add(ref[test], pred["raw_phase"][test])
                self._errors(("tracked", k)).add(ref[test], pred["phase"][test])
            if k == self.main:
                # gait.csv: a given model's tracked phase, a self-trained one's raw phase.
                csv_phase = pred["phase" if self.mode == "given" else "raw_phase"]
        return csv_phase

    def _errors(self, key: tuple[str, int]) -> ErrorColumn:
        if key not in self.errors:
            self.errors[key] = ErrorColumn(self.run.store, f"err_{key[0]}_{key[1]}")
        return self.errors[key]

    # -- the end: scores ---------------------------------------------------------------------

    def finish(self, out: dict[str, Any]) -> None:
        if self.mode == "self" and not self._started:
            self.run.report.skip("phase estimate: no --gait-model and no phase labels to train one")
        elif self.mode == "given" and self.models:
            self._finish_given(out)
        elif self.mode == "self":
            self._finish_self(out)

    def _finish_given(self, out: dict[str, Any]) -> None:
        summ = out["summary"]
        name = self.models[0][0]
        info: dict[str, Any] = {"source": str(self.run.model_path), "features": name}
        if self.stage.labelled_rows:
            try:
                info["vs_labels_pct"], e = self._errors(("tracked", 0)).result()
                out["phase_errors"] = {name: e}
            except VdgaError as exc:
                info["vs_labels_pct"] = f"not computed: {exc}"
        summ["phase_model"] = info

    def _finish_self(self, out: dict[str, Any]) -> None:
        from vdga.gait import evaluate_strike_prediction

        run = self.run
        summ = out["summary"]
        report = self.report
        pc = run.config.pipeline
        t_test0 = self.t_split + self.gap_ns
        report["test_strides"] = int(self._test_strides.sum())
        report["test_samples"] = self._n_test
        if report["test_strides"] < 1:
            # Only on a run in segments (one segment checks this before fitting): the model
            # exists and gait.csv has its phase, but nothing is left to test it on.
            why = "not computed: no test stride after the training part (pipeline.train_fraction)"
            report["by_features"] = {n: report["by_features"].get(n, why) for n in self.wanted}
            report["phase_column"] = self.main_name if self.main is not None else None
            summ["self_trained_model"] = report
            run.report.skip(
                f"self-trained phase model: {report['train_strides']} training / 0 test "
                f"strides (need >= {pc.min_train_strides} and >= 1): not evaluated"
            )
            return
        # Heel-strike prediction is scored against the true strikes when the recording has
        # them, else against the FSR's; only strikes inside the test part count.
        stage = self.stage
        strikes = stage.truth_strikes() if stage.has_truth_strikes else stage.strikes
        errors_hist: dict[str, np.ndarray] = {}
        main_ok = False
        by = report["by_features"]
        fitted = {name: k for k, (name, _, _) in enumerate(self.models)}
        for name in self.wanted:
            if name not in fitted:
                continue  # its fit failed: "not computed" is in the report already
            k = fitted[name]
            entry: dict[str, Any] = {}
            try:
                entry["honest_pct"], e = self._errors(("raw", k)).result()
                errors_hist[name] = e
                entry["honest_tracked_pct"] = self._errors(("tracked", k)).result()[0]
            except VdgaError as exc:
                by[name] = f"not computed: {exc}"
                continue
            if strikes is not None and strikes.size:
                # The IMU stamps increase (the run sorts them): the test part is a tail.
                st = self.pred[k]
                sel = st.searchsorted("t", t_test0)
                t_end = int(st.last("t")) if st.n else t_test0
                hs = strikes[(strikes > t_test0 + 600_000_000) & (strikes <= t_end)]
                if hs.size and st.n - sel > 1:
                    tail = st.read(sel, st.n)
                    pr = evaluate_strike_prediction(tail["t"], tail["phase"], tail["cadence"], hs)
                    del tail
                    entry["next_strike_error_ms"] = {f"{h:g}s_before": v for h, v in pr.items()}
            entry["thesis_pct"] = self.thesis[name]
            by[name] = entry
            main_ok |= name == self.main_name
        # The feature sets in the order they were tried.
        report["by_features"] = {n: by[n] for n in self.wanted if n in by}
        report["phase_column"] = self.main_name if main_ok else None
        if max(self.thinned, default=1) > 1:
            report["training_rows_thinned_every"] = max(self.thinned)
            run.report.note(
                f"self-trained phase model: training rows thinned evenly to at most "
                f"{MAX_TRAIN_ROWS} (every {max(self.thinned)}th) to bound memory"
            )
        summ["self_trained_model"] = report
        out["phase_errors"] = errors_hist

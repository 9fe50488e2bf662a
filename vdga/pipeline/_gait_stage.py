"""The gait part of a run: heel strikes, phase labels, a phase model, gait.csv.

Rows of gait.csv are the IMU samples; a recording without IMU but with an FSR gets one row per
FSR sample instead (voltage, strikes and reference phase still mean something there).

The stage works a time segment at a time (:mod:`vdga.pipeline._segments`):

- the prelude, at the first segment: heel strikes over the whole FSR, a segment at a time
  with the same threshold (an ``"auto"`` threshold is resolved on the whole signal); the
  stride statistics (they depend on the strikes only). It runs at the first segment, after
  the ground stages' first segment, so that what it cannot do is reported in the order of a
  whole-walk run (ground first, then gait);
- :meth:`GaitStage.segment`: the segment's own rows: phase labels, the phase model (given;
  or, at the first segment with labelled IMU rows, trained on its first part, see
  :mod:`vdga.pipeline._phase_model`), its prediction with the tracker carried over from the
  previous segment, gait.csv rows, the result and error columns (to files) and the figures'
  profiles;
- :meth:`GaitStage.finish`: the whole walk's statistics, from the result columns read back
  one or two at a time.

A recording up to ``pipeline.segment_s`` long is one segment: then every step is what it is
on the whole walk.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from vdga._errors import InputError, VdgaError
from vdga.conventions import GAIT_COLUMNS, NS_PER_S
from vdga.pipeline._outputs import CsvTable
from vdga.pipeline._segments import core_mask

if TYPE_CHECKING:
    from vdga.pipeline._context import RunContext
    from vdga.pipeline._segments import SegmentData

__all__ = ["GaitStage", "PhaseProfile"]

#: Rows per block when gait.csv is formatted.
_CSV_BLOCK = 8192


def _fmt(x: float, digits: int) -> str:
    return "" if x != x else f"{x:.{digits}f}"


class PhaseProfile:
    """Mean and std of a signal in equal bins of the gait cycle, accumulated piece by piece
    (the across-the-cycle figures of a walk read a segment at a time).

    Parameters
    ----------
    bins : int
    """

    def __init__(self, bins: int) -> None:
        self.bins = int(bins)
        self._cnt = np.zeros(self.bins)
        self._s1 = np.zeros(self.bins)
        self._s2 = np.zeros(self.bins)

    def add(self, phase: np.ndarray, values: np.ndarray) -> PhaseProfile:
        """Add samples: ``phase`` (N,) in cycles [0, 1) (NaN: not counted), ``values`` (N,)."""
        ok = np.isfinite(phase) & np.isfinite(values)
        k = np.minimum((phase[ok] * self.bins).astype(int), self.bins - 1)
        v = values[ok]
        self._cnt += np.bincount(k, minlength=self.bins)
        self._s1 += np.bincount(k, weights=v, minlength=self.bins)
        self._s2 += np.bincount(k, weights=v * v, minlength=self.bins)
        return self

    @property
    def n(self) -> int:
        return int(self._cnt.sum())

    def result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``centre_pct`` (bins,) bin centres in % of the cycle; ``mean``, ``std`` (bins,),
        NaN for empty bins."""
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = self._s1 / self._cnt
            std = np.sqrt(np.maximum(self._s2 / self._cnt - mean**2, 0.0))
        centre = (np.arange(self.bins) + 0.5) * 100.0 / self.bins
        return centre, mean, std


def _nearest_rows(rows_t: np.ndarray, events_ns: np.ndarray) -> np.ndarray:
    """Index of the row nearest to each event (rows increasing); events outside are dropped."""
    if rows_t.size == 0 or events_ns.size == 0:
        return np.zeros(0, dtype=int)
    inside = (events_ns >= rows_t[0]) & (events_ns <= rows_t[-1])
    ev = events_ns[inside]
    j = np.clip(np.searchsorted(rows_t, ev), 1, max(rows_t.size - 1, 1))
    left = rows_t[j - 1]
    right = rows_t[np.minimum(j, rows_t.size - 1)]
    return np.where(ev - left <= right - ev, j - 1, np.minimum(j, rows_t.size - 1))


def ground_series(frames: dict | None, timeshift_cam_imu_s: float):
    """Per-frame ground estimates (a segment's frame columns) as the gait features'
    GroundSeries (IMU clock); None with fewer than 2 frames."""
    from vdga.gait import GroundSeries

    if frames is None or frames["stamp_ns"].size < 2:
        return None
    t = frames["stamp_ns"]
    # Frames whose stamp is above every earlier one (stamps that go back are dropped, also
    # several in a row).
    keep = np.concatenate([[True], t[1:] > np.maximum.accumulate(t)[:-1]])
    # Usually every frame is kept: then the series are the segment's columns, not copies.
    sel = slice(None) if keep.all() else keep
    return GroundSeries.from_camera_stamps(
        t[sel],
        frames["normal_c"][sel],
        frames["height_m"][sel],
        timeshift_cam_imu_s=timeshift_cam_imu_s,
        normal_w=frames["normal_w"][sel],
    )


class GaitStage:
    """The gait stage of one run (see the module docstring).

    Attributes
    ----------
    strikes : ndarray (M,) int64 or None
        Heel strikes (FSR clock), after the first segment.
    series_ : dict or None
        The last segment's own rows for Rerun: ``phase_t``, ``phase_ref``, ``phase_est``.
    frame_phase : SpillColumns or None
        The reference phase at each depth frame (Figure 28).
    labelled_rows : int
        Rows of gait.csv with a reference phase so far.
    has_truth_strikes : bool
        Whether the recording has the simulator's heel strikes (:meth:`truth_strikes`).
    result_ : dict
        After :meth:`finish`: ``summary`` (the section), ``heel_strikes_ns``, ``profiles``
        (Figures 26-27) and ``phase_errors`` (Figure 29).
    """

    section: ClassVar[str | None] = "gait"
    #: Its CSV file while open (None before begin(): close() is safe after a failed run).
    _table: CsvTable | None = None

    def begin(self, ctx: RunContext) -> None:
        self.ctx = ctx
        self._started = False
        self.result_: dict[str, Any] = {}
        self.summary: dict[str, Any] = {}
        self.strikes: np.ndarray | None = None
        self.series_: dict | None = None
        self.rows: str | None = None
        self.model = None  # vdga.pipeline._phase_model.PhaseModels
        self.labelled_rows = 0
        self._n_rows = 0
        self._table: CsvTable | None = None
        self.frame_phase = None  # SpillColumns of the per-frame reference phase
        bins = ctx.config.pipeline.phase_bins
        self.profiles: dict[str, PhaseProfile] = {}
        self._bins = bins
        self._stride_stats = None  # median/mean/std of the accepted strides, s
        self._truth_strikes: list[np.ndarray] = []
        self.has_truth_strikes = False
        self.truth_errors = None  # ErrorColumn: the labels against the simulator's phase

    # -- before the segments -----------------------------------------------------------------

    def _prelude(self) -> None:
        """Heel strikes, stride statistics, and which rows gait.csv has."""
        from vdga.gait import label_phase

        run = self.ctx
        report = run.report
        cfg = run.config.gait
        summ = self.summary
        if run.fsr is not None:
            try:
                strikes, det = self._detect()
            except InputError as exc:
                report.skip(f"heel strikes: {exc}")
            else:
                self.strikes = strikes
                summ["fsr_threshold_v"] = float(det["threshold_v"])
                summ["heel_strikes"] = int(strikes.size)
                summ["heel_strikes_rejected"] = int(det["rejected"])
                if strikes.size < 2:
                    report.skip("phase labels: fewer than 2 heel strikes")
        else:
            self._reference_strikes()
        if (self.strikes is None or self.strikes.size < 2) and run.imu is not None:
            self._imu_fallback()
        if run.imu is not None:
            self.rows = "imu"
        elif run.fsr is not None:
            self.rows = "fsr"
            report.note("gait.csv has one row per FSR sample (no IMU in the recording)")
        else:
            report.skip("gait.csv: no IMU and no FSR")
            return
        summ["rows"] = self.rows
        if self.labelling:
            # The strides (and which are accepted) depend on the strikes only.
            lab = label_phase(
                np.zeros(0, np.int64),
                self.strikes,
                min_stride_s=cfg.min_stride_s,
                max_stride_s=cfg.max_stride_s,
                max_stride_ratio=cfg.max_stride_ratio,
            )
            self.n_strides = int(lab.stride_ok.size)
            stride_s = lab.stride_s[lab.stride_ok]
            summ["strides"] = self.n_strides
            summ["strides_excluded"] = int(lab.n_excluded)
            self._summ_labels_at = len(summ)
            if stride_s.size:
                self._stride_stats = {
                    "median": float(np.median(stride_s)),
                    "mean": float(stride_s.mean()),
                    "std": float(stride_s.std()),
                }
        from vdga.pipeline._phase_model import PhaseModels

        self.model = PhaseModels(run, self)
        self._table = CsvTable(run.work / "gait.csv", GAIT_COLUMNS)

    def _imu_fallback(self) -> None:
        """Heel strikes from the shank IMU when the FSR is missing or gives none (dead, flat):
        ``vdga.gait.ImuHeelStrikeDetector`` (docs/gait.md), said in the summary and notes."""
        from vdga.gait import ImuHeelStrikeDetector

        run = self.ctx
        imu = run.imu.read(0, run.imu.n, ["t", "gyro", "accel"])
        try:
            det = ImuHeelStrikeDetector().detect(imu["t"], imu["gyro"], imu["accel"])
        except InputError as exc:
            run.report.skip(f"heel strikes from the IMU: {exc}")
            return
        if det.heel_strikes_ns_.size < 2:
            return
        self.strikes = det.heel_strikes_ns_
        self.summary["heel_strikes"] = int(self.strikes.size)
        self.summary["heel_strike_source"] = "imu_fallback"
        run.report.note(
            f"heel strikes from the shank IMU (no usable FSR): {self.strikes.size} strikes"
        )

    def _reference_strikes(self) -> None:
        """Without an FSR: a data set's reference heel strikes (``/events/heel_strike``,
        e.g. hand-checked events of a converted recording) as the strikes, when present."""
        from vdga.datasets import EVENT_HEEL_STRIKE_TOPIC, read_heel_strike_events
        from vdga.io import open_recording

        run = self.ctx
        with open_recording(run.recording, topics=run.config.topics) as rec:
            events = read_heel_strike_events(rec)
        if events is None:
            run.report.skip("phase labels and heel strikes: no FSR")
            return
        self.strikes = events
        self.summary["heel_strikes"] = int(events.size)
        self.summary["heel_strike_source"] = EVENT_HEEL_STRIKE_TOPIC
        run.report.note(f"heel strikes from {EVENT_HEEL_STRIKE_TOPIC} (no FSR)")
        if events.size < 2:
            run.report.skip("phase labels: fewer than 2 heel strikes")

    @property
    def labelling(self) -> bool:
        """Whether there are phase labels (at least 2 heel strikes)."""
        return self.strikes is not None and self.strikes.size >= 2

    def close(self) -> None:
        """Close gait.csv (idempotent; the run calls it also when it fails)."""
        if self._table is not None:
            self._table.close()
            self._table = None

    def _detect(self) -> tuple[np.ndarray, dict]:
        """Heel strikes over the whole FSR: one detection per segment (its margins included,
        its own strikes kept) with the whole signal's threshold (a one-segment run: one
        detection on the whole signal)."""
        from vdga.gait import HeelStrikeDetector, parse_fsr_threshold

        run = self.ctx
        cfg = run.config.gait
        fsr = run.fsr
        kw = {"hysteresis_v": cfg.fsr_hysteresis_v, "refractory_s": cfg.refractory_s}
        auto = parse_fsr_threshold(cfg.fsr_threshold) == "auto"
        # Only "auto" needs the whole signal (its percentiles).
        thr, hyst = HeelStrikeDetector(threshold_v=cfg.fsr_threshold, **kw).resolve_threshold(
            fsr.column("v") if auto else np.zeros(0)
        )
        kw["hysteresis_v"] = hyst
        parts, rejected = [], 0
        for seg, ((lo, hi), _) in zip(run.segments, run.ranges["fsr"], strict=True):
            if hi - lo < 2 and not seg.whole:
                continue
            b = fsr.read(lo, hi)
            det = HeelStrikeDetector(threshold_v=thr, **kw).detect(b["t"], b["v"])
            parts.append(det.heel_strikes_ns_[core_mask(det.heel_strikes_ns_, seg)])
            rejected += int(core_mask(det.rejected_ns_, seg).sum())
        strikes = np.concatenate(parts) if parts else np.zeros(0, np.int64)
        return strikes, {"threshold_v": thr, "rejected": rejected}

    # -- one segment ---------------------------------------------------------------------------

    def segment(self, data: SegmentData) -> None:
        """Labels, phase estimate, gait.csv rows and result columns of one segment (at the
        first one, the prelude first)."""
        if not self._started:
            self._started = True
            with self.ctx.report.timed("gait"):
                self._prelude()
        with self.ctx.report.timed("gait"):
            self._segment(data)

    def _segment(self, data: SegmentData) -> None:
        from vdga.gait import label_phase, label_walk
        from vdga.pipeline._phase_model import ErrorColumn, recording_walk

        run = self.ctx
        cfg = run.config.gait
        self.series_ = None
        if self.rows is None:
            return
        src = data.imu if self.rows == "imu" else data.fsr
        core = data.imu_core if self.rows == "imu" else data.fsr_core
        if src is None:
            return
        rows_all = src["t"]
        rt = rows_all[core]
        walk = None
        if self.rows == "imu":
            ground = (
                ground_series(data.frames, run.timeshift_cam_imu_s)
                if data.frames is not None
                else None
            )
            walk = recording_walk(run.recording.name, data, ground, self.strikes)
        phase_ref_all = np.full(rows_all.shape, np.nan)
        labels = None
        if self.labelling:
            # The same labels either way (label_walk labels the walk's IMU stamps from its
            # heel_strike_ns with these settings).
            labels = (
                label_walk(walk, cfg)[1]
                if walk is not None
                else label_phase(
                    rows_all,
                    self.strikes,
                    min_stride_s=cfg.min_stride_s,
                    max_stride_s=cfg.max_stride_s,
                    max_stride_ratio=cfg.max_stride_ratio,
                )
            )
            phase_ref_all = labels.phase
            self._frame_phase(data)
        phase_ref = phase_ref_all[core]
        self.labelled_rows += int(np.isfinite(phase_ref).sum())
        self._n_rows += int(rt.size)
        truth_ref = self._truth(data, rt)
        if truth_ref is not None:
            if self.truth_errors is None:
                self.truth_errors = ErrorColumn(run.store, "err_truth_labels")
            self.truth_errors.add(truth_ref, phase_ref)
        phase_est = None
        if walk is not None and self.model is not None:
            phase_est = self.model.segment(data, walk, labels, core)
        fsr = data.fsr
        # The heel FSR's voltage at the segment's own rows (NaN outside it or without FSR).
        voltage = (
            np.interp(rt, fsr["t"], fsr["v"], left=np.nan, right=np.nan)
            if fsr is not None and fsr["t"].size
            else None
        )
        self._write_rows(rows_all, core, phase_ref, phase_est, voltage)
        self._profiles(src, core, phase_ref, voltage)
        self.series_ = {"phase_t": rt, "phase_ref": phase_ref, "phase_est": phase_est}

    def _frame_phase(self, data: SegmentData) -> None:
        """The reference phase at the segment's own depth frames (Figure 28)."""
        from vdga.gait import label_phase

        run = self.ctx
        cfg = run.config.gait
        if data.frames is None:
            return
        fr_t = data.frames["stamp_ns"][data.frames_core]
        if self.frame_phase is None:
            self.frame_phase = run.store("frame_phase", {"phase": (np.float64, ())})
        self.frame_phase.extend(
            phase=label_phase(
                fr_t + run.shift_ns,
                self.strikes,
                min_stride_s=cfg.min_stride_s,
                max_stride_s=cfg.max_stride_s,
                max_stride_ratio=cfg.max_stride_ratio,
            ).phase
        )

    def _truth(self, data: SegmentData, rt: np.ndarray) -> np.ndarray | None:
        """The simulator's phase at the segment's own rows (NaN where no truth sample lies
        within 5 ms), and its true heel strikes collected."""
        truth = data.truth
        if truth is None:
            return None
        seg = data.seg
        if truth.heel_strike_ns is not None:
            self.has_truth_strikes = True
            hs = np.asarray(truth.heel_strike_ns, dtype=np.int64)
            self._truth_strikes.append(hs[core_mask(hs, seg)])
        if truth.gait_phase is None or not self.labelling:
            return None
        t_true, ph_true = truth.gait_phase
        t_true = np.asarray(t_true, dtype=np.int64)
        ph_true = np.asarray(ph_true, dtype=float)
        ref = np.full(rt.shape, np.nan)
        if t_true.size == 0:
            return ref
        for i in range(0, rt.size, _CSV_BLOCK):  # block by block: bounded temporaries
            r = rt[i : i + _CSV_BLOCK]
            j = np.clip(np.searchsorted(t_true, r), 0, t_true.size - 1)
            close = np.abs(t_true[j] - r) <= 5_000_000  # same sample within 5 ms
            ref[i : i + r.size] = np.where(close, ph_true[j], np.nan)
        return ref

    def _write_rows(
        self,
        rows_all: np.ndarray,
        core: slice,
        phase_ref: np.ndarray,
        phase_est: np.ndarray | None,
        voltage: np.ndarray | None,
    ) -> None:
        """gait.csv rows of the segment's own rows, block by block (strings of a whole walk's
        rows, ~25 MB per 10 minutes, are never held)."""
        run = self.ctx
        strikes = self.strikes
        c0, c1, _ = core.indices(rows_all.size)
        # The row nearest to each strike among the rows the segment read (its margins reach
        # past the strikes near its ends), flagged when it is one of its own.
        struck = _nearest_rows(rows_all, strikes) if strikes is not None else np.zeros(0, int)
        struck = struck[(struck >= c0) & (struck < c1)] - c0
        rt = rows_all[core]
        for i in range(0, rt.size, _CSV_BLOCK):
            sl = slice(i, i + _CSV_BLOCK)
            r = rt[sl]
            # t on the camera clock (IMU and FSR stamps are shifted back by the timeshift).
            t_s = (r - run.shift_ns - run.t0_ns) / NS_PER_S
            v_b = voltage[sl] if voltage is not None else np.full(r.shape, np.nan)
            flag = np.zeros(r.shape, dtype=np.int8)
            flag[struck[(struck >= i) & (struck < i + r.size)] - i] = 1
            est = phase_est[sl] if phase_est is not None else np.full(r.shape, np.nan)
            self._table.add_many(
                [
                    (_fmt(a, 6), int(s), _fmt(v, 4), int(h), _fmt(p, 5), _fmt(e, 5))
                    for a, s, v, h, p, e in zip(
                        t_s.tolist(), r.tolist(), v_b.tolist(), flag.tolist(),
                        phase_ref[sl].tolist(), est.tolist(),
                        strict=False,
                    )
                ]
            )  # fmt: skip

    def _profiles(
        self, src: dict, core: slice, phase_ref: np.ndarray, voltage: np.ndarray | None
    ) -> None:
        """The across-the-cycle profiles of Figures 26-27 (FSR voltage, gyro, accel)."""
        if not np.isfinite(phase_ref).any():
            return

        def add(name: str, values: np.ndarray) -> None:
            self.profiles.setdefault(name, PhaseProfile(self._bins)).add(phase_ref, values)

        if voltage is not None:
            add("voltage", voltage)
        if self.rows == "imu":
            for i, axis in enumerate("xyz"):
                add(f"gyro_{axis}", src["gyro"][core, i])
                add(f"accel_{axis}", src["accel"][core, i])

    # -- after the segments --------------------------------------------------------------------

    def finish(self) -> dict[str, Any]:
        """The ``gait`` section of summary.json (what the figures use: :attr:`result_`)."""
        with self.ctx.report.timed("gait"):
            self.result_ = self._finish()
        return self.result_.get("summary", {})

    def _finish(self) -> dict[str, Any]:
        from vdga.gait import evaluate_strike_timing

        self.close()
        summ = self.summary
        out: dict[str, Any] = {"summary": summ, "heel_strikes_ns": self.strikes}
        if self.rows is None:
            return out
        if self.labelling:
            # The keys in the order of the whole-walk stage's summary.
            items = list(summ.items())
            at = self._summ_labels_at
            extra = {"labelled_share": self.labelled_rows / self._n_rows if self._n_rows else 0.0}
            if self._stride_stats is not None:
                extra["stride_s"] = self._stride_stats
                extra["cadence_strides_per_min"] = 60.0 / self._stride_stats["median"]
            summ.clear()
            summ.update(items[:at] + list(extra.items()) + items[at:])
        if self.has_truth_strikes and self.strikes is not None:
            summ["heel_strike_timing_vs_truth_ms"] = evaluate_strike_timing(
                self.strikes, self.truth_strikes()
            )
        if self.truth_errors is not None:
            try:
                summ["phase_labels_vs_truth_pct"] = self.truth_errors.result()[0]
            except VdgaError:
                pass
        if self.model is not None:
            self.model.finish(out)
        out["profiles"] = self.profiles
        return out

    def truth_strikes(self) -> np.ndarray:
        """The simulator's heel strikes over the whole walk."""
        if not self._truth_strikes:
            return np.zeros(0, np.int64)
        return np.concatenate(self._truth_strikes)

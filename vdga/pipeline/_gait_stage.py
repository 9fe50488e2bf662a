"""The gait part of a run: heel strikes, phase labels, a phase model, gait.csv.

Rows of gait.csv are the IMU samples; a recording without IMU but with an FSR gets one row per
FSR sample instead (voltage, strikes and reference phase still mean something there).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from vdga._errors import InputError, VdgaError
from vdga.conventions import GAIT_COLUMNS, NS_PER_S
from vdga.pipeline._outputs import CsvTable

if TYPE_CHECKING:
    from vdga.pipeline._process import _Run

__all__ = ["run_gait"]

#: Rows per block when gait.csv is formatted.
_CSV_BLOCK = 8192


def _fmt(x: float, digits: int) -> str:
    return "" if x != x else f"{x:.{digits}f}"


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


def _ground_series(run: _Run):
    """Per-frame ground estimates as the gait features' GroundSeries (IMU clock)."""
    from vdga.gait import GroundSeries

    fr = run.frames.arrays()
    if fr["stamp_ns"].size < 2:
        return None
    t = fr["stamp_ns"]
    keep = np.concatenate([[True], np.diff(t) > 0])
    # Usually every frame is kept: then the series are the run's own columns, not copies.
    sel = slice(None) if keep.all() else keep
    return GroundSeries.from_camera_stamps(
        t[sel],
        fr["normal_c"][sel],
        fr["height_m"][sel],
        timeshift_cam_imu_s=run.mount.timeshift_cam_imu_s if run.mount else 0.0,
        normal_w=fr["normal_w"][sel],
    )


def run_gait(run: _Run) -> dict[str, Any]:
    """Gait stage of one run; returns arrays for the figures and the ``gait`` summary.

    Per-sample arrays are kept only where a later stage reads them (``phase_t``,
    ``phase_ref``, ``phase_est``, ``frame_phase``); the rest of gait.csv's columns are made
    block by block.
    """
    from vdga.gait import HeelStrikeDetector, label_phase, label_walk
    from vdga.pipeline._phase_model import recording_walk

    cfg = run.config.gait
    imu, fsr = run.imu, run.fsr
    out: dict[str, Any] = {"summary": {}}
    summ = out["summary"]
    strikes = None
    if fsr is not None:
        det = HeelStrikeDetector(
            threshold_v=cfg.fsr_threshold,
            hysteresis_v=cfg.fsr_hysteresis_v,
            refractory_s=cfg.refractory_s,
        )
        try:
            det.detect(fsr["t"], fsr["v"])
        except InputError as exc:
            run.skip(f"heel strikes: {exc}")
        else:
            strikes = det.heel_strikes_ns_
            summ["fsr_threshold_v"] = float(det.threshold_v_)
            summ["heel_strikes"] = int(strikes.size)
            summ["heel_strikes_rejected"] = int(det.n_rejected_)
            if strikes.size < 2:
                run.skip("phase labels: fewer than 2 heel strikes")
    else:
        run.skip("phase labels and heel strikes: no FSR")
    out["heel_strikes_ns"] = strikes
    if imu is not None:
        rows_t = imu["t"]
        summ["rows"] = "imu"
    elif fsr is not None:
        rows_t = fsr["t"]
        summ["rows"] = "fsr"
        run.notes.append("gait.csv has one row per FSR sample (no IMU in the recording)")
    else:
        run.skip("gait.csv: no IMU and no FSR")
        return out
    # The IMU rows as the gait area's walk: its labels (below) are the phase model's too.
    walk = (
        recording_walk(run, _ground_series(run) if run.frames.n else None, strikes)
        if imu is not None
        else None
    )
    # The reference phase at the rows, and at the depth frames (for Figure 28).
    phase_ref = np.full(rows_t.shape, np.nan)
    labels = None
    if strikes is not None and strikes.size >= 2:
        # The same labels either way (label_walk labels the walk's IMU stamps from its
        # heel_strike_ns with these settings).
        labels = (
            label_walk(walk, cfg)[1]
            if walk is not None
            else label_phase(
                rows_t,
                strikes,
                min_stride_s=cfg.min_stride_s,
                max_stride_s=cfg.max_stride_s,
                max_stride_ratio=cfg.max_stride_ratio,
            )
        )
        phase_ref = labels.phase
        stride_s = labels.stride_s[labels.stride_ok]
        summ["strides"] = int(labels.stride_ok.size)
        summ["strides_excluded"] = int(labels.n_excluded)
        summ["labelled_share"] = float(np.isfinite(phase_ref).mean())
        if stride_s.size:
            summ["stride_s"] = {
                "median": float(np.median(stride_s)),
                "mean": float(stride_s.mean()),
                "std": float(stride_s.std()),
            }
            summ["cadence_strides_per_min"] = float(60.0 / np.median(stride_s))
        fr_t = run.frames.arrays()["stamp_ns"]
        if fr_t.size:
            out["frame_phase"] = label_phase(
                fr_t + run.shift_ns,
                strikes,
                min_stride_s=cfg.min_stride_s,
                max_stride_s=cfg.max_stride_s,
                max_stride_ratio=cfg.max_stride_ratio,
            ).phase
    out["phase_t"] = rows_t
    out["phase_ref"] = phase_ref
    out["labels"] = labels
    _truth_gait(run, out, rows_t, strikes)

    phase_est = None
    if walk is not None:
        from vdga.pipeline._phase_model import estimate_phase

        phase_est = estimate_phase(run, out, walk)
    out["phase_est"] = phase_est
    # Only the phase model reads the labels (phase_ref is their phase).
    del out["labels"], labels, walk
    _write_gait_csv(run, rows_t, phase_ref, phase_est, strikes)
    return out


def fsr_voltage_at(run: _Run, rows_t: np.ndarray) -> np.ndarray:
    """Heel FSR voltage (V) interpolated at some rows' stamps; NaN outside it or without FSR."""
    fsr = run.fsr
    if fsr is None:
        return np.full(rows_t.shape, np.nan)
    return np.interp(rows_t, fsr["t"], fsr["v"], left=np.nan, right=np.nan)


def _write_gait_csv(
    run: _Run,
    rows_t: np.ndarray,
    phase_ref: np.ndarray,
    phase_est: np.ndarray | None,
    strikes: np.ndarray | None,
) -> None:
    """gait.csv, block by block: the voltage, strike flag and time columns are made per block
    (whole-walk arrays of them, and the strings of a whole walk's rows (~25 MB per 10
    minutes), would grow with the recording)."""
    struck = _nearest_rows(rows_t, strikes) if strikes is not None else np.zeros(0, dtype=int)
    with CsvTable(run.work / "gait.csv", GAIT_COLUMNS) as table:
        for i in range(0, rows_t.size, _CSV_BLOCK):
            sl = slice(i, i + _CSV_BLOCK)
            rt = rows_t[sl]
            # t on the camera clock (IMU and FSR stamps are shifted back by the timeshift).
            t_s = (rt - run.shift_ns - run.t0_ns) / NS_PER_S
            voltage = fsr_voltage_at(run, rt)
            flag = np.zeros(rt.shape, dtype=np.int8)
            flag[struck[(struck >= i) & (struck < i + rt.size)] - i] = 1
            est = phase_est[sl] if phase_est is not None else np.full(rt.shape, np.nan)
            table.add_many(
                [
                    (_fmt(a, 6), int(s), _fmt(v, 4), int(h), _fmt(p, 5), _fmt(e, 5))
                    for a, s, v, h, p, e in zip(
                        t_s.tolist(), rt.tolist(), voltage.tolist(), flag.tolist(),
                        phase_ref[sl].tolist(), est.tolist(),
                        strict=False,
                    )
                ]
            )  # fmt: skip


def _truth_gait(run: _Run, out: dict, rows_t: np.ndarray, strikes: np.ndarray | None) -> None:
    """Heel-strike timing and label error against the simulator's truth, when present."""
    from vdga.gait import evaluate_phase, evaluate_strike_timing

    truth = run.truth
    summ = out["summary"]
    if truth is None:
        return
    if truth.heel_strike_ns is not None and strikes is not None:
        summ["heel_strike_timing_vs_truth_ms"] = evaluate_strike_timing(
            strikes, np.asarray(truth.heel_strike_ns, dtype=np.int64)
        )
    if truth.gait_phase is not None and np.isfinite(out["phase_ref"]).any():
        t_true, ph_true = truth.gait_phase
        t_true = np.asarray(t_true, dtype=np.int64)
        ph_true = np.asarray(ph_true, dtype=float)
        ref = np.empty(rows_t.shape)
        for i in range(0, rows_t.size, _CSV_BLOCK):  # block by block: bounded temporaries
            rt = rows_t[i : i + _CSV_BLOCK]
            j = np.clip(np.searchsorted(t_true, rt), 0, max(t_true.size - 1, 0))
            close = np.abs(t_true[j] - rt) <= 5_000_000  # same sample within 5 ms
            ref[i : i + rt.size] = np.where(close, ph_true[j], np.nan)
        try:
            err, _ = evaluate_phase(ref, out["phase_ref"])
        except VdgaError:
            return
        summ["phase_labels_vs_truth_pct"] = err.as_percent()

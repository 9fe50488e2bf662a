"""The whole-walk stages of ``vdga process`` besides gait (:mod:`vdga.pipeline._gait_stage`).

In the order the orchestrator runs them on each segment:

- :class:`TiltStage`: the tilt correction of the segment's world normals (in place in the
  segment's arrays, written back to the per-frame columns); section ``tilt_correction``;
- :class:`GroundCsvStage`: ground.csv, the segment's own frames;
- :class:`TruthStage`: per-frame errors against the simulator's truth; at the end the
  ``ground`` section (inclinations, quality, ``vs_truth``) from the per-frame columns;
- :class:`SeriesStage`: the time series to Rerun (IMU, FSR, phase, inclinations).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from vdga._errors import InputError
from vdga.conventions import GROUND_COLUMNS, NS_PER_S, FrameStatus
from vdga.pipeline._outputs import CsvTable

if TYPE_CHECKING:
    from vdga.pipeline._context import RunContext
    from vdga.pipeline._gait_stage import GaitStage
    from vdga.pipeline._segments import SegmentData

__all__ = ["GroundCsvStage", "SeriesStage", "TiltStage", "TruthStage"]

#: Samples per block when a series is transformed or logged (bounded transient memory).
_SERIES_BLOCK = 8192
#: Rows per block when ground.csv is formatted (bounded transient memory).
_CSV_BLOCK = 8192


def _fmt(x: float, digits: int) -> str:
    """A float with fixed decimals; empty for NaN (CSV cells that are undefined)."""
    return "" if x != x else f"{x:.{digits}f}"


class TiltStage:
    """Remove the IMU fusion's slowly varying tilt bias from the world normals.

    :class:`vdga.geometry.OrientationCorrection` (the correction every command applies) fits
    R_delta(t) on each segment's IMU series with its margins (the whole series when the run
    is one segment; or causally), and offline smooths it with the gyro;
    R_WC_corr = R_delta^-1 R_WC, so n_W_corr = R_delta^-1 n_W. Applied after the pass, when
    the IMU series is complete; the gravity prior used during the pass and the .rrd's plane
    patches keep the uncorrected orientation. Every frame the segment read is corrected (the
    later stages and the gait features use them), its own ones are written back.
    """

    section: ClassVar[str | None] = "tilt_correction"

    def begin(self, ctx: RunContext) -> None:
        """Whether the correction runs (what it cannot do is said once)."""
        self.ctx = ctx
        pc = ctx.config.pipeline
        given_bias = pc.accel_bias_m_s2 is not None
        self._parts: list[dict] = []
        self._corrected: tuple[int, np.ndarray] | None = None
        self._on = False
        if not ctx.has_depth:
            return
        if pc.tilt_correction == "none":
            if given_bias:
                ctx.report.skip(
                    "accelerometer bias: given, but not used (pipeline.tilt_correction: none)"
                )
            return
        if ctx.imu is None or ctx.mount is None or ctx.frames.n == 0:
            ctx.report.skip(
                "tilt correction: needs the IMU, a mount and depth frames"
                + ("; the given accelerometer bias is not used" if given_bias else "")
            )
            return
        self._on = True

    def segment(self, data: SegmentData) -> None:
        # The previous segment's corrected normals are written back only now, once this
        # segment has read its frames: its margin must see the pass's normals.
        self._write_corrected()
        if data.frames is None or not self._on or data.imu is None or data.imu["t"].size < 2:
            return
        with self.ctx.report.timed("tilt_correction"):
            self._correct(data)

    def _correct(self, data: SegmentData) -> None:
        from vdga.geometry import OrientationCorrection

        ctx = self.ctx
        pc = ctx.config.pipeline
        seg, imu, report = data.seg, data.imu, ctx.report
        nw = data.frames["normal_w"]  # corrected in place
        ok = np.all(np.isfinite(nw), axis=1)
        try:
            # Offline only (a centred 20 s window): the gyro-aided smoother averages the
            # orientation's noise and what the tilt fit leaves (docs/ground.md).
            oc = OrientationCorrection(
                mode=pc.tilt_correction,
                smoothing=pc.orientation_smoothing and bool(ok.any()),
                accel_bias_m_s2=pc.accel_bias_m_s2,
            ).fit(imu["t"], imu["quat"], imu["accel"], imu["gyro"])
        except InputError as exc:
            report.segment_skip(seg, "tilt correction", str(exc))
            return
        if oc.smoothing_error_ is not None:
            report.segment_skip(seg, "orientation smoothing", str(oc.smoothing_error_))
        elif oc.smoothed_quat_ is None and np.isfinite(oc.smoothing_change_deg_):
            report.segment_skip(
                seg,
                "orientation smoothing",
                f"the gyro disagrees with the orientation (median change "
                f"{oc.smoothing_change_deg_:.1f} deg); tilt correction only",
            )
        if ok.any():
            nw[ok] = oc.correct_normals(data.frames["stamp_ns"][ok] + ctx.shift_ns, nw[ok])
        corr = oc.tilt_
        self._corrected = (data.frames_row0, nw[data.frames_core].copy())
        self._parts.append(
            {
                "samples": int(imu["t"].size),
                "smoothed": oc.smoothed_quat_ is not None,
                "tilt_rms_deg": float(corr.tilt_rms_deg_),
                "accel_bias_m_s2": np.asarray(corr.accel_bias_m_s2_, dtype=float),
                # The evidence (issue 14): the walk's mean tilt, its standard deviation and
                # whether the fit was applied.
                "evidence": {
                    "applied": bool(corr.applied_),
                    "estimate_deg": float(corr.tilt_estimate_deg_),
                    "sd_deg": float(corr.tilt_sd_deg_),
                    "spread_deg": float(corr.tilt_spread_deg_),
                },
            }
        )

    def _write_corrected(self) -> None:
        """The last corrected segment's own world normals into the per-frame columns."""
        if self._corrected is not None:
            row0, nw = self._corrected
            self.ctx.frames.write("normal_w", row0, nw)
            self._corrected = None

    def finish(self) -> dict[str, Any] | None:
        """The ``tilt_correction`` section (over the segments: the rms of their tilts, the
        sample-weighted mean of their bias estimates, and the estimates one by one)."""
        self._write_corrected()
        parts = self._parts
        if not parts:
            return None
        pc = self.ctx.config.pipeline
        w = np.array([p["samples"] for p in parts], dtype=float)
        rms = float(np.sqrt(np.sum(w * np.square([p["tilt_rms_deg"] for p in parts])) / w.sum()))
        bias = np.array([p["accel_bias_m_s2"] for p in parts])
        out = {
            "mode": pc.tilt_correction,
            "orientation_smoothing": all(p["smoothed"] for p in parts),
            "tilt_rms_deg": parts[0]["tilt_rms_deg"] if len(parts) == 1 else rms,
            "accel_bias_m_s2": (
                bias[0] if len(parts) == 1 else (w[:, None] * bias).sum(axis=0) / w.sum()
            ).tolist(),
            "accel_bias_source": "given" if pc.accel_bias_m_s2 is not None else "estimated",
        }
        ev = [p["evidence"] for p in parts]
        out["applied"] = any(e["applied"] for e in ev)
        out.update({k: ev[0][k] for k in ("estimate_deg", "sd_deg", "spread_deg")})
        if len(parts) > 1:
            out["evidence_by_segment"] = ev
            out["segments"] = len(parts)
            out["accel_bias_m_s2_by_segment"] = bias.tolist()
            out["tilt_rms_deg_by_segment"] = [p["tilt_rms_deg"] for p in parts]
        return out


class GroundCsvStage:
    """ground.csv: one row per depth frame (after the tilt correction), a segment at a time."""

    section: ClassVar[str | None] = None
    #: Its CSV file while open (None before begin(): close() is safe after a failed run).
    _table: CsvTable | None = None

    def begin(self, ctx: RunContext) -> None:
        self.ctx = ctx
        self._table = CsvTable(ctx.work / "ground.csv", GROUND_COLUMNS) if ctx.has_depth else None

    def segment(self, data: SegmentData) -> None:
        """The rows of the segment's own frames (formatted per column, in blocks)."""
        if data.frames is None or self._table is None:
            return
        from vdga.ground import inclinations_deg

        with self.ctx.report.timed("ground_csv"):
            fr = data.core("frames")
            status_names = np.array(FrameStatus.ALL, dtype=object)
            t0_ns = self.ctx.t0_ns

            def col(x: np.ndarray, d: int) -> list[str]:
                return [_fmt(v, d) for v in x.tolist()]

            for i in range(0, fr["stamp_ns"].size, _CSV_BLOCK):
                b = {k: v[i : i + _CSV_BLOCK] for k, v in fr.items()}
                n = b["normal_w"]
                ix, iy = inclinations_deg(n)
                names = status_names[b["status"].astype(int)]
                cols = [
                    col((b["stamp_ns"] - t0_ns) / NS_PER_S, 6), b["stamp_ns"].tolist(),
                    names.tolist(), col(n[:, 0], 6), col(n[:, 1], 6), col(n[:, 2], 6),
                    col(b["height_m"], 5), col(ix, 4), col(iy, 4), b["inliers"].tolist(),
                    col(b["inlier_ratio"], 4), col(b["ms"], 3),
                ]  # fmt: skip
                self._table.add_many(list(zip(*cols, strict=True)))

    def close(self) -> None:
        """Close ground.csv (idempotent; also when the run failed)."""
        if self._table is not None:
            self._table.close()
            self._table = None

    def finish(self) -> None:
        self.close()


class TruthStage:
    """The ground's statistics and, with the simulator's truth, its per-frame errors."""

    section: ClassVar[str | None] = "ground"

    def begin(self, ctx: RunContext) -> None:
        from vdga.pipeline._metrics import FrameErrors

        self.ctx = ctx
        self.errors = FrameErrors(ctx.store)

    def segment(self, data: SegmentData) -> None:
        with self.ctx.report.timed("metrics"):
            self.errors.add(data)

    def finish(self) -> dict[str, Any]:
        """The ``ground`` section, from the per-frame columns read back one or two at a time
        (after the tilt stage wrote its corrections)."""
        from vdga.pipeline._metrics import ground_metrics

        with self.ctx.report.timed("metrics"):
            return ground_metrics(self.ctx.frames if self.ctx.has_depth else None, self.errors)


class SeriesStage:
    """The segment's own rows of the time series to Rerun, in blocks (bounded transient
    memory in Rerun).

    Parameters
    ----------
    viz : Visualizer
    gait : GaitStage
        Gives the heel strikes and the segment's phase series (it runs before this stage).
    """

    section: ClassVar[str | None] = None

    def __init__(self, viz, gait: GaitStage) -> None:
        self.viz = viz
        self.gait = gait

    def begin(self, ctx: RunContext) -> None:
        self.ctx = ctx

    def segment(self, data: SegmentData) -> None:
        from vdga.ground import inclinations_deg

        ctx = self.ctx
        with ctx.report.timed("viz_series"):
            viz = self.viz
            blk = _SERIES_BLOCK

            def blocks(n: int):
                return [slice(i, min(i + blk, n)) for i in range(0, n, blk)]

            imu = data.core("imu") if ctx.imu is not None else None
            if imu is not None:
                for sl in blocks(len(imu["t"])):
                    viz.log_imu(imu["t"][sl], imu["gyro"][sl], imu["accel"][sl], imu["quat"][sl])
            fsr = data.core("fsr") if ctx.fsr is not None else None
            if fsr is not None:
                strikes = self.gait.strikes if data.seg.first else None
                for k, sl in enumerate(blocks(len(fsr["t"]))):
                    viz.log_fsr(fsr["t"][sl], fsr["v"][sl], strikes if k == 0 else None)
            g = self.gait.series_
            if g is not None and g.get("phase_t") is not None and g.get("phase_ref") is not None:
                est = g.get("phase_est")
                for sl in blocks(len(g["phase_t"])):
                    viz.log_phase(
                        g["phase_t"][sl], g["phase_ref"][sl], None if est is None else est[sl]
                    )
            if data.frames is not None:
                fr = data.core("frames")
                for sl in blocks(fr["stamp_ns"].size):
                    ix, iy = inclinations_deg(fr["normal_w"][sl])
                    viz.log_ground_series(fr["stamp_ns"][sl], ix, iy, fr["height_m"][sl])

    def finish(self) -> None:
        return None

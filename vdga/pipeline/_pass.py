"""The streaming pass of ``vdga process``: every message read once, a frame's plane estimated.

IMU and FSR samples and the per-frame results are appended to column files
(:class:`vdga.pipeline._spill.SpillColumns`); depth frames wait in a short queue until the IMU
covers them, then are estimated in batches (:class:`vdga.ground.GroundPass`: orientation
interpolated for a whole batch at once, the ground plane per frame with the IMU's gravity
prior, the world normal through the mount); the 3-D views go to Rerun
(:func:`vdga.viz.log_ground_frame`). Memory stays constant in the recording's length: depth
images are never kept.

After the pass (:meth:`StreamingPass.finish`) the IMU and FSR series are cleaned for
interpolation (usable rows in stamp order) and their statistics computed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vdga.conventions import NS_PER_S
from vdga.ground import STATUS_CODES
from vdga.pipeline._context import RunReport
from vdga.pipeline._spill import SpillColumns
from vdga.records import StreamKind

__all__ = ["BATCH", "PassResult", "StreamingPass", "stream_stats"]

#: Depth frames whose orientation is interpolated in one call.
BATCH = 64
#: A depth frame waits at most this long (newest depth stamp minus its own) for the IMU.
_LOOKAHEAD_NS = 500_000_000
#: The pass's IMU and FSR columns (the per-frame ones are FrameColumns' spec).
IMU_SPEC = {"t": (np.int64, ()), "quat": (np.float64, (4,)), "gyro": (np.float64, (3,)),
            "accel": (np.float64, (3,))}  # fmt: skip
FSR_SPEC = {"t": (np.int64, ()), "v": (np.float64, ())}

ProgressFn = Callable[[int, int, float], None]
StoreFn = Callable[[str, dict], SpillColumns]


def _clean(stamp_ns: np.ndarray, ok: np.ndarray) -> bool:
    """Whether a collected series needs no cleaning: every row usable (``ok``) and the
    stamps strictly increasing (at least 2 rows)."""
    return bool(ok.all()) and stamp_ns.size >= 2 and bool(np.all(np.diff(stamp_ns) > 0))


def _usable_order(stamp_ns: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, int]:
    """Rows to keep of a series that is not clean, in stamp order: the ``ok`` rows sorted
    (stably) by stamp, the later of repeated stamps dropped (interpolation needs strictly
    increasing stamps); and how many repeated stamps were dropped. In memory: only a
    recording whose stamps need it pays for it."""
    idx = np.flatnonzero(ok)[np.argsort(stamp_ns[ok], kind="stable")]
    ts = stamp_ns[idx]
    keep = np.concatenate([[True], np.diff(ts) > 0]) if ts.size else np.zeros(0, bool)
    return idx[keep], int((~keep).sum())


def stream_stats(stamp_ns: np.ndarray, factor: float) -> dict[str, Any]:
    """Rate and gaps of a stream from its stamps (summary.json's ``streams``)."""
    if stamp_ns.size < 2:
        return {"n": int(stamp_ns.size)}
    dt = np.diff(stamp_ns) / NS_PER_S
    med = float(np.median(dt))
    big = dt > factor * med if med > 0 else np.zeros(dt.shape, bool)
    return {
        "n": int(stamp_ns.size),
        "rate_hz": (1.0 / med) if med > 0 else None,
        "duration_s": float((stamp_ns[-1] - stamp_ns[0]) / NS_PER_S),
        "gaps": int(big.sum()),
        "max_gap_s": float(dt.max()),
        "non_increasing": int((dt <= 0).sum()),
    }


@dataclass
class PassResult:
    """What the streaming pass leaves for the stages (and summary.json).

    Attributes
    ----------
    t0_ns : int
        The first message's stamp (camera clock).
    imu, fsr : SpillColumns or None
        The cleaned series (None without usable samples).
    frame_stats, imu_stats, fsr_stats : dict or None
        :func:`stream_stats` of each stream.
    failures : dict
        ``frames_with_exception``, ``frames_without_orientation``, ``imu_nonfinite``,
        ``imu_duplicate_stamps``.
    """

    t0_ns: int = 0
    imu: SpillColumns | None = None
    fsr: SpillColumns | None = None
    frame_stats: dict | None = None
    imu_stats: dict | None = None
    fsr_stats: dict | None = None
    failures: dict[str, int] = field(default_factory=dict)


class StreamingPass:
    """The one streaming pass over depth, IMU and FSR of an open recording.

    Parameters
    ----------
    config : VdgaConfig
    mount : MountCalibration or None
    camera : PinholeCamera or None
        Intrinsics of the depth frames (None: no depth estimated).
    frames : SpillColumns
        Receives one row per depth frame.
    viz : Visualizer
        The 3-D views (pose, plane patch, depth image, cloud), at most
        ``pipeline.viz_frame_rate_hz`` of sensor time.
    store : callable
        ``store(name, spec)``: a new column file of the run.
    report : RunReport
    progress : callable, optional
        ``progress(done, total, fps)``.
    """

    def __init__(self, *, config, mount, camera, frames: SpillColumns, viz, store: StoreFn,
                 report: RunReport, progress: ProgressFn | None = None) -> None:  # fmt: skip
        self.config = config
        self.mount = mount
        self.camera = camera
        self.frames = frames
        self.viz = viz
        self.store = store
        self.report = report
        self.progress = progress
        self.shift_ns = round(mount.timeshift_cam_imu_s * NS_PER_S) if mount else 0
        self.result = PassResult()

    # -- the pass ------------------------------------------------------------------------

    def run(self, rec, kinds: set, depth_total: int, imu_count: int) -> PassResult:
        """Read ``kinds`` of ``rec`` once, estimating the depth frames as they are ready.

        A depth frame waits (in a short queue) until an IMU sample at or after its instant
        on the IMU clock has arrived, so that its orientation is interpolated, not
        extrapolated; frames are estimated in batches (one slerp per batch). The queue holds
        at most ``BATCH`` frames plus ``_LOOKAHEAD_NS`` of lookahead: memory stays constant.
        """
        from vdga.records import DepthFrame, HeelPressureSample, ImuSample

        # To files, a block at a time: the series of a long recording are not held.
        self._imu_buf = self.store("imu", IMU_SPEC)
        self._fsr_buf = self.store("fsr", FSR_SPEC)
        depth = StreamKind.DEPTH in kinds
        if depth:
            self._start_depth(depth_total, imu_count)
        t0_ns = None
        imu_buf, fsr_buf = self._imu_buf, self._fsr_buf
        pending: list = []
        wait_imu = StreamKind.IMU in kinds and self.mount is not None
        shift = self.shift_ns
        perf = time.perf_counter
        t_read = 0.0
        a = perf()
        for r in rec.stream(kinds):
            if t0_ns is None:
                t0_ns = r.stamp_ns - (0 if isinstance(r, DepthFrame) else shift)
            if isinstance(r, DepthFrame):
                pending.append(r)
            elif isinstance(r, ImuSample):
                imu_buf.append(
                    t=r.stamp_ns, quat=r.quat_xyzw, gyro=r.gyro_rad_s, accel=r.accel_m_s2
                )
            elif isinstance(r, HeelPressureSample):
                fsr_buf.append(t=r.stamp_ns, v=r.voltage_v)
            if len(pending) >= BATCH:
                # The batch is ready when its last frame is covered by the IMU (or the IMU is
                # late by more than the lookahead, e.g. it stopped).
                f = pending[BATCH - 1]
                if (
                    not wait_imu
                    or (imu_buf.n and imu_buf.last("t") - shift >= f.stamp_ns)
                    or pending[-1].stamp_ns - f.stamp_ns > _LOOKAHEAD_NS
                ):
                    t_read += perf() - a
                    self._frames(pending[:BATCH])
                    del pending[:BATCH]
                    a = perf()
        t_read += perf() - a
        if pending:
            self._frames(pending)
        self.result.t0_ns = 0 if t0_ns is None else t0_ns
        # Reading and decoding every streamed message (depth, IMU, FSR) is the "read" stage.
        self.report.timing["read"] = t_read
        if depth:
            self._end_depth()
        return self.result

    def _orientations(self, stamps_ns: np.ndarray) -> np.ndarray:
        """R_WC (B, 3, 3) of a batch of depth stamps; NaN where the IMU does not cover it.

        The ground pass's orientation (:func:`vdga.geometry.camera_orientations`: slerp on a
        window of the IMU samples collected so far; clamped within 0.05 s of their ends, none
        beyond; IMU gaps > 0.1 s are not bridged). The window is the samples the IMU store
        still holds in memory (its last one or two blocks, >= 80 s at 100 Hz); frames older
        than that (an IMU far ahead of the depth stream) read theirs from its files.

        One known difference from ``vdga ground`` (which sees the whole series): a batch is
        released when the IMU is late by more than the 0.5 s lookahead, so if the IMU drops
        out for longer than that and then resumes, the (at most ~3) frames within 0.05 s
        after its last sample before the dropout are clamped here and have no orientation in
        ``vdga ground``. Holding them would need an unbounded queue during the dropout; the
        common case, an IMU that ends before the depth stream, is the same in both.
        """
        buf = self._imu_buf
        if self.mount is None or buf.n < 2:
            return np.full((len(stamps_ns), 3, 3), np.nan)
        b = buf.tail(("t", "quat"))
        earliest = int(stamps_ns.min()) + self.shift_ns - _LOOKAHEAD_NS
        if b["t"].size < 2 or (buf.tail_first_row() > 0 and b["t"][0] > earliest):
            lo = max(buf.searchsorted("t", earliest) - 2, 0)
            b = buf.read(lo, buf.n, ("t", "quat"))
        return self._gp.orientations(b["t"], b["quat"], stamps_ns)

    def _start_depth(self, total: int, imu_count: int) -> None:
        from vdga.ground import GroundPass

        cfg = self.config
        self._gp = GroundPass(
            camera=self.camera, mount=self.mount, config=cfg.ground, random_state=0
        )
        if self.mount is None:
            self.report.skip(
                "world frame: no mount calibration (nx, ny, nz and inclinations empty)"
            )
        elif imu_count == 0:
            self.report.skip("world frame: no IMU orientation (nx, ny, nz and inclinations empty)")
        self.viz.log_camera(self.camera)
        hz = cfg.pipeline.viz_frame_rate_hz
        self._viz_period_ns = int(NS_PER_S / hz) if hz > 0 else 0
        self._next_viz_ns = -(2**62)
        self._done = 0
        self._total = total
        self._t_pass = time.perf_counter()
        self._last_report = self._t_pass
        self._st = dict.fromkeys(("orientation", "ground", "viz", "ground_csv"), 0.0)

    def _frames(self, batch: list) -> None:
        """Estimate the ground of a batch of depth frames, write their rows, log them."""
        from vdga.viz import log_ground_frame

        perf = time.perf_counter
        st = self._st
        gp, viz, frames = self._gp, self.viz, self.frames
        b = perf()
        stamps = np.fromiter((r.stamp_ns for r in batch), np.int64, len(batch))
        R_WC_all = self._orientations(stamps)
        c = perf()
        st["orientation"] += c - b
        t_ground = t_viz = t_write = 0.0
        for k, r in enumerate(batch):
            f0 = perf()
            # The ground pass's per-frame part: gravity prior, estimate, world normal.
            row = gp.frame(r, R_WC_all[k])
            f1 = perf()
            # The 3-D views at most viz_hz of sensor time: each Rerun log costs 0.3-1.7 ms
            # here; the series are complete.
            if r.stamp_ns >= self._next_viz_ns:
                self._next_viz_ns = r.stamp_ns + self._viz_period_ns
                log_ground_frame(viz, r, row, R_WC_all[k], gp.estimator_)
            f2 = perf()
            frames.append(
                stamp_ns=r.stamp_ns, status=STATUS_CODES[row.status], normal_w=row.normal_w,
                normal_c=row.normal_c, height_m=row.height_m, inliers=row.inliers,
                inlier_ratio=row.inlier_ratio, quality=row.quality, ms=(f2 - f0) * 1e3,
            )  # fmt: skip
            f3 = perf()
            t_ground += f1 - f0
            t_viz += f2 - f1
            t_write += f3 - f2
        st["ground"] += t_ground
        st["viz"] += t_viz
        st["ground_csv"] += t_write
        self._done += len(batch)
        now = perf()
        every = self.config.pipeline.progress_every_s
        if self.progress is not None and now - self._last_report >= every:
            self._last_report = now
            self.progress(self._done, self._total, self._done / max(now - self._t_pass, 1e-9))

    def _end_depth(self) -> None:
        wall = time.perf_counter() - self._t_pass
        done = self._done
        if self.progress is not None:
            self.progress(done, self._total, done / max(wall, 1e-9))
        self.report.timing.update(self._st)
        self.report.timing["depth_pass"] = wall
        # The ground pass's own counters (frames on which the estimator raised; frames
        # without an orientation), zero when no frame was estimated.
        gp = self._gp
        self.result.failures["frames_with_exception"] = getattr(gp, "n_exceptions_", 0)
        self.result.failures["frames_without_orientation"] = getattr(
            gp, "n_without_orientation_", 0
        )
        if done == 0:
            self.report.skip("ground: the depth topic has no readable frames")

    # -- after the pass ------------------------------------------------------------------

    def finish(self) -> PassResult:
        """Flush the per-frame columns; clean the IMU and FSR series; their statistics."""
        res = self.result
        gap_factor = self.config.pipeline.gap_factor
        self.frames.flush()
        res.frame_stats = (
            stream_stats(self.frames.column("stamp_ns"), gap_factor) if self.frames.n else None
        )
        res.imu = self._finish_imu(gap_factor)
        res.fsr = self._finish_fsr(gap_factor)
        return res

    def _finish_imu(self, gap_factor: float) -> SpillColumns | None:
        """The IMU series collected by the pass, cleaned for interpolation and features."""
        buf = self._imu_buf
        buf.flush()
        if buf.n == 0:
            return None
        t = buf.column("t")
        self.result.imu_stats = stream_stats(t, gap_factor)
        ok = np.empty(buf.n, bool)
        for lo, b in buf.blocks(("quat", "gyro", "accel")):
            ok[lo : lo + len(b["quat"])] = (
                np.isfinite(b["quat"]).all(axis=1)
                & np.isfinite(b["gyro"]).all(axis=1)
                & np.isfinite(b["accel"]).all(axis=1)
            )
        fail = self.result.failures
        fail["imu_nonfinite"] = int((~ok).sum())
        if _clean(t, ok):
            # Already clean (the usual case): the pass's columns are used as they are.
            fail["imu_duplicate_stamps"] = 0
            return buf
        idx, n_dup = _usable_order(t, ok)
        fail["imu_duplicate_stamps"] = n_dup
        if idx.size < 2:
            self.report.skip("IMU: fewer than 2 usable samples")
            return None
        return self._reordered(buf, "imu_clean", idx)

    def _reordered(self, buf: SpillColumns, name: str, idx: np.ndarray) -> SpillColumns:
        """A new store of the rows ``idx`` of ``buf`` (the old one's files are removed)."""
        out = self.store(name, buf.spec)
        whole = buf.read(0, buf.n)
        out.extend(**{k: v[idx] for k, v in whole.items()})
        del whole
        out.flush()
        buf.close()
        return out

    def _finish_fsr(self, gap_factor: float) -> SpillColumns | None:
        buf = self._fsr_buf
        buf.flush()
        if buf.n == 0:
            return None
        t, v = buf.column("t"), buf.column("v")
        stats = stream_stats(t, gap_factor)
        self.result.fsr_stats = stats
        ok = np.isfinite(v)
        if _clean(t, ok):
            # Already clean (the usual case): the pass's columns are used as they are.
            stats["nonfinite"] = 0
            return buf
        idx, _ = _usable_order(t, ok)
        if idx.size < 2:
            self.report.skip("FSR: fewer than 2 usable samples")
            return None
        stats["nonfinite"] = int((~ok).sum())
        return self._reordered(buf, "fsr_clean", idx)

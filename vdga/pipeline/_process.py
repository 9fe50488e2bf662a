"""One streaming pass over one recording: ground per depth frame, gait per IMU sample.

Order of work (memory stays constant in the number of depth frames, whose images are never
kept; the IMU and FSR series are small and read whole up front):

1. inventory of the streams; read IMU, FSR and (simulator) truth as arrays;
2. depth pass: frames in small batches (orientation interpolated for a whole batch at once),
   ground plane per frame with the IMU's gravity prior, world normal through the mount,
   one ground.csv row per frame, Rerun logging;
3. gait: heel strikes from the FSR, phase labels, a phase model (given, or trained on the
   first part of this walk and evaluated on the rest), gait.csv;
4. metrics against truth when the recording has it, figures, summary.json, config.yaml.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vdga._errors import InputError, RecordingError
from vdga._log import logger
from vdga.config import VdgaConfig, config_hash, dump_config
from vdga.conventions import GROUND_COLUMNS, NS_PER_S, FrameStatus
from vdga.geometry import MountCalibration
from vdga.pipeline._frames import STATUS_CODES, FrameColumns
from vdga.pipeline._outputs import CsvTable, OutputFolder, file_sha256, input_fingerprint
from vdga.records import StreamKind

__all__ = ["ProcessResult", "process_recording"]

#: Depth frames whose orientation is interpolated in one call.
_BATCH = 32
_UP_W = np.array([0.0, 0.0, 1.0])


@dataclass
class ProcessResult:
    """What :func:`process_recording` made.

    Attributes
    ----------
    recording : Path
    out_dir : Path
        Folder holding ground.csv, gait.csv, summary.json, recording.rrd, figures/.
    summary : dict
        The content of summary.json.
    """

    recording: Path
    out_dir: Path
    summary: dict = field(default_factory=dict)

    @property
    def skipped(self) -> list[str]:
        """What could not be done for this recording, one reason each."""
        return list(self.summary.get("skipped", []))


ProgressFn = Callable[[int, int, float], None]
"""``progress(done_frames, total_frames, frames_per_s)``."""


def run_fingerprint(
    recording: Path,
    config: VdgaConfig,
    mount_path: Path | None,
    gait_model: Path | None,
) -> dict[str, Any]:
    """What a recording's outputs are made from (the completion marker's content)."""
    from vdga import __version__

    return {
        "input": input_fingerprint(recording),
        "config_sha256": config_hash(config),
        "mount_sha256": file_sha256(mount_path),
        "gait_model_sha256": file_sha256(gait_model),
        "vdga_version": __version__,
    }


def process_recording(
    recording: str | Path,
    out_dir: str | Path,
    *,
    mount: MountCalibration | str | Path | None = None,
    config: VdgaConfig | None = None,
    gait_model: str | Path | None = None,
    progress: ProgressFn | None = None,
) -> ProcessResult:
    """Process one recording into ``out_dir`` (DESIGN.md "Processing outputs").

    Parameters
    ----------
    recording : path
        ROS1 ``.bag``, ROS2 bag folder or ``.mcap`` file.
    out_dir : path
        Output folder; files appear in it only when all are complete (see
        :class:`vdga.pipeline.OutputFolder`), the completion marker last.
    mount : MountCalibration or path, optional
        Camera-IMU mount (Kalibr camchain-imucam.yaml). Without one, ground normals stay
        out of the world frame (nx, ny, nz and inclinations empty) and that is reported.
    config : VdgaConfig, optional
        Settings; defaults everywhere when omitted.
    gait_model : path, optional
        A saved phase model (``vdga gait fit``); without one, and with an FSR, a model is
        trained on the first part of this walk and evaluated on the rest.
    progress : callable, optional
        ``progress(done, total, fps)`` called during the depth pass.

    Returns
    -------
    ProcessResult

    Raises
    ------
    RecordingError, ConfigError, CalibrationError
        On an unreadable recording or unusable settings (nothing is published then).
    """
    recording = Path(recording)
    config = config or VdgaConfig()
    mount_path = None
    if mount is not None and not isinstance(mount, MountCalibration):
        from vdga.io import read_mount

        mount_path = Path(mount)
        mount = read_mount(mount_path)
    model_path = Path(gait_model) if gait_model is not None else None
    if not recording.exists():
        raise RecordingError(recording, "no such file or folder")
    if model_path is not None:
        from vdga.gait import load_model

        load_model(model_path)  # a bad model fails now, not after the depth pass
    marker = run_fingerprint(recording, config, mount_path, model_path)
    folder = OutputFolder(out_dir)
    with folder as work:
        summary = _Run(recording, work, mount, config, model_path, progress).run()
        marker["summary"] = {
            k: summary.get(k) for k in ("duration_s", "counts", "skipped", "timing")
        }
        folder.commit(marker)
    return ProcessResult(recording, Path(out_dir), summary)


# --------------------------------------------------------------------------------------


def _fmt(x: float, digits: int) -> str:
    """A float with fixed decimals; empty for NaN (CSV cells that are undefined)."""
    return "" if x != x else f"{x:.{digits}f}"


def _gaps(stamp_ns: np.ndarray, factor: float) -> dict[str, Any]:
    """Rate and gaps of a stream from its stamps."""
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


class _Run:
    """State of one processing run (one recording, one work folder)."""

    def __init__(
        self,
        recording: Path,
        work: Path,
        mount: MountCalibration | None,
        config: VdgaConfig,
        model_path: Path | None,
        progress: ProgressFn | None,
    ) -> None:
        self.recording = recording
        self.work = work
        self.mount = mount
        self.config = config
        self.model_path = model_path
        self.progress = progress
        self.skipped: list[str] = []
        self.notes: list[str] = []
        self.timing: dict[str, float] = {}
        self.summary: dict[str, Any] = {}
        self.shift_ns = round(mount.timeshift_cam_imu_s * NS_PER_S) if mount else 0

    def skip(self, what: str) -> None:
        logger.info("%s: skipped %s", self.recording.name, what)
        self.skipped.append(what)

    def _tick(self, name: str, t0: float) -> float:
        now = time.perf_counter()
        self.timing[name] = self.timing.get(name, 0.0) + (now - t0)
        return now

    # -- orchestration -------------------------------------------------------------------

    def run(self) -> dict[str, Any]:
        from vdga.io import open_recording

        t_start = time.perf_counter()
        cfg = self.config
        with open_recording(self.recording, topics=cfg.topics) as rec:
            counts = {
                k.value: int(rec.topics.get(cfg.topics.topic(k), (None, 0))[1]) for k in StreamKind
            }
            self.counts = counts
            t0 = time.perf_counter()
            self.imu = self._read_imu(rec) if counts["imu"] else None
            self.fsr = self._read_fsr(rec) if counts["heel_pressure"] else None
            self.truth = rec.read_truth()
            self._tick("read_series", t0)
            if self.imu is None:
                self.skip("IMU: no messages on " + cfg.topics.imu)
            if self.fsr is None:
                self.skip("FSR: no messages on " + cfg.topics.heel_pressure)
            self.t0_ns = self._first_stamp()
            self.camera = rec.camera or (self.mount.camera if self.mount else None)
            self.viz = self._open_viz()
            try:
                self.frames = FrameColumns()
                if counts["depth"] == 0:
                    self.skip("ground: no depth frames on " + cfg.topics.depth)
                elif self.camera is None:
                    self.skip("ground: no camera intrinsics (no /cam_info, no mount camera)")
                else:
                    self._depth_pass(rec, counts["depth"])
                self._gait()
                self._log_series()
            finally:
                self._close_viz()
        self._metrics()
        self._figures()
        self.timing["total"] = time.perf_counter() - t_start
        return self._write_summary()

    def _first_stamp(self) -> int:
        """Camera-clock time of the earliest IMU/FSR message (depth refines it later).

        FSR stamps (the bag's log time) are taken to be on the IMU's clock, as the gait area
        labels IMU samples with them directly.
        """
        firsts = []
        if self.imu is not None and len(self.imu["t"]):
            firsts.append(int(self.imu["t"][0]) - self.shift_ns)
        if self.fsr is not None and len(self.fsr["t"]):
            firsts.append(int(self.fsr["t"][0]) - self.shift_ns)
        return min(firsts) if firsts else 0

    # -- inputs --------------------------------------------------------------------------

    def _read_imu(self, rec) -> dict[str, np.ndarray] | None:
        imu = rec.read_imu()
        t = np.asarray(imu.stamp_ns, dtype=np.int64)
        ok = imu.finite
        self.summary["imu_nonfinite"] = int((~ok).sum())
        # Interpolation needs strictly increasing stamps: sort, drop repeated stamps.
        order = np.argsort(t[ok], kind="stable")
        idx = np.flatnonzero(ok)[order]
        t = t[idx]
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        self.summary["imu_duplicate_stamps"] = int((~keep).sum())
        idx = idx[keep]
        if idx.size < 2:
            self.skip("IMU: fewer than 2 usable samples")
            return None
        return {
            "t": t[keep],
            "quat": np.asarray(imu.quat_xyzw)[idx],
            "gyro": np.asarray(imu.gyro_rad_s)[idx],
            "accel": np.asarray(imu.accel_m_s2)[idx],
            "stats": _gaps(
                np.asarray(imu.stamp_ns, dtype=np.int64), self.config.pipeline.gap_factor
            ),
        }

    def _read_fsr(self, rec) -> dict[str, np.ndarray] | None:
        t, v = rec.read_heel_pressure()
        t = np.asarray(t, dtype=np.int64)
        v = np.asarray(v, dtype=np.float64)
        stats = _gaps(t, self.config.pipeline.gap_factor)
        ok = np.isfinite(v)
        order = np.argsort(t[ok], kind="stable")
        t, v = t[ok][order], v[ok][order]
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        if keep.sum() < 2:
            self.skip("FSR: fewer than 2 usable samples")
            return None
        stats["nonfinite"] = int((~ok).sum())
        return {"t": t[keep], "v": v[keep], "stats": stats}

    # -- visualisation -------------------------------------------------------------------

    def _open_viz(self):
        from vdga.viz import NullVisualizer

        self._rr_stream = None
        if not self.config.pipeline.rrd:
            return NullVisualizer()
        import rerun as rr

        from vdga.viz import RerunVisualizer
        from vdga.viz._layout import APPLICATION_ID

        stream = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording.stem)
        stream.save(str(self.work / "recording.rrd"))
        self._rr_stream = stream
        viz = RerunVisualizer(stream)
        return viz

    def _close_viz(self) -> None:
        self.viz.close()
        if self._rr_stream is not None:
            self._rr_stream.flush()
            self._rr_stream.disconnect()
            self._rr_stream = None

    # -- depth pass ----------------------------------------------------------------------

    def _orientations(self, stamps_ns: np.ndarray) -> np.ndarray:
        """R_WC (B, 3, 3) of a batch of depth stamps; NaN where the IMU does not cover it.

        R_WC = R_WS(t_cam + timeshift) R_SC (DESIGN.md "Ground plane output"), through
        :func:`vdga.geometry.camera_orientation` (slerp; IMU gaps > 0.1 s are not bridged).
        """
        out = np.full((len(stamps_ns), 3, 3), np.nan)
        if self.imu is None or self.mount is None:
            return out
        from vdga.geometry import camera_orientation

        t = self.imu["t"]
        q = stamps_ns + self.shift_ns
        # Slice the IMU series to the batch's window (one sample of margin each side): the
        # interpolation then costs the same on a 10-minute walk as on a 10-second one.
        lo = max(int(np.searchsorted(t, q.min(), side="right")) - 2, 0)
        hi = min(int(np.searchsorted(t, q.max(), side="left")) + 2, len(t))
        if hi - lo < 2:
            return out
        R_WC, valid = camera_orientation(t[lo:hi], self.imu["quat"][lo:hi], stamps_ns, self.mount)
        # Outside the IMU's whole range the slice's clamping would extrapolate: not valid.
        valid &= (q >= t[0]) & (q <= t[-1])
        out[valid] = R_WC.as_matrix()[valid]
        return out

    def _depth_pass(self, rec, total: int) -> None:
        from vdga.ground import NormalRansacGround

        cfg = self.config
        est = NormalRansacGround(config=cfg.ground, random_state=0)
        if self.mount is None:
            self.skip("world frame: no mount calibration (nx, ny, nz and inclinations empty)")
        elif self.imu is None:
            self.skip("world frame: no IMU orientation (nx, ny, nz and inclinations empty)")
        camera = self.camera
        self.viz.log_camera(camera)
        table = CsvTable(self.work / "ground.csv", GROUND_COLUMNS)
        frames = self.frames
        viz = self.viz
        hz = cfg.pipeline.viz_frame_rate_hz
        viz_period_ns = int(NS_PER_S / hz) if hz > 0 else 0
        next_viz_ns = -(2**62)
        n_invalid_exc = 0
        n_no_orientation = 0
        t0_ns = None
        done = 0
        perf = time.perf_counter
        last_report = perf()
        t_pass = perf()
        stream = iter(rec.stream({StreamKind.DEPTH}))
        batch: list = []
        exhausted = False
        t_read = t_ground = t_viz = t_write = t_orient = 0.0
        while not exhausted:
            # Read a batch (the reader's decode time is the "read" stage).
            a = perf()
            batch.clear()
            for r in stream:
                batch.append(r)
                if len(batch) == _BATCH:
                    break
            else:
                exhausted = True
            b = perf()
            t_read += b - a
            if not batch:
                break
            stamps = np.fromiter((r.stamp_ns for r in batch), np.int64, len(batch))
            if t0_ns is None:
                t0_ns = (
                    min(int(stamps[0]), self.t0_ns) if (self.imu or self.fsr) else int(stamps[0])
                )
                self.t0_ns = t0_ns
            R_WC_all = self._orientations(stamps)
            c = perf()
            t_orient += c - b
            rows = []
            for k, r in enumerate(batch):
                f0 = perf()
                R_WC = R_WC_all[k]
                has_R = R_WC[0, 0] == R_WC[0, 0]
                # Gravity (down) in the camera frame: the estimator's horizontal prior.
                gravity_c = -R_WC[2] if has_R else None
                try:
                    est.estimate(r.depth_m, camera, gravity_c=gravity_c)
                    plane = est.plane_
                    status = plane.status
                except InputError as exc:
                    # The estimator's contract is a status, not an exception; keep going.
                    n_invalid_exc += 1
                    logger.warning("frame %d: %s", r.stamp_ns, exc)
                    plane, status = None, FrameStatus.INVALID_FRAME
                f1 = perf()
                ok = status == FrameStatus.OK
                if ok:
                    n_c = np.asarray(plane.normal_c, dtype=np.float64)
                    h = float(plane.height_m)
                    n_w = R_WC @ n_c if has_R else np.full(3, np.nan)
                else:
                    n_c = n_w = np.full(3, np.nan)
                    h = math.nan
                if not has_R:
                    n_no_orientation += 1
                # The 3-D views (pose, plane patch, depth image, cloud) at most viz_hz of
                # sensor time: each Rerun log costs 0.3-1.7 ms here; the series are complete.
                if r.stamp_ns >= next_viz_ns:
                    next_viz_ns = r.stamp_ns + viz_period_ns
                    if has_R:
                        T = np.eye(4)
                        T[:3, :3] = R_WC
                        # No odometry here: the camera sits at its height above the origin.
                        T[2, 3] = h if ok else 0.0
                        viz.log_camera_pose(r.stamp_ns, T)
                        viz.log_plane(r.stamp_ns, n_w, h, T)
                    viz.log_depth(r.stamp_ns, r.depth_m)
                    if plane is not None:
                        viz.log_cloud(r.stamp_ns, est.points_c_, est.inlier_mask_)
                f2 = perf()
                ix = math.degrees(math.atan2(-n_w[1], n_w[2])) if ok and has_R else math.nan
                iy = math.degrees(math.atan2(n_w[0], n_w[2])) if ok and has_R else math.nan
                inl = int(plane.inliers) if plane is not None else 0
                ratio = float(plane.inlier_ratio) if plane is not None else math.nan
                quality = (
                    float(getattr(plane, "quality", math.nan)) if plane is not None else math.nan
                )
                ms = (f2 - f0) * 1e3
                frames.append(
                    stamp_ns=r.stamp_ns,
                    status=STATUS_CODES[status],
                    normal_w=n_w,
                    normal_c=n_c,
                    height_m=h,
                    inliers=inl,
                    inlier_ratio=ratio,
                    quality=quality,
                    ms=ms,
                )
                rows.append((
                    _fmt((r.stamp_ns - t0_ns) / NS_PER_S, 6), r.stamp_ns, status,
                    _fmt(n_w[0], 6), _fmt(n_w[1], 6), _fmt(n_w[2], 6), _fmt(h, 5),
                    _fmt(ix, 4), _fmt(iy, 4), inl, _fmt(ratio, 4), _fmt(ms, 3),
                ))  # fmt: skip
                done += 1
                f3 = perf()
                t_ground += f1 - f0
                t_viz += f2 - f1
                t_write += f3 - f2
            a = perf()
            table.add_many(rows)
            t_write += perf() - a
            if self.progress is not None and (
                perf() - last_report >= cfg.pipeline.progress_every_s
            ):
                last_report = perf()
                self.progress(done, total, done / max(last_report - t_pass, 1e-9))
        a = perf()
        table.close()
        t_write += perf() - a
        wall = perf() - t_pass
        if self.progress is not None:
            self.progress(done, total, done / max(wall, 1e-9))
        self.timing.update(
            depth_read=t_read, orientation=t_orient, ground=t_ground, viz=t_viz,
            ground_csv=t_write, depth_pass=wall,
        )  # fmt: skip
        self.summary["depth_frames_with_exception"] = n_invalid_exc
        self.summary["depth_frames_without_orientation"] = n_no_orientation
        if done == 0:
            self.skip("ground: the depth topic has no readable frames")

    # -- gait ----------------------------------------------------------------------------

    def _gait(self) -> None:
        from vdga.pipeline._gait_stage import run_gait

        t0 = time.perf_counter()
        self.gait = run_gait(self)
        self._tick("gait", t0)

    def _log_series(self) -> None:
        t0 = time.perf_counter()
        viz = self.viz
        if self.imu is not None:
            viz.log_imu(self.imu["t"], self.imu["gyro"], self.imu["accel"], self.imu["quat"])
        if self.fsr is not None:
            strikes = self.gait.get("heel_strikes_ns")
            viz.log_fsr(self.fsr["t"], self.fsr["v"], strikes)
        g = self.gait
        if g.get("phase_t") is not None and g.get("phase_ref") is not None:
            viz.log_phase(g["phase_t"], g["phase_ref"], g.get("phase_est"))
        fr = self.frames.arrays()
        if fr["stamp_ns"].size:
            n = fr["normal_w"]
            ix = np.degrees(np.arctan2(-n[:, 1], n[:, 2]))
            iy = np.degrees(np.arctan2(n[:, 0], n[:, 2]))
            viz.log_ground_series(fr["stamp_ns"], ix, iy, fr["height_m"])
        self._tick("viz_series", t0)

    # -- after the pass ------------------------------------------------------------------

    def _metrics(self) -> None:
        from vdga.pipeline._metrics import ground_metrics

        t0 = time.perf_counter()
        self.ground_summary = ground_metrics(self)
        self._tick("metrics", t0)

    def _figures(self) -> None:
        if not self.config.pipeline.figures:
            return
        from vdga.pipeline._figures import write_figures

        t0 = time.perf_counter()
        self.figures = write_figures(self, self.work / "figures")
        self._tick("figures", t0)

    def _write_summary(self) -> dict[str, Any]:
        from vdga.pipeline._outputs import write_json_atomic

        dump_config(self.config, self.work / "config.yaml")
        counts = dict(self.counts)
        fr = self.frames.arrays()
        status = fr["status"]
        for s, code in STATUS_CODES.items():
            counts[f"frames_{s}"] = int((status == code).sum())
        streams = {}
        if fr["stamp_ns"].size:
            streams["depth"] = _gaps(fr["stamp_ns"], self.config.pipeline.gap_factor)
        if self.imu is not None:
            streams["imu"] = self.imu["stats"]
        if self.fsr is not None:
            streams["heel_pressure"] = self.fsr["stats"]
        ends = [v.get("duration_s") or 0.0 for v in streams.values()]
        nframes = int(fr["stamp_ns"].size)
        depth_wall = self.timing.get("depth_pass", 0.0)
        timing = {k: round(v, 4) for k, v in self.timing.items()}
        if nframes:
            timing["frames_per_s"] = round(nframes / depth_wall, 1) if depth_wall > 0 else None
            timing["ms_per_frame"] = {
                "median": round(float(np.median(fr["ms"])), 4),
                "p95": round(float(np.percentile(fr["ms"], 95)), 4),
            }
            per = {}
            for k in ("depth_read", "orientation", "ground", "viz", "ground_csv"):
                per[k] = round(1e3 * self.timing.get(k, 0.0) / nframes, 4)
            timing["ms_per_frame_by_stage"] = per
        summary = {
            "recording": str(self.recording),
            "duration_s": max(ends) if ends else 0.0,
            "t0_ns": int(self.t0_ns),
            "counts": counts,
            "streams": streams,
            "failures": {
                "frames_invalid": counts.get("frames_invalid_frame", 0),
                "frames_no_plane": counts.get("frames_no_plane", 0),
                "frames_with_exception": self.summary.get("depth_frames_with_exception", 0),
                "frames_without_orientation": self.summary.get(
                    "depth_frames_without_orientation", 0
                ),
                "imu_nonfinite": self.summary.get("imu_nonfinite", 0),
                "imu_duplicate_stamps": self.summary.get("imu_duplicate_stamps", 0),
            },
            "ground": self.ground_summary,
            "gait": self.gait.get("summary", {}),
            "mount": None
            if self.mount is None
            else {
                "timeshift_cam_imu_s": self.mount.timeshift_cam_imu_s,
                "T_cam_imu": self.mount.T_cam_imu.tolist(),
            },
            "figures": sorted(getattr(self, "figures", [])),
            "skipped": self.skipped,
            "notes": self.notes,
            "timing_s": timing,
        }
        summary["timing"] = timing
        del summary["timing_s"]
        write_json_atomic(self.work / "summary.json", summary)
        return summary

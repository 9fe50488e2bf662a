"""Throughput of each stage of ``vdga process`` on one recording (``vdga bench``).

Every stage is timed on the same frames in one run, so that the ratios between them hold even
on a loaded machine: decode only (the floor any pass pays), orientation, ground estimate
alone, Rerun logging of the 3-D views, then the whole pipeline with and without the ``.rrd``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["bench_stages", "simulate_bench_recording"]


def simulate_bench_recording(folder: Path, duration_s: float, seed: int = 1) -> tuple[Path, Path]:
    """A simulated hallway walk at the device's format (224x171 depth at 45 fps, IMU/FSR 100 Hz)."""
    from vdga.io import sidecar_mount_path
    from vdga.sim import WalkConfig, simulate_walk

    path = Path(folder) / f"bench_hallway_{duration_s:g}s.bag"
    simulate_walk(path, WalkConfig(terrain="hallway", duration_s=duration_s, seed=seed))
    return path, sidecar_mount_path(path)


def _row(name: str, seconds: float, frames: int, note: str = "") -> dict[str, Any]:
    return {
        "stage": name,
        "frames": frames,
        "seconds": round(seconds, 4),
        "ms_per_frame": round(1e3 * seconds / frames, 4) if frames else None,
        "frames_per_s": round(frames / seconds, 1) if seconds > 0 else None,
        "note": note,
    }


def bench_stages(
    recording: str | Path,
    mount: str | Path,
    *,
    config=None,
    max_frames: int = 900,
) -> dict[str, Any]:
    """Time each stage on ``recording`` (at most ``max_frames`` depth frames held in memory).

    Returns
    -------
    dict
        ``stages``: list of rows (stage, frames, seconds, ms_per_frame, frames_per_s, note);
        ``end_to_end``: the pipeline's own per-stage breakdown (summary.json ``timing``)
        with and without the ``.rrd``; ``real_time_fps``: the recording's depth rate.
    """
    import dataclasses

    from vdga.config import VdgaConfig
    from vdga.geometry import camera_orientation
    from vdga.ground import NormalRansacGround
    from vdga.io import open_recording, read_mount
    from vdga.pipeline._pass import BATCH as _BATCH
    from vdga.pipeline._process import process_recording
    from vdga.records import StreamKind

    cfg = config or VdgaConfig()
    m = read_mount(mount)
    rows = []
    with open_recording(recording, topics=cfg.topics) as rec:
        camera = rec.intrinsics(m)
        imu = rec.read_imu()
        t0 = time.perf_counter()
        frames = []
        n_all = 0
        for r in rec.stream({StreamKind.DEPTH}):
            n_all += 1
            if len(frames) < max_frames:
                frames.append(r)
        rows.append(
            _row("read+decode depth", time.perf_counter() - t0, n_all, "rosbags + image decode")
        )
    stamps = np.array([f.stamp_ns for f in frames], dtype=np.int64)
    n = len(frames)
    t0 = time.perf_counter()
    R = np.empty((n, 3, 3))
    B = _BATCH
    for i in range(0, n, B):
        R_WC, _ = camera_orientation(imu.stamp_ns, imu.quat_xyzw, stamps[i : i + B], m)
        R[i : i + B] = R_WC.as_matrix()
    rows.append(_row(f"orientation (slerp, batches of {B})", time.perf_counter() - t0, n))
    est = NormalRansacGround(config=cfg.ground, random_state=0)
    t0 = time.perf_counter()
    planes = []
    for f, R_WC in zip(frames, R, strict=True):
        est.estimate(f.depth_m, camera, gravity_c=-R_WC[2])
        planes.append((est.points_c_, est.inlier_mask_))
    rows.append(_row("ground (NormalRansacGround, gravity prior)", time.perf_counter() - t0, n))

    import rerun as rr

    from vdga.viz import RerunVisualizer

    with tempfile.TemporaryDirectory() as tmp:
        stream = rr.RecordingStream("vdga-bench", recording_id="bench")
        stream.save(str(Path(tmp) / "bench.rrd"))
        viz = RerunVisualizer(stream)
        T = np.eye(4)
        t0 = time.perf_counter()
        for f, R_WC, (pts, inl) in zip(frames, R, planes, strict=True):
            T[:3, :3] = R_WC
            viz.log_camera_pose(f.stamp_ns, T)
            viz.log_plane(f.stamp_ns, R_WC[:, 2], 0.4, T)
            viz.log_depth(f.stamp_ns, f.depth_m)
            viz.log_cloud(f.stamp_ns, pts, inl)
        viz.close()
        stream.flush()
        dt = time.perf_counter() - t0
        stream.disconnect()
        rows.append(_row("rerun: 3-D views of every frame", dt, n, "pose + plane + depth + cloud"))
        hz = cfg.pipeline.viz_frame_rate_hz
        fps = (n - 1) / ((stamps[-1] - stamps[0]) / 1e9) if n > 1 else 45.0
        share = min(1.0, hz / fps) if hz > 0 else 1.0
        rows.append(_row(f"rerun: 3-D views at {hz:g} Hz (default)", dt * share, n, "amortised"))

        ends = {}
        for label, rrd in (("with .rrd", True), ("without .rrd", False)):
            c = cfg.replace(pipeline=dataclasses.replace(cfg.pipeline, rrd=rrd, figures=False))
            t0 = time.perf_counter()
            res = process_recording(
                recording, Path(tmp) / label.replace(" ", "_"), mount=mount, config=c
            )
            wall = time.perf_counter() - t0
            timing = res.summary["timing"]
            frames_total = res.summary["counts"]["depth"]
            rows.append(
                _row(f"end to end, {label}", wall, frames_total, "process_recording, all stages")
            )
            ends[label] = timing
    return {
        "recording": str(recording),
        "frames_held": n,
        "real_time_fps": round(fps, 2),
        "stages": rows,
        "end_to_end": ends,
    }

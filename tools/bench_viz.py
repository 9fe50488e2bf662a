"""Logging overhead of the Rerun visualiser (issue 7 target: <= 20% of processing time).

Processes one recording (default: a 60 s simulated hallway walk) frame by frame -- ground fit
per depth frame, IMU/FSR/phase series, i.e. what ``vdga view`` does -- once with
``NullVisualizer`` (the baseline) and once with ``RerunVisualizer`` saving to a ``.rrd``,
alternating, and reports medians and the ratio. Timings on a shared 2-core machine are noisy:
compare the ratio, not the seconds.

    .venv/bin/python tools/bench_viz.py                     # simulate 60 s, 3 repeats each
    .venv/bin/python tools/bench_viz.py --recording walk.bag --repeats 5 --json
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path


def _simulate(path: Path, duration_s: float, terrain: str) -> None:
    from vdga.sim import WalkConfig, simulate_walk

    t = time.perf_counter()
    simulate_walk(path, WalkConfig(terrain=terrain, duration_s=duration_s, seed=1))
    print(f"simulated {duration_s:.0f} s {terrain} walk in {time.perf_counter() - t:.1f} s",
          file=sys.stderr)  # fmt: skip


def _run_once(
    recording: Path, rrd: Path | None, image_every: int, max_rate: float | None
) -> tuple[float, float, dict]:
    from vdga.pipeline import BagSource, run_stream
    from vdga.viz import NullVisualizer, RerunVisualizer, open_recording_stream

    with BagSource(recording, preload_series=True) as src:
        t0 = time.perf_counter()
        c0 = time.process_time()  # all threads of the process: includes Rerun's writer
        if rrd is None:
            viz = NullVisualizer()
            rec = None
        else:
            rec, _ = open_recording_stream(save=rrd)
            viz = RerunVisualizer(rec, image_every=image_every, max_visual_rate_hz=max_rate)
        stats = run_stream(src, viz)
        viz.close()
        if rec is not None:
            rec.disconnect()  # the file is complete (flushed, footer written) inside the timing
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
    return wall, cpu, stats.as_dict()


def _run_pipeline(recording: Path, out: Path, rrd: bool) -> tuple[float, float, dict]:
    """``vdga process`` (figures off) with or without ``recording.rrd``."""
    import dataclasses

    from vdga.config import VdgaConfig
    from vdga.pipeline import process_recording

    cfg = VdgaConfig()
    cfg = cfg.replace(pipeline=dataclasses.replace(cfg.pipeline, rrd=rrd, figures=False))
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = process_recording(recording, out, config=cfg)
    return time.perf_counter() - t0, time.process_time() - c0, res.summary


def _pipeline_bench(recording: Path, tmp: Path, repeats: int) -> dict:
    """Overhead of recording.rrd in ``vdga process`` (the pipeline's own 3-D view rate)."""
    walls = {True: [], False: []}
    cpus = {True: [], False: []}
    size = 0
    for i in range(repeats):
        for rrd in (False, True):
            out = tmp / f"proc_{i}_{rrd}"
            w, c, _ = _run_pipeline(recording, out, rrd)
            walls[rrd].append(w)
            cpus[rrd].append(c)
            if rrd:
                size = (out / "recording.rrd").stat().st_size
            shutil.rmtree(out)
            print(f"pipeline repeat {i + 1}, rrd={rrd}: {w:.2f} s ({c:.2f} s CPU)", file=sys.stderr)
    base, with_viz = statistics.median(cpus[False]), statistics.median(cpus[True])
    return {
        "pipeline_cpu_s_without_rrd": round(base, 3),
        "pipeline_cpu_s_with_rrd": round(with_viz, 3),
        "pipeline_wall_s_without_rrd": round(statistics.median(walls[False]), 3),
        "pipeline_wall_s_with_rrd": round(statistics.median(walls[True]), 3),
        "pipeline_logging_overhead_cpu": round((with_viz - base) / base, 4),
        "pipeline_rrd_mb": round(size / 1e6, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recording", type=Path, help="recording to process (default: simulate)")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated walk length, s")
    ap.add_argument("--terrain", default="hallway")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--image-every", type=int, default=1)
    ap.add_argument("--max-rate", type=float, default=5.0,
                    help="visual rate limit, Hz (vdga view's default); 0 = every frame")  # fmt: skip
    ap.add_argument("--pipeline", action="store_true",
                    help="also time `vdga process` with and without recording.rrd")  # fmt: skip
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="vdga-bench-viz-") as tmp:
        tmp = Path(tmp)
        recording = args.recording
        if recording is None:
            recording = tmp / "walk.bag"
            _simulate(recording, args.duration, args.terrain)
        # Warm-up (imports, caches of the camera's rays, file system) outside the timings.
        _run_once(recording, tmp / "warm.rrd", args.image_every, args.max_rate or None)
        null_s, rerun_s, null_cpu, rerun_cpu, sizes = [], [], [], [], []
        stats = {}
        for i in range(args.repeats):
            w, c, stats = _run_once(recording, None, args.image_every, args.max_rate or None)
            null_s.append(w)
            null_cpu.append(c)
            rrd = tmp / f"run{i}.rrd"
            w, c, _ = _run_once(recording, rrd, args.image_every, args.max_rate or None)
            rerun_s.append(w)
            rerun_cpu.append(c)
            sizes.append(rrd.stat().st_size)
            rrd.unlink()
            print(f"view repeat {i + 1}: null {null_s[-1]:.2f} s ({null_cpu[-1]:.2f} s CPU), "
                  f"rerun {rerun_s[-1]:.2f} s ({rerun_cpu[-1]:.2f} s CPU)", file=sys.stderr)  # fmt: skip
        pipe = _pipeline_bench(recording, tmp, args.repeats) if args.pipeline else {}
    base = statistics.median(null_s)
    with_viz = statistics.median(rerun_s)
    overhead_wall = (with_viz - base) / base
    base_cpu = statistics.median(null_cpu)
    cpu_viz = statistics.median(rerun_cpu)
    # CPU time is the verdict: the machine is shared, so wall time mostly measures the others.
    overhead = (cpu_viz - base_cpu) / base_cpu
    out = {
        "recording": str(args.recording or f"sim {args.terrain} {args.duration:.0f} s"),
        "frames": stats.get("frames_processed"),
        "repeats": args.repeats,
        "image_every": args.image_every,
        "max_visual_rate_hz": args.max_rate or None,
        "null_s_median": round(base, 3),
        "rerun_s_median": round(with_viz, 3),
        "null_s": [round(x, 3) for x in null_s],
        "rerun_s": [round(x, 3) for x in rerun_s],
        "null_cpu_s_median": round(base_cpu, 3),
        "rerun_cpu_s_median": round(cpu_viz, 3),
        "logging_overhead_cpu": round(overhead, 4),
        "logging_overhead_wall": round(overhead_wall, 4),
        "target": 0.20,
        "meets_target": overhead <= 0.20,
        "rrd_mb": round(statistics.median(sizes) / 1e6, 1),
        **pipe,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['frames']} frames; processing with NullVisualizer {base_cpu:.2f} s CPU "
              f"({base:.2f} s wall), with RerunVisualizer -> .rrd {cpu_viz:.2f} s CPU "
              f"({with_viz:.2f} s wall); medians of {args.repeats}")  # fmt: skip
        print(f"logging overhead {overhead:+.1%} of processing CPU time, {overhead_wall:+.1%} "
              f"of wall time (target <= 20%): "
              f"{'met' if out['meets_target'] else 'NOT met'}; .rrd {out['rrd_mb']} MB")  # fmt: skip
        if pipe:
            print(f"vdga process: {pipe['pipeline_cpu_s_without_rrd']:.2f} s CPU without "
                  f"recording.rrd, {pipe['pipeline_cpu_s_with_rrd']:.2f} s with: overhead "
                  f"{pipe['pipeline_logging_overhead_cpu']:+.1%} ({pipe['pipeline_rrd_mb']} MB)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

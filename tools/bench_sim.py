"""Benchmark of the walk simulator: render + write a walk, against a ray-casting baseline.

Usage: .venv/bin/python tools/bench_sim.py [--duration 60] [--terrain level] [--threads 1]

Prints the wall and CPU time of ``simulate_walk`` (45 fps depth + intensity, 100 Hz IMU/FSR, truth,
ROS1 bag) and, measured in the same run as a baseline, the time of the bare Open3D ray casts
of the same frames (no noise model, no kinematics, no writing). Target (issue 3): a 60 s walk
renders in under 60 s on one core. ``--threads 1`` keeps Open3D on one thread; the CPU
time (``time.process_time``) is the one-core figure on a machine shared with other jobs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--terrain", default="level")
    ap.add_argument("--threads", type=int, default=1, help="Open3D ray-casting threads (0 = all)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of the full simulation (median)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from vdga.sim import WalkConfig, WalkSimulator, simulate_walk

    cfg = WalkConfig(terrain=args.terrain, duration_s=args.duration, seed=1)
    cfg = cfg.replace(depth=dataclasses.replace(cfg.depth, raycast_threads=args.threads))

    # Baseline: the same frames' poses, bare ray casts only.
    sim = WalkSimulator(cfg)
    n = int(np.ceil(sim.duration_s * cfg.depth.rate_hz))
    t = np.arange(n) / cfg.depth.rate_hz + cfg.mount.timeshift_cam_imu_s
    T_wc, _ = sim.camera_and_foot_pose(t)
    bodies = sim.body_poses(t)
    ren = sim.renderer
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(n):
        ren.true_depth(T_wc[i], [T[i] for T in bodies])
    base, base_cpu = time.perf_counter() - t0, time.process_time() - c0

    times, cpus = [], []
    size = 0
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "bench.bag"
            t0, c0 = time.perf_counter(), time.process_time()
            res = simulate_walk(out, cfg)
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            size = out.stat().st_size
    total = float(np.median(times))
    cpu = float(np.median(cpus))
    report = {
        "terrain": args.terrain,
        "duration_s": res.duration_s,
        "depth_frames": res.n_depth,
        "imu_samples": res.n_imu,
        "raycast_threads": args.threads,
        "simulate_walk_s": round(total, 2),
        "simulate_walk_cpu_s": round(cpu, 2),
        "per_frame_ms": round(1000 * total / res.n_depth, 2),
        "real_time_factor": round(total / res.duration_s, 3),
        "cpu_real_time_factor": round(cpu / res.duration_s, 3),
        "baseline_raycast_s": round(base, 2),
        "baseline_raycast_cpu_s": round(base_cpu, 2),
        "ratio_to_raycast": round(total / base, 2),
        "cpu_ratio_to_raycast": round(cpu / base_cpu, 2),
        "bag_mb": round(size / 1e6, 1),
        "target": "60 s walk in < 60 s (real_time_factor < 1)",
    }
    if args.json:
        print(json.dumps(report))
    else:
        for k, v in report.items():
            print(f"{k:>20}: {v}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python
"""End-to-end throughput and peak memory of `vdga process` on one core.

Target (issue 8): a 224x171, 45 fps recording processed at >= 450 frames/s (10x real time)
with peak memory < 500 MB whatever its length, measured on a 10-minute recording.

Each measurement runs in a fresh child process pinned to one CPU (``sched_setaffinity``) with
the numeric libraries limited to one thread; the child reports its own peak RSS
(``getrusage``, in MiB = 2**20 bytes; 500 MB = 477 MiB). In the same run, on the same core,
two baselines are measured: the decode floor (reading the depth frames and nothing else) and
the ground estimator alone on the first frames. Ratios against them hold on a loaded machine, where absolute numbers do not.

    .venv/bin/python tools/bench_pipeline.py                 # 10-minute + 1-minute walks
    .venv/bin/python tools/bench_pipeline.py --duration 120 --short 30
    .venv/bin/python tools/bench_pipeline.py --minutes 10 20 --default-only   # memory vs length

Peak memory "whatever the recording's length" is checked by the ratio of the peak RSS at two
lengths (1.0 = independent of length).

The simulated recordings are cached (``--cache``, default /tmp/vdga-bench-cache).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

_CHILD = r"""
import json, resource, sys, time
from pathlib import Path
mode, rec, mount, out, variant = sys.argv[1:6]
res = {}
t0 = time.perf_counter()
if mode == "process":
    import dataclasses
    import threading
    import vdga.pipeline as VP
    # Peak RSS per stage of the run: a thread samples /proc/self/statm every 20 ms and
    # charges it to the step running then (the pass's and the stages' methods are wrapped
    # to mark it).
    stage, peaks = ["start (imports, open)"], {}
    def _sample():
        while True:
            with open("/proc/self/statm") as f:
                mb = int(f.read().split()[1]) * resource.getpagesize() / 2**20
            peaks[stage[0]] = max(peaks.get(stage[0], 0.0), mb)
            time.sleep(0.02)
    def _mark(cls, name, label):
        fn = getattr(cls, name)
        def wrapped(self, *a, **k):
            stage[0] = label
            try:
                return fn(self, *a, **k)
            finally:
                stage[0] = "between stages"
        setattr(cls, name, wrapped)
    _mark(VP.StreamingPass, "run", "pass")
    _mark(VP.StreamingPass, "finish", "finish_pass")
    for _cls in (VP.TiltStage, VP.GroundCsvStage, VP.TruthStage, VP.GaitStage, VP.SeriesStage):
        for _name in ("segment", "finish"):
            _mark(_cls, _name, f"{_cls.__name__}.{_name}")
    threading.Thread(target=_sample, daemon=True).start()
    from vdga.config import VdgaConfig
    from vdga.pipeline import process_recording
    cfg = VdgaConfig()
    rrd, truth = "no_rrd" not in variant, "no_truth" not in variant
    cfg = cfg.replace(pipeline=dataclasses.replace(cfg.pipeline, rrd=rrd, truth_metrics=truth))
    r = process_recording(rec, out, mount=mount, config=cfg)
    res["summary_timing"] = r.summary["timing"]
    res["frames"] = r.summary["counts"]["depth"]
    res["duration_s"] = r.summary["duration_s"]
    res["stage_peak_rss_mb"] = {k: round(v, 1) for k, v in peaks.items()}
elif mode == "decode":
    from vdga.io import open_recording
    from vdga.records import StreamKind
    n = 0
    with open_recording(rec) as f:
        for _ in f.stream({StreamKind.DEPTH}):
            n += 1
    res["frames"] = n
elif mode == "ground":
    import numpy as np
    from vdga.geometry import camera_orientation
    from vdga.ground import NormalRansacGround
    from vdga.io import open_recording, read_mount
    from vdga.records import StreamKind
    m = read_mount(mount)
    n_max = int(out)
    with open_recording(rec) as f:
        cam = f.camera or m.camera
        imu = f.read_imu()
        frames = []
        for r in f.stream({StreamKind.DEPTH}):
            frames.append(r)
            if len(frames) >= n_max:
                break
    R, _ = camera_orientation(imu.stamp_ns, imu.quat_xyzw, np.array([r.stamp_ns for r in frames]), m)
    g = -R.as_matrix()[:, 2, :]
    import open3d as o3d
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    intr = o3d.camera.PinholeCameraIntrinsic(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy)
    radius = o3d.geometry.KDTreeSearchParamRadius(0.1)
    est = NormalRansacGround(random_state=0)
    t_v, t_o = [], []
    t0 = time.perf_counter()
    # Interleaved frame by frame, so the machine's load hits both alike (as bench_ground does).
    for r, gc in zip(frames, g):
        a = time.perf_counter()
        est.estimate(r.depth_m, cam, gravity_c=gc)
        b = time.perf_counter()
        img = o3d.geometry.Image(np.nan_to_num(r.depth_m, nan=0.0).astype(np.float32))
        pc = o3d.geometry.PointCloud.create_from_depth_image(img, intr, depth_scale=1.0, depth_trunc=1.0)
        d = pc.voxel_down_sample(0.03)
        d.estimate_normals(radius)
        if len(d.points) >= 3:
            d.segment_plane(0.05, 3, 100)
        c = time.perf_counter()
        t_v.append(b - a)
        t_o.append(c - b)
    res["frames"] = len(frames)
    res["vdga_ground_ms_median"] = 1e3 * float(np.median(t_v))
    res["vdga_ground_s"] = float(np.sum(t_v))
    res["open3d_ms_median"] = 1e3 * float(np.median(t_o))
res["wall_s"] = time.perf_counter() - t0
res["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print("RESULT " + json.dumps(res))
"""

_ONE_THREAD = {
    k: "1"
    for k in (
        "OMP_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
        "NUMEXPR_NUM_THREADS",
        "NUMBA_NUM_THREADS",
        "VECLIB_MAXIMUM_THREADS",
    )
}


def child(cpu: int, *args: str) -> dict:
    env = dict(os.environ, **_ONE_THREAD)
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, *args],
        env=env,
        capture_output=True,
        text=True,
        preexec_fn=lambda: os.sched_setaffinity(0, {cpu}),
        check=False,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise SystemExit(f"child failed ({proc.returncode}):\n{proc.stderr[-3000:]}")


def recording(cache: Path, duration_s: float) -> tuple[Path, Path]:
    from vdga.sim import WalkConfig, simulate_walk

    cache.mkdir(parents=True, exist_ok=True)
    path = cache / f"hallway_{duration_s:g}s.bag"
    mount = cache / f"hallway_{duration_s:g}s.mount.yaml"
    if not (path.exists() and mount.exists()):
        print(f"simulating {duration_s:g} s of hallway walking -> {path} (cached for next time)")
        t0 = time.perf_counter()
        tmp = cache / f".partial_{duration_s:g}s.bag"
        for p in (tmp, tmp.with_name(tmp.stem + ".mount.yaml")):
            p.unlink(missing_ok=True)
        simulate_walk(tmp, WalkConfig(terrain="hallway", duration_s=duration_s, seed=1))
        os.replace(tmp.with_name(tmp.stem + ".mount.yaml"), mount)
        os.replace(tmp, path)
        print(f"  {time.perf_counter() - t0:.0f} s")
    return path, mount


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--duration", type=float, default=600.0, help="long recording, seconds")
    ap.add_argument("--short", type=float, default=60.0, help="short recording (memory vs length)")
    ap.add_argument("--cache", type=Path, default=Path("/tmp/vdga-bench-cache"))
    ap.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: the last)")
    ap.add_argument("--ground-frames", type=int, default=2000, help="frames of the ground baseline")
    ap.add_argument(
        "--minutes",
        type=float,
        nargs=2,
        metavar=("A", "B"),
        help="the two lengths in minutes, e.g. 10 20 (instead of --duration/--short)",
    )
    ap.add_argument(
        "--default-only",
        action="store_true",
        help="only the default configuration at each length (no no-truth / no-rrd variants)",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.minutes:
        args.short, args.duration = sorted(60.0 * m for m in args.minutes)
    cpu = args.cpu if args.cpu is not None else max(os.sched_getaffinity(0))
    long_rec, long_mount = recording(args.cache, args.duration)
    short_rec, short_mount = recording(args.cache, args.short)
    out = args.cache / "out"
    print(f"pinned to CPU {cpu}, one thread per numeric library; load {os.getloadavg()[0]:.1f}")

    res: dict = {"cpu": cpu, "load_1min": os.getloadavg()[0]}
    print("running the baselines ...", flush=True)
    res["decode"] = child(cpu, "decode", str(long_rec), str(long_mount), "-", "-")
    res["ground_only"] = child(
        cpu, "ground", str(short_rec), str(short_mount), str(args.ground_frames), "-"
    )
    runs = (
        ("long", long_rec, long_mount, "default"),
        ("long", long_rec, long_mount, "no_truth"),
        ("long", long_rec, long_mount, "no_truth_no_rrd"),
        ("short", short_rec, short_mount, "default"),
    )
    if args.default_only:
        runs = tuple(r for r in runs if r[3] == "default")
    for name, rec, mount, variant in runs:
        key = f"{name}_{variant}"
        print(f"running {key} ...", flush=True)
        res[key] = child(cpu, "process", str(rec), str(mount), str(out / key), variant)

    def fps(r):
        return r["frames"] / r["wall_s"]

    real = 45.0
    lines = []
    d, g = res["decode"], res["ground_only"]
    lines.append(
        f"baseline decode only         {fps(d):7.0f} frames/s  ({d['frames']} frames, {d['peak_rss_mb']:.0f} MiB)"
    )
    g_fps = g["frames"] / g["vdga_ground_s"]
    load = g["open3d_ms_median"] / 3.5
    lines.append(
        f"baseline ground only         {g_fps:7.0f} frames/s  (median {g['vdga_ground_ms_median']:.2f} ms; "
        f"Open3D stock pipeline on the same frames {g['open3d_ms_median']:.2f} ms, "
        f"{g['open3d_ms_median'] / g['vdga_ground_ms_median']:.2f}x slower)"
    )
    lines.append(
        f"load factor: Open3D here {g['open3d_ms_median']:.2f} ms / 3.5 ms on an idle core (issue 4) "
        f"= {load:.2f}"
    )
    for key in ("long_default", "long_no_truth", "long_no_truth_no_rrd", "short_default"):
        if key not in res:
            continue
        r = res[key]
        e2e = fps(r)
        dp = r["summary_timing"].get("frames_per_s") or float("nan")
        lines.append(
            f"{key:<28} {e2e:7.0f} frames/s end to end ({e2e / real:5.1f}x real time, "
            f"{e2e / 450.0:4.2f} of the 450 target); depth pass {dp:.0f} frames/s; "
            f"{r['wall_s']:.1f} s for {r['duration_s']:.0f} s; peak RSS {r['peak_rss_mb']:.0f} MiB"
        )
    lr, sr = res["long_default"], res["short_default"]
    bare = res.get("long_no_truth_no_rrd")
    lines.append(
        f"end to end (default) scaled to an idle core by the load factor: {fps(lr) * load:.0f} frames/s "
        f"({fps(lr) * load / 450.0:.2f} of the target)"
        + (f"; without truth and .rrd: {fps(bare) * load:.0f} frames/s" if bare else "")
    )
    lines.append(
        f"ratios: end to end (default) / ground only = {fps(lr) / g_fps:.2f}; "
        f"peak RSS {args.duration:g} s / {args.short:g} s = {lr['peak_rss_mb'] / sr['peak_rss_mb']:.2f} "
        f"(1.0 = memory independent of length)"
    )
    ratio = lr["peak_rss_mb"] / sr["peak_rss_mb"]
    lines.append(
        f"peak RSS (default): {args.short / 60:g} min {sr['peak_rss_mb']:.0f} MiB, "
        f"{args.duration / 60:g} min {lr['peak_rss_mb']:.0f} MiB, ratio {ratio:.2f} "
        f"(target: < 500 MB and ~1.0 whatever the length)"
    )
    for key in ("short_default", "long_default"):
        st = res[key].get("stage_peak_rss_mb", {})
        lines.append(
            f"{key}: peak RSS by stage (MiB, as the peak): " + ", ".join(f"{k} {v:.0f}" for k, v in st.items())
        )
    for key in ("long_default", "long_no_truth_no_rrd"):
        if key not in res:
            continue
        t = res[key]["summary_timing"]
        per = t.get("ms_per_frame_by_stage", {})
        fixed = {
            k: t[k] for k in ("read_truth", "gait", "viz_series", "metrics", "figures") if k in t
        }
        lines.append(
            f"{key}: per frame "
            + ", ".join(f"{k} {v:.3f} ms" for k, v in per.items())
            + "; once "
            + ", ".join(f"{k} {v:.1f} s" for k, v in fixed.items())
            + f"; total {t.get('total', float('nan')):.1f} s"
        )
    if args.json:
        print(json.dumps(res, indent=2))
    print("\n".join(lines))


if __name__ == "__main__":
    main()

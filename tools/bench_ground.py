#!/usr/bin/env python
"""Per-frame time of vdga's ground estimator against Open3D's stock pipeline, same frames.

Open3D pipeline (single thread: OMP_NUM_THREADS=1 and ``o3d.utility.set_max_threads(1)``):
``PointCloud.create_from_depth_image`` (1 m truncation),
``voxel_down_sample(0.03)``, ``estimate_normals(KDTreeSearchParamRadius(0.1))``,
``segment_plane(0.05, 3, N)``. vdga: ``NormalRansacGround.estimate`` (default config, and
the dissertation preset). Frames: analytic depth images of a floor with boxes and a foot,
ToF-like noise, random camera poses on the shank (known true plane), at 224x171 (pico flexx)
and 640x480. The two pipelines run interleaved frame by frame so that the machine's load
(2 shared cores) hits both alike; medians and their ratio are printed, with both normal errors.
Wall time and process CPU time are both reported: on a loaded machine wall time is inflated
more for longer calls (preemption), CPU time is the fairer ratio.

    .venv/bin/python tools/bench_ground.py            # ~1 min
    .venv/bin/python tools/bench_ground.py --frames 40 --repeats 3 --json
"""

from __future__ import annotations

import os

# Single thread for every library, before numpy/open3d load their thread pools.
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vdga.geometry import PinholeCamera  # noqa: E402
from vdga.ground import (  # noqa: E402  # noqa: E402
    Box,
    GroundConfig,
    NormalRansacGround,
    Scene,
    camera_looking_down,
    render_depth_scene,
)


def make_frames(camera: PinholeCamera, n: int, seed: int):
    """(depth, true normal in C, true height, gravity in C) of n random shank-camera frames."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        T = camera_looking_down(
            rng.uniform(0.25, 0.5), rng.uniform(25, 70), roll_deg=rng.uniform(-8, 8)
        )
        boxes = [Box((-0.06, -0.12, 0.0), (0.06, 0.15, 0.09))]  # the foot
        for _ in range(3):
            c = rng.uniform([-0.5, 0.3], [0.5, 1.0])
            s = rng.uniform(0.05, 0.15, 2)
            boxes.append(
                Box(
                    (c[0] - s[0], c[1] - s[1], 0.0),
                    (c[0] + s[0], c[1] + s[1], rng.uniform(0.1, 0.3)),
                )
            )
        z = render_depth_scene(
            camera,
            T,
            Scene(boxes=tuple(boxes)),
            noise_m=0.003,
            noise_quadratic=0.01,
            dropout=0.02,
            rng=np.random.default_rng(seed * 1000 + k),
        )
        R = T[:3, :3]
        out.append(
            (z, R.T @ np.array([0.0, 0.0, 1.0]), float(T[2, 3]), R.T @ np.array([0, 0, -1.0]))
        )
    return out


def angle_deg(a, b) -> float:
    a = np.asarray(a, float)
    if not np.all(np.isfinite(a)):
        return float("nan")
    a = a / np.linalg.norm(a)
    return float(np.degrees(np.arccos(np.clip(abs(a @ b), -1.0, 1.0))))


class Open3DPipeline:
    """The stock Open3D chain on one frame; returns the plane normal (C) and height."""

    def __init__(self, camera: PinholeCamera, iterations: int, seed: int = 0) -> None:
        import open3d as o3d

        self.o3d = o3d
        # OMP_NUM_THREADS alone leaves Open3D a second (TBB) worker; this makes it one thread.
        if hasattr(o3d.utility, "set_max_threads"):
            o3d.utility.set_max_threads(1)
        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
        o3d.utility.random.seed(seed)
        self.intr = o3d.camera.PinholeCameraIntrinsic(
            camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy
        )
        self.iterations = iterations
        self.radius = o3d.geometry.KDTreeSearchParamRadius(0.1)

    def image(self, z):
        return self.o3d.geometry.Image(np.nan_to_num(z, nan=0.0).astype(np.float32))

    def run(self, img):
        o3d = self.o3d
        pc = o3d.geometry.PointCloud.create_from_depth_image(
            img, self.intr, depth_scale=1.0, depth_trunc=1.0
        )
        d = pc.voxel_down_sample(0.03)
        d.estimate_normals(self.radius)
        if len(d.points) < 3:
            return np.full(3, np.nan), float("nan")
        plane, _ = d.segment_plane(0.05, 3, self.iterations)
        n = np.asarray(plane[:3])
        s = np.linalg.norm(n)
        n, h = n / s, plane[3] / s
        if h < 0:
            n, h = -n, -h
        return n, h


def bench(camera: PinholeCamera, frames, repeats: int, iterations: int, label: str) -> dict:
    o3d_pipe = Open3DPipeline(camera, iterations)
    imgs = [o3d_pipe.image(f[0]) for f in frames]
    ests = {
        "vdga": NormalRansacGround(random_state=0),
        "vdga_gravity": NormalRansacGround(random_state=0),
        "vdga_dissertation": NormalRansacGround(config=GroundConfig.dissertation(), random_state=0),
    }
    times = {k: [] for k in ["open3d", *ests]}
    cpu = {k: [] for k in times}
    errs = {k: [] for k in times}
    herrs = {k: [] for k in times}
    perf = time.perf_counter
    # CPU time of the process as well as wall time: with one thread per library, CPU time is
    # the work done, and on a shared machine it is much less noisy than wall time.
    tcpu = time.process_time
    for rep in range(repeats + 1):  # repetition 0 warms caches and is not counted
        for i, (z, n_true, h_true, g_c) in enumerate(frames):
            c0, t0 = tcpu(), perf()
            n, h = o3d_pipe.run(imgs[i])
            t1, c1 = perf(), tcpu()
            if rep:
                times["open3d"].append(t1 - t0)
                cpu["open3d"].append(c1 - c0)
                errs["open3d"].append(angle_deg(n, n_true))
                herrs["open3d"].append(abs(h - h_true))
            for name, est in ests.items():
                g = g_c if name == "vdga_gravity" else None
                est.reset()  # no previous-frame seed: frames are independent here
                c0, t0 = tcpu(), perf()
                est.estimate(z, camera, gravity_c=g)
                t1, c1 = perf(), tcpu()
                if rep:
                    times[name].append(t1 - t0)
                    cpu[name].append(c1 - c0)
                    p = est.plane_
                    errs[name].append(angle_deg(p.normal_c, n_true) if p.ok else float("nan"))
                    herrs[name].append(abs(p.height_m - h_true) if p.ok else float("nan"))
    res = {"size": label, "frames": len(frames), "repeats": repeats, "stride": ests["vdga"].stride_}
    base = np.median(times["open3d"])
    base_cpu = np.median(cpu["open3d"])
    for k in times:
        e = np.asarray(errs[k])
        res[k] = {
            "median_ms": 1e3 * float(np.median(times[k])),
            "speedup_vs_open3d": float(base / np.median(times[k])),
            "median_cpu_ms": 1e3 * float(np.median(cpu[k])),
            "cpu_speedup_vs_open3d": float(base_cpu / np.median(cpu[k])),
            "normal_err_median_deg": float(np.nanmedian(e)),
            "normal_err_p95_deg": float(np.nanpercentile(e, 95)),
            "height_err_median_mm": 1e3 * float(np.nanmedian(herrs[k])),
            "failed_frames": int(np.isnan(e).sum()) // max(repeats, 1),
        }
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30, help="frames per size")
    ap.add_argument("--repeats", type=int, default=3, help="timed passes over the frames")
    ap.add_argument("--iterations", type=int, default=100, help="Open3D segment_plane iterations")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a = ap.parse_args(argv)
    cams = {
        "224x171": PinholeCamera.from_fov(224, 171, 62.0, 45.0),
        "640x480": PinholeCamera.from_fov(640, 480, 62.0, 48.5),
    }
    results = []
    for label, cam in cams.items():
        frames = make_frames(cam, a.frames, a.seed)
        results.append(bench(cam, frames, a.repeats, a.iterations, label))
    if a.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{'size':8s} {'pipeline':18s} {'wall ms':>8s} {'x open3d':>8s} {'cpu ms':>7s} {'x open3d':>8s} "
          f"{'n err med':>9s} {'n err p95':>9s} {'h err mm':>8s} {'failed':>6s}")  # fmt: skip
    for r in results:
        for k in ("open3d", "vdga", "vdga_gravity", "vdga_dissertation"):
            v = r[k]
            print(
                f"{r['size']:8s} {k:18s} {v['median_ms']:8.3f} {v['speedup_vs_open3d']:8.2f} "
                f"{v['median_cpu_ms']:7.3f} {v['cpu_speedup_vs_open3d']:8.2f} "
                f"{v['normal_err_median_deg']:9.3f} {v['normal_err_p95_deg']:9.3f} "
                f"{v['height_err_median_mm']:8.2f} {v['failed_frames']:6d}"
            )
        print(
            f"{r['size']:8s} (vdga pixel stride {r['stride']}, {r['frames']} frames x {r['repeats']})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

#!/usr/bin/env python
"""Like-for-like speed and accuracy of the ground fit against Open3D, on simulated walks.

Headline (issue 15): per-frame CPU time (``time.thread_time``, one thread: OMP/OpenBLAS,
``cv2.setNumThreads(1)``, ``o3d.utility.set_max_threads(1)``) and the camera-frame normal
error against the simulator's truth, on the same frames of level, clutter and ramp:6 walks,
at 224x171 (the pico flexx) and 640x480, with every pipeline called on frame i before any
is called on frame i + 1 (interleaved, so the machine's load hits all alike). Pipelines:

- ``open3d full``: the dissertation's chain on every pixel: ``create_from_depth_image`` (1 m
  truncation), ``voxel_down_sample(0.03)``, ``estimate_normals(KDTreeSearchParamRadius(0.1))``,
  ``segment_plane(0.05, 3, 100)``.
- ``open3d stride``: the same chain on the points vdga uses: every ``s``-th pixel (``s`` =
  vdga's automatic stride), back-projected with the camera's undistorted rays (numpy, timed),
  ``Vector3dVector``, ``voxel_down_sample(0.03)``, 45 mm normal radius, ``segment_plane``.
- ``vdga voxel``: ``NormalRansacGround`` with ``method="voxel"`` (the previous default).
- ``vdga image``: ``NormalRansacGround()`` (the default: the organised-image method).

vdga gets the IMU's gravity prior (what ``vdga process`` passes); Open3D has no such input.
Errors are over frames whose truth says the ground is visible (a failed frame is counted,
not scored). Open3D full uses the pinhole intrinsics without distortion (its API has none).

    .venv/bin/python tools/bench_ground.py                 # ~3-4 min (simulates once)
    .venv/bin/python tools/bench_ground.py --frames 150 --sizes 224x171 --json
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

WALKS = ("level", "clutter", "ramp:6")
SIZES = {
    "224x171": {},
    # Same field of view, VGA (fx scaled by 640 / 224).
    "640x480": {"width": 640, "height": 480, "fx": 585.7, "fy": 585.7, "cx": 320.8, "cy": 243.1},
}


def simulate(work: Path, terrain: str, size: str, duration_s: float, seed: int) -> Path:
    """A cached simulated walk (``vdga.sim.simulate_walk``)."""
    from dataclasses import replace

    from vdga.sim import WalkConfig, simulate_walk

    path = work / f"{terrain.replace(':', '')}_{size}_{duration_s:g}s_s{seed}.bag"
    if not path.exists():
        cfg = WalkConfig(terrain=terrain, duration_s=duration_s, seed=seed)
        if SIZES[size]:
            cfg = replace(cfg, depth=replace(cfg.depth, **SIZES[size]))
        work.mkdir(parents=True, exist_ok=True)
        simulate_walk(path, cfg)
    return path


def load(path: Path, n_frames: int):
    """Frames (depth, true normal in C, gravity prior in C or None), evenly spread, with the
    ground visible; and the camera."""
    from vdga.ground import GroundPass
    from vdga.io import open_recording, read_mount
    from vdga.pipeline import imu_orientation_series
    from vdga.records import DepthFrame, StreamKind

    mount = read_mount(path.with_name(path.stem + ".mount.yaml"))
    with open_recording(path) as rec:
        camera = rec.camera
        truth = rec.read_truth()
        imu = rec.read_imu()
        frames = [r for r in rec.stream({StreamKind.DEPTH}) if isinstance(r, DepthFrame)]
    fin = imu.finite
    imu_t, imu_q = imu_orientation_series(
        imu.stamp_ns[fin], imu.quat_xyzw[fin], imu.accel_m_s2[fin], imu.gyro_rad_s[fin]
    )
    st = np.array([f.stamp_ns for f in frames], dtype=np.int64)

    def at(series):
        i = np.searchsorted(series.stamp_ns, st).clip(0, len(series.stamp_ns) - 1)
        return series.values[i]

    T_wc = at(truth.camera_pose)
    gp = at(truth.ground_plane)
    vis = at(truth.ground_visible).astype(bool)
    n_w = gp[:, :3] / np.linalg.norm(gp[:, :3], axis=1, keepdims=True)
    n_c = np.einsum("nji,nj->ni", T_wc[:, :3, :3], n_w)  # R_WC^T n_W
    R = GroundPass(camera=camera, mount=mount).orientations(imu_t, imu_q, st)
    idx = np.flatnonzero(vis)
    idx = idx[np.linspace(0, idx.size - 1, min(n_frames, idx.size)).astype(int)]
    out = []
    for i in idx:
        g = -R[i][2] if np.isfinite(R[i][0, 0]) else None
        out.append((frames[i].depth_m, n_c[i], g))
    return out, camera


def angle_deg(a, b) -> float:
    a = np.asarray(a, float)
    if not np.all(np.isfinite(a)):
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(abs(a @ b) / np.linalg.norm(a), -1.0, 1.0))))


class Open3DFull:
    """The stock Open3D chain on the whole depth image (the dissertation's parameters)."""

    def __init__(self, camera, iterations: int = 100) -> None:
        import open3d as o3d

        self.o3d = o3d
        self.intr = o3d.camera.PinholeCameraIntrinsic(
            camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy
        )
        self.radius = o3d.geometry.KDTreeSearchParamRadius(0.1)
        self.iterations = iterations

    def prepare(self, z):
        return self.o3d.geometry.Image(np.nan_to_num(z, nan=0.0).astype(np.float32))

    def run(self, img):
        pc = self.o3d.geometry.PointCloud.create_from_depth_image(
            img, self.intr, depth_scale=1.0, depth_trunc=1.0
        )
        return _segment(pc.voxel_down_sample(0.03), self.radius, self.iterations)


class Open3DStride:
    """The Open3D chain on vdga's strided, cropped, undistorted back-projection."""

    def __init__(self, camera, stride: int, iterations: int = 100) -> None:
        import open3d as o3d

        self.o3d = o3d
        self.s = stride
        self.rays = np.ascontiguousarray(camera.rays[::stride, ::stride])
        self.radius = o3d.geometry.KDTreeSearchParamRadius(0.045)
        self.iterations = iterations

    def prepare(self, z):
        return z

    def run(self, z):
        zs = z[:: self.s, :: self.s]
        m = (zs > 0.05) & (zs <= 1.0)
        pts = (self.rays[m] * zs[m][:, None]).astype(np.float64)
        pc = self.o3d.geometry.PointCloud(self.o3d.utility.Vector3dVector(pts))
        return _segment(pc.voxel_down_sample(0.03), self.radius, self.iterations)


def _segment(d, radius, iterations):
    if len(d.points) < 3:
        return np.full(3, np.nan)
    d.estimate_normals(radius)
    plane, _ = d.segment_plane(0.05, 3, iterations)
    return np.asarray(plane[:3]) / np.linalg.norm(plane[:3])


def bench(frames, camera, repeats: int) -> dict:
    import cv2
    import open3d as o3d

    from vdga.ground import GroundConfig, NormalRansacGround

    cv2.setNumThreads(1)
    # OMP_NUM_THREADS alone leaves Open3D a second (TBB) worker; this makes it one thread.
    if hasattr(o3d.utility, "set_max_threads"):
        o3d.utility.set_max_threads(1)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    o3d.utility.random.seed(0)
    image = NormalRansacGround(random_state=0)
    voxel = NormalRansacGround(config=GroundConfig(method="voxel"), random_state=0)
    image.estimate(frames[0][0], camera)
    stride = image.stride_
    pipes = {
        "open3d full": Open3DFull(camera),
        "open3d stride": Open3DStride(camera, stride),
    }
    inputs = {k: [p.prepare(f[0]) for f in frames] for k, p in pipes.items()}
    names = [*pipes, "vdga voxel", "vdga image"]
    cpu = {k: [] for k in names}
    err = {k: [] for k in names}
    tc = time.thread_time
    for rep in range(repeats + 1):  # repetition 0 warms caches and is not counted
        for est in (image, voxel):
            est.reset()  # consecutive frames of the walk: the previous-plane seed as in use
        for i, (z, n_true, g) in enumerate(frames):
            for name in names:
                if name in pipes:
                    c0 = tc()
                    n = pipes[name].run(inputs[name][i])
                    c1 = tc()
                else:
                    est = image if name == "vdga image" else voxel
                    c0 = tc()
                    est.estimate(z, camera, gravity_c=g)
                    c1 = tc()
                    n = est.plane_.normal_c
                if rep:
                    cpu[name].append(c1 - c0)
                    err[name].append(angle_deg(n, n_true))
    res = {"frames": len(frames), "repeats": repeats, "stride": stride}
    base = float(np.median(cpu["open3d stride"]))
    for k in names:
        e = np.asarray(err[k][: len(frames)])  # errors repeat across passes (same seed)
        t = float(np.median(cpu[k]))
        res[k] = {
            "cpu_ms": 1e3 * t,
            "x_vs_open3d_stride": base / t,
            "err_median_deg": float(np.nanmedian(e)),
            "err_p95_deg": float(np.nanpercentile(e, 95)),
            "failed": int(np.isnan(e).sum()),
        }
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per walk (ground visible)")
    ap.add_argument("--repeats", type=int, default=2, help="timed passes over the frames")
    ap.add_argument("--duration", type=float, default=20.0, help="walk length, s (224x171)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--walks", default=",".join(WALKS))
    ap.add_argument("--sizes", default=",".join(SIZES))
    ap.add_argument("--work", type=Path, default=Path("/tmp/vdga_bench_ground"))
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    a = ap.parse_args(argv)
    results = []
    for size in a.sizes.split(","):
        # VGA walks are simulated shorter (rendering costs ~8x more per frame).
        dur = a.duration if size == "224x171" else min(a.duration, 10.0)
        for walk in a.walks.split(","):
            frames, camera = load(simulate(a.work, walk, size, dur, a.seed), a.frames)
            r = bench(frames, camera, a.repeats)
            r.update(size=size, walk=walk)
            results.append(r)
            if not a.json:
                _print(r)
    if a.json:
        print(json.dumps(results, indent=2))
    return 0


def _print(r: dict) -> None:
    print(
        f"\n{r['size']} {r['walk']} ({r['frames']} frames x {r['repeats']}, stride {r['stride']})"
    )
    print(f"  {'pipeline':14s} {'cpu ms':>7s} {'x o3d-stride':>12s} {'err med':>8s} {'err p95':>8s} {'failed':>6s}")  # fmt: skip
    for k in ("open3d full", "open3d stride", "vdga voxel", "vdga image"):
        v = r[k]
        print(
            f"  {k:14s} {v['cpu_ms']:7.3f} {v['x_vs_open3d_stride']:12.2f} "
            f"{v['err_median_deg']:8.3f} {v['err_p95_deg']:8.3f} {v['failed']:6d}"
        )
    sys.stdout.flush()


if __name__ == "__main__":
    raise SystemExit(main())

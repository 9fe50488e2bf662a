"""Evaluate the depth odometry against simulator truth on short simulated walks.

Simulates each terrain (or takes existing recordings), runs ``vdga map``'s pipeline
(:func:`vdga.cli._map.map_recording`) and prints, per walk, the drift against
``/truth/camera_pose``: relative pose error over 1 m segments, final drift, vertical error,
rotation error, and the ground map's consistency (distance of the map points to the true
level floor, for ``level``/``clutter``). Two baselines run on the same frames: the IMU
rotation alone with no translation (``imu-still``) and ICP without the IMU guess (``icp``).

Usage::

    .venv/bin/python tools/eval_odometry.py                       # level clutter hallway stairs, 5 s
    .venv/bin/python tools/eval_odometry.py --terrain level --duration 10 --json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np


def truth_at(truth, stamps):
    tp = truth.camera_pose
    idx = np.searchsorted(tp.stamp_ns, stamps)
    idx = np.clip(idx, 0, len(tp.stamp_ns) - 1)
    if not np.array_equal(tp.stamp_ns[idx], stamps):
        raise SystemExit("truth camera poses are not at the depth stamps")
    return tp.values[idx]


def evaluate(bag: Path, config=None, label: str = "kiss+imu") -> dict:
    from vdga.cli import map_recording
    from vdga.io import open_recording, read_mount
    from vdga.odometry import relative_pose_error, trajectory_errors

    mount_path = bag.with_name(bag.name.removesuffix(bag.suffix) + ".mount.yaml")
    mount = read_mount(mount_path) if mount_path.exists() else None
    if label == "icp":
        mount = None
    with open_recording(bag) as rec:
        odo, info = map_recording(rec, mount, config)
        truth = rec.read_truth()
    G = truth_at(truth, odo.stamp_ns_)
    T = odo.T_world_cam_
    if label == "icp":
        # No IMU: the estimate's world is the first camera frame; express it in truth's W.
        T = G[0] @ T
    te = trajectory_errors(T, G)
    rpe = relative_pose_error(T, G, 1.0)
    # Ground map consistency: level, clutter and hallway floors are z = 0 in the truth W
    # (stairs and ramps are not: their numbers are reported but mean nothing).
    gm = (
        odo.ground_map_ - T[0, :3, 3] + G[0, :3, 3]
        if label != "icp"
        else odo.ground_map_ @ G[0, :3, :3].T + G[0, :3, 3]
    )
    z = np.abs(gm[:, 2])
    return {
        "walk": bag.stem, "method": label, "frames": info["frames"],
        "ms_per_frame": 1e3 * info["seconds"] / info["frames"],
        "path_m": te["path_m"], "final_error_m": te["final_error_m"],
        "final_drift_pct": te["final_drift_pct"], "horizontal_final_m": te["horizontal_final_m"],
        "vertical_final_m": te["vertical_final_m"], "vertical_rms_m": te["vertical_rms_m"],
        "rotation_median_deg": te["rotation_median_deg"],
        "rotation_p95_deg": te["rotation_p95_deg"], "tilt_median_deg": te["tilt_median_deg"],
        "rpe_translation_pct": rpe["translation_pct"], "rpe_rotation_deg_per_m": rpe["rotation_deg_per_m"],
        "rpe_scale_ratio": rpe["scale_ratio"],
        "ground_map_points": len(gm),
        "ground_map_z_median_m": float(np.median(z)) if z.size else float("nan"),
        "ground_map_z_p95_m": float(np.percentile(z, 95)) if z.size else float("nan"),
    }  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "bags", nargs="*", type=Path, help="Existing simulated recordings (with truth)."
    )
    ap.add_argument("--terrain", nargs="*", default=["level", "clutter", "hallway", "stairs"])
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--methods", nargs="*", default=["kiss+imu", "imu-still", "icp"])
    ap.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="FIELD=VALUE",
        help="Override OdometryConfig fields, e.g. velocity_damping=0.5.",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from vdga.odometry import OdometryConfig
    from vdga.sim import WalkConfig, simulate_walk

    base = OdometryConfig()
    over = {}
    for item in args.set:
        k, v = item.split("=", 1)
        cur = getattr(base, k)
        over[k] = (v.lower() in ("1", "true")) if isinstance(cur, bool) else type(cur)(v)
    cfg = dataclasses.replace(base, **over)
    configs = {
        "kiss+imu": cfg,
        "imu-still": dataclasses.replace(cfg, velocity_damping=0.0, max_iterations=1,
                                         fix_imu_rotation=True, convergence=1e9),
        "icp": cfg,
    }  # fmt: skip
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        bags = list(args.bags)
        if not bags:
            for t in args.terrain:
                p = Path(tmp) / f"{t.replace(':', '_')}.bag"
                simulate_walk(p, WalkConfig(terrain=t, duration_s=args.duration, seed=args.seed))
                bags.append(p)
        for bag in bags:
            for m in args.methods:
                rows.append(evaluate(bag, configs[m], m))
                if not args.json:
                    r = rows[-1]
                    print(
                        f"{r['walk']:8s} {m:9s} path {r['path_m']:.2f} m: final {r['final_error_m']:.2f} m "
                        f"({r['final_drift_pct']:.0f}%; horiz {r['horizontal_final_m']:.2f}, vert "
                        f"{r['vertical_final_m']:+.3f}, vert rms {r['vertical_rms_m']:.3f}) | RPE@1m "
                        f"{r['rpe_translation_pct']:.0f}% scale {r['rpe_scale_ratio']:.2f} "
                        f"{r['rpe_rotation_deg_per_m']:.1f} deg/m | rot med {r['rotation_median_deg']:.2f} "
                        f"p95 {r['rotation_p95_deg']:.2f} tilt {r['tilt_median_deg']:.2f} deg | map z "
                        f"med {1e3 * r['ground_map_z_median_m']:.0f} p95 "
                        f"{1e3 * r['ground_map_z_p95_m']:.0f} mm | {r['ms_per_frame']:.0f} ms/frame",
                        flush=True,
                    )  # fmt: skip
    if args.json:
        json.dump({"config": dataclasses.asdict(cfg), "results": rows}, sys.stdout, indent=2)
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())

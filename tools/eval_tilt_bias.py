#!/usr/bin/env python
"""World-frame tilt error budget of the IMU orientation: what the accelerometer bias costs.

On a straight walk the shank swings about its lateral axis, so a constant accelerometer bias
``b_S`` seen through the orientation is (nearly) constant in the world and looks exactly like
a tilt of the floor: no fit on the walk alone can tell them apart. This tool measures, on
IMU-only simulated walks (``vdga.sim.WalkSimulator``, no rendering, seconds per walk), the
inclination error of the orientation through vdga's offline chain (``TiltBiasCorrector`` then
the 20 s gyro smoother, as ``vdga process`` does), with the bias

- ``estimated``: from the walk itself (the default without a bias file);
- ``calibrated``: from a simulated 12-pose static recording of the same device
  (``vdga.sim.make_static_poses`` with the walk's bias, its own noise) through
  ``vdga.calib.AccelBiasCalibrator`` -- what ``vdga calibrate-accel`` + ``--accel-bias`` do;
- ``true``: the simulator's bias itself (the floor that the rest of the chain sets).

The error is the angle between the corrected and the true world up seen in S, degrees, over
all IMU samples (the world-normal error of a perfect camera-frame plane). Pooled over seeds.

    .venv/bin/python tools/eval_tilt_bias.py                      # 8 seeds x 4 walks, ~2 min
    .venv/bin/python tools/eval_tilt_bias.py --seeds 3 --terrains level --duration 30
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

VARIANTS = ("estimated", "calibrated", "true")


def walk_imu(terrain: str, seed: int, duration_s: float):
    from vdga.sim import WalkConfig, WalkSimulator

    sim = WalkSimulator(WalkConfig(terrain=terrain, duration_s=duration_s, seed=seed))
    ws = list(sim.windows(render=False))

    def cat(k):
        return np.concatenate([getattr(w, k) for w in ws])

    R_true = Rotation.from_matrix(cat("T_world_imu")[:, :3, :3])
    return (
        sim.imu_model.accel_bias,
        cat("imu_stamp_ns"),
        cat("quat_xyzw"),
        cat("gyro_rad_s"),
        cat("accel_m_s2"),
        R_true,
    )


def calibrate(bias_m_s2: np.ndarray, seed: int) -> np.ndarray:
    """The bias AccelBiasCalibrator finds on a 12-pose static recording of the device."""
    from vdga.calib import AccelBiasCalibrator
    from vdga.sim import ImuSimConfig, StaticPosesConfig, make_static_poses

    seq = make_static_poses(
        StaticPosesConfig(
            seed=1000 + seed, imu=ImuSimConfig(accel_bias_m_s2=tuple(map(float, bias_m_s2)))
        )
    )
    return AccelBiasCalibrator().fit(seq.stamp_ns, seq.accel_m_s2, seq.gyro_rad_s).accel_bias_m_s2_


def up_err_deg(quat_xyzw: np.ndarray, R_true: Rotation) -> np.ndarray:
    ez = np.array([0.0, 0.0, 1.0])
    g1 = Rotation.from_quat(quat_xyzw).inv().apply(ez)
    g2 = R_true.inv().apply(ez)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", g1, g2), -1.0, 1.0)))


def chain(t, q, gyro, accel, bias):
    """vdga process's offline orientation: tilt correction, then the 20 s gyro smoother."""
    from vdga.geometry import TiltBiasCorrector, smooth_if_consistent

    q_c = TiltBiasCorrector(accel_bias_m_s2=bias).fit(t, q, accel).correct(t, q)
    q_s, _ = smooth_if_consistent(t, q_c, gyro)
    return q_c if q_s is None else q_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per walk")
    ap.add_argument("--terrains", default="level,ramp:6,stairs,hallway")
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args(argv)
    pooled: dict = {}
    rows = []
    for terrain in a.terrains.split(","):
        for seed in range(1, a.seeds + 1):
            b, t, q, g, acc, R_true = walk_imu(terrain, seed, a.duration)
            b_cal = calibrate(b, seed)
            row = {"terrain": terrain, "seed": seed, "bias_m_s2": b.tolist(),
                   "calibrated_error_m_s2": float(np.linalg.norm(b_cal - b))}  # fmt: skip
            line = f"{terrain:8s} s{seed} |b| {np.linalg.norm(b):.3f} (cal err {row['calibrated_error_m_s2']:.4f})"
            for name, bias in zip(VARIANTS, (None, b_cal, b), strict=True):
                e = up_err_deg(chain(t, q, g, acc, bias), R_true)
                e = e[np.isfinite(e)]
                pooled.setdefault((terrain, name), []).append(e)
                pooled.setdefault(
                    ("straight" if terrain != "hallway" else "turning", name), []
                ).append(e)
                row[name] = {"median": float(np.median(e)), "p95": float(np.percentile(e, 95))}
                line += f" | {name} {row[name]['median']:.2f}/{row[name]['p95']:.2f}"
            rows.append(row)
            print(line, flush=True)
    print("\npooled median / p95 [deg] (worst recording's median)")
    summary = {}
    for (terrain, name), es in pooled.items():
        e = np.concatenate(es)
        summary[f"{terrain}/{name}"] = s = {
            "median": float(np.median(e)), "p95": float(np.percentile(e, 95)),
            "worst_median": float(max(np.median(x) for x in es)), "recordings": len(es),
        }  # fmt: skip
        print(
            f"  {terrain:9s} {name:10s} {s['median']:.3f} / {s['p95']:.3f}  ({s['worst_median']:.3f})"
        )
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "pooled": summary}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

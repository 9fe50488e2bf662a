"""Benchmark of vdga.calib: accuracy and runtime of `vdga calibrate` on simulated recordings.

For each scenario, simulates a calibration recording with a known mount (``vdga.sim``;
224x171 intensity at 30 fps, IMU at 100 Hz; not timed), then runs the calibration exactly as
``vdga calibrate`` does (read the bag, detect the board in every frame, poses, trajectory,
closed-form start, joint refinement) and prints:

- runtime per stage and in total (wall clock, and CPU time of the process: the machine is
  shared, so the CPU time is the steadier number), and the ratio to the recording's length
  (target: a 60 s recording in under 60 s), against the baseline of only decoding the
  intensity frames of the same bag in the same run;
- errors against the true mount: rotation (deg; target < 0.1), time offset (ms; target < 1),
  lever arm per axis (mm; target < 5 when identified, "unidentified" when not excited),
  with the reported 1-sigma, and the warnings;
- the same errors for two baselines computed in the same run: the closed-form start alone
  (rate cross-correlation + Kabsch) and the joint fit with the dissertation's fixed weights
  (0.2, 5, 10).

Scenarios: ``normal`` (brisk hand-held motion), ``weak-z`` / ``weak-x`` (barely any rotation
about one camera axis), ``gentle`` (slow motion that does not excite the lever arm).

    .venv/bin/python tools/bench_calib.py                         # 60 s, seeds 1-3 normal + weak-z + gentle
    .venv/bin/python tools/bench_calib.py --duration 15 --scenarios normal --seeds 1
    .venv/bin/python tools/bench_calib.py --json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET = (
    Path(__file__).resolve().parents[1] / "calibration" / "targets" / "checkerboard_5x6_30mm.yaml"
)
SCENARIOS = {
    "normal": {},
    "weak-z": {"weak_axis": "z"},
    "weak-x": {"weak_axis": "x"},
    "gentle": {"motion_scale": 0.15},
}


def _errors(R_cam_imu, p_cam_imu, identified, timeshift, truth) -> dict:
    rot = float(np.degrees((R_cam_imu.inv() * truth.R_cam_imu).magnitude()))
    lever = (np.asarray(p_cam_imu) - truth.p_cam_imu_m) * 1e3
    return {
        "rotation_deg": rot,
        "timeshift_ms": float((timeshift - truth.timeshift_cam_imu_s) * 1e3),
        "lever_arm_mm": [
            float(v) if ok else "unidentified" for v, ok in zip(lever, identified, strict=True)
        ],
    }


def run(scenario: str, seed: int, duration: float, workdir: Path) -> dict:
    from scipy.spatial.transform import Rotation

    from vdga.calib import CalibrationConfig, calibrate_mount, detect_sequence
    from vdga.io import open_recording, read_target
    from vdga.records import StreamKind
    from vdga.sim import CalibrationSimConfig, simulate_calibration

    cfg = CalibrationSimConfig(duration_s=duration, seed=seed, **SCENARIOS[scenario])
    bag = workdir / f"{scenario}_{seed}.bag"
    t = time.perf_counter()
    sim = simulate_calibration(bag, cfg)
    t_sim = time.perf_counter() - t
    truth = sim.mount
    target = read_target(TARGET)

    # Baseline: decoding the intensity frames only.
    t = time.perf_counter()
    with open_recording(bag) as rec:
        n = sum(1 for _ in rec.stream({StreamKind.INTENSITY}))
    t_decode = time.perf_counter() - t

    t0 = time.perf_counter()
    c0 = time.process_time()
    with open_recording(bag) as rec:
        camera = rec.camera
        frames = ((f.stamp_ns, f.intensity) for f in rec.stream({StreamKind.INTENSITY}))
        det = detect_sequence(frames, target)
        t_detect = time.perf_counter() - t0
        imu = rec.read_imu()
    res = calibrate_mount(det, imu.stamp_ns, imu.gyro_rad_s, imu.accel_m_s2, imu.quat_xyzw,
                          target, camera=camera)  # fmt: skip
    total = time.perf_counter() - t0
    cpu = time.process_time() - c0
    c = res.calibrator

    out = {
        "scenario": scenario,
        "seed": seed,
        "duration_s": duration,
        "frames": n,
        "detected": len(det.corners_px),
        "runtime_s": {
            "total": total,
            "total_cpu": cpu,
            "read+detect": t_detect,
            **res.timings_s,
            "baseline_decode_only": t_decode,
            "simulation(not counted)": t_sim,
        },
        "runtime_per_recording_s": total / duration,
        "ratio_to_decode_only": total / t_decode,
        "result": _errors(
            c.R_cam_imu_, c.p_cam_imu_m_, c.lever_arm_identified_, c.timeshift_cam_imu_s_, truth
        ),
        "std": {
            "rotation_deg": c.std_["rotation_deg"],
            "timeshift_ms": c.std_["timeshift_s"] * 1e3,
            "lever_arm_mm": [v * 1e3 for v in c.std_["lever_arm_m"]],
        },
        "warnings": c.warnings_,
        "orientation_mae_deg": c.residuals_.get("orientation_mae_deg"),
    }
    ini = c.initial_
    out["baseline_closed_form"] = _errors(
        Rotation.from_quat(ini["R_cam_imu_xyzw"]), ini["lever_arm_m"], [True] * 3,
        ini["timeshift_s"], truth,
    )  # fmt: skip
    t = time.perf_counter()
    fixed = calibrate_mount(det, imu.stamp_ns, imu.gyro_rad_s, imu.accel_m_s2, imu.quat_xyzw,
                            target, camera=camera,
                            config=CalibrationConfig(weights=(0.2, 5.0, 10.0))).calibrator  # fmt: skip
    out["baseline_dissertation_weights"] = _errors(
        fixed.R_cam_imu_, fixed.p_cam_imu_m_, fixed.lever_arm_identified_,
        fixed.timeshift_cam_imu_s_, truth,
    )  # fmt: skip
    out["baseline_dissertation_weights"]["fit_s"] = time.perf_counter() - t
    return out


def _fmt_lever(v) -> str:
    return ", ".join("unid." if isinstance(x, str) else f"{x:+.2f}" for x in v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="recording length, s")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--scenarios", nargs="+", default=["normal", "weak-z", "gentle"],
                    choices=sorted(SCENARIOS))  # fmt: skip
    ap.add_argument("--json", action="store_true", help="print all results as JSON")
    args = ap.parse_args(argv)

    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_calib_") as tmp:
        for sc in args.scenarios:
            seeds = args.seeds if sc == "normal" else args.seeds[:1]
            for seed in seeds:
                r = run(sc, seed, args.duration, Path(tmp))
                rows.append(r)
                if not args.json:
                    e, s = r["result"], r["std"]
                    print(
                        f"{sc:7s} seed {seed}: total {r['runtime_s']['total']:.1f} s "
                        f"(CPU {r['runtime_s']['total_cpu']:.1f} s) for a "
                        f"{args.duration:.0f} s recording ({r['runtime_per_recording_s']:.2f} s/s, "
                        f"{r['ratio_to_decode_only']:.1f}x decode-only) | "
                        f"rot {e['rotation_deg']:.3f} deg (1-sigma max {max(s['rotation_deg']):.3f}) | "
                        f"dt {e['timeshift_ms']:+.3f} ms (1-sigma {s['timeshift_ms']:.3f}) | "
                        f"lever mm [{_fmt_lever(e['lever_arm_mm'])}]",
                        flush=True,
                    )
                    b, d = r["baseline_closed_form"], r["baseline_dissertation_weights"]
                    print(
                        f"          closed-form start: rot {b['rotation_deg']:.3f} deg, dt "
                        f"{b['timeshift_ms']:+.3f} ms | dissertation weights: rot "
                        f"{d['rotation_deg']:.3f} deg, dt {d['timeshift_ms']:+.3f} ms, lever "
                        f"[{_fmt_lever(d['lever_arm_mm'])}]"
                    )
                    stages = ", ".join(
                        f"{k} {v:.2f}" for k, v in r["runtime_s"].items() if k != "total"
                    )
                    print(f"          stages (s): {stages}")
                    for w in r["warnings"]:
                        print(f"          warning: {w}")
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    normal = [r for r in rows if r["scenario"] == "normal"]
    if normal:
        print(
            "normal: median total "
            f"{statistics.median(r['runtime_s']['total'] for r in normal):.1f} s, median rot "
            f"{statistics.median(r['result']['rotation_deg'] for r in normal):.3f} deg, max |dt| "
            f"{max(abs(r['result']['timeshift_ms']) for r in normal):.3f} ms"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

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

Issue 14 (a tilt correction that never invents a tilt), without any bias file:

- ``--grid``: {unbiased, 3 deg inclination bias} x {10 s level, 60 s hallway (turns)} x
  accelerometer bias sd {0, 0.05, 0.1 m/s^2}, seeds 1..``--seeds``; variants ``default``
  (``TiltBiasCorrector()``: applied on evidence, then the 20 s gyro smoother, as ``vdga
  process``), ``always`` (the fit always applied: the behaviour before issue 14) and ``none``
  (the raw orientation, ``tilt_correction: none``);
- ``--population N``: the same variants on N people of ``vdga.sim``'s population (their own
  inclination bias 0-3.5 deg, accelerometer bias 0-0.15 m/s^2 sd, noise, donning), 10 s
  level and 60 s hallway walks: the spread over people;
- ``--process DIR``: end to end, ``vdga process`` on rendered walks (simulated into DIR),
  ``tilt_correction`` centred (default) and none: the world ground normal of ground.csv
  against the true plane, on ok frames where the floor is visible.

    .venv/bin/python tools/eval_tilt_bias.py --grid --seeds 3                  # ~3 min
    .venv/bin/python tools/eval_tilt_bias.py --population 12                   # ~3 min
    .venv/bin/python tools/eval_tilt_bias.py --process /tmp/vdga_tilt --seeds 2  # ~15 min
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


# (terrain, seconds, stop every s of walking: 0 = no stops; stops last 2 s)
ISSUE14_WALKS = (("level", 10.0, 0.0), ("level", 10.0, 3.0), ("hallway", 60.0, 0.0))


def _walk_config(terrain: str, dur: float, stop_s: float, seed: int, **imu):
    from dataclasses import replace

    from vdga.sim import WalkConfig

    c = WalkConfig(terrain=terrain, duration_s=dur, seed=seed)
    return replace(c, imu=replace(c.imu, **imu), gait=replace(c.gait, stop_every_s=stop_s))


def _walk_name(terrain: str, dur: float, stop_s: float) -> str:
    return f"{dur:g} s {terrain}" + (f" stops/{stop_s:g}s" if stop_s else "")
ISSUE14_VARIANTS = ("default", "always", "none")


def orientation(variant: str, t, q, gyro, accel):
    """The IMU orientation of one variant (``ISSUE14_VARIANTS``) and the corrector (or None)."""
    from vdga.geometry import TiltBiasCorrector, smooth_if_consistent

    if variant == "none":
        return q, None
    tb = TiltBiasCorrector(apply="evidence" if variant == "default" else "always").fit(
        t, q, accel, gyro
    )
    q_c = tb.correct(t, q)
    q_s, _ = smooth_if_consistent(t, q_c, gyro, accel_m_s2=accel)
    return (q_c if q_s is None else q_s), tb


def sim_imu(cfg):
    from vdga.sim import simulate_imu_walk

    w = simulate_imu_walk(cfg)
    R = Rotation.from_matrix(w.T_world_imu[:, :3, :3])
    return w.imu_stamp_ns, w.quat_xyzw, w.gyro_rad_s, w.accel_m_s2, R


def _stats(es) -> str:
    e = np.concatenate(es)
    return f"{np.median(e):.2f} / {np.percentile(e, 95):.2f}"


def grid(seeds: int) -> dict:
    out: dict = {}
    print("| IMU | walk | accel bias sd | " + " | ".join(ISSUE14_VARIANTS) + " | applied |")
    print("| --- " * (4 + len(ISSUE14_VARIANTS)) + "|")
    for incl in (0.0, 3.0):
        for terrain, dur, stop_s in ISSUE14_WALKS:
            for ab in (0.0, 0.05, 0.1):
                es: dict = {v: [] for v in ISSUE14_VARIANTS}
                applied = 0
                for seed in range(1, seeds + 1):
                    c = _walk_config(terrain, dur, stop_s, seed, inclination_bias_deg=incl,
                                     accel_bias_sd_m_s2=ab)  # fmt: skip
                    t, q, g, acc, R = sim_imu(c)
                    for v in ISSUE14_VARIANTS:
                        qv, tb = orientation(v, t, q, g, acc)
                        es[v].append(up_err_deg(qv, R))
                        if v == "default":
                            applied += int(tb.applied_)
                key = f"{incl:g}deg/{_walk_name(terrain, dur, stop_s)}/ab{ab:g}"
                out[key] = {v: {"median": float(np.median(np.concatenate(x))),
                                "p95": float(np.percentile(np.concatenate(x), 95))}
                            for v, x in es.items()}  # fmt: skip
                out[key]["applied"] = applied
                cells = " | ".join(_stats(es[v]) for v in ISSUE14_VARIANTS)
                print(f"| {incl:g} deg | {_walk_name(terrain, dur, stop_s)} | {ab:g} | {cells} | {applied}/{seeds} |",
                      flush=True)  # fmt: skip
    return out


def population(n: int) -> dict:
    from dataclasses import replace

    from vdga.sim import population_walk_configs

    out: dict = {}
    for terrain, dur, stop_s in ISSUE14_WALKS:
        per: dict = {v: [] for v in ISSUE14_VARIANTS}
        rows = []
        for person, _, cfg in population_walk_configs(n, duration_s=dur, terrain=terrain):
            cfg = replace(cfg, gait=replace(cfg.gait, stop_every_s=stop_s))
            t, q, g, acc, R = sim_imu(cfg)
            from vdga.sim import WalkSimulator

            b = WalkSimulator(cfg).imu_model.accel_bias  # the drawn device bias (truth)
            row = {"subject": int(getattr(person, "subject", len(rows))),
                   "inclination_bias_deg": float(cfg.imu.inclination_bias_deg),
                   "accel_bias_m_s2": float(np.linalg.norm(b))}  # fmt: skip
            for v in ISSUE14_VARIANTS:
                qv, tb = orientation(v, t, q, g, acc)
                e = up_err_deg(qv, R)
                per[v].append(e)
                row[v] = float(np.median(e))
                if tb is not None and v == "default":
                    row["applied"] = bool(tb.applied_)
            rows.append(row)
        print(f"population, {n} people, {_walk_name(terrain, dur, stop_s)}: median / p95 pooled; per-person medians "
              "median [worst]")  # fmt: skip
        for v in ISSUE14_VARIANTS:
            meds = [float(np.median(e)) for e in per[v]]
            print(f"  {v:8s} {_stats(per[v])}; {np.median(meds):.2f} [{max(meds):.2f}]")
        for r in rows:
            print("   ", {k: (round(x, 2) if isinstance(x, float) else x) for k, x in r.items()})
        out[_walk_name(terrain, dur, stop_s)] = rows
    return out


def process_walks(work: Path, seeds: int, only: str | None = None) -> dict:
    """End to end: ``vdga process`` on rendered walks, default vs ``tilt_correction: none``."""
    import subprocess

    import yaml

    from vdga.io import open_recording
    from vdga.sim import simulate_walk

    work.mkdir(parents=True, exist_ok=True)
    exe = Path(sys.executable).with_name("vdga")
    none_cfg = work / "none.yaml"
    none_cfg.write_text(yaml.safe_dump({"pipeline": {"tilt_correction": "none"}}))
    out: dict = {}
    print("| IMU | walk | seed | default | none | applied (estimate +- sd deg) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for incl in (0.0, 3.0):
        for terrain, dur, stop_s in ISSUE14_WALKS:
            if only and only not in _walk_name(terrain, dur, stop_s):
                continue
            for seed in range(1, seeds + 1):
                name = f"{terrain}_{dur:g}s{f'_stop{stop_s:g}' if stop_s else ''}_i{incl:g}_s{seed}"
                bag = work / f"{name}.bag"
                if not bag.exists():
                    simulate_walk(bag, _walk_config(terrain, dur, stop_s, seed,
                                                    inclination_bias_deg=incl))  # fmt: skip
                with open_recording(bag) as rec:
                    truth = rec.read_truth()
                res = {}
                for variant, extra in (("default", []), ("none", ["-c", str(none_cfg)])):
                    od = work / f"{name}_{variant}"
                    subprocess.run([str(exe), "process", str(bag), "-o", str(od), "--no-rrd", "--force",
                                    *extra], check=True, capture_output=True)  # fmt: skip
                    g = np.genfromtxt(od / "ground.csv", delimiter=",", names=True, dtype=None,
                                      encoding="utf-8")  # fmt: skip
                    st = g["stamp_ns"].astype(np.int64)
                    n = np.column_stack([g["nx"], g["ny"], g["nz"]]).astype(float)
                    gp_t = truth.ground_plane.stamp_ns
                    k = np.searchsorted(gp_t, st).clip(0, gp_t.size - 1)
                    gp = truth.ground_plane.values[k]
                    vis = truth.ground_visible.values[
                        np.searchsorted(truth.ground_visible.stamp_ns, st).clip(
                            0, truth.ground_visible.stamp_ns.size - 1)].astype(bool)  # fmt: skip
                    n_true = gp[:, :3] / np.linalg.norm(gp[:, :3], axis=1, keepdims=True)
                    ok = (g["status"] == "ok") & vis & np.all(np.isfinite(n), axis=1)
                    c = np.clip(np.einsum("ij,ij->i", n[ok], n_true[ok]), -1, 1)
                    e = np.degrees(np.arccos(c))
                    summ = json.loads((od / "summary.json").read_text())
                    res[variant] = {"median": float(np.median(e)), "p95": float(np.percentile(e, 95)),
                                    "frames": int(ok.sum()),
                                    "tilt_correction": summ.get("tilt_correction")}  # fmt: skip
                tc = res["default"]["tilt_correction"] or {}
                print(f"| {incl:g} deg | {_walk_name(terrain, dur, stop_s)} | {seed} | "
                      f"{res['default']['median']:.2f} / {res['default']['p95']:.2f} | "
                      f"{res['none']['median']:.2f} / {res['none']['p95']:.2f} | "
                      f"{tc.get('applied')} ({tc.get('estimate_deg', float('nan')):.2f} +- "
                      f"{tc.get('sd_deg', float('nan')):.2f}) |", flush=True)  # fmt: skip
                out[name] = res
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", action="store_true", help="issue 14's table, IMU-only")
    ap.add_argument("--population", type=int, default=0, help="N people of the population")
    ap.add_argument("--process", type=Path, help="end to end through vdga process (work dir)")
    ap.add_argument("--only", help="--process: only the walks whose name contains this")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per walk")
    ap.add_argument("--terrains", default="level,ramp:6,stairs,hallway")
    ap.add_argument("--json", type=Path, help="write the results here")
    a = ap.parse_args(argv)
    if a.grid or a.population or a.process:
        res = {}
        if a.grid:
            res["grid"] = grid(a.seeds)
        if a.population:
            res["population"] = population(a.population)
        if a.process:
            res["process"] = process_walks(a.process, a.seeds, a.only)
        if a.json:
            a.json.write_text(json.dumps(res, indent=2, default=str))
        return 0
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

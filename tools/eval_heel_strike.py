#!/usr/bin/env python
"""Heel-strike timing against the simulator's truth, per FSR rise time (and the IMU fallback).

IMU/FSR-only simulated walks (``vdga.sim.WalkSimulator(render=False)``: no depth, seconds per
walk) with ``FsrSimConfig(rise_time_s=...)`` varied, and the plateau (``loaded_v``) and noise
(``noise_sd_v``) beside the default. Each detector's strikes are matched to
``/truth/heel_strike`` (``vdga.gait.evaluate_strike_timing``): median |error| ms (p95), and
misses / false alarms when there are any. Columns:

- ``crossing 2.1``: the 2.1 V threshold crossing (``timing="crossing"``; the old default);
- ``onset 2.1`` / ``onset auto``: the rising edge's onset (``timing="onset"``, the default)
  with the fixed and the per-recording threshold;
- ``plateau 2.4`` / ``plateau 1.6 auto``: onset with the loaded level at 2.4 V (2.1 V) and
  1.6 V (``auto``; a fixed 2.1 V never fires there); ``noise 0.05``: 50 mV noise;
- ``imu impact`` / ``imu gyro``: ``ImuHeelStrikeDetector`` (the FSR-less fallback) with the
  accelerometer's impact and with the gyro minimum only (independent of the FSR).

    .venv/bin/python tools/eval_heel_strike.py                 # 3 seeds x 30 s, ~1 min
    .venv/bin/python tools/eval_heel_strike.py --seeds 5 --duration 60 --json hs.json
    .venv/bin/python tools/eval_heel_strike.py --population 20   # per person of vdga.sim's population

``--population N``: N people of the simulated population (their own FSR: rise 2-30 ms,
loaded level, plateau sag, preload, fall time, noise, heel-lift phase; and their own gait),
one row per person: the FSR's rise time, onset (2.1 V and ``auto``) and crossing errors, and
the IMU fallback's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

RISES_MS = (2, 5, 10, 15, 20, 30)


def walk(seed: int, duration_s: float, terrain: str = "level", **fsr):
    from vdga.sim import FsrSimConfig, WalkConfig, WalkSimulator

    c = WalkConfig(terrain=terrain, duration_s=duration_s, seed=seed, fsr=FsrSimConfig(**fsr))
    ws = list(WalkSimulator(c).windows(render=False))

    def cat(k):
        return np.concatenate([getattr(w, k) for w in ws])

    return {k: cat(k) for k in ("imu_stamp_ns", "voltage_v", "heel_strike_ns", "gyro_rad_s",
                                "accel_m_s2")}  # fmt: skip


def columns():
    from vdga.gait import HeelStrikeDetector, ImuHeelStrikeDetector

    def fsr(thr, timing="onset"):
        return lambda w: HeelStrikeDetector(threshold_v=thr, timing=timing).detect(
            w["imu_stamp_ns"], w["voltage_v"]).heel_strikes_ns_  # fmt: skip

    def imu(use_accel):
        return lambda w: ImuHeelStrikeDetector().detect(
            w["imu_stamp_ns"], w["gyro_rad_s"], w["accel_m_s2"] if use_accel else None
        ).heel_strikes_ns_

    return {  # name: (FSR settings, detector)
        "crossing 2.1": ({}, fsr(2.1, "crossing")),
        "onset 2.1": ({}, fsr(2.1)),
        "onset auto": ({}, fsr("auto")),
        "plateau 2.4": ({"loaded_v": 2.4}, fsr(2.1)),
        "plateau 1.6 auto": ({"loaded_v": 1.6}, fsr("auto")),
        "noise 0.05": ({"noise_sd_v": 0.05}, fsr("auto")),
        "imu impact": ({}, imu(True)),
        "imu gyro": ({}, imu(False)),
    }


def population(n: int, duration_s: float) -> list[dict]:
    from vdga.gait import HeelStrikeDetector, ImuHeelStrikeDetector, evaluate_strike_timing
    from vdga.sim import population_walk_configs, simulate_imu_walk

    rows = []
    print("| person | group | FSR rise ms | onset 2.1 V | onset auto | crossing 2.1 V | imu |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for person, _, cfg in population_walk_configs(n, duration_s=duration_s):
        w = simulate_imu_walk(cfg)
        t = w.imu_stamp_ns
        truth = cfg.start_time_ns + np.rint(w.heel_strike_s * 1e9).astype(np.int64)
        truth = truth[truth < t[-1] - 50_000_000]  # a contact in the last 50 ms: no rise seen
        row = {"subject": int(getattr(person, "subject", len(rows))),
               "group": str(getattr(person, "group", "")),
               "rise_ms": 1e3 * float(cfg.fsr.rise_time_s)}  # fmt: skip
        v, g, acc = w.voltage_v, w.gyro_rad_s, w.accel_m_s2
        dets = {
            "onset_2.1": HeelStrikeDetector().detect(t, v).heel_strikes_ns_,
            "onset_auto": HeelStrikeDetector(threshold_v="auto").detect(t, v).heel_strikes_ns_,
            "crossing_2.1": HeelStrikeDetector(timing="crossing").detect(t, v).heel_strikes_ns_,
            "imu": ImuHeelStrikeDetector().detect(t, g, acc).heel_strikes_ns_,
        }
        cells = []
        for name, det in dets.items():
            r = evaluate_strike_timing(det, truth)
            row[name] = r
            c = f"{r.get('median_abs_ms', float('nan')):.1f}"
            if r.get("n_missed", 0) or r.get("n_false", 0):
                c += f" m{r.get('n_missed', 0)} f{r.get('n_false', 0)}"
            cells.append(c)
        rows.append(row)
        print(f"| {row['subject']} | {row['group']} | {row['rise_ms']:.1f} | " + " | ".join(cells)
              + " |", flush=True)  # fmt: skip
    for name in ("onset_2.1", "onset_auto", "crossing_2.1", "imu"):
        med = [r[name].get("median_abs_ms", np.nan) for r in rows]
        print(f"{name}: per-person median |error| ms: median {np.nanmedian(med):.1f}, worst "
              f"{np.nanmax(med):.1f}")  # fmt: skip
    return rows


def main(argv=None) -> int:
    from vdga.gait import evaluate_strike_timing

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=30.0, help="seconds per walk")
    ap.add_argument("--terrain", default="level")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--population", type=int, default=0, help="N people of the population")
    a = ap.parse_args(argv)
    if a.population:
        rows = population(a.population, a.duration)
        if a.json:
            a.json.write_text(json.dumps(rows, indent=2, default=str))
        return 0
    cols = columns()
    res: dict = {}
    cache: dict = {}
    for rise in RISES_MS:
        for name, (fsr_kw, det) in cols.items():
            if name.startswith("imu") and rise != RISES_MS[0]:
                res[(rise, name)] = res[(RISES_MS[0], name)]  # the IMU does not see the FSR
                continue
            errs, missed, false = [], 0, 0
            for seed in range(1, a.seeds + 1):
                key = (rise, tuple(sorted(fsr_kw.items())), seed)
                if key not in cache:
                    cache[key] = walk(seed, a.duration, a.terrain, rise_time_s=rise / 1e3, **fsr_kw)
                w = cache[key]
                d = det(w)
                r = evaluate_strike_timing(d, w["heel_strike_ns"])
                # The errors themselves (matched within 0.2 s) for pooled statistics.
                tr = w["heel_strike_ns"]
                j = np.clip(np.searchsorted(d, tr), 1, max(d.size - 1, 1))
                near = np.where(np.abs(d[j - 1] - tr) <= np.abs(d[j] - tr), d[j - 1], d[j])
                e = (near - tr) / 1e6
                errs.append(e[np.abs(e) <= 200])
                missed += r.get("n_missed", tr.size)
                false += r.get("n_false", 0)
            e = np.concatenate(errs)
            res[(rise, name)] = {
                "median_abs_ms": float(np.median(np.abs(e))) if e.size else float("nan"),
                "p95_abs_ms": float(np.percentile(np.abs(e), 95)) if e.size else float("nan"),
                "mean_ms": float(e.mean()) if e.size else float("nan"),
                "n": int(e.size), "missed": int(missed), "false": int(false),
            }  # fmt: skip
        cache = {k: v for k, v in cache.items() if k[0] != rise}
    names = list(cols)
    print(f"heel-strike |error| median (p95) ms, {a.seeds} seeds x {a.duration:g} s {a.terrain}")
    print("| rise ms | " + " | ".join(names) + " |")
    print("| --- " * (len(names) + 1) + "|")
    for rise in RISES_MS:
        cells = []
        for n in names:
            r = res[(rise, n)]
            c = f"{r['median_abs_ms']:.1f} ({r['p95_abs_ms']:.0f})"
            if r["missed"] or r["false"]:
                c += f" m{r['missed']} f{r['false']}"
            cells.append(c)
        print(f"| {rise} | " + " | ".join(cells) + " |")
    if a.json:
        a.json.write_text(json.dumps({f"{k[0]}ms/{k[1]}": v for k, v in res.items()}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Gait-phase evaluation on simulated walks: both protocols, Figure 29, the dissertation's numbers.

Simulates training walks and test walks with a different speed profile (cadence mean,
variability and time scale), runs the ground estimator over their depth frames, labels the
phase from the FSR, and evaluates

- the dissertation's least squares on the phasor with X_a (IMU) and X_b (IMU + ground), and
- the causal model (MLP on IMU + orientation [+ ground] with causal lags and low-passes,
  followed by the phase-locked loop),

under the ``thesis`` protocol (random 60/30 sample split of all samples, as published) and the
``honest`` one (train on the training walks, test on the test walks; and within one walk,
contiguous blocks with a 2 s gap). Also: heel-strike timing against the simulator's truth,
next-heel-strike prediction at 100/300/500 ms, and the histogram of Figure 29.

Usage: .venv/bin/python tools/eval_gait.py [--out eval_gait_out] [--duration 60] [--json]
Walks and ground estimates are cached in the output folder (delete it to redo them).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

from vdga.cli import DISSERTATION, load_walk
from vdga.gait import (
    GaitConfig,
    GaitWalk,
    GroundSeries,
    MlpPhasorRegressor,
    PhasorRegressor,
    TrackerConfig,
    fit_phase_model,
    label_walk,
    plot_phase_error_histogram,
    run_protocol,
)

#: Speed profiles: the test walks differ from the training ones in mean cadence, its spread
#: and how fast it changes (the dissertation: 1.02 +- 0.11 strides/s, speed changes asked for).
TRAIN = [
    {"seed": 101, "cadence_hz": 0.92, "cadence_sd_hz": 0.07, "cadence_timescale_s": 14.0},
    {"seed": 102, "cadence_hz": 1.00, "cadence_sd_hz": 0.09, "cadence_timescale_s": 12.0},
    {"seed": 103, "cadence_hz": 1.06, "cadence_sd_hz": 0.08, "cadence_timescale_s": 16.0},
]
TEST = [
    {"seed": 201, "cadence_hz": 1.10, "cadence_sd_hz": 0.14, "cadence_timescale_s": 6.0},
    {"seed": 202, "cadence_hz": 0.96, "cadence_sd_hz": 0.13, "cadence_timescale_s": 8.0},
]
#: Walks on other terrain (trained on level ground only): where the ground features matter.
TERRAIN = [
    {
        "seed": 301,
        "terrain": "ramp:6",
        "cadence_hz": 1.0,
        "cadence_sd_hz": 0.1,
        "cadence_timescale_s": 10.0,
    },
    {
        "seed": 302,
        "terrain": "stairs",
        "cadence_hz": 0.9,
        "cadence_sd_hz": 0.08,
        "cadence_timescale_s": 10.0,
    },
]

CONFIGS = {
    "thesis X_a (IMU)": ("imu", lambda: PhasorRegressor(), None),
    "thesis X_b (IMU + ground)": ("imu+ground", lambda: PhasorRegressor(), None),
    "causal IMU": ("imu+orient+lags", lambda: MlpPhasorRegressor(), TrackerConfig()),
    "causal IMU + ground": (
        "imu+orient+ground+lags",
        lambda: MlpPhasorRegressor(),
        TrackerConfig(),
    ),
    "causal IMU + ground normal": (
        "imu+orient+ground_n+lags",
        lambda: MlpPhasorRegressor(),
        TrackerConfig(),
    ),
}


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def simulate(out: Path, duration_s: float) -> dict[str, list[Path]]:
    from vdga.sim import GaitConfig as SimGait
    from vdga.sim import WalkConfig, simulate_walk

    paths: dict[str, list[Path]] = {"train": [], "test": [], "terrain": []}
    for split, specs in (("train", TRAIN), ("test", TEST), ("terrain", TERRAIN)):
        for s in specs:
            p = out / "walks" / f"{split}_{s['seed']}.bag"
            paths[split].append(p)
            if p.exists():
                continue
            p.parent.mkdir(parents=True, exist_ok=True)
            gait = SimGait(
                cadence_hz=s["cadence_hz"],
                cadence_sd_hz=s["cadence_sd_hz"],
                cadence_timescale_s=s["cadence_timescale_s"],
            )
            terrain = s.get("terrain", "level")
            cfg = WalkConfig(terrain=terrain, duration_s=duration_s, seed=s["seed"], gait=gait)
            t0 = time.perf_counter()
            simulate_walk(p, cfg)
            _log(f"simulated {p.name} ({duration_s:.0f} s) in {time.perf_counter() - t0:.0f} s")
    return paths


def load(path: Path):
    """load_walk with the ground estimates cached as .npz (arrays only, no pickle)."""
    cache = path.with_suffix(".ground.npz")
    if cache.exists():
        walk = load_walk(path)
        with np.load(cache, allow_pickle=False) as z:
            walk.ground = GroundSeries(z["t"], z["n_c"], z["h"], z["n_w"])
        return walk
    t0 = time.perf_counter()
    walk = load_walk(path, ground="depth")
    g = walk.ground
    np.savez(cache, t=g.stamp_ns, n_c=g.normal_c, h=g.height_m, n_w=g.normal_w)
    _log(
        f"ground of {path.name}: {g.ok.mean():.1%} frames with a plane, {time.perf_counter() - t0:.0f} s"
    )
    return walk


IPOL = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipol_gait" / "GaitData"
#: Loss-free trials of the ipol_gait subset (its README), split by subject.
IPOL_TRAIN = ["1-1", "1-2", "2-1", "3-1", "3-2", "5-1", "9-1"]
IPOL_TEST = ["10-1", "12-1", "12-2", "13-1", "13-2", "14-1"]


def ipol_walk(folder: Path, code: str) -> GaitWalk:
    """A trial of ipol_gait as a GaitWalk: right-foot IMU, phase labelled from the
    hand-checked heel strikes (the ``end`` of each RightFootEvents swing), inside
    TrialBoundaries. No orientation, no ground, no FSR."""
    a = np.loadtxt(folder / f"{code}_rf.txt", skiprows=2)
    meta = json.loads((folder / f"{code}.json").read_text())
    start, end = meta["TrialBoundaries"]
    t_ns = np.arange(a.shape[0], dtype=np.int64) * 10_000_000  # 100 Hz, row number as time
    strikes = t_ns[[ev[1] for ev in meta["RightFootEvents"]]]
    sl = slice(start, end)
    return GaitWalk(
        code, t_ns[sl], a[sl, 4:7], a[sl, 1:4], None, np.zeros(0, np.int64), np.zeros(0),
        heel_strike_ns=strikes,
    )  # fmt: skip


def real_data(cfg: GaitConfig) -> dict | None:
    """Both protocols on real foot-IMU walks (subject-disjoint train/test), if present."""
    if not IPOL.exists():
        _log("ipol_gait not found: real-data section skipped")
        return None
    train = [ipol_walk(IPOL, c) for c in IPOL_TRAIN]
    test = [ipol_walk(IPOL, c) for c in IPOL_TEST]
    out = {"train": IPOL_TRAIN, "test": IPOL_TEST, "models": {}}
    for name, feats, make, tracker in [
        ("thesis X_a (IMU)", "imu", lambda: PhasorRegressor(), None),
        ("ridge IMU + lags", "imu+lags", lambda: PhasorRegressor(alpha=1.0), None),
        (
            "causal IMU (MLP + lags + PLL)",
            "imu+lags",
            lambda: MlpPhasorRegressor(),
            TrackerConfig(),
        ),
    ]:
        t0 = time.perf_counter()
        fit = partial(
            fit_phase_model, features=feats, regressor=make(), config=cfg, tracker=tracker
        )
        th = run_protocol(train + test, protocol="thesis", fit=fit, config=cfg)
        ho = run_protocol(train, protocol="honest", fit=fit, config=cfg, test_walks=test)
        out["models"][name] = {
            "features": feats,
            "thesis": th.as_dict(),
            "honest_walks": ho.as_dict(),
        }
        _log(f"ipol {name}: {time.perf_counter() - t0:.0f} s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("eval_gait_out"))
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per simulated walk")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--no-real", action="store_true", help="skip the real-data (ipol_gait) section")
    ap.add_argument("--no-terrain", action="store_true", help="skip the ramp/stairs walks")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    paths = simulate(args.out, args.duration)
    train = [load(p) for p in paths["train"]]
    test = [load(p) for p in paths["test"]]
    other = [] if args.no_terrain else [load(p) for p in paths["terrain"]]
    cfg = GaitConfig()
    results: dict = {"walks": {"train": TRAIN, "test": TEST, "duration_s": args.duration}}
    timing = {}
    for w in train + test + other:
        from vdga.gait import evaluate_strike_timing

        strikes, labels = label_walk(w, cfg)
        timing[Path(w.name).name] = {
            **evaluate_strike_timing(strikes, w.truth_heel_strike_ns),
            "strides_excluded": labels.n_excluded,
        }
    all_abs = []
    for w in train + test + other:
        hs, _ = label_walk(w, cfg)
        tr = w.truth_heel_strike_ns
        j = np.clip(np.searchsorted(hs, tr), 1, hs.size - 1)
        near = np.minimum(np.abs(hs[j] - tr), np.abs(hs[j - 1] - tr))
        all_abs.append(near[near < 200e6] / 1e6)
    all_abs = np.concatenate(all_abs)
    results["heel_strike_timing"] = {
        "per_walk": timing,
        "median_abs_ms": float(np.median(all_abs)),
        "p95_abs_ms": float(np.percentile(all_abs, 95)),
        "n": int(all_abs.size),
    }
    errs_for_fig: dict[str, dict] = {"thesis": {}, "honest": {}}
    results["models"] = {}
    for name, (feats, make, tracker) in CONFIGS.items():
        fit = partial(
            fit_phase_model, features=feats, regressor=make(), config=cfg, tracker=tracker
        )
        t0 = time.perf_counter()
        th = run_protocol(train + test, protocol="thesis", fit=fit, config=cfg)
        ho = run_protocol(train, protocol="honest", fit=fit, config=cfg, test_walks=test)
        blk = run_protocol([test[0]], protocol="honest", fit=fit, config=cfg, n_blocks=5, gap_s=2.0)
        results["models"][name] = {
            "features": feats,
            "thesis": th.as_dict(),
            "honest_walks": ho.as_dict(),
            "honest_blocks_one_walk": blk.as_dict(),
        }
        if other:
            ter = run_protocol(train, protocol="honest", fit=fit, config=cfg, test_walks=other)
            results["models"][name]["honest_other_terrain"] = ter.as_dict()
        errs_for_fig["thesis"][name] = th.error
        errs_for_fig["honest"][name] = ho.error
        _log(f"{name}: {time.perf_counter() - t0:.0f} s")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), dpi=120, sharey=True)
    plot_phase_error_histogram(
        {"IMU (X_a)": errs_for_fig["thesis"]["thesis X_a (IMU)"],
         "IMU + ground (X_b)": errs_for_fig["thesis"]["thesis X_b (IMU + ground)"]},
        ax=axes[0],
    )  # fmt: skip
    axes[0].set_title("thesis protocol, least squares (cf. Figure 29)", fontsize=9)
    plot_phase_error_histogram(
        {"causal IMU": errs_for_fig["honest"]["causal IMU"],
         "causal IMU + ground": errs_for_fig["honest"]["causal IMU + ground"]},
        ax=axes[1],
    )  # fmt: skip
    axes[1].set_title("honest protocol (new walks, other speed profile), causal model", fontsize=9)
    fig.tight_layout()
    results["real_ipol_gait"] = None if args.no_real else real_data(cfg)
    fig_path = args.out / "figure29_phase_error_histogram.png"
    fig.savefig(fig_path)
    results["figure"] = str(fig_path)
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    if args.json:
        print(json.dumps(results, indent=1, default=float))
        return
    print_report(results)


def _row(label: str, d: dict) -> str:
    return (
        f"  {label:44s} {d['mean']:+5.2f} ± {d['std']:5.2f}%   RMSE {d['rmse']:5.2f}%   "
        f"within ±10%: {d['within_10']:5.1f}%"
    )


def print_report(r: dict) -> None:
    m = r["models"]
    print("Gait phase on simulated walks (level ground; test walks have another speed profile)")
    hs = r["heel_strike_timing"]
    print(
        f"heel strikes vs truth: median |error| {hs['median_abs_ms']:.1f} ms, p95 {hs['p95_abs_ms']:.1f} ms, n={hs['n']} (target: median < 10 ms)"
    )
    print("\nthesis protocol (random 60/30 sample split), beside the dissertation (7.4.2):")
    for name, key in (("thesis X_a (IMU)", "imu"), ("thesis X_b (IMU + ground)", "imu+ground")):
        print(_row(name, m[name]["thesis"]["errors_percent"]))
        p = DISSERTATION[key]
        print(
            f"  {'  dissertation':44s} {p['mean']:+5.2f} ± {p['std']:5.2f}%   {'':13s}   within ±10%: {p['within_10']:5.1f}%"
        )
    for name in ("causal IMU", "causal IMU + ground"):
        print(_row(name + " (raw regression)", m[name]["thesis"]["errors_percent"]))
    print(
        "\nhonest protocol: train on 3 walks, test on 2 others (target: RMSE <= 5%, >= 95% within ±10%):"
    )
    for name, v in m.items():
        print(_row(name, v["honest_walks"]["errors_percent"]))
        if v["honest_walks"]["raw_errors_percent"] != v["honest_walks"]["errors_percent"]:
            print(
                _row("    (before the phase-locked loop)", v["honest_walks"]["raw_errors_percent"])
            )
    print("\nhonest protocol within one test walk (5 contiguous blocks, 2 s gap):")
    for name, v in m.items():
        print(_row(name, v["honest_blocks_one_walk"]["errors_percent"]))
    if any("honest_other_terrain" in v for v in m.values()):
        print(
            "\nhonest protocol on other terrain (ramp 6 deg, stairs; trained on level walks only):"
        )
        for name, v in m.items():
            f = v["honest_other_terrain"]["folds"]
            print(_row(name, v["honest_other_terrain"]["errors_percent"]))
            print(
                "      per walk: "
                + ", ".join(f"{Path(x['test']).stem} RMSE {x['rmse']:.2f}%" for x in f)
            )
    print("\nnext heel strike predicted from phase + cadence (honest, causal IMU + ground):")
    for h, v in m["causal IMU + ground"]["honest_walks"]["strike_prediction_ms"].items():
        print(
            f"  {float(h) * 1000:4.0f} ms before the strike: median |error| {v['median_abs_ms']:5.1f} ms, mean {v['mean_ms']:+5.1f} ms, p90 {v['p90_abs_ms']:5.1f} ms (n={v['n']})"
        )
    real = r.get("real_ipol_gait")
    if real:
        print(
            "\nreal walks (ipol_gait, right-foot IMU, hand-checked heel strikes; train 7 trials, test 6 trials of other subjects):"
        )
        for name, v in real["models"].items():
            print(_row(name + ", thesis", v["thesis"]["errors_percent"]))
            print(_row(name + ", honest", v["honest_walks"]["errors_percent"]))
    print(f"\nfigure: {r['figure']}")


if __name__ == "__main__":
    main()

"""Gait phase leaving people out: the simulated population (vdga.sim, issue 14's headline).

Train on some simulated people (one donning each, phase labelled from their own FSR with
``--fsr-threshold auto``, as a user would), test on *other* people, each with two donnings
(the unit put on twice: +-10 deg roll/pitch/yaw on the shank and a height shift), against
the simulator's true phase (stops excluded). People differ in joint-angle curves, cadence,
stance, shank length, unit height, IMU errors (inclination bias 0-3+ deg, drift, noise) and
FSR dynamics (rise 2-30 ms, plateau, placement) -- see docs/sim.md.

- IMU only: ``--train`` people x 60 s, ``--test`` other people x 2 donnings x 60 s (IMU and
  FSR simulated in memory, no depth).
- IMU + ground needs the depth frames rendered and the ground estimator run over them (~1 min
  per walk here), so it runs on fewer, shorter walks (``--ground-train``, ``--ground-test``
  people, ``--ground-duration`` s); the IMU-only models are evaluated on those same walks
  beside it.

Walks are cached in the output folder (npz of arrays, no pickle; bags for the ground part).

Usage: .venv/bin/python tools/eval_gait_population.py [--out eval_gait_pop] [--no-ground] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vdga.gait import (
    GaitConfig,
    GaitWalk,
    GbmPhasorRegressor,
    GroundSeries,
    MlpPhasorRegressor,
    TrackerConfig,
    evaluate_phase,
    fit_phase_model,
    predict_walk,
)

#: name -> (features, regressor factory, tracker); raw regression and tracked both reported.
IMU_MODELS = {
    "general IMU: walk frame (IMU + up) + lags, boosted trees": (
        "inv+inv_norm+inv_up+lags", lambda: GbmPhasorRegressor(), TrackerConfig()),
    "previous default IMU: MLP, sensor-frame IMU + orient + lags": (
        "imu+orient+lags", lambda: MlpPhasorRegressor(), TrackerConfig()),
}  # fmt: skip
GROUND_MODELS = {
    "general IMU + ground: walk frame (IMU + up + ground normal in G) + lags, boosted trees": (
        "inv+inv_norm+inv_up+inv_ground_n+lags", lambda: GbmPhasorRegressor(), TrackerConfig()),
    "walk frame (IMU + up + ground normal in G + relative height) + lags, boosted trees": (
        "inv+inv_norm+inv_up+inv_ground+lags", lambda: GbmPhasorRegressor(), TrackerConfig()),
    "previous default IMU + ground: MLP, IMU + orient + camera ground + lags": (
        "imu+orient+ground+lags", lambda: MlpPhasorRegressor(), TrackerConfig()),
}  # fmt: skip
#: Every TRAIN_STRIDE-th labelled sample trains (halves the fits on a shared machine).
TRAIN_STRIDE = 2

CONFIG = GaitConfig(fsr_threshold="auto")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _from_sim(w, name: str) -> GaitWalk:
    t = np.asarray(w.imu_stamp_ns, dtype=np.int64)
    return GaitWalk(
        name, t, w.gyro_rad_s, w.accel_m_s2, w.quat_xyzw, t, w.voltage_v,
        truth_phase=w.gait_phase, truth_heel_strike_ns=None,
    )  # fmt: skip


def imu_walk(out: Path, subject: int, donning: int, duration_s: float, seed: int) -> tuple:
    """A person's walk (IMU + FSR + truth) from the cache or the simulator; and the mask
    (N,) of samples to evaluate on (not stopped)."""
    from vdga.sim import draw_subject, simulate_imu_walk, subject_walk_config

    p = out / "walks" / f"s{subject}_d{donning}_{duration_s:g}s.npz"
    if not p.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
        person = draw_subject(subject, population_seed=seed)
        w = simulate_imu_walk(subject_walk_config(person, donning=donning, duration_s=duration_s))
        np.savez(
            p, t=w.imu_stamp_ns, g=w.gyro_rad_s, a=w.accel_m_s2, q=w.quat_xyzw, v=w.voltage_v,
            ph=w.gait_phase, stop=w.stopped, group=np.array(person.group),
        )  # fmt: skip
    with np.load(p, allow_pickle=False) as z:
        t = z["t"].astype(np.int64)
        walk = GaitWalk(p.stem, t, z["g"], z["a"], z["q"], t, z["v"], truth_phase=z["ph"])
        return walk, ~z["stop"].astype(bool), str(z["group"])


def ground_walk(out: Path, subject: int, donning: int, duration_s: float, seed: int) -> tuple:
    """The same person with depth: a bag, then the ground estimator over its frames."""
    from vdga.cli import load_walk
    from vdga.sim import draw_subject, simulate_walk, subject_walk_config

    bag = out / "bags" / f"s{subject}_d{donning}_{duration_s:g}s.bag"
    cache = bag.with_suffix(".ground.npz")
    person = draw_subject(subject, population_seed=seed)
    if not bag.exists():
        bag.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        simulate_walk(bag, subject_walk_config(person, donning=donning, duration_s=duration_s))
        _log(f"rendered {bag.name} in {time.perf_counter() - t0:.0f} s")
    if cache.exists():
        walk = load_walk(bag)
        with np.load(cache, allow_pickle=False) as z:
            walk.ground = GroundSeries(z["t"], z["n_c"], z["h"], z["n_w"])
    else:
        t0 = time.perf_counter()
        walk = load_walk(bag, ground="depth")
        g = walk.ground
        np.savez(cache, t=g.stamp_ns, n_c=g.normal_c, h=g.height_m, n_w=g.normal_w)
        _log(f"ground of {bag.name}: {time.perf_counter() - t0:.0f} s")
    if walk.truth_phase is None:
        raise SystemExit(f"{bag}: no truth phase in the simulated bag")
    walk.truth_heel_strike_ns = None
    return walk, np.isfinite(walk.truth_phase), person.group


def evaluate(models: dict, train: list, test: list) -> dict:
    """Fit each model on ``train`` walks, test on ``test`` [(walk, mask, tag)]: errors of
    the raw regression and of the tracked phase, overall and per tag."""
    out = {}
    for name, (feats, make, tracker) in models.items():
        t0 = time.perf_counter()
        rows = [np.arange(w.stamp_ns.size) % TRAIN_STRIDE == 0 for w in train]
        model = fit_phase_model(train, rows, features=feats, regressor=make(), config=CONFIG,
                                tracker=tracker)  # fmt: skip
        fit_s = time.perf_counter() - t0
        ys, raws, phs, tags = [], [], [], []
        for w, m, tag in test:
            pred = predict_walk(model, w)
            ys.append(w.truth_phase[m]), raws.append(pred["raw_phase"][m])
            phs.append(pred["phase"][m]), tags.append(np.full(int(m.sum()), tag))
        y, raw, ph, tags = (np.concatenate(v) for v in (ys, raws, phs, tags))
        res = {"fit_s": fit_s}
        for key, p in (("raw", raw), ("pll", ph)):
            e_all, _ = evaluate_phase(y, p)
            res[key] = {"all": e_all.as_percent()}
            for tag in np.unique(tags):
                e, _ = evaluate_phase(y[tags == tag], p[tags == tag])
                res[key][str(tag)] = e.as_percent()
        out[name] = res
        _log(f"{name}: fit {fit_s:.0f} s, RMSE raw {res['raw']['all']['rmse']:.2f} %, "
             f"PLL {res['pll']['all']['rmse']:.2f} %")  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("eval_gait_pop"))
    ap.add_argument("--train", type=int, default=12, help="training people (IMU only)")
    ap.add_argument("--test", type=int, default=6, help="test people, 2 donnings each")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--ground-train", type=int, default=5)
    ap.add_argument("--ground-test", type=int, default=3)
    ap.add_argument("--ground-duration", type=float, default=30.0)
    ap.add_argument("--population-seed", type=int, default=0)
    ap.add_argument("--no-ground", action="store_true")
    ap.add_argument("--ground-only", action="store_true", help="skip the IMU-only part")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    seed = args.population_seed
    # People 0..train-1 train; the next `test` people are never seen in training.
    tr_ids = list(range(args.train))
    te_ids = list(range(100, 100 + args.test))
    result: dict = {"population_seed": seed}
    t0 = time.perf_counter()
    train = (
        []
        if args.ground_only
        else [imu_walk(args.out, s, 0, args.duration, seed)[0] for s in tr_ids]
    )
    test = []
    for s in [] if args.ground_only else te_ids:
        for d in (0, 1):
            w, m, group = imu_walk(args.out, s, d, args.duration, seed)
            test.append((w, m, f"{group}, donning {d}"))
    if train:
        _log(f"{len(train) + len(test)} IMU walks in {time.perf_counter() - t0:.0f} s")
        result["imu"] = {
            "train_people": tr_ids, "test_people": te_ids, "duration_s": args.duration,
            "models": evaluate(IMU_MODELS, train, test),
        }  # fmt: skip
    if not args.no_ground:
        g_tr = list(range(args.ground_train))
        g_te = list(range(100, 100 + args.ground_test))
        gtrain = [ground_walk(args.out, s, 0, args.ground_duration, seed)[0] for s in g_tr]
        gtest = []
        for s in g_te:
            for d in (0, 1):
                w, m, group = ground_walk(args.out, s, d, args.ground_duration, seed)
                gtest.append((w, m, f"{group}, donning {d}"))
        result["ground"] = {
            "train_people": g_tr, "test_people": g_te, "duration_s": args.ground_duration,
            "models": evaluate({**GROUND_MODELS, **IMU_MODELS}, gtrain, gtest),
        }  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    name = "results_ground.json" if args.ground_only else "results.json"
    (args.out / name).write_text(json.dumps(result, indent=1))
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print_report(result)


def print_report(r: dict) -> None:
    for part, title in (("imu", "IMU walks"), ("ground", "walks with depth (ground pass)")):
        if part not in r:
            continue
        d = r[part]
        print(f"\nleave-people-out, {title}: train {len(d['train_people'])} people x 1 donning, "
              f"test {len(d['test_people'])} other people x 2 donnings, {d['duration_s']:g} s "
              "walks (target RMSE <= 4 %, >= 95 % within +-10 %)")  # fmt: skip
        for name, v in d["models"].items():
            for key in ("raw", "pll"):
                a = v[key]["all"]
                per = ", ".join(f"{t} {e['rmse']:.2f}" for t, e in v[key].items() if t != "all")
                print(f"  {name + (' + PLL' if key == 'pll' else ''):72s} RMSE {a['rmse']:5.2f} % "
                      f"within {a['within_10']:5.1f} %  missing {a['n_missing']}  [{per}]")  # fmt: skip


if __name__ == "__main__":
    main()

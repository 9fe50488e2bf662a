"""Gait phase on real walks, leaving subjects out: ipol_gait's right-foot IMU, 14 subjects.

Every trial of the 20-trial subset in ``../shared/data/ipol_gait`` (14 subjects, 26-79 years)
is labelled from its hand-checked heel strikes (the ``end`` of each RightFootEvents swing).
Subjects are split into 2 folds of 7 (``--folds 4``: 4 folds of 3-4); each fold is tested by
models trained on the other subjects (no trial of a test subject is ever in training). Compared:

- the baseline the issue names: a plain lagged-window gradient-boosting model (raw sensor-frame
  gyro and accel at lags 0-300 ms every 30 ms, scikit-learn's HistGradientBoostingRegressor
  with its defaults on cos and sin of the phase);
- vdga's previous default (causal MLP on sensor-frame IMU + lags, phase-locked loop);
- the walk-frame models (gyro/accel in the donning-invariant walk frame, per-walk normalised
  rate, lags; boosted trees or the MLP; with and without the loop).

Trials with lost packets inside the trial (6-1, 7-1, 7-2, 8-1, 11-1) are put on a uniform
100 Hz grid of the packet counter (linear over the gaps; the README: the events line up with
the packet counter there); the others use the row number, as the data set's own code.

Usage: .venv/bin/python tools/eval_gait_ipol.py [--json] [--folds 2|4]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vdga.gait import (
    GaitWalk,
    GbmPhasorRegressor,
    MlpPhasorRegressor,
    TrackerConfig,
    evaluate_phase,
    fit_phase_model,
    label_walk,
    predict_walk,
)

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipol_gait" / "GaitData"
TRIALS = ["1-1", "1-2", "2-1", "3-1", "3-2", "4-1", "4-2", "5-1", "6-1", "7-1", "7-2", "8-1",
          "9-1", "10-1", "11-1", "12-1", "12-2", "13-1", "13-2", "14-1"]  # fmt: skip
#: Trials with lost right-foot packets inside TrialBoundaries (the data set's README).
LOSSY = {"6-1", "7-1", "7-2", "8-1", "11-1"}
#: Two folds of 7 subjects, mixing ages (7, 10, 13 are 66-79 years): each half is tested by
#: models fitted on the other half (two folds keep the run within ~25 min on a shared
#: 2-core machine; ``--folds 4`` splits 3-4 subjects out at a time).
FOLDS = [(1, 2, 4, 6, 7, 10, 12), (3, 5, 8, 9, 11, 13, 14)]
FOLDS_4 = [(1, 4, 7, 12), (2, 6, 10, 14), (3, 5, 13), (8, 9, 11)]
#: Every TRAIN_STRIDE-th labelled sample trains (100 Hz is oversampled for the fit; this
#: quarters the fitting time on a shared machine); every sample is tested.
TRAIN_STRIDE = 4
#: The baseline's lags: 0-300 ms every 30 ms (samples at 100 Hz).
BASELINE_LAGS = tuple(range(0, 31, 3))


def ipol_walk(code: str, folder: Path = DATA) -> tuple[GaitWalk, dict]:
    """A trial as a GaitWalk (right-foot IMU inside TrialBoundaries, phase labelled from the
    hand-checked heel strikes) and its metadata."""
    a = np.loadtxt(folder / f"{code}_rf.txt", skiprows=2)
    meta = json.loads((folder / f"{code}.json").read_text())
    if code in LOSSY:
        pc = a[:, 0] - a[0, 0]
        pc, first = np.unique(pc, return_index=True)  # a repeated packet number: keep the first
        a = a[first]
        grid = np.arange(int(pc[-1]) + 1, dtype=np.float64)
        a = np.column_stack([grid] + [np.interp(grid, pc, a[:, c]) for c in range(1, 7)])
    start, end = meta["TrialBoundaries"]
    t_ns = np.arange(a.shape[0], dtype=np.int64) * 10_000_000
    strikes = t_ns[[ev[1] for ev in meta["RightFootEvents"] if ev[1] < a.shape[0]]]
    sl = slice(start, min(end, a.shape[0]))
    walk = GaitWalk(
        code, t_ns[sl], a[sl, 4:7], a[sl, 1:4], None, np.zeros(0, np.int64), np.zeros(0),
        heel_strike_ns=strikes,
    )  # fmt: skip
    return walk, meta


def lagged_window(walk: GaitWalk, lags=BASELINE_LAGS) -> np.ndarray:
    """The baseline's predictors: raw gyro + accel (sensor frame) at each lag (causal; the
    first samples repeat the first row)."""
    x = np.concatenate([walk.gyro_rad_s, walk.accel_m_s2], axis=1)
    idx = np.arange(x.shape[0])
    return np.concatenate([x[np.maximum(idx - k, 0)] for k in lags], axis=1)


def baseline_fold(train: list[GaitWalk], test: list[GaitWalk]) -> list[np.ndarray]:
    """Plain lagged-window gradient boosting (scikit-learn's defaults) on cos and sin; phase by
    atan2; per test walk the predicted phase (N,)."""
    from sklearn.ensemble import HistGradientBoostingRegressor

    X, y = [], []
    for w in train:
        _, lab = label_walk(w)
        m = lab.valid & (np.arange(lab.valid.size) % TRAIN_STRIDE == 0)
        X.append(lagged_window(w)[m])
        y.append(lab.phase[m])
    X, y = np.concatenate(X), np.concatenate(y)
    a = 2 * np.pi * y
    models = [
        HistGradientBoostingRegressor(random_state=0).fit(X, t) for t in (np.cos(a), np.sin(a))
    ]
    out = []
    for w in test:
        Xt = lagged_window(w)
        c, s = (m.predict(Xt) for m in models)
        out.append((np.arctan2(s, c) / (2 * np.pi)) % 1.0)
    return out


#: name -> (features, regressor factory, tracker); tracked models are reported with and
#: without their phase-locked loop (the raw regression).
MODELS = {
    "general (default): walk frame + lags, boosted trees": (
        "inv+inv_norm+lags", lambda: GbmPhasorRegressor(), TrackerConfig()),
}  # fmt: skip
#: vdga's previous default (``--with-previous``; README before issue 14: 4.66 % on the old
#: 7/6-trial split, 8.9 % measured elsewhere on 10 young -> other subjects).
PREVIOUS = {
    "previous default: MLP, sensor-frame IMU + lags": (
        "imu+lags", lambda: MlpPhasorRegressor(), TrackerConfig()),
}  # fmt: skip


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run(models: dict, folds=FOLDS) -> dict:
    walks = {}
    for c in TRIALS:
        w, meta = ipol_walk(c)
        walks[c] = (w, meta)
    subj = {c: walks[c][1]["Subject"] for c in TRIALS}
    age = {c: walks[c][1]["Age"] for c in TRIALS}
    names = ["baseline: plain lagged GBM"]
    for name in models:
        names += [name, name + " + PLL"]
    res = {name: {"y": [], "p": [], "age": []} for name in names}
    for fold in folds:
        test = [walks[c][0] for c in TRIALS if subj[c] in fold]
        train = [walks[c][0] for c in TRIALS if subj[c] not in fold]
        ys = [label_walk(w)[1].phase for w in test]
        ages = [np.full(w.stamp_ns.size, age[w.name]) for w in test]
        t0 = time.perf_counter()
        for y, p, a in zip(ys, baseline_fold(train, test), ages, strict=True):
            r = res["baseline: plain lagged GBM"]
            r["y"].append(y), r["p"].append(p), r["age"].append(a)
        _log(f"fold {fold}: baseline {time.perf_counter() - t0:.0f} s")
        for name, (feats, make, tracker) in models.items():
            t0 = time.perf_counter()
            rows = [np.arange(w.stamp_ns.size) % TRAIN_STRIDE == 0 for w in train]
            model = fit_phase_model(train, rows, features=feats, regressor=make(), tracker=tracker)
            for w, y, a in zip(test, ys, ages, strict=True):
                pred = predict_walk(model, w)
                for key, col in ((name, "raw_phase"), (name + " + PLL", "phase")):
                    r = res[key]
                    r["y"].append(y), r["p"].append(pred[col]), r["age"].append(a)
            _log(f"fold {fold}: {name} {time.perf_counter() - t0:.0f} s")
    out = {}
    for name, r in res.items():
        y, p, a = (np.concatenate(r[k]) for k in ("y", "p", "age"))
        allv, _ = evaluate_phase(y, p)
        young, _ = evaluate_phase(y[a < 65], p[a < 65])
        old, _ = evaluate_phase(y[a >= 65], p[a >= 65])
        out[name] = {"all": allv.as_percent(), "under_65": young.as_percent(),
                     "65_and_over": old.as_percent()}  # fmt: skip
    return {"folds": [list(f) for f in folds], "models": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--folds", type=int, choices=(2, 4), default=2)
    ap.add_argument("--with-previous", action="store_true", help="also vdga's previous default")
    args = ap.parse_args()
    if not DATA.exists():
        sys.exit(f"{DATA}: ipol_gait not found")
    models = {**MODELS, **PREVIOUS} if args.with_previous else MODELS
    r = run(models, FOLDS_4 if args.folds == 4 else FOLDS)
    if args.json:
        print(json.dumps(r, indent=1))
        return
    print(
        f"ipol_gait right-foot IMU, leave-subjects-out ({len(r['folds'])} folds of 14 subjects; 20 trials)"
    )
    print(
        f"  {'model':56s} {'RMSE':>6s} {'±10%':>6s} {'<65 RMSE':>9s} {'>=65 RMSE':>9s} {'missing':>8s}"
    )
    for name, v in r["models"].items():
        a, y, o = v["all"], v["under_65"], v["65_and_over"]
        print(f"  {name:56s} {a['rmse']:6.2f} {a['within_10']:6.1f} {y['rmse']:9.2f} "
              f"{o['rmse']:9.2f} {a['n_missing']:8d}")  # fmt: skip


if __name__ == "__main__":
    main()

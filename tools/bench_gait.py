"""Benchmark the online phase estimator: time per IMU sample (target < 50 us).

Prints the median and 99th percentile per-sample time of :class:`OnlinePhaseEstimator` for
the dissertation's linear model (X_b), the causal MLP model (IMU + orientation + ground +
lags, with the phase-locked loop) and the general model (boosted trees on the walk-frame
features with ground, lags and the loop), beside baselines measured in the same run:
scikit-learn's own ``predict`` on one sample (how the model would run without the array
forward pass; for the trees, HistGradientBoostingRegressor's), and the batch path's cost per
sample. The machine is shared, so medians and ratios are reported.

Usage: .venv/bin/python tools/bench_gait.py [--samples 3000] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.gait import (
    GaitWalk,
    GbmPhasorRegressor,
    GroundSeries,
    MlpPhasorRegressor,
    OnlinePhaseEstimator,
    PhasorRegressor,
    TrackerConfig,
    fit_phase_model,
    predict_walk,
)

TARGET_US = 50.0


def synthetic_walk(n: int, seed: int = 0) -> GaitWalk:
    """Walk-like signals with a known phase (timing does not depend on realism)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    phase = (t * 1.0) % 1.0
    a = 2 * np.pi * phase
    theta = 0.35 * np.sin(a) + 0.1 * np.sin(2 * a)
    R = Rotation.from_euler("y", theta[:, None])
    gyro = np.stack([0.05 * np.sin(a), np.gradient(theta, t), 0.02 * np.cos(2 * a)], 1)
    accel = R.inv().apply([0, 0, 9.81]) + rng.normal(0, 0.2, (n, 3))
    fsr_v = np.where(phase < 0.4, 3.2, 0.0)
    t_ns = 1_700_000_000_000_000_000 + np.rint(t * 1e9).astype(np.int64)
    tg = t_ns[::3]
    thg = theta[::3]
    normal_c = np.stack([np.zeros_like(thg), -np.cos(thg), np.sin(thg)], 1)
    nw = np.tile([0.0, 0.0, 1.0], (tg.size, 1))  # level ground
    ground = GroundSeries(tg, normal_c, 0.3 + 0.05 * np.sin(a[::3]), nw)
    return GaitWalk("bench", t_ns, gyro, accel, R.as_quat(), t_ns, fsr_v, ground)


def time_online(model, walk: GaitWalk, n: int) -> np.ndarray:
    est = OnlinePhaseEstimator(model=model).reset()
    g = walk.ground
    k = 0
    dt = np.empty(n)
    stamps = walk.stamp_ns.tolist()
    for i in range(n):
        t = stamps[i]
        while k < g.stamp_ns.size and g.stamp_ns[k] <= t:
            est.update_plane(int(g.stamp_ns[k]), g.normal_c[k], float(g.height_m[k]), g.normal_w[k])
            k += 1
        gy, ac, q = walk.gyro_rad_s[i], walk.accel_m_s2[i], walk.quat_xyzw[i]
        t0 = time.perf_counter()
        est.estimate(t, gy, ac, q)
        dt[i] = time.perf_counter() - t0
    return dt * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    n = args.samples
    walk = synthetic_walk(max(n, 3000))
    rows = {}
    for name, feats, reg, trk in [
        ("thesis X_b (least squares)", "imu+ground", PhasorRegressor(), None),
        (
            "causal MLP + PLL",
            "imu+ground+orient+lags",
            MlpPhasorRegressor(max_iter=30),
            TrackerConfig(),
        ),
        (
            "general: walk frame, trees + PLL",
            "inv+inv_norm+inv_up+inv_ground_n+lags",
            GbmPhasorRegressor(),
            TrackerConfig(),
        ),
    ]:
        model = fit_phase_model([walk], features=feats, regressor=reg, tracker=trk)
        us = time_online(model, walk, n)
        t0 = time.perf_counter()
        predict_walk(model, walk)
        batch_us = (time.perf_counter() - t0) / walk.stamp_ns.size * 1e6
        rows[name] = {
            "features": len(model.features.names),
            "online_median_us": float(np.median(us)),
            "online_p99_us": float(np.percentile(us, 99)),
            "batch_per_sample_us": batch_us,
            "target_us": TARGET_US,
            "median_over_target": float(np.median(us) / TARGET_US),
        }
    # Baseline: scikit-learn's own predict on one sample of the MLP's predictors.
    import warnings

    from sklearn.neural_network import MLPRegressor

    X = np.random.default_rng(0).normal(size=(500, rows["causal MLP + PLL"]["features"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mlp = MLPRegressor(hidden_layer_sizes=(48,), max_iter=5).fit(X, X[:, :2])
    sk = np.empty(300)
    for i in range(sk.size):
        t0 = time.perf_counter()
        mlp.predict(X[i : i + 1])
        sk[i] = time.perf_counter() - t0
    sk_us = float(np.median(sk) * 1e6)
    for r in rows.values():
        r.setdefault("sklearn_single_predict_us", sk_us)
        r.setdefault("online_vs_sklearn_predict", r["online_median_us"] / sk_us)
    # Baseline for the trees: scikit-learn's HistGradientBoostingRegressor.predict on one
    # sample (two of them, cos and sin, with the same settings).
    from sklearn.ensemble import HistGradientBoostingRegressor

    gb = rows["general: walk frame, trees + PLL"]
    Xg = np.random.default_rng(1).normal(size=(3000, gb["features"]))
    hgbs = [
        HistGradientBoostingRegressor(max_iter=60, learning_rate=0.25, max_leaf_nodes=15, max_depth=4,
                                      early_stopping=False).fit(Xg, Xg[:, c])
        for c in range(2)
    ]  # fmt: skip
    hk = np.empty(300)
    for i in range(hk.size):
        t0 = time.perf_counter()
        for h in hgbs:
            h.predict(Xg[i : i + 1])
        hk[i] = time.perf_counter() - t0
    gb["sklearn_single_predict_us"] = float(np.median(hk) * 1e6)
    gb["online_vs_sklearn_predict"] = gb["online_median_us"] / gb["sklearn_single_predict_us"]
    mlp_row = rows["causal MLP + PLL"]
    gb["online_vs_causal_mlp"] = gb["online_median_us"] / mlp_row["online_median_us"]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"online phase estimator, {n} samples (target < {TARGET_US:.0f} us per sample)")
    for name, r in rows.items():
        print(
            f"  {name:28s} {r['features']:3d} predictors: median {r['online_median_us']:6.1f} us, "
            f"p99 {r['online_p99_us']:6.1f} us ({r['median_over_target']:.2f} x target); "
            f"batch {r['batch_per_sample_us']:.2f} us/sample"
        )
    print(
        f"  baseline: scikit-learn MLPRegressor.predict on one sample: {sk_us:.1f} us "
        f"(online MLP path is {rows['causal MLP + PLL']['online_vs_sklearn_predict']:.2f} x that)"
    )
    print(
        f"  baseline: scikit-learn HistGradientBoostingRegressor.predict (cos + sin) on one "
        f"sample: {gb['sklearn_single_predict_us']:.1f} us (online trees path is "
        f"{gb['online_vs_sklearn_predict']:.2f} x that, {gb['online_vs_causal_mlp']:.2f} x the MLP's)"
    )


if __name__ == "__main__":
    main()

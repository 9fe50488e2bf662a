#!/usr/bin/env python
"""Accuracy of vdga.impedance on simulated ankles and its numbers on the reklab_ankle records.

1. Synthetic recovery: 20 s position-perturbation records (``simulate_ankle``) with known K,
   B, I over a grid of stiffness (60, 120, 185 N m/rad, the reklab range) and torque noise
   (0.1, 0.5, 2 N m); median absolute percentage error over seeds of K, B, I for the
   parametric fit (``SecondOrderImpedance``) and the IRF (``IrfImpedance``).
2. Time-varying: K(t) across a simulated stance (``simulate_ankle_ensemble``, known profile
   40-300 N m/rad) by ensemble least squares, RMSE against the truth vs the number of trials.
3. Force-plate inertia (ch. 2): unloaded 30 s runs at 350 Hz (``simulate_force_plate``, truth =
   Table 1's mean, mass 4.64 kg, noise 0.1 N m / 1 N), Min/Mean/Max/Std over seeds in Table 1's
   layout (g m^2, mm) and the reconstruction VAF.
4. Real data (../shared/data/reklab_ankle, skipped if absent): K, B, I, %VAF per record for
   both estimators next to the README's sanity fit, plus the spread of K over 2 s windows with
   25 % overlap (the windowing of dissertation 3.4).
5. Real walking (../shared/data/gatk_gait, skipped if absent): ankle quasi-stiffness over
   controlled dorsiflexion of each stance, N m/rad/kg, beside the dissertation's static-pose
   DP stiffness range (ch. 4: 1.2-5.0 N m/rad/kg).

    .venv/bin/python tools/eval_impedance.py            # ~30 s
    .venv/bin/python tools/eval_impedance.py --quick --json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from vdga.datasets import load_gatk_gait, load_reklab_ankle
from vdga.impedance import (
    EnsembleTimeVaryingImpedance,
    ForcePlateInertia,
    IrfImpedance,
    SecondOrderImpedance,
    controlled_dorsiflexion,
    quasi_stiffness,
    simulate_ankle,
    simulate_ankle_ensemble,
    simulate_force_plate,
)

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
DATA = SHARED / "reklab_ankle"
GATK = SHARED / "gatk_gait"
RECORDS = ("z_pf", "z_pf2", "z_df", "z_df2", "z_df3")
README = {  # README sanity fit: K, B, I (negated: torque and angle have opposite signs), VAF
    "z_pf": (106.0, 0.251, 0.0191, 57.6),
    "z_pf2": (183.4, 0.875, 0.0174, 68.1),
    "z_df": (104.5, 1.132, 0.0169, 84.1),
    "z_df2": (60.0, 0.699, 0.0144, 92.6),
    "z_df3": (158.6, 1.253, 0.0138, 86.0),
}


def _pct(est, true):
    return 100.0 * abs(est - true) / abs(true)


def synthetic(seeds: int, duration_s: float) -> list[dict]:
    rows = []
    for k in (60.0, 120.0, 185.0):
        for noise in (0.1, 0.5, 2.0):
            errs = {m: [] for m in ("parametric", "irf")}
            vafs = {m: [] for m in ("parametric", "irf")}
            for seed in range(seeds):
                rec = simulate_ankle(stiffness_nm_per_rad=k, damping_nms_per_rad=0.8,
                                     inertia_kgm2=0.015, duration_s=duration_s,
                                     torque_noise_nm=noise, random_state=seed)  # fmt: skip
                for name, est in (("parametric", SecondOrderImpedance()), ("irf", IrfImpedance())):
                    est.estimate(rec.angle_rad, rec.torque_nm, rate_hz=rec.rate_hz)
                    errs[name].append((_pct(est.stiffness_nm_per_rad_, k),
                                       _pct(est.damping_nms_per_rad_, 0.8),
                                       _pct(est.inertia_kgm2_, 0.015)))  # fmt: skip
                    vafs[name].append(est.vaf_)
            for name in errs:
                med = np.median(np.asarray(errs[name]), axis=0)
                rows.append({"model": name, "K_true": k, "noise_nm": noise,
                             "K_err_pct": med[0], "B_err_pct": med[1], "I_err_pct": med[2],
                             "vaf": float(np.median(vafs[name]))})  # fmt: skip
    return rows


def time_varying(trial_counts) -> list[dict]:
    rows = []
    for n in trial_counts:
        ens = simulate_ankle_ensemble(n_trials=n, random_state=1)
        est = EnsembleTimeVaryingImpedance().estimate(
            ens.angle_rad, ens.torque_nm, rate_hz=ens.rate_hz
        )
        idx = np.round(est.time_s_ * ens.rate_hz).astype(int)
        err = (est.stiffness_nm_per_rad_ - ens.stiffness_nm_per_rad[idx])[1:-1]
        b_err = est.damping_nms_per_rad_[1:-1] - ens.damping_nms_per_rad
        rows.append({"trials": n, "bins": int(est.time_s_.size),
                     "K_rmse": float(np.sqrt(np.mean(err**2))),
                     "K_max_err": float(np.abs(err).max()),
                     "K_peak": float(ens.stiffness_nm_per_rad.max()),
                     "B_rmse": float(np.sqrt(np.mean(b_err**2))),
                     "median_vaf": float(np.median(est.vaf_))})  # fmt: skip
    return rows


def force_plate(seeds: int, duration_s: float) -> dict:
    params, vaf_t, vaf_f = [], [], []
    for seed in range(seeds):
        run = simulate_force_plate(duration_s=duration_s, torque_noise_nm=0.1, force_noise_n=1.0,
                                   random_state=seed)  # fmt: skip
        est = ForcePlateInertia().estimate(
            run.angular_velocity_rad_s, run.angular_acceleration_rad_s2, run.velocity_m_s,
            run.acceleration_m_s2, run.force_n, run.torque_nm,
        )  # fmt: skip
        params.append(np.concatenate([est.moments_kgm2_ * 1e3, est.products_kgm2_ * 1e3,
                                      est.com_m_ * 1e3]))  # fmt: skip
        vaf_t.append(est.vaf_torque_)
        vaf_f.append(est.vaf_force_)
    p = np.asarray(params)
    return {"truth": (run.theta[:9] * 1e3).tolist(), "min": p.min(0).tolist(),
            "mean": p.mean(0).tolist(), "max": p.max(0).tolist(), "std": p.std(0).tolist(),
            "vaf_torque": np.mean(vaf_t, 0).tolist(), "vaf_force": np.mean(vaf_f, 0).tolist(),
            "runs": seeds}  # fmt: skip


TABLE1 = {  # dissertation Table 1 (g m^2, g m^2, mm) and the VAFs of 2.3
    "Mean": [35.0, 131.7, 119.6, 0.1, 1.9, 0.4, 4.8, -6.9, 2.3],
    "Std": [1.9, 18.8, 2.5, 1.2, 0.4, 1.2, 1.3, 2.9, 1.3],
    "vaf_torque": [95.7, 85.1, 98.0],
    "vaf_force": [95.3, 85.4, 97.5],
}


def real(window_s: float = 2.0, overlap: float = 0.25) -> list[dict]:
    rows = []
    for name in RECORDS:
        path = DATA / f"{name}.npz"
        if not path.exists():
            return []
        r = load_reklab_ankle(name, SHARED)
        q, tq, rate = r.position_rad, r.torque_nm, r.rate_hz
        row = {"record": name, "readme": README[name]}
        for label, est in (("parametric", SecondOrderImpedance()),
                           ("parametric_outlier2.5", SecondOrderImpedance(outlier_sd=2.5)),
                           ("parametric_gradient", SecondOrderImpedance(derivative="gradient")),
                           ("irf", IrfImpedance())):  # fmt: skip
            est.estimate(q, tq, rate_hz=rate)
            row[label] = (-est.stiffness_nm_per_rad_, -est.damping_nms_per_rad_,
                          -est.inertia_kgm2_, est.vaf_)  # fmt: skip
        # Windowed K (dissertation 3.4: 2 s windows, 25 % overlap).
        w = round(window_s * rate)
        step = round(w * (1 - overlap))
        ks = [-SecondOrderImpedance().estimate(q[i : i + w], tq[i : i + w], rate_hz=rate)
              .stiffness_nm_per_rad_ for i in range(0, q.size - w + 1, step)]  # fmt: skip
        row["window_K"] = (float(np.median(ks)), *np.percentile(ks, [25, 75]).tolist(), len(ks))
        rows.append(row)
    return rows


def walking() -> list[dict]:
    if not (GATK / "refresults.mat").exists():
        return []
    g = load_gatk_gait(SHARED)
    angle, moment = g.ankle_angle_rad, g.ankle_moment_nm_per_kg  # plantarflexion positive
    rows = []
    for s in controlled_dorsiflexion(angle, g.stance):  # FP2 Fy > 20 N
        qs = quasi_stiffness(angle[s], moment[s])
        rows.append({"t0_s": float(g.time_s[s.start]), "t1_s": float(g.time_s[s.stop - 1]),
                     "quasi_stiffness_nm_per_rad_kg": -qs.slope_nm_per_rad, "r2": qs.r2,
                     "dorsiflexion_deg": float(np.rad2deg(np.ptp(angle[s])))})  # fmt: skip
    return rows


def _print(syn, tv, fp, rl, wk) -> None:
    print("## Synthetic recovery (median |error| %, 20 s records)\n")
    print("| model | K true | noise N m | K err % | B err % | I err % | VAF % |")
    print("|---|---|---|---|---|---|---|")
    for r in syn:
        print(f"| {r['model']} | {r['K_true']:g} | {r['noise_nm']:g} | {r['K_err_pct']:.2f} | "
              f"{r['B_err_pct']:.2f} | {r['I_err_pct']:.2f} | {r['vaf']:.1f} |")  # fmt: skip
    print("\n## Time-varying K(t) (profile 40-300 N m/rad, 0.72 s stance, 500 Hz)\n")
    print("| trials | bins | K RMSE N m/rad | K max err | B RMSE N m s/rad | median VAF % |")
    print("|---|---|---|---|---|---|")
    for r in tv:
        print(f"| {r['trials']} | {r['bins']} | {r['K_rmse']:.2f} | {r['K_max_err']:.2f} | "
              f"{r['B_rmse']:.3f} | {r['median_vaf']:.1f} |")  # fmt: skip
    print(f"\n## Force-plate inertia ({fp['runs']} simulated unloaded runs; Table 1 layout)\n")
    print("| | Ixx | Iyy | Izz | Iyz | Ixz | Ixy | rx mm | ry mm | rz mm |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows = [("truth (= Table 1 mean)", fp["truth"])] + [
        (k, fp[k]) for k in ("min", "mean", "max", "std")
    ]
    rows += [("dissertation Mean", TABLE1["Mean"]), ("dissertation Std", TABLE1["Std"])]
    for label, v in rows:
        print(f"| {label} | " + " | ".join(f"{x:.2f}" for x in v) + " |")
    vt, vf = fp["vaf_torque"], fp["vaf_force"]
    print(f"\nVAF torque x/y/z {vt[0]:.1f} / {vt[1]:.1f} / {vt[2]:.1f} %, force "
          f"{vf[0]:.1f} / {vf[1]:.1f} / {vf[2]:.1f} % (dissertation: torque 95.7 / 85.1 / 98.0, "
          "force 95.3 / 85.4 / 97.5)")  # fmt: skip
    if wk:
        print("\n## gatk_gait walking: ankle quasi-stiffness, controlled dorsiflexion\n")
        print("| stance | span deg | quasi-stiffness N m/rad/kg | R^2 |")
        print("|---|---|---|---|")
        for r in wk:
            print(f"| {r['t0_s']:.2f}-{r['t1_s']:.2f} s | {r['dorsiflexion_deg']:.1f} | "
                  f"{r['quasi_stiffness_nm_per_rad_kg']:.2f} | {r['r2']:.3f} |")  # fmt: skip
        print("\n(dissertation ch. 4, static poses FF..TS: DP stiffness ~1.2 to 5.0 N m/rad/kg)")
    if not rl:
        print("\n(reklab_ankle data absent: real-data table skipped)")
        return
    print("\n## reklab_ankle (signs flipped: torque is anti-correlated with angle)\n")
    print("| record | README K / B / I / VAF | parametric | + outliers 2.5 SD | central diff. | IRF | "
          "2 s windows: K median [IQR] (n) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")

    def f(v):
        return f"{v[0]:.1f} / {v[1]:.3f} / {v[2]:.4f} / {v[3]:.1f}"

    for r in rl:
        wk = r["window_K"]
        print(f"| {r['record']} | {f(r['readme'])} | {f(r['parametric'])} | "
              f"{f(r['parametric_outlier2.5'])} | {f(r['parametric_gradient'])} | {f(r['irf'])} | "
              f"{wk[0]:.1f} [{wk[1]:.1f}, {wk[2]:.1f}] ({wk[3]}) |")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 seed, 5 s records, fewer trials")
    ap.add_argument("--json", action="store_true", help="print JSON instead of tables")
    args = ap.parse_args(argv)
    seeds, dur, trials = (1, 5.0, (20,)) if args.quick else (5, 20.0, (20, 60, 100))
    syn = synthetic(seeds, dur)
    tv = time_varying(trials)
    fp = force_plate(2, 5.0) if args.quick else force_plate(10, 30.0)
    rl = real()
    wk = walking()
    if args.json:
        print(
            json.dumps(
                {
                    "synthetic": syn,
                    "time_varying": tv,
                    "force_plate": fp,
                    "real": rl,
                    "walking": wk,
                },
                indent=1,
            )
        )
    else:
        _print(syn, tv, fp, rl, wk)
    return 0


if __name__ == "__main__":
    sys.exit(main())

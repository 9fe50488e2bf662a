"""Realism of the simulated walk against real shank-IMU data and the dissertation's figures.

Usage: .venv/bin/python tools/sim_realism.py [--duration 120] [--seed 1] [--out docs/figures/sim_realism.png] [--json]
       [--population 20] [--population-seed 0] [--population-duration 60] [--table]

1. Simulates a level walk at 0.77 cycles/s (the real dataset's mean stride of 1.3 s) and
   compares, as issue 3 asks, the gyro axis of largest variance (signed so that swing is
   positive) averaged in ten 10 % bins from heel strike with the real profile
   (correlation >= 0.95), and the gyro / specific-force magnitude statistics.
2. Simulates the dissertation's cadence (1.02 +- 0.11 cycles/s) and draws the FSR voltage
   and the IMU signals across the gait cycle (the dissertation's Figures 26 and 27), plus
   the camera's height and view angle over the cycle (the floor in view).
3. The population (``--population N``, default 20 people per group; 0 skips it): the mean
   walk and N young and N elderly simulated people (``vdga.sim.population_walk_configs``,
   IMU-only walks) beside the real subjects of ``../shared/data``: ipol_gait (Xsens *foot*
   IMUs of 14 people aged 26-79, 20 trials; straight walking only, the U-turn left out) and
   gatk_gait (one treadmill subject: sagittal knee and malleolus markers for the shank angle,
   ~2 strides; 46 strides of vertical force for cadence and stance). Foot quantities of the
   simulation come from its true foot orientation, shank ones from the shank (angle) and the
   simulated shank IMU (gyro): a foot IMU is not a shank IMU, so each row compares like with
   like. ``--table`` prints the markdown table (docs/sim.md, README).
Heel strikes for the cycle come from the FSR (first sample above 2.1 V), as the
dissertation segments its data; the IMU is only rendered, no depth, so this runs in seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np


def _walk(cadence: float, sd: float, duration: float, seed: int):
    from vdga.sim import WalkConfig, WalkSimulator

    cfg = WalkConfig(duration_s=duration, seed=seed)
    cfg = cfg.replace(gait=dataclasses.replace(cfg.gait, cadence_hz=cadence, cadence_sd_hz=sd))
    sim = WalkSimulator(cfg)
    wins = list(sim.windows(render=False))
    cat = {f: np.concatenate([getattr(w, f) for w in wins]) for f in (
        "imu_stamp_ns", "gyro_rad_s", "accel_m_s2", "voltage_v", "cam_stamp_ns", "T_world_cam",
        "heel_strike_ns", "ground_plane")}  # fmt: skip
    t0 = cfg.start_time_ns
    cat["t"] = (cat["imu_stamp_ns"] - t0) / 1e9
    cat["t_cam"] = (cat["cam_stamp_ns"] - t0) / 1e9
    v = cat["voltage_v"]
    up = np.flatnonzero((v[1:] > 2.1) & (v[:-1] <= 2.1)) + 1
    cat["hs_fsr"] = cat["t"][up]
    cat["hs_true"] = (cat["heel_strike_ns"] - t0) / 1e9
    return sim, cat


def _per_stride(t: np.ndarray, x: np.ndarray, hs: np.ndarray, n: int = 101) -> np.ndarray:
    """Each stride (heel strike to heel strike) resampled to n phase points: (strides, n, ...)."""
    x = x.reshape(len(x), -1)
    out = []
    for a, b in itertools.pairwise(hs):
        if b - a > 2.5:
            continue
        ph = np.linspace(a, b, n)
        out.append(np.stack([np.interp(ph, t, x[:, j]) for j in range(x.shape[1])], axis=-1))
    return np.array(out)


def realism(duration: float, seed: int) -> tuple[dict, dict]:
    from vdga.sim import (
        REAL_ACCEL_STATS,
        REAL_GYRO_PROFILE_RAD_S,
        REAL_GYRO_STATS,
        REAL_PROFILE_CADENCE_HZ,
        cycle_profile,
    )

    _, w = _walk(REAL_PROFILE_CADENCE_HZ, 0.04, duration, seed)
    g, a = w["gyro_rad_s"], w["accel_m_s2"]
    axis = int(np.argmax(g.var(axis=0)))
    prof = cycle_profile(w["t"], g[:, axis], w["hs_fsr"])
    sign = 1.0 if prof[6:9].sum() > 0 else -1.0
    prof = sign * prof
    gm, am = np.linalg.norm(g, axis=1), np.linalg.norm(a, axis=1)
    res = {
        "cadence_hz": REAL_PROFILE_CADENCE_HZ,
        "duration_s": duration,
        "strides": len(w["hs_fsr"]) - 1,
        "gyro_axis": "xyz"[axis],
        "profile_sim_rad_s": np.round(prof, 2).tolist(),
        "profile_real_rad_s": REAL_GYRO_PROFILE_RAD_S.tolist(),
        "profile_correlation": round(float(np.corrcoef(prof, REAL_GYRO_PROFILE_RAD_S)[0, 1]), 4),
        "gyro_mean_rad_s": round(float(gm.mean()), 2),
        "gyro_p95_rad_s": round(float(np.percentile(gm, 95)), 2),
        "gyro_peak_rad_s": round(float(gm.max()), 2),
        "accel_mean_m_s2": round(float(am.mean()), 2),
        "accel_p95_m_s2": round(float(np.percentile(am, 95)), 2),
        "real": {"gyro": REAL_GYRO_STATS, "accel": REAL_ACCEL_STATS},
    }
    res["gyro_mean_rel_err"] = round(res["gyro_mean_rad_s"] / REAL_GYRO_STATS["mean"] - 1.0, 3)
    res["accel_mean_rel_err"] = round(res["accel_mean_m_s2"] / REAL_ACCEL_STATS["mean"] - 1.0, 3)
    res["accel_p95_rel_err"] = round(res["accel_p95_m_s2"] / REAL_ACCEL_STATS["p95"] - 1.0, 3)
    res["pass"] = bool(res["profile_correlation"] >= 0.95 and abs(res["gyro_mean_rel_err"]) <= 0.2)
    return res, {"w": w, "prof": prof, "axis": axis}


def dissertation_cycle(duration: float, seed: int) -> dict:
    sim, w = _walk(1.02, 0.11, duration, seed)
    hs = w["hs_fsr"]
    f = 1.0 / np.diff(w["hs_true"])
    lag_ms = []
    for t in w["hs_true"]:
        later = hs[hs >= t]
        if len(later):
            lag_ms.append(1e3 * (later[0] - t))
    T = w["T_world_cam"]
    height = T[:, 2, 3] - 0.0  # level floor z = 0
    down = np.degrees(np.arcsin(np.clip(-T[:, 2, 2], -1, 1)))  # optical axis below horizon
    return {
        "sim": sim,
        "w": w,
        "fsr": _per_stride(w["t"], w["voltage_v"], hs)[..., 0],
        "gyro": _per_stride(w["t"], w["gyro_rad_s"], hs),
        "accel": _per_stride(w["t"], w["accel_m_s2"], hs),
        "cam_height": _per_stride(w["t_cam"] + sim.config.mount.timeshift_cam_imu_s, height, hs)[
            ..., 0
        ],
        "cam_down": _per_stride(w["t_cam"] + sim.config.mount.timeshift_cam_imu_s, down, hs)[
            ..., 0
        ],
        "stats": {
            "cadence_mean_hz": round(float(f.mean()), 3),
            "cadence_sd_hz": round(float(f.std()), 3),
            "fsr_lag_ms_median": round(float(np.median(lag_ms)), 1),
            "fsr_lag_ms_max": round(float(np.max(lag_ms)), 1),
            "strides": len(hs) - 1,
        },
    }


# -- the population against real subjects ------------------------------------------------------
DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
IPOL_TRIALS = ["1-1", "1-2", "2-1", "3-1", "3-2", "4-1", "4-2", "5-1", "6-1", "7-1", "7-2",
               "8-1", "9-1", "10-1", "11-1", "12-1", "12-2", "13-1", "13-2", "14-1"]  # fmt: skip
#: ipol subjects of this age or older are compared with the simulated elderly.
ELDERLY_AGE = 60


def _rate_magnitude(R, t: np.ndarray) -> np.ndarray:
    """|angular rate| (N,), rad/s, of rotations R (N) sampled at times t (N,), by differences."""
    dt = np.diff(t)
    w = (R[1:] * R[:-1].inv()).magnitude() / dt
    return np.concatenate([w[:1], 0.5 * (w[1:] + w[:-1]), w[-1:]])


def _stride_stats(hs: np.ndarray, to: np.ndarray) -> dict:
    """Cadence (1 / median stride), stride-time CV and mean stance fraction from heel strikes
    and, per stride, its toe-off (NaN if none)."""
    T = np.diff(hs)
    stance = (to - hs[:-1]) / T
    return {
        "cadence_hz": float(1.0 / np.median(T)),
        "stride_cv_pct": float(100 * T.std() / T.mean()),
        "stance_pct": float(100 * np.nanmean(stance)),
    }


def _mean_cycle(t: np.ndarray, x: np.ndarray, pairs, n: int = 101) -> np.ndarray:
    """Mean over strides (heel strike a to b, explicit pairs) of x resampled to n phases."""
    return np.mean([np.interp(np.linspace(a, b, n), t, x) for a, b in pairs], axis=0)


def _profile10(t: np.ndarray, x: np.ndarray, hs: np.ndarray) -> np.ndarray:
    from vdga.sim import cycle_profile

    p = cycle_profile(t, x, hs)
    return p if p[5:9].sum() > 0 else -p  # swing positive


def ipol_trial(code: str, folder: Path | None = None) -> dict:
    """One ipol_gait trial's right-foot statistics over straight walking (between the first
    and the last heel strike of each 10 m bout, the U-turn left out). Rows are put on the
    packet-counter grid (the README: events line up with it where packets were lost)."""
    folder = folder or DATA / "ipol_gait" / "GaitData"
    a = np.loadtxt(folder / f"{code}_rf.txt", skiprows=2)
    meta = json.loads((folder / f"{code}.json").read_text())
    pc, first = np.unique(a[:, 0] - a[0, 0], return_index=True)
    grid = np.arange(int(pc[-1]) + 1, dtype=float)
    a = np.column_stack([grid] + [np.interp(grid, pc, a[first, c]) for c in range(1, 7)])
    t = grid / 100.0
    ev = np.array([e for e in meta["RightFootEvents"] if e[1] < len(t)], dtype=int)
    hs, to = ev[:, 1], ev[:, 0]
    (t0, t1), (u0, u1) = meta["TrialBoundaries"], meta["UTurnBoundaries"]
    strides, samples = [], np.zeros(len(t), bool)
    for lo, hi in ((t0, u0), (u1, t1)):
        h = hs[(hs >= lo) & (hs <= hi)]
        if len(h) < 3:
            continue
        for k in range(len(h) - 1):
            nxt = to[(to > h[k]) & (to < h[k + 1])]
            strides.append((h[k], h[k + 1], nxt[0] if len(nxt) else np.nan))
        samples[h[0] : h[-1]] = True
    st = np.array(strides, dtype=float)
    gm = np.linalg.norm(a[:, 4:7], axis=1)[samples]
    # Per bout stats, pooled: strides never span the U-turn.
    T = (st[:, 1] - st[:, 0]) / 100.0  # samples at 100 Hz -> s
    out = {
        "trial": code,
        "subject": int(meta["Subject"]),
        "age": float(meta["Age"]),
        "cadence_hz": float(1.0 / np.median(T)),
        "stride_cv_pct": float(100 * T.std() / T.mean()),
        "stance_pct": float(100 * np.nanmean((st[:, 2] - st[:, 0]) / 100.0 / T)),
        "foot_gyro_mean_rad_s": float(gm.mean()),
        "foot_gyro_p95_rad_s": float(np.percentile(gm, 95)),
        "foot_profile_rad_s": _profile10(t[samples], a[samples, 5], hs / 100.0),
    }
    sign = 1.0 if cycle_sign(t[samples], a[samples, 5], hs / 100.0) > 0 else -1.0
    out["foot_cycle_rad_s"] = sign * _mean_cycle(t, a[:, 5], st[:, :2] / 100.0)
    return out


def cycle_sign(t: np.ndarray, x: np.ndarray, hs: np.ndarray) -> float:
    """+1 if x (a sagittal rate) is positive in swing (bins 5-8 of the cycle), else -1."""
    from vdga.sim import cycle_profile

    return 1.0 if cycle_profile(t, x, hs)[5:9].sum() > 0 else -1.0


def gatk_subject(folder: Path | None = None) -> dict:
    """gatk_gait's treadmill subject: shank angle from the knee (RLEK) and malleolus (RLM)
    markers (sagittal, from vertical, + with the ankle ahead of the knee; gaps interpolated,
    6 Hz low-pass as the toolkit's inverse dynamics), heel strikes from the plate force
    (> 20 N), and cadence / stance from the 55 s vertical-force record (50 N threshold)."""
    from scipy.signal import butter, filtfilt

    folder = folder or DATA / "gatk_gait"
    d = np.loadtxt(folder / "rawdata.txt", comments="%")
    t = d[:, 0]
    cols = []
    for c in (5, 6, 7, 8):
        x = d[:, c]
        ok = np.isfinite(x)
        cols.append(np.interp(t, t[ok], x[ok]))
    kx, ky, ax, ay = cols
    b, a = butter(2, 6.0 / 50.0)
    theta = filtfilt(b, a, np.degrees(np.arctan2(ax - kx, ky - ay)))
    rate = np.gradient(np.radians(theta), t)
    fy = d[:, 14]
    on = np.flatnonzero((fy[1:] > 20) & (fy[:-1] <= 20)) + 1
    hs = t[on]
    per = []
    for a0, a1 in itertools.pairwise(hs):
        m = (t >= a0) & (t < a1)
        per.append((theta[m].max() - theta[m].min(), theta[m][0], theta[m].min(), theta[m].max(),
                    np.abs(rate[m]).max()))  # fmt: skip
    per = np.array(per)
    g = np.loadtxt(folder / "example_vertical_grf.csv", delimiter=",")
    up = np.flatnonzero((g[1:, 1] > 50) & (g[:-1, 1] <= 50)) + 1
    down = np.flatnonzero((g[1:, 1] <= 50) & (g[:-1, 1] > 50)) + 1
    ghs, gto = g[up, 0], g[down, 0]
    to = np.array([gto[(gto > a0) & (gto < a1)][0] for a0, a1 in itertools.pairwise(ghs)])
    return {
        **_stride_stats(ghs, to),
        "shank_strides": len(per),
        "shank_range_deg": float(per[:, 0].mean()),
        "shank_hs_deg": float(per[:, 1].mean()),
        "shank_min_deg": float(per[:, 2].mean()),
        "shank_max_deg": float(per[:, 3].mean()),
        "shank_peak_rate_rad_s": float(per[:, 4].mean()),
        "shank_cycle_deg": _mean_cycle(t, theta, itertools.pairwise(hs)),
    }


def sim_person(cfg) -> dict:
    """The same statistics of one simulated walk (IMU-only, level): true heel strikes and
    toe-offs, the true shank angle (sagittal, from vertical, in the walking direction) and
    foot rotation, the simulated shank IMU's gyro."""
    from vdga.sim import WalkSimulator

    sim = WalkSimulator(cfg)
    wins = list(sim.windows(render=False))
    t = (np.concatenate([w.imu_stamp_ns for w in wins]) - cfg.start_time_ns) / 1e9
    gyro = np.concatenate([w.gyro_rad_s for w in wins])
    kin = sim.kinematics
    st = kin.state(t)
    hs, to = kin.t_hs, kin.t_to
    m = (hs >= t[0]) & (hs <= t[-1])
    hs_in = hs[m]
    to_in = np.array([to[(to > a) & (to < b)][0] for a, b in itertools.pairwise(hs_in)])
    axis = st.R_w_shank.apply([0.0, 0.0, 1.0])
    p = st.ankle_w[:, :2]
    fwd = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    theta = np.degrees(np.arctan2(-(axis[:, :2] @ fwd), axis[:, 2]))
    # Sagittal rate: about the horizontal axis normal to the walking direction.
    lateral = np.array([-fwd[1], fwd[0], 0.0])
    om = (st.R_w_shank[2:] * st.R_w_shank[:-2].inv()).as_rotvec() / (t[2:] - t[:-2])[:, None]
    sag = np.abs(om @ lateral)
    per = []
    for a, b in itertools.pairwise(hs_in):
        k = (t >= a) & (t < b)
        k2 = k[1:-1]
        per.append((theta[k].max() - theta[k].min(), theta[k][0], theta[k].min(), theta[k].max(),
                    sag[k2].max()))  # fmt: skip
    per = np.array(per)
    foot = _rate_magnitude(st.R_w_foot, t)
    steady = (t >= hs_in[0]) & (t < hs_in[-1])
    om_f = (st.R_w_foot[2:] * st.R_w_foot[:-2].inv()).as_rotvec() / (t[2:] - t[:-2])[:, None]
    gm = np.linalg.norm(gyro, axis=1)
    return {
        **_stride_stats(hs_in, to_in),
        "shank_range_deg": float(per[:, 0].mean()),
        "shank_hs_deg": float(per[:, 1].mean()),
        "shank_min_deg": float(per[:, 2].mean()),
        "shank_max_deg": float(per[:, 3].mean()),
        "shank_peak_rate_rad_s": float(per[:, 4].mean()),
        "shank_gyro_mean_rad_s": float(gm.mean()),
        "shank_gyro_p95_rad_s": float(np.percentile(gm, 95)),
        "foot_gyro_mean_rad_s": float(foot[steady].mean()),
        "foot_gyro_p95_rad_s": float(np.percentile(foot[steady], 95)),
        "foot_profile_rad_s": _profile10(t[1:-1], om_f @ lateral, hs_in),
        "shank_cycle_deg": _mean_cycle(t, theta, itertools.pairwise(hs_in)),
        "foot_cycle_rad_s": cycle_sign(t[1:-1], om_f @ lateral, hs_in)
        * _mean_cycle(t[1:-1], om_f @ lateral, itertools.pairwise(hs_in)),
    }


#: Table rows: (key, label, format).
ROWS = [
    ("cadence_hz", "stride frequency (cycles/s)", "{:.2f}"),
    ("stride_cv_pct", "stride-time CV within a walk (%)", "{:.1f}"),
    ("stance_pct", "stance (% of the stride)", "{:.1f}"),
    ("shank_range_deg", "shank angle range per stride (deg)", "{:.0f}"),
    ("shank_hs_deg", "shank angle at heel strike (deg)", "{:.0f}"),
    ("shank_min_deg", "shank angle, push-off minimum (deg)", "{:.0f}"),
    ("shank_max_deg", "shank angle, swing maximum (deg)", "{:.0f}"),
    ("shank_peak_rate_rad_s", "shank sagittal rate, swing peak (rad/s)", "{:.1f}"),
    ("shank_gyro_mean_rad_s", "shank gyro magnitude mean (rad/s)", "{:.2f}"),
    ("shank_gyro_p95_rad_s", "shank gyro magnitude p95 (rad/s)", "{:.2f}"),
    ("foot_gyro_mean_rad_s", "foot angular rate magnitude mean (rad/s)", "{:.2f}"),
    ("foot_gyro_p95_rad_s", "foot angular rate magnitude p95 (rad/s)", "{:.2f}"),
    ("foot_profile_r", "foot sagittal rate profile, r with ipol's mean", "{:.2f}"),
]


def _spread(values: list[float], fmt: str) -> str:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if len(v) == 0:
        return "-"
    if len(v) == 1:
        return fmt.format(v[0])
    return f"{fmt.format(np.median(v))} [{fmt.format(v.min())}, {fmt.format(v.max())}]"


def population_table(n_per_group: int, duration_s: float, population_seed: int) -> dict:
    """The mean walk and ``n_per_group`` young and elderly people beside the real subjects."""
    from vdga.sim import REAL_GYRO_STATS, WalkConfig, population_walk_configs

    mean_walk = sim_person(WalkConfig(duration_s=duration_s, seed=1))
    sims: dict[str, list[dict]] = {"young": [], "elderly": []}
    for group in sims:
        for _, _, cfg in population_walk_configs(
            n_per_group, population_seed=population_seed, group=group, duration_s=duration_s
        ):
            sims[group].append(sim_person(cfg))
    ipol = [ipol_trial(c) for c in IPOL_TRIALS]
    # One value per ipol subject (trials of a subject averaged), split by age.
    subj: dict[int, list[dict]] = {}
    for r in ipol:
        subj.setdefault(r["subject"], []).append(r)
    real = {"young": [], "elderly": []}
    for rs in subj.values():
        keys = [k for k in rs[0] if isinstance(rs[0][k], float)]
        row = {k: float(np.mean([r[k] for r in rs])) for k in keys}
        row["foot_profile_rad_s"] = np.mean([r["foot_profile_rad_s"] for r in rs], axis=0)
        real["elderly" if row["age"] >= ELDERLY_AGE else "young"].append(row)
    curves = {
        "mean_walk": {k: mean_walk[k] for k in ("shank_cycle_deg", "foot_cycle_rad_s")},
        "sim": {
            g: {
                k: np.array([r.pop(k) for r in rows])
                for k in ("shank_cycle_deg", "foot_cycle_rad_s")
            }
            for g, rows in sims.items()
        },
        "ipol": {
            g: np.array(
                [
                    r["foot_cycle_rad_s"]
                    for r in ipol
                    if (r["age"] >= ELDERLY_AGE) == (g == "elderly")
                ]
            )
            for g in ("young", "elderly")
        },
    }
    for r in [mean_walk, *ipol]:
        r.pop("shank_cycle_deg", None)
        r.pop("foot_cycle_rad_s", None)
    ref = np.mean([r["foot_profile_rad_s"] for r in ipol], axis=0)
    for rows in (*sims.values(), *real.values(), [mean_walk]):
        for r in rows:
            r["foot_profile_r"] = float(np.corrcoef(r.pop("foot_profile_rad_s"), ref)[0, 1])
    gatk = gatk_subject()
    curves["gatk_shank_cycle_deg"] = gatk.pop("shank_cycle_deg")
    shank3 = {"shank_gyro_mean_rad_s": REAL_GYRO_STATS["mean"],
              "shank_gyro_p95_rad_s": REAL_GYRO_STATS["p95"], "cadence_hz": 0.77}  # fmt: skip
    cols = [
        ("mean walk (`WalkConfig()`)", [mean_walk]),
        (f"simulated young (n={n_per_group})", sims["young"]),
        (f"simulated elderly (n={n_per_group})", sims["elderly"]),
        (f"ipol, < {ELDERLY_AGE} y (n={len(real['young'])}, foot IMU)", real["young"]),
        (f"ipol, >= {ELDERLY_AGE} y (n={len(real['elderly'])}, foot IMU)", real["elderly"]),
        ("gatk (1 subject, treadmill)", [gatk]),
        ("issue 3 shank IMU (0.77 cycles/s)", [shank3]),
    ]
    table = {
        label: {name: _spread([r.get(key, np.nan) for r in rows], fmt) for name, rows in cols}
        for key, label, fmt in ROWS
    }
    md = ["| quantity | " + " | ".join(n for n, _ in cols) + " |",
          "| --- |" + " --- |" * len(cols)]  # fmt: skip
    md += ["| " + label + " | " + " | ".join(v.values()) + " |" for label, v in table.items()]
    return {
        "n_per_group": n_per_group,
        "duration_s": duration_s,
        "population_seed": population_seed,
        "table": table,
        "markdown": "\n".join(md),
        "gatk": gatk,
        "ipol_trials": [{k: v for k, v in r.items() if k != "foot_profile_rad_s"} for r in ipol],
        "ipol_foot_profile_rad_s": np.round(ref, 2).tolist(),
        "curves": curves,
    }


def population_figure(pop: dict, out: Path) -> None:
    """Shank angle over the cycle (population bands, the mean walk, gatk's subject) and the
    foot's sagittal rate (population, ipol's subjects)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = pop["curves"]
    ph = np.linspace(0, 100, 101)
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8), dpi=80)
    for j, (key, real, unit) in enumerate(
        [("shank_cycle_deg", None, "shank angle from vertical [deg] (+ ankle ahead)"),
         ("foot_cycle_rad_s", "ipol", "foot sagittal rate [rad/s] (+ in swing)")]
    ):  # fmt: skip
        a = ax[j]
        for g, col in (("young", "C0"), ("elderly", "C3")):
            y = c["sim"][g][key]
            a.fill_between(ph, y.min(0), y.max(0), color=col, alpha=0.2, lw=0)
            a.plot(ph, np.median(y, 0), color=col, label=f"simulated {g} (median, range)")
        a.plot(ph, c["mean_walk"][key], "k--", lw=1, label="mean walk")
        if real is None:
            a.plot(ph, c["gatk_shank_cycle_deg"], color="0.3", lw=2, label="gatk subject (markers)")
        else:
            for g, ls in (("young", "-"), ("elderly", ":")):
                for i, y in enumerate(c["ipol"][g]):
                    a.plot(ph, y, color="0.4", lw=0.6, ls=ls,
                           label=f"ipol trials, {'<' if g == 'young' else '>='} {ELDERLY_AGE} y" if i == 0 else None)  # fmt: skip
        a.set(xlabel="gait cycle [%] from heel strike", ylabel=unit)
        a.legend(fontsize=7)
    ax[0].set_title("shank: simulated population vs gatk (treadmill)")
    ax[1].set_title("foot: simulated population vs ipol foot IMUs")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def figure(res: dict, extra: dict, cyc: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 3, figsize=(13, 7), dpi=80)
    x = np.arange(5, 100, 10)
    a = ax[0, 0]
    a.bar(x - 2, res["profile_real_rad_s"], width=4, label="real shank IMU (issue 3)", color="0.6")
    a.bar(x + 2, extra["prof"], width=4, label="simulated", color="C0")
    a.set(
        title=f"gyro axis of largest variance, 0.77 cycles/s\nr = {res['profile_correlation']:.4f}",
        xlabel="gait cycle [%] (10 % bins from heel strike)",
        ylabel="rad/s",
    )
    a.legend(fontsize=8)
    ph = np.linspace(0, 100, 101)

    def band(a, y, color, label=None):
        m, s = y.mean(axis=0), y.std(axis=0)
        a.plot(ph, m, color=color, label=label)
        a.fill_between(ph, m - s, m + s, color=color, alpha=0.25, lw=0)

    band(ax[0, 1], cyc["fsr"], "k")
    ax[0, 1].axhline(2.1, ls="--", color="r", lw=0.8)
    ax[0, 1].set(
        title="FSR voltage (cf. dissertation Fig. 26)",
        xlabel="gait cycle [%]",
        ylabel="V",
        ylim=(-0.1, 3.4),
    )
    for j, c in enumerate("xyz"):
        band(ax[0, 2], cyc["gyro"][..., j], f"C{j}", c)
        band(ax[1, 0], cyc["accel"][..., j], f"C{j}", c)
    ax[0, 2].set(
        title="gyro in S (cf. Fig. 27a), 1.02 +- 0.11 cycles/s",
        xlabel="gait cycle [%]",
        ylabel="rad/s",
    )
    ax[0, 2].legend(fontsize=8)
    ax[1, 0].set(
        title="specific force in S (cf. Fig. 27b)", xlabel="gait cycle [%]", ylabel="m/s^2"
    )
    ax[1, 0].legend(fontsize=8)
    band(ax[1, 1], cyc["cam_height"], "C3")
    ax[1, 1].set(title="camera height above the floor", xlabel="gait cycle [%]", ylabel="m")
    band(ax[1, 2], cyc["cam_down"], "C4")
    ax[1, 2].axhline(22.5, ls="--", color="0.5", lw=0.8)
    ax[1, 2].set(
        title="optical axis below the horizon\n(dashed: half the 45 deg vertical FOV)",
        xlabel="gait cycle [%]",
        ylabel="deg",
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def frames_figure(out: Path, seed: int) -> None:
    """Rendered frames across one gait cycle (cf. the dissertation's Figure 23): amplitude
    and depth on level ground, depth on stairs and in the hallway."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vdga.sim import WalkConfig, WalkSimulator

    phases = [0.0, 0.2, 0.35, 0.6, 0.75, 0.9]
    rows = [
        ("level", "intensity", 2),
        ("level", "depth", 2),
        ("stairs", "depth", 5),
        ("hallway", "depth", 3),
    ]
    fig, ax = plt.subplots(
        len(rows), len(phases), figsize=(2.2 * len(phases), 1.8 * len(rows)), dpi=42
    )
    sims = {}
    for r, (terrain, kind, stride) in enumerate(rows):
        if terrain not in sims:
            sims[terrain] = WalkSimulator(WalkConfig(terrain=terrain, duration_s=12.0, seed=seed))
        sim = sims[terrain]
        kin = sim.kinematics
        k_abs = int(np.floor(kin.phase(np.array([0.0]))[0])) + stride
        t = kin._time_of_phase(k_abs + np.array(phases))
        T_wc, _ = sim.camera_and_foot_pose(t)
        bodies = sim.body_poses(t)
        for c in range(len(phases)):
            fr = sim.renderer.render(T_wc[c], [T[c] for T in bodies], np.random.default_rng(c))
            a = ax[r, c]
            if kind == "intensity":
                a.imshow(np.clip(fr.intensity, 0, np.percentile(fr.intensity, 99)), cmap="gray")
            else:
                a.imshow(fr.depth_m, cmap="turbo", vmin=0.0, vmax=2.5)
            a.set_xticks([])
            a.set_yticks([])
            if r == 0:
                a.set_title(f"{int(100 * phases[c])} % of the cycle", fontsize=9)
            if c == 0:
                a.set_ylabel(f"{terrain}\n{kind}", fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("docs/figures/sim_realism.png"))
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument(
        "--frames", type=Path, default=None, help="also render sample frames to this PNG"
    )
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--population", type=int, default=20, help="people per group (0: skip)")
    ap.add_argument("--population-seed", type=int, default=0)
    ap.add_argument("--population-duration", type=float, default=60.0)
    ap.add_argument("--table", action="store_true", help="print the population's markdown table")
    ap.add_argument("--population-figure", type=Path, default=None,
                    help="also draw the population's cycle curves to this PNG")  # fmt: skip
    args = ap.parse_args()
    if args.population > 0:
        pop = population_table(args.population, args.population_duration, args.population_seed)
        if args.population_figure is not None:
            population_figure(pop, args.population_figure)
        if args.table and not args.json:
            print(pop["markdown"])
            return
    res, extra = realism(args.duration, args.seed)
    cyc = dissertation_cycle(args.duration, args.seed)
    res["dissertation_cadence"] = cyc["stats"]
    if not args.no_figure:
        figure(res, extra, cyc, args.out)
        res["figure"] = str(args.out)
    if args.frames is not None:
        frames_figure(args.frames, args.seed)
        res["frames_figure"] = str(args.frames)
    if args.population > 0:
        res["population"] = {k: v for k, v in pop.items() if k not in ("markdown", "curves")}
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:>22}: {v}")


if __name__ == "__main__":
    main()

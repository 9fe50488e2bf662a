"""Realism of the simulated walk against real shank-IMU data and the dissertation's figures.

Usage: .venv/bin/python tools/sim_realism.py [--duration 120] [--seed 1] [--out docs/figures/sim_realism.png] [--json]

1. Simulates a level walk at 0.77 cycles/s (the real dataset's mean stride of 1.3 s) and
   compares, as issue 3 asks, the gyro axis of largest variance (signed so that swing is
   positive) averaged in ten 10 % bins from heel strike with the real profile
   (correlation >= 0.95), and the gyro / specific-force magnitude statistics.
2. Simulates the dissertation's cadence (1.02 +- 0.11 cycles/s) and draws the FSR voltage
   and the IMU signals across the gait cycle (the dissertation's Figures 26 and 27), plus
   the camera's height and view angle over the cycle (the floor in view).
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
    args = ap.parse_args()
    res, extra = realism(args.duration, args.seed)
    cyc = dissertation_cycle(args.duration, args.seed)
    res["dissertation_cadence"] = cyc["stats"]
    if not args.no_figure:
        figure(res, extra, cyc, args.out)
        res["figure"] = str(args.out)
    if args.frames is not None:
        frames_figure(args.frames, args.seed)
        res["frames_figure"] = str(args.frames)
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:>22}: {v}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python
"""Accuracy of vdga's ground plane on simulated walks, and Figure 28 / Table 4 reproductions.

1. Accuracy: level, ramp:6, clutter and stairs walks (``vdga.sim.simulate_walk``), run
   through ``vdga ground``'s loop (``vdga.pipeline.ground_table``, gravity prior from the
   IMU), compared with the simulator's truth:
   - camera-frame normal error: estimate vs the true plane seen from the TRUE camera pose
     (``/truth/camera_pose``) -- the estimator's own error;
   - world-frame normal error: estimate rotated by the IMU's orientation (and the mount) vs
     the true world plane -- includes the simulated IMU's slowly varying inclination bias
     of a few degrees (like the BNO055), which no depth processing can remove;
   - height error, ``ok`` rate where the floor is visible, ``no_plane`` rate where it is not.
   - with ``--tilt-correction`` (default; ``--no-tilt-correction`` to skip): the world-frame
     errors again through the IMU orientation after ``vdga.geometry.TiltBiasCorrector``
     (centred and causal variants; keys ``*_tilt`` and ``*_tilt_causal`` in results.json).
   - with ``--accel-calibration`` (default): through the orientation tilt-corrected with the
     accelerometer bias that ``vdga calibrate-accel`` finds on a simulated static multi-pose
     recording of the same device (same bias, its own noise), then smoothed: key ``*_calib``,
     what ``vdga process --accel-bias`` does. On a straight walk the bias cannot be told
     from a tilt of the floor; this is the remedy.
   - with ``--seeds N``: the accuracy walks for seeds 1..N (pooled statistics per terrain and
     over all straight walks, ``pooled`` in results.json).
   - with ``--smooth`` (default; ``--no-smooth`` to skip) as well: through the orientation
     tilt-corrected and smoothed by ``vdga.geometry.GyroOrientationSmoother`` (keys
     ``*_tilt_smooth``: tilt correction first; ``*_smooth_tilt``: smoothing first;
     ``*_tilt_gyro20``: tilt correction, then a 20 s window with a fitted gyro bias).
2. Figure 28: world normal estimates across the gait cycle and their angle to the trial's
   mean normal, from simulated hallway walks (both laps).
3. Table 4: mean +- std ground inclination about world x and y per trial (subject = seed;
   CW lap, CCW lap), beside the dissertation's values.

    .venv/bin/python tools/eval_ground.py --out docs/ground_eval          # ~10 min
    .venv/bin/python tools/eval_ground.py --duration 8 --subjects 1 --hallway-s 40 --out /tmp/e
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vdga.conventions import FrameStatus

# Dissertation Table 4 (x-axis mean, std, y-axis mean, std), degrees.
TABLE4 = {
    ("I", "CW"): (0.67, 3.28, -0.84, 2.54),
    ("I", "CCW"): (2.14, 3.00, -0.17, 2.67),
    ("II", "CW"): (-2.20, 2.44, 2.09, 2.34),
    ("II", "CCW"): (-0.22, 2.41, -0.95, 2.29),
    ("III", "CW"): (-1.95, 2.78, 0.20, 2.81),
    ("III", "CCW"): (0.95, 2.55, -2.93, 2.33),
}
SUBJECTS = ("I", "II", "III")
# IMU orientation variants: tilt-corrected (centred, causal), then gyro-smoothed after the
# tilt correction ("tilt_smooth") or before it ("smooth_tilt").
# "tilt_gyro20": tilt-corrected, then a 20 s window with a fitted gyro bias.
# "calib": as tilt_gyro20, with the accelerometer bias from a static calibration held fixed.
VARIANTS = ("tilt", "tilt_causal", "tilt_smooth", "smooth_tilt", "tilt_gyro20", "calib")


def simulate(work: Path, terrain: str, duration_s, seed: int) -> Path:
    from vdga.sim import WalkConfig, simulate_walk

    name = f"{terrain.replace(':', '')}_s{seed}_{duration_s or 'course'}"
    path = work / f"{name}.bag"
    if not path.exists():
        print(
            f"simulating {terrain} ({duration_s or 'whole course'} s, seed {seed}) ...", flush=True
        )
        simulate_walk(path, WalkConfig(terrain=terrain, duration_s=duration_s, seed=seed))
    return path


def calibrated_bias(terrain: str, duration_s, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The walk's device bias (truth) and what ``vdga calibrate-accel``'s estimator finds for
    it on a simulated 12-pose static recording of the same device (same bias, other noise):
    ``tools/eval_tilt_bias.py``'s calibration."""
    from eval_tilt_bias import calibrate

    from vdga.sim import WalkConfig, WalkSimulator

    true_b = WalkSimulator(
        WalkConfig(terrain=terrain, duration_s=duration_s, seed=seed)
    ).imu_model.accel_bias
    return np.asarray(true_b), np.asarray(calibrate(true_b, seed))


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise angle between unit vectors (N, 3), degrees (NaN rows stay NaN)."""
    c = np.einsum("ij,ij->i", a, b)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def run(
    path: Path, config=None, tilt_correction: bool = True, smooth: bool = True, accel_bias=None
) -> dict:
    """ground_table of a recording plus the truth at each depth frame (and, with
    ``tilt_correction``, the world normals through the tilt-corrected IMU orientation; with
    ``smooth`` also through the tilt-corrected and gyro-smoothed one, in both orders)."""
    from vdga.io import open_recording, read_mount
    from vdga.pipeline import ground_table

    mount = read_mount(path.with_name(path.stem + ".mount.yaml"))
    with open_recording(path) as rec:
        # The raw IMU orientation, as in the dissertation (Figure 28, Table 4); the corrected
        # variants below are computed from the same planes.
        tab = ground_table(rec, mount, config, tilt_correction=False)
        truth = rec.read_truth()
        imu = rec.read_imu() if tilt_correction else None
    st = tab["stamp_ns"]
    T_idx = np.searchsorted(truth.camera_pose.stamp_ns, st)
    T_wc = truth.camera_pose.values[np.clip(T_idx, 0, len(truth.camera_pose.stamp_ns) - 1)]
    gp = truth.ground_plane.values[
        np.searchsorted(truth.ground_plane.stamp_ns, st).clip(
            0, len(truth.ground_plane.stamp_ns) - 1
        )
    ]
    vis = truth.ground_visible.values[
        np.searchsorted(truth.ground_visible.stamp_ns, st).clip(
            0, len(truth.ground_visible.stamp_ns) - 1
        )
    ].astype(bool)
    n_w_true = gp[:, :3] / np.linalg.norm(gp[:, :3], axis=1, keepdims=True)
    R_true = T_wc[:, :3, :3]
    n_c_true = np.einsum("nji,nj->ni", R_true, n_w_true)  # R_WC^T n_W
    h_true = np.einsum("ni,ni->n", n_w_true, T_wc[:, :3, 3]) + gp[:, 3] / np.linalg.norm(
        gp[:, :3], axis=1
    )
    # The IMU's own error: the true camera-frame normal rotated by the IMU-derived R_WC.
    n_w_imu_of_true = np.einsum("nij,nj->ni", tab["R_world_cam"], n_c_true)
    extra = {}
    if imu is not None:
        # IMU tilt-bias correction (vdga.geometry.TiltBiasCorrector) on the whole IMU series,
        # then the same R_WC = R_WS(t + timeshift) R_SC with the corrected orientation.
        from vdga.geometry import GyroOrientationSmoother, TiltBiasCorrector, camera_orientation

        def tilt(q, causal=False, bias=None):
            corr = TiltBiasCorrector(causal=causal, accel_bias_m_s2=bias).fit(
                imu.stamp_ns, q, imu.accel_m_s2
            )
            return corr.correct(imu.stamp_ns, q)

        def smoothed(q, **kw):
            return GyroOrientationSmoother(**kw).smooth(imu.stamp_ns, q, imu.gyro_rad_s)

        variants = {
            "tilt": lambda: tilt(imu.quat_xyzw),
            "tilt_causal": lambda: tilt(imu.quat_xyzw, causal=True),
        }
        if smooth:
            # Gyro-aided smoothing (vdga.geometry.GyroOrientationSmoother) after / before the
            # tilt correction.
            variants["tilt_smooth"] = lambda: smoothed(tilt(imu.quat_xyzw))
            variants["smooth_tilt"] = lambda: tilt(smoothed(imu.quat_xyzw))
            # Long window with a fitted gyro bias: also averages the tilt estimate's errors.
            variants["tilt_gyro20"] = lambda: smoothed(
                tilt(imu.quat_xyzw), window_s=20.0, gyro_bias="fit"
            )
            if accel_bias is not None:
                variants["calib"] = lambda: smoothed(
                    tilt(imu.quat_xyzw, bias=accel_bias), window_s=20.0, gyro_bias="fit"
                )
        for name, make in variants.items():
            q_corr = make()
            R_wc_c, _ = camera_orientation(imu.stamp_ns, q_corr, st, mount)
            M = R_wc_c.as_matrix()
            extra[f"normal_w_{name}"] = np.einsum("nij,nj->ni", M, tab["normal_c"])
            extra[f"imu_err_deg_{name}"] = angle_deg(np.einsum("nij,nj->ni", M, n_c_true), n_w_true)
    # Gait phase at each frame (truth on the IMU clock: camera stamp + timeshift).
    phase = None
    if truth.gait_phase is not None:
        tp, ph = truth.gait_phase
        q = st + round(mount.timeshift_cam_imu_s * 1e9)
        un = np.unwrap(ph * 2 * np.pi) / (2 * np.pi)
        phase = np.mod(
            np.interp(q.astype(np.float64) - tp[0], (tp - tp[0]).astype(np.float64), un), 1.0
        )
    return {
        **tab,
        "n_w_true": n_w_true,
        "n_c_true": n_c_true,
        "h_true": h_true,
        "visible": vis,
        "T_wc_true": T_wc,
        "imu_err_deg": angle_deg(n_w_imu_of_true, n_w_true),
        "phase": phase,
        **extra,
    }


def metrics(r: dict) -> dict:
    ok = r["status"] == FrameStatus.OK
    vis = r["visible"]
    e_c = angle_deg(r["normal_c"], r["n_c_true"])
    e_w = angle_deg(r["normal_w"], r["n_w_true"])
    e_h = np.abs(r["height_m"] - r["h_true"])
    sel = ok & vis

    def stats(v):
        v = v[np.isfinite(v)]
        if not v.size:
            return None
        return {
            "median": float(np.median(v)),
            "p95": float(np.percentile(v, 95)),
            "max": float(v.max()),
        }

    # Where the ground under the subject is not visible (the camera looks past a ramp's foot
    # or up the stairs), an ok plane must still be a real surface of the terrain: one of the
    # walk's true ground planes (normal within 2 deg, height within 2 cm), not a blend.
    planes = np.unique(
        np.round(
            np.c_[
                r["n_w_true"],
                r["h_true"] - np.einsum("ni,ni->n", r["n_w_true"], r["T_wc_true"][:, :3, 3]),
            ],
            4,
        ),
        axis=0,
    )
    ov = np.flatnonzero(ok & ~vis)
    real = 0
    for i in ov:
        R, p = r["T_wc_true"][i, :3, :3], r["T_wc_true"][i, :3, 3]
        n_c = planes[:, :3] @ R  # (P, 3): each plane's normal in C (R^T n)
        h = planes[:, :3] @ p + planes[:, 3]  # camera height above each plane
        match = (np.degrees(np.arccos(np.clip(n_c @ r["normal_c"][i], -1, 1))) < 2.0) & (
            np.abs(h - r["height_m"][i]) < 0.02
        )
        real += bool(match.any())
    return {
        "frames": int(ok.size),
        "ok_on_not_visible_real_surface": (real / ov.size) if ov.size else None,
        "visible": int(vis.sum()),
        "ok_on_visible": float(ok[vis].mean()) if vis.any() else None,
        "no_plane_on_not_visible": float((r["status"][~vis] == FrameStatus.NO_PLANE).mean())
        if (~vis).any()
        else None,
        "ok_on_not_visible": int((ok & ~vis).sum()),
        "not_visible": int((~vis).sum()),
        "invalid_frame": int((r["status"] == FrameStatus.INVALID_FRAME).sum()),
        "camera_normal_err_deg": stats(e_c[sel]),
        "world_normal_err_deg": stats(e_w[sel]),
        "imu_orientation_err_deg": stats(r["imu_err_deg"][sel]),
        **{
            f"{k}_{name}": stats(v[sel])
            for name in VARIANTS
            if f"normal_w_{name}" in r
            for k, v in (
                ("world_normal_err_deg", angle_deg(r[f"normal_w_{name}"], r["n_w_true"])),
                ("imu_orientation_err_deg", r[f"imu_err_deg_{name}"]),
            )
        },
        "height_err_mm": stats(1e3 * e_h[sel]),
        "ms": stats(r["ms"]),
    }


def no_floor_frames(n: int = 60, seed: int = 3) -> dict:
    """Analytic pico-flexx frames with no floor within the 1 m crop (floor 1.1-2 m below a
    forward-looking camera, or a wall 0.4-0.9 m ahead with the floor out of view), with the
    gravity prior: the estimator must answer no_plane, not a wall or a distant plane."""
    from vdga.geometry import PinholeCamera
    from vdga.ground import Box, NormalRansacGround, Scene, camera_looking_down, render_depth_scene

    cam = PinholeCamera.from_fov(224, 171, 62.0, 45.0)
    rng = np.random.default_rng(seed)
    est = NormalRansacGround(random_state=0)
    status = []
    for k in range(n):
        if k % 2:
            T = camera_looking_down(
                rng.uniform(1.1, 2.0), rng.uniform(-5, 15), roll_deg=rng.uniform(-5, 5)
            )
            scene = Scene()
        else:
            T = camera_looking_down(
                rng.uniform(0.3, 0.5), rng.uniform(-10, 2), roll_deg=rng.uniform(-5, 5)
            )
            y = rng.uniform(0.4, 0.9)
            scene = Scene(boxes=(Box((-3.0, y, -0.1), (3.0, y + 0.1, 3.0)),))
        z = render_depth_scene(cam, T, scene, noise_m=0.003, noise_quadratic=0.01, dropout=0.02,
                               rng=np.random.default_rng(k))  # fmt: skip
        g_c = T[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        status.append(est.estimate(z, cam, gravity_c=g_c).plane_.status)
    st = np.asarray(status)
    return {"frames": n, **{s: int(np.sum(st == s)) for s in FrameStatus.ALL}}


def split_laps(r: dict) -> np.ndarray:
    """True for frames of the clockwise lap (before the heading's turning point)."""
    p = r["T_wc_true"][:, :2, 3]
    # Walking direction from positions 1 s apart (45 fps), unwrapped heading.
    k = 45
    d = p[k:] - p[:-k]
    head = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    head = np.concatenate([np.full(k // 2, head[0]), head, np.full(k - k // 2, head[-1])])
    # CW lap: the heading falls by ~360 deg; then the U-turn and the CCW lap raise it.
    turn = int(np.argmin(head))
    cw = np.zeros(len(p), dtype=bool)
    cw[:turn] = True
    return cw


def figure28(runs: list[dict], out: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    bins = np.linspace(0, 1, 26)
    summary = {}
    allp, alle, allc = [], [], []
    for r in runs:
        ok = (r["status"] == FrameStatus.OK) & np.isfinite(r["normal_w"][:, 0])
        n = r["normal_w"][ok]
        mean = n.mean(axis=0)
        mean /= np.linalg.norm(mean)
        allp.append(r["phase"][ok])
        alle.append(np.degrees(np.arccos(np.clip(n @ mean, -1, 1))))
        allc.append(angle_deg(r["normal_c"][ok], r["n_c_true"][ok]))
        for j, (c, lab) in enumerate(zip("rgb", "xyz", strict=True)):
            axes[0].plot(r["phase"][ok] * 100, n[:, j], ".", ms=1.5, color=c, alpha=0.4,
                         label=f"n_{lab}" if r is runs[0] else None)  # fmt: skip
    ph, er, ec = np.concatenate(allp), np.concatenate(alle), np.concatenate(allc)
    idx = np.clip(np.digitize(ph, bins) - 1, 0, len(bins) - 2)
    mid = 50 * (bins[1:] + bins[:-1])
    m_e = np.array([er[idx == i].mean() if np.any(idx == i) else np.nan for i in range(len(mid))])
    s_e = np.array([er[idx == i].std() if np.any(idx == i) else np.nan for i in range(len(mid))])
    m_c = np.array([ec[idx == i].mean() if np.any(idx == i) else np.nan for i in range(len(mid))])
    s_c = np.array([ec[idx == i].std() if np.any(idx == i) else np.nan for i in range(len(mid))])
    axes[0].set_ylabel("world normal n_W")
    axes[0].legend(loc="center right", markerscale=6)
    axes[0].set_title("Ground normal across the gait cycle (simulated hallway walks)")
    axes[1].plot(ph * 100, er, ".", ms=1.0, color="0.6")
    axes[1].plot(mid, m_e, "k-", lw=2, label="mean")
    axes[1].fill_between(mid, m_e - s_e, m_e + s_e, color="k", alpha=0.15, label="+- 1 std")
    axes[1].set_ylabel("angle to mean n_W [deg]")
    axes[1].legend(loc="upper right")
    axes[1].text(0.01, 0.95, "dissertation: std of inclination ~4 deg at heel strike (0%),\n"
                 "~3.5 deg at push-off (60%), lower elsewhere", transform=axes[1].transAxes,
                 va="top", fontsize=8)  # fmt: skip
    axes[2].plot(ph * 100, ec, ".", ms=1.0, color="0.6")
    axes[2].plot(mid, m_c, "b-", lw=2, label="mean")
    axes[2].fill_between(mid, m_c - s_c, m_c + s_c, color="b", alpha=0.15)
    axes[2].set_ylabel("camera-frame error\nvs truth [deg]")
    axes[2].set_xlabel("gait phase [%] (0 = heel strike)")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    summary["angle_to_mean_deg_by_phase"] = {
        f"{m:.0f}": [float(a), float(b)] for m, a, b in zip(mid, m_e, s_e, strict=True)
    }
    summary["angle_to_mean_deg"] = {"mean": float(er.mean()), "std": float(er.std())}
    summary["camera_err_deg"] = {"mean": float(ec.mean()), "std": float(ec.std())}
    return summary


def table4(runs: list[dict], variant: str | None = None) -> list[dict]:
    """Inclination mean +- std per trial and lap; ``variant`` names a corrected world normal
    (``normal_w_<variant>``, e.g. ``calib``) instead of the raw IMU's."""
    from vdga.ground import inclinations_deg

    rows = []
    for i, r in enumerate(runs):
        cw = split_laps(r)
        if variant is None:
            incl_x, incl_y = r["incl_x_deg"], r["incl_y_deg"]
        else:
            incl_x, incl_y = inclinations_deg(r[f"normal_w_{variant}"])
        ok = (r["status"] == FrameStatus.OK) & np.isfinite(incl_x)
        for lap, sel in (("CW", cw), ("CCW", ~cw)):
            m = ok & sel
            ix, iy = incl_x[m], incl_y[m]
            subj = SUBJECTS[i] if i < len(SUBJECTS) else str(i + 1)
            ref = TABLE4.get((subj, lap))
            rows.append({
                "subject": subj, "lap": lap, "frames": int(m.sum()),
                "incl_x": [float(ix.mean()), float(ix.std())],
                "incl_y": [float(iy.mean()), float(iy.std())],
                "dissertation_x": list(ref[:2]) if ref else None,
                "dissertation_y": list(ref[2:]) if ref else None,
            })  # fmt: skip
    return rows


def print_tilt(terrain: str, cname: str, m: dict) -> None:
    """One line: world-normal error without / with the IMU tilt-bias correction."""
    if "world_normal_err_deg_tilt" not in m:
        return
    w = m["world_normal_err_deg"]
    parts = [
        f"  tilt {terrain:10s} {cname:12s} world err med/p95 raw {w['median']:.3f}/{w['p95']:.3f}"
    ]
    for name in VARIANTS:
        if f"world_normal_err_deg_{name}" not in m:
            continue
        c, i = m[f"world_normal_err_deg_{name}"], m[f"imu_orientation_err_deg_{name}"]
        parts.append(
            f"{name} {c['median']:.3f}/{c['p95']:.3f} (IMU alone {i['median']:.3f}/{i['p95']:.3f})"
        )
    print(" | ".join(parts), flush=True)


def _pool(es: list) -> dict:
    e = np.concatenate(es)
    return {
        "median": float(np.median(e)),
        "p95": float(np.percentile(e, 95)),
        "recordings": len(es),
        "worst_median": float(max(np.median(x) for x in es)),
        "worst_p95": float(max(np.percentile(x, 95) for x in es)),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--work",
        type=Path,
        default=Path("/tmp/vdga_eval_ground"),
        help="simulated recordings (cached)",
    )
    ap.add_argument(
        "--out", type=Path, default=Path("docs/ground_eval"), help="figures and results.json"
    )
    ap.add_argument("--duration", type=float, default=20.0, help="seconds of each accuracy walk")
    ap.add_argument(
        "--subjects", type=int, default=3, help="hallway trials (seeds) for Fig. 28 / Table 4"
    )
    ap.add_argument(
        "--hallway-s",
        type=float,
        default=0.0,
        help="hallway length, s (0 = whole course: CW + CCW lap)",
    )
    ap.add_argument(
        "--dissertation", action="store_true", help="also evaluate GroundConfig.dissertation()"
    )
    ap.add_argument(
        "--tilt-correction",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also report world-frame errors through the tilt-corrected IMU orientation "
        "(vdga.geometry.TiltBiasCorrector, centred and causal)",
    )
    ap.add_argument(
        "--smooth",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with the tilt correction, also report world-frame errors through the "
        "gyro-smoothed orientation (vdga.geometry.GyroOrientationSmoother, after and before "
        "the tilt correction)",
    )
    ap.add_argument(
        "--seeds", type=int, default=1, help="accuracy walks per terrain (seeds 1..N), pooled"
    )
    ap.add_argument(
        "--accel-calibration",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also report the world frame with the accelerometer bias from a simulated "
        "static calibration of the same device (vdga calibrate-accel)",
    )
    a = ap.parse_args(argv)
    a.work.mkdir(parents=True, exist_ok=True)
    a.out.mkdir(parents=True, exist_ok=True)
    from vdga.ground import GroundConfig

    configs = {"default": GroundConfig()}
    if a.dissertation:
        configs["dissertation"] = GroundConfig.dissertation()
    results: dict = {"accuracy": {}, "accel_calibration": {}, "pooled": {}}
    pooled: dict = {}
    for terrain in ("level", "ramp:6", "clutter", "stairs"):
        for seed in range(1, a.seeds + 1):
            path = simulate(a.work, terrain, a.duration, seed)
            bias = None
            if a.tilt_correction and a.accel_calibration:
                true_b, bias = calibrated_bias(terrain, a.duration, seed)
                results["accel_calibration"][f"{terrain}/s{seed}"] = {
                "true_m_s2": true_b.tolist(), "calibrated_m_s2": bias.tolist(),
                "error_m_s2": float(np.linalg.norm(bias - true_b)),
            }  # fmt: skip
                print(
                    f"  accel bias {terrain} s{seed}: true {np.round(true_b, 4)} calibrated "
                    f"{np.round(bias, 4)} (|error| {np.linalg.norm(bias - true_b):.4f} m/s^2)",
                    flush=True,
                )
            for cname, cfg in configs.items():
                r = run(path, cfg, a.tilt_correction, a.smooth, accel_bias=bias)
                m = metrics(r)
                key = f"{terrain}/{cname}" if a.seeds == 1 else f"{terrain}/s{seed}/{cname}"
                results["accuracy"][key] = m
                sel = (r["status"] == FrameStatus.OK) & r["visible"]
                for vname in ("raw", "tilt_gyro20", "calib"):
                    nw = r["normal_w"] if vname == "raw" else r.get(f"normal_w_{vname}")
                    if nw is None:
                        continue
                    e = angle_deg(nw, r["n_w_true"])[sel]
                    pooled.setdefault((terrain, cname, vname), []).append(e[np.isfinite(e)])
                c, w, h = m["camera_normal_err_deg"], m["world_normal_err_deg"], m["height_err_mm"]
                print(
                    f"{terrain:8s} {cname:12s} frames {m['frames']:5d} visible {m['visible']:5d} "
                    f"ok|vis {m['ok_on_visible']:.3f} no_plane|not-vis {m['no_plane_on_not_visible'] if m['no_plane_on_not_visible'] is not None else float('nan'):.3f} "
                    f"cam err med {c['median']:.3f} p95 {c['p95']:.3f} | world err med {w['median']:.3f} "
                    f"p95 {w['p95']:.3f} (IMU alone med {m['imu_orientation_err_deg']['median']:.3f}) | "
                    f"h err med {h['median']:.2f} mm | {m['ms']['median']:.2f} ms | ok-not-vis real surface "
                    f"{m['ok_on_not_visible_real_surface']}",
                    flush=True,
                )
                print_tilt(terrain, cname, m)
    for (terrain, cname, vname), es in pooled.items():
        results["pooled"][f"{terrain}/{cname}/{vname}"] = _pool(es)
    for cname in configs:
        for vname in ("raw", "tilt_gyro20", "calib"):
            es = [e for (t, c, v), lst in pooled.items() if c == cname and v == vname
                  and t != "stairs" for e in lst]  # fmt: skip
            if es:
                results["pooled"][f"straight/{cname}/{vname}"] = _pool(es)
    if pooled:
        print(f"\nworld-normal error pooled over seeds 1..{a.seeds}, median/p95 [deg]:")
        for k, v in results["pooled"].items():
            print(f"  {k:40s} {v['median']:.3f}/{v['p95']:.3f}  ({v['recordings']} recordings, "
                  f"worst recording median {v['worst_median']:.3f})")  # fmt: skip
    nf = no_floor_frames()
    results["no_floor_in_range"] = nf
    print(f"no floor within the crop (analytic, gravity prior): {nf}", flush=True)
    hall = [simulate(a.work, "hallway", a.hallway_s or None, s) for s in range(1, a.subjects + 1)]
    hruns = []
    for i, p in enumerate(hall):
        bias = None
        if a.tilt_correction and a.accel_calibration:
            _, bias = calibrated_bias("hallway", a.hallway_s or None, i + 1)
        hruns.append(run(p, tilt_correction=a.tilt_correction, smooth=a.smooth, accel_bias=bias))
    for i, r in enumerate(hruns):
        m = metrics(r)
        results["accuracy"][f"hallway_s{i + 1}/default"] = m
        print(
            f"hallway s{i + 1}: cam err med {m['camera_normal_err_deg']['median']:.3f} p95 {m['camera_normal_err_deg']['p95']:.3f}, world err med {m['world_normal_err_deg']['median']:.3f}, ok|vis {m['ok_on_visible']:.3f}, no_plane|not-vis {m['no_plane_on_not_visible']}"
        )
        print_tilt(f"hallway_s{i + 1}", "default", m)
    results["figure28"] = figure28(hruns, a.out / "fig28_normal_across_gait.png")
    results["table4"] = table4(hruns)
    best = next((v for v in ("calib", "tilt_gyro20") if f"normal_w_{v}" in hruns[0]), None)
    if best is not None:
        results[f"table4_{best}"] = table4(hruns, best)
    print("\nTable 4 (simulated | dissertation), inclination mean +- std [deg]")
    for row in results["table4"]:
        dx, dy = row["dissertation_x"], row["dissertation_y"]
        print(
            f"  {row['subject']:4s} {row['lap']:4s} x {row['incl_x'][0]:6.2f} +- {row['incl_x'][1]:4.2f}  "
            f"y {row['incl_y'][0]:6.2f} +- {row['incl_y'][1]:4.2f}   |  "
            + (f"x {dx[0]:6.2f} +- {dx[1]:4.2f}  y {dy[0]:6.2f} +- {dy[1]:4.2f}" if dx else "")
        )
    if best is not None:
        print(f"\nTable 4 through vdga's corrected orientation ({best}), mean +- std [deg]")
        for row in results[f"table4_{best}"]:
            print(
                f"  {row['subject']:4s} {row['lap']:4s} x {row['incl_x'][0]:6.2f} +- "
                f"{row['incl_x'][1]:4.2f}  y {row['incl_y'][0]:6.2f} +- {row['incl_y'][1]:4.2f}"
            )
    (a.out / "results.json").write_text(json.dumps(results, indent=2))
    print(f"\nwrote {a.out / 'results.json'} and {a.out / 'fig28_normal_across_gait.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

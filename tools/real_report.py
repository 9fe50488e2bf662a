#!/usr/bin/env python
"""How vdga does on every shared real data set, beside the values published with it.

Writes ``datasets/REAL.md``: one row per source (slambook, tum, bouguet, reklab, gatk, ipol,
alzuhiri) with what vdga measured, the reference from the source's README and the command
that reproduces it, followed by per-source details. The data are read in place from
``../shared/data`` (or ``$VDGA_SHARED_DATA``) through :mod:`vdga.datasets`.

    .venv/bin/python tools/real_report.py                 # recompute all, write datasets/REAL.md (~25 s)
    .venv/bin/python tools/real_report.py --check         # is REAL.md current? (all recomputed)
    .venv/bin/python tools/real_report.py --check --fast  # ... tum, bouguet, reklab, gatk only (~8 s)
    .venv/bin/python tools/real_report.py --only bouguet,reklab   # print some rows

``--check`` exits 1 when the file's table differs from the one computed now, cell by cell;
with ``--fast`` the other sources (slambook, ipol, alzuhiri) are checked for their source and
command cells and a filled measured cell only.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "datasets" / "REAL.md"
DATA_CMD = "tools/real_report.py --only"
FAST = ("tum", "bouguet", "reklab", "gatk")
ORDER = ("slambook", "tum", "bouguet", "reklab", "gatk", "ipol", "alzuhiri")

# Ground settings of a room camera (tests/ground/test_real_data.py, vdga.datasets' ROOM).
ROOM = dict(crop_m=3.0, distance_threshold_m=0.05, gravity_max_tilt_deg=45.0,
            prefer_lowest=True, refit_iterations=2, refit_distance_threshold_m=0.02)  # fmt: skip
UPRIGHT = np.array([0.0, 1.0, 0.0])  # the room cameras are held upright: gravity along +y of C


def _angle_deg(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = a @ b / np.linalg.norm(a) / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


# ----------------------------------------------------------------------------- sources
_SLAM_README = {  # README table: n_C, h (m)
    1: ((-0.062, -0.961, -0.270), 1.424), 2: ((-0.090, -0.967, -0.239), 1.413),
    3: ((-0.098, -0.964, -0.248), 1.371), 4: ((-0.114, -0.957, -0.266), 1.338),
    5: ((-0.163, -0.947, -0.277), 1.302),
}  # fmt: skip


def slambook() -> dict:
    from vdga.datasets import load_slambook2_rgbd
    from vdga.ground import GroundConfig, NormalRansacGround

    s = load_slambook2_rgbd()
    est = NormalRansacGround(config=GroundConfig(**ROOM), random_state=0)
    ang, dh, n_w, d_w, floor_free = [], [], [], [], 0
    for i, (n_ref, h_ref) in _SLAM_README.items():
        est.reset()
        p = est.estimate(s.depth_raw[i - 1], s.camera, gravity_c=UPRIGHT).plane_
        ang.append(_angle_deg(p.normal_c, n_ref))
        dh.append(abs(p.height_m - h_ref))
        R, t = s.T_world_cam[i - 1, :3, :3], s.T_world_cam[i - 1, :3, 3]
        n_w.append(R @ p.normal_c)
        d_w.append(p.height_m - n_w[-1] @ t)  # plane n_W . x + d_W = 0 in the world
        est.reset()
        q = est.estimate(s.depth_raw[i - 1], s.camera, gravity_c=None).plane_
        floor_free += int(q.ok and _angle_deg(q.normal_c, n_ref) < 5.0)
    worst = max(_angle_deg(a, b) for a in n_w for b in n_w)
    return {
        "measured": f"floor in 5/5 frames (not the table): normal within {max(ang):.2f} deg, "
        f"h within {max(dh) * 100:.1f} cm of the README's fits; world normals agree within "
        f"{worst:.2f} deg, d_W {min(d_w):.3f}-{max(d_w):.3f} m",
        "reference": "README's own RANSAC fits (not truth): 5 floors, world normals within "
        "2.15 deg, d_W 1.338-1.424 m",
        "details": {
            "normal_deg": ang,
            "height_err_m": dh,
            "world_spread_deg": worst,
            "floor_without_gravity_prior": floor_free,
        },
        "note": f"without a gravity prior the floor is chosen in {floor_free}/5 frames, a wall in "
        "the others; the converted bag has no IMU, so `vdga process` runs without the prior "
        "(the library takes `gravity_c` for an upright camera)",
    }


def tum() -> dict:
    from vdga.datasets import load_tum_depth
    from vdga.ground import GroundConfig, NormalRansacGround

    t = load_tum_depth()
    cfg = GroundConfig(depth_units_per_m=t.depth_units_per_m, **ROOM)
    ang, h = [], []
    for seed in range(3):
        p = (
            NormalRansacGround(config=cfg, random_state=seed)
            .estimate(t.depth_raw[0], t.camera, gravity_c=UPRIGHT)
            .plane_
        )
        ang.append(_angle_deg(p.normal_c, (0.017, -0.875, -0.484)))
        h.append(p.height_m)
    tilt = float(np.degrees(np.arcsin(-p.normal_c[2])))
    return {
        "measured": f"floor n_C within {max(ang):.2f} deg of the README's, h "
        f"{min(h):.3f}-{max(h):.3f} m (3 seeds), camera {tilt:.1f} deg down",
        "reference": "README's fit (not truth): n_C (0.017, -0.875, -0.484), h 1.775 m, "
        "~29 deg down",
        "details": {"normal_deg": ang, "height_m": h},
    }


def bouguet() -> dict:
    from vdga.calib import calibrate_intrinsics, detect_checkerboard
    from vdga.datasets import load_bouguet_left

    b = load_bouguet_left()
    corners = [detect_checkerboard(img, b.target) for img in b.images]
    found = [c for c in corners if c is not None]
    cam, rms = calibrate_intrinsics(found, b.target, 640, 480)
    ref = b.reference_camera
    return {
        "measured": f"board in {len(found)}/{len(corners)} images; fx {cam.fx:.1f}, fy "
        f"{cam.fy:.1f} ({(cam.fx / ref.fx - 1) * 100:+.2f} %), cc ({cam.cx:.1f}, {cam.cy:.1f}), "
        f"k1 {cam.dist[0]:.3f}, RMS {rms:.3f} px",
        "reference": "Bouguet (published): f 533.5, 533.5, cc (341.6, 235.2), k1 -0.288",
        "details": {
            "fx": cam.fx,
            "fy": cam.fy,
            "cx": cam.cx,
            "cy": cam.cy,
            "dist": list(cam.dist),
            "rms_px": rms,
        },
    }


_REKLAB_README_K = {"z_pf": 106.0, "z_pf2": 183.4, "z_df": 104.5, "z_df2": 60.0, "z_df3": 158.6}


def reklab() -> dict:
    from vdga.datasets import REKLAB_RECORDS, load_reklab_ankle
    from vdga.impedance import SecondOrderImpedance

    ks, dk, vaf = {}, [], {}
    for name in REKLAB_RECORDS:
        r = load_reklab_ankle(name)
        e = SecondOrderImpedance().estimate(r.position_rad, r.torque_nm, rate_hz=r.rate_hz)
        ks[name] = -e.stiffness_nm_per_rad_  # torque anti-correlated with angle
        vaf[name] = e.vaf_
        dk.append(abs(ks[name] / _REKLAB_README_K[name] - 1) * 100)
    kv = " / ".join(f"{ks[n]:.1f}" for n in REKLAB_RECORDS)
    return {
        "measured": f"IBK |K| {kv} N m/rad (pf, pf2, df, df2, df3), within {max(dk):.1f} % of "
        f"the README's fit; VAF {min(vaf.values()):.1f}-{max(vaf.values()):.1f} %",
        "reference": "README's sanity fit (not published): |K| 106.0 / 183.4 / 104.5 / 60.0 / "
        "158.6, VAF 57.6-92.6 %",
        "details": {"K": ks, "vaf": vaf},
    }


def gatk() -> dict:
    from vdga.datasets import load_gatk_gait
    from vdga.gait import HeelStrikeDetector
    from vdga.impedance import controlled_dorsiflexion, quasi_stiffness

    g = load_gatk_gait()
    det = HeelStrikeDetector(threshold_v=50.0, hysteresis_v=10.0).detect(
        g.grf_stamp_ns, g.grf_vertical_n
    )
    hs = det.heel_strikes_ns_ / 1e9
    stride = np.diff(hs)
    qs = [
        -quasi_stiffness(g.ankle_angle_rad[s], g.ankle_moment_nm_per_kg[s]).slope_nm_per_rad
        for s in controlled_dorsiflexion(g.ankle_angle_rad, g.stance)
    ]
    return {
        "measured": f"{hs.size} heel strikes (50 N), first {hs[0]:.3f} s, stride {stride.mean():.3f} s "
        f"({stride.min():.3f}-{stride.max():.3f}); ankle quasi-stiffness "
        + ", ".join(f"{q:.2f}" for q in qs)
        + " N m/rad/kg",
        "reference": "README's count (50 N): 46 strikes, first 534.624 s, stride 1.201 s "
        "(1.150-1.231); no published quasi-stiffness (dissertation ch. 4: 1.2-5.0)",
        "details": {
            "strikes": int(hs.size),
            "stride_mean_s": float(stride.mean()),
            "quasi_stiffness": qs,
        },
    }


_IPOL_README_STRIDE = {  # README: median R stride (s, straight walking)
    "1-1": 1.11, "1-2": 1.09, "2-1": 1.39, "3-1": 1.23, "3-2": 1.19, "4-1": 0.96, "4-2": 1.00,
    "5-1": 1.07, "6-1": 1.05, "7-1": 1.14, "7-2": 1.09, "8-1": 1.24, "9-1": 1.13, "10-1": 0.99,
    "11-1": 0.99, "12-1": 1.05, "12-2": 1.06, "13-1": 1.25, "13-2": 1.19, "14-1": 1.07,
}  # fmt: skip
IPOL_TRAIN, IPOL_TEST = ("1-1", "3-1", "5-1"), ("12-1", "14-1")


def _vdga(*args: str) -> dict:
    """Run a ``vdga`` command in this process and parse its ``--json`` output."""
    from vdga.cli import app

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        app(args=[*args, "--json"], prog_name="vdga", standalone_mode=False)
    return json.loads(buf.getvalue())


def ipol() -> dict:
    from vdga.datasets import IPOL_TRIALS, convert_source, load_ipol_gait
    from vdga.gait import GaitWalk, label_walk

    diffs = []
    for code in IPOL_TRIALS:
        t = load_ipol_gait(code, "right")
        w = GaitWalk(code, t.stamp_ns, t.gyro_rad_s, t.accel_m_s2, None, np.zeros(0, np.int64),
                     np.zeros(0), heel_strike_ns=t.heel_strike_ns)  # fmt: skip
        _, lab = label_walk(w)
        hs = t.heel_strike_ns
        straight = (hs[1:] < t.uturn_ns[0]) | (hs[:-1] > t.uturn_ns[1])
        ok = lab.stride_ok & straight
        diffs.append(abs(float(np.median(lab.stride_s[ok])) - _IPOL_README_STRIDE[code]))
    rmse = {}
    with tempfile.TemporaryDirectory(prefix="vdga-real-") as tmp:
        recs = {c: str(Path(tmp) / f"ipol_{c}.bag") for c in (*IPOL_TRAIN, *IPOL_TEST)}
        for c, p in recs.items():
            convert_source("ipol_gait", p, trial=c, foot="right")
        for feats in ("imu", "imu+lags"):
            model = str(Path(tmp) / f"{feats}.json")
            _vdga("gait", "fit", *(recs[c] for c in IPOL_TRAIN), "--features", feats,
                  "--estimator", "thesis", "-o", model)  # fmt: skip
            ev = _vdga("gait", "eval", *(recs[c] for c in IPOL_TEST), "--model", model)
            rmse[feats] = (ev["errors_percent"]["rmse"], ev["errors_percent"]["within_10"])
    return {
        "measured": f"labels from the hand-checked strikes: median R stride within "
        f"{max(diffs) * 1e3:.0f} ms in 20/20 trials; phase RMSE on new subjects (12-1, 14-1; "
        f"trained on 1-1, 3-1, 5-1): imu {rmse['imu'][0]:.1f} %, imu+lags "
        f"{rmse['imu+lags'][0]:.1f} % ({rmse['imu+lags'][1]:.0f} % within 10 %)",
        "reference": "hand-checked toe-off/heel-strike events; README's median R strides "
        "0.96-1.39 s; no published phase error (dissertation X_a: 15.6 % SD)",
        "details": {"stride_diff_s": diffs, "rmse_pct": rmse},
    }


def alzuhiri() -> dict:
    from scipy.spatial.transform import Rotation

    from vdga.calib import CalibrationConfig, calibrate_from_poses, repeatability_over_halves
    from vdga.datasets import convert_source, poses_sidecar_path, read_tum_trajectory
    from vdga.io import open_recording

    with tempfile.TemporaryDirectory(prefix="vdga-real-") as tmp:
        rec = Path(tmp) / "alz.bag"
        convert_source("alzuhiri_camimu", rec)
        stamp, T = read_tum_trajectory(poses_sidecar_path(rec))
        with open_recording(rec) as r:
            imu = r.read_imu()
    # As `vdga calibrate --poses --max-timeshift 8`: knots and gaps from the 15 fps poses.
    from dataclasses import replace

    base = CalibrationConfig(max_timeshift_s=8.0)
    k = max(base.knot_spacing_s, 4 / 15)
    cfg = replace(base, knot_spacing_s=k, max_gap_s=3 / 15, min_segment_s=2.5 * k)
    args = (stamp, T, imu.stamp_ns, imu.gyro_rad_s, imu.accel_m_s2, imu.quat_xyzw)
    c = calibrate_from_poses(*args, config=cfg)
    halves = repeatability_over_halves(*args, config=cfg)
    readme = Rotation.from_matrix(
        [[0.234, -0.972, -0.021], [0.971, 0.232, 0.055], [-0.049, -0.033, 0.998]]
    )
    row67 = (imu.stamp_ns[67] - imu.stamp_ns[0]) / 1e9
    row66 = (imu.stamp_ns[66] - imu.stamp_ns[0]) / 1e9
    gap = float(np.degrees((c.R_cam_imu_.inv() * readme).magnitude()))
    res = c.residuals_
    return {
        "measured": f"R_cam_imu {np.degrees(c.R_cam_imu_.magnitude()):.1f} deg, {gap:.2f} deg "
        f"from the README's estimate; offset {c.timeshift_cam_imu_s_:.3f} s (r = "
        f"{c.initial_['rate_correlation']:.3f}); gyro MAE {res['gyro_mae_rad_s']:.3f} rad/s, "
        f"orientation MAE {res['orientation_mae_deg']:.1f} deg; halves differ by "
        f"{halves['rotation_diff_deg']:.2f} deg, {abs(halves['timeshift_diff_s']) * 1e3:.0f} ms",
        "reference": f"no published answer; README's estimates: 76.6 deg about z, frame 0 at "
        f"IMU row 67 ({row67:.3f} s; row 66, {row66:.3f} s, by the other index convention), "
        "rate r 0.947",
        "details": {
            "timeshift_s": c.timeshift_cam_imu_s_,
            "row67_s": row67,
            "residuals": res,
            "halves": halves,
            "std": c.std_,
        },
    }


SOURCES = {
    "slambook": ("slambook2_rgbd", slambook,
                 "vdga convert slambook2_rgbd -o slam.bag && vdga process slam.bag -c slam.room.yaml -o out"),
    "tum": ("tum_depth", tum,
            "vdga convert tum_depth -o tum.bag && vdga process tum.bag -c tum.room.yaml -o out"),
    "bouguet": ("bouguet_left", bouguet, "(library: vdga.datasets.load_bouguet_left + vdga.calib)"),
    "reklab": ("reklab_ankle", reklab, "vdga impedance fit ../shared/data/reklab_ankle/z_pf.npz --angle-key position_rad (each record)"),
    "gatk": ("gatk_gait", gatk, "(library: vdga.datasets.load_gatk_gait + vdga.gait / vdga.impedance)"),
    "ipol": ("ipol_gait", ipol,
             "vdga convert ipol_gait --trial 12-1 -o ipol_12-1.bag; vdga gait fit ... --estimator thesis; vdga gait eval"),
    "alzuhiri": ("alzuhiri_camimu", alzuhiri,
                 "vdga convert alzuhiri_camimu -o alz.bag && vdga calibrate alz.bag --poses alz.poses.tum --max-timeshift 8 -o alz.mount.yaml"),
}  # fmt: skip


# ----------------------------------------------------------------------------- the table
def _cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def row_of(key: str, r: dict) -> str:
    folder, _, cmd = SOURCES[key]
    return (f"| {key} (`{folder}`) | {_cell(r['measured'])} | {_cell(r['reference'])} | "
            f"`{DATA_CMD} {key}`; {_cell(cmd)} |")  # fmt: skip


HEAD = [
    "| source | vdga measured | published / README reference | command |",
    "|---|---|---|---|",
]


def render(rows: dict[str, dict]) -> str:
    lines = [
        "# vdga on real data",
        "",
        "Generated by `.venv/bin/python tools/real_report.py` from `../shared/data` (read in place "
        "through `vdga.datasets`; see `datasets/README.md` for each source). Do not edit by hand: "
        "`tools/real_report.py --check` (run by the test suite) fails when this table is stale.",
        "",
        *HEAD,
        *(row_of(k, rows[k]) for k in ORDER),
        "",
        "Notes",
        "",
    ]
    for k in ORDER:
        if rows[k].get("note"):
            lines.append(f"- {k}: {rows[k]['note']}")
    lines += [
        '- References marked "README" are the data preparer\'s own observations, not ground '
        "truth; bouguet's is Bouguet's published calibration, ipol's the hand-checked events.",
        "",
    ]
    return "\n".join(lines)


def table_rows(text: str) -> dict[str, list[str]]:
    """Rows of the file's table by source key: the cells as written."""
    out = {}
    for ln in text.splitlines():
        if not ln.startswith("| ") or ln.startswith("| source") or ln.startswith("|---"):
            continue
        cells = [c.strip() for c in ln.strip().strip("|").split(" | ")]
        out[cells[0].split(" ")[0]] = cells
    return out


def compute(keys) -> dict[str, dict]:
    return {k: SOURCES[k][1]() for k in keys}


def check(full: bool, fresh: dict[str, dict] | None = None, path: Path = OUT) -> list[str]:
    """Differences between ``path`` (REAL.md) and a fresh computation (empty: current).

    ``fresh``: rows already computed (by :func:`compute`), else computed here.
    """
    if not path.is_file():
        return [f"{path} missing: run tools/real_report.py"]
    have = table_rows(path.read_text())
    problems = []
    if list(have) != list(ORDER):
        problems.append(f"rows {list(have)} != {list(ORDER)}")
    keys = ORDER if full else FAST
    if fresh is None:
        fresh = compute(keys)
    fresh = {k: fresh[k] for k in keys}
    for k in ORDER:
        if k not in have:
            continue
        cells = have[k]
        if k in fresh:
            want = [c.strip() for c in row_of(k, fresh[k]).strip().strip("|").split(" | ")]
            if cells != want:
                problems.append(f"{k}: file has\n  {cells}\nnow computed\n  {want}")
        else:
            want_cmd = f"`{DATA_CMD} {k}`; {_cell(SOURCES[k][2])}"
            if len(cells) != 4 or cells[3] != want_cmd or len(cells[1]) < 20:
                problems.append(f"{k}: command or measured cell not as the tool writes them")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with datasets/REAL.md")
    ap.add_argument(
        "--fast", action="store_true", help="with --check: recompute the fast sources only"
    )
    ap.add_argument("--only", help="comma-separated sources to compute and print")
    ap.add_argument("--json", action="store_true", help="with --only: print JSON details")
    args = ap.parse_args(argv)
    from vdga.datasets import shared_data_dir

    if not shared_data_dir().is_dir():
        print(f"real_report: no shared data at {shared_data_dir()}", file=sys.stderr)
        return 2
    if args.check:
        problems = check(full=not args.fast)
        for p in problems:
            print(p, file=sys.stderr)
        print("datasets/REAL.md is current" if not problems else "datasets/REAL.md is stale")
        return 1 if problems else 0
    if args.only:
        keys = [k.strip() for k in args.only.split(",")]
        bad = [k for k in keys if k not in SOURCES]
        if bad:
            print(f"unknown source(s) {bad}; expected some of {list(ORDER)}", file=sys.stderr)
            return 2
        rows = compute(keys)
        if args.json:
            print(json.dumps(rows, indent=1, default=float))
        else:
            print("\n".join([*HEAD, *(row_of(k, rows[k]) for k in keys)]))
        return 0
    rows = compute(ORDER)
    tmp = OUT.with_name(f".{OUT.name}.partial")
    tmp.write_text(render(rows))
    tmp.replace(OUT)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

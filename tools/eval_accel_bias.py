"""Accuracy of the accelerometer-bias calibration on simulated static multi-pose recordings.

Usage: .venv/bin/python tools/eval_accel_bias.py [--seeds 100] [--poses 12] [--json]

For each seed: simulate the unit resting in ``--poses`` orientations (the walk simulator's
BNO055-like IMU: 0.08 m/s^2 white noise, turn-on bias of 0.05 m/s^2 per axis), fit
:class:`vdga.calib.AccelBiasCalibrator`, and compare with the true bias. Prints the error
statistics (RMS and 95th percentile per component, worst norm), the sigma honesty (standard
deviation of error / 1-sigma, which is 1 for an honest sigma, and the share within 2 and 3
sigma) and the floor tilt the remaining error would leave (|b_horizontal| / g); then the same
with a 1 % / 0.5 % / 0.4 % gain error, fitted with and without ``estimate_scale``.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def _evaluate(seeds: range, n_poses: int, gain, estimate_scale: bool) -> dict:
    from vdga.calib import AccelBiasCalibrator
    from vdga.conventions import GRAVITY_M_S2
    from vdga.sim import ImuSimConfig, StaticPosesConfig, make_static_poses

    err, z, s_err, warned = [], [], [], 0
    for seed in seeds:
        seq = make_static_poses(
            StaticPosesConfig(n_poses=n_poses, seed=seed, imu=ImuSimConfig(accel_gain=gain))
        )
        cal = AccelBiasCalibrator(estimate_scale=estimate_scale).fit(
            seq.stamp_ns, seq.accel_m_s2, seq.gyro_rad_s
        )
        e = cal.accel_bias_m_s2_ - seq.accel_bias_m_s2
        err.append(e)
        z.append(e / cal.accel_bias_sigma_m_s2_)
        warned += bool(cal.warnings_)
        if cal.scale_ is not None:
            s_err.append(cal.scale_ * seq.accel_gain - 1.0)
    err, z = np.asarray(err), np.asarray(z)
    # Worst-case floor tilt: the error's component perpendicular to gravity, for gravity
    # along each S axis in turn (the largest pair of components).
    pair = np.sqrt(np.sort(err**2, axis=1)[:, 1:].sum(axis=1))
    out = {
        "gain": list(gain),
        "estimate_scale": estimate_scale,
        "runs": len(err),
        "error_rms_m_s2": np.sqrt(np.mean(err**2, axis=0)).round(5).tolist(),
        "error_p95_m_s2": float(np.percentile(np.abs(err), 95).round(5)),
        "error_norm_max_m_s2": float(np.linalg.norm(err, axis=1).max().round(5)),
        "sigma_median_m_s2": float(np.median(np.abs(err / z)).round(5)),
        "z_std": float(z.std().round(3)),
        "within_2_sigma": float(np.mean(np.abs(z) < 2).round(3)),
        "within_3_sigma": float(np.mean(np.abs(z) < 3).round(3)),
        "floor_tilt_deg_p95": float(np.degrees(np.percentile(pair, 95) / GRAVITY_M_S2).round(4)),
        "runs_with_warnings": warned,
    }
    if s_err:
        out["scale_error_rms"] = np.sqrt(np.mean(np.square(s_err), axis=0)).round(6).tolist()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--poses", type=int, default=12)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    seeds = range(1, args.seeds + 1)
    ideal, bad_gain = (1.0, 1.0, 1.0), (1.01, 0.995, 1.004)
    rows = [
        _evaluate(seeds, args.poses, ideal, False),
        _evaluate(seeds, args.poses, bad_gain, False),
    ]
    if args.poses >= 7:
        rows.append(_evaluate(seeds, args.poses, bad_gain, True))
    if args.json:
        print(json.dumps({"poses": args.poses, "results": rows}, indent=2))
        return
    for r in rows:
        print(
            f"gain {r['gain']} scale={'on' if r['estimate_scale'] else 'off'}: "
            f"error RMS {r['error_rms_m_s2']} m/s^2, p95 {r['error_p95_m_s2']}, "
            f"max |e| {r['error_norm_max_m_s2']}; median sigma {r['sigma_median_m_s2']}; "
            f"z std {r['z_std']}, within 2/3 sigma {r['within_2_sigma']}/{r['within_3_sigma']}; "
            f"floor tilt p95 {r['floor_tilt_deg_p95']} deg; warned {r['runs_with_warnings']}"
            f"/{r['runs']}"
            + (f"; scale error RMS {r['scale_error_rms']}" if "scale_error_rms" in r else "")
        )


if __name__ == "__main__":
    main()

"""`vdga calibrate REC --poses traj.tum`: the camera-IMU mount from external camera poses."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def calibrate_poses_summary(cal, halves: dict, n_poses: int, poses: Path) -> dict:
    """JSON-ready result of a pose-based calibration (``cal`` a fitted CameraImuCalibrator)."""
    import numpy as np

    R = cal.R_cam_imu_
    return {
        "poses_path": str(poses),
        "poses": n_poses,
        "R_cam_imu_xyzw": R.as_quat().tolist(),
        "R_cam_imu_rotvec_deg": np.degrees(R.as_rotvec()).tolist(),
        "rotation_angle_deg": float(np.degrees(R.magnitude())),
        "T_cam_imu": cal.mount_.T_cam_imu.tolist(),
        "p_cam_imu_m": [
            float(v) if ok else "unidentified"
            for v, ok in zip(cal.p_cam_imu_m_, cal.lever_arm_identified_, strict=True)
        ],
        "timeshift_cam_imu_s": cal.timeshift_cam_imu_s_,
        "gyro_bias_rad_s": cal.gyro_bias_rad_s_.tolist(),
        "std": cal.std_,
        "initial": cal.initial_,
        "residuals": cal.residuals_,
        "excitation": cal.excitation_,
        "n_imu_used": cal.n_imu_used_,
        "warnings": list(cal.warnings_),
        "halves": halves,
    }


def calibrate_poses(
    rec: Path,
    poses: Path,
    out: Path,
    *,
    mount: Path | None,
    max_timeshift: float,
    report: Path | None,
    json_out: bool,
    topic: list[str],
) -> dict:
    """Read the recording's IMU and the TUM trajectory, fit, write the mount (and report)."""
    from dataclasses import replace

    import numpy as np

    from vdga._errors import RecordingError
    from vdga.calib import (
        CalibrationConfig,
        calibrate_from_poses,
        plot_prediction,
        repeatability_over_halves,
    )
    from vdga.cli._paths import atomic_output, check_output
    from vdga.datasets import read_tum_trajectory
    from vdga.io import open_recording, parse_topic_overrides, read_mount, write_mount
    from vdga.records import StreamKind

    check_output(out, rec, poses, mount, what="mount calibration YAML")
    m_in = read_mount(mount) if mount is not None else None
    stamp, T = read_tum_trajectory(poses)
    tm = parse_topic_overrides(topic)
    with open_recording(rec, tm) as r:
        if not r.has(StreamKind.IMU):
            raise RecordingError(
                rec, f"no IMU topic {r.topic_map.imu}; a camera-IMU calibration needs it",
                topic=r.topic_map.imu,
            )  # fmt: skip
        imu = r.read_imu()
    if len(imu) == 0:
        raise RecordingError(rec, "the IMU topic has no messages", topic=tm.imu)
    quat = imu.quat_xyzw
    # An IMU without fusion publishes a zero orientation.
    if not np.any(np.linalg.norm(quat, axis=1) > 0.5):
        quat = None
    dt = float(np.median(np.diff(stamp))) * 1e-9
    base = CalibrationConfig(max_timeshift_s=max_timeshift)
    knots = max(base.knot_spacing_s, 4.0 * dt)  # as calibrate_from_poses does by default
    cfg = replace(
        base, knot_spacing_s=knots, max_gap_s=max(base.max_gap_s, 3.0 * dt),
        min_segment_s=max(base.min_segment_s, 2.5 * knots),
    )  # fmt: skip
    args = (stamp, T, imu.stamp_ns, imu.gyro_rad_s, imu.accel_m_s2, quat)
    prior = tuple(m_in.p_cam_imu_m.tolist()) if m_in is not None else None
    cal = calibrate_from_poses(*args, config=cfg, lever_arm_prior_m=prior)
    halves = repeatability_over_halves(*args, config=cfg)
    mount_out = cal.mount_
    if m_in is not None:
        mount_out = replace(mount_out, camera=m_in.camera, rostopic=m_in.rostopic)
    with atomic_output(out) as tmp:
        write_mount(tmp, mount_out)
    summary = calibrate_poses_summary(cal, halves, int(stamp.size), poses)
    summary["mount_path"] = str(out)
    if report is not None:
        report.mkdir(parents=True, exist_ok=True)
        (report / "calibration.json").write_text(json.dumps(summary, indent=2) + "\n")
        summary["report"] = {
            "json": str(report / "calibration.json"),
            "figure": str(plot_prediction(cal.prediction_, report / "figure22_imu_prediction.png")),
        }
    if json_out:
        typer.echo(json.dumps(summary, indent=2))
        return summary
    echo = typer.echo
    q = ", ".join(f"{v:.5f}" for v in summary["R_cam_imu_xyzw"])
    rs = ", ".join(f"{v:.3f}" for v in cal.std_["rotation_deg"])
    echo(
        f"R_cam_imu (xyzw)   [{q}]  ({summary['rotation_angle_deg']:.2f} deg)   1-sigma "
        f"about C x,y,z: {rs} deg"
    )
    echo(
        f"timeshift_cam_imu  {cal.timeshift_cam_imu_s_ * 1e3:.2f} ms +- "
        f"{cal.std_['timeshift_s'] * 1e3:.2f} ms   (start from rate correlation: "
        f"{cal.initial_['timeshift_s'] * 1e3:.2f} ms, r = {cal.initial_['rate_correlation']:.3f})"
    )
    res = cal.residuals_
    line = f"residuals: gyro MAE {res['gyro_mae_rad_s']:.4f} rad/s, accel MAE {res['accel_mae_m_s2']:.3f} m/s^2"
    if "orientation_mae_deg" in res:
        line += f", orientation MAE {res['orientation_mae_deg']:.2f} deg"
    echo(line)
    h = halves["halves"]
    echo(
        f"halves ({h[0]['poses']} + {h[1]['poses']} poses): rotations differ by "
        f"{halves['rotation_diff_deg']:.2f} deg, timeshifts by "
        f"{halves['timeshift_diff_s'] * 1e3:.1f} ms"
    )
    for w in cal.warnings_:
        echo(f"warning: {w}")
    echo(f"wrote {out}")
    return summary

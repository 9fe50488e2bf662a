"""`vdga calibrate` (camera-IMU mount from a checkerboard recording) and `vdga calibrate-accel`
(accelerometer bias from a static multi-pose recording)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer


def _print_summary(s: dict, out: Path) -> None:
    echo = typer.echo
    std = s["std"]
    q = ", ".join(f"{v:.5f}" for v in s["R_cam_imu_xyzw"])
    rs = ", ".join(f"{v:.3f}" for v in std["rotation_deg"])
    echo(f"R_cam_imu (xyzw)   [{q}]   1-sigma about C x,y,z: {rs} deg")
    lever = []
    for v, sd in zip(s["p_cam_imu_m"], std["lever_arm_m"], strict=True):
        lever.append("unidentified" if isinstance(v, str) else f"{v * 1e3:.1f}+-{sd * 1e3:.1f}")
    echo(f"p_cam_imu (mm)     [{', '.join(lever)}]")
    echo(
        f"timeshift_cam_imu  {s['timeshift_cam_imu_s'] * 1e3:.2f} ms +- "
        f"{std['timeshift_s'] * 1e3:.2f} ms   (start from rate correlation: "
        f"{s['initial']['timeshift_s'] * 1e3:.2f} ms, r = {s['initial']['rate_correlation']:.3f})"
    )
    g = ", ".join(f"{v:.4f}" for v in s["gyro_bias_rad_s"])
    echo(f"gyro bias (rad/s)  [{g}]   fused-orientation lag {s['orientation_lag_s'] * 1e3:.1f} ms")
    d, r = s["detections"], s["residuals"]
    echo(
        f"board in {d['accepted']}/{d['frames']} frames (detected {d['detected']}), "
        f"reprojection median {d['reprojection_px_median']:.3f} px; "
        f"intrinsics: {s['camera']['source']}"
    )
    line = (
        f"residuals: gyro MAE {r['gyro_mae_rad_s']:.4f} rad/s, "
        f"accel MAE {r['accel_mae_m_s2']:.3f} m/s^2"
    )
    if "orientation_mae_deg" in r:
        line += f", orientation MAE {r['orientation_mae_deg']:.2f} deg"
    echo(line)
    for w in s["warnings"]:
        echo(f"warning: {w}")
    echo(f"wrote {out}")


def calibrate_accel_file(
    rec: Path,
    out: Path,
    *,
    imu_topic: str | None = None,
    still_gyro_rad_s: float = 0.05,
    min_still_s: float = 1.0,
    estimate_scale: bool = False,
    source_prefix: str = "vdga calibrate-accel",
):
    """``vdga calibrate-accel``'s work: read the recording's IMU, fit
    :class:`vdga.calib.AccelBiasCalibrator`, refuse a bias no MEMS offset reaches, write the
    bias file (:func:`vdga.io.write_accel_bias`). Returns the fitted calibrator and the number
    of IMU samples. Raises one-line :class:`vdga.VdgaError` subclasses on bad input."""
    import numpy as np

    from vdga._errors import CalibrationError, RecordingError
    from vdga.calib import AccelBiasCalibrator
    from vdga.conventions import MAX_ACCEL_BIAS_M_S2
    from vdga.io import MSGTYPES, open_recording, parse_topic_overrides, write_accel_bias
    from vdga.records import StreamKind

    tm = parse_topic_overrides([f"imu={imu_topic}"] if imu_topic else [])
    with open_recording(rec, tm) as r:
        topic = r.topic_map.imu
        if r.topics.get(topic, ("",))[0] != MSGTYPES[StreamKind.IMU]:
            imus = [t for t, (m, _) in r.topics.items() if m == MSGTYPES[StreamKind.IMU]]
            hint = f"; IMU topics present: {', '.join(sorted(imus))}" if imus else ""
            raise RecordingError(
                rec, f"no IMU topic {topic} (sensor_msgs/Imu){hint}; choose with --imu-topic",
                topic=topic,
            )  # fmt: skip
        imu = r.read_imu()
    cal = AccelBiasCalibrator(
        still_gyro_rad_s=still_gyro_rad_s, min_still_s=min_still_s, estimate_scale=estimate_scale
    ).fit(imu.stamp_ns, imu.accel_m_s2, imu.gyro_rad_s)
    if np.max(np.abs(cal.accel_bias_m_s2_)) > MAX_ACCEL_BIAS_M_S2:
        # A file the reader refuses is worse than none: say why here and write nothing.
        found = ", ".join(f"{v:+.3f}" for v in cal.accel_bias_m_s2_)
        raise CalibrationError(
            f"{rec}: accelerometer bias found [{found}] m/s^2 exceeds the "
            f"{MAX_ACCEL_BIAS_M_S2:g} m/s^2 of a MEMS offset: is the IMU's specific force "
            "in m/s^2 (not mg or g), and is this a recording of the unit resting in "
            f"several poses? {out} not written"
        )
    source = f"{source_prefix}: {cal.n_poses_} static poses of {Path(rec).name}"
    if cal.scale_ is not None:
        source += f" (scale also fitted: {', '.join(f'{v:.5f}' for v in cal.scale_)})"
    write_accel_bias(
        out, cal.accel_bias_m_s2_, sigma_m_s2=cal.accel_bias_sigma_m_s2_, source=source
    )
    return cal, len(imu)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""
    _register_accel(app)

    @app.command("calibrate")
    def calibrate(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Calibration recording (intensity images + IMU)."
        ),
        target: Path | None = typer.Option(  # noqa: B008
            None, "--target", help="Kalibr checkerboard target YAML (not with --poses)."
        ),
        out: Path = typer.Option(  # noqa: B008
            ..., "-o", "--out", help="Output mount: Kalibr camchain-imucam.yaml."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None,
            "--mount",
            help="Kalibr camchain.yaml with the intrinsics to use (a camchain-imucam.yaml's "
            "T_cam_imu is also the lever-arm prior); default: the recording's /cam_info, else "
            "calibrateCamera on the views.",
        ),
        calibrate_intrinsics: bool = typer.Option(
            False, "--calibrate-intrinsics", help="Estimate intrinsics with calibrateCamera."
        ),
        sb: bool = typer.Option(
            False,
            "--sb",
            help="Also try OpenCV's findChessboardCornersSB (blurred images; slower).",
        ),
        max_timeshift: float = typer.Option(
            1.0, "--max-timeshift", help="Search range of the camera-IMU time offset, +/- s."
        ),
        report: Path | None = typer.Option(  # noqa: B008
            None, "--report", help="Folder for calibration.json and the Figure 22 PNG."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
        topic: list[str] = typer.Option(  # noqa: B008
            [], "--topic", metavar="KIND=/NAME", help="Remap a stream, e.g. intensity=/amplitude."
        ),
        poses: Path | None = typer.Option(  # noqa: B008
            None,
            "--poses",
            help="External camera poses (TUM: t tx ty tz qx qy qz qw, T_world_cam, camera "
            "clock) instead of board images; prints the halves' repeatability too.",
        ),
    ) -> None:
        """Camera-IMU rotation, lever arm and time offset from a checkerboard sequence.

        Detects the board in every intensity frame, fits a smooth camera trajectory, starts
        from a closed form (rate cross-correlation, gyro/camera rate alignment) and refines
        the dissertation's model (eqs. 7.3-7.5) jointly. Parameters the motion did not excite
        are reported as unidentified (the lever arm then stays at its prior) with a warning.

        Example: vdga calibrate calib.bag --target calibration/targets/checkerboard_5x6_30mm.yaml -o mount.yaml --report calib_report

        From motion capture or ArUco poses: vdga calibrate rec.bag --poses rec.poses.tum -o mount.yaml
        """
        if poses is not None:
            from vdga.cli._calibrate_poses import calibrate_poses

            calibrate_poses(rec, poses, out, mount=mount, max_timeshift=max_timeshift,
                            report=report, json_out=json_out, topic=topic)  # fmt: skip
            return
        if target is None:
            from vdga._errors import InputError

            raise InputError("give --target (checkerboard images) or --poses (a TUM trajectory)")
        import numpy as np

        from vdga._errors import RecordingError
        from vdga.calib import CalibrationConfig, calibrate_mount, detect_sequence, write_report
        from vdga.cli._paths import atomic_output, check_output
        from vdga.io import (
            open_recording,
            parse_topic_overrides,
            read_camchain,
            read_target,
            write_mount,
        )
        from vdga.records import StreamKind

        check_output(out, rec, target, mount, what="mount calibration YAML")
        tgt = read_target(target)
        prior = None
        camera = None
        if mount is not None:
            # Kalibr's camchain.yaml (intrinsics only, its --cams input) or a camchain-imucam
            # one, whose lever arm is the prior.
            camera, m_in, rostopic_in = read_camchain(mount)
            if m_in is not None:
                prior = tuple(m_in.p_cam_imu_m.tolist())
        tm = parse_topic_overrides(topic)
        show = sys.stderr.isatty() and not json_out
        with open_recording(rec, tm) as r:
            if camera is None and not calibrate_intrinsics:
                camera = r.camera
            if calibrate_intrinsics:
                camera = None
            if not r.has(StreamKind.IMU):
                raise RecordingError(
                    rec, f"no IMU topic {r.topic_map.imu}; a camera-IMU calibration needs it",
                    topic=r.topic_map.imu,
                )  # fmt: skip
            n_int = r.topics.get(r.topic_map.intensity, ("", 0))[1]

            def frames():
                for f in r.stream({StreamKind.INTENSITY}):
                    yield f.stamp_ns, f.intensity

            def progress(n: int) -> None:
                if show and (n % 25 == 0 or n == n_int):
                    sys.stderr.write(f"\rdetecting board: {n}/{n_int}")
                    sys.stderr.flush()

            det = detect_sequence(frames(), tgt, progress=progress, sb_fallback=sb)
            if show:
                sys.stderr.write("\r\033[K")
            imu = r.read_imu()
        if len(imu) == 0:
            raise RecordingError(rec, "the IMU topic has no messages", topic=tm.imu)
        quat = imu.quat_xyzw
        # An IMU without fusion publishes a zero (or covariance -1) orientation.
        if not np.any(np.linalg.norm(quat, axis=1) > 0.5):
            quat = None
        res = calibrate_mount(
            det, imu.stamp_ns, imu.gyro_rad_s, imu.accel_m_s2, quat, tgt,
            camera=camera, config=CalibrationConfig(max_timeshift_s=max_timeshift),
            lever_arm_prior_m=prior,
        )  # fmt: skip
        mount_out = res.mount
        if mount is not None:
            from dataclasses import replace

            mount_out = replace(mount_out, rostopic=rostopic_in)
        with atomic_output(out) as tmp:
            write_mount(tmp, mount_out)
        summary = res.summary()
        summary["mount_path"] = str(out)
        if report is not None:
            summary["report"] = write_report(summary, res.calibrator.prediction_, report)
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
        else:
            _print_summary(summary, out)


def _register_accel(app: typer.Typer) -> None:
    @app.command("calibrate-accel")
    def calibrate_accel(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Recording of the unit resting in several orientations (IMU only)."
        ),
        out: Path = typer.Option(  # noqa: B008
            ..., "-o", "--out", help="Output accelerometer-bias YAML (vdga.io.read_accel_bias)."
        ),
        imu_topic: str | None = typer.Option(
            None, "--imu-topic", help="IMU topic (sensor_msgs/Imu), default /imu."
        ),
        estimate_scale: bool = typer.Option(
            False, "--estimate-scale", help="Also fit a per-axis scale factor (>= 7 poses)."
        ),
        min_still: float = typer.Option(1.0, "--min-still", help="Shortest rest used, seconds."),
        still_gyro: float = typer.Option(
            0.05, "--still-gyro", help="Stillness threshold of the mean gyro norm, rad/s."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Accelerometer bias from a recording of the unit resting in several orientations.

        Finds the rests (gyro and accelerometer quiet for at least --min-still s), averages
        each, and fits |s * (f - b)| = g (multi-position sphere fit; s = 1 unless
        --estimate-scale). Needs at least 4 distinct poses (7 with scale) that point every
        axis up and down: 6 axis-up + 6 diagonal poses of ~3 s each is plenty. The file it
        writes is what the world-frame ground plane takes to remove the floor tilt the bias
        would otherwise leave on straight walks.

        Example: vdga simulate static static.bag && vdga calibrate-accel static.bag -o accel_bias.yaml
        """
        from vdga.cli._paths import check_output

        check_output(out, rec, what="accelerometer-bias YAML")
        cal, n_imu = calibrate_accel_file(
            rec, out, imu_topic=imu_topic, still_gyro_rad_s=still_gyro, min_still_s=min_still,
            estimate_scale=estimate_scale,
        )  # fmt: skip
        summary = {
            "accel_bias_m_s2": cal.accel_bias_m_s2_.tolist(),
            "accel_bias_sigma_m_s2": cal.accel_bias_sigma_m_s2_.tolist(),
            "scale": None if cal.scale_ is None else cal.scale_.tolist(),
            "scale_sigma": None if cal.scale_sigma_ is None else cal.scale_sigma_.tolist(),
            "gyro_bias_rad_s": cal.gyro_bias_rad_s_.tolist(),
            "poses": cal.n_poses_,
            "still_segments": len(cal.still_segments_ns_),
            "imu_samples": n_imu,
            "residual_rms_m_s2": cal.residual_rms_m_s2_,
            "noise_rms_m_s2": cal.noise_rms_m_s2_,
            "condition": cal.condition_,
            "warnings": list(cal.warnings_),
            "path": str(out),
        }
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
            return
        echo = typer.echo
        b = ", ".join(f"{v:+.4f}" for v in cal.accel_bias_m_s2_)
        sd = ", ".join(f"{v:.4f}" for v in cal.accel_bias_sigma_m_s2_)
        echo(f"accelerometer bias (m/s^2, S)  [{b}]   1-sigma [{sd}]")
        if cal.scale_ is not None:
            sc = ", ".join(f"{v:.5f}" for v in cal.scale_)
            ss = ", ".join(f"{v:.5f}" for v in cal.scale_sigma_)
            echo(f"scale                          [{sc}]   1-sigma [{ss}]")
        echo(
            f"{cal.n_poses_} poses ({len(cal.still_segments_ns_)} rests) in {n_imu} IMU "
            f"samples; residual RMS {cal.residual_rms_m_s2_:.4f} m/s^2 (noise alone "
            f"{cal.noise_rms_m_s2_:.4f}); pose spread {cal.condition_:.2f} (1 = ideal)"
        )
        for w in cal.warnings_:
            echo(f"warning: {w}")
        echo(f"wrote {out}")

"""`vdga simulate calibration` command."""

from __future__ import annotations

import json
import sys
from enum import Enum
from pathlib import Path

import typer


class _Axis(str, Enum):
    x = "x"
    y = "y"
    z = "z"


def register(app: typer.Typer) -> None:
    """Add this module's commands to the given Typer app (the `simulate` sub-app)."""

    @app.command("calibration")
    def calibration(
        out: Path = typer.Option(  # noqa: B008
            ...,
            "-o",
            "--out",
            help="Output recording (.bag, .mcap or a ROS2 folder); must not exist.",
        ),
        seed: int = typer.Option(1, "--seed", help="Seed of the motion and noise."),
        duration: float = typer.Option(60.0, "--duration", help="Length in seconds."),
        weak_axis: _Axis | None = typer.Option(  # noqa: B008
            None, "--weak-axis", help="Camera axis about which the unit barely rotates."
        ),
        gentle: bool = typer.Option(
            False, "--gentle", help="Slow motion that does not excite the lever arm."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print what was written as JSON."),
    ) -> None:
        """Simulate a hand-held camera-IMU calibration sequence in front of the 5x6 30 mm board.

        Writes /cam_info, /intensity (224x171 mono8), /imu (100 Hz, BNO055-like), the truth
        poses /truth/camera_pose and /truth/imu_pose, and the true mount beside the recording
        as <stem>.mount.yaml (Kalibr camchain-imucam).

        Example: vdga simulate calibration -o calib.bag --duration 30 --weak-axis z
        """
        from vdga.cli._paths import check_output
        from vdga.sim import CalibrationSimConfig, simulate_calibration

        check_output(out, what="recording", exist_ok=False)
        cfg = CalibrationSimConfig(
            duration_s=duration,
            seed=seed,
            weak_axis=weak_axis.value if weak_axis is not None else None,
            motion_scale=0.15 if gentle else 1.0,
        )
        show = sys.stderr.isatty() and not json_out

        def progress(done: int, total: int) -> None:
            if show and (done % 10 == 0 or done == total):
                sys.stderr.write(f"\rrendering frames: {done}/{total}")
                sys.stderr.flush()

        res = simulate_calibration(out, cfg, progress=progress)
        if show:
            sys.stderr.write("\r\033[K")
        info = {
            "path": str(res.path),
            "mount_path": str(res.mount_path),
            "frames": res.n_frames,
            "imu_samples": res.n_imu,
            "R_cam_imu_xyzw": res.mount.R_cam_imu.as_quat().tolist(),
            "p_cam_imu_m": res.mount.p_cam_imu_m.tolist(),
            "timeshift_cam_imu_s": res.mount.timeshift_cam_imu_s,
            "gyro_bias_rad_s": res.gyro_bias_rad_s.tolist(),
        }
        if json_out:
            typer.echo(json.dumps(info, indent=2))
        else:
            typer.echo(
                f"wrote {res.path} ({res.n_frames} frames, {res.n_imu} IMU samples) and "
                f"true mount {res.mount_path}"
            )

"""`vdga simulate static` command: the unit resting in several orientations."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer


def parse_vector3(text: str, option: str) -> tuple[float, float, float]:
    """``"bx,by,bz"`` -> three floats; a one-line :class:`InputError` otherwise."""
    from vdga._errors import InputError

    try:
        v = tuple(float(x) for x in text.replace(" ", "").split(","))
    except ValueError:
        v = ()
    if len(v) != 3:
        raise InputError(f"{option} takes three comma-separated numbers (m/s^2), got {text!r}")
    return v  # type: ignore[return-value]


def register(app: typer.Typer) -> None:
    """Add this module's commands to the given Typer app (the `simulate` sub-app)."""

    @app.command("static")
    def static(
        out_arg: Path | None = typer.Argument(  # noqa: B008
            None, metavar="[OUT]", help="Output recording (.bag, .mcap or a ROS2 folder)."
        ),
        out: Path | None = typer.Option(  # noqa: B008
            None, "-o", "--out", help="Output recording (instead of the argument); must not exist."
        ),
        poses: int = typer.Option(
            12, "--poses", help="Resting orientations (12 = 6 axis-up + 6 diagonal)."
        ),
        seed: int = typer.Option(1, "--seed", help="Seed of the headings, noise and biases."),
        accel_bias: str | None = typer.Option(
            None,
            "--accel-bias",
            metavar="BX,BY,BZ",
            help="Fix the accelerometer bias, m/s^2, frame S (default: drawn from the seed). "
            "Give a walk the same value (imu.accel_bias_m_s2) to simulate the same device.",
        ),
        hold: float = typer.Option(3.0, "--hold", help="Seconds at rest in each pose."),
        json_out: bool = typer.Option(False, "--json", help="Print what was written as JSON."),
    ) -> None:
        """Simulate the IMU resting in several orientations (accelerometer-bias calibration).

        Writes /imu (100 Hz, the walk simulator's BNO055-like model: same noise and turn-on
        biases) and /truth/imu_pose: the unit rests --hold seconds in each pose and is turned
        by hand between them (1.5 s). Prints the true bias, to compare with
        `vdga calibrate-accel`.

        Example: vdga simulate static static.bag --poses 12 --accel-bias 0.04,-0.03,0.02
        """
        from vdga._errors import InputError
        from vdga.cli._paths import check_output
        from vdga.sim import ImuSimConfig, StaticPosesConfig, simulate_static_poses

        if (out_arg is None) == (out is None):
            raise InputError("give the output recording once: vdga simulate static OUT.bag")
        path = out_arg if out_arg is not None else out
        assert path is not None
        check_output(path, what="recording", option="output", exist_ok=False)
        bias = parse_vector3(accel_bias, "--accel-bias") if accel_bias is not None else None
        cfg = StaticPosesConfig(
            n_poses=poses, seed=seed, hold_s=hold, imu=ImuSimConfig(accel_bias_m_s2=bias)
        )
        show = sys.stderr.isatty() and not json_out

        def progress(done: int, total: int) -> None:
            if show:
                sys.stderr.write(f"\rwriting IMU samples: {done}/{total}")
                sys.stderr.flush()

        res = simulate_static_poses(path, cfg, progress=progress)
        if show:
            sys.stderr.write("\r\033[K")
        info = {
            "path": str(res.path),
            "poses": res.n_poses,
            "imu_samples": res.n_imu,
            "duration_s": res.duration_s,
            "seed": seed,
            "accel_bias_m_s2": res.accel_bias_m_s2.tolist(),
            "gyro_bias_rad_s": res.gyro_bias_rad_s.tolist(),
        }
        if json_out:
            typer.echo(json.dumps(info))
        else:
            b = ", ".join(f"{v:+.4f}" for v in res.accel_bias_m_s2)
            typer.echo(
                f"wrote {res.path} ({res.n_poses} poses, {res.duration_s:.1f} s, "
                f"{res.n_imu} IMU samples); true accelerometer bias [{b}] m/s^2"
            )

"""`vdga convert`: a shared real data set that is a recording, in vdga's bag format."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""

    @app.command("convert")
    def convert(
        src: str = typer.Argument(
            ...,
            help="Source: ipol_gait, alzuhiri_camimu, slambook2_rgbd or tum_depth (a name "
            "under the data root, or the path of that source's folder).",
        ),
        out: Path = typer.Option(  # noqa: B008
            ..., "-o", "--out", help="Output recording: *.bag, *.mcap or a ROS2 folder."
        ),
        trial: str = typer.Option("1-1", "--trial", help="ipol_gait: trial code, e.g. 12-1."),
        foot: str = typer.Option("right", "--foot", help="ipol_gait: left or right foot."),
        data: Path | None = typer.Option(  # noqa: B008
            None,
            "--data",
            help="Data root (default $VDGA_SHARED_DATA, else ../shared/data beside the repo).",
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Write a real data set as a recording that `vdga info|process|calibrate|gait` read.

        ipol_gait: a trial's foot IMU on /imu with its hand-checked heel strikes on
        /events/heel_strike (phase labels where there is no FSR). alzuhiri_camimu: the IMU
        log on /imu plus the ArUco camera poses beside it as <stem>.poses.tum (for
        `vdga calibrate --poses`). slambook2_rgbd, tum_depth: depth, camera info and
        (slambook2) the camera poses on /truth/camera_pose. See datasets/README.md.

        Example: vdga convert ipol_gait --trial 12-1 -o ipol_12-1.bag && vdga info ipol_12-1.bag
        """
        from vdga._errors import InputError
        from vdga.cli._paths import check_output
        from vdga.datasets import CONVERTIBLE, convert_source

        p = Path(src)
        root = data
        name = src
        if p.is_dir():  # a source folder given by path
            name, root = p.resolve().name, p
        if name not in CONVERTIBLE:
            raise InputError(
                f"{src}: not a convertible source; expected one of {', '.join(CONVERTIBLE)}"
            )
        if foot not in ("left", "right"):
            raise InputError(f"--foot must be 'left' or 'right', got {foot!r}")
        check_output(out, what="recording", exist_ok=False)
        res = convert_source(name, out, root=root, trial=trial, foot=foot)
        if json_out:
            typer.echo(json.dumps(res, indent=2))
            return
        counts = ", ".join(f"{t} {n}" for t, n in sorted(res["counts"].items()))
        typer.echo(f"wrote {out}: {counts}")
        for s in res["sidecars"]:
            typer.echo(f"wrote {s}")
        for n in res["notes"]:
            typer.echo(f"note: {n}")

"""`vdga ground` command: the ground plane of every depth frame of a recording -> ground.csv.

The pass over the depth frames (ground plane per frame, world frame from the IMU and the
mount) is :func:`vdga.pipeline.ground_table`, the ground pass ``vdga process``, ``vdga gait``
and ``vdga live`` share; this module writes its ``ground.csv`` (DESIGN.md columns) and the
summary.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer


def write_ground_csv(path: Path, table: dict) -> None:
    """Write ``ground.csv`` (columns :data:`vdga.conventions.GROUND_COLUMNS`)."""
    import csv

    import numpy as np

    from vdga.conventions import GROUND_COLUMNS, ns_to_s

    def num(v, fmt):
        return "" if not np.isfinite(v) else format(v, fmt)

    t = ns_to_s(table["stamp_ns"], table["t0_ns"])
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(GROUND_COLUMNS)
        for i in range(table["stamp_ns"].size):
            n = table["normal_w"][i]
            w.writerow([
                f"{t[i]:.6f}", int(table["stamp_ns"][i]), table["status"][i],
                num(n[0], ".6f"), num(n[1], ".6f"), num(n[2], ".6f"),
                num(table["height_m"][i], ".5f"),
                num(table["incl_x_deg"][i], ".4f"), num(table["incl_y_deg"][i], ".4f"),
                int(table["inliers"][i]), f"{table['inlier_ratio'][i]:.4f}",
                f"{table['ms'][i]:.3f}",
            ])  # fmt: skip


def summarize(table: dict) -> dict:
    """Counts per status, compute-time median/95th percentile, inclination mean +- std."""
    import numpy as np

    from vdga.conventions import FrameStatus

    st = table["status"]
    ok = st == FrameStatus.OK
    ms = table["ms"]
    res = {
        "frames": int(st.size),
        **{s: int(np.sum(st == s)) for s in FrameStatus.ALL},
        "ms_median": float(np.median(ms)) if ms.size else None,
        "ms_p95": float(np.percentile(ms, 95)) if ms.size else None,
    }
    for k in ("incl_x_deg", "incl_y_deg", "height_m"):
        v = table[k][ok]
        v = v[np.isfinite(v)]
        res[k] = {"mean": float(v.mean()), "std": float(v.std())} if v.size else None
    return res


def register(app: typer.Typer) -> None:
    """Add this module's commands to the given Typer app."""

    @app.command("ground")
    def ground(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Recording: ROS1 .bag, ROS2 bag folder or .mcap file."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None,
            "--mount",
            "-m",
            metavar="YAML",
            help="Kalibr camchain-imucam.yaml (default: <stem>.mount.yaml beside REC if present). "
            "Without it the world columns are empty.",
        ),
        out: Path = typer.Option(Path("ground.csv"), "--out", "-o", help="Output CSV."),  # noqa: B008
        json_out: bool = typer.Option(False, "--json", help="Print a JSON summary on stdout."),
        dissertation: bool = typer.Option(
            False,
            "--dissertation",
            help="Use the dissertation's numbers (GroundConfig.dissertation()).",
        ),
        crop_m: float | None = typer.Option(
            None, "--crop-m", help="Crop distance (z-depth), metres."
        ),
        topic: list[str] = typer.Option(  # noqa: B008
            [], "--topic", metavar="KIND=/NAME", help="Remap a stream, e.g. depth=/camera/depth."
        ),
        seed: int = typer.Option(0, "--seed", help="RANSAC seed."),
        tilt_correction: bool = typer.Option(
            True,
            "--tilt-correction/--no-tilt-correction",
            help="Remove the IMU's slowly varying tilt bias from the orientation (world columns).",
        ),
        accel_bias: Path | None = typer.Option(  # noqa: B008
            None,
            "--accel-bias",
            help="The IMU's accelerometer bias (YAML from `vdga calibrate-accel`) for the tilt "
            "correction: sharper world-frame floor tilt on straight walks.",
        ),
    ) -> None:
        """Ground plane of every depth frame (camera and world frame) -> ground.csv.

        Crop 1 m, 30 mm voxels, voxel normals, normal-constrained RANSAC and a least-squares
        refit; status ok / no_plane / invalid_frame per frame. With a mount file the IMU
        orientation gives the world normal, the inclinations and a gravity prior.

        Example: vdga ground walk.bag --mount walk.mount.yaml -o ground.csv --json
        """
        import dataclasses

        from vdga._errors import InputError
        from vdga.cli._paths import atomic_output, check_output
        from vdga.ground import GroundConfig
        from vdga.io import (
            find_sidecar_mount,
            open_recording,
            parse_topic_overrides,
            read_accel_bias,
            read_mount,
        )
        from vdga.pipeline import ground_table

        if accel_bias is not None and not tilt_correction:
            # The bias only enters through the tilt correction: ignoring it silently would
            # leave the user believing the world columns use it.
            raise InputError(
                f"--accel-bias {accel_bias} needs the tilt correction: drop "
                "--no-tilt-correction or --accel-bias"
            )
        if mount is None:
            mount = find_sidecar_mount(rec)
        check_output(out, rec, mount, accel_bias, what="ground CSV")
        bias = read_accel_bias(accel_bias)[0] if accel_bias is not None else None
        m = read_mount(mount) if mount is not None else None
        cfg = GroundConfig.dissertation() if dissertation else GroundConfig()
        if crop_m is not None:
            cfg = dataclasses.replace(cfg, crop_m=crop_m)
        show = sys.stderr.isatty() and not json_out

        def progress(done: int, total: int) -> None:
            if show:
                sys.stderr.write(f"\rground {rec.name}: {done}/{total} frames")
                sys.stderr.flush()

        tm = parse_topic_overrides(topic)
        with open_recording(rec, tm) as r:
            if bias is not None:
                n_imu = r.topics.get(r.topic_map.imu, ("", 0))[1]
                why = (
                    "no mount calibration (no world frame; give --mount)" if m is None
                    else f"no IMU messages on {r.topic_map.imu}" if n_imu == 0
                    else None
                )  # fmt: skip
                if why is not None:
                    typer.echo(f"vdga: note: --accel-bias {accel_bias} not used: {why}", err=True)
            table = ground_table(
                r, m, cfg, random_state=seed, progress=progress,
                tilt_correction=tilt_correction, accel_bias_m_s2=bias,
            )  # fmt: skip
        if show:
            sys.stderr.write("\r\033[K")
        with atomic_output(out) as tmp:
            write_ground_csv(tmp, table)
        summary = {"recording": str(rec), "out": str(out), "mount": str(mount) if mount else None,
                   **summarize(table)}  # fmt: skip
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
        else:
            ix, iy = summary["incl_x_deg"], summary["incl_y_deg"]
            typer.echo(
                f"{summary['frames']} frames: {summary['ok']} ok, {summary['no_plane']} no_plane, "
                f"{summary['invalid_frame']} invalid_frame; median {summary['ms_median'] or 0:.2f} ms/frame"
            )
            if ix is not None:
                typer.echo(
                    f"inclination x {ix['mean']:.2f} +- {ix['std']:.2f} deg, "
                    f"y {iy['mean']:.2f} +- {iy['std']:.2f} deg -> {out}"
                )
            else:
                typer.echo(f"(no world frame: no mount/IMU) -> {out}")

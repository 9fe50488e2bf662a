"""`vdga info` command: what is in a recording and what is wrong with it."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer


def _fmt(v: float | None, unit: str = "", digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}{unit}"


def _print_report(rep: dict) -> None:
    echo = typer.echo
    echo(f"{rep['path']}  ({rep['format']})")
    echo(
        f"  duration {rep['duration_s']:.3f} s, {rep['message_count']} messages, first log time {rep['start_ns']} ns"
    )
    cam = rep["camera"]
    if cam:
        d = ", ".join(f"{x:.4g}" for x in cam["dist"])
        echo(
            f"  camera {cam['width']}x{cam['height']} fx={cam['fx']:.2f} fy={cam['fy']:.2f} "
            f"cx={cam['cx']:.2f} cy={cam['cy']:.2f} dist=[{d}]"
        )
    else:
        echo("  camera: no camera info")
    rows = [("topic", "type", "stream", "count", "Hz median", "Hz mean", "max gap s", "gap/period")]
    for topic, t in rep["topics"].items():
        rows.append(
            (
                topic,
                t["type"].replace("/msg/", "/"),
                t["stream"] or "",
                str(t["count"]),
                _fmt(t["nominal_rate_hz"], digits=2),
                _fmt(t["rate_hz"], digits=2),
                _fmt(t["largest_gap_s"]),
                _fmt(t["gap_ratio"], "x", 1),
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        cells = [
            c.ljust(w) if i < 3 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ]
        echo("  " + "  ".join(cells))
    for topic, t in rep["topics"].items():
        if t.get("encodings"):
            enc = ", ".join(f"{e} x{c}" for e, c in t["encodings"].items())
            sizes = ", ".join(f"{s} x{c}" for s, c in t["sizes"].items())
            echo(f"  {topic}: encodings {enc}; sizes {sizes}")
    if rep["warnings"]:
        echo(f"warnings ({len(rep['warnings'])}):")
        for w in rep["warnings"]:
            echo(f"  warning: {w}")
    else:
        echo("no problems found")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""

    @app.command("info")
    def info(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Recording: ROS1 .bag, ROS2 bag folder or .mcap file."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the report as one JSON object."),
        topic: list[str] = typer.Option(  # noqa: B008
            [],
            "--topic",
            metavar="KIND=/NAME",
            help="Remap a stream: KIND=/name (KIND: depth, cam_info, intensity, imu, heel_pressure).",
        ),
        topic_map: Path | None = typer.Option(  # noqa: B008
            None,
            "--topic-map",
            metavar="YAML",
            help="YAML file of KIND: /name pairs (applied before --topic).",
        ),
    ) -> None:
        """Topics, types, counts, rates, duration, time gaps and stamp/data problems of a recording.

        Problems that do not stop processing (gaps, duplicated or backward stamps, NaN IMU
        samples, unknown encodings, image size vs camera info) are warnings with counts; an
        unreadable, truncated or empty recording is a one-line error and exit status 1.

        Example: vdga info walk.bag --topic depth=/camera/depth/image_raw --json
        """
        from vdga.io import inspect_recording, load_topic_map, open_recording, parse_topic_overrides

        tm = load_topic_map(topic_map) if topic_map is not None else None
        tm = parse_topic_overrides(topic, base=tm)
        show = sys.stderr.isatty() and not json_out

        def progress(frac: float) -> None:
            if show:
                sys.stderr.write(f"\rscanning {rec.name}: {frac:4.0%}")
                sys.stderr.flush()

        with open_recording(rec, tm) as r:
            rep = inspect_recording(r, progress=progress)
        if show:
            sys.stderr.write("\r\033[K")
        if json_out:
            typer.echo(json.dumps(rep, indent=2))
        else:
            _print_report(rep)

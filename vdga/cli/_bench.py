"""`vdga bench` command."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def _table(result: dict) -> str:
    head = ("stage", "frames", "ms/frame", "frames/s", "x real time", "note")
    fps_rt = result["real_time_fps"]
    rows = [head]
    for r in result["stages"]:
        fps = r["frames_per_s"]
        rows.append(
            (
                r["stage"],
                str(r["frames"]),
                f"{r['ms_per_frame']:.3f}" if r["ms_per_frame"] is not None else "-",
                f"{fps:.0f}" if fps else "-",
                f"{fps / fps_rt:.1f}" if fps else "-",
                r["note"],
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows
    )


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""

    @app.command(
        "bench",
        help=(
            "Throughput of each processing stage (frames/s, ms/frame) on a simulated hallway "
            "walk at 224x171, 45 fps, or on a recording of yours.\n\n"
            "Example: vdga bench --duration 20      (or: vdga bench --recording walk.bag --mount m.yaml)"
        ),
    )
    def bench(
        recording: Path | None = typer.Option(  # noqa: B008
            None, "--recording", "-r", help="Recording to time (default: simulate one)."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None, "--mount", "-m", help="Its mount file (default: <stem>.mount.yaml)."
        ),
        duration_s: float = typer.Option(20.0, "--duration", help="Seconds of simulated walking."),
        max_frames: int = typer.Option(
            900, "--max-frames", help="Depth frames held for the per-stage timings."
        ),
        config: Path | None = typer.Option(None, "--config", "-c", help="YAML configuration."),  # noqa: B008
        as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        import tempfile

        from vdga._errors import InputError
        from vdga.config import load_config
        from vdga.pipeline import bench_stages, simulate_bench_recording

        cfg = load_config(config)
        with tempfile.TemporaryDirectory(prefix="vdga-bench-") as tmp:
            if recording is None:
                typer.echo(f"bench: simulating {duration_s:g} s of hallway walking", err=True)
                recording, sim_mount = simulate_bench_recording(Path(tmp), duration_s)
                mount = mount or sim_mount
            if mount is None:
                from vdga.io import find_sidecar_mount, sidecar_mount_path

                mount = find_sidecar_mount(recording)
                if mount is None:
                    side = sidecar_mount_path(recording).name
                    raise InputError(f"{recording}: give --mount (no {side} beside it)")
            typer.echo("bench: timing the stages", err=True)
            result = bench_stages(recording, mount, config=cfg, max_frames=max_frames)
        if as_json:
            typer.echo(json.dumps(result, indent=2))
            return
        typer.echo(_table(result))
        for label, t in result["end_to_end"].items():
            per = t.get("ms_per_frame_by_stage") or {}
            typer.echo(
                f"end to end {label}: "
                + ", ".join(f"{k} {v:.3f}" for k, v in per.items())
                + " ms/frame"
            )
        typer.echo(f"real time = {result['real_time_fps']:g} frames/s")

"""`vdga process` and `vdga demo` commands."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import typer


class _Progress:
    """A one-line progress bar on stderr: frames, frames/s, ETA (only on a terminal)."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label = label
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, fps: float) -> None:
        if not self.enabled:
            return
        width = 30
        frac = min(done / total, 1.0) if total else 1.0
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        eta = (total - done) / fps if fps > 0 and total > done else 0.0
        sys.stderr.write(
            f"\r{self.label} [{bar}] {done}/{total} frames  {fps:6.0f} frames/s  ETA {eta:5.1f} s"
        )
        sys.stderr.flush()

    def end(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _config(
    config: Path | None,
    topics: list[str],
    fsr_threshold: str | None,
    no_rrd: bool,
    accel_bias: Path | None = None,
):
    """The run's VdgaConfig: the YAML file, then the command-line overrides on top."""
    import dataclasses

    from vdga.config import load_config
    from vdga.io import parse_topic_overrides

    cfg = load_config(config)
    if topics:
        cfg = cfg.replace(topics=parse_topic_overrides(topics, base=cfg.topics))
    if fsr_threshold is not None:
        from vdga.gait import parse_fsr_threshold

        cfg = cfg.replace(
            gait=dataclasses.replace(cfg.gait, fsr_threshold=parse_fsr_threshold(fsr_threshold))
        )
    if no_rrd:
        cfg = cfg.replace(pipeline=dataclasses.replace(cfg.pipeline, rrd=False))
    if accel_bias is not None:
        from vdga.io import read_accel_bias

        bias, _ = read_accel_bias(accel_bias)
        cfg = cfg.replace(
            pipeline=dataclasses.replace(
                cfg.pipeline, accel_bias_m_s2=tuple(float(v) for v in bias)
            )
        )
    return cfg


def _demo_accel_calibration(out: Path, bias_path: Path, walk) -> None:
    """The demo's device calibration: a simulated 12-pose static recording of the walk's IMU
    (same accelerometer bias, its own noise), through ``vdga calibrate-accel``'s estimator.
    On a straight walk the bias cannot be told from a tilt of the floor (docs/ground.md)."""
    import os

    from vdga.cli._calibrate import calibrate_accel_file
    from vdga.sim import ImuSimConfig, StaticPosesConfig, WalkSimulator, simulate_static_poses

    static = out / "static_poses.bag"
    typer.echo(
        f"demo: simulating the IMU's accelerometer calibration (12 resting poses) -> {static}",
        err=True,
    )
    device_bias = WalkSimulator(walk).imu_model.accel_bias  # "the same device" as the walk
    tmp = out / ".partial_static_poses.bag"
    tmp.unlink(missing_ok=True)
    simulate_static_poses(
        tmp,
        StaticPosesConfig(
            seed=walk.seed + 1000,
            imu=ImuSimConfig(accel_bias_m_s2=tuple(float(v) for v in device_bias)),
        ),
    )
    os.replace(tmp, static)
    cal, _ = calibrate_accel_file(static, bias_path, source_prefix="vdga demo")
    typer.echo(
        f"demo: accelerometer bias {[round(float(v), 4) for v in cal.accel_bias_m_s2_]} m/s^2 -> "
        f"{bias_path} (= vdga calibrate-accel {static.name} -o {bias_path.name})",
        err=True,
    )


def _single(
    rec: Path,
    out: Path,
    mount: Path | None,
    cfg,
    gait_model: Path | None,
    as_json: bool,
    force: bool,
) -> None:
    from vdga._errors import InputError
    from vdga.io import open_recording, sidecar_mount_path
    from vdga.pipeline import RecordingTask, format_summary, process_recording, up_to_date
    from vdga.records import StreamKind

    task = RecordingTask(rec, out, mount, cfg, gait_model, force)
    mount_path = task.mount_path()
    if mount_path is None:
        with open_recording(rec, topics=cfg.topics) as r:
            has_depth = r.topics.get(cfg.topics.topic(StreamKind.DEPTH), (None, 0))[1] > 0
        if has_depth:
            side = sidecar_mount_path(rec).name
            raise InputError(
                f"{rec}: has depth frames but no mount calibration: give --mount M.yaml "
                f"(or put it beside the recording as {side})"
            )
    if not force and up_to_date(task) is not None:
        typer.echo(f"{out}: up to date (use --force to reprocess)", err=True)
        summary = json.loads((out / "summary.json").read_text())
    else:
        bar = _Progress(rec.name, enabled=sys.stderr.isatty() and not as_json)
        try:
            res = process_recording(
                rec, out, mount=mount_path, config=cfg, gait_model=gait_model, progress=bar
            )
        finally:
            bar.end()
        summary = res.summary
    if as_json:
        typer.echo(json.dumps(summary, indent=2, default=str))
    else:
        typer.echo(format_summary(summary, out))


def _study(inputs: Path, out: Path, mount: Path | None, cfg, gait_model: Path | None, jobs: int,
           scheduler: str | None, as_json: bool, force: bool) -> None:  # fmt: skip
    from vdga.pipeline import format_study, process_study

    def on_row(done: int, total: int, row: dict) -> None:
        if as_json:
            return
        extra = f": {row['reason']}" if row.get("reason") else ""
        fps = (
            f" {row['frames_per_s']:.0f} frames/s"
            if isinstance(row.get("frames_per_s"), (int, float))
            else ""
        )
        typer.echo(f"[{done}/{total}] {row['recording']}: {row['status']}{fps}{extra}", err=True)

    res = process_study(
        inputs, out, mount=mount, config=cfg, gait_model=gait_model, jobs=jobs,
        scheduler=scheduler, force=force, on_row=on_row,
    )  # fmt: skip
    if as_json:
        rows = [{k: v for k, v in r.items() if k != "traceback"} for r in res.rows]
        typer.echo(
            json.dumps({"study_csv": str(res.study_csv), "rows": rows}, indent=2, default=str)
        )
    else:
        typer.echo(format_study(res.rows))
        typer.echo(f"study table: {res.study_csv}")
    if res.failed:
        typer.echo(
            f"vdga: {len(res.failed)} of {len(res.rows)} recordings failed (see study.csv)",
            err=True,
        )
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""

    @app.command(
        "process",
        help=(
            "Process a recording (or every recording of a folder): ground plane per depth frame, "
            "gait phase per IMU sample, summary, figures and a Rerun recording.\n\n"
            "Example: vdga process walk.bag --mount walk.mount.yaml --out out/walk\n\n"
            "Folder: vdga process study/ --out results/ --jobs 2  (one folder per recording, "
            "study.csv; recordings already done are skipped)"
        ),
    )
    def process(
        inputs: Path = typer.Argument(  # noqa: B008
            ..., help="Recording (.bag, .mcap, ROS2 bag folder) or a folder of recordings."
        ),
        out: Path = typer.Option(  # noqa: B008
            ..., "--out", "-o", help="Output folder (per recording: OUT/<name>/ for a folder)."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None,
            "--mount",
            "-m",
            help="Kalibr camchain-imucam.yaml (default: <stem>.mount.yaml beside each recording).",
        ),
        gait_model: Path | None = typer.Option(  # noqa: B008
            None,
            "--gait-model",
            help="Phase model from `vdga gait fit` (JSON); without it a model is trained on the walk's first part.",
        ),
        config: Path | None = typer.Option(  # noqa: B008
            None,
            "--config",
            "-c",
            help="YAML configuration (sections topics, ground, gait, pipeline).",
        ),
        jobs: int = typer.Option(1, "--jobs", "-j", help="Worker processes for a folder."),
        scheduler: str | None = typer.Option(
            None,
            "--scheduler",
            help="Dask scheduler address (tcp://host:8786); needs the 'cluster' extra.",
        ),
        fsr_threshold: str | None = typer.Option(
            None, "--fsr-threshold", help="Heel-strike threshold: volts, or 'auto'."
        ),
        topic: list[str] = typer.Option(  # noqa: B008
            [], "--topic", help="Topic remap kind=/name (repeatable), e.g. depth=/camera/depth."
        ),
        no_rrd: bool = typer.Option(False, "--no-rrd", help="Do not write recording.rrd."),
        accel_bias: Path | None = typer.Option(  # noqa: B008
            None,
            "--accel-bias",
            help="The IMU's accelerometer bias (YAML from `vdga calibrate-accel`): sharper "
            "world-frame floor tilt on straight walks.",
        ),
        force: bool = typer.Option(
            False, "--force", help="Reprocess even when the outputs are up to date."
        ),
        as_json: bool = typer.Option(
            False, "--json", help="Print summary.json (or the study rows) as JSON."
        ),
    ) -> None:
        from vdga._errors import InputError
        from vdga.pipeline import is_recording

        if not inputs.exists():
            raise InputError(f"{inputs}: no such file or folder")
        if mount is not None and not mount.is_file():
            raise InputError(f"{mount}: no such mount file")
        if gait_model is not None and not gait_model.is_file():
            raise InputError(f"{gait_model}: no such model file")
        from vdga.cli._paths import check_output_dir

        # Before any work: a batch found its unwritable folder only after every recording.
        check_output_dir(out, inputs, mount, gait_model, what="outputs")
        cfg = _config(config, topic, fsr_threshold, no_rrd, accel_bias)
        if is_recording(inputs) and not scheduler:
            _single(inputs, out, mount, cfg, gait_model, as_json, force)
        else:
            _study(inputs, out, mount, cfg, gait_model, jobs, scheduler, as_json, force)

    @app.command(
        "demo",
        help=(
            "Simulate a short hallway walk and process it: the main job on the built-in default.\n\n"
            "Example: vdga demo --out demo_out"
        ),
    )
    def demo(
        out: Path = typer.Option(  # noqa: B008
            Path("demo_out"), "--out", "-o", help="Folder for the recording and the outputs."
        ),
        duration_s: float = typer.Option(
            30.0, "--duration", help="Seconds of walking to simulate."
        ),
        seed: int = typer.Option(1, "--seed", help="Random seed of the simulated walk."),
        no_rrd: bool = typer.Option(False, "--no-rrd", help="Do not write recording.rrd."),
        as_json: bool = typer.Option(False, "--json", help="Print summary.json as JSON."),
    ) -> None:
        import os

        from vdga.cli._paths import check_output_dir
        from vdga.sim import WalkConfig, simulate_walk

        check_output_dir(out, what="demo's recording and outputs")
        out.mkdir(parents=True, exist_ok=True)
        bag = out / "hallway_walk.bag"
        mount = out / "hallway_walk.mount.yaml"
        bias = out / "accel_bias.yaml"
        walk = WalkConfig(terrain="hallway", duration_s=duration_s, seed=seed)
        # The cached walk and its device calibration are reused only for the same walk
        # parameters: demo.json holds the WalkConfig they were simulated from (compared as
        # text: a NaN field would never compare equal as a number).
        stamp = out / "demo.json"
        key = json.dumps({"walk": walk.to_dict()}, sort_keys=True)
        try:
            same = stamp.read_text(encoding="utf-8").strip() == key
        except OSError:
            same = False
        if not (same and bag.exists() and mount.exists()):
            # Forget the old walk first: an interrupted run leaves no stamp (or no bias) that
            # the next run could pair with another walk.
            stamp.unlink(missing_ok=True)
            bias.unlink(missing_ok=True)
            typer.echo(f"demo: simulating {duration_s:g} s of hallway walking -> {bag}", err=True)
            # Simulate under a temporary name: an interrupted demo never leaves a half bag
            # that the next run would take as the recording.
            tmp = out / ".partial_hallway_walk.bag"
            tmp_mount = out / ".partial_hallway_walk.mount.yaml"
            for p in (tmp, tmp_mount):
                p.unlink(missing_ok=True)
            simulate_walk(tmp, config=walk)
            os.replace(tmp_mount, mount)
            os.replace(tmp, bag)
            stamp_tmp = out / ".partial_demo.json"
            stamp_tmp.write_text(key + "\n", encoding="utf-8")
            os.replace(stamp_tmp, stamp)
        if not bias.exists():
            _demo_accel_calibration(out, bias, walk)
        cfg = _config(None, [], None, no_rrd, bias)
        _single(bag, out / "results", mount, cfg, None, as_json, force=False)

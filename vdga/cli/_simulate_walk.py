"""`vdga simulate walk` command."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to the given Typer app (the `simulate` sub-app)."""

    @app.command("walk")
    def walk(
        out: Path = typer.Option(  # noqa: B008
            ...,
            "-o",
            "--out",
            help="Output recording (.bag, .mcap or a ROS2 folder); must not exist.",
        ),
        terrain: str | None = typer.Option(
            None,
            "--terrain",
            help="level | ramp:<deg> | stairs | clutter | hallway (default: level).",
        ),
        duration: float | None = typer.Option(
            None, "--duration", help="Seconds (default 60; hallway: one lap each way)."
        ),
        seed: int | None = typer.Option(
            None, "--seed", help="Seed of every random choice (default 1)."
        ),
        cadence_hz: float | None = typer.Option(
            None, "--cadence-hz", help="Mean stride frequency, gait cycles/s (default 1.02)."
        ),
        cadence_sd: float | None = typer.Option(
            None, "--cadence-sd", help="SD of the smoothly varying stride frequency (default 0.11)."
        ),
        stop_every: float | None = typer.Option(
            None,
            "--stop-every",
            help="Stop after every S seconds of walking (stand in mid-stance; default: never).",
        ),
        stop_duration: float | None = typer.Option(
            None, "--stop-duration", help="Seconds each stop stands still (default 2)."
        ),
        accel_bias: str | None = typer.Option(
            None,
            "--accel-bias",
            metavar="BX,BY,BZ",
            help="Fix the accelerometer bias, m/s^2, frame S (default: drawn from the seed); "
            "the same value as a `vdga simulate static` recording makes them one device.",
        ),
        subject: int | None = typer.Option(
            None,
            "--subject",
            min=0,
            help="Simulate person N of the simulated population (their gait, shank, how "
            "they wear the unit, their IMU, FSR and depth noise; docs/sim.md).",
        ),
        population_seed: int | None = typer.Option(
            None, "--population-seed", min=0, help="Which population (with --subject; default 0)."
        ),
        donning: int | None = typer.Option(
            None,
            "--donning",
            min=0,
            help="The K-th time the person puts the unit on (with --subject; default 0): "
            "+-10 deg roll/pitch/yaw on the shank; the written mount (T_cam_imu) is unchanged.",
        ),
        group: str | None = typer.Option(
            None,
            "--group",
            help="young | elderly: force the person's group (with --subject; default: drawn).",
        ),
        no_depth: bool = typer.Option(
            False,
            "--no-depth",
            help="Skip rendering /depth and /intensity (IMU, FSR, /cam_info and truth only: fast).",
        ),
        config: Path | None = typer.Option(  # noqa: B008
            None, "--config", help="YAML file of WalkConfig fields (options above override it)."
        ),
        json_out: bool = typer.Option(
            False, "--json", help="Print what was written as one JSON object."
        ),
        print_config: bool = typer.Option(
            False,
            "--print-config",
            help="Print the effective WalkConfig as YAML and exit (a --config template).",
        ),
    ) -> None:
        """Simulate a walk of the shank-worn unit with ground truth (same bag format as the device).

        Writes /depth (224x171, 45 fps ToF with noise), /intensity, /cam_info, /imu (100 Hz),
        /heel_pressure (FSR volts), the /truth/... topics, and the true mount beside the
        recording as <stem>.mount.yaml (Kalibr camchain-imucam). Deterministic by seed.

        Example: vdga simulate walk -o walk.bag --terrain ramp:6 --duration 30 --seed 2

        Example (person 7 of population 0, second donning, no depth):
        vdga simulate walk -o p7.bag --subject 7 --donning 1 --no-depth

        Example (10 s with a 2 s stop after every 3 s of walking):
        vdga simulate walk -o stops.bag --duration 10 --stop-every 3 --stop-duration 2
        """
        from vdga._errors import InputError
        from vdga.cli._paths import check_output
        from vdga.sim import WalkConfig, draw_subject, simulate_walk, subject_walk_config

        cfg = WalkConfig.from_yaml(config) if config is not None else WalkConfig()
        person = None
        if subject is None:
            given = [
                name
                for name, v in (
                    ("--population-seed", population_seed),
                    ("--donning", donning),
                    ("--group", group),
                )
                if v is not None
            ]
            if given:
                raise InputError(f"{', '.join(given)} need(s) --subject N (a simulated person)")
        else:
            if group is not None and group not in ("young", "elderly"):
                raise InputError(f"--group must be young or elderly, got {group!r}")
            person = draw_subject(subject, population_seed=population_seed or 0, group=group)
            walk_terrain = terrain if terrain is not None else cfg.terrain
            walk_duration = duration if duration is not None else cfg.duration_s
            if terrain == "hallway" and duration is None:
                walk_duration = None
            # The person replaces the gait, mount, IMU, FSR and depth fields of the base
            # config; --seed (else one derived from the person and donning) seeds the walk.
            cfg = subject_walk_config(
                person,
                donning=donning or 0,
                duration_s=walk_duration,
                terrain=walk_terrain,
                seed=seed,
                base=cfg,
            )
        top: dict = {}
        if terrain is not None:
            top["terrain"] = terrain
            if terrain == "hallway" and duration is None:
                top["duration_s"] = None
        if duration is not None:
            top["duration_s"] = duration
        if seed is not None:
            top["seed"] = seed
        gait: dict = {}
        if cadence_hz is not None:
            gait["cadence_hz"] = cadence_hz
        if cadence_sd is not None:
            gait["cadence_sd_hz"] = cadence_sd
        if stop_every is not None:
            gait["stop_every_s"] = stop_every
        if stop_duration is not None:
            gait["stop_duration_s"] = stop_duration
        if gait:
            top["gait"] = dataclasses.replace(cfg.gait, **gait)
        if accel_bias is not None:
            from vdga.cli._simulate_static import parse_vector3

            bias = parse_vector3(accel_bias, "--accel-bias")
            top["imu"] = dataclasses.replace(cfg.imu, accel_bias_m_s2=bias)
        cfg = cfg.replace(**top)
        if print_config:
            import yaml

            typer.echo(yaml.safe_dump({"walk": cfg.to_dict()}, sort_keys=False).rstrip())
            return
        check_output(out, config, what="recording", exist_ok=False)
        show = sys.stderr.isatty() and not json_out

        def progress(done: int, total: int) -> None:
            if show:
                bar = "#" * int(30 * done / total)
                sys.stderr.write(f"\rsimulating [{bar:<30}] {done}/{total} windows")
                sys.stderr.flush()

        res = simulate_walk(out, cfg, progress=progress, render_depth=not no_depth)
        if show:
            sys.stderr.write("\r\033[K")
        info = {
            "path": str(res.path),
            "mount_path": str(res.mount_path),
            "terrain": cfg.terrain,
            "seed": cfg.seed,
            "duration_s": res.duration_s,
            "depth_frames": res.n_depth,
            "imu_samples": res.n_imu,
            "heel_strikes": res.n_heel_strikes,
            "timeshift_cam_imu_s": res.mount.timeshift_cam_imu_s,
        }
        if person is not None:
            info.update(
                subject=person.subject,
                population_seed=person.population_seed,
                group=person.group,
                donning=donning or 0,
                donning_rpy_deg=list(cfg.mount.donning_rpy_deg),
            )
        if json_out:
            typer.echo(json.dumps(info))
        else:
            who = (
                ""
                if person is None
                else f"person {person.subject} ({person.group}, population "
                f"{person.population_seed}, donning {donning or 0}): "
            )
            typer.echo(
                f"wrote {who}{res.path} ({res.duration_s:.1f} s, {res.n_depth} depth frames, "
                f"{res.n_imu} IMU samples, {res.n_heel_strikes} heel strikes) and {res.mount_path}"
            )

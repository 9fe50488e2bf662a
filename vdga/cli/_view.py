"""`vdga view` and `vdga live`: process and show a recording or a live stream in Rerun."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

_SAVE_HELP = "Also write the Rerun recording to this .rrd file (works without a display)."
_SERVE_HELP = "Serve Rerun's web viewer from this process (open the printed address)."
_RATE_HELP = (
    "Log the 3-D views (images, cloud, plane patch, camera pose) at most this often (Hz of "
    "sensor time; 0 = every frame). All time series are always complete."
)
_CONNECT_HELP = "Send to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy."


def _status(msg: str) -> None:
    typer.echo(msg, err=True)


def _open_stream(saving: _Saving, serve: bool, connect: str | None, name: str, fallback: Path):
    """A recording stream to the requested sinks; the native viewer by default.

    Where no viewer can run and nothing else was asked for, the recording goes to
    ``fallback`` rather than nowhere (a missing viewer is a warning, not a failure).
    """
    from vdga.viz import open_recording_stream

    save = saving.tmp
    spawn = not (serve or connect)
    rec, setup = open_recording_stream(
        save=save, spawn=spawn, serve=serve, connect=connect, recording_name=name
    )
    if save is None:  # with --save, a viewer that cannot start is expected (headless runs)
        for w in setup.warnings:
            _status(f"vdga: warning: {w}")
    if not setup.has_sink:
        rec.disconnect()
        _status(
            f"vdga: warning: no viewer; writing {fallback} instead (open it with `rerun {fallback}`)"
        )
        rec, setup = open_recording_stream(save=saving.fallback(fallback), recording_name=name)
    if setup.served_url:
        _status(f"web viewer: {setup.served_url}")
    return rec, setup


def _progress(show: bool):
    def report(stats) -> None:
        if show and stats.frames_processed:
            lat = stats.latency_ms_median
            sys.stderr.write(
                f"\r{stats.frames_processed} frames processed, {stats.frames_dropped} dropped, "
                f"latency {lat:.0f} ms (median)   "
            )
            sys.stderr.flush()

    return report


class _Saving:
    """Where the stream writes ``--save`` (or the no-viewer fallback file): a temporary name
    beside it, moved onto it only once the run completed (leaving the ``with`` block). A run
    that fails (a bad frame encoding, a size mismatch) or is interrupted leaves an older file
    as it was and no partial file."""

    def __init__(self, save: Path | None) -> None:
        import contextlib

        self.final = save
        self.tmp: Path | None = None
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> _Saving:
        self._stack.__enter__()
        if self.final is not None:
            self.tmp = self._stack.enter_context(_atomic(self.final))
        return self

    def fallback(self, path: Path) -> Path:
        from vdga.cli._paths import check_writable

        # Chosen mid-run (no viewer could start): the folder is checked before the stream
        # opens, or an unwritable working folder ends in the recorder's own traceback.
        check_writable(
            path.parent, path, option="no viewer, so", what="Rerun recording (pass --save PATH)"
        )
        self.final = path
        self.tmp = self._stack.enter_context(_atomic(path))
        return self.tmp

    def __exit__(self, *exc: object):
        return self._stack.__exit__(*exc)


def _atomic(path: Path):
    from vdga.cli._paths import atomic_output

    return atomic_output(path)


def _finish(stats, setup, rec, json_out: bool, show: bool, serve: bool,
            save: Path | None = None) -> None:  # fmt: skip
    from vdga.viz import read_rrd_summary

    if show:
        sys.stderr.write("\r\033[K")
    rec.flush()
    out = stats.as_dict()
    saved = save if save is not None and setup.saved_to else setup.saved_to
    out["saved_to"] = str(saved) if saved else None
    out["viewer_spawned"] = setup.spawned
    out["served_url"] = setup.served_url
    out["warnings"] = list(setup.warnings)
    if not serve:
        rec.disconnect()  # completes the file (footer) so it can be read back
    if setup.saved_to and not serve:
        s = read_rrd_summary(setup.saved_to)
        out["rrd_entities"] = len(s.entities)
    if json_out:
        typer.echo(json.dumps(out, indent=2))
    else:
        # Timing only when a frame was processed (medians of nothing printed "nan ms").
        timing = (
            f"; median {stats.process_ms_median:.1f} ms/frame, latency median "
            f"{stats.latency_ms_median:.0f} ms, max {stats.latency_ms_max:.0f} ms"
            if stats.frames_processed
            else ("" if stats.frames_read else " (no depth frames: IMU and FSR only)")
        )
        typer.echo(
            f"{stats.frames_processed}/{stats.frames_read} frames processed "
            f"({stats.frames_dropped} dropped), ground ok {stats.frames_ok}, "
            f"no plane {stats.frames_no_plane}, invalid {stats.frames_invalid}{timing}"
        )
        for s in stats.skipped:
            typer.echo(f"  skipped: {s}")
        if saved:
            typer.echo(f"wrote {saved}")
    if serve:
        import time

        _status("serving the web viewer; Ctrl-C to stop")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        rec.disconnect()


def _show_rrd(path: Path, json_out: bool) -> None:
    """``vdga view FILE.rrd``: open a saved recording, or summarise it without a display."""
    import subprocess

    from vdga.viz import find_viewer, has_display, read_rrd_summary

    s = read_rrd_summary(path)
    exe = find_viewer()
    if has_display() and exe and not json_out:
        subprocess.Popen([exe, str(path)])  # the viewer outlives this command
        typer.echo(f"opened {path} in the Rerun viewer")
        return
    if not json_out:
        _status("vdga: warning: no display or viewer here; summary of the file instead")
    rows = dict(sorted(s.rows.items()))
    if json_out:
        typer.echo(json.dumps({"path": str(path), "recording_id": s.recording_id,
                               "rows": rows, "static": sorted(s.static)}, indent=2))  # fmt: skip
    else:
        typer.echo(f"{path}: recording {s.recording_id}, {len(s.entities)} entities")
        for ent, n in rows.items():
            typer.echo(f"  {ent:40s} {n:8d}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""

    @app.command("view")
    def view(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Recording (.bag, ROS2 folder, .mcap), or a saved .rrd to open."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None,
            "--mount",
            help="Kalibr camchain-imucam.yaml (default: <stem>.mount.yaml beside REC).",
        ),
        save: Path | None = typer.Option(None, "--save", help=_SAVE_HELP),  # noqa: B008
        serve: bool = typer.Option(False, "--serve", help=_SERVE_HELP),
        connect: str | None = typer.Option(None, "--connect", help=_CONNECT_HELP),
        ground: bool = typer.Option(
            True, "--ground/--raw", help="Fit the ground per frame, or show raw streams only."
        ),
        image_every: int = typer.Option(
            1, "--image-every", min=1, help="Log every n-th depth/intensity image."
        ),
        max_rate: float = typer.Option(5.0, "--max-rate", min=0.0, help=_RATE_HELP),
        json_out: bool = typer.Option(False, "--json", help="Print the run's counts as JSON."),
    ) -> None:
        """Process a recording and show it in Rerun: depth, cloud with fitted ground, IMU, FSR, phase.

        Spawns the native viewer where a display exists (viewing and --save at once); without
        one, --save writes the .rrd to open elsewhere, --serve serves the web viewer. Every
        frame is processed (lossless); see `vdga live` for bounded-latency streaming.

        Example: vdga view walk.bag --save walk.rrd
        """
        from vdga.pipeline import BagSource, run_stream
        from vdga.viz import RerunVisualizer

        if rec.suffix == ".rrd":
            _show_rrd(rec, json_out)
            return
        if save is not None:
            from vdga.cli._paths import check_output
            from vdga.io import sidecar_mount_path

            side = sidecar_mount_path(rec) if mount is None else None
            check_output(save, rec, mount, side, option="--save", what="Rerun recording (.rrd)")
        show = sys.stderr.isatty() and not json_out
        with _Saving(save) as saving, BagSource(rec, mount=mount, preload_series=True) as source:
            stream, setup = _open_stream(saving, serve, connect, source.name,
                                         Path.cwd() / f"{rec.stem}.rrd")  # fmt: skip
            try:
                viz = RerunVisualizer(
                    stream, image_every=image_every, max_visual_rate_hz=max_rate or None
                )
                stats = run_stream(source, viz, ground=ground, progress=_progress(show))
                viz.close()
            except BaseException:
                stream.disconnect()  # close the temporary file before it is removed
                raise
            _finish(stats, setup, stream, json_out, show, serve, saving.final)

    @app.command("live")
    def live(
        source: str = typer.Option(
            ..., "--source", help="bag:REC (a recording played back), sim[:TERRAIN] or realsense."
        ),
        mount: Path | None = typer.Option(None, "--mount", help="Kalibr camchain-imucam.yaml."),  # noqa: B008
        realtime: bool = typer.Option(
            False,
            "--realtime",
            help="Play a recording/simulation at its recorded rate (frames drop when processing falls behind).",
        ),
        speed: float = typer.Option(
            1.0, "--speed", min=0.01, help="Playback speed with --realtime."
        ),
        queue: int = typer.Option(
            2, "--queue", min=1, help="Frame-queue size: at most this many frames wait."
        ),
        duration: float = typer.Option(
            10.0, "--duration", min=0.5, help="Length of a sim source, s."
        ),
        max_frames: int | None = typer.Option(
            None, "--max-frames", min=1, help="Stop after this many frames."
        ),
        save: Path | None = typer.Option(None, "--save", help=_SAVE_HELP),  # noqa: B008
        serve: bool = typer.Option(False, "--serve", help=_SERVE_HELP),
        connect: str | None = typer.Option(None, "--connect", help=_CONNECT_HELP),
        image_every: int = typer.Option(
            1, "--image-every", min=1, help="Log every n-th depth/intensity image."
        ),
        max_rate: float = typer.Option(5.0, "--max-rate", min=0.0, help=_RATE_HELP),
        json_out: bool = typer.Option(
            False, "--json", help="Print frame, drop and latency counts as JSON."
        ),
    ) -> None:
        """Streaming processing with bounded latency, shown in Rerun as it happens.

        A reader thread feeds depth frames into a bounded queue; with --realtime (and always
        for a camera) the oldest waiting frame is dropped, and counted, when processing falls
        behind, so latency stays bounded. Without --realtime a recording is read as fast as
        processing allows, nothing dropped.

        Example: vdga live --source sim:hallway --realtime --save live.rrd --json
        """
        from vdga.pipeline import parse_source, run_stream
        from vdga.viz import RerunVisualizer

        if save is not None:
            from vdga.cli._paths import check_output

            kind, _, arg = source.partition(":")
            played = Path(arg) if kind == "bag" and arg else None
            check_output(save, played, mount, option="--save", what="Rerun recording (.rrd)")
        kw = {"mount": mount, "duration_s": duration}
        if mount is not None:
            from vdga.io import read_mount

            kw["mount"] = read_mount(mount)
        src = parse_source(source, **kw)
        camera_live = source.startswith("realsense")
        show = sys.stderr.isatty() and not json_out
        with _Saving(save) as saving, src:
            stream, setup = _open_stream(saving, serve, connect, src.name, Path.cwd() / "live.rrd")
            try:
                viz = RerunVisualizer(
                    stream, image_every=image_every, max_visual_rate_hz=max_rate or None
                )
                stats = run_stream(
                    src, viz,
                    realtime=realtime and not camera_live,
                    drop=realtime or camera_live,
                    queue_frames=queue, max_frames=max_frames, speed=speed,
                    progress=_progress(show),
                )  # fmt: skip
                viz.close()
            except BaseException:
                stream.disconnect()  # close the temporary file before it is removed
                raise
            _finish(stats, setup, stream, json_out, show, serve, saving.final)

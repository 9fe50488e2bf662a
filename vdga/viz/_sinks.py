"""Where a recording goes: a file, a spawned viewer, a served web viewer, a remote viewer.

The library's visualiser only ever takes a ``RecordingStream``; this module is the one place
that makes such a stream and chooses its sinks, for the CLI and for scripts.
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

from vdga._errors import InputError
from vdga._log import logger
from vdga.viz._layout import APPLICATION_ID

__all__ = ["ViewerSetup", "find_viewer", "has_display", "open_recording_stream"]

_DEFAULT_GRPC_PORT = 9876


def has_display() -> bool:
    """Whether a native viewer window can open here (an X11/Wayland display, or not Linux)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def find_viewer(executable_name: str = "rerun") -> str | None:
    """Path of the Rerun viewer executable, or None.

    Looks on PATH, then beside the running interpreter: the rerun-sdk wheel installs the
    viewer into the virtual environment's ``bin``, which is not on PATH when the venv's
    ``vdga`` is run without activating it.
    """
    found = shutil.which(executable_name)
    if found:
        return found
    beside = Path(sys.executable).with_name(executable_name)
    return str(beside) if beside.exists() else None


@dataclass
class ViewerSetup:
    """What :func:`open_recording_stream` did.

    Attributes
    ----------
    saved_to : Path or None
        The ``.rrd`` being written.
    spawned : bool
        A native viewer was started and receives the stream.
    served_url : str or None
        Web-viewer address (``--serve``), to open in a browser.
    connected_to : str or None
        gRPC address of a remote viewer the stream goes to.
    warnings : list of str
        Why a requested viewer is not there (no display, no executable...).
    """

    saved_to: Path | None = None
    spawned: bool = False
    served_url: str | None = None
    connected_to: str | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def has_sink(self) -> bool:
        return bool(self.saved_to or self.spawned or self.served_url or self.connected_to)


def open_recording_stream(
    *,
    save: str | os.PathLike[str] | None = None,
    spawn: bool = False,
    serve: bool = False,
    connect: str | None = None,
    recording_name: str | None = None,
    recording_id: str | None = None,
    web_port: int | None = None,
    grpc_port: int = _DEFAULT_GRPC_PORT,
    executable_name: str = "rerun",
) -> tuple[rr.RecordingStream, ViewerSetup]:
    """A new recording stream, sent to the requested sinks at once.

    Saving and viewing combine (``rr.set_sinks``): the file gets everything the viewer gets.
    A viewer that cannot start (no display, no executable) is a warning in the returned
    setup and the log, never an error: the file is still written.

    Parameters
    ----------
    save : path, optional
        Write a ``.rrd`` file here (its folder is created).
    spawn : bool
        Start the native viewer (skipped with a warning where there is no display).
    serve : bool
        Serve the web viewer and a gRPC server from this process (open ``served_url``).
    connect : str, optional
        Send to a running viewer, e.g. ``rerun+http://127.0.0.1:9876/proxy``.
    recording_name : str, optional
        Name shown in the viewer (the recording's file name, say).
    recording_id : str, optional
        Fixed id (default: random), so that several streams can go to one recording.

    Returns
    -------
    (rerun.RecordingStream, ViewerSetup)
    """
    setup = ViewerSetup()
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    if recording_name:
        rec.send_recording_name(recording_name)
    sinks: list[object] = []
    if save is not None:
        path = Path(save)
        if path.suffix != ".rrd":
            raise InputError(f"--save needs a .rrd file name, got {path}")
        path.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(path)))
        setup.saved_to = path
    if spawn:
        exe = find_viewer(executable_name)
        if not has_display():
            setup.warnings.append(
                "no display here: not starting the Rerun viewer (use --save FILE.rrd or --serve)"
            )
        elif exe is None:
            setup.warnings.append(
                f"Rerun viewer executable '{executable_name}' not found (it ships with "
                "rerun-sdk: pip install rerun-sdk==0.41.0); not viewing"
            )
        else:
            try:
                rr.spawn(port=grpc_port, connect=False, executable_path=exe, recording=rec)
            except RuntimeError as exc:  # the viewer failed to start: warn, keep the file
                setup.warnings.append(f"could not start the Rerun viewer: {exc}".splitlines()[0])
            else:
                sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{grpc_port}/proxy"))
                setup.spawned = True
    if connect:
        sinks.append(rr.GrpcSink(connect))
        setup.connected_to = connect
    if serve:
        sinks.append(rr.GrpcServerSink(port=grpc_port))
        grpc_url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    for msg in setup.warnings:
        logger.warning(msg)
    # With no sink at all the stream would buffer everything in memory; an empty sink list
    # discards instead (a processing run without a viewer still works).
    # The layout goes with the data (RerunVisualizer sends it), not as the sinks' default.
    rec.set_sinks(*sinks)
    if serve:
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=grpc_url)
        port = web_port or 9090
        setup.served_url = f"http://127.0.0.1:{port}/?url={grpc_url}"
    return rec, setup

"""The ``vdga`` command.

Thin on purpose: each subcommand lives in its own module under ``vdga.cli`` and imports the
heavy libraries (Open3D, scikit-learn, Rerun) inside the command function, so that
``vdga --help`` and ``vdga info`` start fast. Only this layer chooses exit codes: a
:class:`vdga.VdgaError` becomes one line on stderr and exit status 1.
"""

from __future__ import annotations

import sys

import typer

from vdga._errors import VdgaError

__all__ = ["DISSERTATION", "app", "load_walk", "main", "map_recording"]

#: Names of the subcommands' modules that tools use, imported when first used (PEP 562).
_LAZY = {
    "DISSERTATION": "vdga.cli._gait",
    "load_walk": "vdga.cli._gait",
    "map_recording": "vdga.cli._map",
}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'vdga.cli' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value

app = typer.Typer(
    name="vdga",
    help="Perception for a shank-worn depth camera + IMU + heel FSR (ground plane, gait phase, "
    "camera-IMU calibration, Rerun views).\n\nExample: vdga simulate walk -o walk.bag && vdga info walk.bag",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,
)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", help="Print the version and exit."),
) -> None:
    if version:
        from vdga import __version__

        typer.echo(f"vdga {__version__}")
        raise typer.Exit()


def _register() -> None:
    # Explicit list: each module adds its commands to ``app``.
    from vdga.cli import (
        _bench,
        _calibrate,
        _convert,
        _gait,
        _ground,
        _impedance,
        _info,
        _map,
        _process,
        _simulate,
        _view,
    )

    for mod in (_info, _simulate, _process, _ground, _gait, _calibrate, _view, _bench, _impedance, _map, _convert):
        mod.register(app)


_register()


def _interrupted() -> None:
    # Under `python -m vdga`, CPython ends the process by SIGINT (status -2, not 130) when a
    # KeyboardInterrupt ever left a string exec/eval, even one handled afterwards (Ctrl-C
    # landing in a lazy import that builds a dataclass): Py_RunMain checks a flag that every
    # string evaluation clears when it starts. Evaluating a constant clears it, so the
    # status is 130 either way (the `vdga` console script is not affected).
    eval("0")
    if sys.stderr.isatty():
        sys.stderr.write("\r\033[K")  # clear a progress bar's line: the message stands alone
    typer.echo("vdga: interrupted", err=True)
    sys.exit(130)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script; maps known errors to one line and exit 1.

    Ctrl-C (SIGINT) prints ``vdga: interrupted`` and exits 130. Typer turns a
    KeyboardInterrupt into a silent ``Exit(130)`` before it reaches this function, so the
    SIGINT handler records that the interrupt happened (and then raises KeyboardInterrupt as
    Python's own handler does: every ``except KeyboardInterrupt`` cleanup still runs).
    """
    import signal
    import threading

    seen: list[int] = []

    def on_sigint(signum, frame):
        seen.append(signum)
        signal.default_int_handler(signum, frame)

    # Only over Python's own handler (a shell may start us with SIGINT ignored, `cmd &`), and
    # only from the main thread (signal handlers can be set nowhere else).
    own = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )
    if own:
        signal.signal(signal.SIGINT, on_sigint)
    try:
        app(args=argv, prog_name="vdga")
    except VdgaError as exc:
        typer.echo(f"vdga: error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        _interrupted()
    except OSError as exc:
        # The outputs are checked before any work (vdga.cli._paths); this is what the system
        # can still refuse during it (a full disk, a folder made read-only meanwhile): one
        # line naming the file. Other OSErrors are bugs and keep their traceback.
        import errno

        disk = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM}
        if exc.errno not in disk:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        fix = (
            "free space or choose another output path"
            if exc.errno in (errno.ENOSPC, errno.EDQUOT)
            else "choose a writable output path"
        )
        typer.echo(f"vdga: error: {where}{exc.strerror or exc} ({fix})", err=True)
        sys.exit(1)
    except SystemExit as exc:
        if seen and exc.code == 130:
            _interrupted()
        raise
    finally:
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)

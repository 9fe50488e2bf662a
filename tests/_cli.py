"""Running the ``vdga`` command line inside a test."""

from __future__ import annotations

from vdga.cli import main


def run_cli(argv, capsys) -> tuple[int, str, str]:
    """``vdga *argv`` in-process: exit code (0 for success), stdout, stderr."""
    code = 0
    try:
        main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err

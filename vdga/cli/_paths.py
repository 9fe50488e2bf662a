"""Output paths of the commands that write one file: checked before any work, written atomically.

Every command that takes a single output file (``-o/--out``, ``--save``, ``--trajectory``)
calls :func:`check_output` before it reads anything, so that a typo such as
``vdga calibrate-accel s.bag -o s.bag`` is one line and exit 1 instead of a recording replaced
by a YAML, and a missing folder is one line instead of a traceback after minutes of work.
Missing folders are refused, not created: a single file is cheap to re-run, and a silently
created ``/data/resutls/`` hides the typo. :func:`atomic_output` then writes through a
temporary name in the same folder, so a crash or Ctrl-C never leaves half a file under the
final name (and never destroys an older good one).
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_output", "check_output", "check_output_dir", "check_writable"]


def _same(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def check_output(
    out: Path,
    *inputs: Path | None,
    what: str,
    option: str = "--out",
    exist_ok: bool = True,
) -> Path:
    """Refuse an output path that would destroy an input or cannot be written.

    Parameters
    ----------
    out : Path
        The output file.
    *inputs : Path or None
        Every file or folder the command reads (None entries are skipped).
    what : str
        What the output is, for the message ("accelerometer-bias YAML", "ground CSV").
    option : str
        The option that named it, for the message.
    exist_ok : bool
        False for commands that never overwrite (the simulators): an existing ``out`` is
        refused too.

    Returns
    -------
    Path
        ``out``, unchanged.

    Raises
    ------
    InputError
        One line naming ``out`` and what was expected: ``out`` is one of the inputs (same
        file, through links too) or inside an input folder (a ROS2 bag), is a folder, already
        exists (``exist_ok=False``), or its parent folder does not exist.
    """
    from vdga._errors import InputError

    out = Path(out)
    for inp in inputs:
        if inp is None:
            continue
        inp = Path(inp)
        if _same(out, inp):
            raise InputError(
                f"{option} {out} is the input {inp}: choose another path for the {what}"
            )
        if inp.is_dir() and out.resolve().is_relative_to(inp.resolve()):
            raise InputError(
                f"{option} {out} is inside the input folder {inp}: choose a path outside it "
                f"for the {what}"
            )
    if not exist_ok and (out.exists() or out.is_symlink()):
        raise InputError(f"{out} exists; choose a new output path")
    if out.is_dir():
        raise InputError(f"{option} {out} is a folder: expected a file path for the {what}")
    parent = out.parent
    if not parent.is_dir():
        raise InputError(
            f"{option} {out}: folder {parent} does not exist (create it first, or choose "
            f"another path for the {what})"
        )
    check_writable(parent, out, option=option, what=what)
    return out


def check_writable(folder: Path, out: Path, *, option: str, what: str) -> None:
    """Refuse a folder that a file cannot be created in, before any work is done.

    The test is a real one (create and remove a hidden file): permission bits say nothing
    for root, and neither they nor :func:`os.access` see every reason (a read-only mount,
    sysfs, a full quota...).

    Raises
    ------
    InputError
        One line naming ``out``, ``folder`` and the system's reason.
    """
    from vdga._errors import InputError

    probe = Path(folder) / f".vdga-write-test-{uuid.uuid4().hex[:8]}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as exc:
        raise InputError(
            f"{option} {out}: cannot write in folder {folder} ({exc.strerror or exc}): "
            f"choose a writable path for the {what}"
        ) from None
    os.close(fd)
    probe.unlink(missing_ok=True)


def check_output_dir(out: Path, *inputs: Path | None, what: str, option: str = "--out") -> Path:
    """Refuse an output folder that would overwrite an input or cannot be created/written.

    Missing folders are fine (the command creates them with their parents); the nearest
    existing ancestor must then be a writable folder.

    Raises
    ------
    InputError
        One line naming ``out``: it is an input, lies inside an input folder, is an
        existing file, lies under a file, or its folder cannot be written in.
    """
    from vdga._errors import InputError

    out = Path(out)
    for inp in inputs:
        if inp is None:
            continue
        inp = Path(inp)
        # (A folder of recordings may hold its own outputs: OUT/<name>/ beside them.)
        if not inp.is_dir() and _same(out, inp):
            raise InputError(
                f"{option} {out} is the input {inp}: choose another folder for the {what}"
            )
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} {out} is a file: expected a folder for the {what}")
    anc = out
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise InputError(
            f"{option} {out}: {anc} is a file, not a folder: choose another folder for the "
            f"{what}"
        )
    check_writable(anc, out, option=option, what=what)
    return out


@contextlib.contextmanager
def atomic_output(out: Path) -> Iterator[Path]:
    """A temporary path beside ``out`` to write to; moved onto ``out`` on success.

    The temporary name keeps ``out``'s suffix (writers such as Open3D choose the format by
    it). On an exception (Ctrl-C included) it is removed and ``out`` is left as it was.
    """
    out = Path(out)
    tmp = out.with_name(f".{out.stem}.{uuid.uuid4().hex[:8]}.partial{out.suffix}")
    try:
        yield tmp
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise

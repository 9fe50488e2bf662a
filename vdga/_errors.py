"""Exception hierarchy of vdga.

Only the CLI turns these into exit codes; library code raises them with a message that names
the file, the topic and what was expected, so that one line tells a user what is wrong.
"""

from __future__ import annotations

__all__ = [
    "CalibrationError",
    "ConfigError",
    "InputError",
    "RecordingError",
    "VdgaError",
    "yaml_problem",
]


class VdgaError(Exception):
    """Base class of every error vdga raises on purpose (users' mistakes, bad data)."""


class InputError(VdgaError, ValueError):
    """An argument or array given to an algorithm is unusable (wrong shape, unit, NaN...)."""


class ConfigError(VdgaError, ValueError):
    """A configuration file or value is invalid."""


class CalibrationError(VdgaError):
    """A calibration cannot be computed from the data given (no board, too few views...)."""


class RecordingError(VdgaError):
    """A recording cannot be read as expected.

    Parameters
    ----------
    path : str
        The recording (file or folder).
    message : str
        What is wrong and what was expected.
    topic : str, optional
        The topic concerned, when there is one.
    """

    def __init__(self, path: object, message: str, *, topic: str | None = None) -> None:
        self.path = str(path)
        self.topic = topic
        self.reason = message
        where = f"{self.path}" + (f" [{topic}]" if topic else "")
        super().__init__(f"{where}: {message}")


def yaml_problem(exc: BaseException) -> str:
    """A PyYAML error (or the RecursionError of a document nested thousands deep) as one
    short phrase, ``line L, column C: problem``; PyYAML's own text takes four lines, with
    the offending line and a caret."""
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    if mark is None:
        return str(problem)
    return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"

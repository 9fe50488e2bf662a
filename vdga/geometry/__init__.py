"""Frames, camera model, mount calibration, orientation helpers (plain data; no I/O).

Exports resolve lazily (PEP 562) so that ``import vdga`` (and so ``vdga --help``) does not pay
for scipy and scikit-learn before a command needs them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_EXPORTS = {
    "PinholeCamera": "vdga.geometry._camera",
    "CheckerboardTarget": "vdga.geometry._mount",
    "MountCalibration": "vdga.geometry._mount",
    "DEFAULT_MAX_EXTRAPOLATION_S": "vdga.geometry._interp",
    "DEFAULT_MAX_GAP_S": "vdga.geometry._interp",
    "camera_orientation": "vdga.geometry._interp",
    "camera_orientations": "vdga.geometry._interp",
    "interpolate_orientation": "vdga.geometry._interp",
    "TiltBiasCorrector": "vdga.geometry._tilt",
    "OrientationCorrection": "vdga.geometry._correction",
    "GyroOrientationSmoother": "vdga.geometry._smooth",
    "smooth_if_consistent": "vdga.geometry._smooth",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:  # for type checkers and IDEs only
    from vdga.geometry._camera import PinholeCamera  # noqa: F401
    from vdga.geometry._correction import OrientationCorrection  # noqa: F401
    from vdga.geometry._interp import (  # noqa: F401
        DEFAULT_MAX_EXTRAPOLATION_S,
        DEFAULT_MAX_GAP_S,
        camera_orientation,
        camera_orientations,
        interpolate_orientation,
    )
    from vdga.geometry._mount import CheckerboardTarget, MountCalibration  # noqa: F401
    from vdga.geometry._smooth import GyroOrientationSmoother, smooth_if_consistent  # noqa: F401
    from vdga.geometry._tilt import TiltBiasCorrector  # noqa: F401


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'vdga.geometry' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])

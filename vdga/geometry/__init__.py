"""Frames, camera model, mount calibration (plain data; no I/O)."""

from vdga.geometry._camera import PinholeCamera
from vdga.geometry._interp import camera_orientation, interpolate_orientation
from vdga.geometry._mount import CheckerboardTarget, MountCalibration
from vdga.geometry._tilt import TiltBiasCorrector

__all__ = [
    "CheckerboardTarget",
    "MountCalibration",
    "PinholeCamera",
    "TiltBiasCorrector",
    "camera_orientation",
    "interpolate_orientation",
]

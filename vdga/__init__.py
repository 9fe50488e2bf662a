"""vdga: perception for a shank-worn depth camera + IMU + heel FSR.

The top level stays light (no Open3D, scikit-learn or Rerun at import) so that the CLI starts
fast; subpackages (``vdga.io``, ``vdga.ground``, ``vdga.gait``, ``vdga.calib``, ``vdga.sim``,
``vdga.viz``, ``vdga.pipeline``) hold the work.
"""

from vdga._errors import CalibrationError, ConfigError, InputError, RecordingError, VdgaError
from vdga.geometry import CheckerboardTarget, MountCalibration, PinholeCamera
from vdga.records import (
    CameraInfo,
    DepthFrame,
    HeelPressureSample,
    ImuSample,
    IntensityFrame,
    StreamKind,
    TopicMap,
)

__version__ = "0.1.0"

__all__ = [
    "CalibrationError",
    "CameraInfo",
    "CheckerboardTarget",
    "ConfigError",
    "DepthFrame",
    "HeelPressureSample",
    "ImuSample",
    "InputError",
    "IntensityFrame",
    "MountCalibration",
    "PinholeCamera",
    "RecordingError",
    "StreamKind",
    "TopicMap",
    "VdgaError",
    "__version__",
]

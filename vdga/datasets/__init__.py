"""Loaders of the real public data sets vdga is measured on (``../shared/data``).

One loader per source, each returning vdga's types (arrays with units in their names, small
dataclasses) after checking the files against the source's README; a file that is missing or
not as described raises :class:`DatasetError` naming it. Nothing is unpickled (``np.load``
with ``allow_pickle=False``; ``.mat`` files through ``scipy.io.loadmat`` only). The
recordings among them (ipol foot IMU + steps, the alzuhiri ArUco-pose + IMU log, the RGB-D
frames) convert into vdga's bag format (:func:`convert_source`, ``vdga convert``).

This package is io-level: it may use :mod:`vdga.io`; algorithms never import it. Recipes:
``datasets/README.md``; how vdga does on each source: ``datasets/REAL.md``.
"""

from vdga.datasets._calib import (
    CamImuLog,
    CheckerboardImages,
    load_alzuhiri_camimu,
    load_bouguet_left,
)
from vdga.datasets._common import SOURCES, DatasetError, shared_data_dir, source_dir
from vdga.datasets._convert import (
    CONVERTIBLE,
    EVENT_HEEL_STRIKE_TOPIC,
    EVENT_TOE_OFF_TOPIC,
    convert_source,
    poses_sidecar_path,
    read_heel_strike_events,
)
from vdga.datasets._motion import (
    IPOL_TRIALS,
    REKLAB_RECORDS,
    AnkleRecord,
    GatkGait,
    IpolTrial,
    load_gatk_gait,
    load_ipol_gait,
    load_reklab_ankle,
)
from vdga.datasets._rgbd import RgbdFrames, load_slambook2_rgbd, load_tum_depth
from vdga.datasets._tum import read_tum_trajectory, write_tum_trajectory

__all__ = [
    "CONVERTIBLE",
    "EVENT_HEEL_STRIKE_TOPIC",
    "EVENT_TOE_OFF_TOPIC",
    "IPOL_TRIALS",
    "REKLAB_RECORDS",
    "SOURCES",
    "AnkleRecord",
    "CamImuLog",
    "CheckerboardImages",
    "DatasetError",
    "GatkGait",
    "IpolTrial",
    "RgbdFrames",
    "convert_source",
    "load_alzuhiri_camimu",
    "load_bouguet_left",
    "load_gatk_gait",
    "load_ipol_gait",
    "load_reklab_ankle",
    "load_slambook2_rgbd",
    "load_tum_depth",
    "poses_sidecar_path",
    "read_heel_strike_events",
    "read_tum_trajectory",
    "shared_data_dir",
    "source_dir",
    "write_tum_trajectory",
]

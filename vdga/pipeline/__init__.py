"""Streaming processing of recorded walks, batch over a study's recordings, reports.

``process_recording`` makes one recording's outputs (DESIGN.md "Processing outputs":
ground.csv, gait.csv, summary.json, recording.rrd, figures/, config.yaml) in one streaming pass;
``process_study`` does it for every recording of a folder (worker processes or a Dask cluster),
skipping those already up to date, and writes the study table ``study.csv``. ``GroundPass``
(``ground_table`` for a whole recording) is the ground pass every command shares.
"""

from vdga.pipeline._batch import (
    STUDY_COLUMNS,
    RecordingTask,
    StudyResult,
    find_recordings,
    is_recording,
    process_study,
    run_task,
)
from vdga.pipeline._config import PipelineConfig
from vdga.pipeline._ground_pass import (
    DEFAULT_MAX_EXTRAPOLATION_S,
    GroundPass,
    GroundRow,
    camera_orientations,
    ground_table,
    imu_orientation_series,
)
from vdga.pipeline._outputs import MARKER_NAME, OutputFolder, read_marker
from vdga.pipeline._process import ProcessResult, process_recording
from vdga.pipeline._report import format_study, format_summary

__all__ = [
    "DEFAULT_MAX_EXTRAPOLATION_S",
    "MARKER_NAME",
    "STUDY_COLUMNS",
    "GroundPass",
    "GroundRow",
    "OutputFolder",
    "PipelineConfig",
    "ProcessResult",
    "RecordingTask",
    "StudyResult",
    "camera_orientations",
    "find_recordings",
    "format_study",
    "format_summary",
    "ground_table",
    "imu_orientation_series",
    "is_recording",
    "process_recording",
    "process_study",
    "read_marker",
    "run_task",
]

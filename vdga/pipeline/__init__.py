"""Streaming processing of recorded walks, batch over a study's recordings, reports.

``process_recording`` makes one recording's outputs (DESIGN.md "Processing outputs":
ground.csv, gait.csv, summary.json, recording.rrd, figures/, config.yaml) in one streaming pass;
``process_study`` does it for every recording of a folder (worker processes or a Dask cluster),
skipping those already up to date, and writes the study table ``study.csv``.
``ground_table`` runs the ground pass every command shares (:class:`vdga.ground.GroundPass`)
over a whole recording.

A run is a :class:`StreamingPass` and then stages over time segments, each a :class:`Stage`
(``begin(ctx)``, ``segment(data)``, ``finish()`` -> its section of summary.json) seeing only
the frozen :class:`RunContext` (docs/pipeline.md). ``run_stream`` is the streaming engine of
``vdga view`` and ``vdga live`` (a :class:`Source` read on a thread, a bounded frame queue).
"""

from vdga.config import PipelineConfig
from vdga.pipeline._batch import (
    STUDY_COLUMNS,
    RecordingTask,
    StudyResult,
    find_recordings,
    is_recording,
    process_study,
    run_task,
    up_to_date,
)
from vdga.pipeline._bench import bench_stages, simulate_bench_recording
from vdga.pipeline._context import RunContext, RunReport, Stage
from vdga.pipeline._gait_stage import GaitStage
from vdga.pipeline._ground_pass import ground_table, imu_orientation_series
from vdga.pipeline._live import DropQueue, LiveStats, run_stream
from vdga.pipeline._outputs import MARKER_NAME, OutputFolder, read_marker
from vdga.pipeline._pass import StreamingPass
from vdga.pipeline._process import ProcessResult, process_recording
from vdga.pipeline._report import format_study, format_summary
from vdga.pipeline._sources import BagSource, SimSource, Source, parse_source
from vdga.pipeline._stages import GroundCsvStage, SeriesStage, TiltStage, TruthStage

__all__ = [
    "MARKER_NAME",
    "STUDY_COLUMNS",
    "BagSource",
    "DropQueue",
    "GaitStage",
    "GroundCsvStage",
    "LiveStats",
    "OutputFolder",
    "PipelineConfig",
    "ProcessResult",
    "RecordingTask",
    "RunContext",
    "RunReport",
    "SeriesStage",
    "SimSource",
    "Source",
    "Stage",
    "StreamingPass",
    "StudyResult",
    "TiltStage",
    "TruthStage",
    "bench_stages",
    "find_recordings",
    "format_study",
    "format_summary",
    "ground_table",
    "imu_orientation_series",
    "is_recording",
    "parse_source",
    "process_recording",
    "process_study",
    "read_marker",
    "run_stream",
    "run_task",
    "simulate_bench_recording",
    "up_to_date",
]

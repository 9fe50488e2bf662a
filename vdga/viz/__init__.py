"""Rerun visualisation of vdga's streams and results.

``RerunVisualizer`` logs to a ``rerun.RecordingStream`` given by the caller (never the global
one); ``NullVisualizer`` has the same methods and does nothing. Entity paths and the default
layout live in one place, :class:`Paths` and :func:`blueprint`. The package only draws: the
streaming engine of ``vdga view`` / ``vdga live`` is :func:`vdga.pipeline.run_stream`.
"""

from vdga.viz._base import NullVisualizer, Visualizer
from vdga.viz._frame import log_ground_frame
from vdga.viz._inspect import RrdSummary, read_rrd_series, read_rrd_summary
from vdga.viz._layout import APPLICATION_ID, SERIES_PATHS, TIMELINE, Paths, blueprint
from vdga.viz._rerun import RerunVisualizer
from vdga.viz._sinks import ViewerSetup, find_viewer, has_display, open_recording_stream

__all__ = [
    "APPLICATION_ID",
    "SERIES_PATHS",
    "TIMELINE",
    "NullVisualizer",
    "Paths",
    "RerunVisualizer",
    "RrdSummary",
    "ViewerSetup",
    "Visualizer",
    "blueprint",
    "find_viewer",
    "has_display",
    "log_ground_frame",
    "open_recording_stream",
    "read_rrd_series",
    "read_rrd_summary",
]

"""Sessions: the session log (one writer, one reader, one format), its replay and its exports
(MCAP for Foxglove, ROS 2 bags, video; these need the `export` extra)."""

from medagv_viz.sessions._exporters import (
    FORMATS,
    ExportError,
    ExportResult,
    check_destination,
    export_commands,
    export_format,
    export_session,
    foxglove_server,
)
from medagv_viz.sessions._frames import MAX_SIM_TIME, Frame, SessionRun
from medagv_viz.sessions._log import (
    RecordingError,
    Replayer,
    Session,
    SessionFormatError,
    SessionLog,
    SessionRecorder,
    check_record_dir,
    load_session,
    unique_stem,
)
from medagv_viz.sessions._report import (
    REPORT_WIDTH_PX,
    RunSeries,
    metrics_rows,
    report_html,
    with_report,
)
from medagv_viz.sessions._trajectory import TrajectoryTable

__all__ = [
    "TrajectoryTable",
    "FORMATS",
    "MAX_SIM_TIME",
    "REPORT_WIDTH_PX",
    "ExportError",
    "ExportResult",
    "Frame",
    "RecordingError",
    "Replayer",
    "Session",
    "SessionFormatError",
    "SessionLog",
    "SessionRecorder",
    "SessionRun",
    "RunSeries",
    "metrics_rows",
    "report_html",
    "with_report",
    "export_commands",
    "check_destination",
    "export_format",
    "export_session",
    "foxglove_server",
    "check_record_dir",
    "load_session",
    "unique_stem",
]

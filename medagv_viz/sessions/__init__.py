"""Sessions: the session log (one writer, one reader, one format) and its replay."""

from medagv_viz.sessions._log import (
    Replayer,
    Session,
    SessionFormatError,
    SessionLog,
    SessionRecorder,
    load_session,
    unique_stem,
)

__all__ = [
    "Replayer",
    "Session",
    "SessionFormatError",
    "SessionLog",
    "SessionRecorder",
    "load_session",
    "unique_stem",
]

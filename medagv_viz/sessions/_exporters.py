"""`export_session`: re-run a session log and write it as MCAP, a ROS 2 bag or a video.

The format follows the output's suffix. Each writer gets the same `SessionRun`, so every
format shows the run `replay` checks; the result carries its `trajectory_sha256`. Files are
written beside their destination under a temporary name and renamed when complete.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from medagv_viz.sessions._frames import Progress, SessionRun
from medagv_viz.sessions._log import load_session

if TYPE_CHECKING:
    from medagv_viz.sessions._mcap import FoxgloveLive

FORMATS = {".mcap": "mcap", ".db3": "rosbag", "": "rosbag", ".mp4": "video", ".gif": "video"}
"""Output suffix -> format; no suffix (or a trailing slash) is a ROS 2 bag directory."""


class ExportError(ValueError):
    """An output that cannot be written; the message is one line naming it and the fix."""


def _missing_extra(exc: ImportError, what: str) -> ExportError:
    """The one-line error for an optional library that is not installed; an import error
    inside medagv_viz itself is a bug and propagates."""
    if (exc.name or "").startswith("medagv_viz"):
        raise exc
    return ExportError(
        f"{what} needs the export extra ({exc.name} is missing); "
        f'run pip install "medagv-viz[export]"'
    )


@dataclass(frozen=True)
class ExportResult:
    path: Path
    format: str
    frames: int
    bytes: int
    seconds: float
    trajectory_sha256: str
    recorded_sha256: str | None

    @property
    def matches_recording(self) -> bool | None:
        if self.recorded_sha256 is None:
            return None
        return self.recorded_sha256 == self.trajectory_sha256


def export_format(out: str | os.PathLike[str]) -> str:
    """The format an output path asks for, or ExportError naming the suffixes understood."""
    text = os.fspath(out)
    suffix = "" if text.endswith(("/", os.sep)) else Path(text).suffix.lower()
    if suffix not in FORMATS:
        raise ExportError(
            f"{text}: unknown output suffix {suffix!r}; use OUT.mcap (Foxglove), OUT.db3 or "
            f"a directory OUT/ (ROS 2 bag), OUT.mp4 or OUT.gif (video), OUT.html (player)"
        )
    return FORMATS[suffix]


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
    return path.stat().st_size


def check_destination(out: Path, fmt: str, fps: float | None = None) -> None:
    """ExportError, before any work, for an output `out` of format `fmt` that cannot be
    written, or a frame rate `fps` that is not positive (every exporter checks the same)."""
    if fps is not None and not fps > 0:
        raise ExportError(f"--fps {fps}: expected a positive number of frames per second")
    if not out.parent.is_dir():
        raise ExportError(f"{out}: the folder {out.parent} does not exist; create it first")
    if fmt == "rosbag" and out.suffix == "" and out.exists():
        if not (out / "metadata.yaml").exists():
            raise ExportError(
                f"{out}: exists and is not a ROS 2 bag (no metadata.yaml); "
                f"choose a new directory name"
            )
    elif out.is_dir():
        raise ExportError(f"{out}: is a directory; give a file name ending in {out.suffix}")


def export_session(
    session_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    progress: Progress | None = None,
    fps: float | None = None,
) -> ExportResult:
    """Re-run `session_path` and write it to `out` in the format its suffix names.

    Raises SessionFormatError for a bad log (or a map that changed since it was recorded)
    and ExportError for an output that cannot be written, before any work is done.
    """
    fmt = export_format(out)
    out = Path(os.fspath(out).rstrip("/" + os.sep) or os.fspath(out))
    check_destination(out, fmt, fps)
    session = load_session(session_path)
    write: Callable[[SessionRun, Path, Progress | None], int]
    try:
        if fmt == "mcap":
            from medagv_viz.sessions._mcap import write_mcap

            write = write_mcap
        elif fmt == "rosbag":
            from medagv_viz.sessions._rosbag import write_rosbag

            write = write_rosbag
        else:
            from medagv_viz.sessions._video import write_video

            write = functools.partial(write_video, fps=fps)
    except ImportError as exc:
        raise _missing_extra(exc, f"{out}: writing {fmt}") from None
    started = time.perf_counter()
    run = SessionRun(session)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        target = tmp / out.name
        frames = write(run, target, progress)
        if out.is_dir():
            shutil.rmtree(out)
        os.replace(target, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    outcome = run.outcome()
    return ExportResult(
        path=out,
        format=fmt,
        frames=frames,
        bytes=_size(out),
        seconds=time.perf_counter() - started,
        trajectory_sha256=outcome.trajectory_sha256,
        recorded_sha256=(session.end_outcome or {}).get("trajectory_sha256"),
    )


def export_commands(session_path: Path) -> list[str]:
    """The commands that turn a recorded log into each export format (shown after a
    recording, so users learn the formats exist)."""
    stem = session_path.with_suffix("")
    return [f"medagv-viz export {session_path} {stem}{suffix}" for suffix in (".mcap", ".mp4", "/")]


def foxglove_server(port: int, host: str = "127.0.0.1") -> FoxgloveLive:
    """Start a Foxglove WebSocket server for a live run (needs the export extra); OSError
    if the port is taken, ExportError if foxglove-sdk is missing."""
    try:
        from medagv_viz.sessions._mcap import FoxgloveLive
    except ImportError as exc:
        raise _missing_extra(exc, "--foxglove") from None
    return FoxgloveLive(port, host)

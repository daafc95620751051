"""`medagv-viz export`: a session log as MCAP (Foxglove), a ROS 2 bag, a video or the HTML
player with its report."""

from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path

from medagv_viz.cli._common import UsageError, print_json
from medagv_viz.sessions import ExportError, SessionFormatError, export_session


def add_export_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="re-run a session log and write it as MCAP, a ROS 2 bag, MP4, GIF or HTML player",
        description="The format follows OUT: OUT.mcap (Foxglove), OUT.db3 or a directory "
        "OUT/ (ROS 2 bag, sqlite3 storage), OUT.mp4 or OUT.gif (top-down video), OUT.html "
        "(the live view's player with the run's metrics and plots, opens offline).",
    )
    p.add_argument("session", help="a session log (.jsonl, or a crashed run's .jsonl.part)")
    p.add_argument(
        "out", help="OUT.mcap, OUT.db3, OUT/ (bag directory), OUT.mp4, OUT.gif or OUT.html"
    )
    p.add_argument(
        "--fps", type=float, help="video or player frame rate (default: the session's, 1/dt)"
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_export)


def foxglove_layout_path() -> str:
    return str(resources.files("medagv_viz.sessions") / "foxglove_layout.json")


def run_export(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    bar: tqdm | None = None

    def progress(done: int, total: int | None) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, unit="step", desc="export", file=sys.stderr, disable=None)
        bar.update(done - bar.n)

    try:
        if Path(args.out).suffix.lower() == ".html":
            from medagv_viz.app import write_player

            result = write_player(args.session, args.out, progress=progress, fps=args.fps)
        else:
            result = export_session(args.session, args.out, progress=progress, fps=args.fps)
    except (SessionFormatError, ExportError) as exc:
        raise UsageError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    out = {
        "path": str(result.path),
        "format": result.format,
        "frames": result.frames,
        "bytes": result.bytes,
        "seconds": round(result.seconds, 3),
        "trajectory_sha256": result.trajectory_sha256,
        "recorded_sha256": result.recorded_sha256,
        "matches_recording": result.matches_recording,
    }
    if result.format == "mcap":
        out["foxglove_layout"] = foxglove_layout_path()
    if args.json:
        print_json(out)
    else:
        for key, value in out.items():
            print(f"{key}: {value}")
    return 1 if result.matches_recording is False else 0

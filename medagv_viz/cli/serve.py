"""`medagv-viz serve` (and bare `medagv-viz`): the live browser view."""

from __future__ import annotations

import argparse
from pathlib import Path

from medagv_viz.cli._common import (
    DEFAULT_MAP,
    UsageError,
    add_model_options,
    open_map,
    planner_defaults,
)
from medagv_viz.sessions import ExportError, SessionFormatError, load_session
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import CROWD_MODELS, bundled_maps_dir


def add_serve_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="serve the live view in the browser (the default command)")
    p.add_argument("--map", default=str(DEFAULT_MAP), help="default: the hospital ward")
    p.add_argument("--host", default="127.0.0.1", help="default 127.0.0.1 (this machine only)")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--pedestrians",
        choices=CROWD_MODELS,
        help="crowd model: oblivious (never yield) or social (social force); default: the map's",
    )
    p.add_argument("--record", metavar="DIR", help="record the session from the start into DIR")
    p.add_argument("--replay", metavar="SESSION", help="play a recorded session .jsonl live")
    p.add_argument("--paused", action="store_true", help="start paused")
    p.add_argument(
        "--foxglove",
        type=int,
        metavar="PORT",
        help="also serve the live run to Foxglove on ws://HOST:PORT (needs the export extra)",
    )
    add_model_options(p)
    p.set_defaults(run=run_serve)


def run_serve(args: argparse.Namespace) -> int:
    from medagv_viz.app import LiveApp, PortBusyError

    replay = None
    if args.replay:
        try:
            replay = load_session(args.replay)
        except SessionFormatError as exc:
            raise UsageError(str(exc)) from None
        ward = replay.load_ward()
        config = replay.config
    else:
        ward = open_map(args.map)
        defaults = planner_defaults(ward, args)
        config = SimConfig(
            seed=args.seed,
            preset=defaults.preset,
            planner=defaults,
            pedestrians=args.pedestrians,
        )
    for option, port in (("--port", args.port), ("--foxglove", args.foxglove)):
        if port is not None and not 0 <= port <= 65535:
            raise UsageError(f"{option} {port}: expected 0..65535")
    try:
        app = LiveApp(
            ward,
            host=args.host,
            port=args.port,
            config=config,
            maps_dir=bundled_maps_dir(),
            record_dir=Path(args.record) if args.record else None,
            replay=replay,
            autoplay=not args.paused,
            foxglove_port=args.foxglove,
        )
    except (PortBusyError, ExportError) as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:  # the Foxglove server could not bind
        raise UsageError(f"{exc}; pass --foxglove N") from None
    print(
        f"medagv-viz: serving {ward.source or ward.name} at {app.url}  (Ctrl+C to stop)", flush=True
    )
    if app.foxglove is not None:
        print(
            f"medagv-viz: Foxglove WebSocket at ws://{args.host}:{app.foxglove.port} "
            f"(Foxglove: Open connection -> Foxglove WebSocket)",
            flush=True,
        )
    app.start()
    app.serve_forever()
    return 0

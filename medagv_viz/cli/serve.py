"""`medagv-viz serve` (and bare `medagv-viz`): the live browser view.

Every argument is checked before "serving" is printed: a bad one is one line and exit 2,
never a server whose simulation dies a moment later.
"""

from __future__ import annotations

import argparse

from medagv_viz.cli._common import (
    DEFAULT_MAP,
    SEED,
    UsageError,
    add_endpoint_options,
    add_model_options,
    endpoints,
    integer,
    open_map,
    planner_defaults,
    record_dir,
)
from medagv_viz.sessions import ExportError, load_session
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import CROWD_MODELS, bundled_maps_dir

PORT = integer(0, 65535)


def add_serve_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="serve the live view in the browser (the default command)")
    p.add_argument(
        "--map", default=DEFAULT_MAP, help="a map file or a bundled map's name (default: the ward)"
    )
    p.add_argument("--host", default="127.0.0.1", help="default 127.0.0.1 (this machine only)")
    p.add_argument("--port", type=PORT, default=8080, help="default 8080; 0 picks a free port")
    p.add_argument("--seed", type=SEED, default=0)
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
        type=PORT,
        metavar="PORT",
        help="also serve the live run to Foxglove on ws://HOST:PORT (needs the export extra)",
    )
    add_endpoint_options(p)
    add_model_options(p)
    p.set_defaults(run=run_serve)


def run_serve(args: argparse.Namespace) -> int:
    from medagv_viz.app import LiveApp, PortError, check_port

    replay = None
    if args.replay:
        replay = load_session(args.replay)
        ward = replay.load_ward()
        config = replay.config
    else:
        ward = open_map(args.map)
        defaults = planner_defaults(ward, args)
        start, goal = endpoints(ward, args)
        config = SimConfig(
            seed=args.seed,
            preset=defaults.preset,
            planner=defaults,
            pedestrians=args.pedestrians,
            start=start,
            goal=goal,
            focused_repairs=True,
        )
    folder = record_dir(args.record)
    try:
        check_port(args.host, args.port)
        if args.foxglove is not None:
            check_port(args.host, args.foxglove, option="--foxglove")
        app = LiveApp(
            ward,
            host=args.host,
            port=args.port,
            config=config,
            maps_dir=bundled_maps_dir(),
            record_dir=folder,
            replay=replay,
            autoplay=not args.paused,
            foxglove_port=args.foxglove,
        )
    except (PortError, ExportError) as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:  # the Foxglove server could not bind
        raise UsageError(f"{exc}; pass --foxglove N") from None
    print(
        f"medagv-viz: serving {ward.source or ward.name} at {app.url}  (Ctrl+C to stop)",
        flush=True,
    )
    if app.foxglove is not None:
        print(
            f"medagv-viz: Foxglove WebSocket at ws://{args.host}:{app.foxglove.port} "
            f"(Foxglove: Open connection -> Foxglove WebSocket)",
            flush=True,
        )
    app.start()
    try:
        while not app.ready.wait(0.25):
            pass
    except KeyboardInterrupt:
        app.stop()
        return 130
    print(f"medagv-viz: ready: open {app.url}", flush=True)
    app.serve_forever()
    return 0

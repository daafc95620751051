"""The `medagv-viz` command: serve the live view, plan, run benchmarks, simulate, compare, sweep."""

from __future__ import annotations

import argparse
import logging
import sys

from medagv_viz.cli._common import Parser, StderrHandler, run_guarded
from medagv_viz.cli.bench import add_bench_parser
from medagv_viz.cli.compare import add_compare_parser
from medagv_viz.cli.export import add_export_parser
from medagv_viz.cli.maps import add_maps_parser
from medagv_viz.cli.plan import add_plan_parser, add_scen_parser
from medagv_viz.cli.replay import add_replay_parser
from medagv_viz.cli.safety import add_safety_parser
from medagv_viz.cli.serve import add_serve_parser
from medagv_viz.cli.simulate import add_simulate_parser
from medagv_viz.cli.sweep import add_sweep_parser
from medagv_viz.cli.sweep_report import add_sweep_report_parser
from medagv_viz.planning import warm_up

__all__ = ["PLANNING_COMMANDS", "build_parser", "main", "show_library_log"]

# Commands that plan at once (serve, bench and sweep warm the kernels up themselves).
PLANNING_COMMANDS = frozenset({"plan", "scen", "simulate", "compare", "replay", "export"})


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="medagv-viz",
        description="Hospital AGV path planning with an incremental Improved D*: "
        "a live browser view, headless simulation, benchmarks. Without a command "
        "(or with only serve's options, e.g. `medagv-viz --port 8081`) it serves the ward.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_serve_parser(sub)
    add_plan_parser(sub)
    add_scen_parser(sub)
    add_simulate_parser(sub)
    add_compare_parser(sub)
    add_safety_parser(sub)
    add_replay_parser(sub)
    add_export_parser(sub)
    add_bench_parser(sub)
    add_sweep_parser(sub)
    add_sweep_report_parser(sub)
    add_maps_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help")):
        argv = ["serve", *argv]  # the bare command serves, and takes serve's options
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse's usage errors (one line) and --help
        return int(exc.code or 0)
    show_library_log()
    if args.command in PLANNING_COMMANDS:
        warm_up()  # so that a first run says it compiles instead of hanging silently
    return run_guarded(lambda: args.run(args))


def show_library_log() -> None:
    """The library reports progress (the one-time kernel compile, saved recordings) through
    `logging`; the command line shows those INFO lines on stderr."""
    logger = logging.getLogger("medagv_viz")
    logger.setLevel(logging.INFO)
    if not any(isinstance(h, StderrHandler) for h in logger.handlers):
        logger.addHandler(StderrHandler())


if __name__ == "__main__":
    raise SystemExit(main())

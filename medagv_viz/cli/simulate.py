"""`medagv-viz simulate`: one headless run of a ward, its outcome printed."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from medagv_viz.cli._common import (
    UsageError,
    add_model_options,
    open_map,
    planner_defaults,
    print_json,
)
from medagv_viz.sessions import SessionRecorder
from medagv_viz.simulation import Outcome, SimConfig, Simulation
from medagv_viz.ward import SMOOTHINGS, Ward


def add_simulate_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="run the scenario headless and print the outcome")
    p.add_argument("--map", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--until", type=float, default=600.0, help="sim seconds (default 600)")
    p.add_argument("--dt", type=float, default=0.05, help="time step in seconds")
    p.add_argument("--smoothing", choices=SMOOTHINGS, default="chord")
    p.add_argument("--record", metavar="DIR", help="write a session log into DIR")
    add_model_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_simulate)


def sim_config(ward: Ward, args: argparse.Namespace) -> SimConfig:
    if not args.dt > 0:
        raise UsageError(f"--dt {args.dt}: expected a positive number of seconds")
    defaults = planner_defaults(ward, args)
    return SimConfig(
        seed=args.seed,
        dt=args.dt,
        preset=defaults.preset,
        planner=defaults,
        smoothing=args.smoothing,
    )


def outcome_dict(sim: Simulation, outcome: Outcome) -> dict[str, Any]:
    out = outcome.as_dict()
    out["map"] = str(sim.ward.source)
    out["seed"] = sim.config.seed
    out["planner"] = sim.config.preset
    return out


def run_simulate(args: argparse.Namespace) -> int:
    ward = open_map(args.map)
    config = sim_config(ward, args)
    if args.record:
        recorder = SessionRecorder.create(args.record, ward, config)
        sim = recorder.simulation
        outcome = recorder.run(args.until)
        print(f"recorded {recorder.close(outcome)}", file=sys.stderr)
    else:
        sim = Simulation(ward, config)
        outcome = sim.run(args.until)
    out = outcome_dict(sim, outcome)
    if args.json:
        print_json(out)
    else:
        for key, value in out.items():
            print(f"{key}: {value}")
    return 0 if outcome.collisions == 0 else 1

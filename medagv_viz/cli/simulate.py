"""`medagv-viz simulate`: one headless run of a ward, its outcome printed."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from medagv_viz.cli._common import (
    SEED,
    UNTIL,
    UsageError,
    add_endpoint_options,
    add_model_options,
    endpoints,
    number,
    open_map,
    planner_defaults,
    print_json,
    record_dir,
)
from medagv_viz.sessions import SessionRecorder, TrajectoryTable
from medagv_viz.simulation import Outcome, SimConfig, Simulation
from medagv_viz.ward import CROWD_MODELS, SMOOTHINGS, Ward


def add_simulate_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="run the scenario headless and print the outcome")
    p.add_argument("--map", required=True)
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument(
        "--until",
        type=UNTIL,
        default=600.0,
        help="sim seconds (default 600); inf runs until the mission is done or cannot progress",
    )
    p.add_argument(
        "--dt", type=number(0.0, 1.0, low_open=True), default=0.05, help="time step in seconds"
    )
    p.add_argument("--smoothing", choices=SMOOTHINGS, default="chord")
    p.add_argument("--record", metavar="DIR", help="write a session log into DIR")
    p.add_argument(
        "--pedestrians",
        choices=CROWD_MODELS,
        help="crowd model: oblivious (never yield) or social (social force); default: the map's",
    )
    p.add_argument(
        "--trajectory",
        metavar="FILE.csv",
        help="write t,x,y,yaw,v and NAME_x,NAME_y per pedestrian, one row per step",
    )
    add_endpoint_options(p)
    add_model_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_simulate)


def sim_config(ward: Ward, args: argparse.Namespace) -> SimConfig:
    defaults = planner_defaults(ward, args)
    start, goal = endpoints(ward, args)
    return SimConfig(
        seed=args.seed,
        dt=args.dt,
        preset=defaults.preset,
        planner=defaults,
        smoothing=args.smoothing,
        pedestrians=args.pedestrians,
        start=start,
        goal=goal,
    )


def _trajectory_target(value: str) -> Path:
    """The --trajectory file, checked before the run: a .csv in an existing folder."""
    path = Path(value)
    if path.suffix.lower() != ".csv":
        raise UsageError(f"--trajectory {value}: expected a FILE.csv")
    if path.is_dir():
        raise UsageError(f"--trajectory {value}: is a folder; give a FILE.csv")
    folder = path.parent
    if not folder.is_dir():
        raise UsageError(f"--trajectory {value}: folder {folder} does not exist; create it first")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"--trajectory {value}: folder {folder} is not writable")
    return path


def outcome_dict(sim: Simulation, outcome: Outcome) -> dict[str, Any]:
    out = outcome.as_dict()
    out["map"] = str(sim.ward.source)
    out["seed"] = sim.config.seed
    out["planner"] = sim.config.preset
    return out


def run_simulate(args: argparse.Namespace) -> int:
    ward = open_map(args.map)
    config = sim_config(ward, args)
    target = _trajectory_target(args.trajectory) if args.trajectory else None
    folder = record_dir(args.record)
    recorder = SessionRecorder.create(folder, ward, config) if folder is not None else None
    sim = recorder.simulation if recorder is not None else Simulation(ward, config)
    if target is not None:
        table = TrajectoryTable(sim)
        outcome = table.run(args.until)
        try:
            table.write(target)
        except OSError as exc:
            raise UsageError(f"--trajectory {target}: cannot write it ({exc.strerror})") from None
    else:
        outcome = sim.run(args.until)
    if recorder is not None:
        print(f"recorded {recorder.close(outcome)}", file=sys.stderr)
    out = outcome_dict(sim, outcome)
    out["stalled"] = sim.stalled
    if args.json:
        print_json(out)
    else:
        for key, value in out.items():
            print(f"{key}: {value}")
    # the AGV's own contacts fail the run; people walking into it while it stands do not
    return 0 if outcome.contacts_agv_moving == 0 and outcome.contacts_obstacles == 0 else 1

"""`medagv-viz safety`: seeded missions per crowd model; contacts, clearances, times."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from medagv_viz.cli._common import UsageError, open_map, print_json
from medagv_viz.experiments import iter_safety_runs, safety_summary
from medagv_viz.planning import warm_up
from medagv_viz.ward import CROWD_MODELS


def add_safety_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "safety",
        help="seeded missions with oblivious and social people: contacts and clearances",
        description="Runs the map's mission once per seed for each crowd model and prints "
        "the completion rate within --until, time-to-complete p50/p95, contacts while the "
        "AGV moves (must be 0), people walking into the stopped AGV, and the least exact "
        "clearance to obstacles and separation from people.",
    )
    p.add_argument("--map", default="hospital_ward", help="a map file or a bundled map name")
    p.add_argument("--seeds", type=int, default=100, help="runs per crowd model (default 100)")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--until", type=float, default=600.0, help="sim seconds per run")
    p.add_argument(
        "--pedestrians",
        default=",".join(CROWD_MODELS),
        help=f"comma-separated crowd models (default {','.join(CROWD_MODELS)})",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes (default: one per core)",
    )
    p.add_argument("--json", action="store_true", help="every run and the summaries as JSON")
    p.set_defaults(run=run_safety)


def run_safety(args: argparse.Namespace) -> int:
    models = [m.strip() for m in args.pedestrians.split(",") if m.strip()]
    for m in models:
        if m not in CROWD_MODELS:
            raise UsageError(f"--pedestrians {m}: expected one of {', '.join(CROWD_MODELS)}")
    if args.seeds < 1:
        raise UsageError(f"--seeds {args.seeds}: expected a positive number of runs")
    if args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: expected a positive number of processes")
    ward = open_map(args.map)
    warm_up()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    rows: dict[str, list[dict[str, Any]]] = {m: [] for m in models}
    for row in iter_safety_runs(ward, models, seeds, args.until, args.jobs):
        rows[row["pedestrians"]].append(row)
        print(_run_line(row), file=sys.stderr, flush=True)  # progress, one line per run
    out: dict[str, Any] = {}
    for model in models:
        done = sorted(rows[model], key=lambda r: r["seed"])
        out[model] = {"summary": safety_summary(done), "runs": done}
    if args.json:
        print_json(out)
        return 0
    for model, result in out.items():
        s = result["summary"]
        print(
            f"{model}: {s['completed']}/{s['runs']} complete within {args.until:g} s, "
            f"time p50 {s['time_p50_s']} s p95 {s['time_p95_s']} s, "
            f"contacts while moving {s['contacts_agv_moving']}, "
            f"person into stopped AGV {s['contacts_person_into_stopped_agv']} steps, "
            f"obstacle contacts {s['contacts_obstacles']}, "
            f"min clearance {s['min_clearance_obstacles_m']:.3f} m, "
            f"min separation {s['min_separation_people_m']:.3f} m"
        )
    return 0


def _run_line(row: dict[str, Any]) -> str:
    time = f"done in {row['time_s']:g} s" if row["done"] else "not done"
    return (
        f"{row['pedestrians']} seed {row['seed']}: {time}, "
        f"contacts while moving {row['contacts_agv_moving']}, "
        f"person into stopped AGV {row['contacts_person_into_stopped_agv']}, "
        f"obstacle contacts {row['contacts_obstacles']}, "
        f"min clearance {row['min_clearance_obstacles_m']:.4f} m, "
        f"min separation {row['min_separation_people_m']:.4f} m"
    )

"""`medagv-viz simulate` and `medagv-viz compare`: headless runs and the paper's experiment."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from medagv_viz._cli_common import (
    UsageError,
    add_model_options,
    open_map,
    planner_defaults,
    print_json,
)
from medagv_viz.planning import CostField, CostModel, path_metrics
from medagv_viz.simulation import (
    Outcome,
    Replayer,
    SessionFormatError,
    SessionRecorder,
    SimConfig,
    Simulation,
    load_session,
)
from medagv_viz.ward import Ward

PLANNERS = ("traditional", "improved", "astar")


def add_simulate_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="run the scenario headless and print the outcome")
    p.add_argument("--map", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--until", type=float, default=600.0, help="sim seconds (default 600)")
    p.add_argument("--dt", type=float, default=0.05, help="time step in seconds")
    p.add_argument("--smoothing", choices=("chord", "paper", "none"), default="chord")
    p.add_argument("--record", metavar="DIR", help="write a session log into DIR")
    add_model_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_simulate)


def add_replay_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="re-run a recorded session headless")
    p.add_argument("session", help="a session log (.jsonl, or a crashed run's .jsonl.part)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_replay)


def run_replay(args: argparse.Namespace) -> int:
    try:
        session = load_session(args.session)
        replayer = Replayer(session)
    except SessionFormatError as exc:
        raise UsageError(str(exc)) from None
    outcome = replayer.run()
    out = outcome_dict(replayer.simulation, outcome)
    recorded = (session.end_outcome or {}).get("trajectory_sha256")
    out["recorded_sha256"] = recorded
    out["matches_recording"] = None if recorded is None else recorded == outcome.trajectory_sha256
    if args.json:
        print_json(out)
    else:
        for key, value in out.items():
            print(f"{key}: {value}")
        if recorded is None:
            print("note: the log has no end line (a cut-off recording); replayed its prefix")
    return 1 if out["matches_recording"] is False else 0


def add_compare_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="the paper's experiment: planners x dynamic obstacles")
    p.add_argument("--map", default="maps/paper_100.toml")
    p.add_argument("--dynamic", default="0..4", help="counts: N or A..B (default 0..4)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--until", type=float, default=300.0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_compare)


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


def _counts(text: str, available: int) -> list[int]:
    try:
        if ".." in text:
            lo, hi = (int(v) for v in text.split(".."))
            counts = list(range(lo, hi + 1))
        else:
            counts = [int(text)]
    except ValueError:
        raise UsageError(f"--dynamic {text!r}: expected N or A..B, e.g. 0..4") from None
    if not counts or min(counts) < 0 or max(counts) > available:
        raise UsageError(f"--dynamic {text!r}: the map has {available} dynamic obstacles")
    return counts


def evaluation_field(ward: Ward, count: int) -> CostField:
    """The world as it really is (every obstacle present), priced with the decaying threat,
    so that all planners are judged by the same ruler."""
    d = ward.planner
    model = CostModel(
        d=1.0, threat="decay", threat_margin=d.threat_margin, robot_radius=ward.agv.radius
    )
    circles = list(ward.static_obstacles) + list(ward.unknown_obstacles)
    circles += list(ward.dynamic_obstacles[:count])
    return CostField(ward.frame, ward.occupied, model, circles)


def compare(ward: Ward, counts: list[int], seed: int, until: float) -> list[dict[str, Any]]:
    rows = []
    for count in counts:
        field = evaluation_field(ward, count)
        for planner in PLANNERS:
            for smoothing in ("none", "chord"):
                config = SimConfig(
                    seed=seed, preset=planner, dynamic_count=count, smoothing=smoothing
                )
                sim = Simulation(ward, config)
                outcome = sim.run(until)
                traj = np.asarray(sim.trajectory)
                metrics = path_metrics(traj[:, :2], field, yaw=traj[:, 2]).as_dict()
                rows.append(
                    {
                        "dynamic": count,
                        "planner": planner,
                        "path": "raw" if smoothing == "none" else "smoothed",
                        "reached": outcome.done,
                        "sim_time": outcome.sim_time,
                        **metrics,
                        "replans": outcome.replans,
                        "replan_ms_total": outcome.replan_ms_total,
                        "replan_ms_max": outcome.replan_ms_max,
                        "collisions": outcome.collisions,
                    }
                )
    return rows


def claim_holds(rows: list[dict[str, Any]], count: int, path: str) -> dict[str, bool]:
    """Whether improved beats traditional on heading change and threat exposure."""
    pick = {r["planner"]: r for r in rows if r["dynamic"] == count and r["path"] == path}
    imp, trad = pick["improved"], pick["traditional"]
    return {
        "heading_change": imp["heading_change_deg"] < trad["heading_change_deg"],
        "threat_exposure": imp["threat_exposure"] < trad["threat_exposure"],
    }


def run_compare(args: argparse.Namespace) -> int:
    ward = open_map(args.map)
    counts = _counts(args.dynamic, len(ward.dynamic_obstacles))
    rows = compare(ward, counts, args.seed, args.until)
    claims = [
        {"dynamic": c, "path": p, **claim_holds(rows, c, p)}
        for c in counts
        for p in ("raw", "smoothed")
    ]
    if args.json:
        print_json({"map": args.map, "rows": rows, "claim": claims})
        return 0
    head = (
        f"{'dyn':>3} {'planner':<11} {'path':<8} {'reached':<7} {'length m':>8} "
        f"{'heading°':>9} {'turns':>5} {'threat':>8} {'clear m':>7} {'replans':>7} "
        f"{'replan ms':>9}"
    )
    print(head)
    for r in rows:
        print(
            f"{r['dynamic']:>3} {r['planner']:<11} {r['path']:<8} {r['reached']!s:<7} "
            f"{r['length_m']:>8.2f} {r['heading_change_deg']:>9.1f} {r['turns']:>5} "
            f"{r['threat_exposure']:>8.2f} {r['min_clearance_m']:>7.2f} {r['replans']:>7} "
            f"{r['replan_ms_total']:>9.2f}"
        )
    print()
    print(
        "The paper's claim: improved reduces total heading change and threat exposure "
        "against traditional D*."
    )
    for c in claims:
        verdict = ", ".join(
            f"{k.replace('_', ' ')} {'reduced' if v else 'NOT reduced'}"
            for k, v in c.items()
            if k not in ("dynamic", "path")
        )
        print(f"  {c['dynamic']} dynamic, {c['path']}: {verdict}")
    return 0

"""`medagv-viz plan` and `medagv-viz scen`: one query, or a MovingAI benchmark file."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from medagv_viz.cli._common import (
    MAX_LENGTH_M,
    UsageError,
    add_model_options,
    cost_model,
    integer,
    number,
    open_map,
    parse_point,
    planner_defaults,
    print_json,
)
from medagv_viz.paths import path_metrics, smooth_path, write_path
from medagv_viz.planning import AStar, CostField, CostModel, DStarLite
from medagv_viz.ward import (
    SMOOTHING_METHODS,
    Scenario,
    Ward,
    WardFormatError,
    load_scenarios,
    load_ward,
    movingai_cell,
)


def add_plan_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan one path on a map and print or export it")
    p.add_argument("--map", required=True, help="map file: .toml, ROS .yaml, MovingAI .map")
    p.add_argument("--start", help="X,Y in world metres (default: the map's start place)")
    p.add_argument("--goal", help="X,Y in world metres (default: the map's goal place)")
    p.add_argument(
        "--cells",
        action="store_true",
        help="read --start/--goal as MovingAI cells: x = column, y = row from the top",
    )
    add_model_options(p)
    p.add_argument(
        "--robot-radius",
        type=number(0.0, MAX_LENGTH_M),
        help="AGV radius in metres (default: the map's)",
    )
    p.add_argument("--smoothing", choices=SMOOTHING_METHODS, default="chord")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--export", help="write the smoothed path to FILE.json (nav_msgs/Path) or .csv")
    p.set_defaults(run=run_plan)


def add_scen_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scen", help="run every problem of a MovingAI .scen file")
    p.add_argument("scen", help="the .scen file")
    p.add_argument("--map", help="the .map file (default: found from the .scen's map column)")
    p.add_argument(
        "--diagonal", type=number(1.0, 2.0), default=math.sqrt(2), help="in [1, 2], default sqrt(2)"
    )
    p.add_argument("--planner", choices=("dstar", "astar"), default="dstar")
    p.add_argument("--limit", type=integer(0), help="run only the first N problems")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_scen)


def _endpoint(
    ward: Ward, text: str | None, place: str, args: argparse.Namespace, option: str
) -> tuple[int, int]:
    if text is None:
        if place not in ward.places:
            raise UsageError(f"{ward.source}: the map has no '{place}' place; pass {option} X,Y")
        return ward.frame.world_to_cell(*ward.places[place])
    if args.cells:
        x, y = parse_point(text, option)
        try:
            return movingai_cell(ward, int(x), int(y))
        except ValueError as exc:
            raise UsageError(f"{option} {text}: {exc}") from None
    x, y = parse_point(text, option)
    if not ward.frame.contains_point(x, y):
        raise UsageError(
            f"{option} {text}: outside the map (x in [{ward.frame.origin[0]:g}, "
            f"{ward.frame.origin[0] + ward.frame.width_m:g}], y in [{ward.frame.origin[1]:g}, "
            f"{ward.frame.origin[1] + ward.frame.height_m:g}])"
        )
    return ward.frame.world_to_cell(x, y)


def run_plan(args: argparse.Namespace) -> int:
    ward = open_map(args.map)
    defaults = planner_defaults(ward, args)
    radius = ward.agv.radius if args.robot_radius is None else args.robot_radius
    model = cost_model(defaults, radius)
    field = CostField(ward.frame, ward.occupied, model, ward.static_obstacles)
    start = _endpoint(ward, args.start, "start", args, "--start")
    goal = _endpoint(ward, args.goal, "goal", args, "--goal")
    planner = AStar(field) if defaults.preset == "astar" else DStarLite(field)
    heading = math.atan2(goal[0] - start[0], goal[1] - start[1])
    result = planner.plan(start, goal, heading)
    out: dict[str, Any] = {
        "map": str(args.map),
        "planner": defaults.preset,
        "model": model.__dict__,
        "reachable": result.reachable,
        "cost": result.cost,
        "length_m": result.length_m,
        "expanded": result.expanded,
        "plan_ms": result.plan_ms,
        "start": ward.frame.cell_to_world(*start),
        "goal": ward.frame.cell_to_world(*goal),
        "path": result.points,
        "cells": result.cells,
    }
    if result.reachable:
        smoothed = smooth_path(result.points, field, method=args.smoothing, start_heading=None)
        out["smoothed"] = np.column_stack((smoothed.xy, smoothed.yaw))
        out["smoothing"] = {
            "method": smoothed.method,
            "refits": smoothed.refits,
            "fallback": smoothed.fallback,
        }
        out["metrics"] = {
            "raw": path_metrics(result.points, field).as_dict(),
            "smoothed": path_metrics(smoothed.xy, field, yaw=smoothed.yaw).as_dict(),
        }
        if args.export:
            try:
                write_path(Path(args.export), smoothed.xy, smoothed.yaw)
            except (ValueError, OSError) as exc:
                raise UsageError(f"--export {args.export}: {exc}") from None
    elif args.export:
        raise UsageError(f"--export {args.export}: no path was found, nothing was written")
    if args.json:
        print_json(out)
        return 0 if result.reachable else 1
    if not result.reachable:
        print(f"no path from {out['start']} to {out['goal']} ({result.expanded} cells expanded)")
        return 1
    m = out["metrics"]["smoothed"]
    print(
        f"{defaults.preset}: cost {result.cost:.3f}, {result.length_m:.2f} m raw, "
        f"{m['length_m']:.2f} m smoothed, {len(result.cells)} cells, "
        f"{result.expanded} expanded in {result.plan_ms:.2f} ms; heading change "
        f"{m['heading_change_deg']:.0f} deg, {m['turns']} turns, threat {m['threat_exposure']:.2f}"
    )
    if args.export:
        print(f"wrote {args.export}")
    return 0


def _scen_map(scen_path: Path, scenario: Scenario, override: str | None) -> Path:
    if override:
        return Path(override)
    name = Path(scenario.map_name)
    for candidate in (scen_path.parent / name, scen_path.parent / name.name):
        if candidate.exists():
            return candidate
    raise UsageError(
        f"{scen_path}: map {scenario.map_name!r} not found beside the .scen file; pass --map FILE"
    )


def run_scen(args: argparse.Namespace) -> int:
    scen_path = Path(args.scen)
    scenarios = load_scenarios(scen_path)
    if args.limit is not None:
        scenarios = scenarios[: args.limit]
    model = CostModel(diagonal=args.diagonal)
    wards: dict[Path, tuple[Ward, CostField]] = {}
    rows: list[dict[str, Any]] = []
    for i, sc in enumerate(scenarios):
        map_path = _scen_map(scen_path, sc, args.map)
        if map_path not in wards:
            ward = load_ward(map_path)
            wards[map_path] = (ward, CostField(ward.frame, ward.occupied, model))
        ward, field = wards[map_path]
        if (ward.frame.cols, ward.frame.rows) != (sc.width, sc.height):
            raise WardFormatError(
                f"{scen_path}: row {i + 1}: map size {sc.width}x{sc.height} does not match "
                f"{map_path} ({ward.frame.cols}x{ward.frame.rows})"
            )
        start = movingai_cell(ward, *sc.start)
        goal = movingai_cell(ward, *sc.goal)
        planner = AStar(field) if args.planner == "astar" else DStarLite(field)
        result = planner.plan(start, goal)
        steps = np.abs(np.diff(result.cells, axis=0)).sum(axis=1)
        found = float((steps == 1).sum() + (steps == 2).sum() * args.diagonal)
        if not result.reachable:
            found = math.inf
        rows.append(
            {
                "index": i,
                "bucket": sc.bucket,
                "start": sc.start,
                "goal": sc.goal,
                "optimal": sc.optimal_length,
                "found": found,
                "difference": found - sc.optimal_length,
                "expanded": result.expanded,
                "plan_ms": result.plan_ms,
            }
        )
    mismatches = sum(1 for r in rows if not abs(r["difference"]) <= 1e-4)
    if args.json:
        print_json(
            {"scen": str(scen_path), "count": len(rows), "mismatches": mismatches, "rows": rows}
        )
    else:
        print(f"{'#':>5} {'bucket':>6} {'optimal':>12} {'found':>12} {'diff':>10} {'ms':>8}")
        for r in rows:
            print(
                f"{r['index']:>5} {r['bucket']:>6} {r['optimal']:>12.6f} {r['found']:>12.6f} "
                f"{r['difference']:>10.2e} {r['plan_ms']:>8.2f}"
            )
        print(f"{len(rows)} problems, {mismatches} mismatches (|found - optimal| > 1e-4)")
    return 0 if mismatches == 0 else 1

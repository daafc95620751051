"""`medagv-viz compare`: the paper's experiment, printed as a table with the claim's verdict."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from medagv_viz.cli._common import (
    SEED,
    UNTIL,
    UsageError,
    add_endpoint_options,
    endpoints,
    open_map,
    print_json,
)
from medagv_viz.experiments import (
    READING_VARIANTS,
    DynamicSchedule,
    Readings,
    claim_holds,
    compare_figures,
    compare_runs,
    random_map_rows,
    random_map_stats,
    readings_table,
)
from medagv_viz.ward import (
    COST_FORMS,
    CROWD_MODELS,
    HEURISTICS,
    SMOOTHING_METHODS,
    THREAT_MODELS,
    TURN_MODELS,
)


def add_compare_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="the paper's experiment: planners x dynamic obstacles",
        description="Each planner drives the map; dynamic obstacle i appears on that planner's "
        f"own path, at the AGV's sensor range ahead, {DynamicSchedule().times} s into the run. "
        "Rows report whether each was met (dynamic_met). Costs are in metres: the turn "
        "weight c in metres per radian, the threat weight d per metre travelled.",
    )
    p.add_argument("--map", default="paper_100", help="a map file or a bundled map name")
    p.add_argument("--dynamic", help="counts: N or A..B (default 0..4, or as many as the map has)")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--until", type=UNTIL, default=300.0, help="simulated seconds per run")
    p.add_argument(
        "--pedestrians",
        choices=CROWD_MODELS,
        help="crowd model: oblivious (never yield) or social (social force); default: the map's",
    )
    add_endpoint_options(p)
    p.add_argument(
        "--threat", choices=THREAT_MODELS, default="decay", help="eq. (1): decay or as printed"
    )
    p.add_argument(
        "--turn",
        choices=TURN_MODELS,
        default="angle",
        help="eq. (4): the turn angle between moves, or the deviation from the goal bearing",
    )
    p.add_argument(
        "--smoothing",
        choices=SMOOTHING_METHODS,
        default="chord",
        help="§3.3: one chord-length spline, or the paper's split y(x) splines",
    )
    p.add_argument(
        "--cost-form",
        choices=COST_FORMS,
        default="edge",
        help="eqs (5)/(9): turn and threat in the edge costs, or as printed: per-node terms of f",
    )
    p.add_argument(
        "--heuristic",
        choices=HEURISTICS,
        default="octile",
        help="the traditional baseline's heuristic: octile, or eq. (6)'s Euclidean distance "
        "(with sqrt 2 diagonal steps)",
    )
    p.add_argument(
        "--readings-table",
        action="store_true",
        help="run every reading of the paper's formulas and say under which the claim holds",
    )
    p.add_argument(
        "--random-maps",
        type=int,
        metavar="N",
        help="run N seeded paper-like maps (100 m, 20 circles) and report mean ± 95%% CI and "
        "a paired Wilcoxon signed-rank test per dynamic count",
    )
    p.add_argument("--plot", metavar="DIR", help="write PNG and SVG figures like Figs 5-9 to DIR")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_compare)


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


def _readings(args: argparse.Namespace) -> Readings:
    return Readings(
        threat=args.threat,
        turn=args.turn,
        smoothing=args.smoothing,
        cost_form=args.cost_form,
        heuristic=args.heuristic,
    )


def run_compare(args: argparse.Namespace) -> int:
    readings = _readings(args)
    if args.random_maps is not None:
        if args.random_maps < 1:
            raise UsageError(f"--random-maps {args.random_maps}: expected a number of maps >= 1")
        counts = _counts(args.dynamic or "0..4", len(DynamicSchedule().times))
        return _random_maps(args, counts, readings)
    ward = open_map(args.map)
    available = min(len(ward.dynamic_obstacles), len(DynamicSchedule().times))
    counts = _counts(args.dynamic or f"0..{min(4, available)}", available)
    start, goal = endpoints(ward, args)
    if args.readings_table:
        return _table(args, ward, counts)
    config = {"start": start, "goal": goal}
    runs = compare_runs(ward, counts, args.seed, args.until, readings, args.pedestrians, config)
    rows = [run.row for run in runs]
    claims = [
        {"dynamic": c, "path": p, **claim_holds(rows, c, p)}
        for c in counts
        for p in ("raw", "smoothed")
    ]
    figures: list[str] = []
    if args.plot:
        try:
            figures = [str(p) for p in compare_figures(Path(args.plot), ward, runs)]
        except ImportError as exc:
            raise UsageError(f'--plot needs {exc.name}: pip install "medagv-viz[plot]"') from None
    if args.json:
        print_json(
            {
                "map": args.map,
                "readings": readings.__dict__,
                "rows": rows,
                "claim": claims,
                "figures": figures,
            }
        )
        return 0
    print(f"readings: {readings.label()}")
    head = (
        f"{'dyn':>3} {'met':>3} {'planner':<11} {'path':<8} {'reached':<7} {'length m':>8} "
        f"{'heading°':>9} {'turns':>5} {'threat':>8} {'clear m':>7} {'replans':>7} "
        f"{'replan ms':>9}"
    )
    print(head)
    for r in rows:
        print(
            f"{r['dynamic']:>3} {r['dynamic_met']:>3} {r['planner']:<11} {r['path']:<8} "
            f"{r['reached']!s:<7} {r['length_m']:>8.2f} {r['heading_change_deg']:>9.1f} "
            f"{r['turns']:>5} {r['threat_exposure']:>8.2f} {r['min_clearance_m']:>7.2f} "
            f"{r['replans']:>7} {r['replan_ms_total']:>9.2f}"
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
    for f in figures:
        print(f"wrote {f}")
    return 0


def _table(args: argparse.Namespace, ward: Any, counts: list[int]) -> int:
    table = readings_table(ward, counts, args.seed, args.until, READING_VARIANTS)
    if args.json:
        print_json({"map": args.map, "readings_table": table})
        return 0
    print(f"Under which readings improved beats traditional on {args.map} (smoothed drives)")
    print(f"{'readings':<70} {'heading reduced at':<20} {'threat reduced at':<20}")
    for t in table:
        heading = ",".join(map(str, t["heading_reduced"])) or "-"
        threat = ",".join(map(str, t["threat_reduced"])) or "-"
        print(f"{t['readings']:<70} {heading:<20} {threat:<20}")
    print(f"(dynamic counts run: {','.join(map(str, counts))})")
    return 0


def _random_maps(args: argparse.Namespace, counts: list[int], readings: Readings) -> int:
    rows = random_map_rows(args.random_maps, counts, args.seed, args.until, readings)
    summary = random_map_stats(rows)
    if args.json:
        print_json(
            {
                "maps": args.random_maps,
                "readings": readings.__dict__,
                "rows": rows,
                "stats": summary,
            }
        )
        return 0
    print(f"{args.random_maps} paper-like maps (seeds {args.seed}..), readings: {readings.label()}")
    print(
        f"{'dyn':>3} {'metric':<19} {'n':>3} {'improved mean ± 95% CI':>24} "
        f"{'traditional mean ± 95% CI':>27} {'imp lower':>9} {'Wilcoxon p':>10}"
    )
    for s in summary:
        p = "-" if math.isnan(s["p_value"]) else f"{s['p_value']:.3g}"
        print(
            f"{s['dynamic']:>3} {s['metric']:<19} {s['n']:>3} "
            f"{s['improved_mean']:>14.2f} ± {s['improved_ci95']:<7.2f} "
            f"{s['traditional_mean']:>16.2f} ± {s['traditional_ci95']:<8.2f} "
            f"{s['improved_lower']:>9} {p:>10}"
        )
    return 0

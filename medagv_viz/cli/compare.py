"""`medagv-viz compare`: the paper's experiment, printed as a table with the claim's verdict."""

from __future__ import annotations

import argparse

from medagv_viz.cli._common import UsageError, open_map, print_json
from medagv_viz.experiments import claim_holds, compare


def add_compare_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="the paper's experiment: planners x dynamic obstacles")
    p.add_argument("--map", default="paper_100", help="a map file or a bundled map name")
    p.add_argument("--dynamic", default="0..4", help="counts: N or A..B (default 0..4)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--until", type=float, default=300.0)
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

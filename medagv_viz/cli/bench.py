"""`medagv-viz bench`: run the benchmark of `medagv_viz.experiments` and print its report."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from medagv_viz.cli._common import UsageError, integer, print_json
from medagv_viz.experiments import (
    DEFAULT_SIZES,
    MIN_SIZE,
    PLAIN,
    QUICK_SIZES,
    SCALE_SIZES,
    SCENARIO_TITLES,
    SCENARIOS,
    run_all,
)
from medagv_viz.ward import MAX_CELLS, load_ward


def _num(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "inf"
    if abs(value) >= 1000 or float(value).is_integer():
        return f"{value:,.0f}"
    return f"{value:.{digits}f}" if abs(value) >= 0.1 else f"{value:.{digits + 1}f}"


def _x(value: float | None) -> str:
    return "n/a" if value is None else f"{_num(value, 1)}×"


def format_report(report: dict[str, Any]) -> str:
    """The human-readable report: figures, their baselines and ratios, what each means."""
    m, s = report["machine"], report["settings"]
    lines = [
        "medagv-viz bench: planner speed beside baselines timed in this same process",
        f"  Python {m['python']}, numpy {m['numpy']}, numba {m['numba']}, {m['cpus']} CPUs, "
        f"load average {m['load_average_before']:.2f} before the run",
        f"  medians of {s['repeat']} runs; numba kernels warmed up before timing",
        "",
        "Maps (1 m cells for the random maps; start and goal moved to the nearest free cell)",
    ]
    for entry in report["maps"]:
        d = entry["map"]
        seed = f", seed {d['seed']}" if d["seed"] is not None else ""
        lines.append(
            f"  {d['name']:<15} {d['cols']}×{d['rows']} cells of {d['resolution_m']:g} m, "
            f"{d['occupied_cells']:,} wall cells, {d['circles']} circles{seed}, "
            f"start {tuple(d['start_cell'])} -> goal {tuple(d['goal_cell'])} (row, col)"
        )
    lines += [
        "",
        "Initial plan: a fresh planner each run; ms = median, exp = cells (states) expanded",
        f"  {'map':<15} {'model':<9} {'states':>9} {'D* ms':>8} {'D* exp':>9} {'A* ms':>8} "
        f"{'A* exp':>9} {'D*/A*':>6} {'pya ms':>7} {'D*/pya':>7}",
    ]
    for entry in report["maps"]:
        for label, f in entry["models"].items():
            i, p = f["initial"], f["pyastar2d"]
            lines.append(
                f"  {entry['map']['name']:<15} {label:<9} {i['states']:>9,} "
                f"{_num(i['dstar_ms']):>8} {i['dstar_expanded']:>9,} {_num(i['astar_ms']):>8} "
                f"{i['astar_expanded']:>9,} {_x(i['ratio_dstar_astar']):>6} "
                f"{_num(p['ms']) if p else '-':>7} "
                f"{_x(p['ratio_dstar_pyastar2d']) if p else '-':>7}"
            )
    lines += [
        "",
        "Replanning, robot at the start: ms p50/p99 of D* notify_changed + replan(), beside A*",
        "from scratch on the same changed field; field = the cost-field update both need",
        f"  {'map':<15} {'model':<9} {'change':<17} {'n':>3} {'field p50':>9} {'D* p50':>8} "
        f"{'D* p99':>8} {'D* exp':>7} {'A* p50':>8} {'A* exp':>9} {'A*/D*':>8}",
    ]
    for entry in report["maps"]:
        for label, f in entry["models"].items():
            for name in SCENARIOS:
                r = f["replan"][name]
                lines.append(
                    f"  {entry['map']['name']:<15} {label:<9} {SCENARIO_TITLES[name]:<17} "
                    f"{r['changes']:>3} {_num(r['field_update_ms_p50']):>9} "
                    f"{_num(r['dstar_ms_p50']):>8} {_num(r['dstar_ms_p99']):>8} "
                    f"{_num(r['dstar_expanded_p50']):>7} {_num(r['astar_ms_p50']):>8} "
                    f"{_num(r['astar_expanded_p50']):>9} {_x(r['ratio_astar_dstar']):>8}"
                )
    lines += _real_map_lines(report)
    mem = report["memory"]
    lines += [
        "",
        f"Memory: D* Lite keeps {_num(mem['plain_2d_bytes_per_cell'])} bytes per cell on the "
        f"plain grid, {_num(mem['lattice_bytes_per_cell'])} on the heading lattice (8 states "
        "per cell)",
        "",
        f"Simulation: sim.step() timed over {_num(s['sim_seconds'])} s of sim time",
    ]
    for sim in report["simulation"]:
        lines.append(
            f"  {sim['name']:<27} {sim['pedestrians']:>2} pedestrians {sim['steps']:>5} steps "
            f"of {sim['dt_s']:g} s  {_num(sim['steps_per_s'], 0):>7} steps/s  ms/step p50 "
            f"{_num(sim['ms_per_step_p50'])} p99 {_num(sim['ms_per_step_p99'])}  "
            f"{sim['replans']} replans"
        )
    lines += ["", "Targets"]
    for t in report["targets"]:
        mark = {True: "✓", False: "✗", None: "-"}[t["met"]]
        value = "not run" if t["value"] is None else f"{_num(t['value'])} {t['unit']}"
        lines.append(f"  {mark} {t['target']}: {value} ({t['op']} {_num(t['limit'])} {t['unit']})")
    lines += ["", f"Cost check: D* and A* costs compared {report['cost_checks']} times"]
    if report["mismatches"]:
        lines.append(f"  ✗ {len(report['mismatches'])} MISMATCHES (a planner bug):")
        lines += [f"    {msg}" for msg in report["mismatches"]]
    else:
        lines.append("  ✓ identical every time (both are optimal under the same cost model)")
    lines += [
        "",
        "Notes",
        "  A* is this package's compiled A* with the same cost model: the from-scratch baseline",
        "  an incremental planner must beat on replans (A*/D* > 1× means D* is faster).",
        "  pyastar2d (C++) gets the same cell multipliers but prices diagonals like straight",
        "  steps and cuts corners: a speed reference on a simpler problem, plain 2D only.",
        "  'improved' adds the turn term (c > 0) and so searches the heading lattice.",
    ]
    if all(e["models"][PLAIN]["pyastar2d"] is None for e in report["maps"]):
        lines.append(
            "  pyastar2d is not installed (pip install 'medagv-viz[bench]'): no pya columns."
        )
    return "\n".join(lines)


def _real_map_lines(report: dict[str, Any]) -> list[str]:
    """The hospital legs, the distance figure, the large floor and the growth with size."""
    lines: list[str] = []
    if report.get("legs"):
        n = report["legs"][0]["events"]
        lines += [
            "",
            f"hospital_ward mission legs, improved model (heading lattice): a 0.3 m obstacle "
            f"dropped on the path, {n} events per leg",
            "(10-90 % along it, robot at the leg's start); D* = notify_changed + replan(), A* = "
            "from scratch; plan = D*'s initial plan, prep = prepare_repairs after it (once per "
            "goal)",
            f"  {'leg':<20} {'path m':>7} {'plan':>7} {'prep':>7} {'D* p50':>8} {'D* p99':>8} "
            f"{'D* exp':>8} {'A* p50':>8} {'A*/D*':>7}",
        ]
        for leg in report["legs"]:
            lines.append(
                f"  {leg['leg']:<20} {_num(leg['path_m'], 1):>7} {_num(leg['plan_ms']):>7} "
                f"{_num(leg['prepare_ms']):>7} {_num(leg['dstar_ms_p50']):>8} "
                f"{_num(leg['dstar_ms_p99']):>8} {_num(leg['dstar_expanded_p50']):>8} "
                f"{_num(leg['astar_ms_p50']):>8} {_x(leg['ratio_astar_dstar']):>7}"
            )
        lines += [
            "",
            "Repair against the distance from the change to the robot (the legs' events, "
            "equal-count groups)",
            f"  {'distance m':<14} {'n':>3} {'D* p50 ms':>10} {'D* exp p50':>11}",
        ]
        for d in report["distance"]:
            span = f"{d['distance_m_lo']:.1f}-{d['distance_m_hi']:.1f}"
            lines.append(
                f"  {span:<14} {d['events']:>3} {_num(d['dstar_ms_p50']):>10} "
                f"{_num(d['expanded_p50']):>11}"
            )
    lines += _live_frame_lines(report.get("live_frames"))
    c = report.get("live_click")
    if c:
        lines += [
            "",
            f"Live click -> new path, server side, drawing excluded (hospital_ward, the app's "
            f"simulation): {c['clicks']} clicks of a {c['radius_m']:g} m obstacle 2-8 m ahead "
            "on the path, 1 s of driving apart",
            "(submit -> Replanned event: field, D* repair, smoothing); A* = from scratch on the "
            "same field",
            f"  wall p50 {_num(c['ms_p50'])} ms, p99 {_num(c['ms_p99'])} ms; thread CPU p50 "
            f"{_num(c['cpu_ms_p50'])} ms, p99 {_num(c['cpu_ms_p99'])} ms; D* replan p50 "
            f"{_num(c['replan_ms_p50'])} ms; A* p50 {_num(c['astar_ms_p50'])} ms, A*/D* "
            f"{_x(c['ratio_astar_dstar'])}",
        ]
    f = report.get("floor")
    if f:
        d = f["map"]
        lines += [
            "",
            f"{d['name']} floor plan ({d['cols']}×{d['rows']} cells of {d['resolution_m']:g} m, "
            f"{f['path_cells']} path cells), improved model: initial plan, median",
            f"  D* {_num(f['dstar_ms'])} ms, {f['dstar_expanded']:,} expanded; A* "
            f"{_num(f['astar_ms'])} ms, {f['astar_expanded']:,} expanded; D*/A* "
            f"{_x(f['ratio_dstar_astar'])}",
            f"  planner + field memory: {_num(f['lattice_bytes_per_cell'])} B/cell on the "
            f"lattice, {_num(f['plain_bytes_per_cell'])} B/cell plain (allocated)",
        ]
        if f.get("lattice_resident_bytes_per_cell") is not None:
            lines.append(
                f"  of which written after the plan (resident pages): "
                f"{_num(f['lattice_resident_bytes_per_cell'])} B/cell on the lattice, "
                f"{_num(f['plain_resident_bytes_per_cell'])} B/cell plain"
            )
        if f.get("lattice_prepared_bytes_per_cell") is not None:
            lines.append(
                f"  after prepare_repairs (focused repairs, as in the live app; no target): "
                f"{_num(f['lattice_prepared_bytes_per_cell'])} B/cell on the lattice, "
                f"{_num(f['plain_prepared_bytes_per_cell'])} B/cell plain (allocated)"
            )
        sm = f.get("smoothing")
        if sm:
            lines.append(
                f"  smoothing that path ({sm['points']:,} points, {_num(sm['length_m'], 1)} m): "
                f"{_num(sm['ms_p50'])} ms, {sm['refits']} refits"
                f"{', fell back to the polyline' if sm['fallback'] else ''}; the bare cubic "
                f"spline through the same points {_num(sm['bare_spline_ms_p50'])} ms: "
                f"{_x(sm['ratio_to_bare_spline'])}"
            )
        p = f["process"]
        if p:
            lines.append(
                f"  process peak RSS of one improved plan: {_num(p['floor_mb'], 0)} MB, "
                f"paper_100 {_num(p['paper_100_mb'], 0)} MB: +{_num(p['delta_mb'], 0)} MB"
            )
    if report.get("scaling"):
        lines += [
            "",
            "Growth with map size (floor plans at 0.05 m): initial plan and the median of 5 "
            "obstacle-on-path repairs right after it, then prepare_repairs (once per goal) and",
            "the same 5 repairs prepared (A*/repair < 1x: the repair is slower than A* from "
            "scratch)",
            f"  {'cells':>10} {'model':<9} {'D* ms':>8} {'D* exp':>10} {'A* ms':>8} "
            f"{'repair p50':>10} {'A*/repair':>9} {'prep ms':>8} {'prepared':>9} {'A*/prep':>8}",
        ]
        for r in report["scaling"]:
            lines.append(
                f"  {r['cells']:>10,} {r['model']:<9} {_num(r['dstar_ms']):>8} "
                f"{r['dstar_expanded']:>10,} {_num(r['astar_ms']):>8} "
                f"{_num(r['repair_ms_p50']):>10} {_x(r['ratio_astar_repair']):>9} "
                f"{_num(r['prepare_ms']):>8} {_num(r['prepared_repair_ms_p50']):>9} "
                f"{_x(r['ratio_astar_prepared']):>8}"
            )
    return lines


def _live_frame_lines(f: dict[str, Any] | None) -> list[str]:
    """The live view's frames while obstacles are clicked onto the path."""
    if not f:
        return []
    return [
        "",
        f"Live view frames (hospital_ward, the app's own thread at 1x and 30 fps, no "
        f"browser): {f['frames']} frames, an obstacle clicked onto the path ahead every second "
        f"({f['clicks']} clicks drawn)",
        "(a frame = one tick of the simulation thread, the sim steps due and their events, or "
        "the edits of a click done between ticks; then drawing)",
        f"  every frame: p50 {_num(f['ms_p50'])} ms, p99 {_num(f['ms_p99'])} ms; "
        f"{f['replan_frames']} frames with a replan: p50 {_num(f['replan_ms_p50'])} ms, "
        f"p99 {_num(f['replan_ms_p99'])} ms, max {_num(f['replan_ms_max'])} ms, "
        f"{f['over_33_ms']} over 33 ms; the frame after each: max "
        f"{_num(f.get('after_replan_ms_max'))} ms",
        f"  in those: the planner p50 {_num(f['replan_plan_ms_p50'])} ms, drawing p50 "
        f"{_num(f['replan_draw_ms_p50'])} ms (the rest: field update, notify, smoothing); "
        f"click -> path drawn p50 {_num(f['click_ms_p50'])} ms, p99 {_num(f['click_ms_p99'])} "
        "ms",
    ]


def _parse_sizes(text: str) -> list[int]:
    try:
        sizes = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < MIN_SIZE or max(sizes) ** 2 > MAX_CELLS:
        raise UsageError(
            f"--sizes {text!r}: expected comma-separated map sides in {MIN_SIZE}.."
            f"{math.isqrt(MAX_CELLS)}, "
            "e.g. --sizes 100,500,1000"
        )
    return sizes


def add_bench_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="time the planners against from-scratch A* and pyastar2d")
    p.add_argument("--sizes", help="sides of the random maps (default 100,500,1000)")
    p.add_argument(
        "--repeat", type=integer(1, 1000), help="runs per initial-plan figure (default 5)"
    )
    p.add_argument(
        "--quick", action="store_true", help="a smoke run: sizes 100,200, repeat 2, 5 s simulations"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    """Run the benchmark and print it; exit code 1 if D* and A* ever disagreed on a cost."""
    default_sizes = QUICK_SIZES if args.quick else DEFAULT_SIZES
    sizes = _parse_sizes(args.sizes) if args.sizes else list(default_sizes)
    repeat = args.repeat if args.repeat is not None else (2 if args.quick else 5)

    def live_frames() -> dict[str, Any]:
        print("bench: hospital_ward live view frames (the app at 1x, no browser)", file=sys.stderr)
        from medagv_viz.app import live_frame_figures  # viser: only once the figures need it

        return live_frame_figures(load_ward("hospital_ward"), clicks=5 if args.quick else 20)

    report = run_all(
        sizes,
        repeat=repeat,
        sim_seconds=5.0 if args.quick else 20.0,
        events=5 if args.quick else 20,
        scale_sizes=() if args.quick else SCALE_SIZES,
        progress=lambda msg: print(f"bench: {msg}", file=sys.stderr, flush=True),
        live_frames=live_frames,
    )
    if args.json:
        print_json(report)
    else:
        print(format_report(report))
    return 1 if report["mismatches"] else 0

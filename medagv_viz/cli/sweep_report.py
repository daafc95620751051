"""`medagv-viz sweep-report`: a sweep's means per setting with 95% CIs, its Pareto front
(heading change vs threat exposure vs length) as a figure, and each planner's best settings."""

from __future__ import annotations

import argparse
import math
from typing import Any

from medagv_viz.cli._common import UsageError, print_json


def add_sweep_report_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep-report", help="summarise a sweep's Parquet output")
    p.add_argument("results", metavar="RESULTS.parquet")
    p.add_argument("--plot", metavar="DIR", help="write pareto.png and pareto.svg into DIR")
    p.add_argument("--json", action="store_true", help="settings, front and best as JSON")
    p.set_defaults(run=run_sweep_report)


def _num(value: float, ci: float | None = None, digits: int = 1) -> str:
    if value is not None and math.isinf(value):
        return "inf"
    if value is None or not math.isfinite(value):
        return "-"
    if ci is None or not math.isfinite(ci):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f}±{ci:.{digits}f}"


def _setting(entry: dict[str, Any], columns: tuple[str, ...]) -> str:
    return " ".join(
        f"{c}={entry[c]:g}" if isinstance(entry[c], float) else f"{c}={entry[c]}"
        for c in columns
        if c != "planner"
    )


def run_sweep_report(args: argparse.Namespace) -> int:
    try:
        from medagv_viz.experiments import SpecError, pareto_figure, sweep_report

        try:
            report = sweep_report(args.results)
            figures = pareto_figure(report, args.plot) if args.plot else []
        except SpecError as exc:
            raise UsageError(str(exc)) from None
    except ImportError as exc:
        extra = "plot" if exc.name == "matplotlib" else "sweep"
        raise UsageError(
            f'sweep-report needs {exc.name}: pip install "medagv-viz[{extra}]"'
        ) from None
    if args.json:
        print_json(
            {
                "settings": report.settings,
                "front": report.front,
                "best": report.best,
                "figures": [str(p) for p in figures],
            }
        )
        return 0
    cols = report.setting_columns
    front = set(report.front)
    print("Per setting: means over the runs that reached the goal, ± 95% CI (Student t)")
    print(
        f"{'planner':<11} {'setting':<34} {'runs':>5} {'reached':>7} {'heading°':>13} "
        f"{'threat':>13} {'length m':>13} {'turns':>10}  pareto"
    )
    for i, s in enumerate(report.settings):
        print(
            f"{s['planner']:<11} {_setting(s, cols):<34} {s['runs']:>5} "
            f"{100 * s['reached']:>6.0f}% "
            f"{_num(s['heading_change_deg'], s['heading_change_deg_ci']):>13} "
            f"{_num(s['threat_exposure'], s['threat_exposure_ci'], 2):>13} "
            f"{_num(s['length_m'], s['length_m_ci']):>13} "
            f"{_num(s['turns'], s['turns_ci']):>10}  {'*' if i in front else ''}"
        )
    print()
    print(f"Pareto front (heading change, threat exposure, length): {len(front)} settings")
    print()
    print("Best settings per planner")
    print(
        f"{'planner':<11} {'best by':<18} {'setting':<34} {'heading°':>9} {'threat':>8} "
        f"{'length m':>9}"
    )
    for b in report.best:
        print(
            f"{b['planner']:<11} {b['criterion']:<18} {_setting(b, cols):<34} "
            f"{_num(b['heading_change_deg']):>9} {_num(b['threat_exposure'], None, 2):>8} "
            f"{_num(b['length_m']):>9}"
        )
    for p in figures:
        print(f"wrote {p}")
    return 0

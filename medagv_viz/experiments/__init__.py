"""Experiments: the paper's comparison and the benchmark: plain results, no parsing, no printing."""

from medagv_viz.experiments._bench import (
    DEFAULT_SIZES,
    IMPROVED,
    MIN_SIZE,
    PAPER_SIM,
    PLAIN,
    QUICK_SIZES,
    SCENARIO_TITLES,
    SCENARIOS,
    BenchMap,
    CostCheck,
    build_report,
    model_figures,
    random_map,
    run_all,
    ward_map,
    with_crossing_pedestrians,
)
from medagv_viz.experiments._compare import PLANNERS, claim_holds, compare, evaluation_field

__all__ = [
    "DEFAULT_SIZES",
    "IMPROVED",
    "MIN_SIZE",
    "PAPER_SIM",
    "PLAIN",
    "PLANNERS",
    "QUICK_SIZES",
    "SCENARIOS",
    "SCENARIO_TITLES",
    "BenchMap",
    "CostCheck",
    "build_report",
    "claim_holds",
    "compare",
    "evaluation_field",
    "model_figures",
    "random_map",
    "run_all",
    "ward_map",
    "with_crossing_pedestrians",
]

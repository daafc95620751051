"""What the command-line tools share: argument parsers for world points and weights, the
bundled maps, and turning any input error into one line and exit code 2."""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from medagv_viz.planning import CostModel, PlanningError
from medagv_viz.ward import (
    PRESETS,
    THREAT_MODELS,
    TURN_MODELS,
    PlannerDefaults,
    Ward,
    WardFormatError,
    load_ward,
)

DEFAULT_MAP = "hospital_ward"


class UsageError(ValueError):
    """Bad command-line input; printed as one line, exit code 2."""


class StderrHandler(logging.Handler):
    """Prints log records as `medagv-viz: message` to the current stderr (looked up at each
    record, so that a redirected stderr is honoured)."""

    def emit(self, record: logging.LogRecord) -> None:
        print(f"medagv-viz: {record.getMessage()}", file=sys.stderr, flush=True)


def run_guarded(main: Callable[[], int]) -> int:
    """Run a command; input errors become one line on stderr and exit code 2."""
    try:
        return main()
    except (UsageError, WardFormatError, PlanningError) as exc:
        print(f"medagv-viz: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def parse_point(text: str, option: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(
            f"{option} {text!r}: expected X,Y in metres, e.g. {option} 9.5,9.5"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise UsageError(f"{option} {text!r}: coordinates must be finite numbers")
    return (x, y)


def parse_weights(text: str) -> tuple[float, float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or any(not math.isfinite(v) or v < 0 for v in values):
        raise UsageError(
            f"--weights {text!r}: expected four numbers >= 0 A,B,C,D, e.g. 1,1,0.5,0.1"
        )
    if values[0] <= 0:
        raise UsageError(f"--weights {text!r}: A (the cost-so-far weight) must be > 0")
    return values


def open_map(path: str) -> Ward:
    return load_ward(Path(path))


def add_model_options(parser: argparse.ArgumentParser) -> None:
    """The planner options `plan`, `simulate` and `serve` share."""
    parser.add_argument(
        "--planner",
        choices=PRESETS,
        default=None,
        help="planner preset (default: the map's)",
    )
    parser.add_argument(
        "--weights",
        help="A,B,C,D: the paper's weights a (cost so far), b (heuristic), c (turn: metres "
        "per radian turned, or per metre and radian deviated with --turn deviation), "
        "d (threat: extra metres per metre travelled and unit of threat)",
    )
    parser.add_argument("--diagonal", type=float, help="diagonal step cost (default 1.41)")
    parser.add_argument("--threat", choices=THREAT_MODELS, help="threat model, eq. (1)")
    parser.add_argument("--turn", choices=TURN_MODELS, help="turn model (eq. 4)")
    parser.add_argument("--threat-margin", type=float, help="threat margin in metres")


def planner_defaults(ward: Ward, args: argparse.Namespace) -> PlannerDefaults:
    """The map's planner defaults with the command line's overrides applied."""
    d = ward.planner
    changes: dict[str, Any] = {}
    if args.planner:
        changes["preset"] = args.planner
    if args.weights:
        changes["weights"] = parse_weights(args.weights)
    if args.diagonal is not None:
        if not 1.0 <= args.diagonal <= 2.0:
            raise UsageError(f"--diagonal {args.diagonal}: expected a number in [1, 2]")
        changes["diagonal"] = args.diagonal
    if args.threat:
        changes["threat"] = args.threat
    if args.turn:
        changes["turn"] = args.turn
    if args.threat_margin is not None:
        if args.threat_margin < 0:
            raise UsageError(f"--threat-margin {args.threat_margin}: expected a number >= 0")
        changes["threat_margin"] = args.threat_margin
    return PlannerDefaults(**{**d.__dict__, **changes})


def cost_model(defaults: PlannerDefaults, robot_radius: float) -> CostModel:
    return CostModel.preset(defaults.preset, defaults, robot_radius)


def to_jsonable(value: Any) -> Any:
    """numpy arrays and scalars to lists and numbers; non-finite floats to null."""
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj: Any) -> None:
    print(json.dumps(to_jsonable(obj), separators=(",", ":")))

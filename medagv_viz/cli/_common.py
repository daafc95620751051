"""What the command-line tools share: argument parsers for world points and weights, the
bundled maps, and turning any input error into one line and exit code 2."""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from medagv_viz.planning import CostModel, PlanningError
from medagv_viz.sessions import RecordingError, SessionFormatError, check_record_dir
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
MAX_LENGTH_M = 1000.0  # radii and margins: beyond a kilometre is a typo, not a ward


class UsageError(ValueError):
    """Bad command-line input; printed as one line, exit code 2."""


class StderrHandler(logging.Handler):
    """Prints log records as `medagv-viz: message` to the current stderr (looked up at each
    record, so that a redirected stderr is honoured)."""

    def emit(self, record: logging.LogRecord) -> None:
        print(f"medagv-viz: {record.getMessage()}", file=sys.stderr, flush=True)


class Parser(argparse.ArgumentParser):
    """argparse with two fixes: a value that starts like a negative number (`-3.5,2`,
    `-1,1,0,0`) is a value, not an option (ROS maps have negative origins), and a usage
    error is one line, like every other input error."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # argparse only takes plain numbers (`-3.5`) for values; no option of ours starts
        # with a digit or a dot, so anything like `-3.5,2` or `-.5,1e3` is a value.
        self._negative_number_matcher = re.compile(r"^-\.?\d")
        self._has_negative_number_optionals: list[Any] = []

    def error(self, message: str) -> Any:
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def run_guarded(main: Callable[[], int]) -> int:
    """Run a command; input errors become one line on stderr and exit code 2."""
    try:
        return main()
    except (UsageError, WardFormatError, PlanningError, SessionFormatError, RecordingError) as exc:
        print(f"medagv-viz: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    allow_inf: bool = False,
) -> Callable[[str], float]:
    """An argparse `type`: a finite number (or +inf when `allow_inf`) within the bounds."""
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"<= {high:g}")
    expected = "a number" + (" " + " and ".join(parts) if parts else "")
    if allow_inf:
        expected += " (or inf)"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}") from None
        ok = math.isfinite(value) or (allow_inf and value == math.inf)
        ok = ok and (low is None or (value > low if low_open else value >= low))
        ok = ok and (high is None or value <= high)
        if not ok:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
        return value

    return parse


def integer(low: int | None = None, high: int | None = None) -> Callable[[str], int]:
    """An argparse `type`: a whole number within [low, high]."""
    if low is not None and high is not None and high < 2**62:
        expected = f"a whole number in {low}..{high}"
    elif low is not None:
        expected = f"a whole number >= {low}"
    else:
        expected = "a whole number"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
        return value

    return parse


SEED = integer(0, 2**63 - 1)
UNTIL = number(0.0, low_open=True, allow_inf=True)


def record_dir(text: str | None, option: str = "--record") -> Path | None:
    """The `--record` directory, checked (created if missing) before any work starts."""
    if text is None:
        return None
    try:
        return check_record_dir(text)
    except RecordingError as exc:
        raise UsageError(f"{option} {text!r}: {exc}") from None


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


def add_endpoint_options(parser: argparse.ArgumentParser) -> None:
    """--start / --goal for the commands that run a simulation (maps without places)."""
    parser.add_argument("--start", help="X,Y in world metres (default: the map's start place)")
    parser.add_argument("--goal", help="X,Y in world metres (default: the map's mission)")


def free_point(ward: Ward, text: str, option: str) -> tuple[float, float]:
    """A world point on the map and outside its walls, or one line saying which it is not."""
    x, y = parse_point(text, option)
    frame = ward.frame
    if not frame.contains_point(x, y):
        raise UsageError(
            f"{option} {text}: outside the map (x in [{frame.origin[0]:g}, "
            f"{frame.origin[0] + frame.width_m:g}], y in [{frame.origin[1]:g}, "
            f"{frame.origin[1] + frame.height_m:g}])"
        )
    if ward.occupied[frame.world_to_cell(x, y)]:
        raise UsageError(f"{option} {text}: inside a wall of {ward.source or ward.name}")
    return (x, y)


def endpoints(
    ward: Ward, args: argparse.Namespace
) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    """The --start / --goal overrides; a map without the places needs them."""
    start = None if args.start is None else free_point(ward, args.start, "--start")
    goal = None if args.goal is None else free_point(ward, args.goal, "--goal")
    where = ward.source or ward.name
    if start is None and "start" not in ward.places:
        raise UsageError(f"{where}: the map has no 'start' place; pass --start X,Y")
    stops = [stop.place for stop in ward.mission] or ["goal"]
    missing = [place for place in stops if place not in ward.places]
    if goal is None and missing:
        raise UsageError(f"{where}: the map has no {missing[0]!r} place; pass --goal X,Y")
    return start, goal


def open_map(path: str) -> Ward:
    """A map file or a bundled map's name (`paper_100`)."""
    return load_ward(path)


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
    parser.add_argument(
        "--diagonal", type=number(1.0, 2.0), help="diagonal step cost in [1, 2] (default 1.41)"
    )
    parser.add_argument("--threat", choices=THREAT_MODELS, help="threat model, eq. (1)")
    parser.add_argument("--turn", choices=TURN_MODELS, help="turn model (eq. 4)")
    parser.add_argument(
        "--threat-margin", type=number(0.0, MAX_LENGTH_M), help="threat margin in metres"
    )


def planner_defaults(ward: Ward, args: argparse.Namespace) -> PlannerDefaults:
    """The map's planner defaults with the command line's overrides applied."""
    d = ward.planner
    changes: dict[str, Any] = {}
    if args.planner:
        changes["preset"] = args.planner
    if args.weights:
        changes["weights"] = parse_weights(args.weights)
    if args.diagonal is not None:
        changes["diagonal"] = args.diagonal
    if args.threat:
        changes["threat"] = args.threat
    if args.turn:
        changes["turn"] = args.turn
    if args.threat_margin is not None:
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

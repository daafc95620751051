"""The one in-memory model of a ward that every map format loads into."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from medagv_viz.ward._grid import GridFrame
from medagv_viz.ward._options import (
    COST_FORMS,
    HEURISTICS,
    PRESETS,
    THREAT_MODELS,
    TURN_MODELS,
    CostForm,
    CrowdModel,
    Heuristic,
    PedestrianMode,
    Preset,
    ThreatModel,
    TurnModel,
)

Point = tuple[float, float]
MAX_LENGTH_M = 1000.0  # radii and margins beyond a kilometre are typos, not wards


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


class WardFormatError(ValueError):
    """A map file that cannot be read; the message is one line naming file, field and fix."""


@dataclass(frozen=True)
class Circle:
    """A circular obstacle in world metres (the paper's obstacle model)."""

    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class Pedestrian:
    """A person who walks a route and does not avoid the AGV.

    `mode`: "loop" walks the route and back to its first point, "bounce" walks it back and
    forth, "random" wanders from the first point, "manual" stands until moved by the user.
    """

    name: str
    route: tuple[Point, ...]
    speed: float = 1.0
    mode: PedestrianMode = "bounce"
    radius: float = 0.3


@dataclass(frozen=True)
class AgvSpec:
    """The AGV's body and limits (SI units, radians)."""

    radius: float = 0.35
    max_speed: float = 1.0
    max_accel: float = 0.8
    max_yaw_rate: float = 1.5
    sensor_range: float = 3.0


@dataclass(frozen=True)
class PlannerDefaults:
    """The planner settings a map asks for; the CLI and the panel may override them.

    `weights` are the paper's (a, b, c, d): cost-so-far, heuristic, turn and threat, in
    physical units (see `CostModel`): c in metres per radian turned, d per metre travelled
    (dimensionless); `threat_margin` is in metres. `cost_form` "paper" reads eqs (5)/(9)
    literally (turn and threat as per-node terms of f, not edge costs); `heuristic` is the
    traditional baseline's ("euclidean": eq. 6, with sqrt 2 diagonals; the improved planner
    keeps eq. 8's octile).
    """

    preset: Preset = "improved"
    weights: tuple[float, float, float, float] = (1.0, 1.0, 0.5, 0.1)
    threat: ThreatModel = "decay"
    threat_margin: float = 2.0
    turn: TurnModel = "angle"
    diagonal: float = 1.41
    cost_form: CostForm = "edge"
    heuristic: Heuristic = "octile"

    def __post_init__(self) -> None:
        """Settings also arrive from session logs and the panel: refuse what the cost model
        cannot price, with the field's name."""
        for name, options in (
            ("preset", PRESETS),
            ("threat", THREAT_MODELS),
            ("turn", TURN_MODELS),
            ("cost_form", COST_FORMS),
            ("heuristic", HEURISTICS),
        ):
            if getattr(self, name) not in options:
                raise ValueError(
                    f"{name}: expected one of {', '.join(options)}, got {getattr(self, name)!r}"
                )
        w = self.weights
        numbers = isinstance(w, tuple) and len(w) == 4 and all(_finite(v) for v in w)
        if not numbers or not all(0 <= v <= 1e6 for v in w):
            raise ValueError(f"weights: expected four numbers in [0, 1e6] (a, b, c, d), got {w!r}")
        if not w[0] > 0:
            raise ValueError(f"weights: a (cost so far) must be > 0, got {w[0]!r}")
        if not (_finite(self.threat_margin) and 0 <= self.threat_margin <= MAX_LENGTH_M):
            raise ValueError(
                f"threat_margin: expected metres in [0, {MAX_LENGTH_M:g}], "
                f"got {self.threat_margin!r}"
            )
        if not (_finite(self.diagonal) and 1.0 <= self.diagonal <= 2.0):
            raise ValueError(f"diagonal: expected a number in [1, 2], got {self.diagonal!r}")


@dataclass(frozen=True)
class Stop:
    """A mission stop: a named place and how long the AGV dwells there (s)."""

    place: str
    dwell: float = 0.0


@dataclass(frozen=True, eq=False)
class Ward:
    """A ward: an occupancy grid in metres plus what the paper's scenarios put on it.

    `occupied` is `[row, col]` with row 0 at the bottom (see `GridFrame`); it holds walls and
    raster obstacles only. Circles are kept as shapes so that they can be drawn, moved and
    rasterised by the cost model. `unknown_obstacles` (the construction site) and
    `dynamic_obstacles` (the paper's black circles, in the order Figs 6-9 add them) are
    missing from the static map and only enter the planner's map once the AGV senses them.
    """

    name: str
    frame: GridFrame
    occupied: NDArray[np.bool_]
    static_obstacles: tuple[Circle, ...] = ()
    unknown_obstacles: tuple[Circle, ...] = ()
    dynamic_obstacles: tuple[Circle, ...] = ()
    places: dict[str, Point] = field(default_factory=dict)
    pedestrians: tuple[Pedestrian, ...] = ()
    agv: AgvSpec = AgvSpec()
    planner: PlannerDefaults = PlannerDefaults()
    mission: tuple[Stop, ...] = ()
    crowd: CrowdModel = "oblivious"
    source: Path | None = None

    def __post_init__(self) -> None:
        if self.occupied.shape != self.frame.shape or self.occupied.dtype != np.bool_:
            raise ValueError(
                f"occupied must be a bool array of shape {self.frame.shape}, "
                f"got {self.occupied.dtype} {self.occupied.shape}"
            )

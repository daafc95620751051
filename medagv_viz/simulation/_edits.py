"""Edits to a running simulation: frozen messages, the single source of truth for the edit API,
the browser's callbacks and the session log alike."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from medagv_viz.ward import (
    PEDESTRIAN_MODES,
    PRESETS,
    THREAT_MODELS,
    TURN_MODELS,
    PedestrianMode,
    Preset,
    ThreatModel,
    TurnModel,
    literal_choices,
)

MAX_RADIUS_M = 1000.0  # an obstacle wider than a kilometre is a typo, not an edit
MAX_PEDESTRIAN_RADIUS_M = 5.0
MAX_PEDESTRIAN_SPEED = 10.0  # m/s: faster than any walker


class EditRefused(ValueError):
    """An edit that would break the world (an obstacle on the AGV, a point off the map)."""


def _finite(edit: object, name: str, low: float | None = None, high: float | None = None) -> None:
    """Refuse a field that is not a finite number within (low, high]: edits arrive from
    browsers and session logs, where anything can be written."""
    value = getattr(edit, name)
    kind = type(edit).__name__
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise EditRefused(f"{kind}.{name}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise EditRefused(f"{kind}.{name}: expected a finite number, got {value!r}")
    if low is not None and not value > low:
        raise EditRefused(f"{kind}.{name}: expected a number > {low:g}, got {value!r}")
    if high is not None and value > high:
        raise EditRefused(f"{kind}.{name}: expected a number <= {high:g}, got {value!r}")
    object.__setattr__(edit, name, float(value))


def _name(edit: object) -> None:
    value = edit.name  # type: ignore[attr-defined]
    if not isinstance(value, str):
        raise EditRefused(f"{type(edit).__name__}.name: expected a string, got {value!r}")


@dataclass(frozen=True)
class AddObstacle:
    """Drop a static circular obstacle that the AGV knows of at once."""

    x: float
    y: float
    radius: float

    def __post_init__(self) -> None:
        _finite(self, "x")
        _finite(self, "y")
        _finite(self, "radius", 0.0, MAX_RADIUS_M)


@dataclass(frozen=True)
class RemoveObstacle:
    """Remove the removable obstacle (user-added or static circle) nearest to (x, y)."""

    x: float
    y: float
    reach: float = 1.0

    def __post_init__(self) -> None:
        _finite(self, "x")
        _finite(self, "y")
        _finite(self, "reach", 0.0, MAX_RADIUS_M)


@dataclass(frozen=True)
class AddPedestrian:
    """A person standing at (x, y) until moved (mode "manual") or wandering ("random")."""

    x: float
    y: float
    name: str = ""
    mode: PedestrianMode = "manual"
    speed: float = 1.0
    radius: float = 0.3

    def __post_init__(self) -> None:
        _finite(self, "x")
        _finite(self, "y")
        _name(self)
        if self.mode not in PEDESTRIAN_MODES:
            raise EditRefused(
                f"AddPedestrian.mode: expected one of {', '.join(PEDESTRIAN_MODES)}, "
                f"got {self.mode!r}"
            )
        _finite(self, "speed", 0.0, MAX_PEDESTRIAN_SPEED)
        _finite(self, "radius", 0.0, MAX_PEDESTRIAN_RADIUS_M)


@dataclass(frozen=True)
class MovePedestrian:
    """Put a pedestrian at (x, y). `held` keeps it there, as while the user drags it."""

    name: str
    x: float
    y: float
    held: bool = True

    def __post_init__(self) -> None:
        _name(self)
        _finite(self, "x")
        _finite(self, "y")
        if not isinstance(self.held, bool):
            raise EditRefused(f"MovePedestrian.held: expected true or false, got {self.held!r}")


@dataclass(frozen=True)
class ReleasePedestrian:
    """The user let go of a pedestrian: it resumes its own walk from where it stands."""

    name: str

    def __post_init__(self) -> None:
        _name(self)


@dataclass(frozen=True)
class RemovePedestrian:
    name: str

    def __post_init__(self) -> None:
        _name(self)


def _yaw(edit: object, name: str = "yaw") -> None:
    """A finite heading (rad), wrapped into [-pi, pi] only when outside it: wrapping an angle
    already inside would change its last digits, and a replayed log must rebuild the edit
    exactly."""
    _finite(edit, name)
    value = getattr(edit, name)
    if not -math.pi <= value <= math.pi:
        object.__setattr__(edit, name, (value + math.pi) % (2 * math.pi) - math.pi)


@dataclass(frozen=True)
class SetGoal:
    """Drive to (x, y) instead of the rest of the mission; with `yaw` (rad, as RViz's 2D Nav
    Goal), turn in place to face it on arrival."""

    x: float
    y: float
    yaw: float | None = None

    def __post_init__(self) -> None:
        _finite(self, "x")
        _finite(self, "y")
        if self.yaw is not None:
            _yaw(self)


@dataclass(frozen=True)
class SetAgvPose:
    """Put the AGV, at rest, at (x, y) facing `yaw` (rad), as RViz's 2D Pose Estimate does;
    the planner replans from there."""

    x: float
    y: float
    yaw: float

    def __post_init__(self) -> None:
        _finite(self, "x")
        _finite(self, "y")
        _yaw(self)


@dataclass(frozen=True)
class SetPlanner:
    """Switch the planner preset and, optionally, its weights and models."""

    preset: Preset = "improved"
    weights: tuple[float, float, float, float] | None = None
    threat: ThreatModel | None = None
    turn: TurnModel | None = None

    def __post_init__(self) -> None:
        if self.weights is not None:
            _weights(self.weights)
            object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        if self.preset not in PRESETS:
            raise EditRefused(f"unknown planner preset {self.preset!r}; use one of {PRESETS}")
        if self.threat is not None and self.threat not in THREAT_MODELS:
            raise EditRefused(f"unknown threat model {self.threat!r}; use one of {THREAT_MODELS}")
        if self.turn is not None and self.turn not in TURN_MODELS:
            raise EditRefused(f"unknown turn model {self.turn!r}; use one of {TURN_MODELS}")


def _weights(weights: Any) -> None:
    """The paper's (a, b, c, d): finite, >= 0, a > 0 (it divides the heuristic weight)."""
    ok = isinstance(weights, list | tuple) and len(weights) == 4
    ok = ok and all(isinstance(w, int | float) and not isinstance(w, bool) for w in weights)
    if not ok:
        raise EditRefused(f"weights: expected four numbers a, b, c, d, got {weights!r}")
    if not all(math.isfinite(w) and 0 <= w <= 1e6 for w in weights):
        raise EditRefused(f"weights: each must be a finite number in [0, 1e6], got {weights!r}")
    if not weights[0] > 0:
        raise EditRefused(f"weights: a (cost so far) must be > 0, got {weights[0]!r}")


Edit = (
    AddObstacle
    | RemoveObstacle
    | AddPedestrian
    | MovePedestrian
    | ReleasePedestrian
    | RemovePedestrian
    | SetGoal
    | SetAgvPose
    | SetPlanner
)
EDIT_TYPES: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        AddObstacle,
        RemoveObstacle,
        AddPedestrian,
        MovePedestrian,
        ReleasePedestrian,
        RemovePedestrian,
        SetGoal,
        SetAgvPose,
        SetPlanner,
    )
}


def edit_to_dict(edit: Edit) -> dict[str, Any]:
    return {"type": type(edit).__name__, **asdict(edit)}


def edit_from_dict(data: dict[str, Any]) -> Edit:
    """Rebuild an edit from `edit_to_dict` output; ValueError names what is wrong."""
    if not isinstance(data, dict):
        raise ValueError(f"expected an edit object with a 'type', got {str(data)[:60]}")
    kind = data.get("type")
    cls = EDIT_TYPES.get(str(kind))
    if cls is None:
        raise ValueError(f"unknown edit type {kind!r}; expected one of {', '.join(EDIT_TYPES)}")
    names = {f.name for f in fields(cls)}
    extra = set(data) - names - {"type"}
    if extra:
        raise ValueError(f"{kind}: unknown field(s) {', '.join(sorted(extra))}")
    args = {k: v for k, v in data.items() if k != "type"}
    for name, allowed in literal_choices(cls).items():
        if name in args and args[name] not in allowed:
            choices = ", ".join(repr(v) for v in allowed)
            raise ValueError(f"{kind}: {name} {args[name]!r} is not one of {choices}")
    if isinstance(args.get("weights"), list):
        args["weights"] = tuple(args["weights"])
    try:
        return cls(**args)
    except TypeError as exc:
        raise ValueError(f"{kind}: {exc}") from None

"""Edits to a running simulation: frozen messages, the single source of truth for the edit API,
the browser's callbacks and the session log alike."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from medagv_viz.ward import (
    PRESETS,
    THREAT_MODELS,
    TURN_MODELS,
    PedestrianMode,
    Preset,
    ThreatModel,
    TurnModel,
    literal_choices,
)


class EditRefused(ValueError):
    """An edit that would break the world (an obstacle on the AGV, a point off the map)."""


@dataclass(frozen=True)
class AddObstacle:
    """Drop a static circular obstacle that the AGV knows of at once."""

    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class RemoveObstacle:
    """Remove the removable obstacle (user-added or static circle) nearest to (x, y)."""

    x: float
    y: float
    reach: float = 1.0


@dataclass(frozen=True)
class AddPedestrian:
    """A person standing at (x, y) until moved (mode "manual") or wandering ("random")."""

    x: float
    y: float
    name: str = ""
    mode: PedestrianMode = "manual"
    speed: float = 1.0
    radius: float = 0.3


@dataclass(frozen=True)
class MovePedestrian:
    """Put a pedestrian at (x, y). `held` keeps it there, as while the user drags it."""

    name: str
    x: float
    y: float
    held: bool = True


@dataclass(frozen=True)
class ReleasePedestrian:
    """The user let go of a pedestrian: it resumes its own walk from where it stands."""

    name: str


@dataclass(frozen=True)
class RemovePedestrian:
    name: str


@dataclass(frozen=True)
class SetGoal:
    """Drive to (x, y) instead of the rest of the mission."""

    x: float
    y: float


@dataclass(frozen=True)
class SetPlanner:
    """Switch the planner preset and, optionally, its weights and models."""

    preset: Preset = "improved"
    weights: tuple[float, float, float, float] | None = None
    threat: ThreatModel | None = None
    turn: TurnModel | None = None

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise EditRefused(f"unknown planner preset {self.preset!r}; use one of {PRESETS}")
        if self.threat is not None and self.threat not in THREAT_MODELS:
            raise EditRefused(f"unknown threat model {self.threat!r}; use one of {THREAT_MODELS}")
        if self.turn is not None and self.turn not in TURN_MODELS:
            raise EditRefused(f"unknown turn model {self.turn!r}; use one of {TURN_MODELS}")


Edit = (
    AddObstacle
    | RemoveObstacle
    | AddPedestrian
    | MovePedestrian
    | ReleasePedestrian
    | RemovePedestrian
    | SetGoal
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
        SetPlanner,
    )
}


def edit_to_dict(edit: Edit) -> dict[str, Any]:
    return {"type": type(edit).__name__, **asdict(edit)}


def edit_from_dict(data: dict[str, Any]) -> Edit:
    """Rebuild an edit from `edit_to_dict` output; ValueError names what is wrong."""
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

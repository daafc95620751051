"""Every option list of the project, written once: a `Literal` type and the tuple of its
values. The CLI's choices, the panel's dropdowns, TOML validation, the simulation's edits and
session-log validation all read them from here (the ward layer, so that every layer can)."""

from __future__ import annotations

from types import UnionType
from typing import Literal, Union, get_args, get_origin, get_type_hints

Preset = Literal["improved", "traditional", "astar"]
PRESETS: tuple[Preset, ...] = get_args(Preset)

ThreatModel = Literal["decay", "paper"]
THREAT_MODELS: tuple[ThreatModel, ...] = get_args(ThreatModel)

TurnModel = Literal["angle", "deviation"]
TURN_MODELS: tuple[TurnModel, ...] = get_args(TurnModel)

CostForm = Literal["edge", "paper"]  # eqs 5/9: turn and threat in the edges, or in f
COST_FORMS: tuple[CostForm, ...] = get_args(CostForm)

Heuristic = Literal["octile", "euclidean"]
HEURISTICS: tuple[Heuristic, ...] = get_args(Heuristic)

PedestrianMode = Literal["loop", "bounce", "random", "manual"]
PEDESTRIAN_MODES: tuple[PedestrianMode, ...] = get_args(PedestrianMode)

CrowdModel = Literal["oblivious", "social"]  # people never yield / social force (1995)
CROWD_MODELS: tuple[CrowdModel, ...] = get_args(CrowdModel)

SmoothingMethod = Literal["chord", "paper"]
SMOOTHING_METHODS: tuple[SmoothingMethod, ...] = get_args(SmoothingMethod)

Smoothing = Literal[SmoothingMethod, "none"]  # what a simulation may do: a method, or nothing
SMOOTHINGS: tuple[Smoothing, ...] = get_args(Smoothing)


def literal_choices(cls: type) -> dict[str, tuple[object, ...]]:
    """The fields of a dataclass typed with a `Literal` (or an optional one) and the values
    each allows (None included for an optional one): what a reader of a file must check."""
    out: dict[str, tuple[object, ...]] = {}
    for name, hint in get_type_hints(cls).items():
        if get_origin(hint) is Literal:
            out[name] = get_args(hint)
        elif get_origin(hint) in (Union, UnionType):
            args = get_args(hint)
            literals = [a for a in args if get_origin(a) is Literal]
            if len(literals) == 1 and len(args) == 2 and type(None) in args:
                out[name] = (*get_args(literals[0]), None)
    return out

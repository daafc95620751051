"""Simulation: the AGV drives, senses, meets pedestrians and replans; no display code."""

from medagv_viz.simulation._agv import AgvState, PathFollower, predict_stop_distance
from medagv_viz.simulation._edits import (
    EDIT_TYPES,
    AddObstacle,
    AddPedestrian,
    Edit,
    EditRefused,
    MovePedestrian,
    ReleasePedestrian,
    RemoveObstacle,
    RemovePedestrian,
    SetGoal,
    SetPlanner,
    edit_from_dict,
    edit_to_dict,
)
from medagv_viz.simulation._pedestrians import PedestrianAgent, PedestrianCrowd
from medagv_viz.simulation._world import Event, Outcome, SimConfig, Simulation

__all__ = [
    "EDIT_TYPES",
    "AddObstacle",
    "AddPedestrian",
    "AgvState",
    "Edit",
    "EditRefused",
    "Event",
    "MovePedestrian",
    "Outcome",
    "PathFollower",
    "PedestrianAgent",
    "PedestrianCrowd",
    "ReleasePedestrian",
    "RemoveObstacle",
    "RemovePedestrian",
    "SetGoal",
    "SetPlanner",
    "SimConfig",
    "Simulation",
    "edit_from_dict",
    "edit_to_dict",
    "predict_stop_distance",
]

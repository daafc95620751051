"""The ward: occupancy grids in metres, their formats (TOML, ROS map_server, MovingAI)."""

from medagv_viz.ward._bundled import bundled_maps, bundled_maps_dir, resolve_map
from medagv_viz.ward._grid import GridFrame
from medagv_viz.ward._load import load_scenarios, load_ward
from medagv_viz.ward._model import (
    AgvSpec,
    Circle,
    Pedestrian,
    PlannerDefaults,
    Point,
    Stop,
    Ward,
    WardFormatError,
)
from medagv_viz.ward._movingai import Scenario, movingai_cell
from medagv_viz.ward._options import (
    PEDESTRIAN_MODES,
    PRESETS,
    SMOOTHING_METHODS,
    SMOOTHINGS,
    THREAT_MODELS,
    TURN_MODELS,
    PedestrianMode,
    Preset,
    Smoothing,
    SmoothingMethod,
    ThreatModel,
    TurnModel,
    literal_choices,
)

__all__ = [
    "PEDESTRIAN_MODES",
    "PRESETS",
    "SMOOTHINGS",
    "SMOOTHING_METHODS",
    "THREAT_MODELS",
    "TURN_MODELS",
    "PedestrianMode",
    "Preset",
    "Smoothing",
    "SmoothingMethod",
    "ThreatModel",
    "TurnModel",
    "AgvSpec",
    "Circle",
    "GridFrame",
    "Pedestrian",
    "PlannerDefaults",
    "Point",
    "Scenario",
    "Stop",
    "Ward",
    "WardFormatError",
    "load_scenarios",
    "load_ward",
    "bundled_maps",
    "bundled_maps_dir",
    "resolve_map",
    "movingai_cell",
    "literal_choices",
]

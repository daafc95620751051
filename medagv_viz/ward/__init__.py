"""The ward: occupancy grids in metres, their formats (TOML, ROS map_server, MovingAI)."""

from medagv_viz.ward._grid import GridFrame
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

__all__ = [
    "AgvSpec",
    "Circle",
    "GridFrame",
    "Pedestrian",
    "PlannerDefaults",
    "Point",
    "Stop",
    "Ward",
    "WardFormatError",
]

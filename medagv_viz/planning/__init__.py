"""Planning: the cost model, the cost field, and the incremental and from-scratch planners."""

from medagv_viz.planning._export import (
    path_to_ros_json,
    quaternion_from_yaw,
    write_path,
    yaw_from_quaternion,
)
from medagv_viz.planning._field import CircleHandle, CostField, threat_cost
from medagv_viz.planning._metrics import PathMetrics, RunMetrics, path_metrics
from medagv_viz.planning._model import PRESETS, CostModel, Preset, ThreatModel, TurnModel
from medagv_viz.planning._planners import (
    AStar,
    Cell,
    DStarLite,
    Planner,
    PlanningError,
    PlanResult,
    Wavefront,
    heading_index,
    warm_up,
)
from medagv_viz.planning._smoothing import SMOOTHING_METHODS, SmoothedPath, smooth_path

__all__ = [
    "PRESETS",
    "SMOOTHING_METHODS",
    "PathMetrics",
    "RunMetrics",
    "SmoothedPath",
    "path_metrics",
    "path_to_ros_json",
    "quaternion_from_yaw",
    "write_path",
    "yaw_from_quaternion",
    "smooth_path",
    "AStar",
    "Cell",
    "CircleHandle",
    "CostField",
    "CostModel",
    "DStarLite",
    "Planner",
    "PlanningError",
    "PlanResult",
    "Preset",
    "ThreatModel",
    "TurnModel",
    "Wavefront",
    "heading_index",
    "threat_cost",
    "warm_up",
]

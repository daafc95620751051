"""Planning: the cost model, the cost field, and the incremental and from-scratch planners."""

from medagv_viz.planning._field import CircleHandle, CostField, threat_cost
from medagv_viz.planning._form_search import FormSearch, make_planner
from medagv_viz.planning._model import CostModel
from medagv_viz.planning._planners import (
    COMPILE_NOTICE,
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

__all__ = [
    "COMPILE_NOTICE",
    "AStar",
    "Cell",
    "CircleHandle",
    "CostField",
    "CostModel",
    "DStarLite",
    "FormSearch",
    "Planner",
    "PlanningError",
    "PlanResult",
    "Wavefront",
    "heading_index",
    "make_planner",
    "threat_cost",
    "warm_up",
]

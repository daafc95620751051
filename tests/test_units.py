"""Physical units: one ward, one route, whatever the grid resolution."""

from __future__ import annotations

import math

import numpy as np
import pytest

from medagv_viz.paths import path_metrics, smooth_path
from medagv_viz.planning import AStar, CostField, CostModel, DStarLite
from medagv_viz.ward import GridFrame, load_ward


def _paper_route(res: float) -> tuple[float, float]:
    """paper_100's circles rendered at `res`; the improved planner's smoothed route's
    (length m, total heading change deg)."""
    ward = load_ward("paper_100")
    frame = GridFrame(round(100 / res), round(100 / res), res)
    model = CostModel.preset("improved", ward.planner, ward.agv.radius)
    field = CostField(frame, np.zeros(frame.shape, dtype=bool), model, ward.static_obstacles)
    start = frame.world_to_cell(*ward.places["start"])
    goal = frame.world_to_cell(*ward.places["goal"])
    result = DStarLite(field).plan(start, goal, math.pi / 4)
    assert result.reachable
    smoothed = smooth_path(result.points, field, start_heading=math.pi / 4)
    metrics = path_metrics(smoothed.xy, field)
    return metrics.length_m, metrics.heading_change_deg


def test_same_route_at_1_05_and_025_m() -> None:
    routes = {res: _paper_route(res) for res in (1.0, 0.5, 0.25)}
    lengths = [length for length, _ in routes.values()]
    headings = [heading for _, heading in routes.values()]
    assert max(lengths) / min(lengths) <= 1.03, routes
    assert max(headings) / min(headings) <= 1.30, routes


@pytest.mark.parametrize("res", [1.0, 0.5, 0.1])
def test_costs_are_metres(res: float) -> None:
    """Two steps east then a 90 degree turn: 2 * res metres of travel plus c * pi / 2."""
    frame = GridFrame(4, 4, res)
    field = CostField(frame, np.zeros(frame.shape, bool), CostModel(c=0.5, turn="angle"))
    planner = AStar(field)
    result = planner.plan((0, 0), (0, 2), heading=math.pi / 2)  # facing north, goal east
    assert result.cost == pytest.approx(2 * res + 0.5 * math.pi / 2, abs=1e-5)
    dev = CostField(frame, np.zeros(frame.shape, bool), CostModel(c=0.5, turn="deviation"))
    # east then north to a goal north of the second cell: deviation pi/2 paid over res metres
    dplanner = DStarLite(dev)
    dplanner.plan((0, 0), (2, 1))
    cost = dplanner.path_cost(np.array([[0, 0], [0, 1], [1, 1], [2, 1]]))
    assert cost == pytest.approx(3 * res + 0.5 * res * math.pi / 2, abs=1e-5)

"""Path metrics on hand-made paths whose answers are known."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from medagv_viz.paths._metrics import PathMetrics, RunMetrics, path_metrics
from medagv_viz.planning._field import CostField, threat_cost
from medagv_viz.planning._model import CostModel
from medagv_viz.ward import Circle, GridFrame


def empty_field(res: float = 1.0, size: int = 20) -> CostField:
    frame = GridFrame(size, size, res)
    return CostField(frame, np.zeros(frame.shape, dtype=bool), CostModel(robot_radius=0.0))


def test_square_corner_is_one_turn_of_ninety_degrees() -> None:
    xy = [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [3.5, 0.5], [3.5, 1.5], [3.5, 2.5]]
    m = path_metrics(xy, empty_field())
    assert m.turns == 1
    assert m.heading_change_deg == pytest.approx(90.0)
    assert m.length_m == pytest.approx(5.0)
    assert m.max_curvature == pytest.approx(math.sqrt(2))  # (2.5,.5) (3.5,.5) (3.5,1.5)


def test_densely_sampled_bend_is_one_turn() -> None:
    r = 3.0
    a = np.linspace(0.0, math.pi / 2, 60)
    arc = np.column_stack((5 + r * np.sin(a), 5 + r * (1 - np.cos(a))))
    xy = np.vstack(([[2.0, 5.0]], arc, arc[-1] + [[0.0, 3.0]]))
    m = path_metrics(xy, empty_field())
    assert m.turns == 1
    assert m.heading_change_deg == pytest.approx(90.0)
    assert m.max_curvature == pytest.approx(1 / r, rel=1e-3)


def test_straight_path_has_no_turns_and_no_curvature() -> None:
    xy = np.column_stack((np.linspace(1, 9, 17), np.linspace(2, 6, 17)))
    m = path_metrics(xy, empty_field())
    assert m.turns == 0
    assert m.heading_change_deg == pytest.approx(0.0, abs=1e-9)
    assert m.max_curvature == pytest.approx(0.0, abs=1e-9)
    assert m.length_m == pytest.approx(math.hypot(8, 4))


def test_lengths_of_a_three_four_five_triangle() -> None:
    field = empty_field()
    assert path_metrics([[1, 1], [4, 5]], field).length_m == pytest.approx(5.0)
    legs = path_metrics([[1, 1], [4, 1], [4, 5]], field)
    assert legs.length_m == pytest.approx(7.0)
    closed = path_metrics([[1, 1], [4, 1], [4, 5], [1, 1]], field)
    assert closed.length_m == pytest.approx(12.0)
    assert closed.turns == 1  # two left turns with no straight vertex between: one run
    midpoints: list[list[float]] = [[1, 1], [2.5, 1], [4, 1], [4, 3], [4, 5], [2.5, 3], [1, 1]]
    with_midpoints = path_metrics(midpoints, field)
    assert with_midpoints.turns == 2
    assert with_midpoints.length_m == pytest.approx(12.0)
    # exterior angles: 90 at (4, 1); at (4, 5) 180 less the interior angle atan(3 / 4)
    assert closed.heading_change_deg == pytest.approx(90 + 180 - math.degrees(math.atan2(3, 4)))


def test_consecutive_turns_the_same_way_merge_and_alternating_ones_do_not() -> None:
    field = empty_field()
    # east, north-east, north: one 90-degree turn made of two 45-degree vertices
    assert path_metrics([[1, 1], [2, 1], [3, 2], [3, 3]], field).turns == 1
    # a staircase: left, right, left, right
    stairs = [[1, 1], [2, 1], [3, 2], [4, 2], [5, 3], [6, 3]]
    m = path_metrics(stairs, field)
    assert m.turns == 4
    assert m.heading_change_deg == pytest.approx(4 * 45.0)
    # a straight vertex splits two left turns
    assert path_metrics([[1, 1], [2, 1], [3, 2], [4, 3], [4, 4]], field).turns == 2


def test_tiny_wiggles_are_not_turns() -> None:
    xy = [[1.0, 1.0], [2.0, 1.0], [3.0, 1.01], [4.0, 1.01]]  # 0.57 degrees each way
    m = path_metrics(xy, empty_field())
    assert m.turns == 0
    assert m.heading_change_deg == pytest.approx(2 * math.degrees(math.atan(0.01)))


def test_heading_change_is_wrapped() -> None:
    a, b = math.radians(170), math.radians(-170)
    xy: list[list[float]] = [[10, 10], [10 + math.cos(a), 10 + math.sin(a)]]
    xy.append([xy[1][0] + math.cos(b), xy[1][1] + math.sin(b)])
    assert path_metrics(xy, empty_field()).heading_change_deg == pytest.approx(20.0)


def test_yaw_overrides_segment_headings() -> None:
    xy = [[1, 1], [2, 1], [3, 1]]
    yaw = [math.pi / 2, 0.0, 0.0]  # the AGV turns on the spot at the start
    m = path_metrics(xy, empty_field(), yaw=yaw)
    assert m.heading_change_deg == pytest.approx(90.0)
    assert m.turns == 1
    with pytest.raises(ValueError, match="yaw has 2 values for 3 points"):
        path_metrics(xy, empty_field(), yaw=[0.0, 0.0])


def test_repeated_points_and_reversals() -> None:
    field = empty_field()
    m = path_metrics([[1, 1], [2, 1], [2, 1], [3, 1]], field)
    assert (m.turns, m.max_curvature, m.length_m) == (0, 0.0, 2.0)
    back = path_metrics([[1, 1], [3, 1], [2, 1]], field)
    assert back.max_curvature == math.inf
    assert back.heading_change_deg == pytest.approx(180.0)
    assert path_metrics([[1, 1], [3, 1], [1, 1]], field).max_curvature == math.inf


def test_threat_exposure_is_zero_in_empty_space_and_positive_near_an_obstacle() -> None:
    frame = GridFrame(40, 40, 0.25)
    model = CostModel(d=1, robot_radius=0.3, threat_margin=1.0)
    empty = CostField(frame, np.zeros(frame.shape, dtype=bool), model)
    near = CostField(frame, np.zeros(frame.shape, dtype=bool), model, circles=[Circle(5, 5, 1)])
    line = [[0.5, 6.9], [9.5, 6.9]]  # passes 0.9 m from the circle: inside the margin
    far = [[0.5, 9.5], [9.5, 9.5]]
    assert path_metrics(line, empty).threat_exposure == 0.0
    close = path_metrics(line, near).threat_exposure
    assert 0 < close < math.inf
    assert path_metrics(far, near).threat_exposure == 0.0
    assert path_metrics([[0.5, 5.0], [9.5, 5.0]], near).threat_exposure == math.inf


def test_threat_exposure_integrates_along_the_path() -> None:
    # A 3 m run along a wall, 0.25 m from its surface all the way: J(0.25) times 3.
    frame = GridFrame(4, 20, 0.5)
    wall = np.zeros(frame.shape, dtype=bool)
    wall[0, :] = True
    model = CostModel(robot_radius=0.0, threat_margin=1.0)
    field = CostField(frame, wall, model)
    m = path_metrics([[1.0, 0.75], [4.0, 0.75]], field)
    j = float(threat_cost(0.25, model.threat_margin))
    assert j > 1.0
    assert m.threat_exposure == pytest.approx(3.0 * j)


def test_min_clearance_beside_a_wall() -> None:
    res = 0.1
    frame = GridFrame(30, 60, res)
    occ = np.zeros(frame.shape, dtype=bool)
    occ[0, :] = True  # a wall along the bottom row
    field = CostField(frame, occ, CostModel(robot_radius=0.3, threat_margin=0.5))
    y = frame.cell_to_world(5, 0)[1]  # centre of row 5
    m = path_metrics([[1.05, y], [4.05, y]], field)
    # 5 cells from the wall's cell centres, less half a cell to its surface; not less the AGV
    assert m.min_clearance_m == pytest.approx(4.5 * res)
    far = path_metrics([[1.05, 2.55], [4.05, 2.55]], field)
    assert far.min_clearance_m == pytest.approx(field.reach)  # distances are capped


def test_off_the_map_is_blocked() -> None:
    m = path_metrics([[1.0, 1.0], [25.0, 1.0]], empty_field())
    assert m.threat_exposure == math.inf
    assert m.min_clearance_m == 0.0


def test_single_point_and_as_dict() -> None:
    m = path_metrics([[1.5, 1.5]], empty_field())
    assert (m.length_m, m.heading_change_deg, m.turns, m.threat_exposure) == (0.0, 0.0, 0, 0.0)
    assert m.max_curvature == 0.0
    d: dict[str, Any] = m.as_dict()  # a plain row: the round trip below checks its values
    assert list(d) == [
        "length_m",
        "heading_change_deg",
        "turns",
        "threat_exposure",
        "min_clearance_m",
        "max_curvature",
    ]
    assert PathMetrics(**d) == m
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        path_metrics(np.zeros((0, 2)), empty_field())


def test_run_metrics_from_replans() -> None:
    run = RunMetrics.from_replans([(1.5, 10), (3.0, 20), (0.5, 4)])
    assert run == RunMetrics(replans=3, replan_ms_total=5.0, replan_ms_max=3.0, expansions=34)
    assert RunMetrics.from_replans([]) == RunMetrics(0, 0.0, 0.0, 0)
    assert run.as_dict()["expansions"] == 34
    assert RunMetrics.from_replans(iter([(2.0, 1)])).replans == 1

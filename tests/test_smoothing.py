"""Spline smoothing: never leaves free space, keeps the endpoints, spacing and headings."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from numpy.typing import NDArray

from medagv_viz.paths._smoothing import (
    _chord_curve,
    _paper_curve,
    _turning_points,
    knot_gap,
    smooth_path,
)
from medagv_viz.planning._field import CostField
from medagv_viz.planning._model import CostModel
from medagv_viz.ward import Circle, GridFrame, SmoothingMethod

METHODS: tuple[SmoothingMethod, ...] = ("chord", "paper")
MOVES = [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)]  # (dr, dc) by bit


def grid_path(
    passable: NDArray[np.bool_],
    start: tuple[int, int],
    goal: tuple[int, int],
    swept: NDArray[np.uint8] | None = None,
) -> NDArray[np.int64] | None:
    """Dijkstra, 8-connected, no corner cutting: the `[row, col]` cells from start to goal.

    `swept` (a field's `edge_blocked`) removes the moves whose swept disc touches an obstacle.
    """
    rows, cols = passable.shape
    cost = {start: 0.0}
    prev: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(0.0, start)]
    while heap:
        d, cell = heapq.heappop(heap)
        if cell == goal:
            break
        if d > cost[cell]:
            continue
        r, c = cell
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= nr < rows and 0 <= nc < cols):
                    continue
                if not passable[nr, nc]:
                    continue
                if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                    continue
                if swept is not None and (swept[r, c] >> MOVES.index((dr, dc))) & 1:
                    continue
                nd = d + (math.sqrt(2) if dr and dc else 1.0)
                if nd < cost.get((nr, nc), math.inf):
                    cost[(nr, nc)] = nd
                    prev[(nr, nc)] = cell
                    heapq.heappush(heap, (nd, (nr, nc)))
    if goal not in cost:
        return None
    cells = [goal]
    while cells[-1] != start:
        cells.append(prev[cells[-1]])
    return np.array(cells[::-1])


def densify(xy: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """The polyline sampled at <= `step`, its vertices included."""
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        n = max(math.ceil(np.linalg.norm(b - a) / step), 1)
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


def brute_distance(p: NDArray[np.float64], field: CostField) -> NDArray[np.float64]:
    """Distance from points to the walls (closed squares) and circles, by brute force."""
    f = field.frame
    res = f.resolution
    best = np.full(len(p), np.inf)
    for r, c in np.argwhere(field.static_occupied):
        x0, y0 = f.origin[0] + c * res, f.origin[1] + r * res
        dx = np.maximum(np.maximum(x0 - p[:, 0], 0.0), p[:, 0] - x0 - res)
        dy = np.maximum(np.maximum(y0 - p[:, 1], 0.0), p[:, 1] - y0 - res)
        best = np.minimum(best, np.hypot(dx, dy))
    for circle in field.circles.values():
        d = np.hypot(p[:, 0] - circle.x, p[:, 1] - circle.y) - circle.radius
        best = np.minimum(best, np.maximum(d, 0.0))
    return best


def blocked_samples(xy: NDArray[np.float64], field: CostField) -> int:
    """How many samples of the polyline (<= a quarter cell apart) put the AGV's disc over an
    obstacle, or lie off the map. Near its ends the disc may be as close as it is there."""
    f = field.frame
    p = densify(xy, f.resolution / 4)
    radius = field.model.robot_radius
    need = np.full(len(p), radius)
    for end in (xy[0], xy[-1]):
        gap = brute_distance(end[None, :], field)[0]
        near = np.hypot(*(p - end).T) <= radius + f.resolution
        need[near] = np.minimum(need[near], gap)
    cols = np.floor((p[:, 0] - f.origin[0]) / f.resolution).astype(int)
    rows = np.floor((p[:, 1] - f.origin[1]) / f.resolution).astype(int)
    inside = (rows >= 0) & (rows < f.rows) & (cols >= 0) & (cols < f.cols)
    return int((~inside).sum() + (brute_distance(p, field) < need - 1e-9).sum())


def random_field(rng: np.random.Generator) -> CostField:
    res = float(rng.uniform(0.1, 1.0))
    frame = GridFrame(60, 60, res, origin=(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5))))
    circles = [
        Circle(
            frame.origin[0] + rng.uniform(0, frame.width_m),
            frame.origin[1] + rng.uniform(0, frame.height_m),
            rng.uniform(0.5, 4.0) * res,
        )
        for _ in range(int(rng.integers(5, 30)))
    ]
    model = CostModel(d=1, robot_radius=float(rng.uniform(0.5, 2.0)) * res, threat_margin=0.5)
    return CostField(frame, np.zeros(frame.shape, dtype=bool), model, circles=circles)


def open_field(rows: int = 40, cols: int = 40, res: float = 0.5) -> CostField:
    frame = GridFrame(rows, cols, res)
    return CostField(frame, np.zeros(frame.shape, dtype=bool), CostModel(robot_radius=0.3))


def cells_to_points(field: CostField, cells: list[tuple[int, int]]) -> NDArray[np.float64]:
    return field.frame.cells_to_world(np.array(cells))


def l_path(field: CostField) -> NDArray[np.float64]:
    """East along row 5 for 20 cells, then north for 20 cells."""
    cells = [(5, c) for c in range(5, 25)] + [(r, 24) for r in range(6, 26)]
    return cells_to_points(field, cells)


def test_smoothing_never_collides_on_random_maps() -> None:
    rng = np.random.default_rng(20240601)
    cases = fallbacks = refitted = 0
    for _ in range(36):
        field = random_field(rng)
        free = np.argwhere(~field.blocked)
        for _ in range(3):
            start, goal = (tuple(free[i]) for i in rng.integers(len(free), size=2))
            cells = grid_path(~field.blocked, start, goal, field.edge_blocked)
            if cells is None or len(cells) < 3:
                continue
            points = field.frame.cells_to_world(cells)
            assert blocked_samples(points, field) == 0  # the test's own planner is sound
            heading = float(rng.uniform(-math.pi, math.pi)) if rng.random() < 0.5 else None
            for method in METHODS:
                out = smooth_path(points, field, method=method, start_heading=heading)
                cases += 1
                fallbacks += out.fallback
                refitted += out.refits > 0
                assert blocked_samples(out.xy, field) == 0, (method, out.refits, out.fallback)
                assert np.array_equal(out.xy[0], points[0])
                assert np.array_equal(out.xy[-1], points[-1])
                assert out.yaw.shape == (len(out.xy),)
                assert np.isfinite(out.yaw).all()
    assert cases >= 150
    assert refitted > 0  # the refit path was exercised, not just easy curves
    assert fallbacks <= cases // 20


def test_refit_removes_a_collision_and_counts_it() -> None:
    # A U-turn around the tip of a wall: the spline through the turning points swings wide.
    frame = GridFrame(30, 30, 0.2)
    occ = np.zeros(frame.shape, dtype=bool)
    occ[:20, 14:16] = True
    field = CostField(frame, occ, CostModel(robot_radius=0.2))
    cells = grid_path(~field.blocked, (2, 10), (2, 19))
    assert cells is not None
    points = frame.cells_to_world(cells)
    out = smooth_path(points, field)
    assert out.refits >= 1
    assert not out.fallback
    assert blocked_samples(out.xy, field) == 0
    res = frame.resolution
    assert len(out.knots) > _turning_points(points, 0.75 * res, knot_gap(res)).sum()


def test_fallback_returns_the_raw_polyline_rather_than_a_colliding_curve() -> None:
    # The path squeezes diagonally between two blocked cells: only the polyline itself,
    # through the shared corner, stays out of them.
    frame = GridFrame(4, 6, 1.0)
    occ = np.ones(frame.shape, dtype=bool)
    cells = [(1, 1), (1, 2), (2, 3), (2, 4)]
    for r, c in cells:
        occ[r, c] = False
    field = CostField(frame, occ, CostModel())
    points = cells_to_points(field, cells)
    for method in METHODS:
        out = smooth_path(points, field, method=method)
        assert out.fallback
        assert out.refits >= 1
        for p in points:  # every vertex of the raw path is kept
            assert np.min(np.linalg.norm(out.xy - p, axis=1)) == 0.0
        # yaw is the direction of the segment a point starts (the last: of the last segment)
        np.testing.assert_allclose(out.yaw[[0, -2, -1]], 0.0)
        np.testing.assert_allclose(out.yaw[1], math.pi / 4)


@pytest.mark.parametrize("tangent_col", [13, 14, 21, 23])
def test_a_path_tangent_to_the_clearance_is_smoothed_not_dropped(tangent_col: int) -> None:
    # The path's floor runs along row 12 with a circle below it whose clearance (the AGV's
    # radius) the row touches exactly at one cell centre: every curve through that point
    # bulges into it, so the piece there is drawn straight (it had fallen back to the raw
    # polyline after ~27 refits on these columns).
    frame = GridFrame(24, 44, 0.25)
    circle = Circle((tangent_col + 0.5) * 0.25, 12.5 * 0.25 - 0.75, 0.25)  # all exact in binary
    field = CostField(frame, np.zeros(frame.shape, dtype=bool), CostModel(robot_radius=0.5))
    field.add_circle(circle)
    cells = (
        [(16, c) for c in range(2, 10)]
        + [(15, 10), (14, 11), (13, 12)]
        + [(12, c) for c in range(13, 24)]
        + [(13, 24), (14, 25), (15, 26)]
        + [(16, c) for c in range(27, 40)]
    )
    points = cells_to_points(field, cells)
    tangent = frame.cells_to_world(np.array([(12, tangent_col)]))
    assert brute_distance(tangent, field)[0] == field.model.robot_radius
    out = smooth_path(points, field)
    assert not out.fallback
    assert out.refits <= 8
    assert blocked_samples(out.xy, field) == 0


def test_a_start_inside_the_inflation_zone_may_be_left() -> None:
    # The AGV starts closer to the circle than its radius: its own cell is blocked.
    frame = GridFrame(30, 30, 0.2)
    field = CostField(
        frame,
        np.zeros(frame.shape, dtype=bool),
        CostModel(robot_radius=0.3),
        circles=[Circle(1.1, 1.5, 0.3)],
    )
    start = (5, 5)
    assert field.blocked[start]
    passable = ~field.blocked
    passable[start] = True
    cells = grid_path(passable, start, (25, 25))
    assert cells is not None
    out = smooth_path(frame.cells_to_world(cells), field)
    assert not out.fallback
    # it leaves the start no closer to the circle than it stands, then keeps the radius
    assert blocked_samples(out.xy, field) == 0


@pytest.mark.parametrize("method", METHODS)
def test_endpoints_are_preserved_exactly(method: SmoothingMethod) -> None:
    field = open_field(res=0.37)
    points = l_path(field) + 0.1234567  # off the cell centres: inexact floats
    out = smooth_path(points, field, method=method)
    assert not out.fallback
    assert np.array_equal(out.xy[0], points[0])
    assert np.array_equal(out.xy[-1], points[-1])


def test_turning_points_drop_a_staircase_within_tolerance() -> None:
    # a slanted line drawn on the grid: one step up every three across
    cells = [(r // 3, r) for r in range(13)]
    points = np.array([[c, r] for r, c in cells], dtype=float)
    assert _turning_points(points, 0.75).tolist() == [1] + [0] * 11 + [1]  # the two ends
    assert _turning_points(points, 0.1).sum() > 6


def test_turning_points_drop_collinear_points() -> None:
    cells = [(0, 0), (0, 1), (0, 2), (1, 3), (2, 4), (3, 4), (4, 4), (4, 3)]
    points = np.array([[c, r] for r, c in cells], dtype=float)
    assert _turning_points(points, 0.75).tolist() == [1, 0, 1, 0, 1, 0, 1, 1]


@pytest.mark.parametrize("heading", [None, 0.3, -1.2])
def test_chord_spline_passes_through_its_knots(heading: float | None) -> None:
    knots = np.array([[0.0, 0.0], [3.0, 0.0], [5.0, 2.0], [5.0, 6.0], [2.0, 6.5]])
    curve = _chord_curve(knots, heading)
    np.testing.assert_allclose(curve(np.arange(len(knots))), knots, atol=1e-12)
    if heading is not None:
        d = curve(0.0, 1)
        assert math.atan2(d[1], d[0]) == pytest.approx(heading, abs=1e-12)


@pytest.mark.parametrize("res", [1.0, 0.5])
def test_knots_are_the_turning_points_plus_one_per_eight_straight_metres(res: float) -> None:
    field = open_field(res=res)
    points = l_path(field)  # 19 steps east, then 20 north
    out = smooth_path(points, field)
    assert out.refits == 0
    expected = [0, 8, 19, 27, 39] if res == 1.0 else [0, 19, 39]  # 8 m = 16 steps at 0.5 m
    np.testing.assert_array_equal(out.knots, points[expected])
    for knot in out.knots:  # the output runs through (close to) every knot
        assert np.min(np.linalg.norm(out.xy - knot, axis=1)) <= 0.5 * field.frame.resolution


@pytest.mark.parametrize("method", METHODS)
def test_start_heading_is_honoured_in_free_space(method: SmoothingMethod) -> None:
    field = open_field()
    points = l_path(field)  # starts heading east
    heading = 0.6  # within 60 degrees of the first (x-monotone) piece for "paper"
    out = smooth_path(points, field, method=method, start_heading=heading)
    assert not out.fallback
    assert out.yaw[0] == pytest.approx(heading, abs=1e-9)
    free = smooth_path(points, field, method=method)
    assert free.yaw[0] != pytest.approx(heading, abs=1e-3)


def test_start_heading_that_cannot_be_kept_free_is_dropped() -> None:
    # A corridor one cell wide; the AGV stands at the top edge of its cell, facing the wall.
    frame = GridFrame(5, 20, 0.2)
    occ = np.ones(frame.shape, dtype=bool)
    occ[2, :] = False
    field = CostField(frame, occ, CostModel())
    points = cells_to_points(field, [(2, c) for c in range(1, 19)])
    points[0, 1] += 0.49 * frame.resolution
    out = smooth_path(points, field, start_heading=math.pi / 3)
    assert not out.fallback
    assert blocked_samples(out.xy, field) == 0
    assert abs(out.yaw[0]) < math.radians(45)


def test_start_heading_pointing_backwards_is_not_clamped() -> None:
    field = open_field()
    points = l_path(field)
    backwards = smooth_path(points, field, start_heading=math.pi)
    free = smooth_path(points, field)
    np.testing.assert_array_equal(backwards.xy, free.xy)


def zigzag(field: CostField) -> NDArray[np.float64]:
    """East 12 cells, north-east 10, east 12: x-monotone, so both methods round every bend."""
    cells = (
        [(5, c) for c in range(2, 14)]
        + [(5 + k, 13 + k) for k in range(1, 11)]
        + [(15, c) for c in range(24, 36)]
    )
    return cells_to_points(field, cells)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("spacing_cells", [None, 0.37, 1.0, 2.5])
def test_output_is_resampled_at_the_spacing(
    method: SmoothingMethod, spacing_cells: float | None
) -> None:
    """Steps are `spacing` of arc length, so their chords are a little shorter on bends.

    Tolerance: never longer than `spacing` (+1e-6 relative); shorter by at most the chord
    deficit on this path's tightest bend: 1% for "chord", 10% for "paper" (its spline
    through every grid point turns the 45-degree corners within about a cell); 1% on average.
    """
    field = open_field()
    res = field.frame.resolution
    spacing = None if spacing_cells is None else spacing_cells * res
    expected = res if spacing is None else spacing
    out = smooth_path(zigzag(field), field, method=method, spacing=spacing)
    assert not out.fallback
    steps = np.linalg.norm(np.diff(out.xy, axis=0), axis=1)
    assert np.all(steps[:-1] <= expected * (1 + 1e-6))
    assert np.all(steps[:-1] >= expected * (0.99 if method == "chord" else 0.9))
    assert np.mean(steps[:-1]) == pytest.approx(expected, rel=0.01)
    assert 0 < steps[-1] <= expected * (1 + 1e-6)


def test_straight_path_is_exactly_uniform() -> None:
    field = open_field()
    points = cells_to_points(field, [(3, c) for c in range(3, 30)])
    out = smooth_path(points, field, spacing=0.3)
    steps = np.linalg.norm(np.diff(out.xy, axis=0), axis=1)
    np.testing.assert_allclose(steps[:-1], 0.3, rtol=1e-9)
    np.testing.assert_allclose(out.xy[:, 1], points[0, 1])
    np.testing.assert_allclose(out.yaw, 0.0, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_heading_follows_the_curve_at_every_point(method: SmoothingMethod) -> None:
    field = open_field()
    out = smooth_path(zigzag(field), field, method=method)
    travel = np.gradient(out.xy, axis=0)
    along = np.arctan2(travel[:, 1], travel[:, 0])
    diff = np.angle(np.exp(1j * (out.yaw - along)))
    assert np.max(np.abs(diff)) < math.radians(15)  # a central difference lags on bends
    assert np.median(np.abs(diff)) < math.radians(1)
    assert np.ptp(out.yaw) > math.radians(40)  # it does turn through the bends


def test_paper_method_keeps_a_kink_where_a_vertical_piece_begins() -> None:
    field = open_field()
    out = smooth_path(l_path(field), field, method="paper")
    assert not out.fallback
    assert out.yaw[0] == 0.0
    assert out.yaw[-1] == pytest.approx(math.pi / 2, abs=1e-12)
    corner = l_path(field)[19]
    assert np.min(np.linalg.norm(out.xy - corner, axis=1)) < 1e-9


def test_paper_method_handles_vertical_runs_and_backtracking_x() -> None:
    field = open_field()
    cells = (
        [(5, c) for c in range(5, 11)]  # east
        + [(r, 10) for r in range(6, 12)]  # north: x constant, needs x(y)
        + [(11, c) for c in range(9, 3, -1)]  # west: x decreasing
        + [(r, 4) for r in range(12, 16)]  # north again
    )
    points = cells_to_points(field, cells)
    curve = _paper_curve(points, None, field.frame.resolution)
    np.testing.assert_allclose(curve(np.arange(len(points))), points, atol=1e-12)
    north = curve(np.linspace(5.0, 11.0, 50))  # the vertical piece, point 5 to point 11
    np.testing.assert_allclose(north[:, 0], points[5, 0], atol=1e-12)
    out = smooth_path(points, field, method="paper")
    assert not out.fallback
    assert blocked_samples(out.xy, field) == 0
    assert np.array_equal(out.xy[-1], points[-1])
    # the west piece, without its ends (a shared point takes the next piece's heading)
    west = (out.xy[:, 1] == points[12, 1]) & (out.xy[:, 0] < points[12, 0])
    west &= out.xy[:, 0] > points[17, 0]
    assert west.sum() >= 4
    assert np.all(np.diff(out.xy[west, 0]) < 0)  # back-tracking x, fitted against -x
    np.testing.assert_allclose(out.yaw[west], math.pi)


def test_one_and_two_point_paths_are_trivial() -> None:
    field = open_field()
    one = smooth_path([[1.25, 1.25]], field, start_heading=0.7)
    np.testing.assert_array_equal(one.xy, [[1.25, 1.25]])
    np.testing.assert_array_equal(one.yaw, [0.7])
    assert smooth_path([[1.25, 1.25], [1.25, 1.25]], field).yaw.tolist() == [0.0]
    two = smooth_path([[1.25, 1.25], [3.25, 3.25]], field, spacing=0.5)
    assert np.array_equal(two.xy[0], [1.25, 1.25]) and np.array_equal(two.xy[-1], [3.25, 3.25])
    np.testing.assert_allclose(two.xy[:, 0], two.xy[:, 1])
    np.testing.assert_allclose(two.yaw, math.pi / 4)
    steps = np.linalg.norm(np.diff(two.xy, axis=0), axis=1)
    np.testing.assert_allclose(steps[:-1], 0.5)
    assert not two.fallback and two.refits == 0


def test_invalid_arguments_fail_clearly() -> None:
    field = open_field()
    points = l_path(field)
    with pytest.raises(ValueError, match="smoothing method"):
        smooth_path(points, field, method="bezier")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        smooth_path(np.zeros((0, 2)), field)
    with pytest.raises(ValueError, match="spacing"):
        smooth_path(points, field, spacing=0.0)


def test_a_long_path_smooths_in_a_few_fits() -> None:
    """Each refit fits and checks the whole path again, so a long winding path must settle
    in a few of them (its speed is the bench's smoothing figure, not a timed test)."""
    frame = GridFrame(250, 400, 0.05)
    occ = np.zeros(frame.shape, dtype=bool)
    for k, c in enumerate(range(50, 400, 80)):  # a serpentine: ~1100 path points
        occ[(slice(30, None) if k % 2 else slice(None, 220)), c : c + 4] = True
    field = CostField(frame, occ, CostModel(robot_radius=0.3))
    cells = grid_path(~field.blocked, (10, 10), (240, 390))
    assert cells is not None and len(cells) > 1000
    points = frame.cells_to_world(cells)
    out = smooth_path(points, field)
    assert blocked_samples(out.xy, field) == 0
    assert not out.fallback and out.refits <= 8

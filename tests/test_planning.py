"""The planners against independent oracles: scipy's Dijkstra and a from-scratch replan."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from medagv_viz.planning import (
    AStar,
    CircleHandle,
    CostField,
    CostModel,
    DStarLite,
    PlanningError,
    PlanResult,
    heading_index,
    threat_cost,
)
from medagv_viz.planning import _kernels as kernels
from medagv_viz.ward import Circle, GridFrame

DR = np.array([0, 1, 1, 1, 0, -1, -1, -1])
DC = np.array([1, 1, 0, -1, -1, -1, 0, 1])
Q = 2.0**20
Cell = tuple[int, int]  # (row, col)


def _q(x: np.ndarray) -> np.ndarray:
    return np.floor(x * Q + 0.5) / Q


def oracle_cost(
    field: CostField, model: CostModel, start: Cell, goal: Cell, heading: int = 0
) -> float:
    """Shortest path cost (m) by scipy's Dijkstra over `oracle_graph`."""
    heads = 8 if model.uses_lattice else 1
    cols = field.frame.cols
    s = (start[0] * cols + start[1]) * heads + (heading if heads == 8 else 0)
    dist = dijkstra(oracle_graph(field, model, goal), indices=s)
    g0 = (goal[0] * cols + goal[1]) * heads
    return float(dist[g0 : g0 + heads].min())


def oracle_graph(field: CostField, model: CostModel, goal: Cell) -> csr_matrix:
    """The model's search graph (costs in m), built here from the model's text.

    States are cells (plain grid) or (cell, arrival heading) on the lattice; an edge enters a
    free cell, a diagonal needs both orthogonal neighbours free unless corners may be cut, and
    no move may sweep the AGV's disc over an obstacle (the field's edge bits, themselves
    checked against brute-force geometry in test_cspace.py).
    An edge costs step_m * multiplier + c * turned angle, or + c * step_m * deviation, in
    metres; the planner rounds each edge to 2^-20 of a cell length.
    """
    rows, cols = field.frame.shape
    res = field.frame.resolution
    mult = field.multiplier.astype(np.float64)  # float32 values, priced in float64
    lattice = model.uses_lattice
    heads = 8 if lattice else 1
    src, dst, wts = [], [], []
    rr, cc = (g.ravel() for g in np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"))
    for k in range(8):
        nr, nc = rr + DR[k], cc + DC[k]
        ok = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        r, c, nr, nc = rr[ok], cc[ok], nr[ok], nc[ok]
        m = mult[nr, nc]
        ok = np.isfinite(m)
        if k % 2 == 1 and not model.corner_cutting:
            ok &= np.isfinite(mult[r, nc]) & np.isfinite(mult[nr, c])
        ok &= ((field.edge_blocked[r, c] >> k) & 1) == 0  # the swept disc (test_cspace.py)
        r, c, nr, nc, m = r[ok], c[ok], nr[ok], nc[ok], m[ok]
        step_m = (model.diagonal if k % 2 else 1.0) * res
        base = step_m * m
        if model.c > 0 and model.turn == "deviation":
            bearing = np.arctan2(goal[0] - nr, goal[1] - nc)
            dev = np.abs(np.angle(np.exp(1j * (bearing - k * math.pi / 4))))
            dev[(nr == goal[0]) & (nc == goal[1])] = 0.0
            base = base + model.c * step_m * dev
        for h in range(heads):
            turn = 0.0
            if lattice:
                d = abs(h - k) % 8
                turn = model.c * min(d, 8 - d) * math.pi / 4
            src.append((r * cols + c) * heads + h)
            dst.append((nr * cols + nc) * heads + (k if lattice else 0))
            wts.append(_q((base + turn) / res) * res)
    n = rows * cols * heads
    w = np.concatenate(wts)
    # csgraph treats explicit zeros as missing edges; every edge here costs >= res
    return csr_matrix((w, (np.concatenate(src), np.concatenate(dst))), shape=(n, n))


def random_world(
    rng: np.random.Generator, size: int, n_circles: int, res: float = 1.0
) -> tuple[GridFrame, NDArray[np.bool_], list[Circle]]:
    frame = GridFrame(size, size, res)
    occupied = np.zeros(frame.shape, dtype=bool)
    for _ in range(rng.integers(0, 3)):  # a few wall stubs
        r, c = rng.integers(0, size, 2)
        if rng.random() < 0.5:
            occupied[r, c : c + rng.integers(3, size // 2)] = True
        else:
            occupied[r : r + rng.integers(3, size // 2), c] = True
    circles = []
    for _ in range(n_circles):
        x, y = rng.uniform(0, size * res, 2)
        circles.append(Circle(x, y, rng.uniform(0.5, 3.0) * res))
    return frame, occupied, circles


def random_circle(
    rng: np.random.Generator, frame: GridFrame, radius: tuple[float, float]
) -> Circle:
    """A circle anywhere on a 1 m-cell map, its radius drawn from `radius` (low, high)."""
    x, y = rng.uniform(0, frame.cols, 2)
    return Circle(x, y, rng.uniform(*radius))


def free_cell(field: CostField, rng: np.random.Generator) -> Cell:
    free = np.argwhere(~field.blocked)
    r, c = free[rng.integers(len(free))]
    return int(r), int(c)


def nearest_free(field: CostField, cell: Cell) -> Cell:
    """The free cell nearest to `cell` (in city-block distance)."""
    free = np.argwhere(~field.blocked)
    r, c = free[np.abs(free - cell).sum(axis=1).argmin()]
    return int(r), int(c)


def random_query(
    rng: np.random.Generator, model: CostModel, max_size: int, max_circles: int
) -> tuple[CostField, Cell, Cell] | None:
    """A random field of 1, 0.5 or 0.25 m cells with a free start and goal; None if the map
    has fewer than two free cells."""
    size = int(rng.integers(8, max_size))
    res = float(rng.choice([1.0, 0.5, 0.25]))
    frame, occupied, circles = random_world(rng, size, int(rng.integers(0, max_circles)), res)
    field = CostField(frame, occupied, model, circles)
    if (~field.blocked).sum() < 2:
        return None
    return field, free_cell(field, rng), free_cell(field, rng)


MODELS = {
    "plain": CostModel(),
    "traditional": CostModel(corner_cutting=True),
    "threat": CostModel(d=1.0, threat_margin=2.0, robot_radius=0.5),
    "paper-threat": CostModel(d=0.5, threat="paper", threat_margin=2.0),
    "deviation": CostModel(c=0.7, d=1.0, turn="deviation", robot_radius=0.3),
    "lattice": CostModel(c=0.6, d=1.0, turn="angle", robot_radius=0.3),
    "sqrt2": CostModel(diagonal=math.sqrt(2)),
}


def planned_queries(
    rng: np.random.Generator, n: int, max_size: int, max_circles: int
) -> Iterator[tuple[CostField, Cell, Cell, DStarLite, PlanResult]]:
    """Up to `n` random lattice queries, each planned by a fresh D* Lite."""
    for _ in range(n):
        query = random_query(rng, MODELS["lattice"], max_size, max_circles)
        if query is not None:
            field, start, goal = query
            planner = DStarLite(field)
            yield field, start, goal, planner, planner.plan(start, goal)


@pytest.mark.parametrize("name", list(MODELS))
def test_cost_equals_dijkstra_on_random_maps(name: str) -> None:
    model = MODELS[name]
    rng = np.random.default_rng(abs(hash(name)) % 2**32)
    n_maps = 50
    reachable = 0
    for _ in range(n_maps):
        query = random_query(rng, model, 30, 12)
        if query is None:
            continue
        field, start, goal = query
        heading = int(rng.integers(8))
        expected = oracle_cost(field, model, start, goal, heading)
        for planner in (DStarLite(field), AStar(field)):
            result = planner.plan(start, goal, heading * math.pi / 4)
            assert result.cost == pytest.approx(expected, abs=1e-9), (name, type(planner))
            assert result.reachable == math.isfinite(expected)
            if result.reachable:
                reachable += 1
                assert tuple(result.cells[0]) == start and tuple(result.cells[-1]) == goal
                assert planner.path_cost(result.cells, heading * math.pi / 4) == pytest.approx(
                    expected, abs=1e-9
                )
    assert reachable >= n_maps  # most queries are reachable, so the comparison means something


def test_lattice_potential_is_the_capped_plain_dijkstra() -> None:
    """The lattice heuristic's potential: plain-grid cost from the start (scipy's Dijkstra on
    the same model without turns), capped where the kernel stops settling cells."""
    model = MODELS["lattice"]
    plain = CostModel(d=model.d, robot_radius=model.robot_radius)
    checked = 0
    for field, start, goal, planner, _ in planned_queries(np.random.default_rng(11), 30, 40, 15):
        cols = field.frame.cols
        s = start[0] * cols + start[1]
        expected = dijkstra(oracle_graph(field, plain, goal), indices=s) / field.frame.resolution
        cap = expected[goal[0] * cols + goal[1]] * 1.25 + 64.0
        np.testing.assert_allclose(planner._pot, np.minimum(expected, cap), rtol=1e-12)
        checked += math.isfinite(cap)
    assert checked >= 20


def random_edit(
    rng: np.random.Generator,
    field: CostField,
    planner: DStarLite,
    handles: list[CircleHandle],
    result: PlanResult,
    pose: tuple[Cell, float, Cell],
) -> tuple[Cell, float, Cell]:
    """One random step of the world: the robot moves along its path, an obstacle is added,
    removed or moved, or the goal changes; returns the new (start, heading, goal)."""
    start, heading, goal = pose
    size = field.frame.rows * field.frame.resolution
    action = rng.integers(5)
    if action == 0 and result.reachable and len(result.cells) > 1:
        nxt = result.cells[min(len(result.cells) - 1, int(rng.integers(1, 4)))]
        d = result.cells[1] - result.cells[0]
        heading = math.atan2(d[0], d[1])
        start = (int(nxt[0]), int(nxt[1]))
        planner.move_start(start, heading)
    elif action == 1 or (action == 2 and not handles):
        x, y = rng.uniform(0, size, 2)
        handle, changed = field.add_circle(Circle(x, y, rng.uniform(0.5, 2.5)))
        handles.append(handle)
        planner.notify_changed(changed)
    elif action == 2:
        handle = handles.pop(int(rng.integers(len(handles))))
        planner.notify_changed(field.remove_circle(handle))
    elif action == 3 and handles:
        i = int(rng.integers(len(handles)))
        handle = handles[i]
        dx, dy = rng.uniform(-1.5, 1.5, 2)
        handles[i], changed = field.move_circle(handle, handle.circle.x + dx, handle.circle.y + dy)
        planner.notify_changed(changed)
    elif action == 4 and rng.random() < 0.3:
        new_goal = free_cell(field, rng)
        if new_goal != start:
            goal = new_goal
            planner.set_goal(goal)
    return start, heading, goal


def fresh_cost(
    field: CostField, model: CostModel, start: Cell, goal: Cell, heading: float
) -> float:
    """A from-scratch plan's cost (m): A*, or the oracle when the start lies in an obstacle."""
    if not field.blocked[start]:
        return AStar(field).plan(start, goal, heading).cost
    return oracle_cost(field, model, start, goal, round(heading / (math.pi / 4)) % 8)


def planned_world(
    rng: np.random.Generator, model: CostModel, max_size: int
) -> tuple[CostField, tuple[Cell, float, Cell], DStarLite, PlanResult]:
    """A random world of 1 m cells, a (start, heading, goal) in it and D* Lite's plan."""
    frame, occupied, circles = random_world(rng, int(rng.integers(15, max_size)), 6)
    field = CostField(frame, occupied, model, circles)
    pose = free_cell(field, rng), 0.0, free_cell(field, rng)
    planner = DStarLite(field)
    return field, pose, planner, planner.plan(pose[0], pose[2])


def checked_replans(
    rng: np.random.Generator,
    field: CostField,
    planner: DStarLite,
    result: PlanResult,
    pose: tuple[Cell, float, Cell],
    steps: int = 40,
) -> Iterator[tuple[PlanResult, tuple[Cell, float, Cell]]]:
    """`steps` random edits, each followed by a replan whose cost must equal a fresh plan's;
    yields each replan and the (start, heading, goal) it was for."""
    handles: list[CircleHandle] = []
    for _step in range(steps):
        pose = random_edit(rng, field, planner, handles, result, pose)
        start, heading, goal = pose
        if field.blocked[goal]:
            continue
        result = planner.replan()
        expected = fresh_cost(field, planner.model, start, goal, heading)
        assert result.cost == pytest.approx(expected, abs=1e-9)
        yield result, pose


def test_incremental_replans_equal_fresh_plans() -> None:
    """Random robot moves, obstacle insertions, removals, moves and goal changes."""
    rng = np.random.default_rng(7)
    for model in (MODELS["threat"], MODELS["lattice"], MODELS["traditional"]):
        for _ in range(6):
            field, pose, planner, first = planned_world(rng, model, 35)
            for result, (_, heading, _) in checked_replans(rng, field, planner, first, pose):
                if result.reachable:
                    assert planner.path_cost(result.cells, heading) == pytest.approx(
                        result.cost, abs=1e-9
                    )


def test_a_robot_moving_inside_an_obstacle_replans_exactly() -> None:
    """D* Lite keeps no cost in blocked cells (nothing enters one), except the robot's: an
    obstacle dropped on the robot, the robot then moved to other cells inside it (whose
    states were left at +inf while it stood elsewhere), and the obstacle taken away again;
    every replan equals the oracle (the robot may leave a blocked cell)."""
    rng = np.random.default_rng(23)
    checked = 0
    for name in ("threat", "lattice", "traditional"):
        model = MODELS[name]
        for _ in range(8):
            field, (start, heading, goal), planner, first = planned_world(rng, model, 30)
            if not first.reachable:
                continue
            x, y = field.frame.cell_to_world(*start)
            handle, changed = field.add_circle(Circle(x, y, float(rng.uniform(1.5, 3.0))))
            planner.notify_changed(changed)
            cells = [start] + [
                (start[0] + dr, start[1] + dc)
                for dr, dc in rng.integers(-2, 3, (4, 2))
                if field.frame.contains_cell(start[0] + dr, start[1] + dc)
                and field.blocked[start[0] + dr, start[1] + dc]
            ]
            if field.blocked[goal]:
                continue
            yaw = heading
            for cell in cells:
                yaw = float(rng.integers(8)) * math.pi / 4
                planner.move_start(cell, yaw)
                expected = oracle_cost(field, model, cell, goal, round(yaw / (math.pi / 4)) % 8)
                assert planner.replan().cost == pytest.approx(expected, abs=1e-9)
                checked += 1
            planner.notify_changed(field.remove_circle(handle))
            expected = fresh_cost(field, model, cells[-1], goal, yaw)
            assert planner.replan().cost == pytest.approx(expected, abs=1e-9)
    assert checked > 40


def band_heuristic(planner: DStarLite, field: CostField) -> NDArray[np.float64]:
    """The lattice heuristic of every state with the band on: max(P + T, E), in cell lengths."""
    turn_w = planner.model.c / field.frame.resolution
    turn45 = max(math.floor((turn_w * math.pi / 4 - 1 / Q) * Q), 0.0) / Q
    anchor = int(planner._ip[kernels.IP_POT_HEAD])  # the potential's anchor heading
    d = np.abs(np.arange(8) - anchor)
    turns = np.minimum(d, 8 - d) * turn45
    pt = (planner._pot[:, None] + turns[None, :]).reshape(-1)
    return np.maximum(pt, planner._epot / Q)


def lattice_edges(
    field: CostField, model: CostModel, goal: Cell
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The oracle graph's edges (source, target, cost in cell lengths)."""
    graph = oracle_graph(field, model, goal).tocoo()
    return graph.row, graph.col, graph.data / field.frame.resolution


def assert_band_consistent(planner: DStarLite, field: CostField, goal: Cell) -> None:
    """Every edge p -> t of the lattice has h(t) <= h(p) + cost (D* Lite's keys need it)."""
    h = band_heuristic(planner, field)
    src, dst, cost = lattice_edges(field, planner.model, goal)
    assert np.all(h[dst] <= h[src] + cost + 1e-9)


def test_band_potential_is_consistent_and_exact_on_the_band() -> None:
    """prepare_repairs' heuristic, against scipy's Dijkstra on the lattice: consistent,
    a lower bound of the cost from the start, and exact on every state of a path at most
    the margin dearer than the optimum (d + g* < C* + margin)."""
    model = MODELS["lattice"]
    rng = np.random.default_rng(21)
    exact = 0
    for field, _start, goal, planner, first in planned_queries(rng, 25, 30, 10):
        margin_m = float(rng.uniform(0.5, 6.0)) * field.frame.resolution
        settled = planner.prepare_repairs(margin_m)
        assert (settled > 0) == first.reachable
        if not first.reachable:
            continue
        assert_band_consistent(planner, field, goal)
        graph = oracle_graph(field, model, goal)
        s0 = planner._start_state()
        res = field.frame.resolution
        d = dijkstra(graph, indices=s0) / res
        cols = field.frame.cols
        goal_states = np.arange(8) + (goal[0] * cols + goal[1]) * 8
        to_goal = dijkstra(graph.T, indices=goal_states, min_only=True) / res
        h = band_heuristic(planner, field)
        rel = h - h[s0]
        reach = np.isfinite(d)
        assert np.all(rel[reach] <= d[reach] + 1e-9)
        band = (d + to_goal < first.cost / res + kernels.quantize(margin_m / res) - 1e-9) & reach
        np.testing.assert_allclose(rel[band], d[band], atol=1e-9)
        assert band.sum() <= settled  # the kernel's band is the same set, ties aside
        exact += int(band.sum())
    assert exact > 500


def test_incremental_replans_with_the_band_equal_fresh_plans() -> None:
    """The band potential through random edits (obstacles added, removed, moved), robot moves
    and goal changes, prepared again now and then: every replan equals a fresh plan, and the
    heuristic stays consistent (cheaper edges lower it)."""
    model = MODELS["lattice"]
    rng = np.random.default_rng(17)
    for _ in range(10):
        field, pose, planner, first = planned_world(rng, model, 30)
        planner.prepare_repairs(float(rng.uniform(1.0, 8.0)))
        for _, (_, _, goal) in checked_replans(rng, field, planner, first, pose):
            if rng.random() < 0.15:
                planner.prepare_repairs(float(rng.uniform(1.0, 8.0)))
            if planner._ip[kernels.IP_BAND]:
                assert_band_consistent(planner, field, goal)


def test_prepared_plain_repairs_equal_fresh_plans() -> None:
    """On the plain grid `prepare_repairs` makes the cost from the start the heuristic:
    through random edits (obstacles added, removed, moved: cells get dearer and cheaper),
    robot moves and goal changes (which drop it until prepared again), prepared again now
    and then, on a thread too, every replan equals a fresh plan and the potential stays a
    consistent bound of the plain cost from its anchor."""
    rng = np.random.default_rng(23)
    prepared = 0
    for name in ("plain", "threat", "deviation", "traditional"):
        model = MODELS[name]
        for _ in range(5):
            field, pose, planner, first = planned_world(rng, model, 30)
            assert planner.prepare_repairs() > 0 or not first.reachable
            for _, (_, _, goal) in checked_replans(rng, field, planner, first, pose):
                if planner._ip[kernels.IP_POT]:
                    prepared += 1
                    plain = replace(model, c=0.0)
                    exact = (
                        dijkstra(oracle_graph(field, plain, goal), indices=planner._pot_anchor)
                        / field.frame.resolution
                    )
                    assert np.all(planner._pot <= exact + 1e-9)  # a lower bound everywhere
                if rng.random() < 0.2:
                    # on the field as it is, or (as a simulation does) without some circles
                    keys = [key for key in field.circles if rng.random() < 0.5]
                    base = field.arrays_without(keys) if keys else None
                    if planner.begin_prepare(background=True, base=base):
                        assert planner.finish_prepare() > 0
    assert prepared >= 100


def test_the_band_survives_cheaper_cells() -> None:
    """Obstacles that move away or go make cells cheaper and lower the potential P (people
    walking past do so every step): the band stays on, consistent, and every replan equals
    A*'s (band_lower follows the edges out of the cells whose P fell)."""
    model = MODELS["lattice"]
    rng = np.random.default_rng(5)
    kept = 0
    for _ in range(12):
        frame, occupied, _circles = random_world(rng, int(rng.integers(15, 30)), 0)
        field = CostField(frame, occupied, model)
        handles = []
        for _ in range(4):
            handles.append(field.add_circle(random_circle(rng, frame, (0.8, 2.5)))[0])
        start, goal = free_cell(field, rng), free_cell(field, rng)
        planner = DStarLite(field)
        if not planner.plan(start, goal).reachable or not planner.prepare_repairs(4.0):
            continue
        for step in range(8):
            pot = planner._pot.copy()
            i = int(rng.integers(len(handles)))
            if step % 2:
                dx, dy = rng.uniform(-2.0, 2.0, 2)
                c = handles[i].circle
                handles[i], changed = field.move_circle(handles[i], c.x + dx, c.y + dy)
            else:
                changed = field.remove_circle(handles[i])
                handles[i], added = field.add_circle(random_circle(rng, frame, (0.8, 2.5)))
                changed = np.union1d(changed, added)
            planner.notify_changed(changed)
            assert planner._ip[kernels.IP_BAND]
            kept += int((planner._pot < pot).any())
            assert_band_consistent(planner, field, goal)
            if field.blocked[start] or field.blocked[goal]:
                continue
            result = planner.replan()
            assert result.cost == pytest.approx(AStar(field).plan(start, goal).cost, abs=1e-9)
    assert kept >= 20  # changes that lowered P with the band on


def test_a_band_built_without_the_passers_by_needs_no_lowering() -> None:
    """A band prepared on a thread on the field without some circles (people walking):
    while they move, are added and leave, it stays as built (nothing is cheaper than its
    field), consistent, and every replan equals A*'s; a circle of its own field removed
    makes it follow (lowered) and it stays consistent."""
    model = MODELS["lattice"]
    rng = np.random.default_rng(9)
    checked = 0
    for _ in range(10):
        frame, occupied, circles = random_world(rng, int(rng.integers(15, 30)), 3)
        field = CostField(frame, occupied, model, circles)
        walkers = []
        for _ in range(3):
            walkers.append(field.add_circle(random_circle(rng, frame, (0.5, 1.5)))[0])
        start, goal = free_cell(field, rng), free_cell(field, rng)
        planner = DStarLite(field)
        if not planner.plan(start, goal).reachable:
            continue
        base = field.arrays_without([h.id for h in walkers])
        assert planner.begin_prepare(4.0, background=True, base=base)
        for step in range(10):
            i = int(rng.integers(len(walkers)))
            c = walkers[i].circle
            dx, dy = rng.uniform(-2.0, 2.0, 2)
            walkers[i], changed = field.move_circle(walkers[i], c.x + dx, c.y + dy)
            planner.notify_changed(changed)
            if step == 2:
                assert planner.finish_prepare() > 0
            if step >= 2:
                assert planner._ip[kernels.IP_BAND] == kernels.BAND_ALONE
                assert_band_consistent(planner, field, goal)
            if not (field.blocked[start] or field.blocked[goal]):
                result = planner.replan()
                assert result.cost == pytest.approx(AStar(field).plan(start, goal).cost, abs=1e-9)
                checked += 1
        for key in list(field.circles)[:3]:  # the band's own field gets cheaper
            planner.notify_changed(field.remove_circle(key))
            assert_band_consistent(planner, field, goal)
        assert planner._ip[kernels.IP_BAND] != 0
    assert checked >= 40


def test_replan_after_a_local_change_expands_little() -> None:
    frame = GridFrame(200, 200, 1.0)
    field = CostField(frame, np.zeros(frame.shape, bool), CostModel(d=1.0, threat_margin=2.0))
    planner = DStarLite(field)
    first = planner.plan((10, 10), (190, 190))
    _, changed = field.add_circle(Circle(100.5, 100.5, 3.0))
    planner.notify_changed(changed)
    second = planner.replan()
    assert second.reachable and second.cost > first.cost
    assert 0 < second.expanded < first.expanded * 50
    assert second.wavefront.raised.any() and (~second.wavefront.raised).any()
    assert second.cost == pytest.approx(AStar(field).plan((10, 10), (190, 190)).cost, abs=1e-9)


def test_a_result_s_points_headings_and_wavefront_follow_its_cells_and_log() -> None:
    """Points are the cells' centres (`GridFrame.cells_to_world`), each heading the
    direction to the next point (the last repeats; a one-cell path keeps the start's), and
    the wavefront the log's cells (~cell for a raise), on frames off the origin."""
    rng = np.random.default_rng(17)
    checked = raised = 0
    for model in (MODELS["plain"], MODELS["lattice"]):
        for _ in range(10):
            size, res = int(rng.integers(8, 30)), float(rng.choice([1.0, 0.5, 0.1]))
            origin = (float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)))
            frame = GridFrame(size, size, res, origin)
            field = CostField(frame, np.zeros(frame.shape, bool), model)
            start = goal = free_cell(field, rng)
            planner = DStarLite(field)
            heading = float(rng.uniform(-math.pi, math.pi))
            alone = planner.plan(start, goal, heading)
            assert alone.headings.tolist() == [heading_index(heading) * math.pi / 4]
            goal = free_cell(field, rng)
            planned = planner.plan(start, goal, heading)
            for result in (planned, AStar(field).plan(start, goal)):
                np.testing.assert_array_equal(result.points, frame.cells_to_world(result.cells))
                if len(result.cells) > 1:
                    step = np.diff(result.points, axis=0)
                    yaw = np.arctan2(step[:, 1], step[:, 0])
                    np.testing.assert_allclose(
                        result.headings, np.append(yaw, yaw[-1]), rtol=0, atol=1e-12
                    )
                    checked += 1
            x, y = planned.points[len(planned.points) // 2]
            _, changed = field.add_circle(Circle(float(x), float(y), 1.0))
            planner.notify_changed(changed)
            repaired = planner.replan()
            log = planner._log[: len(repaired.wavefront)]
            np.testing.assert_array_equal(repaired.wavefront.cells, np.where(log < 0, ~log, log))
            np.testing.assert_array_equal(repaired.wavefront.raised, log < 0)
            raised += bool(repaired.wavefront.raised.any())
    assert checked >= 30 and raised >= 10


def test_walled_in_goal_gives_no_path_and_opens_again() -> None:
    frame = GridFrame(20, 20, 1.0)
    occupied = np.zeros(frame.shape, bool)
    occupied[8:13, 8] = occupied[8:13, 12] = occupied[8, 8:13] = occupied[12, 8:13] = True
    field = CostField(frame, occupied, CostModel())
    for planner in (DStarLite(field), AStar(field)):
        result = planner.plan((1, 1), (10, 10))
        assert not result.reachable and result.cost == math.inf and len(result.cells) == 0
    opened = occupied.copy()
    opened[10, 8] = False
    field2 = CostField(frame, opened, CostModel())
    assert DStarLite(field2).plan((1, 1), (10, 10)).reachable


def test_no_path_then_path_incrementally() -> None:
    frame = GridFrame(20, 20, 1.0)
    occupied = np.zeros(frame.shape, bool)
    occupied[:, 10] = True
    occupied[5, 10] = False
    field = CostField(frame, occupied, CostModel())
    planner = DStarLite(field)
    assert planner.plan((1, 1), (18, 18)).reachable
    handle, changed = field.add_circle(Circle(10.5, 5.5, 0.4))
    planner.notify_changed(changed)
    assert not planner.replan().reachable
    planner.notify_changed(field.remove_circle(handle))
    assert planner.replan().cost == pytest.approx(AStar(field).plan((1, 1), (18, 18)).cost)


def serpentine(lanes: int, cols: int) -> tuple[GridFrame, NDArray[np.bool_]]:
    """Lanes on the even rows, walled apart, each wall open at alternate ends: the route from
    (0, 0) to the last lane's far end is ~lanes * cols cells, its straight distance small."""
    frame = GridFrame(2 * lanes - 1, cols, 1.0)
    occupied = np.zeros(frame.shape, bool)
    for i in range(lanes - 1):
        occupied[2 * i + 1, :] = True
        occupied[2 * i + 1, cols - 1 if i % 2 == 0 else 0] = False
    return frame, occupied


@pytest.mark.parametrize("name", ["plain", "lattice"])
def test_costs_beyond_the_compact_state_are_exact(
    name: str, caplog: pytest.LogCaptureFixture
) -> None:
    """D* Lite's g and rhs count cost quanta in uint32 up to ~4096 cell lengths. A winding
    route longer than that is planned again in float64 (logged) and stays exact when
    repaired; a straight one that long is planned in float64 from the start; an unreachable
    start whose search saturated is still unreachable."""
    model = MODELS[name]
    frame, occupied = serpentine(22, 200)
    field = CostField(frame, occupied, model)
    start, goal = (0, 0), (42, 0)
    planner = DStarLite(field)
    with caplog.at_level("INFO", logger="medagv_viz.planning._planners"):
        result = planner.plan(start, goal)
    assert any("float64" in r.getMessage() for r in caplog.records)
    assert result.cost == pytest.approx(oracle_cost(field, model, start, goal), abs=1e-9)
    assert result.cost > 4096
    handle, changed = field.add_circle(Circle(100.5, 20.5, 0.6))
    planner.notify_changed(changed)
    assert planner.replan().cost == pytest.approx(AStar(field).plan(start, goal).cost, abs=1e-9)
    cut = occupied.copy()
    cut[42, 150] = True  # the last lane's near end is cut off from the route
    with caplog.at_level("INFO", logger="medagv_viz.planning._planners"):
        assert not DStarLite(CostField(frame, cut, model)).plan((42, 10), (0, 0)).reachable
    caplog.clear()
    straight = GridFrame(3, 4300, 1.0)
    field = CostField(straight, np.zeros(straight.shape, bool), model)
    with caplog.at_level("INFO", logger="medagv_viz.planning._planners"):
        result = DStarLite(field).plan((1, 0), (1, 4299))
    assert not caplog.records
    assert result.cost == pytest.approx(oracle_cost(field, model, (1, 0), (1, 4299)), abs=1e-9)


@pytest.mark.parametrize("where", ["start", "goal"])
def test_start_or_goal_in_obstacle_is_a_clear_error(where: str) -> None:
    frame = GridFrame(10, 10, 1.0)
    field = CostField(frame, np.zeros(frame.shape, bool), CostModel(), [Circle(5.5, 5.5, 1.0)])
    cells = {"start": ((5, 5), (1, 1)), "goal": ((1, 1), (5, 5))}[where]
    for planner in (DStarLite(field), AStar(field)):
        with pytest.raises(PlanningError, match=f"{where} .*inside an obstacle"):
            planner.plan(*cells)
        with pytest.raises(PlanningError, match="outside"):
            planner.plan((1, 1), (10, 3))


# ------------------------------------------------------------ §3.2 node selection


def _tiny(blocked_cells: list[Cell], corner_cutting: bool) -> CostField:
    frame = GridFrame(3, 3, 1.0)
    occ = np.zeros((3, 3), bool)
    for rc in blocked_cells:
        occ[rc] = True
    return CostField(frame, occ, CostModel(corner_cutting=corner_cutting))


@pytest.mark.parametrize(
    "side, diagonals",
    [  # paper Fig. 1 around the centre (1, 1): Node2 above, Node4 left, Node5 right, Node7 below
        ((2, 1), [(2, 0), (2, 2)]),  # (1) Node2 blocked forbids Node1 and Node3
        ((1, 0), [(2, 0), (0, 0)]),  # (2) Node4 blocked forbids Node1 and Node6
        ((1, 2), [(2, 2), (0, 2)]),  # (3) Node5 blocked forbids Node3 and Node8
        ((0, 1), [(0, 0), (0, 2)]),  # (4) Node7 blocked forbids Node6 and Node8
    ],
)
def test_corner_rules(side: Cell, diagonals: list[Cell]) -> None:
    for diag in diagonals:
        improved = DStarLite(_tiny([side], corner_cutting=False)).plan((1, 1), diag)
        assert improved.cost == pytest.approx(2.0)  # two orthogonal steps, not one diagonal
        assert len(improved.cells) == 3
        traditional = DStarLite(_tiny([side], corner_cutting=True)).plan((1, 1), diag)
        assert traditional.cost == pytest.approx(1.41)
        assert [tuple(c) for c in traditional.cells] == [(1, 1), diag]


def test_orthogonal_preferred_on_equal_cost() -> None:
    # diagonal 2.0 makes "diagonal" and "two orthogonal steps" cost the same
    frame = GridFrame(3, 3, 1.0)
    field = CostField(frame, np.zeros((3, 3), bool), CostModel(diagonal=2.0))
    for planner in (DStarLite(field), AStar(field)):
        result = planner.plan((0, 0), (0, 2))
        assert [tuple(c) for c in result.cells] == [(0, 0), (0, 1), (0, 2)]


def test_exact_small_path() -> None:
    frame = GridFrame(4, 5, 1.0)
    occ = np.zeros((4, 5), bool)
    occ[0:3, 2] = True  # a wall from the bottom, open at the top row
    field = CostField(frame, occ, CostModel())
    result = DStarLite(field).plan((0, 0), (0, 4))
    # (2, 1) -> (3, 2) would pass the wall cell (2, 2): forbidden, so the path climbs to row 3
    # at column 1; where a diagonal and an orthogonal step tie, the orthogonal one is taken.
    assert [tuple(c) for c in result.cells] == [
        (0, 0),
        (1, 0),
        (2, 0),
        (3, 1),
        (3, 2),
        (3, 3),
        (2, 3),
        (1, 3),
        (0, 4),
    ]
    assert result.cost == pytest.approx(6 + 2 * 1.41, abs=1e-5)
    assert result.cost == pytest.approx(oracle_cost(field, field.model, (0, 0), (0, 4)), abs=1e-9)


def test_a_plan_s_points_are_its_cells_centres() -> None:
    """The path's points come from the frame's own cell -> world mapping (an offset origin, a
    fine resolution), for both planners on both state spaces, and after a repair."""
    frame = GridFrame(60, 80, 0.05, origin=(-3.2, 7.1))
    occ = np.zeros(frame.shape, bool)
    occ[10:50, 40] = True
    for model in (MODELS["threat"], MODELS["lattice"]):
        for make in (DStarLite, AStar):
            field = CostField(frame, occ, replace(model, robot_radius=0.1))
            planner = make(field)
            result = planner.plan((5, 5), (55, 75))
            x, y = result.points[len(result.points) // 2]
            _, changed = field.add_circle(Circle(float(x), float(y), 0.2))
            planner.notify_changed(changed)
            for res in (result, planner.replan()):
                assert res.reachable
                np.testing.assert_array_equal(res.points, frame.cells_to_world(res.cells))
                assert res.cells.dtype == np.int64


# ------------------------------------------------------------ formulas


def test_threat_decay_and_paper_values() -> None:
    delta = np.array([-0.01, 0.0, 0.5, 1.0, 2.0, 2.01])
    decay = threat_cost(delta, margin=2.0, model="decay")
    np.testing.assert_allclose(decay[1:], [15.0, 2**2.25 - 1, 1.0, 0.0, 0.0])
    assert decay[0] == math.inf
    paper = threat_cost(delta, margin=2.0, model="paper")
    np.testing.assert_allclose(paper[1:], [1.0, 2**0.25, 2.0, 16.0, 0.0])
    assert paper[0] == math.inf
    # a margin in metres keeps the shape: half the margin, same value
    assert threat_cost(np.array([0.25]), 0.5)[0] == pytest.approx(decay[3])


def test_octile_heuristic_eq8() -> None:
    frame = GridFrame(30, 30, 1.0)
    field = CostField(frame, np.zeros(frame.shape, bool), CostModel())
    # an empty grid: the cost is exactly eq. (8), 1.41 * min + | |dx| - |dy| |
    for (r0, c0), (r1, c1) in [((0, 0), (5, 12)), ((20, 3), (2, 9)), ((7, 7), (7, 29))]:
        dx, dy = abs(c1 - c0), abs(r1 - r0)
        expected = 1.41 * min(dx, dy) + abs(dx - dy)
        assert DStarLite(field).plan((r0, c0), (r1, c1)).cost == pytest.approx(expected, abs=1e-5)


def test_deviation_turn_cost_eq4_by_hand() -> None:
    # From (0, 0) east to (0, 1) with the goal at (2, 1): the AGV then heads east (yaw 0),
    # the bearing from (0, 1) to the goal is 90 degrees, so thr = pi/2.
    frame = GridFrame(3, 3, 1.0)
    field = CostField(frame, np.zeros((3, 3), bool), CostModel(c=1.0, turn="deviation"))
    planner = DStarLite(field)
    planner.plan((0, 0), (2, 1))
    cost = planner.path_cost(np.array([[0, 0], [0, 1], [1, 1], [2, 1]]))
    assert cost == pytest.approx(1 + math.pi / 2 + 1 + 0 + 1, abs=1e-5)


def test_turn_angle_lattice_by_hand() -> None:
    frame = GridFrame(3, 3, 1.0)
    field = CostField(frame, np.zeros((3, 3), bool), CostModel(c=1.0, turn="angle"))
    planner = DStarLite(field)
    planner.plan((0, 0), (0, 2), heading=math.pi / 2)  # facing north, goal to the east
    cost = planner.path_cost(np.array([[0, 0], [0, 1], [0, 2]]), heading=math.pi / 2)
    assert cost == pytest.approx(2 + math.pi / 2, abs=1e-5)  # one 90 degree turn, then straight
    assert planner.replan().cost <= cost + 1e-9


def test_state_is_at_most_16_bytes_per_cell() -> None:
    """g (uint32 quanta; float64 when wide) and the heap slot per state, plus the heap
    entries (key, node, rhs of g's dtype) of what a plan queued: a wide planner holds 4
    bytes more per state and per heap entry."""
    frame = GridFrame(50, 50, 1.0)
    field = CostField(frame, np.zeros(frame.shape, bool), CostModel())
    compact, wide = DStarLite(field), DStarLite(field, wide=True)
    for planner in (compact, wide):
        planner.plan((0, 0), (49, 49))
    assert 8 < compact.bytes_per_cell <= 16
    assert 4 < wide.bytes_per_cell - compact.bytes_per_cell <= 8


def test_a_repaired_descent_is_the_whole_descent_walked_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A replan with the robot put repairs the cached descent near the changed and the
    expanded cells, walking from each step that now goes elsewhere until it rejoins the
    path: state for state what the greedy descent walked from the start gives
    (`extract_path`), with people appearing on and beside the path, stepping about it and
    leaving between replans, on open floors (ties everywhere) and cluttered ones."""
    rng = np.random.default_rng(31)
    repaired = kernels.repaired_descent
    repairs = {False: 0, True: 0}  # repairs that changed the path, by whether it expanded

    def counted(*args: Any) -> tuple[NDArray[np.int64], bool]:
        cols, states, changed, expanded = args[3], args[5], args[6], args[7]
        result = repaired(*args)
        cells = np.concatenate([changed, np.where(expanded < 0, ~expanded, expanded)])
        r, c = divmod(cells, cols)
        box = (np.ptp(r) + 3) * (np.ptp(c) + 3)  # with the neighbours, unclipped
        if cells.size <= states.size and box <= kernels.REPAIR_BOX_PER_STATE * states.size:
            repairs[expanded.size > 0] += result[1]  # a repair, not the whole walk
        return result

    monkeypatch.setattr(kernels, "repaired_descent", counted)
    for model in (MODELS["threat"], MODELS["lattice"], MODELS["plain"], MODELS["traditional"]):
        for world in range(40):
            size = int(rng.integers(30, 60))
            frame, occupied, circles = random_world(rng, size, 10)
            if world % 4:
                occupied[:] = False
                circles = []
            field = CostField(frame, occupied, model, circles)
            # near opposite corners: a long path, which most changes leave alone
            start, goal = nearest_free(field, (1, 1)), nearest_free(field, (size - 2, size - 2))
            planner = DStarLite(field)
            result = planner.plan(start, goal)
            if not result.reachable or len(result.cells) < 8:
                continue
            people = [field.add_circle(random_circle(rng, frame, (0.3, 0.7)))[0] for _ in "ab"]
            planner.notify_changed(np.arange(frame.rows * frame.cols))
            planner.replan()
            for _step in range(40):
                i = int(rng.integers(len(people)))
                if result.reachable:  # on or beside the path, else anywhere
                    r, c = result.cells[int(rng.integers(len(result.cells)))]
                else:
                    r, c = rng.integers(0, size, 2)
                x, y = frame.cell_to_world(int(r), int(c)) + rng.uniform(-1.5, 1.5, 2)
                if rng.random() < 0.2:  # leaves, and another appears there
                    planner.notify_changed(field.remove_circle(people[i]))
                    circle = Circle(float(x), float(y), rng.uniform(0.3, 0.7))
                    people[i], changed = field.add_circle(circle)
                else:
                    people[i], changed = field.move_circle(people[i], float(x), float(y))
                planner.notify_changed(changed)
                result = planner.replan()
                walked = kernels.extract_path(
                    planner._mult, planner._emask, frame.rows, frame.cols, planner._g,
                    planner._start_state(), planner._ip, planner._fp,
                )  # fmt: skip
                assert planner._path is not None
                np.testing.assert_array_equal(planner._path[1], walked)
                if result.reachable:
                    assert planner.path_cost(result.cells) == pytest.approx(result.cost)
    assert repairs[False] >= 5 and repairs[True] >= 200  # (11 and 798 when written)


def test_a_person_stepping_across_the_path_keeps_the_cached_descent_exact() -> None:
    """Replans that expand nothing reuse and repair the previous descent; it must stay a
    valid path of exactly the reported (optimal) cost."""
    rng = np.random.default_rng(3)
    for model in (MODELS["threat"], MODELS["lattice"], MODELS["plain"]):
        frame, occupied, circles = random_world(rng, 40, 8)
        field = CostField(frame, occupied, model, circles)
        start, goal = free_cell(field, rng), free_cell(field, rng)
        planner = DStarLite(field)
        first = planner.plan(start, goal)
        if not first.reachable or len(first.cells) < 12:
            continue
        r, c = first.cells[8]
        handle, changed = field.add_circle(Circle(c - 4.5, r + 0.5, 0.6))
        planner.notify_changed(changed)
        reused = 0
        for step in range(10):
            handle, changed = field.move_circle(handle, c - 4.5 + step, r + 0.5)
            planner.notify_changed(changed)
            result = planner.replan()
            reused += result.expanded == 0
            fresh = AStar(field).plan(start, goal)
            assert result.cost == pytest.approx(fresh.cost, abs=1e-9)
            if result.reachable:
                assert planner.path_cost(result.cells) == pytest.approx(result.cost, abs=1e-9)
                assert tuple(result.cells[0]) == start and tuple(result.cells[-1]) == goal

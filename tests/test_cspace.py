"""The exact configuration space against brute-force geometry written here.

A cell is blocked when the AGV's disc at its centre overlaps an occupied square or a circle;
a move the planners may take must keep the disc clear along its whole segment.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from medagv_viz.app._scene import threat_top
from medagv_viz.planning import AStar, CircleHandle, CostField, CostModel, DStarLite
from medagv_viz.ward import Circle, GridFrame, ThreatModel, load_ward, resolve_map

DR = np.array([0, 1, 1, 1, 0, -1, -1, -1])
DC = np.array([1, 1, 0, -1, -1, -1, 0, 1])
TIE = 1e-9  # distances this close to the radius may go either way
Coords = NDArray[np.float64] | float  # points given as arrays of any shape, or one number


def point_to_squares(
    px: Coords, py: Coords, squares: Sequence[tuple[float, float]], res: float
) -> NDArray[np.float64]:
    """Distance from points (any shape) to the nearest closed square (x0, y0) of side res."""
    best = np.full(np.shape(px), np.inf)
    for x0, y0 in squares:
        dx = np.maximum(np.maximum(x0 - px, 0.0), px - (x0 + res))
        dy = np.maximum(np.maximum(y0 - py, 0.0), py - (y0 + res))
        best = np.minimum(best, np.hypot(dx, dy))
    return best


def point_to_circles(px: Coords, py: Coords, circles: Sequence[Circle]) -> NDArray[np.float64]:
    best = np.full(np.shape(px), np.inf)
    for c in circles:
        best = np.minimum(best, np.maximum(np.hypot(px - c.x, py - c.y) - c.radius, 0.0))
    return best


def segment_to_circles(
    ax: Coords, ay: Coords, bx: Coords, by: Coords, circles: Sequence[Circle]
) -> NDArray[np.float64]:
    """Closed form: distance from segments a-b to circle surfaces (0 if they enter)."""
    best = np.full(np.shape(ax), np.inf)
    vx, vy = bx - ax, by - ay
    for c in circles:
        t = np.clip(((c.x - ax) * vx + (c.y - ay) * vy) / (vx * vx + vy * vy), 0.0, 1.0)
        d = np.hypot(ax + t * vx - c.x, ay + t * vy - c.y) - c.radius
        best = np.minimum(best, np.maximum(d, 0.0))
    return best


def random_map(
    rng: np.random.Generator, res: float
) -> tuple[GridFrame, NDArray[np.bool_], list[Circle], float]:
    size = int(rng.integers(14, 26))
    frame = GridFrame(size, size, res, (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2))))
    occ = np.zeros(frame.shape, bool)
    occ[rng.random(frame.shape) < 0.04] = True  # specks
    for _ in range(int(rng.integers(1, 4))):  # wall runs
        r, c = rng.integers(0, size, 2)
        n = int(rng.integers(2, size // 2))
        if rng.random() < 0.5:
            occ[r, c : c + n] = True
        else:
            occ[r : r + n, c] = True
    ox, oy = frame.origin
    circles = [
        Circle(
            float(ox + rng.uniform(0, size * res)),
            float(oy + rng.uniform(0, size * res)),
            float(rng.uniform(0.1, 2.5) * res),
        )
        for _ in range(int(rng.integers(0, 6)))
    ]
    radius = float(rng.uniform(0.3, 3.5) * res)
    return frame, occ, circles, radius


def edit_field(
    field: CostField,
    op: str,
    x: float,
    y: float,
    radius: float,
    draw: tuple[float, float],
    pick: int,
) -> None:
    """One drawn edit: "add" a circle at (x, y) (also when the field has none), "move" the
    circle picked by draw[0] there, or remove the one picked by draw[1] (picked as
    key number int(draw * pick) modulo the count)."""
    keys = sorted(field.circles)
    if op == "add" or not keys:
        field.add_circle(Circle(x, y, radius))
    elif op == "move":
        field.move_circle(keys[int(draw[0] * pick) % len(keys)], x, y, radius)
    else:
        field.remove_circle(keys[int(draw[1] * pick) % len(keys)])


def check_field(
    field: CostField,
    occ: NDArray[np.bool_],
    circles: Sequence[Circle],
    radius: float,
    rng: np.random.Generator,
) -> int:
    """Assert blocked cells and permitted moves against brute force; returns moves checked."""
    frame = field.frame
    res = frame.resolution
    ox, oy = frame.origin
    squares = [(ox + c * res, oy + r * res) for r, c in np.argwhere(occ)]
    xs, ys = frame.cell_centres()
    d = np.minimum(point_to_squares(xs, ys, squares, res), point_to_circles(xs, ys, circles))
    truly = (d < radius) | (d <= 0.0)
    decided = np.abs(d - radius) > TIE
    assert np.array_equal(field.blocked[decided], truly[decided])
    assert not (~field.blocked & (d < radius - TIE)).any()  # never optimistic
    # exact distance, as reported, up to the reach
    near = d < field.reach - TIE
    np.testing.assert_allclose(field.distance[near], d[near], atol=1e-9)
    # ... and at single cells (a path's samples), without the whole map
    rr, cc = np.nonzero(near)
    np.testing.assert_allclose(field.distance_at(rr, cc), d[near], atol=1e-9)
    every = np.indices(frame.shape).reshape(2, -1)
    np.testing.assert_array_equal(field.distance_at(*every), field.distance.ravel())
    np.testing.assert_array_equal(field.threat_at(*every), field.threat.ravel())
    rows, cols = frame.shape
    checked = 0
    t = np.linspace(0.0, 1.0, 65)
    for k in range(8):
        for r, c in np.argwhere(~field.blocked):
            nr, nc = r + DR[k], c + DC[k]
            if not (0 <= nr < rows and 0 <= nc < cols) or field.blocked[nr, nc]:
                continue
            cut = field.blocked[r, nc] or field.blocked[nr, c]
            if k % 2 and not field.model.corner_cutting and cut:
                continue
            ax, ay = xs[r, c], ys[r, c]
            bx, by = xs[nr, nc], ys[nr, nc]
            px, py = ax + t * (bx - ax), ay + t * (by - ay)
            sq = point_to_squares(px, py, squares, res).min()  # sampled: >= the true minimum
            ci = segment_to_circles(ax, ay, bx, by, circles)
            swept = min(sq, float(ci))
            bit = (field.edge_blocked[r, c] >> k) & 1
            if bit == 0:
                # permitted: the sampled distance can only overstate, so this is necessary
                assert swept >= radius - TIE, (k, r, c, swept, radius)
                checked += 1
            else:
                # refused: some point of the segment truly comes closer than the radius
                slack = float(np.hypot(bx - ax, by - ay)) / 64  # sampling step
                assert swept < radius + slack + TIE, (k, r, c, swept, radius)
    return checked


@pytest.mark.parametrize("res", [0.05, 0.1, 0.25, 0.5, 1.0])
@pytest.mark.parametrize("corner_cutting", [False, True])
def test_cspace_matches_brute_force(res: float, corner_cutting: bool) -> None:
    rng = np.random.default_rng(int(res * 1000) + corner_cutting)
    checked = 0
    for _ in range(6):
        frame, occ, circles, radius = random_map(rng, res)
        model = CostModel(robot_radius=radius, corner_cutting=corner_cutting, d=1.0)
        field = CostField(frame, occ, model, circles)
        checked += check_field(field, occ, circles, radius, rng)
    assert checked > 500  # enough free moves to mean something


def test_local_updates_equal_a_fresh_field() -> None:
    """Add, move and remove circles: the field equals one built from scratch, and the changed
    cells it reports cover every cell whose multiplier or edge bits differ."""
    rng = np.random.default_rng(5)
    for res in (0.1, 0.5):
        frame, occ, circles, radius = random_map(rng, res)
        for corner in (False, True):
            model = CostModel(robot_radius=radius, corner_cutting=corner, d=1.0)
            field = CostField(frame, occ, model, circles)
            handles: list[CircleHandle] = []
            for _ in range(25):
                before_m, before_e = field.multiplier.copy(), field.edge_blocked.copy()
                if handles and rng.random() < 0.4:
                    changed = field.remove_circle(handles.pop(int(rng.integers(len(handles)))))
                elif handles and rng.random() < 0.5:
                    i = int(rng.integers(len(handles)))
                    h = handles[i]
                    handles[i], changed = field.move_circle(
                        h, h.circle.x + rng.normal() * res, h.circle.y + rng.normal() * res
                    )
                else:
                    x, y = rng.uniform(0, frame.cols * res, 2) + frame.origin
                    h, changed = field.add_circle(Circle(x, y, rng.uniform(0.2, 2.0) * res))
                    handles.append(h)
                fresh = CostField(frame, occ, model, list(field.circles.values()))
                np.testing.assert_array_equal(field.multiplier, fresh.multiplier)
                np.testing.assert_array_equal(field.edge_blocked, fresh.edge_blocked)
                np.testing.assert_array_equal(field.distance, fresh.distance)
                differ = (before_m != field.multiplier) | (before_e != field.edge_blocked)
                assert set(np.flatnonzero(differ)) <= set(changed.tolist())
            # the field without some of its circles, as a fresh field without them has it
            keys = [h.id for h in handles if rng.random() < 0.5]
            mult, edges = field.arrays_without(keys)
            kept = [c for key, c in field.circles.items() if key not in keys]
            fewer = CostField(frame, occ, model, kept)
            np.testing.assert_array_equal(mult, fewer.multiplier)
            np.testing.assert_array_equal(edges, fewer.edge_blocked)
            fresh = CostField(frame, occ, model, list(field.circles.values()))
            np.testing.assert_array_equal(field.multiplier, fresh.multiplier)  # left as it was
            np.testing.assert_array_equal(field.edge_blocked, fresh.edge_blocked)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    res=st.sampled_from([0.05, 0.1, 0.5]),
    corner=st.booleans(),
    threat=st.sampled_from(["decay", "paper"]),
    margin=st.one_of(st.just(0.0), st.floats(0.01, 6.0)),  # cells; none, or not a sliver
    added=st.lists(
        st.tuples(st.floats(-0.2, 1.2), st.floats(-0.2, 1.2), st.floats(0.1, 3.0), st.booleans()),
        max_size=8,
    ),
    drop_built=st.lists(st.booleans(), min_size=6, max_size=6),
    unknown_key=st.booleans(),
)
def test_arrays_without_equal_a_fresh_field_without_those_circles(
    seed: int,
    res: float,
    corner: bool,
    threat: ThreatModel,
    margin: float,
    added: list[tuple[float, float, float, bool]],
    drop_built: list[bool],
    unknown_key: bool,
) -> None:
    """`arrays_without(keys)` is, bit for bit, the multiplier and edge bits of a field built
    without the circles `keys` (some off the map's edge, a key not on the field), and leaves
    the field exactly as it was."""
    frame, occ, built, radius = random_map(np.random.default_rng(seed), res)
    model = CostModel(
        robot_radius=radius, corner_cutting=corner, d=1.0, threat=threat, threat_margin=margin * res
    )
    field = CostField(frame, occ, model, built)
    drop = {key for key in range(len(built)) if drop_built[key]}  # random_map: <= 5 circles
    side = frame.cols * res
    for fx, fy, fr, gone in added:
        x, y = frame.origin[0] + fx * side, frame.origin[1] + fy * side
        handle, _ = field.add_circle(Circle(x, y, fr * res))
        if gone:
            drop.add(handle.id)
    keys = sorted(drop) + ([10_000] if unknown_key else [])
    before = (field.multiplier.copy(), field.edge_blocked.copy(), field.blocked.copy())
    circles = field.circles

    mult, edges = field.arrays_without(keys)

    fewer = CostField(frame, occ, model, [c for k, c in circles.items() if k not in drop])
    assert mult.dtype == fewer.multiplier.dtype and edges.dtype == fewer.edge_blocked.dtype
    np.testing.assert_array_equal(mult, fewer.multiplier)
    np.testing.assert_array_equal(edges, fewer.edge_blocked)
    assert field.circles == circles
    for now, then in zip(
        (field.multiplier, field.edge_blocked, field.blocked), before, strict=True
    ):
        np.testing.assert_array_equal(now, then)
    assert field.add_circle(Circle(0.0, 0.0, res))[0].id == len(built) + len(added)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    res=st.sampled_from([0.05, 0.1, 0.5]),
    threat=st.sampled_from(["decay", "paper"]),
    margin=st.one_of(st.just(0.0), st.floats(0.01, 6.0)),  # cells; none, or not a sliver
    ops=st.lists(
        st.tuples(
            st.sampled_from(["add", "move", "remove"]),
            st.floats(-0.2, 1.2),
            st.floats(-0.2, 1.2),
            st.floats(0.1, 3.0),
            st.booleans(),
        ),
        max_size=12,
    ),
)
def test_max_threat_is_the_whole_maps_top_after_any_edits(
    seed: int,
    res: float,
    threat: ThreatModel,
    margin: float,
    ops: list[tuple[str, float, float, float, bool]],
) -> None:
    """The field's kept `max_threat` is the threat legend's top of the whole map's threat
    (`threat_top(field.threat)`), read at any point of a sequence of circles added, moved
    and removed (several edits between two reads, as between two new plans)."""
    frame, occ, built, radius = random_map(np.random.default_rng(seed), res)
    model = CostModel(robot_radius=radius, d=1.0, threat=threat, threat_margin=margin * res)
    field = CostField(frame, occ, model, built)
    assert field.max_threat == threat_top(field.threat)
    side = frame.cols * res
    for op, fx, fy, fr, read in ops:
        x, y = frame.origin[0] + fx * side, frame.origin[1] + fy * side
        edit_field(field, op, x, y, fr * res, (fx, fy), pick=7)
        if read:
            assert field.max_threat == threat_top(field.threat)
    assert field.max_threat == threat_top(field.threat)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    res=st.sampled_from([0.05, 0.5]),
    corner=st.booleans(),
    count=st.integers(0, 60),
    ops=st.lists(
        st.tuples(
            st.sampled_from(["add", "move", "remove"]),
            st.floats(-0.1, 1.1),
            st.floats(-0.1, 1.1),
            st.floats(0.1, 2.0),
        ),
        max_size=10,
    ),
)
def test_a_field_of_many_circles_is_kept_and_measured_as_one_built_afresh(
    seed: int, res: float, corner: bool, count: int, ops: list[tuple[str, float, float, float]]
) -> None:
    """With dozens of circles scattered over a map (most far from any one edit), circles
    added, moved and removed leave the field bit for bit as one built afresh with them, and
    the distances from points and segments to the obstacles are the brute force over every
    wall square and circle, capped where the field caps them."""
    rng = np.random.default_rng(seed)
    frame, occ, _, radius = random_map(rng, res)
    big = GridFrame(3 * frame.rows, 3 * frame.cols, res, frame.origin)
    walls = np.zeros(big.shape, bool)
    walls[: frame.rows, : frame.cols] = occ
    side = big.cols * res
    ox, oy = big.origin
    built = [
        Circle(ox + float(x) * side, oy + float(y) * side, float(r) * res)
        for x, y, r in rng.uniform((0.0, 0.0, 0.1), (1.0, 1.0, 1.5), (count, 3))
    ]
    model = CostModel(robot_radius=radius, corner_cutting=corner, d=1.0, threat_margin=2 * res)
    field = CostField(big, walls, model, built)
    for op, fx, fy, fr in ops:
        x, y = ox + fx * side, oy + fy * side
        edit_field(field, op, x, y, fr * res, (fx, fy), pick=97)
        fresh = CostField(big, walls, model, list(field.circles.values()))
        np.testing.assert_array_equal(field.multiplier, fresh.multiplier)
        np.testing.assert_array_equal(field.edge_blocked, fresh.edge_blocked)
    circles = list(field.circles.values())
    squares = [big.cell_to_world(r, c) for r, c in zip(*np.nonzero(walls), strict=True)]
    squares = [(x - res / 2, y - res / 2) for x, y in squares]
    px = ox + rng.uniform(-0.05, 1.05, 200) * side
    py = oy + rng.uniform(-0.05, 1.05, 200) * side
    brute = np.minimum(point_to_squares(px, py, squares, res), point_to_circles(px, py, circles))
    np.testing.assert_allclose(field.surface_distance(px, py), np.minimum(brute, field.reach))
    cap = 4 * res
    near, _ = field.nearest_surface(px, py, cap)
    np.testing.assert_allclose(near, np.minimum(brute, cap))
    seg = field.segment_distance(np.column_stack((px, py))[:20], cap)
    ax, ay, bx, by = px[:19], py[:19], px[1:20], py[1:20]
    to_walls = CostField(big, walls, model).segment_distance(np.column_stack((px, py))[:20], cap)
    to_circles = segment_to_circles(ax, ay, bx, by, circles)
    np.testing.assert_allclose(seg, np.minimum(np.minimum(to_walls, to_circles), cap))
    rr, cc = rng.integers(0, big.rows, 300), rng.integers(0, big.cols, 300)
    np.testing.assert_array_equal(field.distance_at(rr, cc), field.distance[rr, cc])


def test_paper_100_inflation_blocks_cells_near_circles() -> None:
    """The issue's count: at 1 m cells and a 0.5 m AGV every cell whose disc overlaps a circle
    is blocked, which the old centre-to-centre test missed (250 cells)."""
    ward = load_ward(resolve_map("paper_100"))
    model = CostModel(robot_radius=ward.agv.radius)
    field = CostField(ward.frame, ward.occupied, model, ward.static_obstacles)
    xs, ys = ward.frame.cell_centres()
    d = point_to_circles(xs, ys, ward.static_obstacles)
    assert np.array_equal(field.blocked & ~ward.occupied, (d < ward.agv.radius) & ~ward.occupied)
    assert (field.blocked & ~ward.occupied).sum() > 0


def test_planned_paths_keep_the_disc_clear() -> None:
    """Every move of a planned path, both presets, is clear for the disc (brute force)."""
    rng = np.random.default_rng(11)
    for _ in range(8):
        frame, occ, circles, radius = random_map(rng, float(rng.choice([0.05, 0.2, 1.0])))
        for corner in (False, True):
            field = CostField(
                frame, occ, CostModel(robot_radius=radius, corner_cutting=corner), circles
            )
            free = np.argwhere(~field.blocked)
            if len(free) < 2:
                continue
            (ar, ac), (br, bc) = (free[rng.integers(len(free))] for _ in range(2))
            a, b = (int(ar), int(ac)), (int(br), int(bc))
            res = frame.resolution
            squares = [
                (frame.origin[0] + c * res, frame.origin[1] + r * res) for r, c in np.argwhere(occ)
            ]
            for planner in (DStarLite(field), AStar(field)):
                result = planner.plan(a, b)
                if not result.reachable:
                    continue
                p = result.points
                t = np.linspace(0, 1, 33)[None, :]
                px = p[:-1, :1] + t * (p[1:, :1] - p[:-1, :1])
                py = p[:-1, 1:] + t * (p[1:, 1:] - p[:-1, 1:])
                d = np.minimum(
                    point_to_squares(px, py, squares, res), point_to_circles(px, py, circles)
                )
                assert d.min() >= radius - TIE

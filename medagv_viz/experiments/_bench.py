"""The benchmark: how fast the planner is, measured against baselines in the same process.

Every figure sits beside a baseline timed on the same map, the same cost model and the same
machine seconds earlier: from-scratch A* (this package's compiled A*, same edge costs) for
the initial plan and for every replan, and the C++ `pyastar2d` where it is installed. The
figure functions take a map and return plain dicts, so the tests can run them on tiny maps;
`run_all` chooses the maps; `medagv_viz.cli.bench` prints.
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.interpolate import CubicSpline

from medagv_viz.experiments._floorplan import hospital_floor
from medagv_viz.paths import smooth_path
from medagv_viz.planning import (
    AStar,
    Cell,
    CostField,
    CostModel,
    DStarLite,
    PlanningError,
    PlanResult,
    warm_up,
)
from medagv_viz.simulation import (
    AddObstacle,
    EditRefused,
    RemoveObstacle,
    Replanned,
    SimConfig,
    Simulation,
)
from medagv_viz.ward import Circle, GridFrame, Pedestrian, Ward, load_ward

PLAIN = "plain 2D"
IMPROVED = "improved"
SCENARIOS = ("pedestrian_step", "obstacle_added", "obstacle_removed")
SCENARIO_TITLES = {
    "pedestrian_step": "pedestrian step",
    "obstacle_added": "obstacle added",
    "obstacle_removed": "obstacle removed",
}
DEFAULT_SIZES = (100, 500, 1000)
QUICK_SIZES = (100, 200)
FLOOR_CELLS = 600_000
SCALE_SIZES = (250_000, 500_000, 1_000_000, 2_000_000, 4_000_000)
MIN_SIZE = 64


@dataclass(frozen=True)
class BenchMap:
    """One benchmark map: the grid, its circles, the query, and the two cost models to time."""

    name: str
    frame: GridFrame
    occupied: NDArray[np.bool_]
    circles: tuple[Circle, ...]
    start: Cell
    goal: Cell
    models: dict[str, CostModel]
    seed: int | None = None

    @property
    def heading(self) -> float:
        """The start heading: facing the goal, so the lattice's first turn is not an artefact."""
        (sx, sy), (gx, gy) = (self.frame.cell_to_world(*c) for c in (self.start, self.goal))
        return math.atan2(gy - sy, gx - sx)

    def field(self, model: CostModel) -> CostField:
        """A fresh field: the replan scenarios edit it, so each model gets its own."""
        return CostField(self.frame, self.occupied, model, self.circles)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "rows": self.frame.rows,
            "cols": self.frame.cols,
            "resolution_m": self.frame.resolution,
            "occupied_cells": int(self.occupied.sum()),
            "circles": len(self.circles),
            "seed": self.seed,
            "start_cell": list(self.start),
            "goal_cell": list(self.goal),
        }


@dataclass
class CostCheck:
    """Collects every D* vs A* cost comparison: both are optimal, so any difference is a bug."""

    checked: int = 0
    mismatches: list[str] = field(default_factory=list)

    def __call__(self, where: str, dstar: float, astar: float) -> None:
        self.checked += 1
        same = (math.isinf(dstar) and math.isinf(astar)) or math.isclose(
            dstar, astar, rel_tol=1e-9, abs_tol=1e-9
        )
        if not same:
            self.mismatches.append(f"{where}: D* cost {dstar!r} != A* cost {astar!r}")


# ---------------------------------------------------------------------------------- maps


def _nearest_free(blocked: NDArray[np.bool_], *cells: Cell) -> list[Cell]:
    """The free cell nearest to each of `cells` (the cell itself when free)."""
    if blocked.all():
        raise PlanningError("the map has no free cell")
    _, (rows, cols) = ndimage.distance_transform_edt(blocked, return_indices=True)
    return [(int(rows[cell]), int(cols[cell])) for cell in cells]


def _connected(blocked: NDArray[np.bool_], a: Cell, b: Cell) -> bool:
    """Whether a path exists; 4-connectivity is exact because no model here cuts corners."""
    labels, _ = ndimage.label(~blocked)
    return bool(labels[a] > 0 and labels[a] == labels[b])


def random_map(size: int, seed: int = 0, density: float = 1.5, tries: int = 1000) -> BenchMap:
    """A size² map of 1 m cells with `density * size` random circles of radius 1-6 m.

    Start and goal lie near (5 %, 5 %) and (95 %, 95 %), moved to the nearest free cells; a
    seed whose start and goal are not connected is replaced by the next one.
    """
    frame = GridFrame(size, size, 1.0)
    occupied = np.zeros(frame.shape, dtype=np.bool_)
    plain = CostModel(d=1.0, threat_margin=2.0, robot_radius=0.5)
    improved = CostModel(c=0.5, d=1.0, threat_margin=2.0, robot_radius=0.5)
    count = round(density * size)
    near, far = int(0.05 * size), min(round(0.95 * size), size - 1)
    for attempt in range(seed, seed + tries):
        rng = np.random.default_rng(attempt)
        centres = rng.uniform(0.0, size, (count, 2))
        radii = rng.uniform(1.0, 6.0, count)
        circles = tuple(
            Circle(float(x), float(y), float(r)) for (x, y), r in zip(centres, radii, strict=True)
        )
        blocked = CostField(frame, occupied, plain, circles).blocked
        if blocked.all():
            continue
        start, goal = _nearest_free(blocked, (near, near), (far, far))
        if start != goal and _connected(blocked, start, goal):
            models = {PLAIN: plain, IMPROVED: improved}
            return BenchMap(
                f"random {size}²", frame, occupied, circles, start, goal, models, attempt
            )
    raise PlanningError(
        f"random {size}² map: no seed in {seed}..{seed + tries - 1} connects start and goal; "
        "use a larger size"
    )


def ward_map(ward: Ward) -> BenchMap:
    """A bundled map: its static circles, its start and goal places, its own improved model;
    "plain 2D" is the same model without the turn term (c = 0), so it runs on the plain grid."""
    improved = CostModel.preset("improved", ward.planner, ward.agv.radius)
    plain = replace(improved, c=0.0)
    blocked = CostField(ward.frame, ward.occupied, plain, ward.static_obstacles).blocked
    start, goal = _nearest_free(
        blocked, *(ward.frame.world_to_cell(*ward.places[name]) for name in ("start", "goal"))
    )
    return BenchMap(
        ward.name,
        ward.frame,
        ward.occupied,
        tuple(ward.static_obstacles),
        start,
        goal,
        {PLAIN: plain, IMPROVED: improved},
    )


# ---------------------------------------------------------------------------------- timing


def _pct(values: Iterable[float], q: float) -> float:
    data = list(values)
    return float(np.percentile(data, q)) if data else math.nan


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 else math.inf


def _timed(call: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = call()
    return out, (time.perf_counter() - t0) * 1e3


def initial_plan_figures(
    bmap: BenchMap, model: CostModel, repeat: int, check: CostCheck, where: str
) -> dict[str, Any]:
    """Median time of a first plan by D* Lite and by A*, each with a fresh planner per repeat
    (the planner's constructor, which only allocates, is not timed)."""
    space = bmap.field(model)
    d_ms: list[float] = []
    a_ms: list[float] = []
    for _ in range(repeat):
        dstar = DStarLite(space, model)
        d_res, ms = _timed(partial(dstar.plan, bmap.start, bmap.goal, bmap.heading))
        d_ms.append(ms)
        astar = AStar(space, model)
        a_res, ms = _timed(partial(astar.plan, bmap.start, bmap.goal, bmap.heading))
        a_ms.append(ms)
        check(f"{where} initial plan", d_res.cost, a_res.cost)
    dstar_ms, astar_ms = _pct(d_ms, 50), _pct(a_ms, 50)
    return {
        "states": dstar.n_states,
        "reachable": d_res.reachable,
        "cost": d_res.cost,
        "path_cells": int(d_res.cells.shape[0]),
        "dstar_ms": dstar_ms,
        "dstar_expanded": d_res.expanded,
        "astar_ms": astar_ms,
        "astar_expanded": a_res.expanded,
        "ratio_dstar_astar": _ratio(dstar_ms, astar_ms),
        "bytes_per_cell": dstar.bytes_per_cell,
    }


def pyastar2d_figures(bmap: BenchMap, model: CostModel, repeat: int) -> dict[str, Any] | None:
    """Median time of `pyastar2d.astar_path` on the model's multipliers; None if not installed.

    Its weights are the cell multipliers (inf = blocked), but it prices a diagonal like an
    orthogonal step and cuts corners: a speed reference, not the same optimisation problem.
    """
    try:
        import pyastar2d
    except ImportError:
        return None
    weights = bmap.field(model).multiplier.astype(np.float32)
    times: list[float] = []
    path = None
    for _ in range(repeat):
        path, ms = _timed(
            lambda: pyastar2d.astar_path(weights, bmap.start, bmap.goal, allow_diagonal=True)
        )
        times.append(ms)
    return {"ms": _pct(times, 50), "path_cells": 0 if path is None else int(path.shape[0])}


def _crossing_route(cells: NDArray[np.int64], shape: tuple[int, int], ahead: int) -> list[Cell]:
    """Cells of a walk across the path `ahead` cells in front of the robot, 4 cells each side,
    one cell per move: a person crossing in front of the AGV, within 20 cells of it."""
    i = min(ahead, max(cells.shape[0] // 3, 1))
    before, after = cells[max(i - 1, 0)], cells[min(i + 1, cells.shape[0] - 1)]
    sr, sc = np.sign(after - before)
    perp = (-int(sc), int(sr))
    route = []
    for j in range(-4, 5):
        r, c = int(cells[i, 0]) + j * perp[0], int(cells[i, 1]) + j * perp[1]
        if 0 <= r < shape[0] and 0 <= c < shape[1]:
            route.append((r, c))
    return route


def _bounce(step: int, length: int) -> int:
    """Index into a route walked back and forth."""
    if length < 2:
        return 0
    k = step % (2 * (length - 1))
    return k if k < length else 2 * (length - 1) - k


@dataclass
class _Samples:
    """The per-change timings of one replanning scenario."""

    field_ms: list[float] = field(default_factory=list)
    dstar_ms: list[float] = field(default_factory=list)
    dstar_expanded: list[int] = field(default_factory=list)
    astar_ms: list[float] = field(default_factory=list)
    astar_expanded: list[int] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        dstar_p50, astar_p50 = _pct(self.dstar_ms, 50), _pct(self.astar_ms, 50)
        return {
            "changes": len(self.dstar_ms),
            "field_update_ms_p50": _pct(self.field_ms, 50),
            "field_update_ms_p99": _pct(self.field_ms, 99),
            "dstar_ms_p50": dstar_p50,
            "dstar_ms_p99": _pct(self.dstar_ms, 99),
            "dstar_expanded_p50": _pct(self.dstar_expanded, 50),
            "astar_ms_p50": astar_p50,
            "astar_ms_p99": _pct(self.astar_ms, 99),
            "astar_expanded_p50": _pct(self.astar_expanded, 50),
            "ratio_astar_dstar": _ratio(astar_p50, dstar_p50),
        }


def replan_figures(
    bmap: BenchMap,
    model: CostModel,
    check: CostCheck,
    where: str,
    moves: int = 50,
    placements: int = 10,
) -> dict[str, Any]:
    """Replan times after (i) a pedestrian steps one cell near the robot, (ii) an obstacle
    appears mid-path, (iii) it goes away; each beside an A* plan from scratch on the same
    changed field (for (i), a copy of the field walked the same way, after the D* steps).
    The robot stays at the start, so the D* repair is all that is measured.

    D* is timed over `notify_changed` + `replan()`; the field update (`add/move/remove_circle`)
    is timed on its own, since every planner needs it.
    """
    space = bmap.field(model)
    dstar = DStarLite(space, model)
    astar = AStar(space, model)
    base = dstar.plan(bmap.start, bmap.goal, bmap.heading)
    if not base.reachable:
        raise PlanningError(f"{where}: the goal is not reachable")
    frame = space.frame
    samples = {name: _Samples() for name in SCENARIOS}

    def after_change(name: str, changed: NDArray[np.int64], field_ms: float) -> None:
        s = samples[name]
        d_res, d_ms = _timed_repair(dstar, changed)
        a_res, a_ms = _timed(lambda: astar.plan(bmap.start, bmap.goal, bmap.heading))
        check(f"{where} {SCENARIO_TITLES[name]} #{len(s.dstar_ms)}", d_res.cost, a_res.cost)
        s.field_ms.append(field_ms)
        s.dstar_ms.append(d_ms)
        s.dstar_expanded.append(d_res.expanded)
        s.astar_ms.append(a_ms)
        s.astar_expanded.append(a_res.expanded)

    # (i) D* repairs one pedestrian step after another, with only the field's update between
    # them, as in a simulation; A* afterwards, on a second field walked the same way. An A*
    # from scratch between the steps would write ~40 MB of fresh search arrays on a 1000²
    # map and leave each repair with a cold cache, which no simulation step does.
    route = _crossing_route(base.cells, frame.shape, ahead=10)
    radius = max(0.3, 0.75 * frame.resolution)
    centres = [frame.cell_to_world(*route[_bounce(i, len(route))]) for i in range(moves + 1)]
    walk = [Circle(x, y, radius) for x, y in centres]
    steps = samples["pedestrian_step"]
    handle, changed = space.add_circle(walk[0])
    dstar.notify_changed(changed)
    dstar.replan()
    d_costs = []
    for circle in walk[1:]:
        (handle, changed), ms = _timed(partial(space.move_circle, handle, circle.x, circle.y))
        d_res, d_ms = _timed_repair(dstar, changed)
        d_costs.append(d_res.cost)
        steps.field_ms.append(ms)
        steps.dstar_ms.append(d_ms)
        steps.dstar_expanded.append(d_res.expanded)
    dstar.notify_changed(space.remove_circle(handle))
    dstar.replan()
    walked = bmap.field(model)
    walked_astar = AStar(walked, model)
    handle, _ = walked.add_circle(walk[0])
    for i, circle in enumerate(walk[1:]):
        handle, _ = walked.move_circle(handle, circle.x, circle.y)
        a_res, a_ms = _timed(lambda: walked_astar.plan(bmap.start, bmap.goal, bmap.heading))
        check(f"{where} {SCENARIO_TITLES['pedestrian_step']} #{i}", d_costs[i], a_res.cost)
        steps.astar_ms.append(a_ms)
        steps.astar_expanded.append(a_res.expanded)

    last = base.cells.shape[0] - 1
    spots = np.unique(np.round(np.linspace(0.3, 0.7, placements) * last).astype(np.int64))
    for i in spots:
        circle = Circle(*frame.cell_to_world(*base.cells[i]), 3.0 * frame.resolution)
        (handle, changed), ms = _timed(partial(space.add_circle, circle))
        after_change("obstacle_added", changed, ms)
        changed, ms = _timed(partial(space.remove_circle, handle))
        after_change("obstacle_removed", changed, ms)
    return {name: s.summary() for name, s in samples.items()}


def model_figures(
    bmap: BenchMap, label: str, repeat: int, check: CostCheck, moves: int, placements: int
) -> dict[str, Any]:
    """All planner figures of one map under one cost model."""
    model = bmap.models[label]
    where = f"{bmap.name} {label}"
    out: dict[str, Any] = {
        "lattice": model.uses_lattice,
        "initial": initial_plan_figures(bmap, model, repeat, check, where),
        "pyastar2d": None,
    }
    if not model.uses_lattice:
        pya = pyastar2d_figures(bmap, model, repeat)
        if pya is not None:
            pya["ratio_dstar_pyastar2d"] = _ratio(out["initial"]["dstar_ms"], pya["ms"])
        out["pyastar2d"] = pya
    out["replan"] = replan_figures(bmap, model, check, where, moves, placements)
    return out


# ---------------------------------------------------------------------------------- simulation


def with_crossing_pedestrians(
    ward: Ward, count: int = 4, half_width: float = 3.0, radius: float = 0.3
) -> Ward:
    """The ward plus `count` people bouncing across its start->goal path, evenly spaced.

    The path is the plain-2D A* path on the static map, so the AGV meets every one of them;
    a crossing slides along the path until its whole route keeps clear of the walls and of
    every circle (static, unknown and dynamic), so nobody walks through an obstacle.
    """
    bmap = ward_map(ward)
    model = bmap.models[PLAIN]
    points = AStar(bmap.field(model), model).plan(bmap.start, bmap.goal).points
    walls = CostField(ward.frame, ward.occupied, CostModel(robot_radius=radius))
    obstacles = (*ward.static_obstacles, *ward.unknown_obstacles, *ward.dynamic_obstacles)
    keep_out = np.array([(c.x, c.y, c.radius + radius + 0.2) for c in obstacles]).reshape(-1, 3)

    def free(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        samples = np.linspace(a, b, 25)
        gaps = np.hypot(*(samples[:, None, :] - keep_out[None, :, :2]).transpose(2, 0, 1))
        clear = bool((gaps > keep_out[None, :, 2]).all())
        return clear and all(walls.is_free(float(x), float(y)) for x, y in samples)

    people = list(ward.pedestrians)
    inner = range(1, points.shape[0] - 1)
    for k in range(count):
        centre = (k + 1) / (count + 1) * (points.shape[0] - 1)
        for i in sorted(inner, key=lambda i: abs(i - centre)):
            dx, dy = points[i + 1] - points[i - 1]
            offset = np.array([-dy, dx]) * (half_width / math.hypot(dx, dy))
            a, b = points[i] - offset, points[i] + offset
            if free(a, b):
                route = ((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
                people.append(Pedestrian(f"crosser {k + 1}", route, 1.0, "bounce", radius))
                break
    return replace(ward, pedestrians=tuple(people))


def sim_figures(ward: Ward, label: str, seconds: float, seed: int = 0) -> dict[str, Any]:
    """Steps per second of the whole simulation (pedestrians, sensing, replans, smoothing,
    driving) over `seconds` of sim time; building the simulation is not timed."""
    sim = Simulation(ward, SimConfig(seed=seed))
    times: list[float] = []
    while sim.time < seconds - 1e-9 and sim.mode != "done":
        _, ms = _timed(sim.step)
        times.append(ms)
    total_s = sum(times) / 1e3
    return {
        "name": label,
        "pedestrians": len(ward.pedestrians),
        "dt_s": sim.config.dt,
        "sim_seconds": sim.time,
        "steps": len(times),
        "steps_per_s": len(times) / total_s if total_s > 0 else math.inf,
        "ms_per_step_p50": _pct(times, 50),
        "ms_per_step_p99": _pct(times, 99),
        "replans": len(sim.replan_log),
    }


# ---------------------------------------------------------------------------------- real maps


def _timed_repair(dstar: DStarLite, changed: NDArray[np.int64]) -> tuple[Any, float]:
    """A D* Lite repair after `changed`: notify_changed + replan(), timed together."""
    t0 = time.perf_counter()
    dstar.notify_changed(changed)
    res = dstar.replan()
    return res, (time.perf_counter() - t0) * 1e3


def mission_legs(ward: Ward) -> list[tuple[str, str]]:
    """The legs a ward's mission drives (start -> first stop -> ...), plus start -> last stop."""
    stops = ["start", *(stop.place for stop in ward.mission)] if ward.mission else ["start", "goal"]
    legs = list(zip(stops[:-1], stops[1:], strict=True))
    if len(stops) > 2:
        legs.append((stops[0], stops[-1]))
    return legs


def leg_repair_figures(
    ward: Ward, check: CostCheck, events: int = 20, legs: list[tuple[str, str]] | None = None
) -> list[dict[str, Any]]:
    """Per mission leg, under the ward's own (lattice) model: the D* Lite repair after an
    obstacle is dropped on the path, `events` times along it, beside A* from scratch.

    After the plan, D* Lite prepares its repairs (`prepare_repairs`, timed on its own: a
    cost paid once per goal). Each event drops a 0.3 m circle on a path cell between 10 %
    and 90 % of the path (the robot stays at the leg's start), times `notify_changed` +
    `replan()` and an A* plan on the same field, then takes the circle away again
    (untimed). Also returns every event's distance from the change to the robot, for the
    cost-against-distance figure.
    """
    model = CostModel.preset("improved", ward.planner, ward.agv.radius)
    out = []
    for a, b in legs or mission_legs(ward):
        space = CostField(ward.frame, ward.occupied, model, ward.static_obstacles)
        start, goal = _nearest_free(
            space.blocked, *(ward.frame.world_to_cell(*ward.places[p]) for p in (a, b))
        )
        dstar, astar = DStarLite(space, model), AStar(space, model)
        base = dstar.plan(start, goal)
        if not base.reachable:
            raise PlanningError(f"{ward.name}: no path from {a} to {b}")
        band, band_ms = _timed(dstar.prepare_repairs)
        last = base.cells.shape[0] - 1
        spots = np.round(np.linspace(0.1, 0.9, events) * last).astype(np.int64)
        d_ms: list[float] = []
        a_ms: list[float] = []
        d_exp: list[int] = []
        dist: list[float] = []
        for i in spots:
            x, y = ward.frame.cell_to_world(*base.cells[i])
            handle, changed = space.add_circle(Circle(x, y, 3.0 * ward.frame.resolution))
            d_res, ms = _timed_repair(dstar, changed)
            a_res, a_t = _timed(partial(astar.plan, start, goal))
            check(f"{ward.name} {a}->{b} obstacle on the path #{len(d_ms)}", d_res.cost, a_res.cost)
            d_ms.append(ms)
            a_ms.append(a_t)
            d_exp.append(d_res.expanded)
            dist.append(float(np.hypot(*(base.points[i] - base.points[0]))))
            dstar.notify_changed(space.remove_circle(handle))
            dstar.replan()
        p50, a50 = _pct(d_ms, 50), _pct(a_ms, 50)
        out.append(
            {
                "leg": f"{a} -> {b}",
                "path_m": base.length_m,
                "plan_ms": base.plan_ms,
                "prepare_ms": band_ms,
                "band_states": band,
                "events": len(d_ms),
                "dstar_ms_p50": p50,
                "dstar_ms_p99": _pct(d_ms, 99),
                "dstar_expanded_p50": _pct(d_exp, 50),
                "astar_ms_p50": a50,
                "ratio_astar_dstar": _ratio(a50, p50),
                "samples": [
                    {"distance_m": r, "dstar_ms": m, "expanded": e}
                    for r, m, e in zip(dist, d_ms, d_exp, strict=True)
                ],
            }
        )
    return out


CLICK_RADIUS_M = 0.3  # the legs' obstacle: the panel's 0.8 m default closes most doors
CLICK_STEPS = 20  # steps driven between clicks (1 s at the default dt)


def live_click_figures(
    ward: Ward, check: CostCheck, clicks: int = 20, seed: int = 0
) -> dict[str, Any]:
    """The live view's click -> new path, server side (drawing excluded): what the app's
    simulation does when a browser drops an obstacle on the path.

    One `Simulation` as the live app builds it (default config: the ward's planner settings,
    improved model, pedestrians, focused repairs) drives `CLICK_STEPS` steps, then an
    `AddObstacle` of `CLICK_RADIUS_M` is submitted on the path 2-8 m ahead of the AGV
    (seeded) and applied as a paused app does (`apply_pending`). The time runs from
    `submit` to the `Replanned` event on the stream: field update, D* Lite repair and
    smoothing. Thread CPU time is taken beside wall time (it is what load does not inflate).
    The same changed field is then planned from scratch by A* in this process; the obstacle
    is taken away (untimed) before the next click, as a person trying spots does.
    """
    sim = Simulation(ward, SimConfig(seed=seed, focused_repairs=True))
    rng = np.random.default_rng(seed)
    heard: list[tuple[float, float]] = []
    sim.subscribe(
        lambda e: (
            heard.append((time.perf_counter(), time.thread_time()))
            if isinstance(e, Replanned)
            else None
        )
    )
    wall: list[float] = []
    cpu: list[float] = []
    plan: list[float] = []
    a_ms: list[float] = []
    refused = 0
    for _ in range(clicks):
        for _ in range(CLICK_STEPS):
            sim.step()
        if sim.mode == "done" or sim.result is None or not sim.result.reachable:
            break
        points = sim.result.points
        points = points[int(np.argmin(np.hypot(*(points - (sim.agv.x, sim.agv.y)).T))) :]
        along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
        x, y = points[int(np.searchsorted(along, min(rng.uniform(2.0, 8.0), 0.8 * along[-1])))]
        edit = AddObstacle(float(x), float(y), CLICK_RADIUS_M)
        heard.clear()
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            sim.submit(edit)
        except EditRefused:  # too near the AGV: the app refuses it too, nothing is planned
            refused += 1
            continue
        sim.apply_pending()
        if not heard:  # the obstacle missed the path: no replan
            continue
        wall.append((heard[0][0] - t0) * 1e3)
        cpu.append((heard[0][1] - c0) * 1e3)
        d_res = sim.result
        plan.append(d_res.plan_ms)
        astar = AStar(sim.field, sim.model)
        goal = ward.frame.world_to_cell(*sim.goal)
        a_res, ms = _timed(
            partial(astar.plan, ward.frame.world_to_cell(sim.agv.x, sim.agv.y), goal, sim.agv.yaw)
        )
        check(f"{ward.name} live click #{len(wall)}", d_res.cost, a_res.cost)
        a_ms.append(ms)
        sim.submit(RemoveObstacle(edit.x, edit.y, reach=0.01))
        sim.apply_pending()
    return {
        "clicks": len(wall),
        "refused": refused,
        "radius_m": CLICK_RADIUS_M,
        "ms_p50": _pct(wall, 50),
        "ms_p99": _pct(wall, 99),
        "cpu_ms_p50": _pct(cpu, 50),
        "cpu_ms_p99": _pct(cpu, 99),
        "replan_ms_p50": _pct(plan, 50),
        "astar_ms_p50": _pct(a_ms, 50),
        "ratio_astar_dstar": _ratio(_pct(a_ms, 50), _pct(plan, 50)),
    }


def distance_figures(legs: list[dict[str, Any]], bins: int = 4) -> list[dict[str, Any]]:
    """Repair time against the distance from the change to the robot: every leg's events,
    in `bins` equal-count groups by distance, with their median time and expansions."""
    samples = sorted((s for leg in legs for s in leg["samples"]), key=lambda s: s["distance_m"])
    out = []
    for group in np.array_split(np.arange(len(samples)), bins):
        if group.size == 0:
            continue
        chosen = [samples[i] for i in group]
        out.append(
            {
                "distance_m_lo": chosen[0]["distance_m"],
                "distance_m_hi": chosen[-1]["distance_m"],
                "events": len(chosen),
                "dstar_ms_p50": _pct((s["dstar_ms"] for s in chosen), 50),
                "expanded_p50": _pct((s["expanded"] for s in chosen), 50),
            }
        )
    return out


def floor_map(cells: int = 600_000, resolution: float = 0.05, seed: int = 0) -> BenchMap:
    """A `hospital_floor` of about `cells` cells (2:1) under hospital_ward's improved model."""
    height = math.sqrt(cells / 2.0) * resolution
    frame, occupied, places = hospital_floor(2.0 * height, height, resolution, seed)
    ward = load_ward("hospital_ward")
    improved = CostModel.preset("improved", ward.planner, ward.agv.radius)
    plain = replace(improved, c=0.0)
    blocked = CostField(frame, occupied, plain).blocked
    start, goal = _nearest_free(
        blocked, *(frame.world_to_cell(*places[name]) for name in ("start", "goal"))
    )
    name = f"floor {frame.rows * frame.cols / 1e6:.2f} M"
    return BenchMap(name, frame, occupied, (), start, goal, {PLAIN: plain, IMPROVED: improved})


def planner_bytes_per_cell(planner: DStarLite) -> float:
    """Planner state plus the cost field's arrays, per map cell (allocated bytes)."""
    space = planner.field
    cells = space.frame.rows * space.frame.cols
    return planner.bytes_per_cell + space.array_bytes() / cells


def resident_bytes(arrays: Iterable[NDArray[Any]]) -> int | None:
    """Bytes of the arrays' pages the process has written, from /proc/self/pagemap (present
    and exclusively mapped: a page only read maps the shared zero page, which costs no
    memory); None where the pagemap cannot be read."""
    page = os.sysconf("SC_PAGE_SIZE")
    one = np.uint64(1)
    total = 0
    try:
        with open("/proc/self/pagemap", "rb") as pagemap:
            for a in arrays:
                if a.nbytes == 0:
                    continue
                addr = a.__array_interface__["data"][0]
                lo, hi = addr // page, (addr + a.nbytes - 1) // page + 1
                pagemap.seek(lo * 8)
                entries = np.frombuffer(pagemap.read((hi - lo) * 8), dtype=np.uint64)
                written = ((entries >> np.uint64(63)) & one) & ((entries >> np.uint64(56)) & one)
                total += int(written.sum()) * page
    except OSError:
        return None
    return total


def resident_bytes_per_cell(planner: DStarLite) -> float | None:
    """`planner_bytes_per_cell` counting only the written pages of the planner's state (the
    field's arrays are written whole)."""
    resident = resident_bytes(planner.state_arrays())
    if resident is None:
        return None
    space = planner.field
    return (resident + space.array_bytes()) / (space.frame.rows * space.frame.cols)


_PEAK_RSS = """
import sys
from pathlib import Path
from medagv_viz.experiments._bench import IMPROVED, floor_map, ward_map
from medagv_viz.planning import DStarLite, warm_up
from medagv_viz.ward import load_ward
warm_up()
which = sys.argv[1]
bmap = ward_map(load_ward("paper_100")) if which == "paper_100" else floor_map(int(which))
model = bmap.models[IMPROVED]
DStarLite(bmap.field(model), model).plan(bmap.start, bmap.goal, bmap.heading)
status = Path("/proc/self/status").read_text().splitlines()
peak_kb = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
Path(sys.argv[2]).write_text(str(int(peak_kb) / 1024.0))
"""


def _peak_rss_mb(which: str) -> float:
    """In a fresh interpreter: the peak RSS (MB) of loading a map and planning on it once.

    Read from /proc (VmHWM): `getrusage` would report the parent's peak, which Linux keeps
    across fork and exec."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rss"
        subprocess.run([sys.executable, "-c", _PEAK_RSS, which, str(out)], check=True)
        return float(out.read_text())


def process_memory_mb(cells: int) -> dict[str, float]:
    """Peak RSS of one improved plan on the floor map and on paper_100, each in a fresh
    process (so neither inherits this one's memory); the difference is the large map's."""
    floor = _peak_rss_mb(str(cells))
    paper = _peak_rss_mb("paper_100")
    return {"floor_mb": floor, "paper_100_mb": paper, "delta_mb": floor - paper}


def floor_figures(
    bmap: BenchMap, repeat: int, check: CostCheck, memory: bool = True
) -> dict[str, Any]:
    """The improved initial plan on a large floor, beside A*, with its memory per cell after
    a plan (plain and lattice), and after `prepare_repairs` (not a target: focused repairs
    are an option, which the live app takes)."""
    model = bmap.models[IMPROVED]
    out = initial_plan_figures(bmap, model, repeat, check, f"{bmap.name} {IMPROVED}")
    for label in (PLAIN, IMPROVED):  # after a plan: the heap holds what the search queued
        planner = DStarLite(bmap.field(bmap.models[label]), bmap.models[label])
        planned = planner.plan(bmap.start, bmap.goal, bmap.heading)
        which = "plain" if label == PLAIN else "lattice"
        out[f"{which}_bytes_per_cell"] = planner_bytes_per_cell(planner)
        out[f"{which}_resident_bytes_per_cell"] = resident_bytes_per_cell(planner)
        if label == IMPROVED:
            out["smoothing"] = smoothing_figures(planned, planner.field, repeat)
        planner.prepare_repairs()  # what focused repairs (the live app) add to it
        out[f"{which}_prepared_bytes_per_cell"] = planner_bytes_per_cell(planner)
    out["map"] = bmap.describe()
    out["process"] = process_memory_mb(bmap.frame.rows * bmap.frame.cols) if memory else None
    return out


def smoothing_figures(result: PlanResult, field_: CostField, repeat: int) -> dict[str, Any]:
    """Smoothing a long planned path with its clearance checks, beside the bare cubic spline
    through the same points sampled at the same spacing (no checks, no refits)."""
    pts = result.points
    smooth_path(pts, field_)  # first call: the field's clearance arrays
    times: list[float] = []
    for _ in range(repeat):
        out, ms = _timed(partial(smooth_path, pts, field_))
        times.append(ms)
    spacing = field_.frame.resolution

    def bare_spline() -> NDArray[np.float64]:
        t = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))))
        return np.asarray(CubicSpline(t, pts, axis=0)(np.arange(0.0, t[-1], spacing)))

    bare = [_timed(bare_spline)[1] for _ in range(repeat)]
    return {
        "points": len(pts),
        "length_m": result.length_m,
        "refits": out.refits,
        "fallback": out.fallback,
        "ms_p50": _pct(times, 50),
        "bare_spline_ms_p50": _pct(bare, 50),
        "ratio_to_bare_spline": _ratio(_pct(times, 50), _pct(bare, 50)),
    }


def _path_repairs(
    dstar: DStarLite, astar: AStar, circles: list[Circle], check: CostCheck, where: str
) -> list[float]:
    """Each circle dropped on the planners' field in turn: the D* repair's time (ms), its
    cost checked against A*'s, then the circle taken away again (untimed)."""
    space = dstar.field
    times = []
    for n, circle in enumerate(circles):
        handle, changed = space.add_circle(circle)
        res, ms = _timed_repair(dstar, changed)
        check(f"{where} repair #{n}", res.cost, astar.replan().cost)
        times.append(ms)
        dstar.notify_changed(space.remove_circle(handle))
        dstar.replan()
    return times


def scaling_figures(
    sizes: Iterable[int], check: CostCheck, lattice_max: int = 1_000_000
) -> list[dict[str, Any]]:
    """Initial plan and obstacle-on-path repair against map size (floor plans of `sizes`
    cells), plain and (up to `lattice_max` cells) improved; one plan, 5 repairs each right
    after it, then `prepare_repairs` (timed: once per goal, on a thread in the app) and the
    same 5 repairs again."""
    out = []
    for cells in sizes:
        bmap = floor_map(cells)
        for label in (PLAIN, IMPROVED):
            if label == IMPROVED and cells > lattice_max:
                continue
            model = bmap.models[label]
            space = bmap.field(model)
            dstar = DStarLite(space, model)
            base, init_ms = _timed(partial(dstar.plan, bmap.start, bmap.goal, bmap.heading))
            astar = AStar(space, model)
            a_res, a_ms = _timed(partial(astar.plan, bmap.start, bmap.goal, bmap.heading))
            check(f"{bmap.name} {label} initial plan", base.cost, a_res.cost)
            last = base.cells.shape[0] - 1
            spots = np.round(np.linspace(0.2, 0.8, 5) * last).astype(np.int64)
            circles = [Circle(*bmap.frame.cell_to_world(*base.cells[i]), 0.3) for i in spots]
            where = f"{bmap.name} {label}"
            rep = _path_repairs(dstar, astar, circles, check, f"{where} unprepared")
            _, prep_ms = _timed(dstar.prepare_repairs)
            prepared = _path_repairs(dstar, astar, circles, check, f"{where} prepared")
            out.append(
                {
                    "cells": bmap.frame.rows * bmap.frame.cols,
                    "model": label,
                    "dstar_ms": init_ms,
                    "dstar_expanded": base.expanded,
                    "astar_ms": a_ms,
                    "repair_ms_p50": _pct(rep, 50),
                    "ratio_astar_repair": _ratio(a_ms, _pct(rep, 50)),
                    "prepare_ms": prep_ms,
                    "prepared_repair_ms_p50": _pct(prepared, 50),
                    "ratio_astar_prepared": _ratio(a_ms, _pct(prepared, 50)),
                }
            )
    return out


# ---------------------------------------------------------------------------------- report


PAPER_SIM = "paper_100 + 4 pedestrians"


def _target(text: str, value: float | None, op: str, limit: float, unit: str) -> dict[str, Any]:
    met = None if value is None else (value <= limit if op == "≤" else value >= limit)
    return {"target": text, "value": value, "op": op, "limit": limit, "unit": unit, "met": met}


def evaluate_targets(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The goals the planner is built to, each checked against this run (None: not run)."""
    maps = {m["map"]["name"]: m["models"] for m in report["maps"]}

    def fig(name: str | None, label: str, *keys: str) -> float | None:
        value: Any = maps.get(name or "", {}).get(label)
        for key in keys:
            if value is None:
                return None
            value = value[key]
        return value

    randoms = [m["map"] for m in report["maps"] if m["map"]["seed"] is not None]
    largest = max(randoms, key=lambda d: d["rows"] * d["cols"])["name"] if randoms else None
    sims = {s["name"]: s["steps_per_s"] for s in report["simulation"]}
    step = ("replan", "pedestrian_step")
    return [
        _target(
            "1000² initial plan (plain 2D D*)",
            fig("random 1000²", PLAIN, "initial", "dstar_ms"),
            "≤",
            100.0,
            "ms",
        ),
        _target(
            "1000² D* within 3× of pyastar2d",
            fig("random 1000²", PLAIN, "pyastar2d", "ratio_dstar_pyastar2d"),
            "≤",
            3.0,
            "×",
        ),
        _target(
            f"pedestrian-step replan p50 ({largest}, plain 2D)",
            fig(largest, PLAIN, *step, "dstar_ms_p50"),
            "≤",
            0.1,
            "ms",
        ),
        _target(
            f"pedestrian-step replan p99 ({largest}, plain 2D)",
            fig(largest, PLAIN, *step, "dstar_ms_p99"),
            "≤",
            5.0,
            "ms",
        ),
        _target(
            "paper_100 initial plan (plain 2D D*)",
            fig("paper_100", PLAIN, "initial", "dstar_ms"),
            "≤",
            1.0,
            "ms",
        ),
        _target(
            "D* state on the plain 2D grid",
            report["memory"]["plain_2d_bytes_per_cell"],
            "≤",
            40.0,
            "bytes/cell",
        ),
        _target(
            "500² heading-lattice initial plan (improved D*)",
            fig("random 500²", IMPROVED, "initial", "dstar_ms"),
            "≤",
            250.0,
            "ms",
        ),
        _target(f"simulation on {PAPER_SIM}", sims.get(PAPER_SIM), "≥", 2000.0, "steps/s"),
        _target(
            "live click -> new path p99, server side, drawing excluded (hospital_ward)",
            (report.get("live_click") or {}).get("ms_p99"),
            "≤",
            50.0,
            "ms",
        ),
        *_live_frame_targets(report.get("live_frames")),
        *_real_map_targets(report),
    ]


def _live_frame_targets(frames: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The live view's targets, from the app's own frames (`app.live_frame_figures`, which
    the bench command adds to the report: this layer cannot run the app)."""
    if not frames:
        return []
    return [
        _target(
            "live view: click -> path drawn p99, server side (hospital_ward, 1x)",
            frames["click_ms_p99"],
            "≤",
            50.0,
            "ms",
        ),
        _target(
            "live view: slowest frame with a replan or right after one (hospital_ward, 1x)",
            max(
                (v for v in (frames["replan_ms_max"], frames.get("after_replan_ms_max")) if v),
                default=None,
            ),
            "≤",
            33.0,
            "ms",
        ),
    ]


def _real_map_targets(report: dict[str, Any]) -> list[dict[str, Any]]:
    """The targets of the hospital legs and of the large floor (issue 14)."""
    out = []
    for leg in report.get("legs") or []:
        where = f"hospital_ward {leg['leg']} (improved)"
        out.append(_target(f"lattice repair p99, {where}", leg["dstar_ms_p99"], "≤", 33.0, "ms"))
        out.append(
            _target(
                f"lattice repair p50 vs A* from scratch, {where}",
                leg["ratio_astar_dstar"],
                "≥",
                5.0,
                "×",
            )
        )
    floor = report.get("floor")
    if floor:
        name = floor["map"]["name"]
        out.append(
            _target(f"improved initial plan, {name} 0.05 m", floor["dstar_ms"], "≤", 150.0, "ms")
        )
        out.append(
            _target(
                "planner + field memory, lattice",
                floor["lattice_bytes_per_cell"],
                "≤",
                96.0,
                "B/cell",
            )
        )
        out.append(
            _target(
                "planner + field memory, plain", floor["plain_bytes_per_cell"], "≤", 24.0, "B/cell"
            )
        )
        process = floor["process"]
        out.append(
            _target(
                f"process peak RSS, {name} improved plan, above paper_100",
                None if process is None else process["delta_mb"],
                "≤",
                80.0,
                "MB",
            )
        )
    return out


def build_report(
    bmaps: Iterable[BenchMap],
    sims: Iterable[tuple[str, Ward]],
    repeat: int = 5,
    sim_seconds: float = 20.0,
    moves: int = 50,
    placements: int = 10,
    progress: Callable[[str], None] | None = None,
    hospital: Ward | None = None,
    events: int = 20,
    floor: BenchMap | None = None,
    memory: bool = True,
    scale_sizes: Iterable[int] = (),
    live_frames: Callable[[], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Every figure for the given maps and simulations, as one JSON-ready dict.

    With `hospital`, also its mission legs' repairs (`events` each); with `floor`, the
    initial plan and memory on that large map (`memory`: also each process's peak RSS);
    with `scale_sizes`, the growth with map size; with `live_frames`, the live view's
    frame figures, measured last (a callable: this layer cannot import the app), so the
    targets are evaluated once, over everything.
    """
    say = progress or (lambda _msg: None)
    load = os.getloadavg()[0]  # before the run: other work on the machine skews every figure
    warm_up()
    check = CostCheck()
    maps = []
    for bmap in bmaps:
        models = {}
        for label in (PLAIN, IMPROVED):
            say(f"{bmap.name}, {label}")
            models[label] = model_figures(bmap, label, repeat, check, moves, placements)
        maps.append({"map": bmap.describe(), "models": models})
    legs = click = None
    if hospital is not None:
        say(f"{hospital.name} mission legs, {events} obstacles each")
        legs = leg_repair_figures(hospital, check, events)
        say(f"{hospital.name} live clicks, {events} obstacles")
        click = live_click_figures(hospital, check, events)
    floor_out = None
    if floor is not None:
        say(f"{floor.name}, improved initial plan and memory")
        floor_out = floor_figures(floor, repeat, check, memory)
    scale_sizes = list(scale_sizes)
    if scale_sizes:
        say(f"map sizes {', '.join(f'{n / 1e6:g} M' for n in scale_sizes)}")
    scaling = scaling_figures(scale_sizes, check) if scale_sizes else []
    simulation = []
    for label, ward in sims:
        say(f"simulation, {label}")
        simulation.append(sim_figures(ward, label, sim_seconds))
    frames = {} if live_frames is None else {"live_frames": live_frames()}
    first = maps[0]["models"]
    report: dict[str, Any] = {
        "machine": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": numba.__version__,
            "cpus": os.cpu_count(),
            "load_average_before": load,
            "platform": platform.platform(),
        },
        "settings": {
            "repeat": repeat,
            "sim_seconds": sim_seconds,
            "pedestrian_moves": moves,
            "obstacle_placements": placements,
        },
        "maps": maps,
        "memory": {
            "plain_2d_bytes_per_cell": first[PLAIN]["initial"]["bytes_per_cell"],
            "lattice_bytes_per_cell": first[IMPROVED]["initial"]["bytes_per_cell"],
        },
        "simulation": simulation,
        "legs": legs,
        "distance": distance_figures(legs) if legs else [],
        "live_click": click,
        "floor": floor_out,
        "scaling": scaling,
        "cost_checks": check.checked,
        "mismatches": check.mismatches,
    }
    report["targets"] = evaluate_targets(report | frames)
    report.update(frames)  # after the targets, where the report has always had them
    return report


def run_all(
    sizes: Iterable[int],
    repeat: int = 5,
    sim_seconds: float = 20.0,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    events: int = 20,
    scale_sizes: Iterable[int] = SCALE_SIZES,
    live_frames: Callable[[], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The whole benchmark: random maps of the given sides, the two bundled maps, the
    hospital's mission legs, a ~600k-cell 0.05 m floor, the growth with map size and
    (`live_frames`, see `build_report`) the live view's frames."""
    paper = load_ward("paper_100")
    hospital = load_ward("hospital_ward")
    bmaps = [random_map(n, seed) for n in sizes] + [ward_map(paper), ward_map(hospital)]
    sims = [(PAPER_SIM, with_crossing_pedestrians(paper)), ("hospital_ward", hospital)]
    return build_report(
        bmaps,
        sims,
        repeat,
        sim_seconds,
        progress=progress,
        hospital=hospital,
        events=events,
        floor=floor_map(FLOOR_CELLS),
        scale_sizes=scale_sizes,
        live_frames=live_frames,
    )

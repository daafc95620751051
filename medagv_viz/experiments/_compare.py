"""The paper's experiment (§4, Figs 5-9): every planner drives a map with 0..k dynamic
obstacles, judged by one ruler (the decaying threat on the world as that run met it).

Dynamic obstacles appear in front of the AGV on its route, as in the paper: obstacle i (in
the map's order, with the map's radius) is placed at `DynamicSchedule.times[i]` seconds on
the path the AGV is then following, `ahead_m` metres ahead of it. The times and distance
are the same for every planner, so each meets its own obstacles and none is penalised by
another's route. A run `met` an obstacle when, on sensing it, the path it was following
ran through it (inflated by the AGV's radius).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from medagv_viz.paths import path_metrics
from medagv_viz.planning import AStar, CostField, CostModel, warm_up
from medagv_viz.simulation import (
    Discovered,
    Outcome,
    SimConfig,
    Simulation,
    Stamp,
    predict_stop_distance,
)
from medagv_viz.ward import Circle, CrowdModel, GridFrame, PlannerDefaults, Stop, Ward, load_ward

PLANNERS = ("traditional", "improved", "astar")
METRICS = ("heading_change_deg", "threat_exposure", "length_m")
EVAL_CELL = 0.25  # m: the finest cell the evaluation field needs
Smoothing = Literal["chord", "paper"]


@dataclass(frozen=True)
class Readings:
    """Which reading of the paper's formulas the planners use (defaults: the corrected ones).

    `threat` eq. (1), `turn` eq. (4), `smoothing` §3.3, `cost_form` eqs (5)/(9) ("paper":
    node terms of f), `heuristic` the traditional baseline's (eq. 6 "euclidean" or octile).
    """

    threat: Literal["decay", "paper"] = "decay"
    turn: Literal["angle", "deviation"] = "angle"
    smoothing: Smoothing = "chord"
    cost_form: Literal["edge", "paper"] = "edge"
    heuristic: Literal["octile", "euclidean"] = "octile"

    def planner_defaults(self, ward: Ward) -> PlannerDefaults:
        return replace(
            ward.planner,
            threat=self.threat,
            turn=self.turn,
            cost_form=self.cost_form,
            heuristic=self.heuristic,
        )

    def label(self) -> str:
        """The readings that differ from the defaults, e.g. "threat=paper", or "defaults"."""
        base = Readings()
        diff = [f"{k}={v}" for k, v in self.__dict__.items() if getattr(base, k) != v]
        return ", ".join(diff) or "defaults"


@dataclass(frozen=True)
class DynamicSchedule:
    """When (s) each dynamic obstacle appears and how far (m) ahead on the AGV's path; the
    distance defaults to the AGV's sensor range, so that it is sensed as it appears."""

    times: tuple[float, ...] = (5.0, 15.0, 25.0, 35.0)
    ahead_m: float | None = None


@dataclass
class Run:
    """One simulated drive: the compare row and what the figures draw."""

    row: dict[str, Any]
    trajectory: NDArray[np.float64]  # (N, 3): x, y, yaw
    outcome: Outcome  # the simulation's own account (hash, clearances)
    dynamic: list[Circle] = field(default_factory=list)  # as placed
    met_at: list[tuple[float, float]] = field(default_factory=list)  # AGV position on sensing


def paper_like_ward(seed: int) -> Ward:
    """A random map like the paper's Fig. 4: 100 m x 100 m, 1 m cells, 20 static circles of
    radius 2-6 m, start (9.5, 9.5), goal (90.5, 90.5), 4 dynamic circles of radius 2-3 m.

    Circles keep the threat margin clear of start and goal, and the map is redrawn until
    the improved planner has a path. The dynamic circles' positions (on the diagonal) are
    only for `simulate` and `serve`; `compare` places them on each planner's own path.
    """
    base = load_ward("paper_100")
    rng = np.random.default_rng(seed)
    start, goal = base.places["start"], base.places["goal"]
    keep = base.agv.radius + base.planner.threat_margin + 1.0
    model = CostModel.preset("improved", base.planner, base.agv.radius)
    while True:
        circles: list[Circle] = []
        while len(circles) < 20:
            x, y = rng.uniform(0.0, 100.0, 2)
            r = float(rng.uniform(2.0, 6.0))
            if min(math.dist((x, y), start), math.dist((x, y), goal)) > r + keep:
                circles.append(Circle(float(x), float(y), r))
        field_ = CostField(base.frame, base.occupied, model, circles)
        s, g = base.frame.world_to_cell(*start), base.frame.world_to_cell(*goal)
        if AStar(field_).plan(s, g).reachable:
            break
    dynamic = tuple(
        Circle(
            start[0] + f * (goal[0] - start[0]),
            start[1] + f * (goal[1] - start[1]),
            float(rng.uniform(2.0, 3.0)),
        )
        for f in (0.2, 0.4, 0.6, 0.8)
    )
    return replace(
        base,
        name=f"paper_like_{seed}",
        static_obstacles=tuple(circles),
        dynamic_obstacles=dynamic,
        mission=(Stop("goal"),),
        source=None,
    )


def evaluation_field(ward: Ward, circles: int | Iterable[Circle] = ()) -> CostField:
    """The world as it really was (static, unknown and the run's dynamic obstacles, or the
    map's first `circles` dynamic obstacles where they stand in the map), priced with the
    decaying threat, so that all planners are judged by the same ruler."""
    if isinstance(circles, int):
        circles = ward.dynamic_obstacles[:circles]
    # Measured on cells of at most EVAL_CELL: a 1 m cell's centre can lie in an obstacle's
    # inflation while the AGV, elsewhere in the cell, keeps its distance.
    f = ward.frame
    k = max(1, math.ceil(f.resolution / EVAL_CELL - 1e-9))
    frame = GridFrame(f.rows * k, f.cols * k, f.resolution / k, f.origin)
    occupied = np.repeat(np.repeat(ward.occupied, k, axis=0), k, axis=1)
    model = CostModel(
        d=1.0,
        threat="decay",
        threat_margin=ward.planner.threat_margin,
        robot_radius=ward.agv.radius,
    )
    everything = list(ward.static_obstacles) + list(ward.unknown_obstacles) + list(circles)
    return CostField(frame, occupied, model, everything)


def _place_ahead(sim: Simulation, radius: float, ahead: float) -> Circle | None:
    """A circle centred `ahead` metres along the AGV's current path, or further on where the
    path curls back so close that the AGV could not stop short of it (at full speed, plus a
    metre); nearer if the path ends sooner. None if no such point keeps clear of the goal.
    """
    agv = sim.ward.agv
    rest = sim.follower.points_ahead(1e9)
    if len(rest) < 2:
        return None
    remaining = float(np.linalg.norm(np.diff(rest, axis=0), axis=1).sum())
    clear = radius + agv.radius
    res = sim.ward.frame.resolution
    safe = clear + predict_stop_distance(agv.max_speed, agv.max_accel) + 1.0
    last = remaining - clear - res
    s = min(ahead, last)
    while s <= last + 1e-9:
        x, y = sim.follower.points_ahead(s)[-1]
        far_from_agv = math.hypot(x - sim.agv.x, y - sim.agv.y) >= min(safe, ahead)
        if far_from_agv and math.hypot(x - sim.goal[0], y - sim.goal[1]) >= clear + res:
            return Circle(float(x), float(y), radius)
        s += 0.5 * res
    return None


def simulate_run(
    ward: Ward,
    planner: str,
    count: int,
    *,
    seed: int = 0,
    until: float = 300.0,
    smoothing: Literal["none", "chord", "paper"] = "chord",
    readings: Readings = Readings(),
    schedule: DynamicSchedule = DynamicSchedule(),
    config: dict[str, Any] | None = None,
) -> Run:
    """Drive `planner` over `ward` with its first `count` dynamic obstacles placed on its path;
    `config` holds further `SimConfig` settings (a sweep's, e.g. the pedestrian model)."""
    if count > min(len(ward.dynamic_obstacles), len(schedule.times)):
        raise ValueError(
            f"{ward.name}: {count} dynamic obstacles asked, the map or schedule has fewer"
        )
    sim_config = SimConfig(
        seed=seed,
        preset=planner,  # type: ignore[arg-type]
        planner=readings.planner_defaults(ward),
        dynamic_count=0,
        smoothing=smoothing,
        **(config or {}),
    )
    sim = Simulation(ward, sim_config)
    ahead = schedule.ahead_m if schedule.ahead_m is not None else ward.agv.sensor_range
    pending = [(schedule.times[i], c.radius) for i, c in enumerate(ward.dynamic_obstacles[:count])]
    placed: list[Circle] = []
    met: dict[int, tuple[float, float]] = {}

    def on_event(event: Stamp) -> None:
        if not isinstance(event, Discovered):
            return
        for i, c in enumerate(placed):
            if i not in met and c == event.circle:
                path = sim.follower.points_ahead(1e9)
                gap = np.hypot(path[:, 0] - c.x, path[:, 1] - c.y).min() if len(path) else np.inf
                if gap < c.radius + ward.agv.radius:
                    met[i] = (sim.agv.x, sim.agv.y)

    sim.subscribe(on_event)
    while sim.time < until - 1e-9 and sim.mode != "done":
        if pending and sim.time >= pending[0][0] - 1e-9 and sim.mode == "driving":
            circle = _place_ahead(sim, pending[0][1], ahead)
            pending.pop(0)
            if circle is not None:
                placed.append(circle)
                sim.hide_obstacle(circle)
        sim.step()
    outcome = sim.outcome()
    traj = np.asarray(sim.trajectory)
    metrics = path_metrics(traj[:, :2], evaluation_field(ward, placed), yaw=traj[:, 2]).as_dict()
    row = {
        "dynamic": count,
        "planner": planner,
        "path": "raw" if smoothing == "none" else "smoothed",
        "reached": outcome.done,
        "sim_time": outcome.sim_time,
        **metrics,
        "replans": outcome.replans,
        "replan_ms_total": outcome.replan_ms_total,
        "replan_ms_max": outcome.replan_ms_max,
        "collisions": outcome.collisions,
        "contacts_agv_moving": outcome.contacts_agv_moving,
        "contacts_person_into_stopped_agv": outcome.contacts_person_into_stopped_agv,
        "min_clearance_obstacles_m": outcome.min_clearance_obstacles_m,
        "min_separation_people_m": outcome.min_separation_people_m,
        "dynamic_met": len(met),
    }
    return Run(row, traj, outcome, placed, [met[i] for i in sorted(met)])


def compare_runs(
    ward: Ward,
    counts: Sequence[int],
    seed: int = 0,
    until: float = 300.0,
    readings: Readings = Readings(),
    pedestrians: CrowdModel | None = None,
    config: dict[str, Any] | None = None,
) -> list[Run]:
    """Every planner, raw and smoothed, for every dynamic count; the kernels warmed first,
    so that no replan time includes loading them. `config`: further `SimConfig` settings
    (e.g. `start`/`goal` for a map without places)."""
    warm_up()
    return [
        simulate_run(
            ward,
            planner,
            count,
            seed=seed,
            until=until,
            smoothing=smoothing,
            readings=readings,
            config={
                **(config or {}),
                **({} if pedestrians is None else {"pedestrians": pedestrians}),
            },
        )
        for count in counts
        for planner in PLANNERS
        for smoothing in ("none", readings.smoothing)
    ]


def claim_holds(rows: list[dict[str, Any]], count: int, path: str) -> dict[str, bool]:
    """Whether improved beats traditional on heading change and threat exposure."""
    pick = {r["planner"]: r for r in rows if r["dynamic"] == count and r["path"] == path}
    imp, trad = pick["improved"], pick["traditional"]
    return {
        "heading_change": imp["heading_change_deg"] < trad["heading_change_deg"],
        "threat_exposure": imp["threat_exposure"] < trad["threat_exposure"],
    }


READING_VARIANTS: tuple[Readings, ...] = (
    Readings(),
    Readings(threat="paper"),
    Readings(turn="deviation"),
    Readings(smoothing="paper"),
    Readings(cost_form="paper"),
    Readings(heuristic="euclidean"),
    Readings(
        threat="paper",
        turn="deviation",
        smoothing="paper",
        cost_form="paper",
        heuristic="euclidean",
    ),
)


def readings_table(
    ward: Ward,
    counts: Sequence[int],
    seed: int = 0,
    until: float = 300.0,
    variants: Sequence[Readings] = READING_VARIANTS,
) -> list[dict[str, Any]]:
    """For each reading, on the smoothed drives: the dynamic counts where improved turns less
    and where it meets less threat than traditional."""
    table = []
    for readings in variants:
        rows = [
            simulate_run(
                ward, p, c, seed=seed, until=until, smoothing=readings.smoothing, readings=readings
            ).row
            for c in counts
            for p in ("traditional", "improved")
        ]
        verdicts = {c: claim_holds(rows, c, "smoothed") for c in counts}
        table.append(
            {
                "readings": readings.label(),
                "heading_reduced": [c for c in counts if verdicts[c]["heading_change"]],
                "threat_reduced": [c for c in counts if verdicts[c]["threat_exposure"]],
                "counts": list(counts),
            }
        )
    return table


def random_map_rows(
    n_maps: int,
    counts: Sequence[int],
    first_seed: int = 0,
    until: float = 300.0,
    readings: Readings = Readings(),
    planners: Sequence[str] = ("traditional", "improved"),
) -> list[dict[str, Any]]:
    """Smoothed drives on `n_maps` seeded `paper_like_ward`s; each row names its map seed."""
    warm_up()
    rows = []
    for seed in range(first_seed, first_seed + n_maps):
        ward = paper_like_ward(seed)
        for count in counts:
            for planner in planners:
                run = simulate_run(
                    ward,
                    planner,
                    count,
                    seed=seed,
                    until=until,
                    smoothing=readings.smoothing,
                    readings=readings,
                )
                rows.append({"map_seed": seed, **run.row})
    return rows


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Mean and the half-width of its Student-t confidence interval (0 for one value)."""
    x = np.asarray(values, dtype=np.float64)
    if len(x) < 2:
        return float(x.mean()), 0.0
    half = stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean()), float(half)


def random_map_stats(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per dynamic count and metric: each planner's mean ± 95% CI over the maps, and the
    paired Wilcoxon signed-rank test of improved against traditional (same map, same count).

    Pairs are the maps where both drives arrived with a finite value; a threat exposure is
    infinite where the drive entered an obstacle's inflation (counted in `*_infinite`).
    """
    out = []
    for count in sorted({r["dynamic"] for r in rows}):
        by = {(r["map_seed"], r["planner"]): r for r in rows if r["dynamic"] == count}
        both = sorted(
            s
            for s, p in by
            if p == "improved"
            and (s, "traditional") in by
            and by[(s, p)]["reached"]
            and by[(s, "traditional")]["reached"]
        )
        for metric in METRICS:
            pairs = [(by[(s, "improved")][metric], by[(s, "traditional")][metric]) for s in both]
            finite = [(i, t) for i, t in pairs if math.isfinite(i) and math.isfinite(t)]
            imp = [i for i, _ in finite]
            trad = [t for _, t in finite]
            entry: dict[str, Any] = {"dynamic": count, "metric": metric, "n": len(finite)}
            for name, values in (("improved", imp), ("traditional", trad)):
                mean, half = mean_ci(values) if values else (math.nan, math.nan)
                entry[f"{name}_mean"], entry[f"{name}_ci95"] = mean, half
            entry["improved_infinite"] = sum(not math.isfinite(i) for i, _ in pairs)
            entry["traditional_infinite"] = sum(not math.isfinite(t) for _, t in pairs)
            diff = np.subtract(imp, trad)
            if len(finite) and np.any(diff != 0):
                test = stats.wilcoxon(imp, trad)
                entry["wilcoxon_stat"], entry["p_value"] = float(test.statistic), float(test.pvalue)
            else:
                entry["wilcoxon_stat"], entry["p_value"] = math.nan, math.nan
            entry["improved_lower"] = int(np.sum(diff < 0))
            out.append(entry)
    return out

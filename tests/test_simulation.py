"""The simulation end to end: missions, sensing, pedestrians, safety, determinism, edits."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import TypeVar

import numpy as np
import pytest

from medagv_viz.planning import AStar, CostField, CostModel
from medagv_viz.planning._kernels import BAND_ALONE, BAND_FOLLOWS, IP_BAND
from medagv_viz.simulation import (
    AddObstacle,
    AddPedestrian,
    Arrived,
    Discovered,
    Edit,
    EditApplied,
    EditRefused,
    EStop,
    Event,
    MovePedestrian,
    NoPath,
    PathFound,
    ReleasePedestrian,
    RemoveObstacle,
    RemovePedestrian,
    Replanned,
    Resumed,
    SetGoal,
    SetPlanner,
    SimConfig,
    Simulation,
)
from medagv_viz.simulation._obstacles import Obstacles
from medagv_viz.ward import (
    AgvSpec,
    Circle,
    GridFrame,
    PedestrianMode,
    Preset,
    Stop,
    Ward,
    bundled_maps_dir,
    load_ward,
)

T = TypeVar("T")
MODES: tuple[PedestrianMode, ...] = ("manual", "random")
PRESETS: tuple[Preset, ...] = ("improved", "traditional", "astar")

MAPS = bundled_maps_dir()


@pytest.fixture(scope="module")
def hospital() -> Ward:
    return load_ward(MAPS / "hospital_ward.toml")


@pytest.fixture(scope="module")
def paper() -> Ward:
    return load_ward(MAPS / "paper_100.toml")


def _trajectory_clearance(sim: Simulation, circle: Circle) -> float:
    traj = np.asarray(sim.trajectory)[:, :2]
    return float(np.hypot(*(traj - (circle.x, circle.y)).T).min() - circle.radius)


# Five seeds per crowd model, and oblivious seed 7, whose walker crossing the corridor
# reached the braking AGV when people were predicted at constant velocity.
HOSPITAL_RUNS = [(crowd, seed) for crowd in ("oblivious", "social") for seed in range(5)]
HOSPITAL_RUNS.append(("oblivious", 7))


@pytest.mark.parametrize(("crowd", "seed"), HOSPITAL_RUNS)
def test_hospital_missions_never_touch_anything_while_moving(
    hospital: Ward, crowd: str, seed: int
) -> None:
    """The issue's target over seeded hospital runs, both crowd models (the 100 + 100 runs
    are `medagv-viz safety`): no contact while the AGV moves, exact clearance >= 0."""
    sim = Simulation(hospital, SimConfig(seed=seed, pedestrians=crowd))  # type: ignore[arg-type]
    outcome = sim.run(600.0)
    assert outcome.contacts_agv_moving == 0
    assert outcome.contacts_obstacles == 0
    assert outcome.min_clearance_obstacles_m >= 0.0
    # measured independently: the recorded trajectory against the true walls and circles
    traj = np.asarray(sim.trajectory)[:, :2]
    truth = sim.obstacles.truth
    gaps = truth.surface_distance(traj[:, 0], traj[:, 1]) - hospital.agv.radius
    assert gaps.min() >= 0.0
    # completion is a rate over many seeds (>= 90 % within 600 s), reported by
    # `medagv-viz safety`, not a promise per seed: an AGV that never touches anything may
    # still wait too long for people who do not yield
    if outcome.done:
        assert [r["place"] for r in outcome.reached] == ["conveyor", "lab"]


def test_construction_obstacle_is_discovered_and_avoided(hospital: Ward) -> None:
    construction = hospital.unknown_obstacles[0]
    events: list[Event] = []
    sim = Simulation(hospital, SimConfig(seed=0), [events.append])
    # unknown to the static map: the first plan drives straight through it
    (first,) = [e for e in events if isinstance(e, Replanned)]
    assert first.result is sim.result and first.reachable and first.step == 0
    gaps = np.hypot(*(first.result.points - (construction.x, construction.y)).T)
    assert gaps.min() < construction.radius
    sim.run(600.0)
    discovered = [e for e in events if isinstance(e, Discovered)]
    assert discovered and discovered[0].circle == construction
    assert discovered[0].time == pytest.approx(discovered[0].step * sim.config.dt)
    assert _trajectory_clearance(sim, construction) >= hospital.agv.radius - 0.05
    assert sim.outcome().done


def test_a_pedestrian_placed_on_the_path_forces_a_replan(paper: Ward) -> None:
    sim = Simulation(paper, SimConfig(seed=0))
    for _ in range(20):
        sim.step()
    assert sim.result is not None
    ahead = sim.result.points[min(4, len(sim.result.points) - 1)]
    sim.submit(AddPedestrian(float(ahead[0]), float(ahead[1]), name="blocker"))
    events: list[Event] = []
    with sim.subscribe(events.append):
        sim.step()
    sim.step()  # unsubscribed: heard no more
    applied = [e for e in events if isinstance(e, EditApplied)]
    assert [(e.step, e.batch, getattr(e.edit, "name", None)) for e in applied] == [
        (20, 0, "blocker")
    ]
    replans = [e for e in events if isinstance(e, Replanned)]
    assert replans, "a person on the path must trigger a replan"
    assert all(e.step == 20 for e in events)
    person = sim.crowd["blocker"]
    gaps = np.hypot(*(sim.result.points - person.position).T)
    assert gaps.min() > person.radius + paper.agv.radius


def _walled_goal_ward() -> Ward:
    frame = GridFrame(40, 60, 0.25)
    occupied = np.zeros(frame.shape, dtype=bool)
    occupied[20:36, 40] = occupied[20:36, 56] = True  # a room around the goal
    occupied[20, 40:57] = occupied[35, 40:57] = True
    occupied[26:30, 40] = False  # its door ...
    return Ward(
        name="walled",
        frame=frame,
        occupied=occupied,
        static_obstacles=(Circle(10.0, 7.0, 0.6),),  # ... closed by this obstacle
        places={"start": (2.0, 2.0), "goal": (12.0, 7.0)},
        agv=AgvSpec(radius=0.3, sensor_range=3.0),
        mission=(Stop("goal"),),
    )


def test_walled_in_goal_makes_the_agv_wait_then_resume() -> None:
    ward = _walled_goal_ward()
    events: list[Event] = []
    sim = Simulation(ward, SimConfig(seed=0), [events.append])
    assert sim.mode == "waiting" and sim.result is not None and not sim.result.reachable
    for _ in range(100):
        sim.step()
    assert sim.mode == "waiting" and math.hypot(sim.agv.x - 2.0, sim.agv.y - 2.0) < 0.05
    assert any(isinstance(e, NoPath) for e in events)
    sim.submit(RemoveObstacle(10.0, 7.0))
    outcome = sim.run(120.0)
    assert outcome.done and outcome.collisions == 0
    assert any(isinstance(e, PathFound) for e in events)


def test_same_seed_same_hash_other_seed_other_hash(hospital: Ward) -> None:
    def run(seed: int) -> str:
        return Simulation(hospital, SimConfig(seed=seed)).run(90.0).trajectory_sha256

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_focused_repairs_keep_runs_reproducible_and_plans_exact(hospital: Ward) -> None:
    """With the live app's focused repairs (D* Lite's band, prepared on a thread and put in
    use at fixed points of the run), every replan costs what A* from scratch says, the band
    is in use for most of them, and a run repeats itself exactly. Every second an obstacle
    lands on the path ahead and the one before goes, as a person clicking does."""
    config = SimConfig(seed=0, focused_repairs=True)

    def run() -> tuple[str, int, int]:
        checked = banded = 0

        def check(event: Event) -> None:
            nonlocal checked, banded
            if not isinstance(event, Replanned) or not event.result.reachable:
                return
            frame = hospital.frame
            astar = AStar(sim.field, sim.model).plan(
                frame.world_to_cell(sim.agv.x, sim.agv.y),
                frame.world_to_cell(*sim.goal),
                sim.agv.yaw,
            )
            assert event.result.cost == pytest.approx(astar.cost, abs=1e-9)
            checked += 1
            banded += int(sim.planner._ip[IP_BAND] != 0)  # type: ignore[attr-defined]

        sim = Simulation(hospital, config)
        sim.subscribe(check)
        for _ in range(25):
            sim.run(sim.time + 1.0)
            if sim.user_obstacles:
                (circle,) = sim.user_obstacles.values()
                sim.submit(RemoveObstacle(circle.x, circle.y, reach=0.01))
            x, y = sim.result.points[min(30, len(sim.result.points) - 1)]
            sim.submit(AddObstacle(float(x), float(y), 0.3), check=False)
        return sim.run(sim.time + 1.0).trajectory_sha256, checked, banded

    first, checked, banded = run()
    assert checked >= 20 and banded >= checked // 2
    assert run()[0] == first


def test_taking_a_clicked_obstacle_away_leaves_the_live_band_as_built(hospital: Ward) -> None:
    """The live band is built on the field without the tracked people and the user's
    obstacles: taking the last click's obstacle away makes no cell cheaper than that field,
    so the band stays as built and nothing is lowered (built with the user's obstacles in it,
    lowering it beyond a removed one took 22-150 ms per removal on this ward)."""
    sim = Simulation(hospital, SimConfig(seed=0, focused_repairs=True))
    sim.run(0.5)  # the clicks half-way between the band's starts (every 2 s): each starts
    states = []  # with an obstacle on the field
    for _ in range(10):
        sim.run(sim.time + 1.0)
        if sim.user_obstacles:
            (circle,) = sim.user_obstacles.values()
            sim.submit(RemoveObstacle(circle.x, circle.y, reach=0.01))
            sim.apply_pending()
            states.append(int(sim.planner._ip[IP_BAND]))  # type: ignore[attr-defined]
        x, y = sim.result.points[min(30, len(sim.result.points) - 1)]
        sim.submit(AddObstacle(float(x), float(y), 0.3), check=False)
    assert len(states) == 9 and states.count(BAND_ALONE) >= 6
    assert BAND_FOLLOWS not in states


def test_e_stops_happen_in_the_corridor_and_the_agv_resumes(hospital: Ward) -> None:
    events: list[Event] = []
    sim = Simulation(hospital, SimConfig(seed=0), [events.append])
    outcome = sim.run(600.0)
    kinds = [type(e) for e in events]
    assert outcome.e_stops == kinds.count(EStop) >= 1
    last_stop = len(kinds) - 1 - kinds[::-1].index(EStop)
    assert Resumed in kinds[last_stop:] or Arrived in kinds[last_stop:]
    assert [e.place for e in events if isinstance(e, Arrived)] == ["conveyor", "lab"]
    assert outcome.contacts_agv_moving == 0 and outcome.contacts_obstacles == 0 and outcome.done


def test_edit_refusals_are_clear(paper: Ward) -> None:
    sim = Simulation(paper, SimConfig(seed=0))
    with pytest.raises(EditRefused, match="outside the map"):
        sim.submit(AddObstacle(500.0, 5.0, 1.0))
    with pytest.raises(EditRefused, match="overlap the AGV"):
        sim.submit(AddObstacle(sim.agv.x, sim.agv.y, 1.0))
    with pytest.raises(EditRefused, match="no pedestrian named"):
        sim.submit(MovePedestrian("nobody", 5.0, 5.0))
    with pytest.raises(EditRefused, match="inside an obstacle"):
        c = paper.static_obstacles[0]
        sim.submit(SetGoal(c.x, c.y))
    with pytest.raises(EditRefused, match="preset"):
        SetPlanner(preset="dijkstra")  # type: ignore[arg-type]  # a value the type rules out


def _pick(rng: np.random.Generator, options: Sequence[T]) -> T:
    """`rng.choice(options)` (the same draw), typed as an element of `options`."""
    return options[int(rng.choice(len(options)))]


def _random_edit(
    rng: np.random.Generator, kind: int, x: float, y: float, new_name: str, names: list[str]
) -> Edit:
    if kind == 0:
        return AddObstacle(x, y, float(rng.uniform(0.5, 3.0)))
    if kind == 1:
        return RemoveObstacle(x, y, reach=5.0)
    if kind == 2:
        return AddPedestrian(x, y, name=new_name, mode=_pick(rng, MODES))
    if kind == 6:
        return SetPlanner(preset=_pick(rng, PRESETS))
    if not names:
        return SetGoal(x, y)
    if kind == 3:
        return MovePedestrian(str(rng.choice(names)), x, y)
    if kind == 4:
        return ReleasePedestrian(str(rng.choice(names)))
    return RemovePedestrian(names.pop())


def test_edit_fuzz_keeps_the_invariants(paper: Ward) -> None:
    """Random edits at random times over 10k steps never raise, never collide, and the
    planner always agrees with a from-scratch A* on the current field."""
    ward = replace(paper, mission=(Stop("goal"), Stop("start"), Stop("goal"), Stop("start")))
    sim = Simulation(ward, SimConfig(seed=5))
    rng = np.random.default_rng(11)
    names: list[str] = []
    checks = 0
    for step in range(10_000):
        if rng.random() < 0.02:
            x, y = (float(v) for v in rng.uniform(1, 99, 2))
            edit = _random_edit(rng, int(rng.integers(7)), x, y, f"p{step}", names)
            try:
                sim.submit(edit)
                if isinstance(edit, AddPedestrian):
                    names.append(edit.name)
            except EditRefused:
                pass
        sim.step()
        if step % 500 == 0 and sim.result is not None and sim.mode == "driving":
            start = sim.ward.frame.world_to_cell(sim.agv.x, sim.agv.y)
            goal = sim.ward.frame.world_to_cell(*sim.goal)
            if not sim.field.blocked[start] and not sim.field.blocked[goal]:
                fresh = AStar(sim.field, sim.model).plan(start, goal, sim.agv.yaw)
                sim.planner.move_start(start, sim.agv.yaw)
                current = sim.planner.replan()
                assert current.cost == pytest.approx(fresh.cost, abs=1e-6)
                checks += 1
    assert sim.safety.contacts_agv_moving == 0 and sim.safety.contacts_obstacles == 0
    assert checks >= 3


def test_a_planner_switch_rebuilds_the_field_with_every_obstacle_keeping_their_handles(
    paper: Ward,
) -> None:
    """After a model switch the planner's field holds the same circles (static, user-added,
    discovered, tracked people) in id order, equals a field built afresh with them, and the
    handles still reach them: a person moves, a user obstacle and a static one come away."""
    model = CostModel.preset("improved", paper.planner, paper.agv.radius)
    obstacles = Obstacles(paper, model, hidden=[Circle(20.0, 8.0, 0.4)])
    obstacles.add(Circle(12.0, 6.0, 0.5))
    obstacles.track("visitor", Circle(15.0, 9.0, 0.45))
    obstacles.reveal(obstacles.hidden[0])
    before = obstacles.field.circles
    other = CostModel.preset("traditional", paper.planner, paper.agv.radius)

    obstacles.rebuild(other)

    keys = sorted(before)
    assert list(obstacles.field.circles.values()) == [before[k] for k in keys]
    fresh = CostField(paper.frame, paper.occupied, other, [before[k] for k in keys])
    np.testing.assert_array_equal(obstacles.field.multiplier, fresh.multiplier)
    np.testing.assert_array_equal(obstacles.field.edge_blocked, fresh.edge_blocked)
    assert obstacles.track("visitor", Circle(16.0, 9.0, 0.45)) is not None
    assert Circle(16.0, 9.0, 0.45) in obstacles.field.circles.values()
    assert Circle(15.0, 9.0, 0.45) not in obstacles.field.circles.values()
    truth = len(obstacles.truth.circles)
    obstacles.remove_near(12.0, 6.0, reach=0.1)
    assert Circle(12.0, 6.0, 0.5) not in obstacles.field.circles.values()
    assert len(obstacles.truth.circles) == truth - 1
    static = paper.static_obstacles[0]
    obstacles.remove_near(static.x, static.y, reach=0.1)
    assert static not in obstacles.field.circles.values()
    assert len(obstacles.truth.circles) == truth - 2
    assert obstacles.untrack("visitor") is not None
    assert len(obstacles.field.circles) == len(before) - 3

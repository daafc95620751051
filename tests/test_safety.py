"""Safety: walls nobody crosses, the AGV's protective field, the crowd models, the
trajectory CSV, and the traditional preset's driven clearance, against brute force."""

from __future__ import annotations

import copy
import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from medagv_viz.cli import main
from medagv_viz.planning import CostField, CostModel
from medagv_viz.simulation import (
    AgvState,
    PathFollower,
    PedestrianAgent,
    PedestrianCrowd,
    Safety,
    SimConfig,
    Simulation,
    WallGuard,
)
from medagv_viz.ward import (
    AgvSpec,
    Circle,
    CrowdModel,
    GridFrame,
    Pedestrian,
    PedestrianMode,
    Stop,
    Ward,
    WardFormatError,
    bundled_maps_dir,
    load_ward,
)

MODES: tuple[PedestrianMode, ...] = ("bounce", "loop", "random", "manual")


def wall_gap(
    p: Sequence[float] | NDArray[np.float64],
    occ: NDArray[np.bool_],
    frame: GridFrame,
    circles: Iterable[Circle] = (),
) -> float:
    """Brute force: distance from point p to the occupied squares and circles (0 inside)."""
    res = frame.resolution
    best = math.inf
    for r, c in np.argwhere(occ):
        x0, y0 = frame.origin[0] + c * res, frame.origin[1] + r * res
        dx = max(x0 - p[0], 0.0, p[0] - x0 - res)
        dy = max(y0 - p[1], 0.0, p[1] - y0 - res)
        best = min(best, math.hypot(dx, dy))
    for circle in circles:
        best = min(best, max(math.hypot(p[0] - circle.x, p[1] - circle.y) - circle.radius, 0.0))
    return best


def rooms(res: float = 0.1) -> tuple[GridFrame, np.ndarray]:
    """A 12 m x 8 m floor: outer walls and a wall across it with one door."""
    frame = GridFrame(round(8 / res), round(12 / res), res)
    occ = np.zeros(frame.shape, bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    c = frame.cols // 2
    occ[:, c : c + 2] = True
    door = slice(frame.rows // 2 - 6, frame.rows // 2 + 6)
    occ[door, c : c + 2] = False
    return frame, occ


@pytest.mark.parametrize("crowd", ["oblivious", "social"])
def test_nobody_crosses_a_wall_walking_dragged_or_released(crowd: CrowdModel) -> None:
    frame, occ = rooms()
    truth = CostField(frame, occ, CostModel(), [Circle(3.0, 2.0, 0.6)])
    circles = list(truth.circles.values())
    rng = np.random.default_rng(1 if crowd == "oblivious" else 2)
    free = np.argwhere(~truth.blocked)

    def point() -> tuple[float, float]:
        r, c = free[rng.integers(len(free))]
        return frame.cell_to_world(int(r), int(c))

    crowd_ = PedestrianCrowd(rng, truth.is_free, model=crowd, guard=WallGuard(truth))
    for i in range(8):  # random routes, most of them straight through walls
        mode = MODES[i % 4]
        route = tuple(point() for _ in range(3))
        crowd_.add(Pedestrian(f"p{i}", route, float(rng.uniform(0.5, 1.6)), mode, 0.3))
    start_gap = {a.name: wall_gap(a.position, occ, frame, circles) for a in crowd_}
    for step in range(600):
        if step % 40 == 0:  # a drag across the map, then a release
            name = f"p{int(rng.integers(8))}"
            crowd_.hold(name)
            for target in (point(), point()):
                crowd_.set_position(name, *target)
            crowd_.release(name)
        if step % 97 == 0:
            crowd_.move(f"p{int(rng.integers(8))}", *point())
        crowd_.step(0.05, agv=(6.0, 4.0, 0.0, 0.0, 0.35))
        for agent in crowd_:
            r, c = frame.world_to_cell(*agent.position)
            assert frame.contains_cell(r, c) and not occ[r, c], (agent.name, agent.position)
            gap = wall_gap(agent.position, occ, frame, circles)
            # the body never reaches deeper into a wall than it started (routes may start
            # closer than a radius); here every route point is a free cell centre
            assert gap >= min(agent.radius, start_gap[agent.name]) - 1e-9, (agent.name, gap)
            start_gap[agent.name] = min(start_gap[agent.name], max(gap, agent.radius))


def corridor(person_speed: float, crowd: CrowdModel) -> Ward:
    frame = GridFrame(30, 200, 0.1)
    occ = np.zeros(frame.shape, bool)
    occ[:2, :] = occ[-2:, :] = True
    return Ward(
        name="corridor",
        frame=frame,
        occupied=occ,
        places={"start": (1.0, 1.5), "goal": (19.0, 1.5)},
        pedestrians=(Pedestrian("walker", ((16.0, 1.5), (1.5, 1.5)), person_speed, "bounce"),),
        agv=AgvSpec(radius=0.35, sensor_range=4.0),
        mission=(Stop("goal"),),
        crowd=crowd,
    )


def test_a_person_walking_into_the_agv_finds_it_standing() -> None:
    """Head-on in a corridor too narrow to pass, an oblivious walker does not yield: the
    AGV brakes in time, so every contact is the person's, counted apart."""
    ward = corridor(1.2, "oblivious")
    sim = Simulation(ward, SimConfig(seed=0))
    moving_gaps = []
    for _ in range(600):
        before = sim.agv
        sim.step()
        moved = before.speed > 0 or (sim.agv.x, sim.agv.y) != (before.x, before.y)
        person = sim.crowd["walker"].position
        gap = math.hypot(sim.agv.x - person[0], sim.agv.y - person[1]) - 0.35 - 0.3
        if moved:
            moving_gaps.append(gap)
    outcome = sim.outcome()
    assert min(moving_gaps) >= 0.0  # brute force, every step the AGV moved
    assert outcome.contacts_agv_moving == 0
    assert outcome.contacts_person_into_stopped_agv > 0  # reported, not hidden
    assert outcome.min_separation_people_m < 0.0
    assert outcome.e_stops + outcome.no_path_waits >= 1  # it braked or waited for them


def test_the_protective_field_accepts_no_motion_a_turning_person_could_reach() -> None:
    """Random encounters on a straight path: whenever the field accepts a step, no person
    who walks at their speed, in any direction, from now on, reaches the AGV in any step
    of the braking that follows it (the follower's own braking, step by step; the worst
    heading is the one straight at the AGV). People's turns need no forecast."""
    frame = GridFrame(80, 80, 0.1)
    spec = AgvSpec(radius=0.35, max_speed=1.0, max_accel=0.8, sensor_range=3.0)
    truth = CostField(frame, np.zeros(frame.shape, bool), CostModel())
    safety = Safety(frame, spec, truth, 0.15)
    rng = np.random.default_rng(5)
    dt = 0.05
    verdicts = []
    for _ in range(300):
        follower = PathFollower(spec)
        follower.set_path(np.array([[0.5, 4.0], [7.5, 4.0]]))
        agv = AgvState(2.0, 4.0, 0.0, speed=float(rng.uniform(0.0, 1.0)))
        crowd = PedestrianCrowd(rng)  # oblivious: people who ignore the AGV
        heading, speed = rng.uniform(0, math.tau), float(rng.uniform(0.5, 1.4))
        x0, y0 = 2.0 + rng.uniform(-1.0, 3.0), 4.0 + rng.uniform(-2.0, 2.0)
        route = [(x0, y0), (x0 + 5 * math.cos(heading), y0 + 5 * math.sin(heading))]
        person = crowd.add(PedestrianAgent("p", route, speed, "bounce"))
        if math.hypot(person.position[0] - 2.0, person.position[1] - 4.0) < 0.65:
            continue
        trial = copy.copy(follower)
        new = trial.step(agv, dt)
        accepted = safety.braking_is_safe(agv, new, trial, crowd, dt)
        verdicts.append(accepted)
        if not accepted:
            continue
        poses, state = [new], new
        while state.speed > 0:
            state = trial.step(state, dt, 0.0)
            poses.append(state)
        px, py = person.position
        for k, pose in enumerate(poses, start=1):
            worst = math.hypot(pose.x - px, pose.y - py) - speed * k * dt - 0.65
            assert worst >= 0.0, (k, worst)
    assert any(verdicts) and not all(verdicts)


def test_social_people_avoid_the_agv_and_each_other() -> None:
    ward = corridor(1.2, "social")
    outcome = Simulation(ward, SimConfig(seed=0)).run(60.0)
    assert outcome.contacts_agv_moving == 0
    assert outcome.contacts_person_into_stopped_agv == 0
    assert outcome.min_separation_people_m > 0.0
    # two people head-on: the social force keeps them apart, oblivious ones walk through
    frame, occ = rooms()
    truth = CostField(frame, occ, CostModel())
    gaps = {}
    for model in ("oblivious", "social"):
        people = PedestrianCrowd(np.random.default_rng(0), model=model, guard=WallGuard(truth))
        people.add(Pedestrian("a", ((1.0, 4.0), (5.0, 4.0)), 1.2, "bounce"))
        people.add(Pedestrian("b", ((5.0, 4.02), (1.0, 4.02)), 1.2, "bounce"))
        least = math.inf
        for _ in range(80):
            people.step(0.05)
            (ax, ay), (bx, by) = people.positions()
            least = min(least, math.hypot(ax - bx, ay - by) - 0.6)
        gaps[model] = least
    assert gaps["oblivious"] < 0.0 < gaps["social"]


def test_trajectory_csv_reads_back(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ward_file = bundled_maps_dir() / "hospital_ward.toml"
    out = tmp_path / "traj.csv"
    code = main(["simulate", "--map", str(ward_file), "--until", "2", "--trajectory", str(out)])
    assert code == 0
    with out.open() as f:
        rows = list(csv.reader(f))
    names = [p.name for p in load_ward(ward_file).pedestrians]
    assert rows[0] == ["t", "x", "y", "yaw", "v"] + [f"{n}_{a}" for n in names for a in "xy"]
    assert len(rows) == 1 + 41  # the start and 40 steps of 0.05 s
    t = [float(r[0]) for r in rows[1:]]
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.0)
    assert not list(tmp_path.glob(".*tmp"))  # written atomically, nothing left over
    capsys.readouterr()
    for bad in (tmp_path / "missing" / "t.csv", tmp_path / "t.txt", tmp_path):
        code = main(["simulate", "--map", str(ward_file), "--until", "1", "--trajectory", str(bad)])
        err = capsys.readouterr().err.strip()
        assert code == 2 and "--trajectory" in err and len(err.splitlines()) == 1


def test_the_traditional_preset_never_drives_into_an_obstacle() -> None:
    """Corner cutting and hugging are allowed, overlap is not: exact driven clearance >= 0."""
    paper = load_ward(bundled_maps_dir() / "paper_100.toml")
    sim = Simulation(paper, SimConfig(seed=0, preset="traditional"))
    outcome = sim.run(300.0)
    assert outcome.done
    assert outcome.contacts_obstacles == 0 and outcome.min_clearance_obstacles_m >= 0.0
    traj = np.asarray(sim.trajectory)[:, :2]
    step = max(1, len(traj) // 400)
    for p in traj[::step]:
        assert (
            wall_gap(p, paper.occupied, paper.frame, paper.static_obstacles)
            >= paper.agv.radius - 1e-9
        )


def test_crowd_model_in_the_toml(tmp_path: Path) -> None:
    base = "[map]\nwidth_m = 3\nheight_m = 2\nresolution = 1\n[places]\nstart = [0.5, 0.5]\n"
    base += "goal = [2.5, 1.5]\n"
    path = tmp_path / "w.toml"
    path.write_text(base)
    assert load_ward(path).crowd == "oblivious"  # the paper's assumption by default
    path.write_text(base + '[crowd]\nmodel = "social"\n')
    assert load_ward(path).crowd == "social"
    path.write_text(base + '[crowd]\nmodel = "polite"\n')
    with pytest.raises(WardFormatError) as info:
        load_ward(path)
    message = str(info.value)
    assert "w.toml" in message and "[crowd] .model" in message and '"social"' in message
    assert len(message.splitlines()) == 1


def test_safety_report_in_processes_matches_one_process(capsys: pytest.CaptureFixture[str]) -> None:
    """`safety --jobs 2`: the same seeded rows as one process, both crowd models, a
    progress line per run; a bad --jobs is one line, exit 2."""
    args = ["safety", "--seeds", "2", "--until", "3", "--pedestrians", "oblivious,social"]
    reports = []
    for jobs in ("1", "2"):
        assert main([*args, "--jobs", jobs, "--json"]) == 0
        out, err = capsys.readouterr()
        reports.append(json.loads(out))
        assert len([line for line in err.splitlines() if " seed " in line]) == 4
    assert reports[0] == reports[1]
    for model in ("oblivious", "social"):
        runs = reports[0][model]["runs"]
        assert [r["seed"] for r in runs] == [0, 1]
        assert {r["pedestrians"] for r in runs} == {model}
        assert reports[0][model]["summary"]["runs"] == 2
    assert main(["safety", "--seeds", "1", "--jobs", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--jobs" in err and len(err.splitlines()) == 1

"""2D Pose Estimate and 2D Nav Goal as simulation edits (issue 11): `SetAgvPose` moves the AGV
and the planner repairs its search for the new start; `SetGoal(yaw=...)` makes the AGV face the
heading on arrival. Both are judged at apply time and replay exactly from a session log.

Oracles: a from-scratch A* on the same field for the repaired plan's cost, the truth field's
exact surface distance for "inside a wall", and the session log read back and replayed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from medagv_viz.planning import make_planner
from medagv_viz.sessions import Replayer, SessionRecorder, load_session
from medagv_viz.simulation import (
    AddPedestrian,
    EditApplied,
    EditRefused,
    Refused,
    Replanned,
    SetAgvPose,
    SetGoal,
    SimConfig,
    Simulation,
    edit_from_dict,
    edit_to_dict,
)
from medagv_viz.ward import bundled_maps_dir, load_ward

MAPS = bundled_maps_dir()


def _events(sim: Simulation) -> list[object]:
    seen: list[object] = []
    sim.subscribe(seen.append)
    return seen


def _free_point(sim: Simulation, x: float, y: float) -> tuple[float, float]:
    """The first point from (x, y) eastwards where the AGV's body touches nothing."""
    radius = sim.ward.agv.radius
    for dx in np.arange(0.0, 30.0, 0.25):
        d = sim.truth.surface_distance(np.array([x + dx]), np.array([y]))[0]
        if d > radius + 0.5:
            return x + float(dx), y
    raise AssertionError("no free point")


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def test_a_pose_edit_moves_the_agv_and_the_planner_replans_from_there() -> None:
    sim = Simulation(load_ward(MAPS / "paper_100.toml"), SimConfig(seed=1))
    events = _events(sim)
    x, y = _free_point(sim, 30.0, 60.0)
    sim.submit(SetAgvPose(x, y, 2.5))
    sim.apply_pending()  # paused: applied and replanned without a step
    assert (sim.agv.x, sim.agv.y, sim.agv.yaw, sim.agv.speed) == (x, y, 2.5, 0.0)
    assert any(isinstance(e, EditApplied) for e in events)
    replans = [e for e in events if isinstance(e, Replanned)]
    assert replans, "no replan after the pose edit"
    result = sim.result
    start = sim.ward.frame.world_to_cell(x, y)
    assert result.reachable and tuple(result.cells[0]) == start
    goal = sim.ward.frame.world_to_cell(*sim.goal)
    scratch = make_planner(sim.field, incremental=False).plan(start, goal, 2.5)
    assert result.cost == pytest.approx(scratch.cost, rel=1e-9, abs=1e-9)
    distance = sim.distance_m
    sim.step()
    assert sim.distance_m - distance < 0.1  # the jump itself is not driven distance


def test_a_pose_inside_a_wall_or_on_a_person_is_refused_at_apply_time() -> None:
    ward = load_ward(MAPS / "hospital_ward.toml")
    sim = Simulation(ward, SimConfig(seed=0))
    events = _events(sim)
    rows, cols = np.nonzero(ward.occupied)
    wx, wy = ward.frame.cell_to_world(int(rows[len(rows) // 2]), int(cols[len(cols) // 2]))
    assert sim.truth.surface_distance(np.array([wx]), np.array([wy]))[0] < ward.agv.radius
    before = sim.agv
    with pytest.raises(EditRefused, match="inside a wall"):
        sim.submit(SetAgvPose(wx, wy, 0.0))
    sim.submit(SetAgvPose(wx, wy, 0.0), check=False)  # as a stale browser's edit arrives
    sim.apply_pending()
    (refused,) = [e for e in events if isinstance(e, Refused)]
    assert "inside a wall" in refused.reason and sim.agv == before
    px, py = _free_point(sim, 12.0, 8.0)
    sim.submit(AddPedestrian(px, py, name="nurse"))
    sim.apply_pending()
    with pytest.raises(EditRefused, match="overlap nurse"):
        sim.submit(SetAgvPose(px + 0.3, py, 0.0))


def test_a_nav_goal_heading_is_faced_on_arrival() -> None:
    sim = Simulation(load_ward(MAPS / "paper_100.toml"), SimConfig(seed=1))
    gx, gy = _free_point(sim, 16.0, 12.0)
    sim.submit(SetGoal(gx, gy, yaw=-2.0))
    outcome = sim.run(60.0)
    assert outcome.done and math.hypot(sim.agv.x - gx, sim.agv.y - gy) < 1.0
    assert abs(_wrap(sim.agv.yaw + 2.0)) < 1e-6
    assert abs(_wrap(sim.trajectory[-1][2] + 2.0)) < 1e-6


def test_pose_and_goal_headings_round_trip_through_the_session_log(tmp_path: Path) -> None:
    ward = load_ward(MAPS / "paper_100.toml")
    recorder = SessionRecorder.create(tmp_path, ward, SimConfig(seed=3))
    sim = recorder.simulation
    pose = SetAgvPose(*_free_point(sim, 20.0, 30.0), 7.0)  # stored wrapped: 7 - 2 pi
    goal = SetGoal(*_free_point(sim, 40.0, 30.0), yaw=math.pi / 2)
    assert pose.yaw == pytest.approx(7.0 - 2 * math.pi)
    for step in range(400):
        if step == 50:
            sim.submit(pose)
        if step == 60:
            sim.submit(goal)
        sim.step()
    path = recorder.close(sim.outcome())
    session = load_session(path)
    assert [e for _, _, e in session.edits] == [pose, goal]
    assert edit_from_dict(edit_to_dict(goal)) == goal
    for yaw in np.linspace(-3.2, 3.2, 257):  # headings as a drag gives them: kept exactly
        edit = SetAgvPose(1.0, 2.0, float(yaw))
        assert edit.yaw == float(yaw) or abs(yaw) > math.pi
        assert edit_from_dict(edit_to_dict(edit)) == edit
    older = edit_from_dict({"type": "SetGoal", "x": 1.0, "y": 2.0})  # a log from before yaw
    assert isinstance(older, SetGoal) and older.yaw is None
    assert Replayer(session).run().trajectory_sha256 == sim.outcome().trajectory_sha256


def test_a_pose_set_while_driving_is_driven_on_from_to_the_goal() -> None:
    sim = Simulation(load_ward(MAPS / "paper_100.toml"), SimConfig(seed=2, dynamic_count=0))
    for _ in range(100):
        sim.step()
    assert sim.agv.speed > 0.1
    x, y = _free_point(sim, 60.0, 40.0)
    sim.submit(SetAgvPose(x, y, -math.pi / 2))  # facing away from the goal
    sim.step()
    assert math.hypot(sim.agv.x - x, sim.agv.y - y) < 0.1
    assert tuple(sim.result.cells[0]) == sim.ward.frame.world_to_cell(x, y)
    outcome = sim.run(200.0)
    assert outcome.done and outcome.collisions == 0
    gx, gy = sim.goal
    assert math.hypot(sim.agv.x - gx, sim.agv.y - gy) < 1.0
    assert sim.trajectory[101][:2] == pytest.approx((x, y), abs=0.1)  # one step on from there

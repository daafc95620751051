"""AGV motion: limits, tracking, turning in place, stopping, replans and progress."""

from __future__ import annotations

import math

import numpy as np
import pytest

from medagv_viz.simulation._agv import AgvState, PathFollower, predict_stop_distance
from medagv_viz.ward import AgvSpec

SPEC = AgvSpec(radius=0.35, max_speed=1.0, max_accel=0.8, max_yaw_rate=1.5)
DT = 0.02
EPS = 1e-9


def drive(
    follower: PathFollower, state: AgvState, steps: int = 20_000, **kwargs: object
) -> list[AgvState]:
    """Step until the follower is done (or `steps` run out); the trajectory with the start."""
    states = [state]
    for _ in range(steps):
        state = follower.step(state, DT, **kwargs)  # type: ignore[arg-type]
        states.append(state)
        if follower.done:
            break
    return states


def arrays(states: list[AgvState]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xy = np.array([(s.x, s.y) for s in states])
    return xy, np.array([s.speed for s in states]), np.array([s.yaw_rate for s in states])


def assert_within_limits(states: list[AgvState]) -> None:
    _, v, w = arrays(states)
    assert v.min() >= 0.0
    assert v.max() <= SPEC.max_speed + EPS
    assert np.abs(np.diff(v)).max() / DT <= SPEC.max_accel + EPS
    assert np.abs(w).max() <= SPEC.max_yaw_rate + EPS


def polyline_distance(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance of each point to the polyline `path`."""
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.einsum("pkd,kd->pk", points[:, None, :] - a, ab) / np.einsum("kd,kd->k", ab, ab)
    closest = a + np.clip(t, 0.0, 1.0)[..., None] * ab
    return np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)


def straight(length: float = 10.0, n: int = 101) -> np.ndarray:
    return np.column_stack((np.linspace(0.0, length, n), np.zeros(n)))


def l_path(dense: bool) -> np.ndarray:
    corner = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]])
    if not dense:
        return corner
    first = np.column_stack((np.linspace(0.0, 5.0, 51), np.zeros(51)))
    second = np.column_stack((np.full(50, 5.0), np.linspace(0.1, 5.0, 50)))
    return np.vstack((first, second))


def test_quaternion_is_ros_order() -> None:
    q = AgvState(0.0, 0.0, math.pi / 2).quaternion
    assert q == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    assert AgvState(1.0, 2.0, 0.0).quaternion == (0.0, 0.0, 0.0, 1.0)


def test_predict_stop_distance() -> None:
    assert predict_stop_distance(1.0, 0.5) == pytest.approx(1.0)
    assert predict_stop_distance(0.0, 0.8) == 0.0
    with pytest.raises(ValueError):
        predict_stop_distance(1.0, 0.0)


def test_straight_path_reaches_end_within_limits() -> None:
    follower = PathFollower(SPEC)
    follower.set_path(straight())
    states = drive(follower, AgvState(0.0, 0.0, 0.0))
    assert follower.done
    xy, v, _ = arrays(states)
    assert np.hypot(*(xy[-1] - (10.0, 0.0))) <= 0.05
    assert v.max() == pytest.approx(SPEC.max_speed)  # cruises at full speed on a long straight
    assert_within_limits(states)
    assert follower.remaining_m <= 0.05
    assert follower.progress_index == 99  # the last point passed: the end lies < 0.05 m ahead
    # Once done the AGV brakes to a standstill and stays at the end.
    state = states[-1]
    for _ in range(50):
        state = follower.step(state, DT)
    assert state.speed == 0.0
    assert np.hypot(state.x - 10.0, state.y) <= 0.05


@pytest.mark.parametrize("dense", [False, True], ids=["raw-corner", "resampled"])
def test_l_corner_tracks_and_slows(dense: bool) -> None:
    path = l_path(dense)
    follower = PathFollower(SPEC)
    follower.set_path(path)
    states = drive(follower, AgvState(0.0, 0.0, 0.0))
    assert follower.done
    assert_within_limits(states)
    xy, v, _ = arrays(states)
    # Stated bound: cross-track error below 0.15 m (pure pursuit cuts the corner ~0.1 m).
    assert polyline_distance(xy, path).max() < 0.15
    at_corner = np.hypot(xy[:, 0] - 5.0, xy[:, 1]) < 0.3
    on_straight = xy[:, 0] < 3.0
    assert v[at_corner].max() < 0.6 * v[on_straight].max()
    assert np.hypot(*(xy[-1] - (5.0, 5.0))) <= 0.05


def test_arc_respects_lateral_acceleration() -> None:
    radius = 1.0
    t = np.linspace(0.0, math.pi, 200)
    path = np.column_stack((radius * np.sin(t), radius * (1.0 - np.cos(t))))
    follower = PathFollower(SPEC, lateral_accel=0.5)
    follower.set_path(path)
    states = drive(follower, AgvState(0.0, 0.0, 0.0))
    _, v, w = arrays(states)
    assert_within_limits(states)
    assert np.max(np.abs(v * w)) <= 0.5 * 1.1  # lateral accel v·ω within 10% of the cap
    assert v.max() == pytest.approx(math.sqrt(0.5 * radius), rel=0.05)


def test_path_behind_turns_in_place_first() -> None:
    follower = PathFollower(SPEC)
    follower.set_path(np.array([[0.0, 0.0], [-5.0, 0.0]]))
    states = drive(follower, AgvState(0.0, 0.0, 0.0))
    assert follower.done
    assert_within_limits(states)
    xy, v, w = arrays(states)
    first_move = int(np.argmax(v > 0))
    # Until it moves, it rotates at full yaw rate, and it does not move before facing the path
    # within the 20° resume threshold.
    assert first_move > 0
    assert np.allclose(np.abs(w[1:first_move]), SPEC.max_yaw_rate)
    assert np.allclose(xy[:first_move], 0.0)
    yaw_at_start = states[first_move - 1].yaw
    assert abs(math.remainder(yaw_at_start - math.pi, math.tau)) <= math.radians(20.0) + EPS
    assert np.hypot(*(xy[-1] - (-5.0, 0.0))) <= 0.05


@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_soft_stop_within_stop_distance(dt: float) -> None:
    follower = PathFollower(SPEC)
    follower.set_path(straight(30.0, 301))
    state = AgvState(0.0, 0.0, 0.0)
    while state.x < 5.0:
        state = follower.step(state, dt)
    v0, x0 = state.speed, state.x
    assert v0 == pytest.approx(SPEC.max_speed)
    speeds = [v0]
    while state.speed > 0.0:
        state = follower.step(state, dt, speed_limit=0.0)
        speeds.append(state.speed)
    assert np.abs(np.diff(speeds)).max() / dt <= SPEC.max_accel + EPS
    travelled = state.x - x0
    bound = predict_stop_distance(v0, SPEC.max_accel) + SPEC.max_accel * dt * dt / 8
    assert travelled <= bound + EPS
    assert travelled >= predict_stop_distance(v0, SPEC.max_accel) - 1e-6
    # Stopped by the limit it stays put, without rotating, until the limit is lifted.
    for _ in range(20):
        state = follower.step(state, dt, speed_limit=0.0)
    assert state.x - x0 == pytest.approx(travelled)
    assert state.yaw_rate == 0.0
    state = follower.step(state, dt)
    assert state.speed > 0.0


def test_hard_stop_is_immediate() -> None:
    follower = PathFollower(SPEC)
    follower.set_path(straight())
    state = AgvState(0.0, 0.0, 0.0)
    for _ in range(200):
        state = follower.step(state, DT)
    stopped = follower.step(state, DT, speed_limit=0.0, hard=True)
    assert (stopped.x, stopped.y, stopped.speed, stopped.yaw_rate) == (state.x, state.y, 0.0, 0.0)


def test_soft_speed_limit_caps_speed() -> None:
    follower = PathFollower(SPEC)
    follower.set_path(straight(20.0, 201))
    state = AgvState(0.0, 0.0, 0.0)
    for _ in range(300):
        state = follower.step(state, DT)
    speeds = []
    for _ in range(300):
        state = follower.step(state, DT, speed_limit=0.3)
        speeds.append(state.speed)
    assert np.abs(np.diff(speeds)).max() / DT <= SPEC.max_accel + EPS
    assert max(speeds[-200:]) <= 0.3 + EPS
    assert speeds[-1] == pytest.approx(0.3)
    with pytest.raises(ValueError):
        follower.step(state, DT, speed_limit=-1.0)


def test_deterministic() -> None:
    def run() -> np.ndarray:
        follower = PathFollower(SPEC)
        follower.set_path(l_path(dense=True))
        return np.array([(s.x, s.y, s.yaw, s.speed) for s in drive(follower, AgvState(0, 0, 0.3))])

    assert np.array_equal(run(), run())


def test_replan_mid_drive_is_smooth() -> None:
    follower = PathFollower(SPEC)
    follower.set_path(straight())
    state = AgvState(0.0, 0.0, 0.0)
    states = [state]
    for _ in range(250):
        state = follower.step(state, DT)
        states.append(state)
    # The planner's new path starts at the cell centre just behind the AGV and veers left.
    start = np.array([state.x - 0.04, 0.0])
    t = np.linspace(0.0, 1.0, 80)[:, None]
    bend = start + t * np.array([6.0, 0.0]) + (t**2) * np.array([0.0, 2.0])
    follower.set_path(bend)
    assert follower.progress_m == 0.0
    v_before = state.speed
    for _ in range(60):
        state = follower.step(state, DT)
        states.append(state)
    xy, v, _ = arrays(states)
    step_lengths = np.hypot(*np.diff(xy, axis=0).T)
    assert step_lengths.max() <= SPEC.max_speed * DT + EPS
    assert_within_limits(states)
    assert v[-60:].min() > 0.6 * v_before  # keeps driving: no stop, no turn back
    assert follower.progress_m > 0.04
    assert xy[-1, 0] > start[0]


def test_progress_monotonic_on_a_path_that_returns() -> None:
    # A square lap that ends where it starts, followed from the shared start/end point.
    corners = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]], dtype=float)
    legs = zip(corners[:-1], corners[1:], strict=True)
    path = np.vstack([np.linspace(a, b, 40, endpoint=False) for a, b in legs])
    path = np.vstack((path, corners[-1]))
    follower = PathFollower(SPEC)
    follower.set_path(path)
    state = AgvState(0.0, 0.0, 0.0)
    progress = [follower.progress_m]
    indices = [follower.progress_index]
    for _ in range(20_000):
        state = follower.step(state, DT)
        progress.append(follower.progress_m)
        indices.append(follower.progress_index)
        if follower.done:
            break
    assert follower.done
    assert np.all(np.diff(progress) >= 0.0)
    assert np.all(np.diff(indices) >= 0)
    # Progress grows with distance driven, never jumping ahead by more than a step's travel
    # plus the corner cut.
    assert np.diff(progress).max() < 0.2
    assert progress[1] < 0.05  # the first step did not snap onto the lap's end
    assert follower.remaining_m <= 0.05
    assert follower.progress_index == len(path) - 2


def test_points_ahead_cover_the_stretch() -> None:
    follower = PathFollower(SPEC)
    follower.set_path(l_path(dense=False))
    state = AgvState(0.0, 0.0, 0.0)
    for _ in range(200):
        state = follower.step(state, DT)
    s = follower.progress_m
    distance = predict_stop_distance(state.speed, SPEC.max_accel) + 4.0
    assert s + distance < follower.path_length
    pts = follower.points_ahead(distance)
    assert pts[0] == pytest.approx((s, 0.0))
    chords = np.hypot(*np.diff(pts, axis=0).T)
    assert chords.max() <= 0.05 + EPS
    assert chords.sum() == pytest.approx(distance, abs=0.03)
    assert polyline_distance(pts, l_path(dense=False)).max() < 0.02  # on the path
    assert follower.lookahead_point is not None


def test_no_path_or_point_path_brakes_to_a_stop() -> None:
    follower = PathFollower(SPEC)
    assert follower.done and not follower.has_path
    state = AgvState(0.0, 0.0, 0.0, speed=0.8)
    speeds = [state.speed]
    for _ in range(100):
        state = follower.step(state, DT)
        speeds.append(state.speed)
    assert speeds[-1] == 0.0
    assert np.abs(np.diff(speeds)).max() / DT <= SPEC.max_accel + EPS
    follower.set_path(np.array([[1.0, 1.0]]))
    assert follower.path_length == 0.0 and follower.done
    with pytest.raises(ValueError):
        follower.set_path(np.zeros((3, 3)))

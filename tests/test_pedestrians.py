"""Pedestrians: route walking by arc length, random walks in free space, dragging, the crowd."""

from __future__ import annotations

import math

import numpy as np
import pytest

from medagv_viz.simulation._pedestrians import PedestrianAgent, PedestrianCrowd
from medagv_viz.ward import Pedestrian

SQUARE = ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0))  # perimeter 14 m
DT = 0.01


def in_box(x: float, y: float) -> bool:
    return -2.0 <= x <= 2.0 and -1.0 <= y <= 1.0


def walk(agent: PedestrianAgent, steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = [agent.position]
    for _ in range(steps):
        agent.step(DT, rng, in_box)
        out.append(agent.position)
    return np.array(out)


def test_loop_returns_to_start_after_perimeter_over_speed() -> None:
    speed = 1.3
    agent = PedestrianAgent("a", SQUARE, speed=speed, mode="loop")
    steps = round(14.0 / speed / DT)
    xy = walk(agent, steps)
    assert np.hypot(*xy[-1]) <= speed * DT
    # It went round every corner, not back and forth.
    for corner in SQUARE[1:]:
        assert np.hypot(*(xy - corner).T).min() <= speed * DT
    assert np.hypot(*(xy[steps // 2] - (4.0, 3.0))) <= speed * DT


def test_overshoot_carries_over_exactly() -> None:
    # 1.5 s at 2 m/s is 3 m: 1 m past the first corner of a 2 x 2 square, in one big step.
    agent = PedestrianAgent("a", ((0, 0), (2, 0), (2, 2), (0, 2)), speed=2.0, mode="loop")
    agent.step(1.5, np.random.default_rng(0))
    assert agent.position == pytest.approx((2.0, 1.0))
    assert agent.velocity == pytest.approx((0.0, 2.0))


def test_speed_constant_along_route() -> None:
    for mode in ("loop", "bounce"):
        agent = PedestrianAgent("a", SQUARE, speed=0.8, mode=mode)
        xy = walk(agent, 3000)
        step = np.hypot(*np.diff(xy, axis=0).T)
        # Straight steps cover exactly speed·dt; steps around a corner cut it (chord).
        straight = step > 0.8 * DT - 1e-9
        assert np.allclose(step[straight], 0.8 * DT)
        assert straight.mean() > 0.97
        assert math.hypot(*agent.velocity) == pytest.approx(0.8)


def test_bounce_reverses_at_the_ends() -> None:
    agent = PedestrianAgent("b", ((0.0, 0.0), (3.0, 0.0)), speed=1.0, mode="bounce")
    xy = walk(agent, 900)  # 9 s: 0 -> 3 -> 0 -> 3
    x = xy[:, 0]
    assert x.min() >= -1e-9 and x.max() <= 3.0 + 1e-9
    assert x[300] == pytest.approx(3.0) and x[600] == pytest.approx(0.0, abs=1e-9)
    assert x[450] == pytest.approx(1.5)
    vx = np.sign(np.diff(x))
    assert np.count_nonzero(np.diff(vx[vx != 0])) == 2  # two reversals


def test_random_walk_stays_in_free_space() -> None:
    agent = PedestrianAgent("r", ((0.0, 0.0),), speed=1.2, mode="random")
    xy = walk(agent, 10_000, seed=3)
    assert all(in_box(x, y) for x, y in xy)
    assert np.ptp(xy[:, 0]) > 2.0 and np.ptp(xy[:, 1]) > 1.0  # it did wander
    moving = np.hypot(*np.diff(xy, axis=0).T)
    assert np.allclose(moving[moving > 0], 1.2 * DT)


def test_random_walk_boxed_in_stands_still() -> None:
    agent = PedestrianAgent("r", ((0.0, 0.0),), speed=1.0, mode="random")
    agent.step(DT, np.random.default_rng(0), lambda x, y: x == 0.0 and y == 0.0)
    assert agent.position == (0.0, 0.0) and agent.velocity == (0.0, 0.0)


def crowd_specs() -> list[Pedestrian]:
    return [
        Pedestrian("walker", SQUARE, 1.0, "loop"),
        Pedestrian("r1", ((0.0, 0.0),), 1.0, "random"),
        Pedestrian("r2", ((0.5, 0.5),), 0.7, "random"),
        Pedestrian("nurse", ((0.0, 0.0), (1.0, 0.0)), 0.5, "bounce", radius=0.25),
    ]


def crowd_run(seed: int) -> np.ndarray:
    crowd = PedestrianCrowd.from_specs(crowd_specs(), np.random.default_rng(seed), in_box)
    out = []
    for _ in range(2000):
        crowd.step(DT)
        out.append(crowd.positions())
    return np.array(out)


def test_crowd_deterministic_per_seed() -> None:
    a, b, c = crowd_run(7), crowd_run(7), crowd_run(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 1:3], c[:, 1:3])  # random walkers differ
    assert np.array_equal(a[:, [0, 3]], c[:, [0, 3]])  # route walkers use no randomness


def test_manual_stands_still_and_tracks_drag_velocity() -> None:
    agent = PedestrianAgent("m", ((1.0, 2.0),), mode="manual")
    xy = walk(agent, 500)
    assert np.all(xy == (1.0, 2.0)) and agent.velocity == (0.0, 0.0)
    agent.hold()
    rng = np.random.default_rng(0)
    # Dragged at 0.6 m/s along +x, with the browser's updates arriving every 5th step.
    for i in range(1, 301):
        if i % 5 == 0:
            agent.set_position(1.0 + 0.6 * i * DT, 2.0)
        agent.step(DT, rng)
    assert agent.position == pytest.approx((1.0 + 0.6 * 3.0, 2.0))
    assert agent.velocity == pytest.approx((0.6, 0.0), abs=0.05)
    assert agent.conservative_radius(2.0) == pytest.approx(0.3 + 1.2, abs=0.1)
    agent.release()
    agent.step(DT, rng)
    assert agent.velocity == (0.0, 0.0) and agent.position == pytest.approx((2.8, 2.0))


def test_conservative_radius_grows_with_speed() -> None:
    slow = PedestrianAgent("s", SQUARE, speed=0.5, mode="loop", radius=0.3)
    fast = PedestrianAgent("f", SQUARE, speed=1.5, mode="loop", radius=0.3)
    assert slow.conservative_radius(2.0) == pytest.approx(0.3 + 1.0)
    assert fast.conservative_radius(2.0) == pytest.approx(0.3 + 3.0)
    assert slow.conservative_radius(0.0) == pytest.approx(0.3)
    crowd = PedestrianCrowd(np.random.default_rng(0))
    crowd.add(slow)
    crowd.add(fast)
    assert crowd.conservative_radii(2.0) == pytest.approx([1.3, 3.3])


def test_route_walker_moved_off_route_walks_back() -> None:
    agent = PedestrianAgent("w", ((0.0, 0.0), (10.0, 0.0)), speed=1.0, mode="bounce")
    walk(agent, 200)
    agent.move(5.0, 3.0)
    assert agent.position == (5.0, 3.0)
    xy = walk(agent, 400)
    step = np.hypot(*np.diff(xy, axis=0).T)
    assert np.allclose(step, DT)  # no jump back onto the route
    # Straight down to (5, 0), then on along the route in the direction it was walking.
    assert xy[300] == pytest.approx((5.0, 0.0), abs=1e-9)
    assert xy[-1] == pytest.approx((6.0, 0.0), abs=1e-9)


def test_crowd_add_remove_move_hold() -> None:
    crowd = PedestrianCrowd.from_specs(crowd_specs(), np.random.default_rng(0))
    assert crowd.names == ("walker", "r1", "r2", "nurse")
    assert crowd.positions().shape == (4, 2) and crowd.velocities().shape == (4, 2)
    assert crowd.radii() == pytest.approx([0.3, 0.3, 0.3, 0.25])
    with pytest.raises(ValueError):
        crowd.add(Pedestrian("r1", ((0.0, 0.0),)))
    crowd.remove("r2")
    with pytest.raises(KeyError):
        crowd.remove("r2")
    assert "r2" not in crowd and len(crowd) == 3
    crowd.move("nurse", 0.5, 0.5)
    assert crowd["nurse"].position == (0.5, 0.5)
    crowd.hold("walker")
    crowd.set_position("walker", 2.0, 2.0)
    crowd.step(DT)
    assert crowd["walker"].position == (2.0, 2.0) and crowd["walker"].held
    crowd.release("walker")
    assert not crowd["walker"].held
    crowd.add(Pedestrian("late", ((1.0, 1.0),), mode="manual"))
    assert crowd.names[-1] == "late"
    empty = PedestrianCrowd(np.random.default_rng(0))
    assert empty.positions().shape == (0, 2) and empty.conservative_radii(1.0).shape == (0,)


def test_invalid_specs_fail_clearly() -> None:
    with pytest.raises(ValueError, match="mode"):
        PedestrianAgent("x", SQUARE, mode="fly")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="route"):
        PedestrianAgent("x", ())

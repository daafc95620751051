"""The live server never loses its simulation (issue 10, live cases 1-5), driven without a
browser: a LiveApp on port 0 and a raw websocket client that connects as a browser does, so
that time runs, and that can send what no GUI would (NaN, 1e9, a = 0).

Oracles: the sim time read from the simulation itself (it must keep advancing), the
notifications as the client decodes them off the wire, and the session log replayed by
`Replayer` in a fresh simulation (it must reach the hash the live run recorded)."""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Iterator
from dataclasses import replace
from functools import partial
from pathlib import Path

import pytest
from live_helpers import running_sim
from ws_client import RawClient, settle, wait_for, watched_app

from medagv_viz.app import LiveApp
from medagv_viz.sessions import Replayer, load_session
from medagv_viz.simulation import (
    AddObstacle,
    Event,
    Refused,
    SetGoal,
    SetPlanner,
    Simulation,
)
from medagv_viz.ward import bundled_maps_dir

MAPS = bundled_maps_dir()


def sim_time(app: LiveApp) -> float:
    sim = app.simulation
    assert sim is not None
    with sim.lock:
        return sim.time


def time_advances(app: LiveApp, seconds: float = 1.5) -> bool:
    """Whether sim time moves on within `seconds` of wall time (playing, a client connected)."""
    t0 = sim_time(app)
    return wait_for(lambda: sim_time(app) > t0 + 0.1, seconds)


def notes(client: RawClient, text: str, color: str = "red") -> list[dict]:
    return [
        n["props"]
        for n in client.notifications
        if n["props"]["color"] == color and text in n["props"]["title"] + n["props"]["body"]
    ]


def path_point(app: LiveApp, fraction: float) -> tuple[float, float]:
    points = running_sim(app).result.points
    x, y = points[int(len(points) * fraction)]
    return float(x), float(y)


@pytest.fixture
def live(tmp_path: Path) -> Iterator[tuple[LiveApp, RawClient]]:
    """A playing app on the paper map with one websocket client connected."""
    with watched_app(tmp_path) as live:
        yield live


def events_of(app: LiveApp) -> list[Event]:
    events: list[Event] = []
    assert app.simulation is not None
    app.simulation.subscribe(events.append)
    return events


# ---------------------------------------------------------------------- fault containment


def test_a_failing_edit_is_logged_notified_once_and_the_sim_steps_on(
    live: tuple[LiveApp, RawClient],
    monkeypatch: pytest.MonkeyPatch,
    caplog: pytest.LogCaptureFixture,
) -> None:
    app, client = live
    original = Simulation._apply

    def failing(self: Simulation, edit: object) -> None:
        if isinstance(edit, AddObstacle):
            raise RuntimeError("injected fault")
        original(self, edit)  # type: ignore[arg-type]

    monkeypatch.setattr(Simulation, "_apply", failing)
    events = events_of(app)
    assert time_advances(app)
    with caplog.at_level(logging.ERROR):
        assert app.submit(AddObstacle(*path_point(app, 0.6), 1.0))
        assert wait_for(lambda: notes(client, "injected fault"))
    assert len(notes(client, "injected fault")) == 1
    assert any(isinstance(e, Refused) and "injected fault" in e.reason for e in events)
    logged = [r for r in caplog.records if r.exc_info and "injected fault" in str(r.exc_info[1])]
    assert logged, "the traceback went to the log"
    assert app.alive and time_advances(app)
    assert app.simulation is not None and not app.simulation.user_obstacles


def test_a_failing_step_is_contained_and_shown_once(
    live: tuple[LiveApp, RawClient], monkeypatch: pytest.MonkeyPatch
) -> None:
    app, client = live
    original = Simulation.step
    failures = [0]

    def flaky(self: Simulation) -> None:
        if failures[0] < 5:  # five ticks in a row fail, then the world steps again
            failures[0] += 1
            raise ZeroDivisionError("injected step fault")
        original(self)

    monkeypatch.setattr(Simulation, "step", flaky)
    assert wait_for(lambda: failures[0] == 5)
    assert app.alive and time_advances(app)
    assert app.faults.count >= 5
    assert len(notes(client, "injected step fault")) == 1  # once, not once per tick


# ---------------------------------------------------------------------- apply-time validation


def test_obstacle_and_goal_on_one_point_in_one_tick(live: tuple[LiveApp, RawClient]) -> None:
    """Case 3: each edit is valid alone; applied in turn, the goal lands in the obstacle."""
    app, client = live
    app.run_in_sim_thread(app.toggle_play)
    settle(app)
    assert not app.playing
    x, y = path_point(app, 0.7)
    events = events_of(app)
    sim = app.simulation
    assert sim is not None
    goal = sim.goal

    def both() -> None:  # as two browsers' clicks handled in one tick
        assert app.submit(AddObstacle(x, y, 1.5))
        assert app.submit(SetGoal(x, y))

    app.run_in_sim_thread(both)
    settle(app)
    refused = [e for e in events if isinstance(e, Refused)]
    assert [type(e.edit) for e in refused] == [SetGoal]
    assert "inside an obstacle" in refused[0].reason
    assert sim.goal == goal and len(sim.user_obstacles) == 1
    assert wait_for(lambda: notes(client, "inside an obstacle"))
    app.run_in_sim_thread(app.toggle_play)
    assert app.alive and time_advances(app)


def test_a_hostile_planner_edit_is_refused_when_applied(live: tuple[LiveApp, RawClient]) -> None:
    """An edit that skipped every check (a session log, a script): the world refuses it."""
    app, client = live
    sim = app.simulation
    assert sim is not None
    model = sim.model
    events = events_of(app)
    for bad in ((0.0, 1.0, 0.0, 0.0), (math.nan, 1, 1, 1), (1, -1, 0, 0), (1, 1e300, 0, 0)):
        edit = SetPlanner("improved")
        object.__setattr__(edit, "weights", bad)  # as if built without its own checks
        assert app.submit(edit)
    settle(app)
    refused = [e for e in events if isinstance(e, Refused)]
    assert len(refused) == 4 and sim.model == model
    assert wait_for(lambda: len(notes(client, "Edit refused")) >= 4)
    assert app.alive and time_advances(app)


# ---------------------------------------------------------------------- values from the browser


def test_weight_a_zero_then_apply_is_refused_and_the_panel_shows_the_value_in_use(
    live: tuple[LiveApp, RawClient],
) -> None:
    """Case 2, sent as a browser sends it: type 0 into a, press Apply."""
    app, client = live
    sim = app.simulation
    assert sim is not None
    in_use = sim.model.a
    box = app.panel.weights[0]
    for bad in (0.0, -1.0, math.nan, 1e300):
        client.set_gui_value(box, bad)
        assert wait_for(
            partial(lambda b: box.value == b or (math.isnan(b) and math.isnan(box.value)), bad)
        )
        before = len(notes(client, "Planner settings refused"))
        client.send(
            {
                "type": "GuiUpdateMessage",
                "uuid": app.panel.apply_planner._impl.uuid,
                "updates": {"value": True},
            }
        )
        assert wait_for(
            partial(lambda n: len(notes(client, "Planner settings refused")) > n, before)
        )
        assert wait_for(lambda: box.value == in_use), "the box shows the a in use"
    settle(app)
    assert sim.model.a == in_use
    assert app.alive and time_advances(app)


def test_speed_nan_or_huge_from_a_websocket_client_is_clamped(
    live: tuple[LiveApp, RawClient],
) -> None:
    """Case 5: the slider's limits are advice; the server keeps the speed a real number."""
    app, client = live
    speed = app.panel.speed
    for bad, used in ((math.nan, 1.0), (1e9, speed.max), (-5.0, speed.min), (math.inf, speed.max)):
        before = len(notes(client, "value refused"))
        client.set_gui_value(speed, bad)
        assert wait_for(partial(lambda n: len(notes(client, "value refused")) > n, before))
        assert wait_for(partial(lambda u: speed.value == u, used))
        assert app.speed() == used
        assert app.alive and time_advances(app)
    radius = app.panel.radius
    client.set_gui_value(radius, 1e9)
    assert wait_for(lambda: radius.value == radius.max) and app.radius() == radius.max


# ------------------------------------------------------------ case 1: Record after an edit


def test_record_after_an_obstacle_and_take_over_a_replay_after_an_edit(
    live: tuple[LiveApp, RawClient], tmp_path: Path
) -> None:
    app, client = live
    assert app.submit(AddObstacle(*path_point(app, 0.6), 1.0))
    settle(app)
    assert app.simulation is not None and app.simulation.user_obstacles
    app.run_in_sim_thread(app.toggle_recording)
    settle(app)
    assert app.recording is not None, "Record started after an obstacle"
    assert time_advances(app)
    app.run_in_sim_thread(app.toggle_recording)
    settle(app)
    assert app.recording is None and app.alive
    (log,) = tmp_path.glob("*.jsonl")
    session = load_session(log)
    assert session.edits and isinstance(session.edits[0][2], AddObstacle)
    assert session.end_outcome is not None
    recorded = session.end_outcome["trajectory_sha256"]
    assert Replayer(session).run().trajectory_sha256 == recorded

    # --replay that log, edit it at once: the take-over branches a new recording
    replay = LiveApp(app.ward, port=0, config=session.config, replay=session, record_dir=tmp_path)
    replay.start()
    second = None
    try:
        assert replay.ready.wait(120)
        second = RawClient(replay.port)
        assert wait_for(lambda: len(replay.server.get_clients()) == 1)
        settle(replay)
        assert replay.submit(AddObstacle(*path_point(replay, 0.8), 0.8))
        settle(replay)
        assert replay.replayer is None and replay.recording is not None
        assert time_advances(replay)
        replay.run_in_sim_thread(replay.toggle_recording)
        settle(replay)
        assert replay.recording is None and replay.alive
    finally:
        if second is not None:
            second.close()
        replay.stop()
    (branch,) = [p for p in tmp_path.glob("*.jsonl") if p != log]
    branched = load_session(branch)
    assert branched.parent == str(log)
    assert branched.end_outcome is not None
    sha = branched.end_outcome["trajectory_sha256"]
    assert Replayer(branched).run().trajectory_sha256 == sha
    assert replace(branched.config) == session.config


# ------------------------------------------------------------ an edit queued at Reset


def test_an_edit_queued_before_reset_is_refused_and_one_after_meets_the_new_world(
    live: tuple[LiveApp, RawClient],
) -> None:
    """Reset replaces the world: an edit already queued for the old one is refused (an event
    and a notification), not dropped; one made after the Reset is judged by the new world."""
    app, client = live
    app.run_in_sim_thread(app.toggle_play)
    settle(app)
    events = events_of(app)  # the old world's events
    old = app.simulation
    before = path_point(app, 0.5)

    def edit_then_reset() -> None:  # the edit reaches the old world's queue, then Reset
        assert app.submit(AddObstacle(*before, 1.0))
        app.reset()

    app.run_in_sim_thread(edit_then_reset)
    settle(app)
    (refused,) = [e for e in events if isinstance(e, Refused)]
    assert isinstance(refused.edit, AddObstacle) and "reset" in refused.reason
    assert wait_for(lambda: notes(client, "was reset before this edit"))
    assert app.simulation is not old and not running_sim(app).user_obstacles

    gate = threading.Event()

    def hold() -> None:  # hold the sim thread: both queue up
        gate.wait(20.0)

    app.run_in_sim_thread(hold)
    app.run_in_sim_thread(app.reset)
    assert app.submit(AddObstacle(*before, 1.0))  # from another thread: after the Reset
    gate.set()
    settle(app)
    assert app.simulation is not None and len(app.simulation.user_obstacles) == 1
    app.run_in_sim_thread(app.toggle_play)
    assert app.alive and time_advances(app)

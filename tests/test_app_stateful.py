"""Random sequences of user actions on the live app's command API (no browser, a raw websocket
client watching so that play advances time): add/remove obstacles, pedestrians and drags, goal
moves, planner changes (valid and invalid), play/pause/step/reset, Record start/stop. After every
action the simulation thread is alive; playing advances sim time; every finished recording
replays to the hash it recorded."""

from __future__ import annotations

import shutil
import tempfile
import threading
import time
from pathlib import Path

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule
from ws_client import RawClient

from medagv_viz.app import LiveApp
from medagv_viz.sessions import Replayer, load_session
from medagv_viz.simulation import (
    AddObstacle,
    AddPedestrian,
    Edit,
    MovePedestrian,
    ReleasePedestrian,
    RemoveObstacle,
    SetGoal,
    SetPlanner,
    SimConfig,
)
from medagv_viz.ward import load_ward

WARD = load_ward("paper_100")
# Points anywhere on the map and somewhat beyond it (refused with a notification).
coordinate = st.floats(-5.0, 105.0, allow_nan=False)
radius = st.floats(0.2, 6.0)
weight = st.one_of(st.floats(-1.0, 5.0), st.just(0.0), st.just(float("nan")))


def _settle(app: LiveApp) -> None:
    """Two sim-thread ticks: queued commands and edits have been applied."""
    for _ in range(2):
        done = threading.Event()
        app.run_in_sim_thread(done.set)
        assert done.wait(30.0), "the simulation thread stopped answering"


class LiveAppActions(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.directory = Path(tempfile.mkdtemp(prefix="medagv-stateful-"))
        config = SimConfig(seed=0, preset=WARD.planner.preset, planner=WARD.planner)
        self.app = LiveApp(WARD, port=0, config=config, record_dir=self.directory, autoplay=False)
        self.app.start()
        assert self.app.ready.wait(120), "the planner did not get ready"
        self.viewer = RawClient(self.app.port)
        self.people: list[str] = []
        self.finished: set[Path] = set()

    def teardown(self) -> None:
        self.viewer.close()
        self.app.stop()
        for log in self.directory.glob("*.jsonl"):
            self._check_replays(log)
        shutil.rmtree(self.directory, ignore_errors=True)

    def _submit(self, make: type[Edit], *args: object, **kwargs: object) -> None:
        try:
            edit = make(*args, **kwargs)  # type: ignore[call-arg]
        except ValueError:
            return  # an invalid value is refused where the edit is built
        self.app.submit(edit)
        _settle(self.app)

    def _command(self, command: object) -> None:
        self.app.run_in_sim_thread(command)  # type: ignore[arg-type]
        _settle(self.app)

    def _check_replays(self, log: Path) -> None:
        session = load_session(log)
        recorded = (session.end_outcome or {}).get("trajectory_sha256")
        assert recorded is not None, f"{log.name} has no end line"
        assert Replayer(session).run().trajectory_sha256 == recorded

    @rule(x=coordinate, y=coordinate, r=radius)
    def add_obstacle(self, x: float, y: float, r: float) -> None:
        self._submit(AddObstacle, x, y, r)

    @rule(x=coordinate, y=coordinate)
    def remove_obstacle(self, x: float, y: float) -> None:
        self._submit(RemoveObstacle, x, y, 3.0)

    @rule(x=coordinate, y=coordinate)
    def add_pedestrian(self, x: float, y: float) -> None:
        name = f"p{len(self.people)}"
        self._submit(AddPedestrian, x, y, name=name)
        self.people.append(name)  # maybe refused: then moving it is refused too

    @precondition(lambda self: bool(self.people))
    @rule(data=st.data(), x=coordinate, y=coordinate, release=st.booleans())
    def drag_pedestrian(self, data: st.DataObject, x: float, y: float, release: bool) -> None:
        name = data.draw(st.sampled_from(self.people))
        self._submit(MovePedestrian, name, x, y)
        if release:
            self._submit(ReleasePedestrian, name)

    @rule(x=coordinate, y=coordinate)
    def move_goal(self, x: float, y: float) -> None:
        self._submit(SetGoal, x, y)

    @rule(
        preset=st.sampled_from(["improved", "traditional", "astar"]),
        a=weight,
        b=weight,
        c=weight,
        d=weight,
    )
    def change_planner(self, preset: str, a: float, b: float, c: float, d: float) -> None:
        self._submit(SetPlanner, preset, (a, b, c, d))

    @rule()
    def step_once(self) -> None:
        before = self.app.simulation.time if self.app.simulation else 0.0
        self._command(self.app.step_once)
        sim = self.app.simulation
        assert sim is not None
        assert sim.mode == "done" or sim.time > before

    @rule()
    def play_for_a_moment(self) -> None:
        sim = self.app.simulation
        assert sim is not None
        before = sim.time
        self._command(self.app.toggle_play)
        time.sleep(0.4)
        self._command(self.app.toggle_play)
        if self.app.simulation is sim and sim.mode != "done":
            assert sim.time > before, "playing did not advance sim time"

    @rule()
    def reset(self) -> None:
        self._command(self.app.reset)
        self.people.clear()

    @rule()
    def toggle_recording(self) -> None:
        self._command(self.app.toggle_recording)
        if self.app.recording is None:
            for log in set(self.directory.glob("*.jsonl")) - self.finished:
                self._check_replays(log)
                self.finished.add(log)

    @invariant()
    def the_simulation_thread_lives(self) -> None:
        assert self.app.alive
        assert self.app.simulation is not None


LiveAppActions.TestCase.settings = settings(
    max_examples=3, stateful_step_count=25, deadline=None, derandomize=True
)
test_live_app_under_random_actions = LiveAppActions.TestCase

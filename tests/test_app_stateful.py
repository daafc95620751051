"""Random sequences of user actions on the live app's command API (no browser, a raw websocket
client watching so that play advances time): add/remove obstacles, pedestrians and drags, goal
moves, planner changes (valid and invalid), play/pause/step/reset, map switch, Record start/stop,
replaying a finished recording live (as `serve --replay` does) and taking it over with an edit.
After every action the simulation thread is alive; playing advances sim time; every finished
recording replays to the hash it recorded, and a taken-over replay's branch names its parent."""

from __future__ import annotations

import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)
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
from medagv_viz.ward import bundled_maps_dir, load_ward

WARD = load_ward("paper_100")
MAPS = ("paper_100.toml", "hospital_ward.toml")
# Points anywhere on the current map and somewhat beyond it (refused with a notification),
# as fractions of its width and height.
coordinate = st.floats(-0.05, 1.05, allow_nan=False)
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
        self.app = LiveApp(
            WARD,
            port=0,
            config=config,
            maps_dir=bundled_maps_dir(),
            record_dir=self.directory,
            autoplay=False,
        )
        self.app.start()
        assert self.app.ready.wait(120), "the planner did not get ready"
        self.viewer = RawClient(self.app.port)
        self.people: list[str] = []
        self.finished: set[Path] = set()
        self.parents: dict[str, str] = {}  # branch log's stem -> the log it was taken over from

    def teardown(self) -> None:
        self.viewer.close()
        self.app.stop()
        for log in self.directory.glob("*.jsonl"):
            self._check_replays(log)
        shutil.rmtree(self.directory, ignore_errors=True)

    def _submit(self, make: Callable[..., Edit], *args: Any, **kwargs: Any) -> None:
        try:
            edit = make(*args, **kwargs)
        except ValueError:
            return  # an invalid value is refused where the edit is built
        replaying = self.app.replay_session
        self.app.submit(edit)
        _settle(self.app)
        if replaying is not None and not isinstance(edit, ReleasePedestrian):
            # an edit while replaying (refused or not) stops the log and branches a recording
            recording = self.app.recording
            assert self.app.replayer is None and recording is not None
            self.parents[recording.stem.name] = str(replaying.path)

    def _command(self, command: Callable[[], None]) -> None:
        self.app.run_in_sim_thread(command)
        _settle(self.app)

    def _check_replays(self, log: Path) -> None:
        session = load_session(log)
        recorded = (session.end_outcome or {}).get("trajectory_sha256")
        assert recorded is not None, f"{log.name} has no end line"
        assert Replayer(session).run().trajectory_sha256 == recorded
        assert session.parent == self.parents.get(log.name.removesuffix(".jsonl"))

    def _point(self, fx: float, fy: float) -> tuple[float, float]:
        frame = self.app.ward.frame
        return frame.origin[0] + fx * frame.width_m, frame.origin[1] + fy * frame.height_m

    def _finish_logs(self) -> None:
        """Check the recordings that ended since the last look (nothing records now)."""
        if self.app.recording is None:
            for log in set(self.directory.glob("*.jsonl")) - self.finished:
                self._check_replays(log)
                self.finished.add(log)

    @initialize()
    def a_first_recording(self) -> None:
        """A short finished recording, so that replaying one is possible from the start
        (`record_dir` alone starts one with the app)."""
        assert self.app.recording is not None
        self._command(self.app.step_once)
        self._command(self.app.toggle_recording)
        self._finish_logs()
        assert self.finished

    @rule(x=coordinate, y=coordinate, r=radius)
    def add_obstacle(self, x: float, y: float, r: float) -> None:
        self._submit(AddObstacle, *self._point(x, y), r)

    @rule(x=coordinate, y=coordinate)
    def remove_obstacle(self, x: float, y: float) -> None:
        self._submit(RemoveObstacle, *self._point(x, y), 3.0)

    @rule(x=coordinate, y=coordinate)
    def add_pedestrian(self, x: float, y: float) -> None:
        name = f"p{len(self.people)}"
        self._submit(AddPedestrian, *self._point(x, y), name=name)
        self.people.append(name)  # maybe refused: then moving it is refused too

    @precondition(lambda self: bool(self.people))
    @rule(data=st.data(), x=coordinate, y=coordinate, release=st.booleans())
    def drag_pedestrian(self, data: st.DataObject, x: float, y: float, release: bool) -> None:
        name = data.draw(st.sampled_from(self.people))
        self._submit(MovePedestrian, name, *self._point(x, y))
        if release:
            self._submit(ReleasePedestrian, name)

    @rule(x=coordinate, y=coordinate)
    def move_goal(self, x: float, y: float) -> None:
        self._submit(SetGoal, *self._point(x, y))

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
        replayer = self.app.replayer
        replaying = replayer is not None and not replayer.finished
        self._command(self.app.toggle_play)
        time.sleep(0.4)
        if not self.app.playing:
            # Only the end of a replay pauses by itself (once, "Replay finished"); Play then
            # continues live, so press it again and judge that moment.
            assert replaying and replayer is not None and replayer.finished, "play stopped"
            before = sim.time
            self._command(self.app.toggle_play)
            time.sleep(0.4)
        self._command(self.app.toggle_play)
        if self.app.simulation is sim and sim.mode != "done":
            # more than the one step a finished replay used to allow per press of Play
            assert sim.time > before + 1.5 * sim.config.dt, "playing did not advance sim time"

    @rule()
    def reset(self) -> None:
        self._command(self.app.reset)
        self.people.clear()

    @rule()
    def toggle_recording(self) -> None:
        self._command(self.app.toggle_recording)
        self._finish_logs()

    @rule(name=st.sampled_from(MAPS))
    def switch_map(self, name: str) -> None:
        """As choosing a map in the Session folder does (the picker's callback queues this)."""
        self.app.panel.map_picker.value = name  # type: ignore[misc]
        self._command(self.app.switch_map)
        assert self.app.ward.source is not None and self.app.ward.source.name == name
        sim = self.app.simulation
        assert sim is not None and sim.ward.source == self.app.ward.source  # a replay loads its own
        self.people.clear()
        self._finish_logs()

    def _replayable(self) -> list[Path]:
        """Finished recordings of the map on show, oldest first."""
        source = self.app.ward.source
        assert source is not None
        return sorted(
            log for log in self.finished if load_session(log).map_path.resolve() == source.resolve()
        )

    @precondition(lambda self: self.app.replayer is None and bool(self._replayable()))
    @rule(data=st.data())
    def replay_a_recording(self, data: st.DataObject) -> None:
        """`serve --replay LOG` on the map on show: the run restarts from the log."""
        self.replay(data.draw(st.sampled_from(self._replayable())))

    def replay(self, log: Path) -> None:
        session = load_session(log)
        app = self.app

        def replay() -> None:
            app.replay_session = session
            app.config = session.config
            app.reset()

        self._command(replay)
        assert app.replayer is not None and app.replayer.session.path == log
        self.people.clear()
        self._finish_logs()  # the Reset finished any recording in progress

    @precondition(lambda self: self.app.replayer is not None)
    @rule(x=coordinate, y=coordinate)
    def take_over_the_replay(self, x: float, y: float) -> None:
        """Move the goal while replaying: the take-over (checked in `_submit`)."""
        self._submit(SetGoal, *self._point(x, y))

    @invariant()
    def the_simulation_thread_lives(self) -> None:
        assert self.app.alive
        assert self.app.simulation is not None
        assert self.app.faults.count == 0, "an exception escaped into the simulation thread"


LiveAppActions.TestCase.settings = settings(
    max_examples=4, stateful_step_count=50, deadline=None, derandomize=True
)
test_live_app_under_random_actions = LiveAppActions.TestCase


def test_play_after_a_short_replay_continues_live() -> None:
    """Found by Hypothesis: a replay with one step left ends during a press of Play and pauses
    once ("Replay finished"); pressing Play again continues live."""
    machine = LiveAppActions()
    try:
        machine.a_first_recording()
        machine.replay(machine._replayable()[0])
        machine.play_for_a_moment()
        machine.the_simulation_thread_lives()
    finally:
        machine.teardown()

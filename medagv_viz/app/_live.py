"""The live view: one simulation stepped by a background thread, one scene shared by every
browser, and a panel through which anyone connected can steer it.

Callbacks never touch the simulation: edits go through `Simulation.submit` (applied between
steps) and panel commands through a queue that the simulation thread drains each tick. What the
simulation does reaches the view through its event stream, drained on the same thread.
"""

from __future__ import annotations

import queue
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import viser

from medagv_viz.app._panel import LAYERS, WAVEFRONT_HOLD, Panel, build_panel
from medagv_viz.app._recording import Recording
from medagv_viz.app._scene import WardScene
from medagv_viz.paths import PathMetrics, path_metrics
from medagv_viz.planning import warm_up
from medagv_viz.sessions import Replayer, Session, export_commands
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
    MissionDone,
    MovePedestrian,
    NoPath,
    PathFound,
    Refused,
    ReleasePedestrian,
    RemoveObstacle,
    Replanned,
    SetGoal,
    SetPlanner,
    SimConfig,
    Simulation,
)
from medagv_viz.ward import Ward, load_ward

TICK_S = 1.0 / 30.0  # frames per second of the live view (and of its recordings)
REPLAY_S = 3.0  # a wavefront's slow-motion replay (after a paused edit, or on request)
NOTIFY: dict[type, tuple[str, str, str]] = {
    NoPath: ("No path", "The AGV waits; it retries as the world changes.", "red"),
    PathFound: ("Path found", "The AGV drives on.", "green"),
    EStop: ("E-stop", "Someone is within the stop distance: the AGV stops.", "orange"),
    MissionDone: ("Mission done", "The AGV completed its mission.", "green"),
    Discovered: ("Obstacle discovered", "An unknown obstacle was sensed; replanning.", "grape"),
}


class PortBusyError(OSError):
    """The requested port is taken; viser would silently move elsewhere."""


def check_port(host: str, port: int) -> None:
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError:
            raise PortBusyError(
                f"port {port} on {host} is busy (another medagv-viz?); pass --port N"
            ) from None


class LiveApp:
    """Serve a ward live: `LiveApp(ward, ...).start()` then `serve_forever()` or `stop()`."""

    def __init__(
        self,
        ward: Ward,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        config: SimConfig | None = None,
        maps_dir: Path | None = None,
        record_dir: Path | None = None,
        replay: Session | None = None,
        autoplay: bool = True,
    ) -> None:
        check_port(host, port)
        self.ward = ward
        self.config = config or SimConfig()
        self.maps = sorted(maps_dir.glob("*.toml")) if maps_dir and maps_dir.is_dir() else []
        self.record_dir = record_dir or Path("recordings")
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.set_panel_label("medagv-viz")
        self.panel: Panel = build_panel(self.server, self.maps, ward.source, ward.planner)
        self.scene = WardScene(self.server, ward)
        self.simulation: Simulation | None = None
        self.replayer: Replayer | None = None
        self._replay_session = replay
        self.recording: Recording | None = None
        self._record_on_start = record_dir is not None
        self.playing = autoplay
        self._due = 0.0  # simulation steps owed to the wall clock
        if not autoplay:
            self.panel.play.label = "Play"
            self.panel.play.icon = viser.Icon.PLAYER_PLAY
        self._commands: queue.Queue[Callable[[], None]] = queue.Queue()
        self._stop = threading.Event()
        self.ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="medagv-sim", daemon=True)
        self._inbox: list[Event] = []  # the simulation's events, drained by the sim thread
        self._plan: Replanned | None = None  # the latest replan: the path on show
        self._shown_plan: Replanned | None = None
        self._replans = 0
        self._circles_changed = True
        self._plot: list[tuple[float, float, float]] = []
        self._last_metrics = 0.0
        self._metrics_of: object = None
        self._metrics: PathMetrics | None = None
        self.frame_ms: list[float] = []
        self.click_to_path_ms: list[float] = []  # server side: click received -> path sent
        self._clicked_at: float | None = None
        self._wire()

    # ------------------------------------------------------------------ lifecycle

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.port}"

    def start(self) -> None:
        self._thread.start()

    def serve_forever(self) -> None:
        try:
            while not self._stop.wait(1.0):
                pass
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)
        if self.recording is not None and self.simulation is not None:
            self._finish_recording()
        self.server.stop()

    def run_in_sim_thread(self, command: Callable[[], None]) -> None:
        self._commands.put(command)

    # ------------------------------------------------------------------ the simulation thread

    def _run(self) -> None:
        self.panel.status.content = (
            "**Preparing the planner** (compiling once, ~15 s on the first start; the page "
            "stays live meanwhile)..."
        )
        print(
            "medagv-viz: preparing the planner (first start compiles it, ~15 s)...",
            file=sys.stderr,
            flush=True,
        )
        warm_up()
        self._new_simulation()
        self.ready.set()
        next_tick = time.perf_counter()
        while not self._stop.is_set():
            while True:
                try:
                    self._commands.get_nowait()()
                except queue.Empty:
                    break
            if self.playing:
                self._due += self.panel.speed.value * TICK_S / self.config.dt
                while self._due >= 1.0 and self.playing:
                    self._due -= 1.0
                    self._advance()
            else:
                assert self.simulation is not None
                self.simulation.apply_pending()
                self._drain_events()
            self._render()
            next_tick += TICK_S
            delay = next_tick - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                next_tick = time.perf_counter()

    def _new_simulation(self) -> None:
        if self.recording is not None:
            self._finish_recording()
        self._inbox = []
        self._plan = self._shown_plan = None
        self._replans = 0
        self._circles_changed = True
        self._plot = []
        if self._replay_session is not None:
            self.replayer = Replayer(self._replay_session, [self._inbox.append])
            self.simulation = self.replayer.simulation
        else:
            self.replayer = None
            self.simulation = Simulation(self.ward, self.config, [self._inbox.append])
        self._drain_events()
        self.panel.status.content = self._status_text()
        if self._record_on_start:
            self._record_on_start = False
            self._start_recording()

    def _advance(self) -> None:
        sim = self.simulation
        assert sim is not None
        if self.replayer is not None:
            self.replayer.step()
        else:
            sim.step()
        self._drain_events()
        if self.replayer is not None and self.replayer.finished:
            self.playing = False
            self.panel.play.label = "Play"
            self._notify("Replay finished", "Press Play to continue live; edits branch off.")

    def _drain_events(self) -> None:
        """Show what the simulation published since the last drain (on the sim thread)."""
        events, self._inbox[:] = list(self._inbox), []
        for event in events:
            match event:
                case Replanned():
                    self._plan = event
                    self._replans += 1
                    self._show_wavefront(event)
                    self._plot.append((event.time, event.ms, self._heading_change()))
                case EditApplied(edit=AddObstacle() | RemoveObstacle()):
                    self._circles_changed = True
                case Refused(reason=reason):
                    self._notify("Edit refused", reason, "red")
                case Arrived(place=place):
                    self._notify("Stop reached", f"Reached {place}.", "blue")
                case _ if type(event) in NOTIFY:
                    if isinstance(event, Discovered):
                        self._circles_changed = True
                    self._notify(*NOTIFY[type(event)])

    def _show_wavefront(self, event: Replanned) -> None:
        """Draw a replan's wavefront (an empty one keeps the last); replay a paused edit's."""
        wavefront = event.wavefront
        if len(wavefront) == 0:
            return
        path = event.result.cells if event.reachable else None
        replay = REPLAY_S if not self.playing and event.reason == "edit" else 0.0
        self.scene.set_wavefront(wavefront.cells, wavefront.raised, path, replay=replay)

    def _path_metrics(self) -> PathMetrics | None:
        """Metrics of the path on show, computed once per path."""
        sim = self.simulation
        smoothed = self._plan.smoothed if self._plan is not None else None
        if sim is None or smoothed is None or len(smoothed.xy) < 2:
            return None
        if self._metrics_of is not smoothed:
            self._metrics_of = smoothed
            self._metrics = path_metrics(smoothed.xy, sim.field, yaw=smoothed.yaw)
        return self._metrics

    def _heading_change(self) -> float:
        metrics = self._path_metrics()
        return metrics.heading_change_deg if metrics is not None else 0.0

    def _notify(self, title: str, body: str, color: str = "blue") -> None:
        for client in self.server.get_clients().values():
            client.add_notification(title, body, auto_close_seconds=4.0, color=color)

    # ------------------------------------------------------------------ drawing

    def _render(self) -> None:
        sim = self.simulation
        assert sim is not None
        t0 = time.perf_counter()
        with self.server.atomic():
            self.scene.set_agv(sim.agv.x, sim.agv.y, sim.agv.yaw)
            crowd = sim.crowd
            tracked = sim.tracked_radii()
            self.scene.set_pedestrians(
                crowd.positions(),
                crowd.radii(),
                np.array([tracked.get(n, 0.0) for n in crowd.names]),
            )
            if self._circles_changed:
                self._circles_changed = False
                self.scene.set_circles("static", list(sim.user_obstacles.values()))
                self.scene.set_circles("discovered", list(sim.discovered))
            plan = self._plan
            if plan is not None and plan is not self._shown_plan:
                self._shown_plan = plan
                if self._clicked_at is not None:
                    self.click_to_path_ms.append((time.perf_counter() - self._clicked_at) * 1e3)
                    self._clicked_at = None
                raw = plan.result.points
                smooth = plan.smoothed.xy if plan.smoothed is not None else raw
                self.scene.set_paths(raw, smooth)
                self._goal_gizmo.position = (*plan.goal, 0.05)
                if self.panel.layers["Threat heat map"].value:
                    self.scene.set_threat(sim.field.threat)
            self.scene.tick()
        if self.recording is not None:
            self.recording.frame(TICK_S)
        self.frame_ms.append((time.perf_counter() - t0) * 1e3)
        del self.frame_ms[:-2000]
        now = time.perf_counter()
        if now - self._last_metrics > 0.25:
            self._last_metrics = now
            self.panel.metrics.content = self._metrics_text()
            if self._plot:
                data = np.asarray(self._plot[-300:]).T
                self.panel.plot.data = (data[0], data[1], data[2])

    def _status_text(self) -> str:
        mode = "replaying " + self._replay_session.path.name if self.replayer else "live"
        name = self.ward.source.name if self.ward.source else self.ward.name
        return f"**{name}** ({mode}). Click the floor to use the tool; drag people and the goal."

    def _metrics_text(self) -> str:
        sim = self.simulation
        assert sim is not None
        plan = self._plan
        m = self._path_metrics()
        length, heading, threat = (
            (m.length_m, m.heading_change_deg, m.threat_exposure) if m else (0.0, 0.0, 0.0)
        )
        lines = [
            f"Sim time: {sim.time:.1f} s",
            f"AGV state: {sim.mode}",
            f"Obstacles: {len(sim.removable_obstacles()) + len(sim.discovered)}",
            f"Pedestrians: {len(sim.crowd)}",
            f"Replans: {self._replans}",
            f"Last replan: {plan.ms if plan else 0.0:.2f} ms, {plan.expanded if plan else 0} "
            "expansions",
            f"Path length: {length:.2f} m"
            + ("" if plan is None or plan.reachable else " (no path)"),
            f"Heading change: {heading:.0f} deg",
            f"Threat exposure: {threat:.2f}",
        ]
        if self.recording is not None:
            lines.append(f"Recording: {self.recording.stem.name}")
        return "  \n".join(lines)

    # ------------------------------------------------------------------ interactions

    def _wire(self) -> None:
        panel, server = self.panel, self.server
        self._wire_scene_only()

        @server.scene.on_click()
        def _(event: viser.ScenePointerEvent) -> None:
            point = self.scene.floor_point(event.ray_origin, event.ray_direction)
            if point is None:
                self._notify_client(event.client, "Outside the map", "Click on the floor.")
                return
            x, y = point
            self._clicked_at = time.perf_counter()
            if self.scene.pick_pedestrian(x, y) is not None:
                return  # a click on a person is the start of a drag, not an edit
            tool = panel.tool.value
            edit: Edit
            if tool == "Add obstacle":
                edit = AddObstacle(x, y, float(panel.radius.value))
            elif tool == "Remove obstacle":
                edit = RemoveObstacle(x, y, reach=max(1.0, float(panel.radius.value)))
            elif tool == "Add pedestrian":
                edit = AddPedestrian(x, y, mode="manual")
            else:
                edit = SetGoal(x, y)
            self.submit(edit, event.client)

        @panel.play.on_click
        def _(_event: object) -> None:
            self.run_in_sim_thread(self._toggle_play)

        @panel.step.on_click
        def _(_event: object) -> None:
            self.run_in_sim_thread(self._step_once)

        @panel.reset.on_click
        def _(_event: object) -> None:
            self.run_in_sim_thread(self._new_simulation)

        @panel.apply_planner.on_click
        def _(event: viser.GuiEvent) -> None:
            weights = tuple(float(w.value) for w in panel.weights)
            try:
                edit = SetPlanner(panel.preset.value, weights, panel.threat.value, panel.turn.value)
            except EditRefused as exc:
                self._notify_client(event.client, "Refused", str(exc))
                return
            self.submit(edit, event.client)

        for label, checkbox in panel.layers.items():
            checkbox.on_update(self._layer_toggle(label))

        @panel.replay_wavefront.on_click
        def _(_event: object) -> None:
            self.run_in_sim_thread(self._replay_last_wavefront)

        @panel.wavefront_hold.on_update
        def _(_event: object) -> None:
            self.scene.wavefront.hold = WAVEFRONT_HOLD[panel.wavefront_hold.value]

        @panel.map_picker.on_update
        def _(_event: object) -> None:
            self.run_in_sim_thread(self._switch_map)

        @panel.record.on_click
        def _(_event: object) -> None:
            self.run_in_sim_thread(self._toggle_recording)

    def submit(
        self, edit: Edit, client: viser.ClientHandle | None = None, quiet: bool = False
    ) -> bool:
        """Hand an edit to the simulation; a refusal becomes a notification."""
        sim = self.simulation
        if sim is None:
            return False
        if self.replayer is not None and not isinstance(edit, ReleasePedestrian):
            self.run_in_sim_thread(self._take_over)
        try:
            sim.submit(edit)
            return True
        except EditRefused as exc:
            if not quiet:
                if client is not None:
                    self._notify_client(client, "Edit refused", str(exc))
                else:
                    self._notify("Edit refused", str(exc), "red")
            return False

    def _notify_client(self, client: viser.ClientHandle, title: str, body: str) -> None:
        client.add_notification(title, body, auto_close_seconds=4.0, color="red")

    def _layer_toggle(self, label: str) -> Callable[[object], None]:
        def toggle(_event: object) -> None:
            visible = bool(self.panel.layers[label].value)
            self.scene.layers[LAYERS[label]].visible = visible
            if label == "Threat heat map" and visible and self.simulation is not None:
                self.scene.set_threat(self.simulation.field.threat)

        return toggle

    def _toggle_play(self) -> None:
        self.playing = not self.playing
        self.panel.play.label = "Pause" if self.playing else "Play"
        self.panel.play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY

    def _step_once(self) -> None:
        if self.playing:
            self._toggle_play()
        self._advance()

    def _replay_last_wavefront(self) -> None:
        self.scene.replay_wavefront(REPLAY_S)

    def _take_over(self) -> None:
        """The user edits a replay: stop feeding the log and branch a new recording."""
        replayer = self.replayer
        if replayer is None or self.simulation is None:
            return
        replayer.take_over()
        self.replayer = None
        session = self._replay_session
        self._replay_session = None
        self.recording = Recording(
            self.server, session.path.parent, self.simulation, branch_of=session
        )
        self.panel.recording_status.content = f"Branched into **{self.recording.stem.name}**"
        self.panel.status.content = self._status_text()
        self._notify("Took over", f"Your edits branch into {self.recording.stem.name}.jsonl")

    def _switch_map(self) -> None:
        chosen = next((p for p in self.maps if p.name == self.panel.map_picker.value), None)
        if chosen is None or chosen == self.ward.source:
            return
        try:
            ward = load_ward(chosen)
        except ValueError as exc:
            self._notify("Cannot open map", str(exc), "red")
            return
        if self.recording is not None:
            self._finish_recording()
        self.ward = ward
        self.config = replace(self.config, planner=None)
        self._replay_session = None
        self.server.scene.reset()
        self.scene = WardScene(self.server, ward)
        self._wire_scene_only()
        for client in self.server.get_clients().values():
            self.scene.reset_camera(client)
        self._new_simulation()

    def _wire_scene_only(self) -> None:
        """Re-attach what lives in the scene after a map switch cleared it."""
        self._goal_gizmo = self.server.scene.add_transform_controls(
            "/goal_gizmo",
            scale=max(self.ward.frame.width_m, self.ward.frame.height_m) / 25,
            active_axes=(True, True, False),
            disable_rotations=True,
            depth_test=False,
            position=(*self.ward.places.get("goal", (0.0, 0.0)), 0.05),
        )

        @self._goal_gizmo.on_update
        def _(event: viser.TransformControlsEvent) -> None:
            if event.phase != "end":
                return
            x, y = float(self._goal_gizmo.position[0]), float(self._goal_gizmo.position[1])
            self.submit(SetGoal(x, y))

        @self.scene.on_pedestrian_drag
        def _(index: int, x: float, y: float, phase: str) -> None:
            sim = self.simulation
            if sim is None or index >= len(sim.crowd.names):
                return
            name = sim.crowd.names[index]
            self.submit(MovePedestrian(name, x, y), quiet=True)
            if phase == "end":
                self.submit(ReleasePedestrian(name), quiet=True)

    def _toggle_recording(self) -> None:
        if self.recording is None:
            self._start_recording()
        else:
            self._finish_recording()

    def _start_recording(self) -> None:
        assert self.simulation is not None
        if self.ward.source is None:
            self._notify("Cannot record", "Only maps loaded from a file can be recorded.", "red")
            return
        self.recording = Recording(self.server, self.record_dir, self.simulation)
        self.panel.record.label = "Stop recording"
        self.panel.recording_status.content = f"Recording **{self.recording.stem.name}**"

    def _finish_recording(self) -> None:
        assert self.recording is not None and self.simulation is not None
        paths = self.recording.finish(self.simulation.outcome())
        self.recording = None
        self.panel.record.label = "Record"
        names = ", ".join(p.name for p in paths)
        commands = export_commands(paths[0])
        self.panel.recording_status.content = f"Saved {names} in {paths[0].parent}. " + (
            "Export (Foxglove MCAP, video, ROS 2 bag): " + "; ".join(f"`{c}`" for c in commands)
        )
        self._notify("Recording saved", f"{names} in {paths[0].parent}. Export: {commands[0]}")
        print(f"medagv-viz: recorded {', '.join(map(str, paths))}", file=sys.stderr)

    def frame_stats(self) -> dict[str, float]:
        ms = np.asarray(self.frame_ms) if self.frame_ms else np.zeros(1)
        return {"p50_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99))}

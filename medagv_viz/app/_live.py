"""The live view: one simulation stepped by a background thread, one scene shared by every
browser, and a panel through which anyone connected can steer it.

Callbacks never touch the simulation: edits go through `Simulation.submit` (validated and
applied between steps, on the simulation thread) and panel commands, clicks and drags through a
queue that the simulation thread drains each tick. What the simulation does reaches the view
through its event stream, drained on the same thread. Every piece of that thread's work is
guarded (`Faults`): an exception is logged, shown once in every browser, and the loop goes on.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import viser

from medagv_viz.app._controller import Controller
from medagv_viz.app._draw import (
    clear_paths,
    draw_circles,
    draw_moving,
    draw_plan,
    leaves_no_path,
    show_wavefront,
)
from medagv_viz.app._guard import Faults, accept_only_values, guard_choice, guard_slider
from medagv_viz.app._legend import CanvasLegend
from medagv_viz.app._panel import WAVEFRONT_HOLD, Panel, build_panel
from medagv_viz.app._planner_panel import PlannerPanel
from medagv_viz.app._port import check_port
from medagv_viz.app._recording import Recording
from medagv_viz.app._scene import WardScene, frame_box
from medagv_viz.app._sessions import SessionControl
from medagv_viz.app._tools import EditTools
from medagv_viz.app._views import ClientViews
from medagv_viz.paths import PathMetrics, path_metrics
from medagv_viz.planning import warm_up
from medagv_viz.sessions import Replayer, Session, foxglove_server
from medagv_viz.simulation import (
    AddObstacle,
    Arrived,
    Discovered,
    Edit,
    EditApplied,
    EStop,
    Event,
    MissionDone,
    NoPath,
    PathFound,
    Refused,
    RemoveObstacle,
    Replanned,
    SetPlanner,
    SimConfig,
    Simulation,
)
from medagv_viz.ward import Ward, load_ward

NotificationColor = Literal["red", "green", "orange", "blue", "grape"]
TICK_S = 1.0 / 30.0  # frames per second of the live view (and of its recordings)
REPLAY_S = 3.0  # a wavefront's slow-motion replay (after a paused edit, or on request)
RESET_REFUSAL = "the world was reset before this edit was applied; make it again"
NOTIFY: dict[type, tuple[str, str, NotificationColor]] = {
    NoPath: ("No path", "The AGV waits; it retries as the world changes.", "red"),
    PathFound: ("Path found", "The AGV drives on.", "green"),
    EStop: ("E-stop", "Someone is within the stop distance: the AGV stops.", "orange"),
    MissionDone: ("Mission done", "The AGV completed its mission.", "green"),
    Discovered: ("Obstacle discovered", "An unknown obstacle was sensed; replanning.", "grape"),
}


class FrameTime(NamedTuple):
    """One frame of the simulation thread: a tick (or, between ticks, the edits that just
    came), then drawing; `plan_ms` is the planner's time if the frame drew a new plan."""

    tick_ms: float
    draw_ms: float
    plan_ms: float | None
    ticked: bool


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
        wait_for_browser: bool = True,
        record_on_start: bool | None = None,
        foxglove_port: int | None = None,
    ) -> None:
        """`record_dir` alone also starts a recording at once (`record_on_start` None);
        `foxglove_port` also serves the run to Foxglove (a WebSocket server on `host`).
        `wait_for_browser` keeps the clock at 0 until a browser connects (unless Foxglove
        serves the run), so a page opened later does not find minutes gone."""
        check_port(host, port)
        self.foxglove = foxglove_server(foxglove_port, host) if foxglove_port is not None else None
        self.ward = ward
        self.config = config or SimConfig(focused_repairs=True)
        self.maps = sorted(maps_dir.glob("*.toml")) if maps_dir and maps_dir.is_dir() else []
        self.record_dir = record_dir or Path("recordings")
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.set_panel_label("medagv-viz")
        self.panel: Panel = build_panel(
            self.server, self.maps, ward.source, ward.planner, self.config.pedestrians or ward.crowd
        )
        panel = self.panel
        self.planner_panel = PlannerPanel(
            panel.preset, panel.weights, panel.threat, panel.turn, panel.apply_planner
        )
        self.legend = CanvasLegend(self.server, ward.frame)
        self.scene = self._scene_for(ward)
        self.simulation: Simulation | None = None
        self.replayer: Replayer | None = None
        self.replay_session = replay
        self.sessions = SessionControl(
            self, record_dir is not None if record_on_start is None else record_on_start
        )
        self.controller = Controller(self)
        self.playing = autoplay
        # Hold the clock until a browser watches (a Foxglove viewer may watch instead).
        self.wait_for_browser = wait_for_browser and foxglove_port is None
        self._due = 0.0  # simulation steps owed to the wall clock
        if not autoplay:
            self.panel.play.label = "Play"
            self.panel.play.icon = viser.Icon.PLAYER_PLAY
        self.faults = Faults(self.notify)
        # Every value a browser can set is checked here (the GUI's limits are advice); the
        # readers below are what the app uses, always in range. Planner weights are checked
        # when Apply is pressed (PlannerPanel.edit); checkboxes are booleans whatever arrives.
        refuse = self._refused
        accept_only_values(self.server)
        self.speed = guard_slider(panel.speed, panel.speed.min, panel.speed.max, refuse)
        self.radius = guard_slider(panel.radius, panel.radius.min, panel.radius.max, refuse)
        self.crowd_choice = guard_choice(panel.pedestrians, refuse)
        self.hold_choice = guard_choice(panel.wavefront_hold, refuse)
        self.map_choice = guard_choice(panel.map_picker, refuse)
        for planner_choice in (panel.preset, panel.threat, panel.turn):
            guard_choice(planner_choice, refuse)  # the Planner panel reads them at Apply
        self._commands: queue.Queue[Callable[[], None]] = queue.Queue()
        self._wake = threading.Event()  # a command came: do it now, between ticks
        self._stop = threading.Event()
        self.ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="medagv-sim", daemon=True)
        self._inbox: list[Event] = []  # the simulation's events, drained by the sim thread
        self._plan: Replanned | None = None  # the latest replan: the path on show
        self._shown_plan: Replanned | None = None
        self._path_stale = False  # the plan on show no longer leads from the AGV: draw none
        self._replans = 0
        self._circles_changed = True
        # What a new plan changed besides its path, drawn the frame after it (`_draw_after`)
        self._wave_due: tuple[Replanned, float] | None = None  # a wavefront and its replay
        self._threat_due = False  # the heat map and the legend's top
        self._after_waited = False  # those have waited a frame: drawn in the next, path or not
        self._plot: list[tuple[float, float, float]] = []
        self._plotted: tuple[float, float, float] | None = None  # the last point sent
        self._last_metrics = 0.0
        self._metrics_of: object = None
        self._metrics: PathMetrics | None = None
        self.frames: deque[FrameTime] = deque(maxlen=3000)  # the latest frames' times
        self.click_to_path_ms: list[float] = []  # server side: click received -> path sent
        self.clicked_at: float | None = None
        self.views = ClientViews(
            self.server,
            fit=lambda client: self.scene.reset_camera(
                client, self.legend.fit_box(frame_box(self.ward.frame), client.client_id)
            ),
            on_clear_mine=lambda client: self.run_in_sim_thread(
                lambda: self.tools.clear_mine(client)
            ),
            on_legend=self.legend.show,
            on_join=lambda client, opacity: self.run_in_sim_thread(
                lambda: self.scene.add_view(client, opacity)
            ),
            on_opacity=lambda client, layer, value: self.run_in_sim_thread(
                lambda: self.scene.set_layer_opacity(layer, value, client.client_id)
            ),
            on_leave=lambda client_id: self.scene.drop_view(client_id),
            on_camera=lambda client: self.scene.follow_zoom(client),
            order=self.panel.status.order + 0.5,
        )
        self.tools = EditTools(
            self.views,
            self.submit,
            lambda: self.simulation,
            lambda: self.scene,
            self.radius,
        )
        self._followed: dict[int, tuple[float, float]] = {}  # client id -> AGV xy it centres
        self.controller.wire()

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
            self.sessions.finish()
        self.server.stop()
        if self.foxglove is not None:
            self.foxglove.stop()

    def run_in_sim_thread(self, command: Callable[[], None]) -> None:
        """Run `command` on the simulation thread, guarded: at once if it waits for the next
        tick (its edits are then applied and drawn without advancing time), else at the start
        of the next tick."""
        self._commands.put(command)
        self._wake.set()

    def in_sim_thread(self) -> bool:
        return threading.current_thread() is self._thread

    @property
    def alive(self) -> bool:
        """Whether the simulation thread is running (it only ends on `stop()`)."""
        return self._thread.is_alive()

    def _refused(self, client: viser.ClientHandle | None, title: str, body: str) -> None:
        if client is not None:
            self.controller.notify_client(client, title, body)
        else:
            self.notify(title, body, "red")

    @property
    def recording(self) -> Recording | None:
        return self.sessions.recording

    def submit(
        self, edit: Edit, client: viser.ClientHandle | None = None, quiet: bool = False
    ) -> bool:
        """Hand an edit to the simulation (from any thread); see `Controller.submit`."""
        return self.controller.submit(edit, client, quiet)

    def toggle_recording(self) -> None:
        """Start or finish a recording (on the sim thread)."""
        self.sessions.toggle()

    # ------------------------------------------------------------------ the simulation thread

    def _run(self) -> None:
        self.panel.status.content = (
            "**Preparing the planner** (compiling once, ~15 s on the first start; the page "
            "stays live meanwhile)..."
        )
        guard = self.faults.guard
        guard("preparing the planner", warm_up)  # logs the one compile notice, if numba compiles
        if not guard("starting the simulation", self.reset) and self.replay_session is not None:
            self.replay_session = None  # a replay that cannot start: run live instead
            guard("starting the simulation", self.reset)
        self.ready.set()
        next_tick = time.perf_counter()
        while not self._stop.is_set():
            if self.simulation is None:  # nothing to step until Reset builds a world
                guard("starting the simulation", self.reset)
            self._run_commands()
            self._frame(tick=True)
            next_tick = self._wait_for_tick(next_tick)

    def _run_commands(self) -> int:
        """Run the queued commands (on the sim thread); returns how many ran."""
        self._wake.clear()
        ran = 0
        while True:
            try:
                command = self._commands.get_nowait()
            except queue.Empty:
                return ran
            self.faults.guard(_describe(command), command)
            ran += 1

    def _wait_for_tick(self, due: float) -> float:
        """Sleep until one tick after `due` (a `perf_counter` time) and return that time, or
        now when the tick is overdue (a late frame is not made up with shorter ones). The
        commands that come meanwhile (a click, an edit) are done at once: their edits are
        applied and drawn between ticks, as a paused app does, so that a click's path shows
        one frame's work after the click, not up to a tick later."""
        due += TICK_S
        if due <= time.perf_counter():
            return time.perf_counter()  # overdue: a late frame is not made up with shorter ones
        while not self._stop.is_set():
            delay = due - time.perf_counter()
            if delay <= 0 or not self._wake.wait(delay):
                return due
            if self._run_commands():
                self._frame(tick=False)
        return due

    def _frame(self, tick: bool) -> None:
        """One frame: the tick (or only the edits waiting), then drawing, timed (`frames`)."""
        if self.simulation is None:
            return
        guard = self.faults.guard
        before, planned = self._replans, self._plan
        t0 = time.perf_counter()
        guard("stepping the simulation", self._tick if tick else self._apply_edits)
        t1 = time.perf_counter()
        if self.simulation is not None:  # a failed reset leaves none
            guard("drawing the scene", lambda: self._render(record=tick))
        t2 = time.perf_counter()
        plan = self._plan
        new = self._replans > before and plan is not planned and plan is not None
        plan_ms = plan.ms if new and plan is not None else None
        self.frames.append(FrameTime((t1 - t0) * 1e3, (t2 - t1) * 1e3, plan_ms, tick))

    def set_crowd(self, model: str) -> None:
        """Restart the run with another crowd model (oblivious or social)."""
        if self.simulation is not None and model == self.simulation.crowd_model:
            return
        self.config = replace(self.config, pedestrians=model)  # type: ignore[arg-type]
        self.reset()

    @property
    def replans(self) -> int:
        """Replans since the last reset (the panel's count)."""
        return self._replans

    @property
    def plan(self) -> Replanned | None:
        """The latest replan: the path on show."""
        return self._plan

    def _tick(self) -> None:
        """One frame's worth of simulation: the steps the wall clock owes, or (paused, or no
        viewer yet) just the edits waiting."""
        watched = not self.wait_for_browser or bool(self.server.get_clients())
        if self.playing and watched:  # by default time waits for the first browser
            self._due += self.speed() * TICK_S / self.config.dt
            while self._due >= 1.0 and self.playing:
                self._due -= 1.0
                self._advance()
        else:
            self._due = 0.0
            self._apply_edits()

    def _apply_edits(self) -> None:
        """The edits waiting, applied (and replanned for) without advancing time."""
        assert self.simulation is not None
        self.simulation.apply_pending()
        self._drain_events()
        if self.foxglove is not None:
            self.foxglove.publish(only_if_events=True)

    def reset(self) -> None:
        """A fresh world (also after a crowd change or a map switch). Edits queued for the old
        one are refused, each told to the browser that made it; later ones meet the new one."""
        if self.simulation is not None:
            self.simulation.refuse_pending(RESET_REFUSAL)
            self._drain_events()
        if self.recording is not None:
            self.sessions.finish()
        self._inbox = []
        self._plan = self._shown_plan = None
        self._path_stale = False
        self._replans = 0
        self._circles_changed = True
        self._wave_due = None
        self._threat_due = self._after_waited = False
        self._plot = []
        self.tools.forget()
        self.controller.forget()
        if self.replay_session is not None:
            self.replayer = Replayer(self.replay_session, [self._inbox.append])
            self.simulation = self.replayer.simulation
        else:
            self.replayer = None
            self.simulation = Simulation(self.ward, self.config, [self._inbox.append])
        sim = self.simulation
        self.planner_panel.show(sim.config.preset, sim.config.planner or sim.ward.planner)
        self._drain_events()
        if self.foxglove is not None:
            self.foxglove.attach(self.simulation)
        self.panel.status.content = self.status_text()
        if self.sessions.record_on_start:
            self.sessions.record_on_start = False
            self.sessions.start()

    def _advance(self) -> None:
        sim = self.simulation
        assert sim is not None
        replayer = self.replayer
        before_end = replayer is not None and not replayer.finished
        if replayer is not None:
            replayer.step()
        else:
            sim.step()
        self._drain_events()
        if self.foxglove is not None:
            self.foxglove.publish()
        if before_end and replayer is not None and replayer.finished:  # pause once, at the end
            if self.playing:
                self.toggle_play()
            self.notify("Replay finished", "Press Play to continue live; edits branch off.")

    def _drain_events(self) -> None:
        """Show what the simulation published since the last drain (on the sim thread)."""
        events, self._inbox[:] = list(self._inbox), []
        for event in events:
            match event:
                case Replanned():
                    self._plan = event
                    self._path_stale = False
                    self._replans += 1
                    if len(event.wavefront):  # an empty one keeps the last on show
                        replay = REPLAY_S if not self.playing and event.reason == "edit" else 0.0
                        self._wave_due = (event, replay)
                    self._plot.append((event.time, event.ms, self._heading_change()))
                case EditApplied(edit=SetPlanner() as edit):
                    self.controller.applied(edit)
                    self.planner_panel.applied(edit)
                case EditApplied(edit=AddObstacle() | RemoveObstacle()):
                    self.controller.applied(event.edit)
                    self._circles_changed = True
                case EditApplied():
                    self.controller.applied(event.edit)
                    sim = self.simulation
                    if sim is not None and leaves_no_path(event, sim):
                        self._path_stale = True
                case Refused():
                    self.controller.refused(event)
                    if isinstance(event.edit, SetPlanner):  # the panel shows what is in use
                        self.planner_panel.show(*self.planner_panel.in_use())
                case Arrived(place=place):
                    self.notify("Stop reached", f"Reached {place}.", "blue")
                case _ if type(event) in NOTIFY:
                    if isinstance(event, Discovered):
                        self._circles_changed = True
                    self.notify(*NOTIFY[type(event)])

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

    def notify(self, title: str, body: str, color: NotificationColor = "blue") -> None:
        for client in self.server.get_clients().values():
            try:
                client.add_notification(title, body, auto_close_seconds=4.0, color=color)
            except Exception:  # noqa: BLE001 - a browser that just left
                continue

    # ------------------------------------------------------------------ drawing

    def _render(self, record: bool = True) -> None:
        """Draw what changed; `record` a frame of the recording (a tick's, not one between)."""
        sim = self.simulation
        assert sim is not None
        with self.server.atomic():
            draw_moving(self.scene, sim)
            self._follow_agv(sim.agv.x, sim.agv.y)
            if self._circles_changed:
                self._circles_changed = False
                draw_circles(self.scene, sim)
            plan, waited = self._plan, self._after_waited
            if self._path_stale:
                self._path_stale = False
                self._shown_plan = plan  # drawn no more, and not to be drawn again
                clear_paths(self.scene)
            if plan is not None and plan is not self._shown_plan:
                self._shown_plan = plan
                if self.clicked_at is not None:
                    self.click_to_path_ms.append((time.perf_counter() - self.clicked_at) * 1e3)
                    self.clicked_at = None
                draw_plan(self.scene, plan, sim.goal_yaw)
                if self.controller.goal_gizmo is not None:
                    self.controller.goal_gizmo.position = (*plan.goal, 0.05)
                self._threat_due = True  # the field changed with the plan
            else:
                waited = True
            if waited:  # a frame without a new path, or one after a frame that had one
                self._draw_after()
            self._after_waited = self._wave_due is not None or self._threat_due
            self.scene.tick()
        if self.recording is not None and record:
            self.recording.frame(TICK_S)
        now = time.perf_counter()
        if now - self._last_metrics > 0.25:
            self._last_metrics = now
            self.panel.metrics.content = self._metrics_text()
            if self._plot and self._plot[-1] is not self._plotted:  # arrays are re-sent whole
                self._plotted = self._plot[-1]
                data = np.asarray(self._plot[-300:]).T
                self.panel.plot.data = (data[0], data[1], data[2])

    def _draw_after(self) -> None:
        """What new plans changed besides the path, drawn in the frame after (the path shows
        first, and neither frame carries it all): the latest wavefront (a paused edit's in slow
        motion), the threat heat map and the legend's top (whole-map arrays, an image)."""
        wave, self._wave_due = self._wave_due, None
        if wave is not None:
            show_wavefront(self.scene, *wave)
        if self._threat_due:
            self._threat_due = False
            self.show_threat()

    def _follow_agv(self, x: float, y: float) -> None:
        """Centre the browsers that follow the AGV on it, once it moved a couple of cm."""
        followers = self.views.followers()
        ids = {client.client_id for client in followers}
        for key in [k for k in self._followed if k not in ids]:
            del self._followed[key]
        for client in followers:
            last = self._followed.get(client.client_id)
            if last is None or abs(last[0] - x) + abs(last[1] - y) > 0.02:
                self._followed[client.client_id] = (x, y)
                self.scene.centre_camera_on(client, x, y)

    def status_text(self) -> str:
        session = self.replay_session
        mode = "replaying " + session.path.name if self.replayer and session else "live"
        name = self.ward.source.name if self.ward.source else self.ward.name
        hint = (
            "Click the red path to drop an obstacle and watch the wavefront; press Play."
            if not self.playing
            else "Click the floor to use your tool; drag people and the goal."
        )
        return f"**{name}** ({mode}). {hint}"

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
            f"AGV state: {sim.mode if self.playing else 'paused'}",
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

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.panel.play.label = "Pause" if self.playing else "Play"
        self.panel.play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        self.panel.status.content = self.status_text()

    def step_once(self) -> None:
        if self.playing:
            self.toggle_play()
        self._advance()

    def goal_yaw(self) -> float | None:
        """The heading the AGV is to face at its goal (None: any); on the sim thread."""
        return self.simulation.goal_yaw if self.simulation is not None else None

    def show_threat(self) -> None:
        """The threat heat map (when its layer is on) and the legend's top, as the field is."""
        if self.simulation is None:
            return
        field = self.simulation.field
        if self.panel.layers["Threat heat map"].value:
            self.scene.set_threat(field.threat)  # derived per call: only when drawn
        self.legend.set_top(field.max_threat)  # kept by the field: no whole-map threat

    def replay_last_wavefront(self) -> None:
        self.scene.wavefront.replay(REPLAY_S)

    def switch_map(self) -> None:
        chosen = next((p for p in self.maps if p.name == self.map_choice()), None)
        if chosen is None or chosen == self.ward.source:
            return
        try:
            ward = load_ward(chosen)
        except ValueError as exc:
            self.notify("Cannot open map", str(exc), "red")
            return
        if self.recording is not None:
            self.sessions.finish()
        self.ward = ward
        self.config = replace(self.config, planner=None)
        self.replay_session = None
        views = self.views.opacities()  # each browser's own layers, redrawn on the new map
        for key in views:
            self.scene.drop_view(key, remove=True)
        self.server.scene.reset()
        self.legend.set_frame(ward.frame)
        self.scene = self._scene_for(ward)
        self.scene.wavefront.hold = WAVEFRONT_HOLD[self.hold_choice()]
        for client, opacity in views.values():
            self.scene.add_view(client, opacity)
        self.controller.wire_scene()
        self.views.fit_all()
        self.views.clear_measures()
        self.reset()

    def _scene_for(self, ward: Ward) -> WardScene:
        """A ward's scene, its first view fitted to the ward and the legend beside it."""
        return WardScene(self.server, ward, view_box=self.legend.fit_box(frame_box(ward.frame)))


def _describe(command: Callable[[], None]) -> str:
    """A readable name for a queued command, for the fault notice."""
    name = getattr(command, "__name__", "a command")
    return "a command" if name == "<lambda>" else name.replace("_", " ")

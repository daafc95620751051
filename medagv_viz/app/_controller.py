"""The controller: turns GUI events (floor clicks, drags, buttons) into validated edits for the
simulation and into commands for the simulation thread. It never touches the simulation
itself: edits go through `Simulation.submit`, commands through `LiveApp.run_in_sim_thread`.

Callbacks run on viser's thread pool, concurrently with the simulation thread; whatever needs
to read the world (which tool hits which person, how far a dragged person may go) runs as a
command on the simulation thread. Every edit is judged again when applied, against the world
it is applied to; a refusal then comes back as a `Refused` event, told to the browser that
made the edit (`refused`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import viser

from medagv_viz.app._panel import LAYERS, WAVEFRONT_HOLD
from medagv_viz.simulation import (
    Edit,
    EditRefused,
    Refused,
    ReleasePedestrian,
    SetGoal,
)

if TYPE_CHECKING:
    from medagv_viz.app._live import LiveApp


class Controller:
    """Wires the panel and the scene of one `LiveApp` to edits and commands."""

    def __init__(self, app: LiveApp) -> None:
        self.app = app
        self.goal_gizmo: viser.TransformControlsHandle | None = None
        # id(edit) -> (edit, client that made it, quiet): who hears of a refusal at apply time
        # (read and written on the simulation thread only)
        self._origin: dict[int, tuple[Edit, viser.ClientHandle | None, bool]] = {}

    def wire(self) -> None:
        """Attach the callbacks of the panel and the scene (once, at start)."""
        app = self.app
        panel, server = app.panel, app.server
        self.wire_scene()

        @server.scene.on_click()
        def _(event: viser.SceneClickEvent) -> None:
            if event.ray_origin is None or event.ray_direction is None:
                return
            if not np.isfinite([*event.ray_origin, *event.ray_direction]).all():
                self.notify_client(event.client, "Outside the map", "Click on the floor.")
                return
            point = app.scene.floor_point(event.ray_origin, event.ray_direction)
            if point is None:
                self.notify_client(event.client, "Outside the map", "Click on the floor.")
                return
            app.clicked_at = time.perf_counter()
            client = event.client
            app.run_in_sim_thread(lambda: app.tools.click(client, *point))

        for button, command in (
            (panel.play, app.toggle_play),
            (panel.step, app.step_once),
            (panel.reset, app.reset),
            (panel.replay_wavefront, app.replay_last_wavefront),
            (panel.record, app.toggle_recording),
        ):
            button.on_click(self._queued(command))
        panel.map_picker.on_update(self._queued(app.switch_map))

        @panel.pedestrians.on_update
        def _(_event: object) -> None:
            app.run_in_sim_thread(lambda: app.set_crowd(app.crowd_choice()))

        @panel.apply_planner.on_click
        def _(event: viser.GuiEvent) -> None:
            try:
                edit = app.planner_panel.edit()
            except EditRefused as exc:
                self._tell(event.client, "Planner settings refused", str(exc))
                return
            if edit is None:
                return  # nothing differs from the settings in use: the path stays
            self.submit(edit, event.client)

        for label, checkbox in panel.layers.items():
            checkbox.on_update(self._layer_toggle(label))

        @panel.wavefront_hold.on_update
        def _(_event: object) -> None:
            app.scene.wavefront.hold = WAVEFRONT_HOLD[app.hold_choice()]

    def wire_scene(self) -> None:
        """Attach what lives in the scene (again after a map switch cleared it)."""
        app = self.app
        ward = app.ward
        gizmo = app.server.scene.add_transform_controls(
            "/goal_gizmo",
            scale=max(ward.frame.width_m, ward.frame.height_m) / 25,
            active_axes=(True, True, False),
            disable_rotations=True,
            depth_test=False,
            position=(*ward.places.get("goal", (0.0, 0.0)), 0.05),
        )
        self.goal_gizmo = gizmo

        @gizmo.on_update
        def _(event: viser.TransformControlsEvent) -> None:
            if event.phase != "end":
                return
            x, y = float(gizmo.position[0]), float(gizmo.position[1])
            client = event.client

            def move_goal() -> None:  # keeps its 2D Nav Goal heading, read on the sim thread
                try:
                    edit = SetGoal(x, y, app.goal_yaw())
                except ValueError as exc:  # NaN or far off: sent by hand, not by a drag
                    self._tell(client, "Edit refused", str(exc))
                    if app.simulation is not None:
                        gizmo.position = (*app.simulation.goal, 0.05)
                    return
                self.submit(edit, client)

            app.run_in_sim_thread(move_goal)

        @app.scene.on_pedestrian_drag
        def _(index: int, x: float, y: float, phase: str) -> None:
            point = self._onto_map(x, y)
            if point is not None:
                app.run_in_sim_thread(lambda: app.tools.drag_pedestrian(index, *point, phase))

        @app.scene.on_floor_drag
        def _(client: viser.ClientHandle, x: float, y: float, phase: str) -> None:
            point = self._onto_map(x, y)
            if point is not None:
                app.run_in_sim_thread(lambda: app.tools.drag(client, *point, phase))

    def _onto_map(self, x: float, y: float) -> tuple[float, float] | None:
        """A dragged point moved onto the map, None if it is not a point (NaN): what a
        websocket client sends is not bounded by the floor a browser drags across."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        frame = self.app.ward.frame
        x0, y0 = frame.origin
        return min(max(x, x0), x0 + frame.width_m), min(max(y, y0), y0 + frame.height_m)

    def submit(
        self, edit: Edit, client: viser.ClientHandle | None = None, quiet: bool = False
    ) -> bool:
        """Hand an edit to the simulation; a refusal becomes a notification (to `client`, or to
        everyone without one; none if `quiet`).

        On the simulation thread the edit is judged at once (False if refused). From any other
        thread it is queued as a command (True), so that it meets whichever world the
        simulation thread holds when it gets there (a Reset queued before it is done first).
        Either way it is judged again when applied, and a refusal then is a `Refused` event
        (`refused`).
        """
        app = self.app
        if not app.in_sim_thread():

            def judged_when_applied() -> None:
                self._submit(edit, client, quiet, check=False)

            app.run_in_sim_thread(judged_when_applied)
            return True
        return self._submit(edit, client, quiet, check=True)

    def _submit(
        self, edit: Edit, client: viser.ClientHandle | None, quiet: bool, check: bool
    ) -> bool:
        """`submit` on the simulation thread: `check` judges the edit now, not only later."""
        app = self.app
        sim = app.simulation
        if sim is None:
            return False
        if app.replayer is not None and not isinstance(edit, ReleasePedestrian):
            app.sessions.take_over()
        self._origin[id(edit)] = (edit, client, quiet)
        try:
            sim.submit(edit, check=check)
            return True
        except EditRefused as exc:
            self._origin.pop(id(edit), None)
            if not quiet:
                self._tell(client, "Edit refused", str(exc))
            return False

    def refused(self, event: Refused) -> None:
        """The simulation refused an edit as it applied it: tell whoever made it."""
        edit, client, quiet = self._origin.pop(id(event.edit), (event.edit, None, False))
        if not quiet:
            self._tell(client, "Edit refused", event.reason)

    def forget(self) -> None:
        """A new world: the old one's queued edits were refused (`LiveApp.reset`) already."""
        self._origin.clear()

    def applied(self, edit: Edit) -> None:
        self._origin.pop(id(edit), None)

    def _tell(self, client: viser.ClientHandle | None, title: str, body: str) -> None:
        if client is not None:
            self.notify_client(client, title, body)
        else:
            self.app.notify(title, body, "red")

    @staticmethod
    def notify_client(client: viser.ClientHandle, title: str, body: str) -> None:
        client.add_notification(title, body, auto_close_seconds=4.0, color="red")

    def _queued(self, command: Callable[[], None]) -> Callable[[object], None]:
        """A callback that runs `command` on the simulation thread."""
        return lambda _event: self.app.run_in_sim_thread(command)

    def _layer_toggle(self, label: str) -> Callable[[object], None]:
        app = self.app

        def toggle(_event: object) -> None:
            visible = bool(app.panel.layers[label].value)
            app.scene.layers[LAYERS[label]].visible = visible
            if label == "Threat heat map" and visible:
                app.run_in_sim_thread(app.show_threat)

        return toggle

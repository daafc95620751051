"""Each browser's own tools and view: a "My view" folder built on `client.gui` per connection.

The world is shared by every browser, but what a click does (the tool) and where the camera
looks are not: browser B picking "Set goal" must not change browser A's tool. State lives
here keyed by client id, and is dropped when the browser disconnects.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import viser

from medagv_viz.app._guard import guard_choice, guard_slider
from medagv_viz.app._scene import DEFAULT_OPACITY

TOOLS = (
    "Add obstacle",
    "Paint obstacles (drag)",
    "Erase obstacles (drag)",
    "Remove obstacle",
    "Add pedestrian",
    "Remove pedestrian",
    "Set goal",
    "2D Pose Estimate (drag)",
    "2D Nav Goal (drag)",
    "Measure",
)
DEFAULT_TOOL = TOOLS[0]
OPACITY_LABELS = {  # scene layer -> this browser's slider
    "threat": "Threat map",
    "wavefront": "Wavefront",
    "paths": "Paths",
    "inflation": "Inflation halos",
    "conservative": "Conservative discs",
}
SETTLE_S = 10.0
"""For this long after a browser connects, its view is fitted once more if it reports the
server's initial camera: viser 1.1.1's client applies the initial camera in a React effect
(CameraControls.tsx, InitialCameraSetter -> resetCameraPose) that can run after the fit sent
on connection and undo it (1 connection in 8 at 1000 x 700 here, which then showed the view
fitted to 1600 x 950, the ward's right part under the panel)."""
MEASURE_RGB = (20, 20, 24)
_Z_MEASURE = 0.07  # above the paths

Point = tuple[float, float]


@dataclass
class ClientView:
    """One browser's widgets; their values are read when that browser clicks or drags."""

    client: viser.ClientHandle
    tool: viser.GuiDropdownHandle
    follow: viser.GuiCheckboxHandle
    legend: viser.GuiCheckboxHandle
    reset_view: viser.GuiButtonHandle
    clear_mine: viser.GuiButtonHandle
    readout: viser.GuiMarkdownHandle
    measure: viser.GuiMarkdownHandle
    opacity: dict[str, viser.GuiSliderHandle]  # scene layer -> this browser's slider
    read_opacity: dict[str, Callable[[], float]]  # the same, read within [0, 1]
    measure_nodes: list[viser.SceneNodeHandle] = field(default_factory=list)


class ClientViews:
    """Builds a "My view" folder for every browser that connects and fits its camera.

    `fit(client)` frames the ward for that browser's canvas (left of the panel);
    `on_clear_mine(client)` is called when a browser asks to clear the obstacles it placed;
    `on_legend(client, shown)` shows or hides the legend on its canvas (on connection too);
    `on_join(client, opacity)` draws its own copies of the layers at its opacities (layer ->
    0-1), `on_opacity(client, layer, value)` sets one, `on_leave(client_id)` forgets it;
    `on_camera(client)` hears every camera move of a browser, in order (it runs on viser's
    event loop: keep it short).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        fit: Callable[[viser.ClientHandle], None],
        on_clear_mine: Callable[[viser.ClientHandle], None],
        on_legend: Callable[[viser.ClientHandle, bool], None],
        on_join: Callable[[viser.ClientHandle, dict[str, float]], None],
        on_opacity: Callable[[viser.ClientHandle, str, float], None],
        on_leave: Callable[[int], None],
        on_camera: Callable[[viser.ClientHandle], None],
        order: float,
    ) -> None:
        self.server = server
        self._fit = fit
        self._on_clear_mine = on_clear_mine
        self._on_legend = on_legend
        self._on_join = on_join
        self._on_opacity = on_opacity
        self._on_leave = on_leave
        self._on_camera = on_camera
        self._order = order
        self._lock = threading.Lock()
        self._views: dict[int, ClientView] = {}
        self._settling: dict[int, float] = {}  # client id -> until when to re-fit (SETTLE_S)
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    def _connect(self, client: viser.ClientHandle) -> None:
        gui = client.gui
        with gui.add_folder("My view and tools", order=self._order):
            tool = gui.add_dropdown("Click tool", TOOLS, initial_value=DEFAULT_TOOL)
            clear_mine = gui.add_button("Clear my obstacles", icon=viser.Icon.ERASER)
            reset_view = gui.add_button("Reset view", icon=viser.Icon.ZOOM_RESET)
            follow = gui.add_checkbox("Follow AGV", initial_value=False)
            legend = gui.add_checkbox("Legend on the canvas", initial_value=True)
            readout = gui.add_markdown(
                "*Click or drag on the floor: the x, y, cost and threat under the cursor show"
                " here (viser reports the cursor only on clicks and drags).*"
            )
            measure = gui.add_markdown("", visible=False)
            with gui.add_folder("My layer opacity", expand_by_default=False):
                opacity = {
                    layer: gui.add_slider(
                        label, min=0.0, max=1.0, step=0.05, initial_value=DEFAULT_OPACITY[layer]
                    )
                    for layer, label in OPACITY_LABELS.items()
                }

        def refuse(_sender: viser.ClientHandle | None, title: str, body: str) -> None:
            _refuse(client, title, body)

        guard_choice(tool, refuse)
        read = {layer: guard_slider(slider, 0.0, 1.0, refuse) for layer, slider in opacity.items()}
        view = ClientView(
            client, tool, follow, legend, reset_view, clear_mine, readout, measure, opacity, read
        )
        for layer, slider in opacity.items():
            slider.on_update(self._opacity_changed(client, layer, read[layer]))

        @reset_view.on_click
        def _(_event: object) -> None:
            follow.value = False  # type: ignore[misc]
            self._fit(client)

        @clear_mine.on_click
        def _(_event: object) -> None:
            self._on_clear_mine(client)

        @legend.on_update
        def _(_event: object) -> None:
            self._on_legend(client, bool(legend.value))

        @client.camera.on_update
        async def _(camera: viser.CameraHandle) -> None:
            until = self._settling.get(client.client_id)
            if until is not None and (time.monotonic() > until or self._at_initial_view(camera)):
                del self._settling[client.client_id]
                if time.monotonic() <= until:
                    self._fit(client)  # the initial camera undid the fit: once more
            self._on_camera(client)

        with self._lock:
            self._views[client.client_id] = view
        self._on_join(client, {layer: r() for layer, r in read.items()})
        self._on_legend(client, True)
        self._settling[client.client_id] = time.monotonic() + SETTLE_S
        self._fit(client)

    def _at_initial_view(self, camera: viser.CameraHandle) -> bool:
        """Whether a browser shows the server's initial camera (not the fit for its canvas)."""
        initial = self.server.initial_camera
        return bool(
            np.allclose(camera.position, initial.position, atol=1e-3)
            and np.allclose(camera.look_at, initial.look_at, atol=1e-3)
        )

    def _opacity_changed(
        self, client: viser.ClientHandle, layer: str, read: Callable[[], float]
    ) -> Callable[[object], None]:
        def changed(_event: object) -> None:
            self._on_opacity(client, layer, read())

        return changed

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._views.pop(client.client_id, None)
        self._settling.pop(client.client_id, None)
        self._on_leave(client.client_id)

    def view(self, client_id: int) -> ClientView | None:
        """This browser's widgets (None once it disconnected)."""
        with self._lock:
            return self._views.get(client_id)

    def tool(self, client_id: int) -> str:
        """The click tool this browser has chosen."""
        with self._lock:
            view = self._views.get(client_id)
        return str(view.tool.value) if view is not None else DEFAULT_TOOL

    def show_readout(self, client_id: int, text: str) -> None:
        """What this browser's last click landed on."""
        view = self.view(client_id)
        if view is not None:
            view.readout.content = text

    def show_measure(self, client_id: int, a: Point, b: Point | None) -> None:
        """This browser's measurement from `a` to `b` (None: `a` is its first click): a line on
        its own floor (client scene, unseen by others) and the distance in the folder."""
        view = self.view(client_id)
        if view is None:
            return
        scene = view.client.scene
        end = b if b is not None else a
        points = np.array([[[*a, 0.0], [*end, 0.0]]], dtype=np.float32)
        line = scene.add_line_segments(
            "/measure/line", points, MEASURE_RGB, thickness=0.06, position=(0, 0, _Z_MEASURE)
        )
        ends = scene.add_point_cloud(
            "/measure/ends",
            points.reshape(-1, 3),
            MEASURE_RGB,
            point_size=0.25,
            point_shape="circle",
            precision="float32",
            position=(0, 0, _Z_MEASURE),
        )
        if b is None:
            text = f"Measure: from x {a[0]:.2f}, y {a[1]:.2f}; click the second point"
            label = scene.add_label("/measure/label", "", visible=False)
        else:
            dx, dy = b[0] - a[0], b[1] - a[1]
            length = math.hypot(dx, dy)
            text = (
                f"Measure: **{length:.2f} m** (dx {dx:+.2f}, dy {dy:+.2f}) from "
                f"({a[0]:.2f}, {a[1]:.2f}) to ({b[0]:.2f}, {b[1]:.2f})"
            )
            middle = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, 0.3)
            label = scene.add_label("/measure/label", f"{length:.2f} m", position=middle)
        view.measure_nodes = [line, ends, label]
        view.measure.content = text
        view.measure.visible = True

    def clear_measures(self) -> None:
        """Forget every browser's measurement (a map switch: it was on the old floor)."""
        with self._lock:
            views = list(self._views.values())
        for view in views:
            for node in view.measure_nodes:
                node.remove()
            view.measure_nodes = []
            view.measure.visible = False

    def followers(self) -> list[viser.ClientHandle]:
        """The browsers whose camera follows the AGV."""
        with self._lock:
            return [v.client for v in self._views.values() if v.follow.value]

    def opacities(self) -> dict[int, tuple[viser.ClientHandle, dict[str, float]]]:
        """Every browser's own layer opacities (to draw a new map's layers with)."""
        with self._lock:
            views = list(self._views.values())
        return {
            v.client.client_id: (v.client, {k: r() for k, r in v.read_opacity.items()})
            for v in views
        }

    def fit_all(self) -> None:
        """Frame the (new) ward in every browser, as after a map switch."""
        with self._lock:
            clients = [v.client for v in self._views.values()]
        for client in clients:
            self._fit(client)


def _refuse(client: viser.ClientHandle, title: str, body: str) -> None:
    """A value this browser's own tools refused, told to this browser."""
    client.add_notification(title, body, auto_close_seconds=4.0, color="red")

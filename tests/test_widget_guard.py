"""Every widget a browser can change is checked on the server (issue 10: the GUI's min/max are
advice only). A raw websocket client sends each one what no GUI would (NaN, +-inf, huge,
negative, a string, a list); afterwards the widget holds a value the app can use, a value that
reached the app was refused with a notification to that client, nothing escaped into the
simulation thread (no contained fault), and sim time goes on.

Oracles: each widget's own domain (a slider's [min, max], a dropdown's options, a weight the
planner accepts), the notifications as the client decodes them off the wire, and the sim time
read from the simulation. viser itself drops a value it cannot cast to the widget's type (a
string or a list for a number): then the value in use must simply stay."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from functools import partial
from typing import Any

import pytest
from live_helpers import running_sim
from ws_client import RawClient, settle, wait_for, watched_app

from medagv_viz.app import LiveApp
from medagv_viz.simulation import AddPedestrian
from medagv_viz.ward import bundled_maps_dir

BAD_VALUES: dict[str, Any] = {
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "huge": 1e300,
    "negative": -1.0,
    "string": "a string",
    "list": [1, 2],
}

Live = tuple[LiveApp, RawClient]
# widget name -> (how to find it, its kind)
WIDGETS: dict[str, tuple[Callable[[Live], Any], str]] = {
    "speed": (lambda live: live[0].panel.speed, "slider"),
    "obstacle radius": (lambda live: live[0].panel.radius, "slider"),
    **{
        f"{layer} opacity": (
            partial(lambda layer, live: _view(live).opacity[layer], layer),
            "slider",
        )
        for layer in ("threat", "wavefront", "paths", "inflation", "conservative")
    },
    **{
        f"weight {name}": (partial(lambda i, live: live[0].panel.weights[i], i), "weight")
        for i, name in enumerate("abcd")
    },
    "preset": (lambda live: live[0].panel.preset, "dropdown"),
    "threat model": (lambda live: live[0].panel.threat, "dropdown"),
    "turn model": (lambda live: live[0].panel.turn, "dropdown"),
    "pedestrians": (lambda live: live[0].panel.pedestrians, "dropdown"),
    "wavefront stays": (lambda live: live[0].panel.wavefront_hold, "dropdown"),
    "map": (lambda live: live[0].panel.map_picker, "dropdown"),
    "click tool": (lambda live: _view(live).tool, "dropdown"),
    "threat heat map layer": (lambda live: live[0].panel.layers["Threat heat map"], "checkbox"),
    "follow AGV": (lambda live: _view(live).follow, "checkbox"),
}


def _view(live: Live) -> Any:
    app, _ = live
    (client_id,) = app.server.get_clients()
    view = app.views.view(client_id)
    assert view is not None
    return view


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    """One playing app, the bundled maps in its picker, one client watching."""
    with watched_app(tmp_path_factory.mktemp("widgets"), maps_dir=bundled_maps_dir()) as live:
        yield live


def usable(handle: Any, kind: str, app: LiveApp) -> bool:
    """Whether the widget holds a value the app can use."""
    value = handle.value
    if kind == "slider":
        return isinstance(value, float) and handle.min <= value <= handle.max
    if kind == "dropdown":
        return value in handle.options
    if kind == "checkbox":
        return isinstance(value, bool)
    model = running_sim(app).model  # a weight box shows the weight the planner plans with
    in_use = (model.a, model.b, model.c, model.d)[app.panel.weights.index(handle)]
    return isinstance(value, float) and value == in_use


def _gizmo_x(app: LiveApp) -> float:
    """Where the goal gizmo stands (x), as the app last put it."""
    gizmo = app.controller.goal_gizmo
    assert gizmo is not None, "no goal gizmo"
    return gizmo.position[0]


def refusals(client: RawClient) -> int:
    return sum("refused" in n["props"]["title"] for n in client.notifications)


@pytest.mark.parametrize("bad", list(BAD_VALUES), ids=list(BAD_VALUES))
@pytest.mark.parametrize("widget", list(WIDGETS), ids=list(WIDGETS))
def test_a_bad_value_from_a_browser_is_refused_or_harmless(
    live: Live, widget: str, bad: str
) -> None:
    app, client = live
    find, kind = WIDGETS[widget]
    handle = find(live)
    value = BAD_VALUES[bad]
    faults, told = app.faults.count, refusals(client)
    sim = app.simulation
    assert sim is not None
    t0 = sim.time
    # viser casts what arrives to the widget's type, and drops what does not cast
    reaches_app = kind in ("dropdown", "checkbox") or not isinstance(value, str | list)
    client.set_gui_value(handle, value)
    if kind == "weight":
        if reaches_app:  # the box takes anything: the planner is asked at Apply
            assert wait_for(lambda: handle.value != handle.value or handle.value == value)
        client.send(
            {
                "type": "GuiUpdateMessage",
                "uuid": app.panel.apply_planner._impl.uuid,
                "updates": {"value": True},
            }
        )
    settle(app)
    if reaches_app and kind != "checkbox":
        assert wait_for(lambda: refusals(client) > told), "the sender was told"
    assert wait_for(lambda: usable(handle, kind, app)), f"{widget} holds {handle.value!r}"
    settle(app)
    assert app.alive and app.faults.count == faults
    assert app.simulation is sim, "a refused value restarted nothing"
    assert wait_for(lambda: sim.time > t0), "sim time goes on"


def test_a_click_ray_or_goal_gizmo_that_is_not_a_point_is_refused(live: Live) -> None:
    """Scene input sent by hand: a NaN click ray, the goal gizmo dropped at NaN or far off."""
    app, client = live
    faults, goal = app.faults.count, running_sim(app).goal
    client.send(
        {
            "type": "ScenePointerMessage",
            "event_type": "click",
            "ray_origin": (math.nan, 0.0, 10.0),
            "ray_direction": (0.0, 0.0, -1.0),
            "screen_pos": ((0.5, 0.5),),
            "modifier": None,
        }
    )
    assert wait_for(
        lambda: any("Outside the map" in n["props"]["title"] for n in client.notifications)
    )
    for bad in (math.nan, 1e300):
        told = refusals(client)
        for message in (
            {"type": "TransformControlsDragStartMessage", "name": "/goal_gizmo"},
            {
                "type": "TransformControlsUpdateMessage",
                "name": "/goal_gizmo",
                "wxyz": (1.0, 0.0, 0.0, 0.0),
                "position": (bad, bad, 0.05),
            },
            {"type": "TransformControlsDragEndMessage", "name": "/goal_gizmo"},
        ):
            client.send(message)
        assert wait_for(partial(lambda n: refusals(client) > n, told)), "the sender was told"
        settle(app)
        assert running_sim(app).goal == goal
        assert wait_for(lambda: math.isfinite(_gizmo_x(app)))
    assert app.alive and app.faults.count == faults


def test_a_browser_changes_values_only_not_a_widgets_insides(live: Live) -> None:
    """viser copies any field a GUI update names onto the widget: callbacks and internals are
    not the browser's to set (viser's client only ever sends `value`)."""
    app, client = live
    speed, play = app.panel.speed, app.panel.play
    faults, callbacks = app.faults.count, len(speed._impl.update_cb)
    for handle, field in ((speed, "update_cb"), (play, "gui_api"), (speed, "removed")):
        client.send({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {field: []}})
    settle(app)
    assert len(speed._impl.update_cb) == callbacks and not speed._impl.removed
    told = refusals(client)
    client.set_gui_value(speed, 1e9)
    assert wait_for(lambda: refusals(client) > told) and wait_for(lambda: speed.value == speed.max)
    for _ in range(2):
        app.run_in_sim_thread(app.toggle_play)
        settle(app)
    assert app.playing and app.faults.count == faults


def test_a_pedestrian_dragged_to_nan_stays_put(live: Live) -> None:
    """A drag whose pointer is not a point (NaN) moves nobody and faults nothing."""
    app, client = live
    sim = running_sim(app)
    px, py = sim.result.points[len(sim.result.points) // 2]
    assert app.submit(AddPedestrian(float(px), float(py), name="visitor", mode="manual"))
    settle(app)
    assert wait_for(lambda: len(app.scene._ped_xy) == len(sim.crowd) == 1), "someone to drag"
    faults = app.faults.count
    name = sim.crowd.names[0]
    x, y = (float(v) for v in sim.crowd[name].position)
    node = app.scene._ped_bodies.handle.name
    for phase, end in (
        ("start", (x, y, 1.0)),
        ("update", (math.nan,) * 3),
        ("end", (math.nan,) * 3),
    ):
        client.send(
            {
                "type": "SceneNodeDragMessage",
                "phase": phase,
                "name": node,
                "instance_index": 0,
                "start_position": (x, y, 1.0),
                "start_screen_pos": (0.5, 0.5),
                "end_position": end,
                "end_screen_pos": (0.5, 0.5),
                "button": "left",
                "modifier": None,
            }
        )
    settle(app)
    assert app.alive and app.faults.count == faults
    assert all(math.isfinite(v) for v in sim.crowd[name].position)

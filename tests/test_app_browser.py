"""The live app in real headless Chromium: it renders offline, clicks edit the world, drags
move people, Play drives the AGV, and two browsers share one world."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from browser import (
    bytes_sent,
    bytes_sent_by_peer,
    canvas_box,
    canvas_is_blank,
    canvas_pixels,
    click_world,
    drag_world,
    open_viser,
    wait_for,
    world_to_canvas,
)
from live_helpers import client_view, running_sim
from numpy.typing import NDArray
from playwright.sync_api import Browser, Page
from viser import ClientHandle

from medagv_viz.app import LiveApp
from medagv_viz.app._legend import LEGEND, legend_swatches
from medagv_viz.app._scene import LABEL_MIN_PX_PER_M, floor_px_per_metre
from medagv_viz.sessions import export_session, load_session
from medagv_viz.simulation import SetAgvPose, SimConfig
from medagv_viz.ward import bundled_maps_dir, load_ward

MAPS = bundled_maps_dir()


@pytest.fixture
def app(tmp_path: Path) -> Iterator[LiveApp]:
    live = LiveApp(
        load_ward(MAPS / "hospital_ward.toml"),
        port=0,
        config=SimConfig(seed=0),
        maps_dir=MAPS,
        record_dir=tmp_path / "recordings",
        autoplay=False,
        record_on_start=False,  # recordings are started by the tests that want them
    )
    live.start()
    assert live.ready.wait(120), "the planner did not get ready"
    yield live
    live.stop()


def _path_cells(app: LiveApp) -> np.ndarray:
    return running_sim(app).result.cells.copy()


def test_page_loads_offline_and_renders(app: LiveApp, page: Page) -> None:
    page.route(
        "**/*",
        lambda route: route.continue_() if "127.0.0.1" in route.request.url else route.abort(),
    )
    open_viser(page, app.port, app.server, collapse_panel=False)
    wait_for(lambda: not canvas_is_blank(page), 20.0, "the canvas to show the ward")
    assert page.get_by_text("hospital_ward.toml").count() >= 1


def test_click_on_the_floor_adds_an_obstacle_and_the_path_changes(app: LiveApp, page: Page) -> None:
    client = open_viser(page, app.port, app.server)
    app.panel.radius.value = 0.4  # type: ignore[misc]
    before = _path_cells(app)
    x, y = running_sim(app).result.points[len(before) // 3]
    t0 = time.perf_counter()
    click_world(page, client, float(x), float(y))
    wait_for(lambda: len(running_sim(app).user_obstacles) == 1, 10.0, "the obstacle to be added")
    wait_for(lambda: not np.array_equal(_path_cells(app), before), 10.0, "a new path")
    print(f"click-to-new-path: {(time.perf_counter() - t0) * 1e3:.0f} ms")
    (circle,) = running_sim(app).user_obstacles.values()
    assert abs(circle.x - x) < 0.2 and abs(circle.y - y) < 0.2 and circle.radius == 0.4
    assert running_sim(app).result.reachable
    gaps = np.hypot(*(running_sim(app).result.points - (circle.x, circle.y)).T)
    assert gaps.min() > circle.radius


def _wave_pixels(page: Page, before: np.ndarray) -> int:
    """Pixels that turned to the wavefront's blue (lowered) or orange (raised) since `before`."""
    now = canvas_pixels(page).astype(int)
    changed = np.abs(now - before).max(axis=2) > 40
    r, b = now[..., 0], now[..., 2]
    blue = (b - r > 100) & (b > 180)
    orange = (r - b > 120) & (r > 200)
    return int((changed & (blue | orange)).sum())


def test_paused_click_shows_the_wavefront_for_seconds_at_little_cost(
    app: LiveApp, page: Page
) -> None:
    client = open_viser(page, app.port, app.server)
    wait_for(lambda: not canvas_is_blank(page), 20.0, "the first frame")
    time.sleep(1.0)  # let the first frame's messages drain
    before = canvas_pixels(page).astype(int)
    replans = len(running_sim(app).replan_log)
    sent0 = bytes_sent(app.port)
    path = running_sim(app).result.points
    x, y = (float(v) for v in path[len(path) // 2])
    click_world(page, client, x, y)
    wait_for(lambda: len(running_sim(app).replan_log) > replans, 10.0, "the replan")
    expanded = running_sim(app).replan_log[-1][2]
    assert expanded > 1000  # a wavefront worth seeing
    wait_for(lambda: _wave_pixels(page, before) > 2000, 20.0, "the wavefront on screen")
    seen = time.monotonic()
    counts = []
    while time.monotonic() - seen < 1.5:
        counts.append(_wave_pixels(page, before))
    counts.append(_wave_pixels(page, before))
    sent = bytes_sent(app.port) - sent0
    print(f"{expanded} expansions; wavefront pixels {counts}; {sent / 1e3:.0f} kB sent")
    assert min(counts) > 2000, f"the wavefront vanished within 1.5 s: {counts}"
    assert sent <= 2_000_000, f"{sent} bytes to the browser for one replan"


VISER_PASSIVE_ERROR = "Unable to preventDefault inside passive event listener invocation."
"""What viser 1.1.1's client logs at the start of every drag of a node with a drag callback:
its scene node's onPointerDown (SceneTree.tsx) calls preventDefault in react-three-fiber's
passive pointerdown listener. Harmless (the canvas has touch-action: none) and not ours."""


def test_drag_moves_a_pedestrian(app: LiveApp, page: Page) -> None:
    """...and the page logs no error of ours on the way (only viser's own, above)."""
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    client = open_viser(page, app.port, app.server)
    sim = running_sim(app)
    name = sim.crowd.names[0]
    x0, y0 = sim.crowd[name].position
    target = (x0 + 2.0, y0)
    drag_world(page, client, (x0, y0, 1.0), (target[0], target[1], 1.0))
    wait_for(lambda: abs(sim.crowd[name].position[0] - target[0]) < 0.5, 10.0, "the drag")
    assert abs(sim.crowd[name].position[1] - y0) < 0.5
    time.sleep(0.5)
    assert [e for e in errors if e != VISER_PASSIVE_ERROR] == [], errors


def test_play_makes_the_agv_move(app: LiveApp, page: Page) -> None:
    open_viser(page, app.port, app.server, collapse_panel=False)
    x0, y0 = running_sim(app).agv.x, running_sim(app).agv.y
    time.sleep(1.0)
    assert (running_sim(app).agv.x, running_sim(app).agv.y) == (x0, y0)  # paused: no motion
    page.get_by_role("button", name="Play").click()
    wait_for(
        lambda: abs(running_sim(app).agv.x - x0) + abs(running_sim(app).agv.y - y0) > 0.3,
        15.0,
        "the AGV to move",
    )


def test_two_pages_see_each_others_edits(app: LiveApp, browser: Browser) -> None:
    pages = [
        browser.new_context(viewport={"width": 1000, "height": 700}).new_page() for _ in range(2)
    ]
    clients = [open_viser(p, app.port, app.server) for p in pages]
    path = running_sim(app).result.points
    spots = [path[len(path) // 6], path[len(path) // 3]]
    for index in range(2):
        other = pages[1 - index]
        before = canvas_pixels(other).astype(int)
        x, y = (float(v) for v in spots[index])
        click_world(pages[index], clients[index], x, y)
        wait_for(
            partial(lambda n: len(running_sim(app).user_obstacles) == n + 1, index),
            10.0,
            "the edit",
        )

        def changed(other: Page = other, before: NDArray[np.int_] = before) -> bool:
            return np.abs(canvas_pixels(other).astype(int) - before).sum() > 1000

        wait_for(changed, 15.0, "the other page to show the edit")
    for p in pages:
        p.context.close()


def test_record_then_replay_gives_the_same_hash(app: LiveApp, page: Page, tmp_path: Path) -> None:
    from medagv_viz.sessions import Replayer

    client = open_viser(page, app.port, app.server, collapse_panel=False)
    page.get_by_role("button", name="Record").click()
    wait_for(lambda: app.recording is not None, 10.0, "recording to start")
    page.get_by_role("button", name="Play").click()
    wait_for(lambda: running_sim(app).time > 2.0, 20.0, "the simulation to run")
    page.locator("[data-testid=floating-panel] .tabler-icon-minus").first.click()
    path = running_sim(app).result.points
    x, y = (float(v) for v in path[len(path) // 4])
    click_world(page, client, x, y)
    wait_for(lambda: len(running_sim(app).user_obstacles) == 1, 10.0, "the click's obstacle")
    app.run_in_sim_thread(app.toggle_play)  # pause for the drag: people stand still
    wait_for(lambda: not app.playing, 5.0, "pause")
    name = running_sim(app).crowd.names[1]
    px, py = running_sim(app).crowd[name].position
    drag_world(page, client, (px, py, 1.0), (px + 1.0, py, 1.0))
    wait_for(lambda: abs(running_sim(app).crowd[name].position[0] - px - 1.0) < 0.5, 10.0, "drag")
    app.run_in_sim_thread(app.toggle_play)
    time.sleep(1.0)
    app.run_in_sim_thread(app.toggle_play)
    wait_for(lambda: not app.playing, 5.0, "pause")
    app.run_in_sim_thread(app.toggle_recording)
    wait_for(lambda: app.recording is None, 20.0, "the recording to be written")
    original = running_sim(app).outcome().trajectory_sha256
    (log,) = (tmp_path / "recordings").glob("*.jsonl")
    session = load_session(log)
    kinds = {type(e).__name__ for _, _, e in session.edits}
    assert {"AddObstacle", "MovePedestrian"} <= kinds
    assert Replayer(session).run().trajectory_sha256 == original
    assert log.with_suffix(".viser").stat().st_size > 1000
    assert log.with_suffix(".html").stat().st_size > 100_000
    # the panel names the export commands, and a live recording exports to the same run
    assert (
        f"medagv-viz export {log} {log.with_suffix('.mcap')}" in app.panel.recording_status.content
    )
    assert export_session(log, tmp_path / "live.mcap").trajectory_sha256 == original


_PANEL_BOX = """() => {
  const r = document.querySelector('[data-testid=floating-panel]').getBoundingClientRect();
  return {x: r.x, y: r.y, width: r.width, height: r.height};
}"""


_INPUT_VALUES = "() => Array.from(document.querySelectorAll('input'), (i) => i.value)"


def _dark_box(pixels: np.ndarray) -> tuple[int, int, int, int, np.ndarray]:
    """Bounding box (u0, u1, v0, v1) of the wall-dark pixels, and their mask."""
    dark = pixels.astype(int).max(axis=2) < 110
    # Columns and rows with a run of wall: labels and the corner axes gizmo have fewer.
    us, vs = np.nonzero(dark.sum(axis=0) > 40)[0], np.nonzero(dark.sum(axis=1) > 40)[0]
    return int(us[0]), int(us[-1]), int(vs[0]), int(vs[-1]), dark


def test_whole_ward_is_visible_left_of_the_panel(app: LiveApp, browser: Browser) -> None:
    page = browser.new_context(viewport={"width": 1600, "height": 950}).new_page()
    client = open_viser(page, app.port, app.server, collapse_panel=False)
    _assert_whole_ward_left_of_the_panel(app, page, client)
    page.context.close()


def test_every_browser_is_fitted_to_its_own_canvas(app: LiveApp, browser: Browser) -> None:
    """Three browsers at 1000 x 700 connect one after another: each sees the whole ward left
    of its panel. viser's client can apply the server's initial camera (fitted to 1600 x 950)
    after the fit sent on connection; the app fits again then (1 to 3 of 8 connections here)."""
    pages = [
        browser.new_context(viewport={"width": 1000, "height": 700}).new_page() for _ in range(3)
    ]
    for page in pages:
        client = open_viser(page, app.port, app.server, collapse_panel=False)
        _assert_whole_ward_left_of_the_panel(app, page, client)
    for page in pages:
        page.context.close()


def _assert_whole_ward_left_of_the_panel(app: LiveApp, page: Page, client: ClientHandle) -> None:
    wait_for(lambda: not canvas_is_blank(page), 20.0, "the ward")
    panel = page.evaluate(_PANEL_BOX)
    # The legend lies below this wide ward: judge the walls on the rows above it.
    x0, _, _, legend_top = app.legend.layout.box
    above = int(world_to_canvas(client, page, x0, legend_top)[1] - canvas_box(page)["y"])
    u0, u1, v0, v1, dark = _dark_box(canvas_pixels(page)[:above])
    # Both outer side walls: full-height dark columns at the left and right ends of the ward,
    # and the right one clear of the panel.
    assert u0 > 0 and u1 < panel["x"], f"walls span u {u0}..{u1}, panel from {panel['x']}"
    for u in (u0, u1):
        assert dark[v0 : v1 + 1, u : u + 3].any(axis=1).mean() > 0.9
    frame = app.ward.frame
    for x in (frame.origin[0], frame.origin[0] + frame.width_m):
        ux, _ = world_to_canvas(client, page, x, frame.origin[1] + frame.height_m / 2)
        assert 0 < ux < panel["x"]


def test_two_browsers_keep_their_own_tools(app: LiveApp, browser: Browser) -> None:
    pages = [
        browser.new_context(viewport={"width": 1000, "height": 700}).new_page() for _ in range(2)
    ]
    clients = [open_viser(p, app.port, app.server, collapse_panel=False) for p in pages]
    views = [client_view(app, c.client_id) for c in clients]
    views[0].tool.value = "Set goal"  # type: ignore[misc]  # what picking it in browser A's dropdown does
    wait_for(lambda: "Set goal" in pages[0].evaluate(_INPUT_VALUES), 10.0, "A's dropdown")
    assert app.views.tool(clients[1].client_id) == "Add obstacle"
    assert "Add obstacle" in pages[1].evaluate(_INPUT_VALUES)
    assert "Set goal" not in pages[1].evaluate(_INPUT_VALUES)
    app.panel.radius.value = 0.4  # type: ignore[misc]
    path = running_sim(app).result.points
    bx, by = (float(v) for v in path[len(path) // 3])
    click_world(pages[1], clients[1], bx, by)  # B: an obstacle
    wait_for(lambda: len(running_sim(app).user_obstacles) == 1, 10.0, "B's obstacle")
    readout = views[1].readout.content.split()
    assert readout[0] == "x" and abs(float(readout[1]) - bx) < 0.2  # B's readout, not A's
    assert not views[0].readout.content.startswith("x ")
    gx, gy = app.ward.places["lab"]
    click_world(pages[0], clients[0], gx, gy)  # A: the goal
    wait_for(lambda: np.hypot(*np.subtract(running_sim(app).goal, (gx, gy))) < 0.2, 10.0, "goal")
    assert len(running_sim(app).user_obstacles) == 1
    for p in pages:
        p.context.close()


def test_paint_drag_adds_a_line_of_obstacles_and_clear_mine_removes_them(
    app: LiveApp, page: Page
) -> None:
    client = open_viser(page, app.port, app.server, collapse_panel=False)
    view = client_view(app, client.client_id)
    view.tool.value = "Paint obstacles (drag)"  # type: ignore[misc]
    app.panel.radius.value = 0.3  # type: ignore[misc]
    start, end = (17.0, 3.0), (21.0, 3.0)  # an empty stretch of the lower room's floor
    drag_world(page, client, (*start, 0.0), (*end, 0.0), steps=6)
    wait_for(lambda: len(running_sim(app).user_obstacles) >= 8, 15.0, "a line of obstacles")
    circles = list(running_sim(app).user_obstacles.values())
    xs = np.array([c.x for c in circles])
    ys = np.array([c.y for c in circles])
    assert np.abs(ys - start[1]).max() < 0.3  # on the line
    assert xs.min() < start[0] + 0.5 and xs.max() > end[0] - 0.8  # along all of it
    gaps = np.diff(np.sort(xs))
    assert gaps.max() <= 2 * 0.3 + 0.05  # touching: a wall, not a dotted line
    page.get_by_role("button", name="Clear my obstacles").click()
    wait_for(lambda: len(running_sim(app).user_obstacles) == 0, 10.0, "my obstacles cleared")


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def test_pose_and_nav_goal_drags_and_the_measure_tool(app: LiveApp, page: Page) -> None:
    """RViz's 2D Pose Estimate and 2D Nav Goal by dragging on the floor, then a measurement
    between two clicks, all in one browser."""
    client = open_viser(page, app.port, app.server, collapse_panel=False)
    view = client_view(app, client.client_id)
    sim = running_sim(app)
    start, end = (17.0, 3.0), (19.0, 5.0)  # the lower room's empty floor
    clear = sim.truth.surface_distance(np.array([start[0]]), np.array([start[1]]))[0]
    assert clear > app.ward.agv.radius + 0.3
    view.tool.value = "2D Pose Estimate (drag)"  # type: ignore[misc]
    drag_world(page, client, (*start, 0.0), (*end, 0.0), steps=4)

    def posed() -> bool:
        agv = running_sim(app).agv
        return bool(np.hypot(agv.x - start[0], agv.y - start[1]) < 0.15)

    wait_for(posed, 15.0, "the AGV at the drag's start")
    assert abs(_wrap(running_sim(app).agv.yaw - np.pi / 4)) < 0.1  # heading: the drag's direction
    frame = app.ward.frame
    cell = frame.world_to_cell(running_sim(app).agv.x, running_sim(app).agv.y)
    wait_for(lambda: tuple(running_sim(app).result.cells[0]) == cell, 10.0, "a plan from there")

    view.tool.value = "2D Nav Goal (drag)"  # type: ignore[misc]
    gx, gy = app.ward.places["lab"]
    drag_world(page, client, (gx, gy, 0.0), (gx - 1.5, gy, 0.0), steps=4)
    wait_for(lambda: np.hypot(*np.subtract(running_sim(app).goal, (gx, gy))) < 0.15, 10.0, "goal")
    goal_yaw = running_sim(app).goal_yaw
    assert goal_yaw is not None and abs(_wrap(goal_yaw - np.pi)) < 0.1  # dragged west

    view.tool.value = "Measure"  # type: ignore[misc]
    a, b = (17.0, 3.0), (21.0, 6.0)
    click_world(page, client, *a)
    wait_for(lambda: "second point" in view.measure.content, 10.0, "the first point")
    click_world(page, client, *b)
    wait_for(lambda: " m**" in view.measure.content, 10.0, "the distance")
    shown = float(view.measure.content.split("**")[1].split()[0])
    assert abs(shown - 5.0) < 0.1
    wait_for(lambda: f"{shown:.2f} m" in page.inner_text("body"), 10.0, "the page's readout")


def _weight_boxes(page: Page) -> list[str]:
    """The a, b, c, d boxes as the page shows them: the four inputs after the preset's."""
    values = page.evaluate(_INPUT_VALUES)
    at = max(i for i, v in enumerate(values) if v in ("improved", "traditional", "astar"))
    return values[at + 1 : at + 5]


def test_choosing_a_preset_shows_the_weights_it_plans_with(app: LiveApp, page: Page) -> None:
    open_viser(page, app.port, app.server, collapse_panel=False)
    own = app.ward.planner.weights
    assert own[2] > 0 and own[3] > 0  # the ward plans with turn and threat terms
    model = running_sim(app).model
    assert tuple(float(v) for v in _weight_boxes(page)) == (model.a, model.b, model.c, model.d)
    values = page.evaluate(_INPUT_VALUES)
    page.locator("input").nth(values.index("improved")).click()
    page.get_by_role("option", name="traditional").click()
    wait_for(lambda: app.panel.preset.value == "traditional", 10.0, "the preset choice")
    wait_for(lambda: _weight_boxes(page)[2:] == ["0", "0"], 10.0, "c = d = 0 on the page")
    apply = page.get_by_role("button", name="Apply changed planner settings")
    apply.click()
    wait_for(lambda: app.planner_panel.in_use()[0] == "traditional", 10.0, "the new preset")
    model = running_sim(app).model
    shown = tuple(float(v) for v in _weight_boxes(page))
    assert (model.a, model.b, model.c, model.d) == shown == (*own[:2], 0.0, 0.0)
    wait_for(
        lambda: page.get_by_role("button", name="Apply planner settings").is_disabled(),
        10.0,
        "Apply to show nothing left to apply",
    )


def test_a_pedestrian_dragged_into_a_wall_stops_on_its_near_side(app: LiveApp, page: Page) -> None:
    client = open_viser(page, app.port, app.server)
    sim, frame, occupied = running_sim(app), app.ward.frame, app.ward.occupied
    for name in sim.crowd.names:  # someone with a wall straight above, within 3 m
        px, py = sim.crowd[name].position
        row, col = frame.world_to_cell(px, py)
        above = np.flatnonzero(occupied[row:, col])
        if len(above) and above[0] * frame.resolution < 3.0:
            break
    else:
        pytest.fail("no pedestrian below a wall")
    wall_row = row + int(above[0])
    wall_y = frame.origin[1] + wall_row * frame.resolution  # the wall's lower face
    beyond = wall_y + 1.0
    assert not occupied[frame.world_to_cell(px, beyond)]  # the room behind the wall
    drag_world(page, client, (px, py, 1.0), (px, beyond, 1.0), steps=6)

    def settled() -> bool:
        return not sim.crowd[name].held and abs(sim.crowd[name].position[1] - py) > 0.2

    wait_for(settled, 10.0, "the drag to end")
    x, y = sim.crowd[name].position
    radius = sim.crowd[name].radius
    assert y < wall_y - radius + 0.06, f"{name} at y {y:.2f}, wall from {wall_y:.2f}"
    assert sim.truth.distance[frame.world_to_cell(x, y)] >= radius - 0.06


def test_time_waits_for_the_first_browser(tmp_path: Path, page: Page) -> None:
    live = LiveApp(
        load_ward(MAPS / "hospital_ward.toml"), port=0, config=SimConfig(seed=0), autoplay=True
    )
    live.start()
    try:
        assert live.ready.wait(120), "the planner did not get ready"
        time.sleep(1.0)
        assert running_sim(live).time == 0.0  # playing, but nobody is watching yet
        open_viser(page, live.port, live.server)
        wait_for(lambda: running_sim(live).time > 0.3, 15.0, "time to run once a browser is here")
    finally:
        live.stop()


def test_a_headless_app_runs_without_a_browser_when_asked() -> None:
    """`wait_for_browser=False` (headless recording): the clock runs with nobody watching."""
    live = LiveApp(
        load_ward(MAPS / "paper_100.toml"),
        port=0,
        config=SimConfig(seed=0),
        autoplay=True,
        wait_for_browser=False,
    )
    live.start()
    try:
        assert live.ready.wait(120), "the planner did not get ready"
        assert not live.server.get_clients()
        wait_for(lambda: running_sim(live).time > 0.3, 15.0, "time to run with no browser")
    finally:
        live.stop()


def test_map_switch_refits_the_view_and_shows_the_maps_planner(
    app: LiveApp, browser: Browser
) -> None:
    page = browser.new_context(viewport={"width": 1600, "height": 950}).new_page()
    client = open_viser(page, app.port, app.server, collapse_panel=False)
    app.views.show_measure(client.client_id, (17.0, 3.0), (21.0, 3.0))  # on the old floor
    app.panel.map_picker.value = "paper_100.toml"  # type: ignore[misc]  # as choosing it in the Session folder does

    def switched() -> bool:
        source = app.ward.source
        assert source is not None
        return source.name == "paper_100.toml" and running_sim(app).ward is app.ward

    wait_for(switched, 60.0, "the switch")
    wait_for(lambda: app.planner_panel.in_use()[1] == app.ward.planner, 10.0, "its planner")
    view = client_view(app, client.client_id)
    assert not view.measure_nodes and not view.measure.visible  # the old floor's measurement
    assert tuple(float(w.value) for w in app.panel.weights) == app.ward.planner.weights
    panel = page.evaluate(_PANEL_BOX)
    frame = app.ward.frame

    def fitted() -> bool:
        us = [
            world_to_canvas(client, page, x, frame.origin[1] + frame.height_m / 2)[0]
            for x in (frame.origin[0], frame.origin[0] + frame.width_m)
        ]
        return min(us) > 0 and max(us) < panel["x"]

    wait_for(fitted, 15.0, "the new map to fill the canvas left of the panel")
    page.context.close()


def _legend_swatches_on_screen(app: LiveApp, page: Page, client: ClientHandle) -> list[str]:
    """The legend's swatches whose colour shows at their place on the canvas (within 14
    levels, best pixel of the 3 x 3 around the centre), after asserting that each lies on
    the canvas left of the control panel."""
    panel = page.evaluate(_PANEL_BOX)
    box = canvas_box(page)
    pixels = canvas_pixels(page).astype(int)
    seen = []
    for name, (x, y), rgb in legend_swatches(app.legend.layout):
        u, v = world_to_canvas(client, page, x, y)
        assert box["x"] < u < panel["x"] and box["y"] < v < box["y"] + box["height"], name
        col, row = int(u - box["x"]), int(v - box["y"])
        near = pixels[row - 1 : row + 2, col - 1 : col + 2].reshape(-1, 3)
        if np.abs(near - rgb).max(axis=1).min() <= 14:
            seen.append(name)
    return seen


def test_the_legend_is_on_the_canvas_follows_map_switches_and_hides(
    app: LiveApp, browser: Browser
) -> None:
    """Every legend swatch (all entries, the threat scale's ends and middle, the infinite
    swatch) shows in its colour where the legend lies, left of the panel at 1600 x 950, on the
    first view and after a map switch; hidden by the browser's checkbox, none shows."""
    page = browser.new_context(viewport={"width": 1600, "height": 950}).new_page()
    client = open_viser(page, app.port, app.server, collapse_panel=False)
    everything = [name for name, _, _ in legend_swatches(app.legend.layout)]
    assert len(everything) == len(LEGEND) + 4
    wait_for(
        lambda: _legend_swatches_on_screen(app, page, client) == everything,
        20.0,
        "every legend swatch on the first view",
    )
    ward = app.ward.frame
    assert app.legend.layout.box[3] <= ward.origin[1]  # below the wide hospital ward
    app.panel.map_picker.value = "paper_100.toml"  # type: ignore[misc]  # as choosing it in the Session folder does
    wait_for(lambda: app.ward.frame.width_m == 100.0, 60.0, "the switch")
    square = app.ward.frame
    wait_for(  # the switch sets the ward first, then lays the legend out for it
        lambda: app.legend.layout.x0 >= square.origin[0] + square.width_m,
        10.0,
        "the legend right of the square map",
    )
    wait_for(
        lambda: _legend_swatches_on_screen(app, page, client) == everything,
        30.0,
        "every legend swatch after the map switch",
    )
    view = client_view(app, client.client_id)
    view.legend.value = False  # type: ignore[misc]  # as unticking "Legend on the canvas" does
    wait_for(lambda: _legend_swatches_on_screen(app, page, client) == [], 20.0, "the legend hidden")
    page.context.close()


def _ward_pixels(app: LiveApp, page: Page, client: ClientHandle) -> NDArray[np.int64]:
    """The canvas pixels over the ward (not the legend beside it, whose swatches have every
    layer's colour)."""
    f, box = app.ward.frame, canvas_box(page)
    u0, v0 = world_to_canvas(client, page, f.origin[0], f.origin[1] + f.height_m)
    u1, v1 = world_to_canvas(client, page, f.origin[0] + f.width_m, f.origin[1])
    px = canvas_pixels(page).astype(np.int64)
    rows = slice(max(0, int(v0 - box["y"])), int(v1 - box["y"]))
    cols = slice(max(0, int(u0 - box["x"])), int(u1 - box["x"]))
    return px[rows, cols]


def _band_green(app: LiveApp, page: Page, client: ClientHandle) -> float:
    """How much of the wavefront's green band along the new path shows on the ward: the
    green excess (g - max(r, b), where above 40) summed. Antialiasing conserves it when the
    view settles by a pixel, which a count of green pixels along a 2 px band does not. No
    other layer, the threat map's yellows and reds included, is that green."""
    ward = _ward_pixels(app, page, client)
    excess = ward[..., 1] - np.maximum(ward[..., 0], ward[..., 2])
    return float(excess[excess > 40].sum())


def test_each_browser_sets_its_own_layer_opacity(app: LiveApp, browser: Browser) -> None:
    """Browser A sets the threat map's and the wavefront's opacity to 0 for itself: they go
    from A's canvas and stay on B's; A sets them back and sees them again. Judged on the
    pixels where each layer shows (same canvas size, so the same pixels in both)."""
    pages = [
        browser.new_context(viewport={"width": 1000, "height": 700}).new_page() for _ in range(2)
    ]
    # open_viser pins the pixel ratio: viser's client lowers it after slow frames (a re-sent
    # threat image on a loaded machine), which blurred A's thin band to ~30 % of its green.
    clients = [open_viser(p, app.port, app.server) for p in pages]
    views = [client_view(app, c.client_id) for c in clients]
    wait_for(lambda: not canvas_is_blank(pages[1]), 20.0, "the ward")
    time.sleep(1.0)

    def shot(page: Page) -> NDArray[np.int64]:
        return canvas_pixels(page).astype(np.int64)

    def off(page: Page, like: NDArray[np.int64], where: NDArray[np.bool_]) -> float:
        """Median colour difference from `like` over the pixels `where`, each against the
        best of its 3 x 3 neighbours in `like` (the view may settle by a pixel)."""
        now = shot(page)
        best = np.full(now.shape[:2], 255)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                moved = np.roll(np.roll(like, dy, axis=0), dx, axis=1)
                best = np.minimum(best, np.abs(now - moved).max(axis=2))
        return float(np.median(best[where]))

    plain = [shot(p) for p in pages]  # no threat map yet
    app.panel.layers["Threat heat map"].value = True  # type: ignore[misc]  # as ticking it in Layers does

    def threat_masks() -> list[NDArray[np.bool_]] | None:
        masks = [np.abs(shot(p) - b).max(axis=2) > 30 for p, b in zip(pages, plain, strict=True)]
        return masks if all(m.sum() > 2000 for m in masks) else None

    found = wait_for(threat_masks, 20.0, "the threat map in both")
    assert found is not None
    threat = found
    time.sleep(1.0)
    shown = [shot(p) for p in pages]
    views[0].opacity["threat"].value = 0.0  # type: ignore[misc]  # as A's slider in "My layer opacity" does
    wait_for(lambda: off(pages[0], plain[0], threat[0]) < 5, 20.0, "A's threat map to go")
    assert off(pages[1], shown[1], threat[1]) < 5  # B still sees it
    assert app.scene.wavefront.showing
    # The wavefront by its green band along the path (A's and B's views need not be
    # fitted alike: each is judged against itself).
    green = [partial(_band_green, app, p, c) for p, c in zip(pages, clients, strict=True)]
    band = [g() for g in green]
    assert min(band) > 0 and min(band) > 0.95 * max(band), band  # the same first view
    views[0].opacity["wavefront"].value = 0.0  # type: ignore[misc]
    wait_for(lambda: green[0]() < 0.2 * band[0], 20.0, "A's wavefront to go")
    assert green[1]() > 0.95 * band[1]  # B's wavefront stays
    views[0].opacity["threat"].value = 1.0  # type: ignore[misc]  # A's sliders back up
    views[0].opacity["wavefront"].value = 0.8  # type: ignore[misc]
    wait_for(lambda: off(pages[0], shown[0], threat[0]) < 5, 20.0, "A's threat map back")
    wait_for(lambda: green[0]() > 0.95 * band[0], 20.0, "A's wavefront back")  # was ~1 %
    assert green[1]() > 0.95 * band[1]  # B saw it all along
    for p in pages:
        p.context.close()


def _smoothed_path_pixels(app: LiveApp, page: Page, client: ClientHandle) -> int:
    """Ward pixels in the smoothed path's pink as it shows (231, 130, 175)."""
    px = _ward_pixels(app, page, client)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return int(((r > 200) & (g > 100) & (g < 160) & (b > 145) & (b < 205)).sum())


def test_a_pose_set_after_the_mission_leaves_no_old_path(app: LiveApp, page: Page) -> None:
    """Once the mission is done, a 2D Pose Estimate moves the AGV without a replan (nothing
    is left to drive to): the finished mission's path no longer starts at the AGV, so none
    is drawn any more (it was, up to the pose)."""
    client = open_viser(page, app.port, app.server)
    sim = running_sim(app)

    def whole_mission() -> None:
        sim.run(600.0)

    app.run_in_sim_thread(whole_mission)  # at once: the view then draws its ~1000 replans
    wait_for(lambda: sim.mode == "done", 120.0, "the mission to be done")
    wait_for(lambda: _smoothed_path_pixels(app, page, client) > 300, 20.0, "the last path")
    drawn = _smoothed_path_pixels(app, page, client)
    replans = len(sim.replan_log)
    sx, sy = app.ward.places["start"]
    assert app.submit(SetAgvPose(sx, sy, 0.0))
    wait_for(lambda: abs(sim.agv.x - sx) + abs(sim.agv.y - sy) < 1e-6, 90.0, "the new pose")
    # The goal's pin and ring keep a few pinkish edge pixels.
    wait_for(lambda: _smoothed_path_pixels(app, page, client) < drawn / 5, 20.0, "no path")
    assert len(sim.replan_log) == replans and sim.mode == "done"


def _name_pixels(app: LiveApp, page: Page, client: ClientHandle) -> dict[str, int]:
    """For each pedestrian whose name would lie inside the canvas: the pixels of a label's
    white card (254, 254, 253) where its name goes, just right of its head. Nothing else
    there is that white: the floor is 246, 246, 243 (unlit image), grid lines darker."""
    box, px = canvas_box(page), canvas_pixels(page).astype(np.int64)
    card = px.min(axis=2) >= 252
    f = app.ward.frame  # the canvas beyond the ward is white too: judge on the floor only
    right, _ = world_to_canvas(client, page, f.origin[0] + f.width_m, f.origin[1])
    width = min(card.shape[1], int(right - box["x"]))
    sim, counts = running_sim(app), {}
    for name in sim.crowd.names:
        x, y = sim.crowd[name].position
        u, v = world_to_canvas(client, page, x + 0.3, y, 1.45)  # the label's anchor
        c, r = int(u - box["x"]), int(v - box["y"])
        if 0 <= c < width - 50 and 8 <= r < card.shape[0] - 8:
            counts[name] = int(card[r - 8 : r + 8, c : c + 50].sum())
    return counts


def _wheel_until(page: Page, client: ClientHandle, zoomed: Callable[[float], bool]) -> None:
    """Turn the mouse wheel (in for a negative step) over the canvas centre, as a user zooms,
    until the view's scale (px per metre) satisfies `zoomed`."""
    step = -300 if zoomed(1e9) else 300
    for _ in range(60):
        if zoomed(floor_px_per_metre(client.camera) or 0.0):
            return
        page.mouse.wheel(0, step)
        time.sleep(0.3)
    raise AssertionError(f"the wheel did not zoom the view to the scale wanted ({step:+})")


def test_pedestrian_names_show_in_a_browser_zoomed_in_and_only_there(
    app: LiveApp, browser: Browser
) -> None:
    """The whole-ward view shows no names (ten in a 3 m corridor overlapped); browser A zooms
    in with the mouse wheel and sees every pedestrian in view named, B at the whole ward still
    none; A zooms out and they go. A's zoom costs A one small message, B nothing."""
    pages = [
        browser.new_context(viewport={"width": 1000, "height": 700}).new_page() for _ in range(2)
    ]
    a = open_viser(pages[0], app.port, app.server)
    peers_a = set(bytes_sent_by_peer(app.port))
    b = open_viser(pages[1], app.port, app.server)
    for page in pages:
        wait_for(partial(lambda p: not canvas_is_blank(p), page), 20.0, "the ward")
    time.sleep(1.0)

    def unnamed(page: Page, client: ClientHandle) -> bool:
        counts = _name_pixels(app, page, client)
        return len(counts) >= 3 and max(counts.values()) < 10

    for page, client in zip(pages, (a, b), strict=True):
        assert (floor_px_per_metre(client.camera) or 0.0) < LABEL_MIN_PX_PER_M
        assert len(_name_pixels(app, page, client)) >= 8  # the whole corridor in view
        assert unnamed(page, client), _name_pixels(app, page, client)
    app.scene.centre_camera_on(a, 18.0, 11.7)  # over the corridor, as Follow AGV does
    wait_for(lambda: abs(a.camera.look_at[0] - 18.0) < 0.1, 10.0, "A's view on the corridor")
    time.sleep(1.0)
    before = bytes_sent_by_peer(app.port)
    pages[0].mouse.move(*world_to_canvas(a, pages[0], 18.0, 11.7))
    _wheel_until(pages[0], a, lambda scale: scale >= 1.4 * LABEL_MIN_PX_PER_M)
    time.sleep(1.5)
    after = bytes_sent_by_peer(app.port)
    to_a, to_b = (
        sum(after[p] - before.get(p, 0) for p in after if (p in peers_a) == mine)
        for mine in (True, False)
    )

    def named() -> dict[str, int]:
        counts = _name_pixels(app, pages[0], a)
        return counts if counts and min(counts.values()) >= 100 else {}

    names = wait_for(named, 10.0, "every name in A's view")
    print(f"A zoomed in: names {names}; sent to A {to_a} B, to B {to_b} B meanwhile")
    assert len(names) >= 2
    assert unnamed(pages[1], b)  # B: still none
    assert to_a - to_b < 1500  # a visibility message, not labels per browser
    _wheel_until(pages[0], a, lambda scale: scale < LABEL_MIN_PX_PER_M / 1.4)  # back out
    wait_for(partial(unnamed, pages[0], a), 10.0, "A's names to go")
    for page in pages:
        page.context.close()


def test_a_paused_view_sends_next_to_nothing(app: LiveApp, page: Page) -> None:
    """Paused, nothing changes, so nothing need go to the browser: the replan plot was re-sent
    four times a second (its arrays are sent whole), ~0.8 kB/s to every browser."""
    open_viser(page, app.port, app.server)
    wait_for(lambda: not canvas_is_blank(page), 20.0, "the ward")
    time.sleep(2.0)  # the first frame's messages drain
    sent0 = bytes_sent(app.port)
    time.sleep(4.0)
    sent = bytes_sent(app.port) - sent0
    print(f"{sent} B in 4 s paused")
    assert sent < 400, f"{sent} bytes to a paused view in 4 s"

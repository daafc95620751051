"""The live server never loses its simulation (issue 10, live cases 1, 2, 3 and 5), as a person
meets it: in headless Chromium, typing, clicking and pressing buttons in the page, and judged
by what the page shows (notifications, the values in the boxes, "Sim time" in the Metrics
folder). Values no GUI allows (NaN) go over the page's own viser websocket, which lives in a
Web Worker: the page's Worker constructor is wrapped before the client loads, so the test
posts to that worker exactly what the client posts when an input changes.

Oracles: the page's text, and the session log replayed by `Replayer` in a fresh simulation
(it must reach the hash the live run recorded)."""

from __future__ import annotations

import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from browser import click_world, open_viser, wait_for
from live_helpers import running_sim
from playwright.sync_api import Browser, Page

from medagv_viz.app import LiveApp
from medagv_viz.sessions import Replayer, load_session
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import load_ward

# Keep every Web Worker the page makes: viser's websocket client runs in one.
_KEEP_WORKERS = """(() => {
  const Native = window.Worker;
  window.__workers = [];
  window.Worker = function (...args) {
    const worker = new Native(...args);
    window.__workers.push(worker);
    return worker;
  };
  window.Worker.prototype = Native.prototype;
})();"""
# What viser's client posts to its websocket worker when an input changes.
_SEND_VALUE = """([uuid, value]) => {
  for (const worker of window.__workers) {
    worker.postMessage({type: 'send', message: {type: 'GuiUpdateMessage', uuid: uuid,
                                                updates: {value: value}}});
  }
}"""


@pytest.fixture
def app(tmp_path: Path) -> Iterator[LiveApp]:
    """The paper map, playing (time runs once a browser is connected), recording on demand."""
    ward = load_ward("paper_100")
    config = SimConfig(seed=1, preset=ward.planner.preset, planner=ward.planner)
    live = LiveApp(ward, port=0, config=config, record_dir=tmp_path, record_on_start=False)
    live.start()
    assert live.ready.wait(180), "the planner did not get ready"
    yield live
    live.stop()


def shown_time(page: Page) -> float:
    """The sim time the Metrics folder shows (-1 before it shows any)."""
    found = re.search(r"Sim time: ([\d.]+) s", page.inner_text("body"))
    return float(found.group(1)) if found else -1.0


def assert_time_runs(page: Page) -> None:
    """What a person sees when the simulation lives: the shown sim time moves on."""
    t0 = shown_time(page)
    wait_for(lambda: shown_time(page) > t0 + 0.3, 15.0, f"the shown sim time to pass {t0}")


def see(page: Page, text: str) -> None:
    """A notification (or any text) containing `text` is visible in the page."""
    page.get_by_text(text).first.wait_for(state="visible", timeout=15_000)


def path_point(app: LiveApp, fraction: float) -> tuple[float, float]:
    points = running_sim(app).result.points
    x, y = points[int(len(points) * fraction)]
    return float(x), float(y)


def test_weight_a_zero_then_apply_is_refused_in_the_page(app: LiveApp, page: Page) -> None:
    """Case 2: type 0 into "a (cost so far)", press Apply."""
    open_viser(page, app.port, app.server, collapse_panel=False)
    assert_time_runs(page)
    box = page.get_by_label("a (cost so far)")
    in_use = box.input_value()
    box.fill("0")
    page.get_by_role("button", name="Apply changed planner settings").click()
    see(page, "Planner settings refused")
    see(page, "a (cost so far) must be > 0")
    wait_for(lambda: box.input_value() == in_use, 10.0, f"the box to show the a in use ({in_use})")
    assert app.alive
    assert_time_runs(page)


def test_obstacle_on_the_path_then_record_replays_to_its_hash(
    app: LiveApp, page: Page, tmp_path: Path
) -> None:
    """Case 1: click the path (an obstacle), press Record, play a while, stop recording."""
    client = open_viser(page, app.port, app.server, collapse_panel=False)
    click_world(page, client, *path_point(app, 0.6))
    wait_for(lambda: running_sim(app).user_obstacles, 10.0, "the click's obstacle")
    page.get_by_role("button", name="Record").click()
    see(page, "Recording session-")
    assert_time_runs(page)
    page.get_by_role("button", name="Stop recording").click()
    see(page, "Recording saved")
    (log,) = tmp_path.glob("*.jsonl")
    session = load_session(log)
    assert type(session.edits[0][2]).__name__ == "AddObstacle"
    assert session.end_outcome is not None
    recorded = session.end_outcome["trajectory_sha256"]
    assert Replayer(session).run().trajectory_sha256 == recorded
    assert_time_runs(page)


def test_obstacle_and_goal_on_one_point_from_two_browsers(app: LiveApp, browser: Browser) -> None:
    """Case 3: browser A drops an obstacle where browser B sets the goal, in the same tick (the
    simulation thread is held for a moment so that both clicks land in one tick)."""
    pages = [browser.new_context(viewport={"width": 1000, "height": 700}).new_page() for _ in "AB"]
    try:
        clients = [open_viser(p, app.port, app.server, collapse_panel=False) for p in pages]
        tool = pages[1].get_by_label("Click tool")
        tool.click()
        pages[1].get_by_role("option", name="Set goal").click()
        wait_for(lambda: app.views.tool(clients[1].client_id) == "Set goal", 10.0, "B's tool")
        x, y = path_point(app, 0.7)
        goal = running_sim(app).goal
        gate = threading.Event()

        def hold() -> None:  # holds the simulation thread
            gate.wait(20.0)

        app.run_in_sim_thread(hold)
        time.sleep(0.2)
        queued = app._commands.qsize()
        click_world(pages[0], clients[0], x, y)
        click_world(pages[1], clients[1], x, y)
        wait_for(lambda: app._commands.qsize() >= queued + 2, 10.0, "both clicks to arrive")
        gate.set()
        see(pages[1], "Edit refused")
        see(pages[1], "inside an obstacle")
        sim = running_sim(app)
        assert len(sim.user_obstacles) == 1 and sim.goal == goal
        for page in pages:
            assert_time_runs(page)
    finally:
        for page in pages:
            page.context.close()


def test_speed_nan_or_huge_is_clamped_and_shown(app: LiveApp, page: Page) -> None:
    """Case 5: 1e9 typed into the Speed box, NaN sent over the page's own websocket."""
    page.add_init_script(_KEEP_WORKERS)
    open_viser(page, app.port, app.server, collapse_panel=False)
    speed = app.panel.speed
    box = page.locator(f"[id='{speed._impl.uuid}']").locator("xpath=..").locator("input[type=text]")
    assert page.evaluate("() => window.__workers.length") >= 1
    page.evaluate(_SEND_VALUE, [speed._impl.uuid, float("nan")])
    see(page, "Speed (x): value refused")
    see(page, "nan is outside")
    wait_for(lambda: box.input_value() == "1", 10.0, "the box to show the speed in use (1)")
    assert_time_runs(page)
    box.fill("1000000000")
    see(page, "1000000000.0 is outside")
    wait_for(lambda: box.input_value() == f"{speed.max:g}", 10.0, "the box to show the max")
    assert app.alive
    assert_time_runs(page)

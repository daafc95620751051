"""Retake the README's screenshots of the live view (first view, a paused edit with its
wavefront, the legend on the canvas, the corridor zoomed in with the pedestrians' names) in
headless Chromium, 1600 x 950, hospital ward, seed 0, at a fixed pixel ratio.

Run from the repository root: `python docs/screenshots.py` (needs the test extra: playwright
and /usr/bin/chromium, as the browser tests do)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from browser import (
    canvas_is_blank,
    click_world,
    launch_browser,
    open_viser,
    wait_for,
    world_to_canvas,
)
from playwright.sync_api import sync_playwright

from medagv_viz.app import LiveApp
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import bundled_maps_dir, load_ward

DOCS = Path(__file__).resolve().parent


def main() -> None:
    maps = bundled_maps_dir()
    app = LiveApp(
        load_ward(maps / "hospital_ward.toml"),
        port=0,
        config=SimConfig(seed=0),
        maps_dir=maps,
        autoplay=False,
    )
    app.start()
    assert app.ready.wait(120), "the planner did not get ready"
    try:
        with sync_playwright() as p:
            browser = launch_browser(p)
            page = browser.new_context(viewport={"width": 1600, "height": 950}).new_page()
            client = open_viser(page, app.port, app.server, collapse_panel=False)
            wait_for(lambda: not canvas_is_blank(page), 20, "the ward")
            time.sleep(2)
            page.add_style_tag(content=".mantine-Notifications-root{visibility:hidden !important}")
            time.sleep(0.5)
            page.screenshot(path=DOCS / "first_view.png")
            # The legend lies on the floor beside the ward: clip its projected corners.
            x0, y0, x1, y1 = app.legend.layout.box
            (u0, v0), (u1, v1) = (
                world_to_canvas(client, page, x, y) for x, y in ((x0, y1), (x1, y0))
            )
            page.screenshot(
                path=DOCS / "legend.png",
                clip={"x": u0 - 6, "y": v0 - 6, "width": u1 - u0 + 12, "height": v1 - v0 + 12},
            )
            sim = app.simulation
            assert sim is not None
            points = sim.result.points
            x, y = (float(v) for v in points[len(points) // 2])
            replans = len(sim.replan_log)
            app.panel.radius.value = 0.8  # type: ignore[misc]
            click_world(page, client, x, y)
            wait_for(lambda: len(sim.replan_log) > replans, 10, "the replan")
            time.sleep(5.0)  # the slow-motion replay (3 s) is over
            page.screenshot(path=DOCS / "paused_edit_wavefront.png")
            with client.atomic():  # zoomed in on the corridor: the names show
                client.camera.position = (14.0, 11.7 - 1e-3, client.camera.position[2] / 3)
                client.camera.look_at = (14.0, 11.7, 0.0)
            time.sleep(3.0)
            page.screenshot(
                path=DOCS / "zoomed_names.png",
                clip={"x": 0, "y": 200, "width": 1250, "height": 480},  # the corridor
            )
            browser.close()
    finally:
        app.stop()


if __name__ == "__main__":
    main()

"""Recordings play without Python: the HTML player opens from file:// in headless Chromium
and its playback advances; `serve --replay` drives the recorded session live."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from browser import canvas_box, canvas_pixels, open_viser, wait_for
from live_helpers import running_sim
from playwright.sync_api import Page

from medagv_viz.app import LiveApp
from medagv_viz.sessions import load_session
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import bundled_maps_dir, load_ward

MAPS = bundled_maps_dir()


def _record(tmp_path: Path, seconds: float, page: Page) -> Path:
    """A live run of `seconds` recorded from the start (sim time waits for a browser: one
    page watches it)."""
    app = LiveApp(
        load_ward(MAPS / "paper_100.toml"),
        port=0,
        config=SimConfig(seed=1),
        record_dir=tmp_path,
        autoplay=True,
    )
    app.start()
    assert app.ready.wait(120)
    open_viser(page, app.port, app.server)
    wait_for(lambda: running_sim(app).time >= seconds, 60.0, "the recorded run")
    app.stop()  # stopping finishes the recording
    (log,) = tmp_path.glob("*.jsonl")
    return log


def test_html_player_plays_offline(tmp_path: Path, page: Page) -> None:
    log = _record(tmp_path, 6.0, page)
    html = log.with_suffix(".html")
    print(
        f"{html.name}: {html.stat().st_size / 1e6:.2f} MB, "
        f"{log.with_suffix('.viser').stat().st_size / 1e3:.0f} KB .viser"
    )
    page.route(
        "**/*",
        lambda route: (
            route.continue_()
            if route.request.url.startswith("file:")
            or route.request.url.startswith("data:")
            or route.request.url.startswith("blob:")
            else route.abort()
        ),
    )
    page.goto(html.as_uri())
    page.wait_for_selector("canvas", state="attached", timeout=30_000)
    wait_for(lambda: canvas_pixels(page).std() > 5, 30.0, "the player to draw")
    first = canvas_pixels(page).astype(int)
    time.sleep(3.0)
    later = canvas_pixels(page).astype(int)
    assert np.abs(later - first).sum() > 1000, "the playback did not advance"
    # Beside the scene: the run's metrics (as the session log's outcome has them) and a plot.
    outcome = load_session(log).end_outcome
    assert outcome is not None
    report = page.locator("#medagv-report")
    text = report.inner_text()
    assert f"{outcome['distance_m']:.2f} m" in text and f"{outcome['sim_time']:.1f} s" in text
    assert "Replans" in text and "Contacts" in text and "Least clearance" in text
    lines = report.locator("svg.plot polyline")
    assert lines.count() >= 2  # speed, and clearance to walls and obstacles
    points = lines.first.get_attribute("points")
    assert points is not None
    speed = [tuple(map(float, p.split(","))) for p in points.split()]
    assert len(speed) > 20 and len({y for _, y in speed}) > 2  # it moved: not a flat line
    side, scene = report.bounding_box(), canvas_box(page)
    assert side is not None
    assert side["width"] > 200 and scene["x"] + scene["width"] <= side["x"] + 1  # side by side
    assert scene["width"] > 400


def test_serve_replay_plays_the_session_live(tmp_path: Path, page: Page) -> None:
    log = _record(tmp_path / "rec", 3.0, page)
    session = load_session(log)
    app = LiveApp(session.load_ward(), port=0, config=session.config, replay=session)
    app.start()
    try:
        assert app.ready.wait(120)
        open_viser(page, app.port, app.server)
        wait_for(lambda: app.replayer is None or app.replayer.finished, 60.0, "the replay")
        assert running_sim(app).steps == session.end_steps
        assert session.end_outcome is not None
        recorded = session.end_outcome["trajectory_sha256"]
        assert running_sim(app).outcome().trajectory_sha256 == recorded
    finally:
        app.stop()

"""Recordings play without Python: the HTML player opens from file:// in headless Chromium
and its playback advances; `serve --replay` drives the recorded session live."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from browser import canvas_box, canvas_pixels, open_viser, wait_for
from live_helpers import running_sim
from playwright.sync_api import Page

from medagv_viz.app import LiveApp
from medagv_viz.cli import main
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
    outcome = load_session(log).end_outcome
    assert outcome is not None
    _check_player_offline(page, html, outcome)


def _check_player_offline(page: Page, html: Path, outcome: dict[str, Any]) -> None:
    """Open the player from file:// with every other request refused: it draws, its
    playback advances, and its report column beside the scene shows the run's metrics (as
    the session log's `outcome` has them) and a speed plot that is not flat."""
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
    # Beside the scene: the run's metrics and a plot.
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


def test_export_writes_the_html_player_of_a_simulate_log(
    tmp_path: Path, page: Page, capsys: pytest.CaptureFixture[str]
) -> None:
    """`export LOG OUT.html` turns a headless `simulate --record` log (no browser ever saw
    it) into the player with its report: it opens offline, plays, and shows the metrics."""
    argv = ["simulate", "--map", str(MAPS / "paper_100.toml"), "--until", "20"]
    assert main([*argv, "--record", str(tmp_path)]) == 0
    (log,) = tmp_path.glob("*.jsonl")
    html = tmp_path / "player.html"
    capsys.readouterr()
    assert main(["export", str(log), str(html), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)  # stdout is the JSON alone: no banner
    assert result["format"] == "html" and result["matches_recording"] is True
    assert result["frames"] > 100
    outcome = load_session(log).end_outcome
    assert outcome is not None
    _check_player_offline(page, html, outcome)


@pytest.mark.parametrize(
    ("out", "says"),
    [
        ("missing/player.html", "does not exist; create it first"),
        (".", "is a directory"),
    ],
)
def test_export_html_refuses_bad_output_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], out: str, says: str
) -> None:
    log = tmp_path / "x.jsonl"
    log.write_text("{}\n")
    target = tmp_path / out if out != "." else tmp_path / "dir.html"
    if out == ".":
        target.mkdir()
    assert main(["export", str(log), str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(target) in err[0] and says in err[0]


def test_export_html_names_a_bad_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "broken.jsonl"
    log.write_text("not json\n")
    assert main(["export", str(log), str(tmp_path / "p.html")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "broken.jsonl:1:" in line and "JSON" in line

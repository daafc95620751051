"""`write_player`: any session log as the self-contained HTML player with its report column.

The live view's Record button writes a player of what the browsers saw; this one re-runs a
log headless (a `simulate --record` run, a live recording, a crashed run's `.part`) and draws
it with the live view's own scene code, one frame per `1 / fps` of sim time, into viser's
scene serializer: the clock is the simulation's, not the wall's, so the page plays the run at
its real speed however long the export took. The legend lies beside the ward, as live.
"""

from __future__ import annotations

import contextlib
import io
import os
import time
from collections.abc import Callable
from pathlib import Path

import viser

from medagv_viz.app import _draw as draw
from medagv_viz.app._legend import add_legend, legend_image, legend_layout
from medagv_viz.app._recording import write_atomically
from medagv_viz.app._scene import NOMINAL_CANVAS, WardScene, frame_box, union
from medagv_viz.sessions import (
    MAX_SIM_TIME,
    REPORT_WIDTH_PX,
    ExportError,
    ExportResult,
    Replayer,
    RunSeries,
    check_destination,
    load_session,
    report_html,
    with_report,
)
from medagv_viz.simulation import Event, Replanned, Simulation

Progress = Callable[[int, int | None], None]


def _circles_key(sim: Simulation) -> tuple[object, ...]:
    return (tuple(sim.user_obstacles.items()), tuple(sim.discovered))


def write_player(
    session_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    fps: float | None = None,
    progress: Progress | None = None,
) -> ExportResult:
    """Re-run `session_path` and write its HTML player (scene, metrics and plots) to `out`.

    `fps`: frames per second of sim time (default the session's own, 1 / dt). Raises
    SessionFormatError for a bad log and ExportError for an output it cannot write, both
    before any work; `progress(steps_done, steps_total_or_None)` is called as it goes.
    """
    out = Path(out)
    if out.suffix.lower() != ".html":
        raise ExportError(f"{out}: the player is one HTML file; give a name ending in .html")
    check_destination(out, "html", fps)
    session = load_session(session_path)
    started = time.perf_counter()
    inbox: list[Event] = []
    replayer = Replayer(session, [inbox.append])
    sim = replayer.simulation
    dt = sim.config.dt
    every = max(1, round(1.0 / (fps or 1.0 / dt) / dt))
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner even when quiet
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        ward = sim.ward
        layout = legend_layout(ward.frame)
        scene = WardScene(server, ward)
        # The player's canvas: the nominal one less the report column, with no panel on it
        # (the playback bar takes ~50 px at the bottom).
        width, height = NOMINAL_CANVAS
        scene.set_initial_camera(
            union(frame_box(ward.frame), layout.box), (width - REPORT_WIDTH_PX, height - 50), 0
        )
        serializer = server.get_scene_serializer()
        add_legend(server.scene, layout, legend_image(layout, sim.field.max_threat))
        series = RunSeries(sim)
        circles: tuple[object, ...] | None = None
        frames = 0
        while True:
            for event in inbox:
                if isinstance(event, Replanned):
                    draw.draw_plan(scene, event, sim.goal_yaw)
                    draw.show_wavefront(scene, event, now=sim.time)
                elif draw.leaves_no_path(event, sim):
                    draw.clear_paths(scene)
            inbox.clear()
            if sim.steps % every == 0:
                key = _circles_key(sim)
                if key != circles:
                    circles = key
                    draw.draw_circles(scene, sim)
                draw.draw_moving(scene, sim)
                scene.tick(sim.time)
                serializer.insert_sleep(every * dt)
                series.sample()
                frames += 1
            if replayer.finished or sim.time >= MAX_SIM_TIME - 1e-9:
                break
            replayer.step()
            if progress is not None:
                progress(sim.steps, session.end_steps)
        outcome = sim.outcome()
        title = f"{ward.name}: {Path(session_path).name}"
        page = with_report(serializer.as_html(), report_html(outcome, series, title))
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
    write_atomically(out, page.encode("utf-8"))
    return ExportResult(
        path=out,
        format="html",
        frames=frames,
        bytes=out.stat().st_size,
        seconds=time.perf_counter() - started,
        trajectory_sha256=outcome.trajectory_sha256,
        recorded_sha256=(session.end_outcome or {}).get("trajectory_sha256"),
    )

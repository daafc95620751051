"""What the live view's frames cost while a person clicks obstacles onto the path: the
figure behind issue 14's "no frame over 33 ms when a replan happens" (for `bench`).
"""

from __future__ import annotations

import contextlib
import io
import threading
import time
from functools import partial
from typing import Any

import numpy as np

from medagv_viz.app._live import TICK_S, FrameTime, LiveApp
from medagv_viz.planning import warm_up
from medagv_viz.simulation import AddObstacle, EditRefused, RemoveObstacle, SimConfig, Simulation
from medagv_viz.ward import Ward

CLICK_EVERY_S = 1.0  # wall seconds between two clicks (the previous obstacle goes first)
CLICK_RADIUS_M = 0.3  # as the bench's live click: the panel's 0.8 m closes most doors


def live_frame_figures(ward: Ward, clicks: int = 20, seed: int = 0) -> dict[str, Any]:
    """The live app's frames on `ward` (its own config: focused repairs) at 1x and 30 fps,
    run by its own simulation thread, no browser connected; every `CLICK_EVERY_S`, at a
    random moment within the tick as a browser's click comes, an obstacle lands on the path
    2-8 m ahead of the AGV (seeded), the one before removed.

    A click comes as the app's scene callback hands it over: `clicked_at` is set and a
    command queued for the simulation thread; the click's path is timed from there to the
    frame that draws it (`LiveApp.click_to_path_ms`). A frame is one tick (the sim steps the
    wall clock owes, their events) or the edits done between ticks, and its drawing
    (`LiveApp.frames`); frames that drew a new plan are reported apart, and so is the frame
    after each (it draws the threat map and the legend's top for it).
    """
    warm_up()
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner even when quiet
        app = LiveApp(
            ward, port=0, config=SimConfig(seed=seed, focused_repairs=True), wait_for_browser=False
        )
    try:
        app.start()
        app.ready.wait()
        return _drive(app, clicks, np.random.default_rng(seed))
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            app.stop()


def _drive(app: LiveApp, clicks: int, rng: np.random.Generator) -> dict[str, Any]:
    placed: list[AddObstacle | None] = [None]
    done = threading.Event()
    start = time.perf_counter() + CLICK_EVERY_S / 2
    for k in range(clicks):
        due = start + k * CLICK_EVERY_S + float(rng.uniform(0.0, TICK_S))
        time.sleep(max(0.0, due - time.perf_counter()))
        offset = float(rng.uniform(2.0, 8.0))
        if k == 0:
            app.frames.clear()  # frames from the first click on (the start-up's are not timed)
        app.clicked_at = time.perf_counter()
        app.run_in_sim_thread(partial(_click, app, placed, offset))
    app.run_in_sim_thread(done.set)
    done.wait(timeout=10.0)
    time.sleep(2 * TICK_S)  # the last click's path drawn
    return _figures(list(app.frames), app.click_to_path_ms)


def _figures(frames: list[FrameTime], drawn: list[float]) -> dict[str, Any]:
    """Frame times (tick + drawing) overall, of the frames that drew a new plan (with the
    planner's and the drawing's share), of the frame after each, and click -> path drawn."""
    ms = np.array([f.tick_ms + f.draw_ms for f in frames])
    new = np.array([f.plan_ms is not None for f in frames], dtype=bool)
    between = np.array([not f.ticked for f in frames], dtype=bool)
    after = np.zeros_like(new)
    after[1:] = new[:-1] & ~new[1:]
    plans = np.array([f.plan_ms for f in frames if f.plan_ms is not None])
    draws = np.array([f.draw_ms for f in frames if f.plan_ms is not None])
    return {
        "frames": len(frames),
        "ms_p50": _pct(ms, 50),
        "ms_p99": _pct(ms, 99),
        "replan_frames": int(new.sum()),
        "replan_ms_p50": _pct(ms[new], 50),
        "replan_ms_p99": _pct(ms[new], 99),
        "replan_ms_max": _pct(ms[new], 100),
        "replan_plan_ms_p50": _pct(plans, 50),
        "replan_draw_ms_p50": _pct(draws, 50),
        "over_33_ms": int((ms[new] > 33.0).sum()),
        "replans_between_ticks": int((new & between).sum()),  # a click's, done at once
        "after_replan_ms_max": _pct(ms[after], 100),
        "clicks": len(drawn),
        "click_ms_p50": _pct(drawn, 50),
        "click_ms_p99": _pct(drawn, 99),
    }


def _pct(values: Any, q: float) -> float | None:
    """The q-th percentile, None of nothing."""
    values = np.asarray(values, dtype=np.float64)
    return float(np.percentile(values, q)) if values.size else None


def _click(app: LiveApp, placed: list[AddObstacle | None], offset: float) -> None:
    """On the simulation thread, as the panel's obstacle tool does: take the last click's
    obstacle away and drop one `offset` m (or 80 % of what is left) along the path ahead."""
    sim: Simulation | None = app.simulation
    if sim is None:
        return
    if placed[0] is not None:
        sim.submit(RemoveObstacle(placed[0].x, placed[0].y, reach=0.01), check=False)
        placed[0] = None
    if sim.mode == "done" or not sim.result.reachable:
        app.clicked_at = None
        return
    points = sim.result.points
    points = points[int(np.argmin(np.hypot(*(points - (sim.agv.x, sim.agv.y)).T))) :]
    along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
    x, y = points[int(np.searchsorted(along, min(offset, 0.8 * along[-1])))]
    edit = AddObstacle(float(x), float(y), CLICK_RADIUS_M)
    try:
        sim.submit(edit)
    except EditRefused:
        app.clicked_at = None
        return
    placed[0] = edit

"""What the live view's frames cost while a person clicks obstacles onto the path: the
figure behind issue 14's "no frame over 33 ms when a replan happens" (for `bench`).
"""

from __future__ import annotations

import contextlib
import io
import time
from typing import Any

import numpy as np

from medagv_viz.app._live import TICK_S, LiveApp, wait_for_tick
from medagv_viz.planning import warm_up
from medagv_viz.simulation import AddObstacle, EditRefused, RemoveObstacle, SimConfig, Simulation
from medagv_viz.ward import Ward

CLICK_EVERY_S = 1.0  # wall seconds between two clicks (the previous obstacle goes first)
CLICK_RADIUS_M = 0.3  # as the bench's live click: the panel's 0.8 m closes most doors


def live_frame_figures(ward: Ward, clicks: int = 20, seed: int = 0) -> dict[str, Any]:
    """The live app's frames on `ward` (its own config: focused repairs), driven at 1x and
    30 fps as its thread drives them, no browser connected; every `CLICK_EVERY_S` an
    obstacle lands on the path 2-8 m ahead of the AGV (seeded), the one before removed.

    A frame is one tick (the sim steps the wall clock owes, their events) and its drawing,
    timed together; frames whose tick replanned are reported apart. The click's path is
    timed from the submit to the frame that draws it (`LiveApp.click_to_path_ms`). Sleeps
    between frames, as the app does, give D* Lite's band thread its wall time.
    """
    warm_up()
    with contextlib.redirect_stdout(io.StringIO()):  # viser prints a banner even when quiet
        app = LiveApp(ward, port=0, config=SimConfig(seed=seed, focused_repairs=True))
    app.wait_for_browser = False
    try:
        app.reset()
        return _drive(app, clicks, np.random.default_rng(seed))
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            app.stop()


def _drive(app: LiveApp, clicks: int, rng: np.random.Generator) -> dict[str, Any]:
    frames: list[float] = []
    replanning: list[tuple[float, float, float]] = []  # frame, its replans' planner, drawing
    per_click = round(CLICK_EVERY_S / TICK_S)
    placed: AddObstacle | None = None
    next_tick = time.perf_counter()
    for i in range(clicks * per_click):
        sim = app.simulation
        assert sim is not None
        if i % per_click == per_click // 2:
            placed = _click(app, sim, placed, rng)
        before, planned = app.replans, app.plan
        tick_ms, draw_ms = app.frame()
        frames.append(tick_ms + draw_ms)
        plan = app.plan
        if app.replans > before and plan is not planned and plan is not None:
            replanning.append((tick_ms + draw_ms, plan.ms, draw_ms))
        next_tick = wait_for_tick(next_tick)
    drawn = app.click_to_path_ms
    replans = np.asarray(replanning).reshape(-1, 3)
    return {
        "frames": len(frames),
        "ms_p50": _pct(frames, 50),
        "ms_p99": _pct(frames, 99),
        "replan_frames": replans.shape[0],
        "replan_ms_p50": _pct(replans[:, 0], 50),
        "replan_ms_p99": _pct(replans[:, 0], 99),
        "replan_ms_max": _pct(replans[:, 0], 100),
        "replan_plan_ms_p50": _pct(replans[:, 1], 50),
        "replan_draw_ms_p50": _pct(replans[:, 2], 50),
        "over_33_ms": int((replans[:, 0] > 33.0).sum()),
        "clicks": len(drawn),
        "click_ms_p50": _pct(drawn, 50),
        "click_ms_p99": _pct(drawn, 99),
    }


def _pct(values: Any, q: float) -> float | None:
    """The q-th percentile, None of nothing."""
    values = np.asarray(values, dtype=np.float64)
    return float(np.percentile(values, q)) if values.size else None


def _click(
    app: LiveApp, sim: Simulation, placed: AddObstacle | None, rng: np.random.Generator
) -> AddObstacle | None:
    """Take the last click's obstacle away and drop one on the path ahead, as the panel's
    obstacle tool does (the app times the click to the frame that draws its path)."""
    if placed is not None:
        sim.submit(RemoveObstacle(placed.x, placed.y, reach=0.01), check=False)
    with sim.lock:
        if sim.mode == "done" or not sim.result.reachable:
            return None
        points = sim.result.points
        points = points[int(np.argmin(np.hypot(*(points - (sim.agv.x, sim.agv.y)).T))) :]
    along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(points, axis=0).T))]
    x, y = points[int(np.searchsorted(along, min(rng.uniform(2.0, 8.0), 0.8 * along[-1])))]
    edit = AddObstacle(float(x), float(y), CLICK_RADIUS_M)
    try:
        sim.submit(edit)
    except EditRefused:
        return None
    app.clicked_at = time.perf_counter()
    return edit

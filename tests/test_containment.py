"""Fault containment in the live app's simulation thread (issue 10): an unexpected error in a
command is logged and counted, and the loop goes on stepping; a browser's speed is clamped."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from live_helpers import running_sim

from medagv_viz.app import LiveApp
from medagv_viz.simulation import SimConfig
from medagv_viz.ward import load_ward


def _wait(predicate: Callable[[], bool], seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_a_failing_command_is_contained_and_the_sim_keeps_stepping() -> None:
    app = LiveApp(load_ward("paper_100"), port=0, config=SimConfig(seed=1), autoplay=False)
    app.start()
    try:
        assert app.ready.wait(120)

        def broken() -> None:
            raise RuntimeError("injected fault")

        app.run_in_sim_thread(broken)
        assert _wait(lambda: app.faults.count == 1, 10.0)
        assert app._thread.is_alive()
        before = running_sim(app).time
        done = threading.Event()
        for _ in range(5):
            app.run_in_sim_thread(app.step_once)
        app.run_in_sim_thread(done.set)
        assert done.wait(30.0)
        assert running_sim(app).time > before  # the loop went on after the fault
        assert app.faults.count == 1
        # a speed no slider allows, as a hostile websocket client could send it
        app.panel.speed.value = math.nan  # type: ignore[misc]
        assert _wait(lambda: app.panel.speed.value == 1.0, 10.0) or app.speed() == 1.0
        app.panel.speed.value = 1e9  # type: ignore[misc]
        assert app.speed() == 8.0 and app.panel.speed.value == 8.0
    finally:
        app.stop()

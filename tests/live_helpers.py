"""Typed helpers for tests of a running `LiveApp`."""

from __future__ import annotations

from medagv_viz.app import LiveApp
from medagv_viz.simulation import Simulation


def running_sim(app: LiveApp) -> Simulation:
    """The app's current simulation: `LiveApp.simulation` is None only before `start()`."""
    assert app.simulation is not None, "the app has no simulation: start() it first"
    return app.simulation

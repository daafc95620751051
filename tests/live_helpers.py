"""Typed helpers for tests of a running `LiveApp`."""

from __future__ import annotations

from medagv_viz.app import LiveApp
from medagv_viz.app._views import ClientView
from medagv_viz.simulation import Simulation


def running_sim(app: LiveApp) -> Simulation:
    """The app's current simulation: `LiveApp.simulation` is None only before `start()`."""
    assert app.simulation is not None, "the app has no simulation: start() it first"
    return app.simulation


def client_view(app: LiveApp, client_id: int) -> ClientView:
    """A connected browser's widgets (`LiveApp.views.view` is None once it disconnected)."""
    view = app.views.view(client_id)
    assert view is not None, f"browser {client_id} is not connected"
    return view

"""The app: the live viser view, its panel and interactions, and demo recordings."""

from medagv_viz.app._live import LiveApp, PortBusyError, check_port
from medagv_viz.app._recording import Recording, write_atomically
from medagv_viz.app._scene import WardScene

__all__ = [
    "LiveApp",
    "PortBusyError",
    "Recording",
    "WardScene",
    "check_port",
    "write_atomically",
]

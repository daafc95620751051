"""The app: the live viser view, its panel and interactions, and demo recordings."""

from medagv_viz.app._frames import live_frame_figures
from medagv_viz.app._live import LiveApp
from medagv_viz.app._player import write_player
from medagv_viz.app._port import PortBusyError, PortError, check_port
from medagv_viz.app._recording import Recording, write_atomically
from medagv_viz.app._scene import WardScene

__all__ = [
    "LiveApp",
    "PortBusyError",
    "PortError",
    "Recording",
    "WardScene",
    "check_port",
    "live_frame_figures",
    "write_atomically",
    "write_player",
]

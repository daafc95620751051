"""medagv-viz: an interactive simulator and visualiser for hospital AGV path planning."""

__version__ = "0.1.0"

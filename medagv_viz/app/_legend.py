"""The legend: what each colour and shape in the scene means, as HTML swatches for the panel.

viser 1.1.1 has no overlay on the canvas itself, so the legend is the panel's first folder,
right above the controls, and stays open by default.
"""

from __future__ import annotations

import numpy as np

from medagv_viz.app._scene import (
    AGV_RGB,
    CIRCLE_RGB,
    GOAL_RGB,
    PEDESTRIAN_RGB,
    PLACE_RGB,
    RAW_PATH_RGB,
    RGB,
    SMOOTH_PATH_RGB,
    THREAT_INSIDE_RGBA,
    WALL_RGB,
    threat_rgba,
)
from medagv_viz.app._views import MEASURE_RGB

# Lit meshes show lighter than their colour; these are the wavefront as it appears (measured
# in a screenshot), so the swatches match what people see.
_SHOWN_LOWERED: RGB = (80, 141, 223)
_SHOWN_RAISED: RGB = (240, 160, 60)
_SHOWN_PATH: RGB = (111, 199, 87)


def _hex(rgb: RGB) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def _swatch(rgb: RGB, shape: str = "square", alpha: float = 1.0) -> str:
    radius = {"square": "2px", "disc": "50%", "line": "1px"}[shape]
    height = "4px" if shape == "line" else "12px"
    return (
        f'<span style="display:inline-block;width:14px;height:{height};border-radius:{radius};'
        f"background:{_hex(rgb)};opacity:{alpha};vertical-align:middle;"
        f'margin-right:5px;border:1px solid #0002"></span>'
    )


def _ring(rgb: RGB) -> str:
    return (
        '<span style="display:inline-block;width:12px;height:12px;border-radius:50%;'
        f"border:2px solid {_hex(rgb)};background:{_hex(rgb)}33;vertical-align:middle;"
        'margin-right:5px"></span>'
    )


def _rgba(rgba: tuple[float, ...] | np.ndarray) -> str:
    r, g, b, a = (float(v) for v in rgba)
    return f"rgba({r:.0f},{g:.0f},{b:.0f},{a / 255:.2f})"


def threat_scale_html(top: float | None) -> str:
    """The threat map's colour scale: a gradient drawn from the map's own colour function,
    J just above 0 at its left end and the largest finite J (`top`) at its right."""
    stops = ",".join(_rgba(c) for c in threat_rgba(np.linspace(0.02, 1.0, 6)))
    high = f"{top:.3g}" if top is not None and top > 0 else "max"
    inside = _rgba(THREAT_INSIDE_RGBA)
    return (
        '<div style="margin-top:6px">threat J: 0 '
        '<span data-testid="threat-scale" style="display:inline-block;width:80px;height:10px;'
        f"vertical-align:middle;background:linear-gradient(90deg,{stops});"
        f'border:1px solid #0002"></span> {high} '
        f'<span style="display:inline-block;width:10px;height:10px;background:{inside};'
        'vertical-align:middle;border:1px solid #0002"></span> &infin; (no entry)<br>'
        "a step costs &times;(1 + d&middot;J)</div>"
    )


def legend_html(threat_top: float | None = None) -> str:
    """The legend as one HTML block (two columns of swatches and the threat colour scale,
    whose right end reads `threat_top`, the largest finite J on the map)."""
    items = [
        (_swatch(AGV_RGB), "AGV (arrow: heading)"),
        (_swatch(PLACE_RGB, "disc"), "start and places"),
        (_swatch(GOAL_RGB, "disc"), "goal (drag the gizmo)"),
        (_swatch(GOAL_RGB), "goal heading (2D Nav Goal)"),
        (_swatch(PEDESTRIAN_RGB, "disc"), "pedestrian, named"),
        (_ring(PEDESTRIAN_RGB), "conservative disc"),
        (_swatch(CIRCLE_RGB["static"], "disc"), "your obstacle"),
        (_swatch(CIRCLE_RGB["map"], "disc"), "map obstacle"),
        (_swatch(CIRCLE_RGB["discovered"], "disc"), "discovered obstacle"),
        (_ring(CIRCLE_RGB["static"]), "halo: + AGV radius"),
        (_swatch(WALL_RGB), "wall"),
        (_swatch(SMOOTH_PATH_RGB, "line"), "smoothed path"),
        (_swatch(RAW_PATH_RGB, "line"), "raw grid path"),
        (_swatch(_SHOWN_LOWERED), "wavefront: cost fell"),
        (_swatch(_SHOWN_RAISED), "wavefront: cost rose"),
        (_swatch(_SHOWN_PATH), "wavefront: new path"),
        (_swatch(MEASURE_RGB, "line"), "your measurement"),
    ]
    cells = "".join(
        f'<div style="white-space:nowrap;overflow:hidden;text-overflow:ellipsis">{icon}{text}</div>'
        for icon, text in items
    )
    return (
        '<div style="font-size:0.78em;line-height:1.55;display:grid;'
        f'grid-template-columns:1fr 1fr;column-gap:6px">{cells}</div>'
        f'<div style="font-size:0.78em">{threat_scale_html(threat_top)}</div>'
    )

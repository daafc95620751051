"""The legend, drawn on the canvas: one image lying on the floor beside the ward.

viser 1.1.1 has no screen overlay, so the legend lives in scene space, sized from the ward's
extent in metres (never its cell count, so a map's resolution does not change it) and placed
beside the ward where it costs the camera fit least (below a wide ward, right of a tall one),
so that the fitted view shows ward and legend together. Its entries (`LEGEND`) are the one
list of what each colour and shape means, in the colours they show on screen.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import cache
from typing import Literal

import numpy as np
import viser
from numpy.typing import NDArray
from PIL import Image, ImageDraw, ImageFont

from medagv_viz.app._scene import (
    CIRCLE_RGB,
    FLOOR_RGB,
    NOMINAL_CANVAS,
    PANEL_PX,
    PEDESTRIAN_RGB,
    RGB,
    THREAT_INSIDE_RGBA,
    Box,
    frame_box,
    threat_rgba,
    union,
)
from medagv_viz.app._views import MEASURE_RGB
from medagv_viz.ward import GridFrame

Icon = Literal["square", "disc", "line", "arrow"]


@dataclass(frozen=True)
class LegendEntry:
    """One line of the legend: an icon in `rgb` (as the thing looks on screen), with a rim in
    `rim` for translucent discs, and its text."""

    text: str
    icon: Icon
    rgb: RGB
    rim: RGB | None = None


# The colours as they look at the fitted top view, measured in a screenshot (headless
# Chromium, 1600 x 950): lit meshes go through three.js's tone mapping and show lighter and
# paler than their material colour (map obstacles 112, 40, 150 look 210, 149, 218); the
# translucent discs, the wavefront and the path lines are what they look like over the floor.
LEGEND: tuple[LegendEntry, ...] = (
    LegendEntry("AGV (arrow: heading)", "arrow", (66, 109, 222)),
    LegendEntry("start and places", "disc", (158, 218, 189)),
    LegendEntry("goal (drag the gizmo)", "disc", (236, 35, 76)),
    LegendEntry("goal heading (Nav Goal)", "arrow", (236, 55, 92)),
    LegendEntry("pedestrian (zoom in: name)", "disc", (137, 215, 208)),
    LegendEntry("conservative disc", "disc", (217, 233, 228), PEDESTRIAN_RGB),
    LegendEntry("your obstacle", "disc", (224, 166, 227)),
    LegendEntry("map obstacle", "disc", (210, 149, 218)),
    LegendEntry("discovered obstacle", "disc", (238, 203, 108)),
    LegendEntry("halo: + AGV radius", "disc", (233, 220, 230), CIRCLE_RGB["static"]),
    LegendEntry("wall", "square", (71, 79, 99)),
    LegendEntry("smoothed path", "line", (231, 130, 175)),
    LegendEntry("raw grid path", "line", (197, 202, 202)),
    LegendEntry("wavefront: cost fell", "square", (80, 141, 223)),
    LegendEntry("wavefront: cost rose", "square", (240, 160, 60)),
    LegendEntry("wavefront: new path", "square", (111, 199, 87)),
    LegendEntry("your measurement", "line", MEASURE_RGB),
)
"""What each colour and shape in the scene means, in the legend's reading order."""

_CARD_RGB: RGB = (252, 252, 250)
_TEXT_RGB: RGB = (30, 33, 40)
_BORDER_RGB: RGB = (190, 192, 196)
_EM_PX = 24  # image pixels per em: text stays sharp when the view zooms in twice
_EM_PER_WARD = 70.0  # the ward's longer side in ems: ~15 px text at the fitted view
_ROW_EM = 1.6
_PAD_EM = 0.8
_ICON_EM = 1.1
_GAP_EM = 1.2  # between the ward's edge and the legend
_SCALE_EM = 8.0  # the threat gradient's length
_SCALE_STOPS = 64
_TOP_EM = 2.5  # room for the largest J's digits
_SCALE_TITLE = "threat J (a step costs (1 + d\u00b7J) times)"


def _over_floor(rgba: NDArray[np.floating]) -> NDArray[np.uint8]:
    """RGBA colours (0-255) as they look laid over the floor (images blend in sRGB)."""
    alpha = np.asarray(rgba, dtype=np.float64)[..., 3:] / 255
    return np.round(alpha * rgba[..., :3] + (1 - alpha) * np.asarray(FLOOR_RGB)).astype(np.uint8)


def threat_scale(samples: int) -> NDArray[np.uint8]:
    """The threat map's colour scale from J = 0 to its largest J, as it looks on the floor:
    `(samples, 3)` colours of the heat map's own colour function, blended over the floor."""
    colours = _over_floor(threat_rgba(np.linspace(0.0, 1.0, samples)))
    colours[0] = FLOOR_RGB  # J = 0 is left clear
    return colours


def _as_rgb(values: NDArray[np.uint8]) -> RGB:
    r, g, b = (int(v) for v in values)
    return r, g, b


INSIDE_SHOWN = _as_rgb(_over_floor(np.array(THREAT_INSIDE_RGBA)))
"""The infinite-threat (no entry) colour as it looks on the floor."""


@cache
def _font() -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=_EM_PX)


def _text_em(text: str) -> float:
    return float(_font().getlength(text)) / _EM_PX


@dataclass(frozen=True)
class LegendLayout:
    """Where the legend lies (world metres, z = 0 floor) and how its entries are arranged."""

    columns: int
    em: float  # metres per em
    x0: float  # lower-left corner
    y0: float
    width_m: float
    height_m: float

    @property
    def box(self) -> Box:
        return (self.x0, self.y0, self.x0 + self.width_m, self.y0 + self.height_m)

    @property
    def centre(self) -> tuple[float, float]:
        return self.x0 + self.width_m / 2, self.y0 + self.height_m / 2

    @property
    def rows(self) -> int:
        return math.ceil(len(LEGEND) / self.columns)

    def world(self, u_em: float, v_em: float) -> tuple[float, float]:
        """World (x, y) of a point `u_em` right of and `v_em` below the top-left corner."""
        return self.x0 + u_em * self.em, self.y0 + self.height_m - v_em * self.em

    def icon_at(self, i: int) -> tuple[float, float]:
        """Legend coordinates (ems from the top-left) of entry `i`'s icon centre."""
        column, row = divmod(i, self.rows)
        return _PAD_EM + column * _column_em() + _ICON_EM / 2, _PAD_EM + (row + 1.5) * _ROW_EM

    def scale_at(self, t: float) -> tuple[float, float]:
        """Legend coordinates of the threat gradient at t = J / largest J in [0, 1]."""
        return _PAD_EM + 1.5 + t * _SCALE_EM, self.scale_top() + 1.5 * _ROW_EM

    def inside_at(self) -> tuple[float, float]:
        """Legend coordinates of the infinite-threat swatch's centre."""
        u, v = self.scale_at(1.0)
        return u + 1.0 + _TOP_EM + _ICON_EM / 2, v

    def scale_top(self) -> float:
        """Legend coordinates (ems from the top) where the threat scale's block starts."""
        return _PAD_EM + (self.rows + 1) * _ROW_EM


@cache
def _column_em() -> float:
    return _ICON_EM + 0.5 + max(_text_em(e.text) for e in LEGEND) + 1.0


def _size_em(columns: int) -> tuple[float, float]:
    rows = math.ceil(len(LEGEND) / columns)
    scale_row = 1.5 + _SCALE_EM + 1.0 + _TOP_EM + 0.5 + _ICON_EM + 0.4 + _text_em("no entry")
    width = max(columns * _column_em(), _text_em(_SCALE_TITLE), scale_row)
    height = (rows + 1) * _ROW_EM + 2 * _ROW_EM + 0.4
    return width + 2 * _PAD_EM, height + 2 * _PAD_EM


def _fit_metres(box: Box) -> float:
    """The metres a fitted view spans vertically at the nominal canvas: lower is larger."""
    width_px, height_px = NOMINAL_CANVAS
    free = width_px - PANEL_PX
    return max(box[3] - box[1], (box[2] - box[0]) * height_px / free)


def legend_layout(frame: GridFrame) -> LegendLayout:
    """The legend's size from the ward's extent (its longer side is `_EM_PER_WARD` ems) and
    its place: below the ward or right of it, in as many columns as make the fitted view of
    both the largest."""
    em = max(frame.width_m, frame.height_m) / _EM_PER_WARD
    ward = frame_box(frame)
    best: tuple[float, LegendLayout] | None = None
    for columns in range(1, len(LEGEND) + 1):
        w, h = (v * em for v in _size_em(columns))
        for place in layouts_beside(ward, w, h, em):
            layout = LegendLayout(columns, em, place.x0, place.y0, w, h)
            score = _fit_metres(union(ward, layout.box))
            if best is None or score < best[0] - 1e-9:
                best = (score, layout)
    assert best is not None
    return best[1]


def layouts_beside(ward: Box, width_m: float, height_m: float, em: float) -> list[LegendLayout]:
    """The places tried for a `width_m` x `height_m` legend: below the ward (left-aligned)
    and right of it (top-aligned), one `_GAP_EM` away."""
    gap = _GAP_EM * em
    return [
        LegendLayout(1, em, x, y, width_m, height_m)
        for x, y in ((ward[0], ward[1] - gap - height_m), (ward[2] + gap, ward[3] - height_m))
    ]


def _scale_index(t: float) -> int:
    """The gradient's colour stop at t (0-1) along it."""
    return min(_SCALE_STOPS - 1, max(0, int(t * _SCALE_STOPS)))


def _fmt(top: float | None) -> str:
    return f"{top:.3g}" if top is not None and top > 0 else "max"


def legend_image(layout: LegendLayout, top: float | None) -> NDArray[np.uint8]:
    """The legend as an RGBA image in viser's orientation (row 0 at the bottom, -y), its
    threat scale reading 0 to `top`, the map's largest finite J."""
    w_em, h_em = layout.width_m / layout.em, layout.height_m / layout.em
    size = (round(w_em * _EM_PX), round(h_em * _EM_PX))
    image = Image.new("RGBA", size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(image)
    draw.rounded_rectangle(
        (0, 0, size[0] - 1, size[1] - 1),
        radius=_EM_PX // 2,
        fill=(*_CARD_RGB, 255),
        outline=(*_BORDER_RGB, 255),
        width=2,
    )
    font = _font()

    def px(u: float, v: float) -> tuple[float, float]:
        return u * _EM_PX, v * _EM_PX

    def text(u: float, v: float, words: str) -> None:
        draw.text(px(u, v), words, fill=(*_TEXT_RGB, 255), font=font, anchor="lm")

    text(_PAD_EM, _PAD_EM + 0.5 * _ROW_EM, "Legend")
    half = _ICON_EM / 2 * _EM_PX
    for i, entry in enumerate(LEGEND):
        u, v = layout.icon_at(i)
        cx, cy = px(u, v)
        fill = (*entry.rgb, 255)
        if entry.icon == "square":
            draw.rectangle((cx - half, cy - half, cx + half, cy + half), fill=fill)
        elif entry.icon == "disc":  # translucent discs get a rim
            rim = (*entry.rim, 255) if entry.rim is not None else None
            draw.ellipse((cx - half, cy - half, cx + half, cy + half), fill=fill, outline=rim)
        elif entry.icon == "line":
            draw.rectangle((cx - half, cy - 0.2 * _EM_PX, cx + half, cy + 0.2 * _EM_PX), fill=fill)
        else:  # an arrowhead pointing right, as the scene's heading arrows
            s = half * 1.1
            draw.polygon(
                [
                    (cx + s, cy),
                    (cx - 0.6 * s, cy - 0.6 * s),
                    (cx - 0.3 * s, cy),
                    (cx - 0.6 * s, cy + 0.6 * s),
                ],
                fill=fill,
            )
        text(u + _ICON_EM / 2 + 0.5, v, entry.text)
    u0, v_title = _PAD_EM, layout.scale_top() + 0.5 * _ROW_EM
    text(u0, v_title, _SCALE_TITLE)
    _, v = layout.scale_at(0.0)
    text(u0, v, "0")
    colours = threat_scale(_SCALE_STOPS)
    (a, _), (b, _) = px(*layout.scale_at(0.0)), px(*layout.scale_at(1.0))
    for k in range(round(a), round(b)):
        c = colours[_scale_index((k - a) / (b - a))]
        draw.line((k, px(0, v - 0.45)[1], k, px(0, v + 0.45)[1]), fill=(*c, 255))
    draw.rectangle((a, px(0, v - 0.45)[1], b, px(0, v + 0.45)[1]), outline=(*_BORDER_RGB, 255))
    u_top, _ = layout.scale_at(1.0)
    text(u_top + 0.3, v, _fmt(top))
    u, v = layout.inside_at()
    cx, cy = px(u, v)
    draw.rectangle((cx - half, cy - half, cx + half, cy + half), fill=(*INSIDE_SHOWN, 255))
    text(u + _ICON_EM / 2 + 0.4, v, "no entry")
    return np.flipud(np.asarray(image, dtype=np.uint8)).copy()


def legend_swatches(layout: LegendLayout) -> list[tuple[str, tuple[float, float], RGB]]:
    """Every swatch of the legend: its name, world (x, y) centre and colour as drawn. The
    threat scale's are its two ends and its middle, and the infinite swatch."""
    points = [(e.text, layout.world(*layout.icon_at(i)), e.rgb) for i, e in enumerate(LEGEND)]
    scale = threat_scale(_SCALE_STOPS)
    for t in (0.03, 0.5, 0.97):
        colour = _as_rgb(scale[_scale_index(t)])
        points.append((f"threat J at {t:.0%}", layout.world(*layout.scale_at(t)), colour))
    points.append(("infinite threat", layout.world(*layout.inside_at()), INSIDE_SHOWN))
    return points


def add_legend(
    scene: viser.SceneApi, layout: LegendLayout, image: NDArray[np.uint8], visible: bool = True
) -> viser.ImageHandle:
    """The legend's image node, lying on the floor where `layout` puts it."""
    return scene.add_image(
        CanvasLegend.NAME,
        image,
        layout.width_m,
        layout.height_m,
        format="png",
        position=(*layout.centre, 0.0),
        cast_shadow=False,
        receive_shadow=False,
        visible=visible,
    )


class CanvasLegend:
    """The legend on each browser's canvas: one image node per browser (on its own client
    scene, so each browser can hide its own), redrawn when the map or the top of the threat
    scale changes. Only this class ever uses the node's name, so no shared node is shadowed."""

    NAME = "/legend"

    def __init__(self, server: viser.ViserServer, frame: GridFrame) -> None:
        self._lock = threading.Lock()
        self.layout = legend_layout(frame)
        self.top: float | None = None
        self._image = legend_image(self.layout, None)
        self._shown: dict[int, tuple[viser.ClientHandle, bool]] = {}
        self._nodes: dict[int, viser.ImageHandle] = {}
        server.on_client_disconnect(self._forget)

    def set_frame(self, frame: GridFrame) -> None:
        """A new map: the legend moves beside it and is redrawn in every browser."""
        with self._lock:
            self.layout = legend_layout(frame)
            self._image = legend_image(self.layout, self.top)
            self._redraw()

    def set_top(self, top: float) -> None:
        """The threat scale's top (the map's largest finite J), which edits change. The
        legend is redrawn (13-18 ms, then an image per browser) only when the number it
        shows changes: the top moves in the last digits with every circle near a wall."""
        with self._lock:
            shown = _fmt(top) != _fmt(self.top)
            self.top = top
            if shown:
                self._image = legend_image(self.layout, top)
                self._redraw()

    def show(self, client: viser.ClientHandle, shown: bool) -> None:
        """Show or hide the legend in this browser."""
        with self._lock:
            key = client.client_id
            self._shown[key] = (client, shown)
            node = self._nodes.get(key)
            if node is None:
                self._draw(client, shown)
            else:
                node.visible = shown

    def shown(self, client_id: int) -> bool:
        with self._lock:
            entry = self._shown.get(client_id)
            return entry is not None and entry[1]

    def fit_box(self, ward: Box, client_id: int | None = None) -> Box:
        """What a fitted view should show: the ward and the legend (for a browser: if it
        shows the legend)."""
        shown = client_id is None or self.shown(client_id)
        return union(ward, self.layout.box) if shown else ward

    def _draw(self, client: viser.ClientHandle, shown: bool) -> None:
        node = add_legend(client.scene, self.layout, self._image, shown)
        self._nodes[client.client_id] = node

    def _redraw(self) -> None:
        for client, shown in self._shown.values():
            self._draw(client, shown)

    def _forget(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._shown.pop(client.client_id, None)
            self._nodes.pop(client.client_id, None)

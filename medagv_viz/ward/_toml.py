"""The project's TOML ward format (see ward/maps/README.md), read with the stdlib `tomllib`.

Every error is a one-line `WardFormatError` "<file>: <field or line>: <what to fix>", so a
typo in a hand-written map points at the exact table, entry and key.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from medagv_viz.ward._grid import MAX_COORD_M, GridFrame, grid_size_problem
from medagv_viz.ward._model import (
    MAX_LENGTH_M,
    AgvSpec,
    Circle,
    Pedestrian,
    PlannerDefaults,
    Point,
    Stop,
    Ward,
    WardFormatError,
)
from medagv_viz.ward._options import CrowdModel, literal_choices

_MISSING: Any = object()

# Top-level tables, and whether each is a single table or an array of tables.
_TABLES: dict[str, type] = {
    "map": dict,
    "wall": list,
    "obstacle": list,
    "unknown": list,
    "dynamic": list,
    "places": dict,
    "pedestrian": list,
    "agv": dict,
    "crowd": dict,
    "planner": dict,
    "mission": list,
}


def _choices(cls: type, name: str) -> tuple[str, ...]:
    """The values of a `Literal` field of the model, so the format follows the model."""
    return tuple(str(v) for v in literal_choices(cls)[name])


def show(value: Any) -> str:
    """A parsed value as one short line for an error message."""
    text = json.dumps(value, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def is_number(value: Any) -> bool:
    """A finite int or float; TOML and YAML booleans are ints in Python, so exclude them."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def is_coordinate(value: Any) -> bool:
    """A number usable as a world coordinate in metres (finite, |v| <= MAX_COORD_M)."""
    return is_number(value) and abs(value) <= MAX_COORD_M


def _as_point(value: Any) -> Point | None:
    if isinstance(value, list) and len(value) == 2 and all(is_coordinate(v) for v in value):
        return (float(value[0]), float(value[1]))
    return None


def _range_text(low: float | None, high: float | None, low_open: bool) -> str:
    if low == 0 and low_open:
        return "a positive number" + ("" if high is None else f" <= {high:g}")
    if low == 0 and high is None:
        return "a number >= 0"
    if low is not None and high is not None:
        return f"a number in [{low:g}, {high:g}]"
    return "a number"


@dataclass(frozen=True)
class Fields:
    """One table of a map file being read, so that every error names its file and field.

    `where` is the table as the user wrote it (`[[obstacle]] #3`), empty for a flat file such
    as a ROS map.yaml.
    """

    file: str
    where: str
    data: dict[str, Any]

    def fail(self, key: str | None, message: str) -> NoReturn:
        if key is None:
            field = self.where
        elif self.where:
            field = f"{self.where} .{key}"
        else:
            field = key
        raise WardFormatError(f"{self.file}: {field}: {message}")

    def check_keys(self, allowed: Iterable[str]) -> None:
        """Reject keys the format does not know: they are almost always typos."""
        allowed = sorted(allowed)
        unknown = sorted(set(self.data) - set(allowed))
        if unknown:
            also = f" (also unknown: {', '.join(unknown[1:])})" if unknown[1:] else ""
            self.fail(unknown[0], f"unknown key{also}; expected one of {', '.join(allowed)}")

    def _get(self, key: str, default: Any, expected: str) -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            self.fail(key, f"missing; expected {expected}")
        return default

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
    ) -> float:
        """A finite number within [low, high] (or (low, high] when `low_open`)."""
        expected = _range_text(low, high, low_open)
        value = self._get(key, default, expected)
        ok = (
            is_number(value)
            and (low is None or (value > low if low_open else value >= low))
            and (high is None or value <= high)
        )
        if not ok:
            if low_open and high is not None and not (is_number(value) and value > high):
                expected = _range_text(low, None, low_open)  # a sanity cap, named when hit
            self.fail(key, f"expected {expected}, got {show(value)}")
        return float(value)

    def positive(self, key: str, default: Any = _MISSING, high: float | None = None) -> float:
        return self.number(key, default, low=0.0, high=high, low_open=True)

    def coordinate(self, key: str) -> float:
        return self.number(key, low=-MAX_COORD_M, high=MAX_COORD_M)

    def text(self, key: str, default: Any = _MISSING) -> str:
        value = self._get(key, default, "a string")
        if not isinstance(value, str) or not value:
            self.fail(key, f"expected a non-empty string, got {show(value)}")
        return value

    def choice(self, key: str, options: tuple[str, ...], default: Any = _MISSING) -> Any:
        expected = "one of " + ", ".join(f'"{o}"' for o in options)
        value = self._get(key, default, expected)
        if value not in options:
            self.fail(key, f"expected {expected}, got {show(value)}")
        return value

    def point(self, key: str, default: Any = _MISSING) -> Point:
        value = self._get(key, default, "[x, y] in metres")
        point = _as_point(value)
        if point is None:
            limit = f"|v| <= {MAX_COORD_M:g}"
            self.fail(key, f"expected [x, y] (two numbers, metres, {limit}), got {show(value)}")
        return point

    def points(self, key: str, at_least: int) -> tuple[Point, ...]:
        value = self._get(key, _MISSING, f"a list of at least {at_least} [x, y] points")
        points = [_as_point(v) for v in value] if isinstance(value, list) else [None]
        good = [p for p in points if p is not None]
        if len(points) < at_least or len(good) < len(points):
            self.fail(
                key, f"expected a list of at least {at_least} [x, y] points, got {show(value)}"
            )
        return tuple(good)

    def numbers(self, key: str, count: int, default: Any = _MISSING) -> tuple[float, ...]:
        """Exactly `count` non-negative numbers."""
        expected = f"a list of {count} numbers in [0, 1e6]"
        value = self._get(key, default, expected)
        ok = (
            isinstance(value, list | tuple)
            and len(value) == count
            and all(is_number(v) and 0 <= v <= 1e6 for v in value)
        )
        if not ok:
            self.fail(key, f"expected {expected}, got {show(value)}")
        return tuple(float(v) for v in value)


def parse_toml_ward(text: str, source: Path) -> Ward:
    """A `Ward` from the text of a project TOML map; `source` names the file in errors."""
    file = str(source)
    doc = _parse(text, file)
    _check_top_level(doc, file)
    name, frame = _read_map(Fields(file, "[map]", _table(doc, file, "map", required=True)), source)
    occupied = np.zeros(frame.shape, dtype=np.bool_)
    for wall in _entries(doc, file, "wall"):
        _draw_wall(occupied, frame, wall)
    places = _read_places(Fields(file, "[places]", _table(doc, file, "places", required=True)))
    _check_places(places, frame, occupied, file)
    return Ward(
        name=name,
        frame=frame,
        occupied=occupied,
        static_obstacles=_circles(doc, file, "obstacle", frame),
        unknown_obstacles=_circles(doc, file, "unknown", frame),
        dynamic_obstacles=_circles(doc, file, "dynamic", frame),
        places=places,
        pedestrians=_read_pedestrians(doc, file, frame),
        agv=_read_agv(Fields(file, "[agv]", _table(doc, file, "agv"))),
        planner=_read_planner(Fields(file, "[planner]", _table(doc, file, "planner"))),
        mission=_read_mission(doc, file, places),
        crowd=_read_crowd(Fields(file, "[crowd]", _table(doc, file, "crowd"))),
        source=source,
    )


def _read_crowd(fields: Fields) -> CrowdModel:
    """`[crowd] model = "oblivious" | "social"`: how the people of a run behave."""
    fields.check_keys(("model",))
    return fields.choice("model", _choices(Ward, "crowd"), Ward.crowd)


def _parse(text: str, file: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        at = re.search(r"\s*\(at line (\d+), column (\d+)\)$", message)
        where = f"line {at[1]}, column {at[2]}" if at else "end of file"
        what = message[: at.start()] if at else message.removesuffix(" (at end of document)")
        raise WardFormatError(f"{file}: {where}: invalid TOML: {what}") from exc


def _check_top_level(doc: dict[str, Any], file: str) -> None:
    expected = ", ".join(f"[[{k}]]" if t is list else f"[{k}]" for k, t in _TABLES.items())
    for key, value in doc.items():
        if key not in _TABLES:
            kind = "table" if isinstance(value, dict | list) else "top-level key"
            raise WardFormatError(f"{file}: [{key}]: unknown {kind}; expected one of {expected}")
        table = _TABLES[key]
        if table is dict and not isinstance(value, dict):
            raise WardFormatError(f"{file}: [{key}]: expected a table [{key}], got {show(value)}")
        if table is list and not (
            isinstance(value, list) and all(isinstance(v, dict) for v in value)
        ):
            raise WardFormatError(
                f"{file}: [[{key}]]: expected an array of tables, one [[{key}]] per entry"
            )


def _table(doc: dict[str, Any], file: str, key: str, required: bool = False) -> dict[str, Any]:
    if required and key not in doc:
        raise WardFormatError(f"{file}: [{key}]: missing; add a [{key}] table")
    return doc.get(key, {})


def _entries(doc: dict[str, Any], file: str, key: str) -> list[Fields]:
    return [Fields(file, f"[[{key}]] #{i}", t) for i, t in enumerate(doc.get(key, []), start=1)]


def _read_map(fields: Fields, source: Path) -> tuple[str, GridFrame]:
    fields.check_keys(("name", "width_m", "height_m", "resolution", "origin"))
    name = fields.text("name", source.stem)
    resolution = fields.positive("resolution", high=MAX_LENGTH_M)
    width = fields.positive("width_m", high=2 * MAX_COORD_M)
    height = fields.positive("height_m", high=2 * MAX_COORD_M)
    problem = grid_size_problem(height / resolution, width / resolution)
    if problem is not None:
        fields.fail("resolution", f"{width:g} m x {height:g} m at {resolution:g} m is {problem}")
    cols = _cell_count(fields, "width_m", width, resolution)
    rows = _cell_count(fields, "height_m", height, resolution)
    origin = fields.point("origin", [0.0, 0.0])
    return name, GridFrame(rows, cols, resolution, origin)


def _cell_count(fields: Fields, key: str, side: float, resolution: float) -> int:
    """Cells along one side: the side must be a whole number of cells."""
    cells = side / resolution
    if abs(cells - round(cells)) > 1e-6 * max(1.0, cells):
        fields.fail(key, f"expected a whole multiple of resolution ({resolution:g} m)")
    if round(cells) < 1:
        fields.fail(key, f"expected at least one cell of {resolution:g} m")
    return round(cells)


def _draw_wall(occupied: NDArray[np.bool_], frame: GridFrame, wall: Fields) -> None:
    """Mark the cells whose centres lie in a wall; a wall that covers none is an error."""
    wall.check_keys(("rect", "polyline", "thickness"))
    if ("rect" in wall.data) == ("polyline" in wall.data):
        wall.fail(None, "expected exactly one of rect = [x0, y0, x1, y1] or polyline = [[x, y]...]")
    if "rect" in wall.data:
        if "thickness" in wall.data:
            wall.fail("thickness", "only applies to a polyline; a rect has its own size")
        covered = _draw_rect(occupied, frame, _rect(wall))
    else:
        half = wall.positive("thickness", high=MAX_LENGTH_M) / 2.0
        points = wall.points("polyline", 2)
        segments = itertools.pairwise(points)
        covered = any([_draw_segment(occupied, frame, p, q, half) for p, q in segments])
    if not covered:
        wall.fail(
            None,
            f"covers no cell centre; make it thicker than the resolution "
            f"({frame.resolution:g} m) or move it inside the map",
        )


def _rect(wall: Fields) -> tuple[float, float, float, float]:
    value = wall.data["rect"]
    if not (isinstance(value, list) and len(value) == 4 and all(is_coordinate(v) for v in value)):
        wall.fail("rect", f"expected [x0, y0, x1, y1] (four numbers, metres), got {show(value)}")
    x0, y0, x1, y1 = (float(v) for v in value)
    return min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)


def _window(frame: GridFrame, box: tuple[float, float, float, float]) -> tuple[slice, slice] | None:
    """The rows and columns whose centres lie in an axis-aligned box (inclusive), if any."""
    eps = 1e-9
    x0, y0, x1, y1 = box
    ox, oy = frame.origin
    res = frame.resolution
    c0 = max(math.ceil((x0 - ox) / res - 0.5 - eps), 0)
    c1 = min(math.floor((x1 - ox) / res - 0.5 + eps), frame.cols - 1)
    r0 = max(math.ceil((y0 - oy) / res - 0.5 - eps), 0)
    r1 = min(math.floor((y1 - oy) / res - 0.5 + eps), frame.rows - 1)
    if c0 > c1 or r0 > r1:
        return None
    return slice(r0, r1 + 1), slice(c0, c1 + 1)


def _draw_rect(
    occupied: NDArray[np.bool_], frame: GridFrame, box: tuple[float, float, float, float]
) -> bool:
    window = _window(frame, box)
    if window is not None:
        occupied[window] = True
    return window is not None


def _draw_segment(
    occupied: NDArray[np.bool_], frame: GridFrame, p: Point, q: Point, half: float
) -> bool:
    """Mark cells whose centres are within `half` of segment pq (round ends)."""
    box = (
        min(p[0], q[0]) - half,
        min(p[1], q[1]) - half,
        max(p[0], q[0]) + half,
        max(p[1], q[1]) + half,
    )
    window = _window(frame, box)
    if window is None:
        return False
    rows, cols = window
    xs = frame.origin[0] + (np.arange(cols.start, cols.stop) + 0.5) * frame.resolution
    ys = frame.origin[1] + (np.arange(rows.start, rows.stop) + 0.5) * frame.resolution
    px, py = xs[None, :] - p[0], ys[:, None] - p[1]
    dx, dy = q[0] - p[0], q[1] - p[1]
    length2 = dx * dx + dy * dy
    t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0) if length2 > 0 else 0.0
    near = np.hypot(px - t * dx, py - t * dy) <= half + 1e-9
    occupied[window] |= near
    return bool(near.any())


def _circles(doc: dict[str, Any], file: str, key: str, frame: GridFrame) -> tuple[Circle, ...]:
    circles = []
    for entry in _entries(doc, file, key):
        entry.check_keys(("x", "y", "radius"))
        radius = entry.positive("radius", high=MAX_LENGTH_M)
        circle = Circle(entry.coordinate("x"), entry.coordinate("y"), radius)
        if not frame.contains_point(circle.x, circle.y):
            entry.fail(None, f"centre ({circle.x:g}, {circle.y:g}) {_outside(frame)}")
        circles.append(circle)
    return tuple(circles)


def _outside(frame: GridFrame) -> str:
    ox, oy = frame.origin
    return (
        f"lies outside the map (x {ox:g}..{ox + frame.width_m:g}, "
        f"y {oy:g}..{oy + frame.height_m:g} m)"
    )


def _read_places(fields: Fields) -> dict[str, Point]:
    places = {name: fields.point(name) for name in fields.data}
    for required in ("start", "goal"):
        if required not in places:
            fields.fail(required, "missing; every map needs a start and a goal place")
    return places


def _check_places(
    places: dict[str, Point], frame: GridFrame, occupied: NDArray[np.bool_], file: str
) -> None:
    fields = Fields(file, "[places]", {})
    for name, (x, y) in places.items():
        if not frame.contains_point(x, y):
            fields.fail(name, f"({x:g}, {y:g}) {_outside(frame)}")
        if occupied[frame.world_to_cell(x, y)]:
            fields.fail(name, f"({x:g}, {y:g}) lies inside a wall; move it into free space")


def _read_pedestrians(doc: dict[str, Any], file: str, frame: GridFrame) -> tuple[Pedestrian, ...]:
    modes = _choices(Pedestrian, "mode")
    people: list[Pedestrian] = []
    for i, entry in enumerate(_entries(doc, file, "pedestrian"), start=1):
        entry.check_keys(("name", "route", "speed", "mode", "radius"))
        mode = entry.choice("mode", modes, "bounce")
        person = Pedestrian(
            name=entry.text("name", f"pedestrian{i}"),
            route=entry.points("route", 2 if mode in ("loop", "bounce") else 1),
            speed=entry.positive("speed", 1.0, high=10.0),
            mode=mode,
            radius=entry.positive("radius", 0.3, high=5.0),
        )
        if any(p.name == person.name for p in people):
            entry.fail("name", f"duplicate name {show(person.name)}; names must be unique")
        for x, y in person.route:
            if not frame.contains_point(x, y):
                entry.fail("route", f"point ({x:g}, {y:g}) {_outside(frame)}")
        people.append(person)
    return tuple(people)


def _read_agv(fields: Fields) -> AgvSpec:
    defaults = AgvSpec()
    keys = ("radius", "max_speed", "max_accel", "max_yaw_rate", "sensor_range")
    fields.check_keys(keys)
    highs = {"radius": 50.0, "sensor_range": MAX_LENGTH_M}
    return AgvSpec(
        **{k: fields.positive(k, getattr(defaults, k), high=highs.get(k, 100.0)) for k in keys}
    )


def _four(values: tuple[float, ...]) -> tuple[float, float, float, float]:
    a, b, c, d = values
    return (a, b, c, d)


def _read_planner(fields: Fields) -> PlannerDefaults:
    d = PlannerDefaults()
    fields.check_keys(
        (
            "preset",
            "weights",
            "threat",
            "threat_margin",
            "turn",
            "diagonal",
            "cost_form",
            "heuristic",
        )
    )
    weights = _four(fields.numbers("weights", 4, d.weights))
    if not weights[0] > 0:
        fields.fail("weights", f"a (cost so far) must be > 0, got {show(fields.data['weights'])}")
    return PlannerDefaults(
        preset=fields.choice("preset", _choices(PlannerDefaults, "preset"), d.preset),
        weights=weights,
        threat=fields.choice("threat", _choices(PlannerDefaults, "threat"), d.threat),
        threat_margin=fields.positive("threat_margin", d.threat_margin, high=MAX_LENGTH_M),
        turn=fields.choice("turn", _choices(PlannerDefaults, "turn"), d.turn),
        diagonal=fields.number("diagonal", d.diagonal, low=1.0, high=2.0),
        cost_form=fields.choice("cost_form", _choices(PlannerDefaults, "cost_form"), d.cost_form),
        heuristic=fields.choice("heuristic", _choices(PlannerDefaults, "heuristic"), d.heuristic),
    )


def _read_mission(doc: dict[str, Any], file: str, places: dict[str, Point]) -> tuple[Stop, ...]:
    """The stops after `start`; without any [[mission]] the AGV drives to `goal`."""
    stops = []
    for entry in _entries(doc, file, "mission"):
        entry.check_keys(("place", "dwell"))
        place = entry.text("place")
        if place not in places:
            entry.fail("place", f"unknown place {show(place)}; expected one of {', '.join(places)}")
        stops.append(Stop(place, entry.number("dwell", 0.0, low=0.0, high=86400.0)))
    return tuple(stops) if stops else (Stop("goal"),)

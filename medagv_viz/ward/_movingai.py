"""MovingAI benchmark maps (`.map`) and scenarios (`.scen`), https://movingai.com/benchmarks/.

The benchmark's (0, 0) is the upper-left cell and y grows downwards; ours is the lower-left
with y up. Real files stray from the format (no `type` or `version` line, odd case, spaces
instead of tabs), so parsing is lenient about those and strict about the grid itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np
from numpy.typing import NDArray

from medagv_viz.ward._grid import GridFrame
from medagv_viz.ward._model import Ward, WardFormatError

_TERRAIN = {".": False, "G": False, "S": False, "W": False, "@": True, "O": True, "T": True}
# -1 marks a character that is not terrain; indexed by byte value.
_LOOKUP = np.full(256, -1, dtype=np.int8)
for _char, _blocked in _TERRAIN.items():
    _LOOKUP[ord(_char)] = int(_blocked)
_INT_FIELDS = ("bucket", "width", "height", "start_x", "start_y", "goal_x", "goal_y")
_SCEN_FIELDS = ("bucket", "map", *_INT_FIELDS[1:], "optimal_length")


@dataclass(frozen=True)
class Scenario:
    """One benchmark problem, in the file's own terms: cells are (x=column, y=row from top).

    Convert a cell with `movingai_cell`. `optimal_length` uses sqrt(2) diagonals and no
    corner cutting.
    """

    bucket: int
    map_name: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def movingai_cell(ward_or_rows: Ward | int, x: int, y: int) -> tuple[int, int]:
    """Our `(row, col)` for the benchmark's (x=column, y=row from the top): row = H-1-y.

    `ward_or_rows` is the loaded map or its height H in cells.
    """
    if isinstance(ward_or_rows, Ward):
        rows, cols = ward_or_rows.frame.shape
    else:
        rows, cols = ward_or_rows, None
    if not 0 <= y < rows or x < 0 or (cols is not None and x >= cols):
        raise ValueError(f"MovingAI cell (x={x}, y={y}) is outside a map of {rows} rows")
    return rows - 1 - y, x


def parse_movingai_map(text: str, source: Path) -> Ward:
    """A `Ward` (1 m cells, origin (0, 0)) from the text of a `.map` file."""
    file = str(source)
    lines = text.splitlines()
    height, width, first = _read_header(lines, file)
    body = _grid_lines(lines, first, height, file)
    blocked = _terrain(body, first, width, file)
    frame = GridFrame(height, width, 1.0, (0.0, 0.0))
    occupied = np.ascontiguousarray(np.flipud(blocked))
    return Ward(name=source.stem, frame=frame, occupied=occupied, source=source)


def _read_header(lines: list[str], file: str) -> tuple[int, int, int]:
    """`height`, `width` and the index of the first grid line (after the `map` line)."""
    sizes: dict[str, int] = {}
    for number, line in enumerate(lines, start=1):
        words = line.split()
        key = words[0].lower() if words else ""
        if key == "map" and len(words) == 1:
            missing = [k for k in ("height", "width") if k not in sizes]
            if missing:
                _fail(file, number, f"'map' before '{missing[0]}'; add a '{missing[0]} N' line")
            return sizes["height"], sizes["width"], number
        if key in ("height", "width"):
            sizes[key] = _positive_int(words, file, number)
        elif key and key != "type":
            _fail(file, number, f"unexpected {line.strip()!r}; expected type, height, width, map")
    raise WardFormatError(f"{file}: end of file: no 'map' line; the grid must follow 'map'")


def _positive_int(words: list[str], file: str, number: int) -> int:
    if len(words) == 2 and words[1].isdigit() and int(words[1]) > 0:
        return int(words[1])
    _fail(file, number, f"expected '{words[0]} N' with a positive integer N")


def _grid_lines(lines: list[str], first: int, height: int, file: str) -> list[str]:
    """The grid rows after `map`, trailing whitespace and blank lines at the end dropped."""
    body = [line.rstrip() for line in lines[first:]]
    while body and not body[-1]:
        body.pop()
    if len(body) != height:
        _fail(file, first, f"expected {height} grid rows after 'map' (height), found {len(body)}")
    return body


def _terrain(body: list[str], first: int, width: int, file: str) -> NDArray[np.bool_]:
    """Blocked cells in file order (top row first)."""
    for i, row in enumerate(body):
        if len(row) != width:
            _fail(file, first + 1 + i, f"row has {len(row)} cells, expected {width} (width)")
    codes = np.frombuffer("".join(body).encode("ascii", "replace"), dtype=np.uint8)
    states = _LOOKUP[codes].reshape(len(body), width)
    bad = np.argwhere(states < 0)
    if len(bad):
        r, c = (int(v) for v in bad[0])
        expected = " ".join(_TERRAIN)
        _fail(
            file,
            first + 1 + r,
            f"column {c + 1}: unknown terrain {body[r][c]!r}; expected one of {expected}",
        )
    return states == 1


def parse_scenarios(text: str, file: str) -> list[Scenario]:
    """The problems of a `.scen` file; a leading `version` line is optional."""
    scenarios = []
    first = True
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        if first and line.split()[0].lower() == "version":
            first = False
            continue
        first = False
        scenarios.append(_scenario(line, file, number))
    return scenarios


def _scenario(line: str, file: str, number: int) -> Scenario:
    values = line.strip().split("\t") if "\t" in line else line.split()
    values = [v.strip() for v in values]
    if len(values) != len(_SCEN_FIELDS):
        _fail(
            file,
            number,
            f"expected {len(_SCEN_FIELDS)} fields ({' '.join(_SCEN_FIELDS)}), got {len(values)}",
        )
    fields = dict(zip(_SCEN_FIELDS, values, strict=True))
    ints = {k: _int_field(fields, k, file, number) for k in _INT_FIELDS}
    _check_inside(ints, file, number)
    return Scenario(
        bucket=ints["bucket"],
        map_name=fields["map"],
        width=ints["width"],
        height=ints["height"],
        start=(ints["start_x"], ints["start_y"]),
        goal=(ints["goal_x"], ints["goal_y"]),
        optimal_length=_length(fields["optimal_length"], file, number),
    )


def _check_inside(ints: dict[str, int], file: str, number: int) -> None:
    """Start and goal must be cells of the width x height map the row names."""
    for axis, size in (("x", "width"), ("y", "height")):
        for point in ("start", "goal"):
            value = ints[f"{point}_{axis}"]
            if not 0 <= value < ints[size]:
                expected = f"expected 0..{ints[size] - 1} ({size}), got {value}"
                _fail(file, number, f"{point}_{axis}: {expected}")


def _int_field(fields: dict[str, str], key: str, file: str, number: int) -> int:
    try:
        return int(fields[key])
    except ValueError:
        _fail(file, number, f"{key}: expected an integer, got {fields[key]!r}")


def _length(value: str, file: str, number: int) -> float:
    try:
        length = float(value)
    except ValueError:
        length = -1.0
    if not (math.isfinite(length) and length >= 0):
        _fail(file, number, f"optimal_length: expected a number >= 0, got {value!r}")
    return length


def _fail(file: str, number: int, message: str) -> NoReturn:
    raise WardFormatError(f"{file}: line {number}: {message}")

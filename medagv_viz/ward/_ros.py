"""ROS map_server maps: a `map.yaml` beside a PGM/PNG image, as written by map_saver.

Unknown cells (neither free nor occupied by the thresholds) count as occupied: the planner
must not drive where the map does not know the floor. That makes `occupied_thresh` moot for
the boolean grid; it is still validated so that a broken yaml is reported.
"""

from __future__ import annotations

import re
import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from medagv_viz.ward._grid import MAX_CELLS, GridFrame, grid_size_problem
from medagv_viz.ward._model import MAX_LENGTH_M, Ward, WardFormatError
from medagv_viz.ward._toml import Fields, is_coordinate, show

_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
_MODES = ("trinary", "scale", "raw")


def parse_ros_map(text: str, source: Path) -> Ward:
    """A `Ward` from the text of a map.yaml; the image is read relative to its folder."""
    fields = Fields(str(source), "", _parse_yaml(text, str(source)))
    fields.check_keys(_KEYS)
    resolution = fields.positive("resolution", high=MAX_LENGTH_M)
    origin = _origin(fields)
    negate = _negate(fields)
    free_thresh = fields.number("free_thresh", 0.25, low=0.0, high=1.0)
    occupied_thresh = fields.number("occupied_thresh", 0.65, low=0.0, high=1.0)
    if free_thresh > occupied_thresh:
        fields.fail("free_thresh", f"expected at most occupied_thresh ({occupied_thresh:g})")
    mode = fields.choice("mode", _MODES, "trinary")
    pixels = _read_image(fields, source.parent)
    free = _free_cells(pixels, mode, negate, free_thresh)
    occupied = np.ascontiguousarray(np.flipud(~free))
    frame = GridFrame(occupied.shape[0], occupied.shape[1], resolution, origin)
    return Ward(name=source.stem, frame=frame, occupied=occupied, source=source)


def _parse_yaml(text: str, file: str) -> dict[str, Any]:
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "file"
        problem = " ".join((getattr(exc, "problem", None) or str(exc)).split())
        raise WardFormatError(f"{file}: {where}: invalid YAML: {problem}") from exc
    if not isinstance(doc, dict):
        raise WardFormatError(
            f"{file}: file: expected a mapping with image, resolution and origin, got {show(doc)}"
        )
    return doc


def _origin(fields: Fields) -> tuple[float, float]:
    """The lower-left pixel's pose; a rotated map would need a rotated grid, so refuse it."""
    expected = "[x, y, yaw] (metres, radians)"
    value = fields.data.get("origin")
    if value is None:
        fields.fail("origin", f"missing; expected {expected}")
    if not (isinstance(value, list) and len(value) == 3 and all(map(is_coordinate, value))):
        fields.fail("origin", f"expected {expected}, got {show(value)}")
    x, y, yaw = (float(v) for v in value)
    if abs(yaw) > 1e-12:
        fields.fail("origin", f"yaw {yaw:g} rad: rotated origins are unsupported; use yaw 0")
    return (x, y)


def _negate(fields: Fields) -> bool:
    value = fields.data.get("negate", 0)
    if value not in (0, 1):
        fields.fail("negate", f"expected 0 or 1, got {show(value)}")
    return bool(value)


# What Pillow raises for a truncated, garbled or hostile image file besides OSError.
_IMAGE_ERRORS = (
    UnidentifiedImageError,
    OSError,
    ValueError,
    SyntaxError,
    EOFError,
    struct.error,
    Image.DecompressionBombError,
)


def _read_image(fields: Fields, folder: Path) -> NDArray[np.float64]:
    """The image's pixels as the mean of the colour channels (0..255), alpha ignored.

    The size in the header is checked against the cell limit before any pixel is decoded.
    """
    path = folder / fields.text("image")
    if path.is_dir():
        fields.fail("image", f"{path} is a directory; expected a PGM or PNG file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                width, height = image.size
                problem = grid_size_problem(height, width)
                if problem is not None:
                    fields.fail("image", f"{path.name} is {problem}")
                image.load()
                return _channel_mean(image, fields)
    except FileNotFoundError:
        fields.fail("image", f"file not found: {path}")
    except WardFormatError:
        raise
    except Image.DecompressionBombError as exc:  # Pillow refuses before we see the size
        pixels = re.search(r"\((\d+) pixels\)", str(exc))
        size = f"{int(pixels[1]):,} pixels" if pixels else "too large"
        fields.fail("image", f"{path.name} is {size}; the limit is {MAX_CELLS:,} cells")
    except _IMAGE_ERRORS as exc:
        detail = " ".join(str(exc).split())[:80]
        why = f"{type(exc).__name__}: {detail}" if detail else type(exc).__name__
        fields.fail("image", f"cannot read {path} as an image ({why})")


def _channel_mean(image: Image.Image, fields: Fields) -> NDArray[np.float64]:
    if image.mode in ("1", "P", "PA"):
        image = image.convert("RGBA" if image.mode == "PA" else "RGB")
    if image.mode not in ("L", "LA", "RGB", "RGBA"):
        fields.fail("image", f"unsupported pixel mode {image.mode}; save it as 8-bit grey or RGB")
    pixels = np.asarray(image, dtype=np.float64)
    if pixels.ndim == 2:
        return pixels
    channels = pixels[..., :-1] if image.mode in ("LA", "RGBA") else pixels
    return channels.mean(axis=2)


def _free_cells(
    pixels: NDArray[np.float64], mode: str, negate: bool, free_thresh: float
) -> NDArray[np.bool_]:
    """Cells map_server would call free, in image order (top row first)."""
    if mode == "raw":
        return np.rint(pixels) == 0
    shade = pixels / 255.0
    occupancy = shade if negate else 1.0 - shade
    return occupancy < free_thresh

"""A realistic hospital floor at SLAM-map resolution, for figures at the size of real maps.

The bundled wards are 10 cm grids of a few hundred thousand cells; a map built by a robot's
SLAM is typically 5 cm and larger. `hospital_floor` renders a floor plan (two corridors,
rooms with doors on both sides, beds and trolleys in the rooms) at any resolution, with the
ragged wall edges and speckles of a scanned map, deterministically from a seed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from medagv_viz.ward import GridFrame

WALL = 0.15  # wall thickness (m)
CORRIDOR = 3.0  # corridor width (m)
DOOR = 1.4  # door width (m)


def _fill(occ: NDArray[np.bool_], res: float, x0: float, y0: float, x1: float, y1: float) -> None:
    """Mark the rectangle [x0, x1] x [y0, y1] (m) occupied."""
    rows, cols = occ.shape
    r0, r1 = max(int(round(y0 / res)), 0), min(int(round(y1 / res)), rows)
    c0, c1 = max(int(round(x0 / res)), 0), min(int(round(x1 / res)), cols)
    occ[r0:r1, c0:c1] = True


def _clear(occ: NDArray[np.bool_], res: float, x0: float, y0: float, x1: float, y1: float) -> None:
    rows, cols = occ.shape
    r0, r1 = max(int(round(y0 / res)), 0), min(int(round(y1 / res)), rows)
    c0, c1 = max(int(round(x0 / res)), 0), min(int(round(x1 / res)), cols)
    occ[r0:r1, c0:c1] = False


def hospital_floor(
    width: float = 56.0, height: float = 28.0, resolution: float = 0.05, seed: int = 0
) -> tuple[GridFrame, NDArray[np.bool_], dict[str, tuple[float, float]]]:
    """A floor of `width` x `height` m at `resolution`: its frame, occupancy and named places.

    A 3 m corridor runs east-west through the middle and another north-south; rooms 4-6 m
    wide line both sides of the long corridor, each with a door onto it, furnished with a
    few beds and trolleys. "start" lies in the south-west room, "goal" in the north-east
    room, so the route between them runs the length of the floor (~70 m on the default).
    """
    rng = np.random.default_rng(seed)
    frame = GridFrame(round(height / resolution), round(width / resolution), resolution)
    occ = np.zeros(frame.shape, dtype=np.bool_)
    res = resolution
    for x0, y0, x1, y1 in ((0, 0, width, WALL), (0, height - WALL, width, height)):
        _fill(occ, res, x0, y0, x1, y1)
    _fill(occ, res, 0, 0, WALL, height)
    _fill(occ, res, width - WALL, 0, width, height)
    cy0 = height / 2 - CORRIDOR / 2  # the long corridor's walls
    cy1 = height / 2 + CORRIDOR / 2
    cx0 = width / 2 - CORRIDOR / 2  # the cross corridor's walls
    cx1 = width / 2 + CORRIDOR / 2
    _fill(occ, res, 0, cy0 - WALL, width, cy0)
    _fill(occ, res, 0, cy1, width, cy1 + WALL)
    places: dict[str, tuple[float, float]] = {}
    for side, (y0, y1) in (("south", (WALL, cy0 - WALL)), ("north", (cy1 + WALL, height - WALL))):
        for x_lo, x_hi in ((WALL, cx0), (cx1, width - WALL)):
            if x_hi == cx0:  # the cross corridor's walls
                _fill(occ, res, cx0 - WALL, y0, cx0, y1)
            else:
                _fill(occ, res, cx1, y0, cx1 + WALL, y1)
            x = x_lo
            rooms = []
            while x_hi - x > 4.0:
                w = float(rng.uniform(4.0, 6.0))
                if x_hi - (x + w) < 4.0:
                    w = x_hi - x
                rooms.append((x, x + w))
                x += w
            for i, (a, b) in enumerate(rooms):
                if i > 0:
                    _fill(occ, res, a - WALL / 2, y0, a + WALL / 2, y1)
                door = float(rng.uniform(a + 0.5, b - 0.5 - DOOR))
                wall_y = (cy0 - WALL, cy0) if side == "south" else (cy1, cy1 + WALL)
                _clear(occ, res, door, wall_y[0], door + DOOR, wall_y[1])
                near_door = y1 - 2.5 if side == "south" else y0 + 2.5
                for _ in range(int(rng.integers(1, 4))):  # beds (1 x 2 m) and trolleys
                    bw, bh = (1.0, 2.0) if rng.random() < 0.6 else (0.6, 0.6)
                    if y1 - y0 < bh + 0.6:
                        continue  # a room too shallow for it
                    bx = float(rng.uniform(a + 0.3, b - 0.3 - bw))
                    by = float(rng.uniform(y0 + 0.3, y1 - 0.3 - bh))
                    if (
                        side == "south"
                        and by + bh > near_door
                        or side == "north"
                        and by < near_door
                    ):
                        continue  # keep the way from the door into the room clear
                    _fill(occ, res, bx, by, bx + bw, by + bh)
            if side == "south" and x_lo == WALL:
                a, b = rooms[0]
                places["start"] = ((a + b) / 2, y0 + 1.0)
            if side == "north" and x_hi == width - WALL:
                a, b = rooms[-1]
                places["goal"] = ((a + b) / 2, y1 - 1.0)
    _clear(occ, res, cx0, cy0 - WALL, cx1, cy0)  # the cross corridor meets the long one
    _clear(occ, res, cx0, cy1, cx1, cy1 + WALL)
    # a scanned map: ragged wall faces and a few speckles
    edge = occ & ~np.roll(occ, 1, 0) | occ & ~np.roll(occ, -1, 0)
    edge |= occ & ~np.roll(occ, 1, 1) | occ & ~np.roll(occ, -1, 1)
    grow = np.argwhere(edge)
    grow = grow[rng.random(grow.shape[0]) < 0.08]
    offset = rng.integers(-1, 2, grow.shape)
    cells = np.clip(grow + offset, 0, np.array(frame.shape) - 1)
    occ[cells[:, 0], cells[:, 1]] = True
    speckles = rng.integers(0, np.array(frame.shape), (int(occ.size * 2e-5), 2))
    occ[speckles[:, 0], speckles[:, 1]] = True
    return frame, occ, places

"""Occupancy -> exact configuration space -> threat (eq. 1) -> per-cell step multiplier.

The configuration space is exact and conservative at any resolution: a cell is blocked when
the AGV's disc centred on the cell centre overlaps an occupied cell (a closed square) or a
circle, and a move is an edge only if the disc stays clear along its whole segment (the
capsule). Which moves need their own check:

- an orthogonal move between two free cells is always clear of squares: along the segment
  the distance to any grid-aligned square is least at an end;
- a diagonal past two free side cells (the corner rule) is clear of squares as well: every
  square outside the 2x2 block around the move is at least as far from each point of the
  segment as from one of the four cell centres, and the block's squares would block one;
- neither holds for circles (a small circle beside the middle of a move), nor for a diagonal
  that cuts a corner. Those moves are marked in `edge_blocked` (bit k: move k leaves the
  cell through an obstacle), which every kernel honours.

The field is kept up to date locally: adding, moving or removing a circle recomputes a window
around it and reports the cells whose multiplier or edge bits changed, which is exactly
what an incremental planner needs to hear.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from collections.abc import Set as AbstractSet
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import label
from scipy.signal import fftconvolve

from medagv_viz.planning._geometry import (
    circle_clearance,
    half_steps_to_m,
    segment_box_distance,
    segment_circle_distance,
    segments_squares_distance,
    square_half_steps_at_centres,
    squares_distance,
    squares_nearest,
)
from medagv_viz.planning._model import CostModel
from medagv_viz.ward import Circle, GridFrame, ThreatModel

# The 8 moves, counter-clockwise from east (as in the kernels): (row step, column step).
MOVES = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))


def threat_cost(
    clearance: NDArray[np.float64] | float, margin: float, model: ThreatModel = "decay"
) -> NDArray[np.float64]:
    """The obstacle threat J of eq. (1) as a function of clearance delta = D - R (metres).

    With s = 2 * delta / margin (so that s runs over the paper's 0..2 cells for any margin):
    "decay" (default, the stated intent): J = 2^((2 - s)^2) - 1, 15 at the obstacle, 0 at
    the margin; "paper" (eq. 1 as printed): J = 2^(s^2), 1 at the obstacle rising to 16 at
    the margin. Both are 0 beyond the margin and +inf inside the obstacle (delta < 0).
    """
    delta = np.asarray(clearance, dtype=np.float64)
    if margin <= 0:
        return np.where(delta < 0, np.inf, 0.0)
    s = np.clip(2.0 * delta / margin, 0.0, 2.0)
    band = np.exp2((2.0 - s) ** 2) - 1.0 if model == "decay" else np.exp2(s**2)
    return np.where(delta < 0, np.inf, np.where(delta > margin, 0.0, band))


class _CircleTable:
    """The field's circles as rows (x, y, radius) of one array, so that the few near a window
    or some points are picked out by a handful of vectorised comparisons instead of a Python
    loop over them all (a random 1000² map holds 1,500 circles: a pedestrian's step cost
    10.8 ms of such a loop); rows of removed circles are refilled from the last row."""

    def __init__(self) -> None:
        self._xyr = np.empty((8, 3))
        self._keys: list[int] = []
        self._row: dict[int, int] = {}

    def put(self, key: int, circle: Circle) -> None:
        """Add the circle `key`, or move it to `circle`."""
        row = self._row.get(key)
        if row is None:
            row = len(self._keys)
            if row == self._xyr.shape[0]:
                grown = np.empty((2 * row, 3))
                grown[:row] = self._xyr
                self._xyr = grown
            self._keys.append(key)
            self._row[key] = row
        self._xyr[row] = (circle.x, circle.y, circle.radius)

    def drop(self, key: int) -> None:
        row = self._row.pop(key)
        last = self._keys.pop()
        if last != key:
            self._keys[row] = last
            self._row[last] = row
            self._xyr[row] = self._xyr[len(self._keys)]

    def near(self, x0: float, x1: float, y0: float, y1: float, pad: float) -> list[int]:
        """Keys of the circles whose bounding box, widened by `pad`, meets the box
        [x0, x1] x [y0, y1] (a circle beyond every point of it by more than `pad` is not
        among them)."""
        xyr = self._xyr[: len(self._keys)]
        ext = xyr[:, 2] + pad
        x, y = xyr[:, 0], xyr[:, 1]
        hit = (x + ext >= x0) & (x - ext <= x1) & (y + ext >= y0) & (y - ext <= y1)
        return [self._keys[i] for i in np.flatnonzero(hit)]


@dataclass(frozen=True)
class CircleHandle:
    """A circle placed on the field; pass it back to move or remove it."""

    id: int
    circle: Circle


class CostField:
    """The planner's view of the world: which cells and moves are blocked, what entering costs.

    Arrays are `[row, col]`, row 0 at the bottom. `distance` is the exact distance (m) from a
    cell centre to the nearest obstacle surface (occupied square or circle; 0 inside), capped
    at the reach of the threat; `clearance` subtracts the AGV radius; `blocked` is the
    configuration-space obstacle map (`distance < radius`, or inside); `edge_blocked` holds a
    bit per move whose swept disc would touch an obstacle; `multiplier` = 1 + d * J, +inf
    where blocked, in float32 (every planner reads these same values, so their costs agree
    bit for bit). The planner reads only `blocked`, `edge_blocked` and `multiplier`, which
    are kept; `distance`, `clearance` and `threat` (J) are derived when asked for, with the
    same arithmetic (so bit for bit the same), from the walls' squared distances in half
    cells (exact integers, 2 bytes per cell) rather than held as float64 arrays.
    """

    def __init__(
        self,
        frame: GridFrame,
        occupied: NDArray[np.bool_],
        model: CostModel,
        circles: Iterable[Circle] = (),
    ) -> None:
        if occupied.shape != frame.shape:
            raise ValueError(f"occupied has shape {occupied.shape}, frame says {frame.shape}")
        self.frame = frame
        self.model = model
        res = frame.resolution
        self._static = np.ascontiguousarray(occupied, dtype=np.bool_)
        self.reach = model.robot_radius + model.threat_margin + res
        # the walls' distances as exact squared half cells, beyond the reach as far
        limit = math.ceil(2.0 * self.reach / res) + 1
        self._static_steps = square_half_steps_at_centres(self._static, limit)
        unspecked = _without_specks(self._static, res, model.speck_area)
        self._threat_steps = (
            self._static_steps
            if unspecked is self._static
            else square_half_steps_at_centres(unspecked, limit)
        )  # specks block but radiate no threat
        self._static_edges = self._corner_cut_edges()
        self._circles: dict[int, Circle] = {}
        self._table = _CircleTable()
        self._next_id = 0
        self._xs = frame.origin[0] + (np.arange(frame.cols, dtype=np.float64) + 0.5) * res
        self._ys = frame.origin[1] + (np.arange(frame.rows, dtype=np.float64) + 0.5) * res
        self.blocked = np.empty(frame.shape, dtype=np.bool_)
        self.edge_blocked = np.zeros(frame.shape, dtype=np.uint8)
        self.multiplier = np.empty(frame.shape, dtype=np.float32)
        self._top: float | None = None  # max_threat; None: to be derived from the whole map
        self._top_at = (0, 0)  # a cell that has it
        for circle in circles:
            self._place(self._next_id, circle)
            self._next_id += 1
        self._recompute(0, frame.rows, 0, frame.cols)

    def _place(self, key: int, circle: Circle) -> None:
        self._circles[key] = circle
        self._table.put(key, circle)

    def _circles_near(
        self, x: NDArray[np.float64], y: NDArray[np.float64], pad: float
    ) -> list[Circle]:
        """The circles within `pad` of the bounding box of the points (x, y): all that
        can come closer to one of them than `pad`."""
        if x.size == 0:
            return []
        keys = self._table.near(float(x.min()), float(x.max()), float(y.min()), float(y.max()), pad)
        return [self._circles[key] for key in keys]

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """Cells whose centre lies in a wall, a static map cell or a circle on the field."""
        return self._static | (self.distance <= 0.0)

    def array_bytes(self) -> int:
        """Memory held by the field's per-cell arrays (the benchmark's bytes per cell)."""
        arrays = [
            self._static,
            self._static_steps,
            self.blocked,
            self.edge_blocked,
            self.multiplier,
        ]
        if self._static_edges is not None:
            arrays.append(self._static_edges)
        if self._threat_steps is not self._static_steps:
            arrays.append(self._threat_steps)
        return sum(int(a.nbytes) for a in arrays)

    @property
    def distance(self) -> NDArray[np.float64]:
        """Exact distance (m) from each cell centre to the nearest obstacle surface, capped at
        the reach (a new array, computed from the walls' distances and the circles)."""
        return self._distances(0, self.frame.rows, 0, self.frame.cols)[0]

    @property
    def threat(self) -> NDArray[np.float64]:
        """The threat J of each cell (eq. 1; +inf where blocked), as the multiplier saw it."""
        _, tdist = self._distances(0, self.frame.rows, 0, self.frame.cols)
        return self._threat_of(tdist, self.blocked)

    @property
    def max_threat(self) -> float:
        """The largest finite threat J (0 if none): the top of the threat's colour scale.

        Kept as windows are recomputed, so that the live legend need not derive the whole
        map's threat per new plan; the whole map is read only after the cell that had it was
        recomputed lower with nothing in its window as high."""
        if self._top is None:
            self._note_top(self.threat, 0, 0)
        assert self._top is not None
        return self._top

    @property
    def static_occupied(self) -> NDArray[np.bool_]:
        """The map's own occupied cells (walls), without the circles."""
        return self._static

    @property
    def clearance(self) -> NDArray[np.float64]:
        return self.distance - self.model.robot_radius

    @property
    def circles(self) -> dict[int, Circle]:
        return dict(self._circles)

    def is_free(self, x: float, y: float) -> bool:
        """Whether the AGV's centre may stand at world point (x, y): its disc touches nothing."""
        if not self.frame.contains_point(x, y):
            return False
        d = self.surface_distance(np.array([x]), np.array([y]))[0]
        r = self.model.robot_radius
        return bool(d >= r and d > 0.0)

    def surface_distance(
        self, x: NDArray[np.float64], y: NDArray[np.float64], cap: float | None = None
    ) -> NDArray[np.float64]:
        """Exact distance (m) from world points to the nearest wall square or circle surface.

        0 inside an obstacle; exact up to `cap` (default: the field's reach), `cap` beyond.
        """
        cap = self.reach if cap is None else cap
        f = self.frame
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1)
        walls = squares_distance(self._static, f.origin[0], f.origin[1], f.resolution, x, y, cap)
        # beyond `cap` a circle cannot undercut `walls`, which read `cap` there
        return np.minimum(walls, circle_clearance(x, y, self._circles_near(x, y, cap)))

    def nearest_surface(
        self, x: NDArray[np.float64], y: NDArray[np.float64], cap: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Exact distance (m) from points to the nearest wall square or circle, and that
        nearest surface point `(N, 2)` (NaN beyond `cap`, where the distance reads `cap`)."""
        f = self.frame
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1)
        d, qx, qy = squares_nearest(self._static, f.origin[0], f.origin[1], f.resolution, x, y, cap)
        for circle in self._circles_near(x, y, cap):  # d <= cap: farther ones are not closer
            gap = np.hypot(x - circle.x, y - circle.y)
            dc = np.maximum(gap - circle.radius, 0.0)
            closer = dc < d
            if closer.any():
                scale = circle.radius / np.maximum(gap[closer], 1e-12)
                qx[closer] = circle.x + (x[closer] - circle.x) * scale
                qy[closer] = circle.y + (y[closer] - circle.y) * scale
                d[closer] = dc[closer]
        return d, np.column_stack((qx, qy))

    def segment_distance(
        self, xy: NDArray[np.float64], cap: float | None = None
    ) -> NDArray[np.float64]:
        """Exact distance (m) from each segment of the polyline `xy` (N, 2) to the obstacles.

        What a disc of radius r swept along the segment clears is this minus r. Exact up to
        `cap` (default: the field's reach).
        """
        cap = self.reach if cap is None else cap
        f = self.frame
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ax, ay = np.ascontiguousarray(xy[:-1, 0]), np.ascontiguousarray(xy[:-1, 1])
        bx, by = np.ascontiguousarray(xy[1:, 0]), np.ascontiguousarray(xy[1:, 1])
        o = f.origin
        walls = segments_squares_distance(
            self._static, o[0], o[1], f.resolution, ax, ay, bx, by, cap
        )
        near = self._circles_near(np.concatenate((ax, bx)), np.concatenate((ay, by)), cap)
        return np.minimum(walls, segment_circle_distance(ax, ay, bx, by, near))

    def add_circle(self, circle: Circle) -> tuple[CircleHandle, NDArray[np.int64]]:
        """Place a circle; returns its handle and the flat ids of cells whose edges changed."""
        handle = CircleHandle(self._next_id, circle)
        self._next_id += 1
        self._place(handle.id, circle)
        return handle, self._apply([circle])

    def remove_circle(self, handle: CircleHandle | int) -> NDArray[np.int64]:
        key = handle.id if isinstance(handle, CircleHandle) else handle
        circle = self._circles.pop(key)
        self._table.drop(key)
        return self._apply([circle])

    def move_circle(
        self, handle: CircleHandle | int, x: float, y: float, radius: float | None = None
    ) -> tuple[CircleHandle, NDArray[np.int64]]:
        key = handle.id if isinstance(handle, CircleHandle) else handle
        old = self._circles[key]
        new = Circle(x, y, old.radius if radius is None else radius)
        self._place(key, new)
        return CircleHandle(key, new), self._apply([old, new])

    def arrays_without(self, keys: Iterable[int]) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
        """Copies of the multiplier and edge bits as they would be without the circles
        `keys` (a field nowhere dearer than this one); the field itself is left as it is.

        Only the windows round those circles can differ: each is computed once, into the
        copies, from the other circles (a cell's values do not depend on its window)."""
        drop = set(keys)
        mult, edges = self.multiplier.copy(), self.edge_blocked.copy()
        for key in drop & self._circles.keys():
            window = self._window([self._circles[key]])
            if window is None:
                continue
            r0, r1, c0, c1 = window
            _, edges[r0:r1, c0:c1], mult[r0:r1, c0:c1], _ = self._window_arrays(
                r0, r1, c0, c1, drop
            )
        return mult, edges

    def _corner_cut_edges(self) -> NDArray[np.uint8] | None:
        """Edge bits of the diagonals whose capsule touches a wall square (None: none).

        Only a model that cuts corners needs them (see the module's docstring): a stencil of
        the squares within the radius of each diagonal's segment, correlated with the walls.
        """
        f, r = self.frame, self.model.robot_radius
        if not self.model.corner_cutting or r <= 0 or not self._static.any():
            return None
        edges = np.zeros(f.shape, dtype=np.uint8)
        res = f.resolution
        m = math.ceil(r / res) + 2
        off = np.arange(-m, m + 1, dtype=np.float64)
        dr, dc = np.meshgrid(off, off, indexing="ij")
        lo = np.stack(((dc - 0.5) * res, (dr - 0.5) * res), axis=-1)
        hi = lo + res
        occ = self._static.astype(np.float64)
        for k in (1, 3, 5, 7):
            step = np.array([MOVES[k][1] * res, MOVES[k][0] * res])
            stencil = segment_box_distance(np.zeros(2), step, lo, hi) < r
            # correlation = convolution with the flipped stencil; 'same' centres it
            hits = fftconvolve(occ, stencil[::-1, ::-1].astype(np.float64), mode="same") > 0.5
            edges |= (hits.astype(np.uint8) << k).astype(np.uint8)
        return edges

    def _window(self, changed: list[Circle]) -> tuple[int, int, int, int] | None:
        """Rows r0:r1, cols c0:c1 that circles `changed` can affect (None: off the map)."""
        f = self.frame
        res = f.resolution
        pad = self.reach + 1.5 * res
        x0 = min(c.x - c.radius for c in changed) - pad
        x1 = max(c.x + c.radius for c in changed) + pad
        y0 = min(c.y - c.radius for c in changed) - pad
        y1 = max(c.y + c.radius for c in changed) + pad
        r0 = max(math.floor((y0 - f.origin[1]) / res), 0)
        r1 = min(math.floor((y1 - f.origin[1]) / res) + 1, f.rows)
        c0 = max(math.floor((x0 - f.origin[0]) / res), 0)
        c1 = min(math.floor((x1 - f.origin[0]) / res) + 1, f.cols)
        return None if r0 >= r1 or c0 >= c1 else (r0, r1, c0, c1)

    def _apply(self, changed: list[Circle]) -> NDArray[np.int64]:
        window = self._window(changed)
        if window is None:
            return np.empty(0, dtype=np.int64)
        r0, r1, c0, c1 = window
        before = self.multiplier[r0:r1, c0:c1].copy()
        edges_before = self.edge_blocked[r0:r1, c0:c1].copy()
        self._recompute(r0, r1, c0, c1)
        differ = (before != self.multiplier[r0:r1, c0:c1]) | (
            edges_before != self.edge_blocked[r0:r1, c0:c1]
        )
        rows, cols = np.nonzero(differ)
        return (rows + r0) * self.frame.cols + (cols + c0)

    def _recompute(self, r0: int, r1: int, c0: int, c1: int) -> None:
        """Recompute blocked, edges, multiplier and `max_threat` in rows r0:r1, cols c0:c1."""
        window = (slice(r0, r1), slice(c0, c1))
        blocked, edges, mult, threat = self._window_arrays(r0, r1, c0, c1)
        self.blocked[window] = blocked
        self.edge_blocked[window] = edges
        self.multiplier[window] = mult
        self._note_top(threat, r0, c0)

    def _note_top(self, threat: NDArray[np.float64], r0: int, c0: int) -> None:
        """Update `max_threat` from a window's new threat (at row r0, col c0). The cells
        outside are unchanged: if the top's cell is among them, the top is the larger of it
        and the window's; if not, the window's, when at least as high; else unknown."""
        finite = np.where(np.isfinite(threat), threat, -np.inf)
        i, j = np.unravel_index(int(np.argmax(finite)), finite.shape)
        high = float(finite[i, j])
        rows, cols = threat.shape
        whole = (rows, cols) == self.frame.shape
        top, (tr, tc) = self._top, self._top_at
        outside = not (r0 <= tr < r0 + rows and c0 <= tc < c0 + cols)
        if top is not None and outside:
            if high > top:
                self._top, self._top_at = high, (r0 + int(i), c0 + int(j))
        elif whole or (top is not None and high >= top):
            self._top, self._top_at = max(high, 0.0), (r0 + int(i), c0 + int(j))
        else:
            self._top = None

    def _window_arrays(
        self, r0: int, r1: int, c0: int, c1: int, without: AbstractSet[int] = frozenset()
    ) -> tuple[NDArray[np.bool_], NDArray[np.uint8], NDArray[np.float64], NDArray[np.float64]]:
        """Blocked, edge bits, multiplier and threat J of rows r0:r1, cols c0:c1 with the
        field's circles but those keyed `without` (new arrays; the field is not touched)."""
        m = self.model
        if self._static_edges is None:
            edges = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
        else:
            edges = self._static_edges[r0:r1, c0:c1].copy()
        dist, tdist = self._distances(r0, r1, c0, c1, edges, without)
        blocked = (dist < m.robot_radius) | (dist <= 0.0)
        threat = self._threat_of(tdist, blocked)
        with np.errstate(invalid="ignore"):
            mult = 1.0 + m.d * threat if m.d > 0 else np.ones_like(threat)
        mult[blocked] = np.inf
        return blocked, edges, mult, threat

    def _distances(
        self,
        r0: int,
        r1: int,
        c0: int,
        c1: int,
        edges: NDArray[np.uint8] | None = None,
        without: AbstractSet[int] = frozenset(),
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The distance and the threat's distance (m; specks radiate no threat) of a window
        with the field's circles (but those keyed `without`) folded in, both capped at the
        reach; with `edges` (the window's static edge bits, a copy), the circles' edge bits
        are folded into those too."""
        res = self.frame.resolution
        dist = half_steps_to_m(self._static_steps[r0:r1, c0:c1], res)
        specks = self._threat_steps is not self._static_steps
        tdist = half_steps_to_m(self._threat_steps[r0:r1, c0:c1], res) if specks else dist
        xs, ys = self._xs[c0:c1], self._ys[r0:r1]
        reach = self.reach + 1.5 * res
        near = self._table.near(float(xs[0]), float(xs[-1]), float(ys[0]), float(ys[-1]), reach)
        for key in near:
            if key in without:
                continue
            circle = self._circles[key]
            # Only the circle's own box can change: beyond radius + reach its distance is
            # capped away and no move touches it (a whole-map call stamps ~1 % of the map).
            ext = circle.radius + reach
            i0, i1 = np.searchsorted(ys, (circle.y - ext, circle.y + ext), side="right")
            j0, j1 = np.searchsorted(xs, (circle.x - ext, circle.x + ext), side="right")
            if i0 >= i1 or j0 >= j1:
                continue
            box = (slice(i0, i1), slice(j0, j1))
            self._stamp(
                circle, xs[j0:j1], ys[i0:i1], dist[box], None if edges is None else edges[box]
            )
            if specks:
                np.minimum(
                    tdist[box], _circle_distance(circle, xs[j0:j1], ys[i0:i1]), out=tdist[box]
                )
        return np.minimum(dist, self.reach), np.minimum(tdist, self.reach)

    def _distances_at(
        self, rows: NDArray[np.int64], cols: NDArray[np.int64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """`_distances` at single cells (index arrays): the same values, without the map."""
        res = self.frame.resolution
        dist = half_steps_to_m(self._static_steps[rows, cols], res)
        specks = self._threat_steps is not self._static_steps
        tdist = half_steps_to_m(self._threat_steps[rows, cols], res) if specks else dist
        xs, ys = self._xs[cols], self._ys[rows]
        for circle in self._circles_near(xs, ys, self.reach):  # farther: capped away
            gap = np.maximum(_gap(circle, xs, ys), 0.0)
            np.minimum(dist, gap, out=dist)
            if specks:
                np.minimum(tdist, gap, out=tdist)
        return np.minimum(dist, self.reach), np.minimum(tdist, self.reach)

    def distance_at(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """`distance` at the cells `rows`, `cols` only (a path's samples: no whole map)."""
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        return self._distances_at(rows, cols)[0]

    def threat_at(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """`threat` at the cells `rows`, `cols` only (a path's samples: no whole map)."""
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        return self._threat_of(self._distances_at(rows, cols)[1], self.blocked[rows, cols])

    def _threat_of(
        self, tdist: NDArray[np.float64], blocked: NDArray[np.bool_]
    ) -> NDArray[np.float64]:
        """J from the threat's distance (capped at the reach), +inf where blocked."""
        m = self.model
        threat = threat_cost(tdist - m.robot_radius, m.threat_margin, m.threat)
        threat[blocked] = np.inf
        return threat

    def _stamp(
        self,
        circle: Circle,
        xs: NDArray[np.float64],
        ys: NDArray[np.float64],
        dist: NDArray[np.float64],
        edges: NDArray[np.uint8] | None,
    ) -> None:
        """Fold one circle into a window's distances and (unless None) edge bits, in place."""
        res = self.frame.resolution
        d = _gap(circle, xs[None, :], ys[:, None])
        np.minimum(dist, np.maximum(d, 0.0), out=dist)
        if edges is None:
            return
        limit = circle.radius + self.model.robot_radius
        near = d < self.model.robot_radius + 1.5 * res  # only these can have a move touch it
        if not near.any():
            return
        rr, cc = np.nonzero(near)
        px = xs[cc] - circle.x  # cell centres relative to the circle's centre
        py = ys[rr] - circle.y
        for k, (mr, mc) in enumerate(MOVES):
            sx, sy = mc * res, mr * res
            t = np.clip(-(px * sx + py * sy) / (sx * sx + sy * sy), 0.0, 1.0)
            hit = np.hypot(px + t * sx, py + t * sy) < limit
            if hit.any():
                edges[rr[hit], cc[hit]] |= np.uint8(1 << k)


def _circle_distance(
    circle: Circle, xs: NDArray[np.float64], ys: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance (m, >= 0) from the cell centres of a window to a circle's surface."""
    return np.maximum(_gap(circle, xs[None, :], ys[:, None]), 0.0)


def _gap(circle: Circle, xs: NDArray[np.float64], ys: NDArray[np.float64]) -> NDArray[np.float64]:
    """Signed distance (m) from points (broadcast `xs`, `ys`) to a circle's surface."""
    return np.hypot(xs - circle.x, ys - circle.y) - circle.radius


def _without_specks(static: NDArray[np.bool_], resolution: float, area: float) -> NDArray[np.bool_]:
    """The static map without its specks: 8-connected occupied blobs of at most `area` m².

    A SLAM map sprinkles single occupied pixels over free floor. They still block the AGV,
    but a threat margin round each made the improved route weave between them; the paper's
    threatening obstacles are real ones. Returns `static` itself when there is none.
    """
    if area <= 0 or resolution * resolution > area or not static.any():
        return static
    labels, _ = label(static, structure=np.ones((3, 3), dtype=bool))
    small = np.bincount(labels.ravel()) * resolution * resolution <= area
    small[0] = False
    if not small.any():
        return static
    return static & ~small[labels]

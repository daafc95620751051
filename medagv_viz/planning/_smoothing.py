"""Cubic-spline smoothing of a grid path (§3.3), checked against the configuration space.

A spline through a grid path's turning points is smooth but may cut into obstacles, so every
curve is checked against `CostField.blocked` cell by cell and refitted with more of the
original grid points where it leaves free space; the raw polyline is the last resort.

Two fits are offered:

- "chord" (default): one parametric spline x(t), y(t) over cumulative chord length through
  the turning points, natural at the free ends, the start tangent clamped to the AGV's
  heading when one is given.
- "paper": the paper's method. The path is split where x stops being strictly monotonic in
  one direction and each piece gets a spline y(x) (not-a-knot); pieces where x is constant
  get x(y). The pieces meet at shared points, generally with a kink there. Like "chord" it
  starts from the turning points (the paper interpolates every path point) so that both
  methods have grid points left to add when a refit is needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from medagv_viz.planning._field import CostField
from medagv_viz.ward import GridFrame

SmoothingMethod = Literal["chord", "paper"]
SMOOTHING_METHODS: tuple[SmoothingMethod, ...] = ("chord", "paper")

_MAX_REFITS = 64
_CORNER_EPS = 1e-9  # cells: a polyline through a cell corner touches all four cells


@dataclass(frozen=True, eq=False)
class SmoothedPath:
    """A path resampled at a fixed arc-length spacing, with a heading at every point.

    `refits` counts the fits that were rejected because they left free space; `fallback` is
    True when no fit stayed free and `xy` is the raw polyline (vertices kept, straight runs
    subdivided). `knots` are the points the accepted curve interpolates.
    """

    xy: NDArray[np.float64]
    yaw: NDArray[np.float64]
    method: str
    refits: int
    fallback: bool
    knots: NDArray[np.float64]


def smooth_path(
    points: ArrayLike,
    field: CostField,
    *,
    method: SmoothingMethod = "chord",
    start_heading: float | None = None,
    spacing: float | None = None,
) -> SmoothedPath:
    """Smooth an `(N, 2)` grid path of world `[x, y]` points, start first.

    The output starts at `points[0]` and ends at `points[-1]` exactly, with steps of
    `spacing` arc length (default: the grid resolution; the last step is shorter).
    The curve and the output polyline never enter a blocked cell or leave the map, except
    for the cells the input points themselves lie in (an AGV may start inside an inflation
    zone). If the clamped start heading cannot be kept collision-free it is dropped before
    falling back to the raw polyline. 1- and 2-point paths are returned as a straight line.
    """
    if method not in SMOOTHING_METHODS:
        raise ValueError(f"unknown smoothing method {method!r}; expected 'chord' or 'paper'")
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise ValueError(f"points must have shape (N, 2) with N >= 1, got {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError("points must be finite")
    res = field.frame.resolution
    spacing = res if spacing is None else float(spacing)
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0, got {spacing}")

    pts = _drop_repeats(pts)
    if len(pts) <= 2:
        xy, yaw = _polyline(pts, spacing, start_heading)
        return SmoothedPath(xy, yaw, method, 0, False, pts)

    allowed = ~field.blocked
    rows, cols = _cells(field.frame, pts)
    inside = (rows >= 0) & (rows < field.frame.rows) & (cols >= 0) & (cols < field.frame.cols)
    allowed[rows[inside], cols[inside]] = True

    knots0 = _turning_points(pts)
    if method == "paper":
        knots0[_piece_bounds(pts, res)] = True
    refits = 0
    for heading in dict.fromkeys((start_heading, None)):  # clamped first, then free
        mask = knots0.copy()
        for _ in range(_MAX_REFITS):
            curve = (
                _PaperCurve(pts, mask, heading, res)
                if method == "paper"
                else _ChordCurve(pts[mask], heading)
            )
            xy, yaw, bad = _sample_and_check(curve, field.frame, allowed, spacing)
            if bad.size == 0:
                xy[0], xy[-1] = pts[0], pts[-1]
                return SmoothedPath(xy, yaw, method, refits, False, pts[mask])
            refits += 1
            if not _add_knots(mask, bad):
                break
    xy, yaw = _polyline(pts, spacing, None)
    return SmoothedPath(xy, yaw, method, refits, True, pts)


def _drop_repeats(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Remove consecutive duplicate points: a zero-length step has no direction."""
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    return pts[keep]


def _turning_points(pts: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Mask of the start, the end and every point where the step direction changes."""
    steps = np.diff(pts, axis=0)
    unit = steps / np.linalg.norm(steps, axis=1, keepdims=True)
    mask = np.ones(len(pts), dtype=bool)
    mask[1:-1] = np.linalg.norm(unit[1:] - unit[:-1], axis=1) > 1e-9
    return mask


def _piece_keys(pts: NDArray[np.float64], res: float) -> NDArray[np.int64]:
    """Per step: +1/-1 while x increases/decreases, +2/-2 while x stays and y moves."""
    steps = np.diff(pts, axis=0)
    eps = 1e-9 * res
    moves_x = np.abs(steps[:, 0]) > eps
    return np.where(moves_x, np.sign(steps[:, 0]), 2 * np.sign(steps[:, 1])).astype(np.int64)


def _piece_bounds(pts: NDArray[np.float64], res: float) -> NDArray[np.int64]:
    """Indices of the points where the paper's method splits the path (ends included)."""
    keys = _piece_keys(pts, res)
    change = np.flatnonzero(keys[1:] != keys[:-1]) + 1
    return np.concatenate(([0], change, [len(pts) - 1]))


class _ChordCurve:
    """x(t), y(t) through the knots, t = cumulative chord length; knot j at tau = j."""

    def __init__(self, knots: NDArray[np.float64], heading: float | None) -> None:
        self.knots = knots
        chord = np.linalg.norm(np.diff(knots, axis=0), axis=1)
        self.t = np.concatenate(([0.0], np.cumsum(chord)))
        # |d(x, y)/dt| is about 1 with chord-length parameters: a unit start tangent fits.
        start = "natural" if heading is None else (1, [math.cos(heading), math.sin(heading)])
        self.spline = CubicSpline(self.t, knots, axis=0, bc_type=(start, "natural"))

    def __call__(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        t = np.interp(tau, np.arange(len(self.t)), self.t)
        return self.spline(t), self.spline(t, 1)


class _PaperCurve:
    """The paper's piecewise y(x) / x(y) splines; global knot j at tau = j."""

    def __init__(
        self,
        pts: NDArray[np.float64],
        mask: NDArray[np.bool_],
        heading: float | None,
        res: float,
    ) -> None:
        knot_idx = np.flatnonzero(mask)
        self.knots = pts[knot_idx]
        keys = _piece_keys(pts, res)[knot_idx[:-1]]  # every step of an interval shares a key
        bounds = np.concatenate(([0], np.flatnonzero(keys[1:] != keys[:-1]) + 1, [len(keys)]))
        self.splines: list[CubicSpline] = []
        self.axes: list[int] = []
        self.dirs: list[float] = []
        self.u0 = np.empty(len(keys))
        self.u1 = np.empty(len(keys))
        for p, (j0, j1) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
            axis = 0 if abs(keys[j0]) == 1 else 1
            direction = float(np.sign(keys[j0]))
            piece = pts[knot_idx[j0 : j1 + 1]]
            u, v = piece[:, axis], piece[:, 1 - axis]
            self.u0[j0:j1], self.u1[j0:j1] = u[:-1], u[1:]
            start: str | tuple[int, float] = "not-a-knot"
            if p == 0 and heading is not None:
                along = (math.cos(heading), math.sin(heading))
                if direction * along[axis] > 0.5:  # within 60 degrees of the piece's way
                    start = (1, along[1 - axis] / along[axis])
            if direction > 0:
                self.splines.append(CubicSpline(u, v, bc_type=(start, "not-a-knot")))
            else:  # CubicSpline wants u increasing: the path's start is the spline's end
                self.splines.append(CubicSpline(u[::-1], v[::-1], bc_type=("not-a-knot", start)))
            self.axes.append(axis)
            self.dirs.append(direction)
        self.piece_start = bounds[:-1]

    def __call__(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        j = np.clip(np.floor(tau).astype(np.int64), 0, len(self.u0) - 1)
        u = self.u0[j] + (tau - j) * (self.u1[j] - self.u0[j])
        piece = np.searchsorted(self.piece_start, j, side="right") - 1
        xy = np.empty((len(tau), 2))
        tangent = np.empty((len(tau), 2))
        for p in np.unique(piece):
            sel = piece == p
            axis, direction, spline = self.axes[p], self.dirs[p], self.splines[p]
            xy[sel, axis] = u[sel]
            xy[sel, 1 - axis] = spline(u[sel])
            tangent[sel, axis] = direction
            tangent[sel, 1 - axis] = direction * spline(u[sel], 1)
        return xy, tangent


_Curve = _ChordCurve | _PaperCurve


def _interval_params(counts: NDArray[np.int64]) -> NDArray[np.float64]:
    """tau = j + k / counts[j] for k < counts[j] in every knot interval j, then the end."""
    j = np.repeat(np.arange(len(counts)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.append(j + k / counts[j], float(len(counts)))


def _sample_and_check(
    curve: _Curve, frame: GridFrame, allowed: NDArray[np.bool_], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Resample the curve by arc length; also return the knot intervals that collide.

    The curve is followed densely (steps <= a quarter cell) and both that dense polyline and
    the output polyline are traversed cell by cell, so what is returned is free exactly, not
    just at its samples.
    """
    h = frame.resolution / 4
    chord = np.linalg.norm(np.diff(curve.knots, axis=0), axis=1)
    counts = np.maximum(np.ceil(chord / h), 1).astype(np.int64)
    for _ in range(4):  # a bulging interval is longer than its chord: sample it finer
        tau = _interval_params(counts)
        dense, _ = curve(tau)
        step = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        factor = np.ceil(np.maximum.reduceat(step, np.cumsum(counts) - counts) / h)
        if (factor <= 1).all():
            break
        counts *= np.maximum(factor, 1).astype(np.int64)
    arc = np.concatenate(([0.0], np.cumsum(step)))
    s = np.append(np.arange(0.0, arc[-1] - 1e-6 * spacing, spacing), arc[-1])
    tau_out = np.interp(s, arc, tau)
    xy, tangent = curve(tau_out)
    speed = np.hypot(tangent[:, 0], tangent[:, 1])
    if (speed < 1e-12).any():  # a cusp has no tangent: use the direction of travel there
        travel = np.gradient(xy, axis=0)
        tangent = np.where((speed < 1e-12)[:, None], travel, tangent)
    yaw = np.arctan2(tangent[:, 1], tangent[:, 0])

    ends = [
        (params[seg], params[seg + 1])
        for params, seg in (
            (tau, _bad_segments(dense, frame, allowed)),
            (tau_out, _bad_segments(xy, frame, allowed)),
        )
    ]
    lo = np.floor(np.concatenate([a for a, _ in ends])).astype(np.int64)
    hi = np.maximum(np.ceil(np.concatenate([b for _, b in ends])).astype(np.int64) - 1, lo)
    span = hi - lo + 1
    intervals = (
        np.repeat(lo, span) + np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span)
    )
    return xy, yaw, np.unique(np.clip(intervals, 0, len(chord) - 1))


def _add_knots(mask: NDArray[np.bool_], bad: NDArray[np.int64]) -> bool:
    """Bisect each colliding knot interval with an original point; False if none is left.

    An interval with no original point inside widens to the nearest intervals that have one
    (the spline is global: moving a neighbouring knot reshapes it too).
    """
    knot_idx = np.flatnonzero(mask)
    splittable = np.flatnonzero(np.diff(knot_idx) > 1)
    if splittable.size == 0:
        return False
    dist = np.abs(splittable[None, :] - bad[:, None])
    chosen = splittable[np.nonzero(dist == dist.min(axis=1, keepdims=True))[1]]
    mask[(knot_idx[chosen] + knot_idx[chosen + 1]) // 2] = True
    return True


def _cells(frame: GridFrame, xy: NDArray[np.float64]) -> tuple[NDArray[np.int64], ...]:
    """`(rows, cols)` of the cells containing world points (may lie outside the map)."""
    g = (xy - np.asarray(frame.origin)) / frame.resolution
    return np.floor(g[:, 1]).astype(np.int64), np.floor(g[:, 0]).astype(np.int64)


def _bad_segments(
    xy: NDArray[np.float64], frame: GridFrame, allowed: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """Indices of the polyline's segments that touch a cell not `allowed` or leave the map.

    Exact traversal: each segment is cut where it crosses a grid line; the crossings and the
    middle of every cut piece are looked up, each nudged to the four cells around it so that
    a pass through a cell corner or along a grid line counts every cell it touches.
    """
    g = (xy - np.asarray(frame.origin)) / frame.resolution
    a, b = g[:-1], g[1:]
    n = len(a)
    segs = [np.arange(n), np.arange(n)]
    ts = [np.zeros(n), np.ones(n)]
    for axis in (0, 1):
        lo, hi = np.minimum(a[:, axis], b[:, axis]), np.maximum(a[:, axis], b[:, axis])
        first = np.floor(lo) + 1
        count = np.maximum(np.ceil(hi) - first, 0).astype(np.int64)
        seg = np.repeat(np.arange(n), count)
        k = first[seg] + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        segs.append(seg)
        ts.append((k - a[seg, axis]) / (b[seg, axis] - a[seg, axis]))
    seg, t = np.concatenate(segs), np.concatenate(ts)
    order = np.lexsort((t, seg))
    seg, t = seg[order], t[order]
    same = seg[1:] == seg[:-1]
    seg = np.concatenate((seg, seg[:-1][same]))
    t = np.concatenate((t, 0.5 * (t[:-1] + t[1:])[same]))
    p = a[seg] + t[:, None] * (b - a)[seg]
    bad = np.zeros(len(seg), dtype=bool)
    rows, cols = frame.rows, frame.cols
    for dx, dy in ((-1, -1), (-1, 1), (1, -1), (1, 1)):
        c = np.floor(p[:, 0] + dx * _CORNER_EPS).astype(np.int64)
        r = np.floor(p[:, 1] + dy * _CORNER_EPS).astype(np.int64)
        inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        bad |= ~inside
        bad[inside] |= ~allowed[r[inside], c[inside]]
    return np.unique(seg[bad])


def _polyline(
    pts: NDArray[np.float64], spacing: float, heading: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The polyline itself, each segment subdivided at `spacing`; yaw = segment direction.

    A lone point gets `heading` (or 0) as its yaw.
    """
    if len(pts) == 1:
        return pts.copy(), np.array([0.0 if heading is None else float(heading)])
    steps = np.diff(pts, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    counts = np.maximum(np.ceil(lengths / spacing - 1e-6), 1).astype(np.int64)
    seg = np.repeat(np.arange(len(steps)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    xy = np.vstack((pts[seg] + (k * spacing / lengths[seg])[:, None] * steps[seg], pts[-1:]))
    yaw = np.arctan2(steps[:, 1], steps[:, 0])
    return xy, np.append(yaw[seg], yaw[-1])

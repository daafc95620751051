"""Cubic-spline smoothing of a grid path (§3.3), checked against the configuration space.

A spline through a grid path's turning points is smooth but may cut into obstacles, so every
curve is checked against the field's exact geometry (the AGV's disc swept along each segment
of a dense polyline that follows it, against wall squares and circles) and refitted with more
of the original grid points where it touches one (a piece between two neighbouring grid points
that still touches is drawn as their straight move); the raw polyline is the last resort.

Two fits are offered:

- "chord" (default): one parametric spline x(t), y(t) over cumulative chord length through
  the turning points, natural at the free ends, the start tangent clamped to the AGV's
  heading when one is given.
- "paper": the paper's method. The path is split where x stops being strictly monotonic in
  one direction and each piece gets a spline y(x) (not-a-knot) through all of its points;
  pieces where x is constant get x(y). The pieces meet at shared points, generally with a
  kink there. Since every grid point is a knot already, a collision means the fallback.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline, PPoly

from medagv_viz.planning import CostField
from medagv_viz.ward import SMOOTHING_METHODS, GridFrame, SmoothingMethod

_MAX_REFITS = 64
_MAX_KNOT_GAP_M = 8.0  # metres between knots on a straight run, at any resolution
_CORNER_TOLERANCE = 0.75  # cells: how far a staircase may stray from a dropped corner
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(3)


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
    The AGV's disc swept along the curve and along the output polyline never touches an
    obstacle or leaves the map; near the two ends, where the AGV may already stand closer
    than its radius (after an e-stop beside a person), it may come no closer than it is.
    If the clamped start heading cannot be kept collision-free it is dropped before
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

    allowed = _Clearance(field, pts[[0, -1]])

    knots0 = (
        _turning_points(pts, _CORNER_TOLERANCE * res, knot_gap(res))
        if method == "chord"
        else np.ones(len(pts), dtype=bool)
    )
    refits = 0
    for heading in dict.fromkeys((start_heading, None)):  # clamped first, then free
        mask = knots0.copy()
        straight = np.zeros(len(pts) - 1, dtype=bool)  # chord: pieces drawn as the grid's
        for _ in range(_MAX_REFITS):
            curve = (
                _paper_curve(pts, heading, res)
                if method == "paper"
                else _straighten(_chord_curve(pts[mask], heading), pts, mask, straight)
            )
            sampled, bad = _sample_and_check(curve, pts[mask], field.frame, allowed, spacing)
            if sampled is not None:
                xy, yaw = sampled
                xy[0], xy[-1] = pts[0], pts[-1]
                return SmoothedPath(xy, yaw, method, refits, False, pts[mask])
            refits += 1
            if not _add_knots(mask, bad, straight if method == "chord" else None):
                break
    xy, yaw = _polyline(pts, spacing, None)
    return SmoothedPath(xy, yaw, method, refits, True, pts)


def knot_gap(res: float) -> int:
    """Grid steps between knots on a straight run: 8 m at any resolution, at least 2."""
    return max(2, round(_MAX_KNOT_GAP_M / res))


def _drop_repeats(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Remove consecutive duplicate points: a zero-length step has no direction."""
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
    return pts[keep]


def _turning_points(
    pts: NDArray[np.float64], tolerance: float, max_gap: int = 8
) -> NDArray[np.bool_]:
    """Mask of the path's corners: the start, the end and the vertices Douglas-Peucker keeps.

    A grid path approximates a slanted straight line by a staircase; a spline through every
    step of it would wiggle. Points closer than `tolerance` to the line through their
    neighbours are dropped. Long straight runs keep a point every `max_gap` steps (8 m:
    a gap in metres keeps the curve the same at any resolution): with knots only at the
    corners a cubic swings wide of a long leg, which an AGV would drive as an S.
    """
    mask = np.zeros(len(pts), dtype=bool)
    mask[0] = mask[-1] = True
    stack = [(0, len(pts) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        chord = pts[b] - pts[a]
        rel = pts[a + 1 : b] - pts[a]
        norm = float(np.hypot(*chord))
        if norm > 0:
            dist = np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]) / norm
        else:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            mask[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    knots = np.flatnonzero(mask)
    for a, b in zip(knots[:-1], knots[1:], strict=True):
        if b - a > max_gap:
            mask[a + max_gap : b - max_gap // 2 : max_gap] = True
    return mask


def _piece_keys(pts: NDArray[np.float64], res: float) -> NDArray[np.int64]:
    """Per step: +1/-1 while x increases/decreases, +2/-2 while x stays and y moves."""
    steps = np.diff(pts, axis=0)
    eps = 1e-9 * res
    moves_x = np.abs(steps[:, 0]) > eps
    return np.where(moves_x, np.sign(steps[:, 0]), 2 * np.sign(steps[:, 1])).astype(np.int64)


def _in_tau(spline: CubicSpline, widths: NDArray[np.float64]) -> NDArray[np.float64]:
    """The spline's coefficients re-expressed in tau, whose knot intervals all have length 1.

    Piece j of `spline` runs over its own parameter from x_j to x_j + widths[j], which is
    tau = j .. j + 1: (x - x_j) = widths[j] (tau - j) scales the k-th power by widths[j]^k.
    """
    powers = np.arange(3, -1, -1).reshape((4, 1) + (1,) * (spline.c.ndim - 2))
    w = widths.reshape((1, -1) + (1,) * (spline.c.ndim - 2))
    return spline.c * w**powers


def _chord_curve(knots: NDArray[np.float64], heading: float | None) -> PPoly:
    """x(t), y(t) through the knots, t = cumulative chord length, as a PPoly in tau.

    Knot j sits at tau = j. The start is clamped to a unit tangent along `heading` (with
    chord-length parameters |d(x, y)/dt| is about 1) if that points less than 90 degrees
    away from the first knot chord: a heading pointing back would make the curve reverse
    through a cusp, and the AGV had better turn on the spot. Free ends are natural.
    """
    chord = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    t = np.concatenate(([0.0], np.cumsum(chord)))
    start: str | tuple[int, list[float]] = "natural"
    if heading is not None:
        along = [math.cos(heading), math.sin(heading)]
        if np.dot(along, knots[1] - knots[0]) > 0:
            start = (1, along)
    spline = CubicSpline(t, knots, axis=0, bc_type=(start, "natural"))
    return PPoly(_in_tau(spline, chord), np.arange(len(knots), dtype=np.float64))


def _paper_curve(pts: NDArray[np.float64], heading: float | None, res: float) -> PPoly:
    """The paper's piecewise y(x) / x(y) splines (not-a-knot) as one PPoly in tau.

    Each piece is fitted against u = +x, -x, +y or -y, whichever increases along the path,
    so that tau runs forward through every piece; point j sits at tau = j. A start heading
    is honoured when it lies within 60 degrees of the first piece's direction (a graph
    cannot turn back).
    """
    keys = _piece_keys(pts, res)
    bounds = np.concatenate(([0], np.flatnonzero(keys[1:] != keys[:-1]) + 1, [len(keys)]))
    coeffs = np.zeros((4, len(keys), 2))
    for j0, j1 in zip(bounds[:-1], bounds[1:], strict=True):
        axis = 0 if abs(keys[j0]) == 1 else 1
        sign = float(np.sign(keys[j0]))
        piece = pts[j0 : j1 + 1]
        u, v = sign * piece[:, axis], piece[:, 1 - axis]
        start: str | tuple[int, float] = "not-a-knot"
        if j0 == 0 and heading is not None:
            along = (math.cos(heading), math.sin(heading))
            if sign * along[axis] > 0.5:
                start = (1, along[1 - axis] / (sign * along[axis]))
        spline = CubicSpline(u, v, bc_type=(start, "not-a-knot"))
        coeffs[:, j0:j1, 1 - axis] = _in_tau(spline, np.diff(u))
        coeffs[2, j0:j1, axis] = np.diff(piece[:, axis])
        coeffs[3, j0:j1, axis] = piece[:-1, axis]
    return PPoly(coeffs, np.arange(len(pts), dtype=np.float64))


def _ranks(counts: NDArray[np.int64]) -> NDArray[np.int64]:
    """0, 1, ..., counts[i] - 1 for every i in turn: the index within each repeated group."""
    return np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)


def _interval_params(counts: NDArray[np.int64]) -> NDArray[np.float64]:
    """tau = j + k / counts[j] for k < counts[j] in every knot interval j, then the end."""
    j = np.repeat(np.arange(len(counts)), counts)
    return np.append(j + _ranks(counts) / counts[j], float(len(counts)))


def _sample_and_check(
    curve: PPoly,
    knots: NDArray[np.float64],
    frame: GridFrame,
    allowed: _Clearance,
    spacing: float,
) -> tuple[tuple[NDArray[np.float64], NDArray[np.float64]] | None, NDArray[np.int64]]:
    """Resample the curve by arc length into `(xy, yaw)`, or say which knot intervals collide.

    The curve is followed densely (steps <= half a cell) and both that dense polyline and
    the output polyline are checked segment by segment, so what is returned is free exactly,
    not just at its samples. Returns `(None, intervals)` on a collision, `((xy, yaw), [])` else.
    """
    h = frame.resolution / 2
    chord = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    counts = np.maximum(np.ceil(chord / h), 1).astype(np.int64)
    for _ in range(4):  # a bulging interval is longer than its chord: sample it finer
        tau = _interval_params(counts)
        dense = curve(tau)
        step = np.linalg.norm(np.diff(dense, axis=0), axis=1)
        factor = np.ceil(np.maximum.reduceat(step, np.cumsum(counts) - counts) / h)
        if (factor <= 1).all():
            break
        counts *= np.maximum(factor, 1).astype(np.int64)
    bad = allowed.bad_segments(dense)
    if bad.size:
        return None, _intervals(tau[bad], tau[bad + 1], len(chord))

    arc = np.concatenate(([0.0], np.cumsum(_arc_length(curve, tau[:-1], tau[1:]))))
    s = np.append(np.arange(0.0, arc[-1] - 1e-6 * spacing, spacing), arc[-1])
    tau_out = _invert_arc(curve, tau, arc, s)
    xy, tangent = curve(tau_out), curve(tau_out, 1)
    speed = np.hypot(tangent[:, 0], tangent[:, 1])
    if (speed < 1e-12).any():  # a cusp has no tangent: use the direction of travel there
        travel = np.gradient(xy, axis=0)
        tangent = np.where((speed < 1e-12)[:, None], travel, tangent)
    yaw = np.arctan2(tangent[:, 1], tangent[:, 0])
    bad = allowed.bad_segments(xy)
    if bad.size:
        return None, _intervals(tau_out[bad], tau_out[bad + 1], len(chord))
    return (xy, yaw), bad


def _intervals(first: NDArray[np.float64], last: NDArray[np.float64], n: int) -> NDArray[np.int64]:
    """The knot intervals (of n) that segments running from tau = first to last cross."""
    lo = np.floor(first).astype(np.int64)
    span = np.maximum(np.ceil(last).astype(np.int64) - lo, 1)
    return np.unique(np.clip(np.repeat(lo, span) + _ranks(span), 0, n - 1))


def _arc_length(
    curve: PPoly, start: NDArray[np.float64], stop: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Arc length of the curve from tau = start to tau = stop: 3-point Gauss-Legendre."""
    half = 0.5 * (stop - start)
    nodes = (start + half)[:, None] + half[:, None] * _GAUSS_NODES
    velocity = curve(nodes.ravel(), 1).reshape(len(half), len(_GAUSS_NODES), 2)
    return half * (np.hypot(velocity[..., 0], velocity[..., 1]) @ _GAUSS_WEIGHTS)


def _invert_arc(
    curve: PPoly, tau: NDArray[np.float64], arc: NDArray[np.float64], s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The tau at arc length s: linear within the dense step, then two Newton steps.

    Arc length is not linear in tau within a step where the speed changes, and the output
    spacing should be exact to well under 1e-6, so the guess is corrected along the curve.
    """
    k = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(tau) - 2)
    lo, hi = tau[k], tau[k + 1]
    out = lo + (s - arc[k]) / (arc[k + 1] - arc[k]) * (hi - lo)
    for _ in range(2):
        error = s - arc[k] - _arc_length(curve, lo, out)
        speed = np.hypot(*curve(out, 1).T)
        out = np.clip(out + error / np.maximum(speed, 1e-12), lo, hi)
    return out


def _add_knots(
    mask: NDArray[np.bool_], bad: NDArray[np.int64], straight: NDArray[np.bool_] | None
) -> bool:
    """Bisect each colliding knot interval with an original point; False if nothing changed.

    A colliding interval between two neighbouring grid points has no point to add: with
    `straight` (original intervals to draw as the grid's straight move, which is free) it
    becomes one; without, the nearest intervals that have a point widen instead (the spline
    is global: moving a neighbouring knot reshapes it too). A path that hugs an obstacle at
    exactly the AGV's radius, tangent to it at a grid point, needs the straight piece: any
    curve through that point bulges into the clearance, and widening would add every point
    of the path as a knot before falling back (128 fits, ~150 ms on hospital_ward).
    """
    knot_idx = np.flatnonzero(mask)
    gaps = np.diff(knot_idx)
    if straight is not None:
        stuck = bad[gaps[bad] == 1]
        fresh = stuck[~straight[knot_idx[stuck]]]
        straight[knot_idx[fresh]] = True
        bad = bad[gaps[bad] > 1]
        if bad.size == 0:
            return fresh.size > 0
    splittable = np.flatnonzero(gaps > 1)
    if splittable.size == 0:
        return False
    dist = np.abs(splittable[None, :] - bad[:, None])
    chosen = splittable[np.nonzero(dist == dist.min(axis=1, keepdims=True))[1]]
    mask[(knot_idx[chosen] + knot_idx[chosen + 1]) // 2] = True
    return True


def _straighten(
    curve: PPoly, pts: NDArray[np.float64], mask: NDArray[np.bool_], straight: NDArray[np.bool_]
) -> PPoly:
    """The curve with its pieces between neighbouring grid points marked `straight` replaced
    by the straight segment between them (knot j sits at tau = j)."""
    knot_idx = np.flatnonzero(mask)
    pieces = np.flatnonzero((np.diff(knot_idx) == 1) & straight[knot_idx[:-1]])
    if pieces.size == 0:
        return curve
    c = curve.c.copy()
    a, b = pts[knot_idx[pieces]], pts[knot_idx[pieces] + 1]
    c[:2, pieces] = 0.0
    c[2, pieces] = b - a
    c[3, pieces] = a
    return PPoly(c, curve.x)


class _Clearance:
    """What a polyline must clear: the AGV's radius from every obstacle, exactly.

    Near the path's ends (within a radius plus a cell) the AGV may already stand closer
    than its radius; there a segment may come as close as the end itself is, no closer.
    """

    def __init__(self, field: CostField, ends: NDArray[np.float64]) -> None:
        self.field = field
        self.ends = ends
        self.end_gaps = field.surface_distance(ends[:, 0], ends[:, 1])
        self.radius = field.model.robot_radius
        self.near = self.radius + field.frame.resolution

    def bad_segments(self, xy: NDArray[np.float64]) -> NDArray[np.int64]:
        """Indices of the polyline's segments whose swept disc touches an obstacle or that
        leave the map (a rectangle: a segment stays on it when both ends do)."""
        f = self.field.frame
        ox, oy = f.origin
        on = (xy[:, 0] >= ox) & (xy[:, 0] < ox + f.width_m)
        on &= (xy[:, 1] >= oy) & (xy[:, 1] < oy + f.height_m)
        d = self.field.segment_distance(xy, cap=self.near)  # exact below what is needed
        need = np.full(len(d), self.radius)
        for end, gap in zip(self.ends, self.end_gaps, strict=True):
            near = (
                np.minimum(np.hypot(*(xy[:-1] - end).T), np.hypot(*(xy[1:] - end).T)) <= self.near
            )
            need[near] = np.minimum(need[near], gap)
        bad = (d < need) | ((need <= 0.0) & (d <= 0.0)) | ~(on[:-1] & on[1:])
        return np.flatnonzero(bad)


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
    k = _ranks(counts)
    xy = np.vstack((pts[seg] + (k * spacing / lengths[seg])[:, None] * steps[seg], pts[-1:]))
    yaw = np.arctan2(steps[:, 1], steps[:, 0])
    return xy, np.append(yaw[seg], yaw[-1])

"""Exact distances between the AGV's disc and the world: occupied cells as squares, circles.

Everything a safety figure or a configuration-space test rests on is computed here in closed
form, with no tolerance: a point's distance to the nearest occupied square (0 inside), to a
circle's surface, and a segment's distance to a square (for the swept disc, the capsule, of
a planner's move).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation, distance_transform_edt


def square_half_steps_at_centres(
    occupied: NDArray[np.bool_], limit: int
) -> NDArray[np.unsignedinteger]:
    """Squared distance from every cell centre to the nearest occupied cell as a closed square,
    in half cells: an exact integer (`half_steps_to_m` gives metres), or `FAR` (the dtype's
    largest value) where it is `limit` half cells or more, or nothing is occupied.

    The point of a grid-aligned square nearest to a cell centre has coordinates that are
    multiples of half a cell (a corner, or the foot on an edge), so a Euclidean distance
    transform over the lattice of half-cell points that the squares cover finds it exactly.
    Held as uint16 (uint32 when `limit`² does not fit): a quarter of float64 distances.
    """
    rows, cols = occupied.shape
    dtype = np.uint16 if limit * limit < np.iinfo(np.uint16).max else np.uint32
    far = np.iinfo(dtype).max
    if not occupied.any():
        return np.full((rows, cols), far, dtype=dtype)
    lattice = np.zeros((2 * rows + 1, 2 * cols + 1), dtype=np.bool_)
    lattice[1::2, 1::2] = occupied
    lattice = binary_dilation(lattice, structure=np.ones((3, 3), dtype=np.bool_))
    # only the nearest-point indices over the lattice, and steps at the centres alone:
    # scipy's own distances would be 4x the cells in float64 (and twice that in temporaries)
    near = distance_transform_edt(~lattice, return_distances=False, return_indices=True)
    out = np.zeros((rows, cols), dtype=np.int64)
    for axis, centres in enumerate(np.ogrid[1 : 2 * rows : 2, 1 : 2 * cols : 2]):
        step = near[axis, 1::2, 1::2] - centres
        out += step * step
    out[out >= limit * limit] = far
    return out.astype(dtype)


def half_steps_to_m(squared: NDArray[np.unsignedinteger], resolution: float) -> NDArray[np.float64]:
    """Metres (a new float64 array) from `square_half_steps_at_centres`' squared half cells;
    +inf for `FAR`."""
    far = np.iinfo(squared.dtype).max
    out = np.sqrt(squared.astype(np.float64))
    out *= 0.5 * resolution
    out[squared == far] = np.inf
    return out


@njit(cache=True)
def squares_distance(occ, ox, oy, res, px, py, cap):
    """Exact distance from each point (px[i], py[i]) to the union of occupied squares, capped.

    Only squares within `cap` are looked at, so a result equal to `cap` means "at least cap".
    Off-map space is free.
    """
    return squares_nearest(occ, ox, oy, res, px, py, cap)[0]


@njit(cache=True)
def _window(lo_x, hi_x, lo_y, hi_y, ox, oy, res, rows, cols):
    """The rows r0:r1 and columns c0:c1 of the grid squares that meet the box [lo, hi]."""
    r0 = max(int(math.floor((lo_y - oy) / res)), 0)
    r1 = min(int(math.floor((hi_y - oy) / res)) + 1, rows)
    c0 = max(int(math.floor((lo_x - ox) / res)), 0)
    c1 = min(int(math.floor((hi_x - ox) / res)) + 1, cols)
    return r0, r1, c0, c1


def segment_box_distance(
    p0: NDArray[np.float64],
    p1: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Exact distance between segments p0-p1 and axis-aligned boxes [lo, hi] (broadcast, (..., 2)).

    0 if they meet (Liang-Barsky clip); otherwise the closest pair of two disjoint convex
    sets involves a vertex of one of them: a segment end to the box, or a box corner to the
    segment.
    """
    p0, p1, lo, hi = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (p0, p1, lo, hi))
    )
    d = p1 - p0
    t_in = np.zeros(p0.shape[:-1])
    t_out = np.ones(p0.shape[:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(2):
            da = d[..., axis]
            a = (lo[..., axis] - p0[..., axis]) / da
            b = (hi[..., axis] - p0[..., axis]) / da
            flat = da == 0
            inside = (p0[..., axis] >= lo[..., axis]) & (p0[..., axis] <= hi[..., axis])
            t_in = np.maximum(
                t_in, np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(a, b))
            )
            t_out = np.minimum(
                t_out, np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(a, b))
            )
    meets = t_in <= t_out

    def point_box(p: NDArray[np.float64]) -> NDArray[np.float64]:
        q = np.maximum(np.maximum(lo - p, 0.0), p - hi)
        return np.hypot(q[..., 0], q[..., 1])

    best = np.minimum(point_box(p0), point_box(p1))
    for cx, cy in ((lo, lo), (lo, hi), (hi, lo), (hi, hi)):
        corner = np.stack((cx[..., 0], cy[..., 1]), axis=-1)
        best = np.minimum(best, point_segment_distance(corner, p0, p1))
    return np.where(meets, 0.0, best)


def point_segment_distance(
    p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact distance from points p to segments a-b (broadcast over leading axes, (..., 2))."""
    ab = b - a
    ap = p - a
    den = (ab * ab).sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den > 0, (ap * ab).sum(axis=-1) / den, 0.0)
    t = np.clip(t, 0.0, 1.0)[..., None]
    q = ap - t * ab
    return np.hypot(q[..., 0], q[..., 1])


def circle_clearance(
    x: NDArray[np.float64], y: NDArray[np.float64], circles
) -> NDArray[np.float64]:
    """Distance from points to the nearest circle's surface (0 inside; +inf with no circles)."""
    cx, cy, cr = _circle_arrays(circles)
    if cx.size == 0:
        return np.full(np.shape(x), np.inf)
    x, y = np.asarray(x)[..., None], np.asarray(y)[..., None]
    return np.maximum(np.hypot(x - cx, y - cy) - cr, 0.0).min(axis=-1)


def _circle_arrays(circles) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Centres and radii of the circles as three arrays (one pass, for broadcasting)."""
    xyr = np.array([(c.x, c.y, c.radius) for c in circles], dtype=np.float64).reshape(-1, 3)
    return xyr[:, 0], xyr[:, 1], xyr[:, 2]


@njit(cache=True, inline="always")
def _point_box(x, y, x0, y0, x1, y1):
    dx = max(x0 - x, 0.0, x - x1)
    dy = max(y0 - y, 0.0, y - y1)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, inline="always")
def _point_seg(x, y, ax, ay, vx, vy, den):
    t = 0.0
    if den > 0.0:
        t = min(max(((x - ax) * vx + (y - ay) * vy) / den, 0.0), 1.0)
    qx = ax + t * vx - x
    qy = ay + t * vy - y
    return math.sqrt(qx * qx + qy * qy)


@njit(cache=True)
def _segment_box(ax, ay, bx, by, x0, y0, x1, y1):
    """Exact distance between segment a-b and box [x0, x1] x [y0, y1] (see segment_box_distance)."""
    vx = bx - ax
    vy = by - ay
    t0 = 0.0
    t1 = 1.0
    meets = True
    for i in range(4):
        if i == 0:
            p, q = -vx, ax - x0
        elif i == 1:
            p, q = vx, x1 - ax
        elif i == 2:
            p, q = -vy, ay - y0
        else:
            p, q = vy, y1 - ay
        if p == 0.0:
            if q < 0.0:
                meets = False
        elif p < 0.0:
            t0 = max(t0, q / p)
        else:
            t1 = min(t1, q / p)
    if meets and t0 <= t1:
        return 0.0
    den = vx * vx + vy * vy
    best = min(_point_box(ax, ay, x0, y0, x1, y1), _point_box(bx, by, x0, y0, x1, y1))
    best = min(best, _point_seg(x0, y0, ax, ay, vx, vy, den))
    best = min(best, _point_seg(x0, y1, ax, ay, vx, vy, den))
    best = min(best, _point_seg(x1, y0, ax, ay, vx, vy, den))
    return min(best, _point_seg(x1, y1, ax, ay, vx, vy, den))


@njit(cache=True)
def segments_squares_distance(occ, ox, oy, res, ax, ay, bx, by, cap):
    """Exact distance from each segment a[i]-b[i] to the union of occupied squares, capped."""
    rows, cols = occ.shape
    out = np.empty(ax.shape[0])
    for i in range(ax.shape[0]):
        best = cap
        r0, r1, c0, c1 = _window(
            min(ax[i], bx[i]) - cap,
            max(ax[i], bx[i]) + cap,
            min(ay[i], by[i]) - cap,
            max(ay[i], by[i]) + cap,
            ox,
            oy,
            res,
            rows,
            cols,
        )
        for r in range(r0, r1):
            y0 = oy + r * res
            for c in range(c0, c1):
                if occ[r, c]:
                    x0 = ox + c * res
                    d = _segment_box(ax[i], ay[i], bx[i], by[i], x0, y0, x0 + res, y0 + res)
                    if d < best:
                        best = d
        out[i] = best
    return out


def segment_circle_distance(
    ax: NDArray[np.float64],
    ay: NDArray[np.float64],
    bx: NDArray[np.float64],
    by: NDArray[np.float64],
    circles,
) -> NDArray[np.float64]:
    """Exact distance from segments a-b to the nearest circle's surface (0 if they enter)."""
    cx, cy, cr = _circle_arrays(circles)
    if cx.size == 0:
        return np.full(np.shape(ax), np.inf)
    ax, ay = np.asarray(ax)[..., None], np.asarray(ay)[..., None]
    vx, vy = np.asarray(bx)[..., None] - ax, np.asarray(by)[..., None] - ay
    den = vx * vx + vy * vy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(den > 0, ((cx - ax) * vx + (cy - ay) * vy) / den, 0.0)
    t = np.clip(t, 0.0, 1.0)
    d = np.hypot(ax + t * vx - cx, ay + t * vy - cy) - cr
    return np.maximum(d, 0.0).min(axis=-1)


@njit(cache=True)
def squares_nearest(occ, ox, oy, res, px, py, cap):
    """Like `squares_distance`, plus the nearest point (qx, qy) of the occupied squares
    (NaN where none lies within `cap`)."""
    rows, cols = occ.shape
    n = px.shape[0]
    out = np.empty(n)
    qx = np.full(n, np.nan)
    qy = np.full(n, np.nan)
    for i in range(n):
        x = px[i]
        y = py[i]
        best = cap
        r0, r1, c0, c1 = _window(x - cap, x + cap, y - cap, y + cap, ox, oy, res, rows, cols)
        for r in range(r0, r1):
            y0 = oy + r * res
            ny = min(max(y, y0), y0 + res)
            if abs(ny - y) >= best:
                continue
            for c in range(c0, c1):
                if occ[r, c]:
                    x0 = ox + c * res
                    nx = min(max(x, x0), x0 + res)
                    d = math.sqrt((nx - x) ** 2 + (ny - y) ** 2)
                    if d < best:
                        best = d
                        qx[i] = nx
                        qy[i] = ny
        out[i] = best
    return out, qx, qy

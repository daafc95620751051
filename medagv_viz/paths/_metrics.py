"""What the paper compares planners by (§4): length, heading change, turns, threat; and replans.

All path metrics take a polyline of world `[x, y]` points, raw grid path or smoothed curve
alike, so that planners and smoothers are measured by one rule.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from medagv_viz.planning import CostField
from medagv_viz.ward import GridFrame

TURN_THRESHOLD_DEG = 1.0
_STRAIGHT_RAD = 1e-9  # a vertex turning less than this is straight (float noise)


@dataclass(frozen=True)
class PathMetrics:
    """Measures of one path on one cost field (SI units; angles in degrees).

    - `length_m`: polyline length.
    - `heading_change_deg`: total |delta heading| over the path, each delta wrapped to
      [-180, 180]; headings are the segment directions, or the given `yaw`.
    - `turns`: maximal runs of consecutive vertices turning the same way (left or right),
      counted when the run turns more than 1 degree in all; a straight vertex ends a run.
      On a grid path of cell centres that is the number of vertices turning > 1 degree,
      except that two same-way vertices with no point between (east, north-east, north)
      make one turn; on a densely sampled curve each bend is one turn.
    - `threat_exposure`: integral of the threat J ds along the path, J looked up in the cell
      under samples at most half a cell apart; inf if a sample lies in a blocked cell or
      off the map.
    - `min_clearance_m`: least `CostField.distance` along the path (same samples): distance
      from the AGV's centre to the nearest obstacle surface, the AGV radius *not*
      subtracted, capped at `CostField.reach`; 0 off the map.
    - `max_curvature`: largest Menger curvature (1/m) of three consecutive points (repeated
      points dropped); 0 when straight, inf where the path reverses on itself.
    """

    length_m: float
    heading_change_deg: float
    turns: int
    threat_exposure: float
    min_clearance_m: float
    max_curvature: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


@dataclass(frozen=True)
class RunMetrics:
    """Replanning effort over a run: how often, how long (ms) and how many expansions."""

    replans: int
    replan_ms_total: float
    replan_ms_max: float
    expansions: int

    @classmethod
    def from_replans(cls, replans: Iterable[tuple[float, int]]) -> RunMetrics:
        """Sum a run's `(milliseconds, expansions)` records, one per replan."""
        records = list(replans)
        ms = [float(t) for t, _ in records]
        return cls(
            replans=len(records),
            replan_ms_total=float(sum(ms)),
            replan_ms_max=max(ms, default=0.0),
            expansions=int(sum(n for _, n in records)),
        )

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def path_metrics(xy: ArrayLike, field: CostField, *, yaw: ArrayLike | None = None) -> PathMetrics:
    """Measure an `(N, 2)` path (N >= 1) on `field`; see `PathMetrics` for the definitions.

    With `yaw` (one heading per point, radians) the heading change and turns follow the
    AGV's stated orientation instead of the segment directions, e.g. to count turning on
    the spot at a start pose.
    """
    pts = np.asarray(xy, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise ValueError(f"xy must have shape (N, 2) with N >= 1, got {pts.shape}")
    steps = np.diff(pts, axis=0)
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    if yaw is None:
        headings = np.arctan2(steps[lengths > 0, 1], steps[lengths > 0, 0])
    else:
        headings = np.asarray(yaw, dtype=np.float64).reshape(-1)
        if len(headings) != len(pts):
            raise ValueError(f"yaw has {len(headings)} values for {len(pts)} points")
    delta = np.angle(np.exp(1j * np.diff(headings)))
    exposure, clearance = _along(pts, lengths, field)
    return PathMetrics(
        length_m=float(lengths.sum()),
        heading_change_deg=math.degrees(float(np.abs(delta).sum())),
        turns=_count_turns(delta),
        threat_exposure=exposure,
        min_clearance_m=clearance,
        max_curvature=_max_curvature(pts[np.r_[True, lengths > 0]]),
    )


def _count_turns(delta: NDArray[np.float64]) -> int:
    """Runs of same-sign turning vertices whose summed |delta| exceeds the threshold."""
    sign = np.where(np.abs(delta) > _STRAIGHT_RAD, np.sign(delta), 0.0)
    if not sign.any():
        return 0
    run = np.concatenate(([0], np.cumsum(sign[1:] != sign[:-1])))  # run id per vertex
    total = np.bincount(run, weights=np.abs(delta))
    turning = np.bincount(run, weights=sign != 0) > 0
    return int(np.sum(turning & (total > math.radians(TURN_THRESHOLD_DEG))))


def _along(
    pts: NDArray[np.float64], lengths: NDArray[np.float64], field: CostField
) -> tuple[float, float]:
    """Threat integral and least distance from samples <= half a cell apart.

    The threat is summed at the middle of each sub-step (J of that cell times its length);
    the distance is read at the sub-step ends, vertices included.
    """
    frame = field.frame
    counts = np.maximum(np.ceil(lengths / (0.5 * frame.resolution)), 1).astype(np.int64)
    seg = np.repeat(np.arange(len(lengths)), counts)
    rank = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    step = np.diff(pts, axis=0)[seg] / counts[seg, None]
    ends = np.vstack((pts[seg] + rank[:, None] * step, pts[-1:]))
    middles = pts[seg] + (rank[:, None] + 0.5) * step
    ds = (lengths / counts)[seg]
    threat = _lookup(field.threat_at, frame, middles, np.inf)
    moving = ds > 0  # a repeated point has no length to weigh its cell's threat by
    exposure = float(np.sum(threat[moving] * ds[moving]))
    clearance = float(_lookup(field.distance_at, frame, ends, 0.0).min())
    return exposure, clearance


def _lookup(
    at: Callable[[NDArray[np.int64], NDArray[np.int64]], NDArray[np.float64]],
    frame: GridFrame,
    xy: NDArray[np.float64],
    outside: float,
) -> NDArray[np.float64]:
    """A field's values (`at(rows, cols)`, only those cells: not the whole map) in the cells
    under world points; `outside` off the map."""
    cols = np.floor((xy[:, 0] - frame.origin[0]) / frame.resolution).astype(np.int64)
    rows = np.floor((xy[:, 1] - frame.origin[1]) / frame.resolution).astype(np.int64)
    inside = (rows >= 0) & (rows < frame.rows) & (cols >= 0) & (cols < frame.cols)
    out = np.full(len(xy), outside)
    out[inside] = at(rows[inside], cols[inside])
    return out


def _max_curvature(pts: NDArray[np.float64]) -> float:
    """Largest Menger curvature 4 * area / (|ab| |bc| |ca|) over consecutive triples.

    Three collinear points have curvature 0, unless the path reverses there (b is not
    between a and c): a cusp, reported as inf.
    """
    if len(pts) < 3:
        return 0.0
    a, b, c = pts[:-2], pts[1:-1], pts[2:]
    ab, bc, ca = b - a, c - b, a - c
    cross = np.abs(ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0])  # twice the triangle's area
    lab, lbc, lca = np.hypot(*ab.T), np.hypot(*bc.T), np.hypot(*ca.T)
    reverses = (np.einsum("ij,ij->i", ab, bc) < 0) & (cross <= 1e-12 * lab * lbc)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(reverses, np.inf, 2.0 * cross / (lab * lbc * lca))
    return float(kappa.max())

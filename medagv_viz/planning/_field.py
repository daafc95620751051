"""Occupancy -> configuration space -> threat (eq. 1) -> per-cell step multiplier.

The field is kept up to date locally: adding, moving or removing a circle recomputes the
distance transform only in a window around the change and reports the cells whose
multiplier changed, which is exactly what an incremental planner needs to hear.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt

from medagv_viz.planning._model import CostModel
from medagv_viz.ward import Circle, GridFrame, ThreatModel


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


@dataclass(frozen=True)
class CircleHandle:
    """A circle placed on the field; pass it back to move or remove it."""

    id: int
    circle: Circle


class CostField:
    """The planner's view of the world: which cells are blocked and what entering one costs.

    Arrays are `[row, col]`, row 0 at the bottom. `distance` is the distance (m) from a cell
    centre to the nearest obstacle surface (occupied cell centre minus half a cell), capped
    at the reach of the threat; `clearance` subtracts the AGV radius; `blocked` is the
    configuration-space obstacle map; `multiplier` = 1 + d * J, +inf where blocked.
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
        self._static = np.ascontiguousarray(occupied, dtype=np.bool_)
        self._cover = np.zeros(frame.shape, dtype=np.uint16)
        self._circles: dict[int, Circle] = {}
        self._next_id = 0
        self.reach = model.robot_radius + model.threat_margin + frame.resolution
        self._reach_cells = math.ceil(self.reach / frame.resolution) + 1
        self.distance = np.empty(frame.shape, dtype=np.float64)
        self.blocked = np.empty(frame.shape, dtype=np.bool_)
        self.threat = np.empty(frame.shape, dtype=np.float64)
        self.multiplier = np.empty(frame.shape, dtype=np.float64)
        for circle in circles:
            self._stamp(circle, +1)
            self._circles[self._next_id] = circle
            self._next_id += 1
        self._recompute(0, frame.rows, 0, frame.cols)

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """Walls and static map cells plus every circle on the field."""
        return self._static | (self._cover > 0)

    @property
    def clearance(self) -> NDArray[np.float64]:
        return self.distance - self.model.robot_radius

    @property
    def circles(self) -> dict[int, Circle]:
        return dict(self._circles)

    def is_free(self, x: float, y: float) -> bool:
        """Whether the AGV's centre may stand at world point (x, y)."""
        row, col = self.frame.world_to_cell(x, y)
        return self.frame.contains_cell(row, col) and not self.blocked[row, col]

    def add_circle(self, circle: Circle) -> tuple[CircleHandle, NDArray[np.int64]]:
        """Place a circle; returns its handle and the flat ids of cells whose cost changed."""
        handle = CircleHandle(self._next_id, circle)
        self._next_id += 1
        self._circles[handle.id] = circle
        return handle, self._apply([(circle, +1)])

    def remove_circle(self, handle: CircleHandle | int) -> NDArray[np.int64]:
        key = handle.id if isinstance(handle, CircleHandle) else handle
        circle = self._circles.pop(key)
        return self._apply([(circle, -1)])

    def move_circle(
        self, handle: CircleHandle | int, x: float, y: float, radius: float | None = None
    ) -> tuple[CircleHandle, NDArray[np.int64]]:
        key = handle.id if isinstance(handle, CircleHandle) else handle
        old = self._circles[key]
        new = Circle(x, y, old.radius if radius is None else radius)
        self._circles[key] = new
        return CircleHandle(key, new), self._apply([(old, -1), (new, +1)])

    def _apply(self, stamps: list[tuple[Circle, int]]) -> NDArray[np.int64]:
        boxes = [self._stamp(circle, sign) for circle, sign in stamps]
        boxes = [b for b in boxes if b is not None]
        if not boxes:
            return np.empty(0, dtype=np.int64)
        r0 = min(b[0] for b in boxes)
        r1 = max(b[1] for b in boxes)
        c0 = min(b[2] for b in boxes)
        c1 = max(b[3] for b in boxes)
        reach = self._reach_cells
        r0, r1 = max(r0 - reach, 0), min(r1 + reach, self.frame.rows)
        c0, c1 = max(c0 - reach, 0), min(c1 + reach, self.frame.cols)
        before = self.multiplier[r0:r1, c0:c1].copy()
        self._recompute(r0, r1, c0, c1)
        rows, cols = np.nonzero(before != self.multiplier[r0:r1, c0:c1])
        return (rows + r0) * self.frame.cols + (cols + c0)

    def _stamp(self, circle: Circle, sign: int) -> tuple[int, int, int, int] | None:
        """Add or remove a circle's cover count; returns its bounding box of cells."""
        f = self.frame
        res = f.resolution
        r0 = max(math.floor((circle.y - circle.radius - f.origin[1]) / res), 0)
        r1 = min(math.floor((circle.y + circle.radius - f.origin[1]) / res) + 1, f.rows)
        c0 = max(math.floor((circle.x - circle.radius - f.origin[0]) / res), 0)
        c1 = min(math.floor((circle.x + circle.radius - f.origin[0]) / res) + 1, f.cols)
        if r0 >= r1 or c0 >= c1:
            return None
        ys = f.origin[1] + (np.arange(r0, r1) + 0.5) * res
        xs = f.origin[0] + (np.arange(c0, c1) + 0.5) * res
        inside = (xs[None, :] - circle.x) ** 2 + (ys[:, None] - circle.y) ** 2 <= circle.radius**2
        row, col = f.world_to_cell(circle.x, circle.y)
        if f.contains_cell(row, col):
            inside[row - r0, col - c0] = True  # a circle smaller than a cell still occupies one
        self._cover[r0:r1, c0:c1] += (sign * inside).astype(np.uint16)
        return r0, r1, c0, c1

    def _recompute(self, r0: int, r1: int, c0: int, c1: int) -> None:
        """Recompute distance, blocked, threat and multiplier inside rows r0:r1, cols c0:c1."""
        f, m, reach = self.frame, self.model, self._reach_cells
        w0, w1 = max(r0 - reach, 0), min(r1 + reach, f.rows)
        v0, v1 = max(c0 - reach, 0), min(c1 + reach, f.cols)
        occ = self._static[w0:w1, v0:v1] | (self._cover[w0:w1, v0:v1] > 0)
        inner = (slice(r0 - w0, r1 - w0), slice(c0 - v0, c1 - v0))
        if occ.any():
            centre = distance_transform_edt(~occ, sampling=f.resolution)[inner]
            dist = np.where(occ[inner], 0.0, np.maximum(centre - 0.5 * f.resolution, 0.0))
        else:
            dist = np.full((r1 - r0, c1 - c0), np.inf)
        dist = np.minimum(dist, self.reach)
        blocked = occ[inner] | (dist < m.robot_radius)
        threat = threat_cost(dist - m.robot_radius, m.threat_margin, m.threat)
        threat[blocked] = np.inf
        self.distance[r0:r1, c0:c1] = dist
        self.blocked[r0:r1, c0:c1] = blocked
        self.threat[r0:r1, c0:c1] = threat
        with np.errstate(invalid="ignore"):
            mult = 1.0 + m.d * threat if m.d > 0 else np.ones_like(threat)
        mult[blocked] = np.inf
        self.multiplier[r0:r1, c0:c1] = mult

"""Obstacle bookkeeping: the physical world and the planner's map of it, kept in step.

`truth` holds every real obstacle (no inflation) for collisions and clearance; `field` is what
the planner knows: the static map, user-added and discovered obstacles, and the conservative
circles of the pedestrians it currently senses. Each change returns the planner cells it
touched, so that the caller can tell the planner.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from medagv_viz.planning import CircleHandle, CostField, CostModel
from medagv_viz.simulation._edits import EditRefused
from medagv_viz.ward import Circle, Ward

Cells = NDArray[np.int64]


@dataclass
class _Tracked:
    """A pedestrian as the planner currently sees it (a conservative circle)."""

    handle: CircleHandle


class Obstacles:
    """The world's obstacles: known, hidden until sensed, user-added, and tracked people."""

    def __init__(self, ward: Ward, model: CostModel, hidden: Iterable[Circle]) -> None:
        frame, agv = ward.frame, ward.agv
        self.ward = ward
        self.hidden = list(hidden)
        self.truth = CostField(
            frame,
            ward.occupied,
            CostModel(threat_margin=agv.radius + agv.sensor_range),
            list(ward.static_obstacles) + self.hidden,
        )
        self.field = CostField(frame, ward.occupied, model)
        self._removable: dict[int, CircleHandle] = {}  # planner handle id -> truth handle
        self._static_handles: dict[int, CircleHandle] = {}
        for circle in ward.static_obstacles:
            handle, _ = self.field.add_circle(circle)
            self._static_handles[handle.id] = handle
        self.discovered: list[Circle] = []
        self.user_obstacles: dict[int, Circle] = {}
        self._tracked: dict[str, _Tracked] = {}

    # ------------------------------------------------------------------ obstacles

    def add(self, circle: Circle) -> Cells:
        """A user-added obstacle, known to the planner at once."""
        handle, changed = self.field.add_circle(circle)
        truth, _ = self.truth.add_circle(circle)
        self._removable[handle.id] = truth
        self.user_obstacles[handle.id] = circle
        return changed

    def remove_near(self, x: float, y: float, reach: float) -> Cells:
        """Remove the removable obstacle nearest to (x, y) within `reach` m of its surface."""
        candidates: list[tuple[float, int]] = []
        for key, circle in self.field.circles.items():
            if key in self.user_obstacles or key in self._static_handles:
                d = math.hypot(circle.x - x, circle.y - y) - circle.radius
                if d <= reach:
                    candidates.append((d, key))
        if not candidates:
            raise EditRefused(f"no removable obstacle within {reach} m of ({x:.2f}, {y:.2f})")
        _, key = min(candidates)
        changed = self.field.remove_circle(key)
        if key in self.user_obstacles:
            del self.user_obstacles[key]
            self.truth.remove_circle(self._removable.pop(key))
        else:
            circle = self._static_handles.pop(key).circle
            for tkey, tcircle in self.truth.circles.items():
                if tcircle == circle:
                    self.truth.remove_circle(tkey)
                    break
        return changed

    def hide(self, circle: Circle) -> None:
        """An obstacle that is there from now on, unknown to the planner until sensed."""
        self.truth.add_circle(circle)
        self.hidden.append(circle)

    def reveal(self, circle: Circle) -> Cells:
        """A hidden obstacle was sensed: the planner learns of it."""
        self.hidden.remove(circle)
        self.discovered.append(circle)
        _, changed = self.field.add_circle(circle)
        return changed

    def removable(self) -> list[Circle]:
        keys = list(self._static_handles) + list(self.user_obstacles)
        circles = self.field.circles
        return [circles[k] for k in keys if k in circles]

    # ------------------------------------------------------------------ tracked people

    def track(self, name: str, circle: Circle) -> Cells | None:
        """Show a sensed person to the planner as `circle`; None when the circle it shows
        already is within half a cell of that."""
        tracked = self._tracked.get(name)
        if tracked is None:
            handle, changed = self.field.add_circle(circle)
            self._tracked[name] = _Tracked(handle)
            return changed
        old = tracked.handle.circle
        res = self.ward.frame.resolution
        if (
            math.hypot(old.x - circle.x, old.y - circle.y) >= 0.5 * res
            or abs(old.radius - circle.radius) >= 0.5 * res
        ):
            tracked.handle, changed = self.field.move_circle(
                tracked.handle, circle.x, circle.y, circle.radius
            )
            return changed
        return None

    def untrack(self, name: str) -> Cells | None:
        """Forget a person the planner no longer senses (or who left); None if not tracked."""
        tracked = self._tracked.pop(name, None)
        return None if tracked is None else self.field.remove_circle(tracked.handle)

    def without_transient(self) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
        """The planner field's multiplier and edge bits without the people it tracks and the
        user's obstacles (copies): what comes and goes, so that a bound built on them (D* Lite's
        band potential) stays valid as people walk and obstacles come and go. With the user's
        obstacles in it, taking one away made cells cheaper than the band's field, and
        lowering E over the band beyond it cost 22-150 ms in that frame (hospital_ward)."""
        keys = [t.handle.id for t in self._tracked.values()] + list(self.user_obstacles)
        return self.field.arrays_without(keys)

    def tracked_names(self) -> list[str]:
        return list(self._tracked)

    def tracked_radii(self) -> dict[str, float]:
        return {name: t.handle.circle.radius for name, t in self._tracked.items()}

    # ------------------------------------------------------------------ planner switch

    def rebuild(self, model: CostModel) -> None:
        """A new cost model: a fresh planner field built with every circle in id order (ids
        0, 1, ...: one whole-map pass rather than a window per circle), the handles mapped."""
        circles = self.field.circles
        keys = sorted(circles)
        self.field = CostField(
            self.ward.frame, self.ward.occupied, model, [circles[k] for k in keys]
        )
        remap = {key: CircleHandle(i, circles[key]) for i, key in enumerate(keys)}
        self._static_handles = {remap[k].id: remap[k] for k in self._static_handles}
        self.user_obstacles = {remap[k].id: c for k, c in self.user_obstacles.items()}
        self._removable = {remap[k].id: t for k, t in self._removable.items()}
        for tracked in self._tracked.values():
            tracked.handle = remap[tracked.handle.id]

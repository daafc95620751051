"""Safety of the AGV's body: the hazard ahead (e-stop), the pose check every move must pass,
and the separations and collisions a run reports."""

from __future__ import annotations

import math

import numpy as np

from medagv_viz.planning import CostField
from medagv_viz.simulation._agv import AgvState, PathFollower, predict_stop_distance
from medagv_viz.simulation._pedestrians import PedestrianCrowd
from medagv_viz.ward import AgvSpec, GridFrame


class Safety:
    """Judges the AGV against people and the true obstacles, and keeps the run's figures."""

    def __init__(
        self, frame: GridFrame, spec: AgvSpec, truth: CostField, stop_margin: float
    ) -> None:
        self.frame = frame
        self.spec = spec
        self.truth = truth
        self.stop_margin = stop_margin
        self.collisions = 0
        self.min_sep_people = math.inf
        self.min_sep_obstacles = math.inf

    def hazard_ahead(self, agv: AgvState, follower: PathFollower, crowd: PedestrianCrowd) -> bool:
        """Whether the path within the stop distance runs into a pedestrian.

        Only path points that come closer to a person than the AGV is now count, so the AGV
        may always drive away from someone standing beside it.
        """
        spec = self.spec
        if len(crowd) == 0:
            return False
        reach = predict_stop_distance(agv.speed, spec.max_accel) + self.stop_margin
        ahead = follower.points_ahead(reach + spec.radius)
        if ahead.size == 0:
            return False
        people = crowd.positions()
        limit = crowd.radii() + spec.radius + self.stop_margin
        here = np.hypot(*(people - (agv.x, agv.y)).T)
        d = np.linalg.norm(ahead[:, None, :] - people[None, :, :], axis=2)
        return bool(((d < limit[None, :]) & (d < here[None, :] - 1e-6)).any())

    def pose_is_safe(self, agv: AgvState, x: float, y: float, crowd: PedestrianCrowd) -> bool:
        """Whether the AGV may move from `agv` to (x, y): never deeper into an obstacle, never
        into contact with a person it is not already touching."""
        spec = self.spec
        if not self.frame.contains_point(x, y):
            return False
        row, col = self.frame.world_to_cell(x, y)
        res = self.frame.resolution
        if self.truth.distance[row, col] < spec.radius - 0.5 * res:
            moved_in = self.truth.distance[row, col] < self.truth_distance(agv)
            if moved_in:
                return False
        if len(crowd):
            d = np.hypot(*(crowd.positions() - (x, y)).T)
            gaps = d - crowd.radii() - spec.radius
            here = np.hypot(*(crowd.positions() - (agv.x, agv.y)).T)
            here_gaps = here - crowd.radii() - spec.radius
            if ((gaps < 0.02) & (gaps < here_gaps)).any():
                return False
        return True

    def truth_distance(self, agv: AgvState) -> float:
        row, col = self.frame.world_to_cell(agv.x, agv.y)
        return float(self.truth.distance[row, col])

    def measure(self, agv: AgvState, crowd: PedestrianCrowd) -> bool:
        """Update the minimum separations; True when the AGV collides where it stands."""
        spec = self.spec
        res = self.frame.resolution
        sep_obstacle = self.truth_distance(agv) - spec.radius
        self.min_sep_obstacles = min(self.min_sep_obstacles, sep_obstacle)
        collided = sep_obstacle < -0.5 * res - 1e-9
        if len(crowd):
            d = np.hypot(*(crowd.positions() - (agv.x, agv.y)).T)
            sep = float((d - crowd.radii() - spec.radius).min())
            self.min_sep_people = min(self.min_sep_people, sep)
            collided = collided or sep < 0.0
        if collided:
            self.collisions += 1
        return collided

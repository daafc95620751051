"""Safety of the AGV's body, in exact geometry: a protective field sized by speed and braking
(as in ISO 3691-4), the pose check every move must pass, and the contacts, clearances and
separations a run reports.

Contacts are counted without tolerance: the AGV's disc against the true walls (occupied
cells as squares), circles and people's discs. A contact while the AGV moves (it had speed
or moved during the step) is the AGV's fault and must never happen; a person walking into
an AGV that stands still is counted apart, and reported, not hidden.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from numpy.typing import NDArray

from medagv_viz.planning import CostField
from medagv_viz.simulation._agv import AgvState, PathFollower, predict_stop_distance
from medagv_viz.simulation._pedestrians import PedestrianCrowd
from medagv_viz.ward import AgvSpec, GridFrame


class Safety:
    """Judges the AGV against people and the true obstacles, and keeps the run's figures.

    The protective field (speed and separation monitoring, as in ISO 3691-4 and ISO/TS
    15066): every step, the motion the follower intends is accepted only if braking at
    `max_accel` right after it keeps the AGV's disc `stop_margin` clear of everywhere each
    sensed person may be by then (`PedestrianCrowd.envelopes`: for people who ignore the
    AGV, anywhere they can walk at their top speed, whatever their heading). Otherwise the
    AGV brakes along the braking the previous step accepted; for those people, the discs it
    was accepted against contain the ones seen now, so they cannot reach it before it stands.
    """

    def __init__(
        self, frame: GridFrame, spec: AgvSpec, truth: CostField, stop_margin: float
    ) -> None:
        self.frame = frame
        self.spec = spec
        self.truth = truth
        self.stop_margin = stop_margin
        self.contacts_agv_moving = 0
        self.contacts_person_into_stopped_agv = 0
        self.contacts_obstacles = 0
        self.min_sep_people = math.inf
        self.min_sep_obstacles = math.inf

    @property
    def collisions(self) -> int:
        """Steps with any contact of the AGV's disc (people or obstacles, exact)."""
        return (
            self.contacts_agv_moving
            + self.contacts_person_into_stopped_agv
            + self.contacts_obstacles
        )

    def clearance(self, x: float, y: float) -> float:
        """Exact distance (m) from the AGV's disc at (x, y) to the nearest true obstacle
        surface (negative: overlap), exact up to the truth field's reach."""
        d = self.truth.surface_distance(np.array([x]), np.array([y]))[0]
        return float(d) - self.spec.radius

    def protective_field(self, speed: float) -> float:
        """Length (m) of the protective field ahead at `speed`: stop distance plus margin."""
        return predict_stop_distance(speed, self.spec.max_accel) + self.stop_margin

    def _people_near(
        self, agv: AgvState, crowd: PedestrianCrowd
    ) -> tuple[NDArray[np.float64], ...] | None:
        """Positions, radii and envelopes (drift, spread) of the people within sensor range."""
        if len(crowd) == 0:
            return None
        pos = crowd.positions()
        radii = crowd.radii()
        gap = np.hypot(*(pos - (agv.x, agv.y)).T) - radii
        seen = gap <= self.spec.sensor_range
        if not seen.any():
            return None
        drift, spread = crowd.envelopes()
        return pos[seen], radii[seen], drift[seen], spread[seen]

    def braking_is_safe(
        self,
        agv: AgvState,
        candidate: AgvState,
        follower: PathFollower,
        crowd: PedestrianCrowd,
        dt: float,
    ) -> bool:
        """Whether driving from `agv` to `candidate` this step, then braking along the path
        (the `follower` after the step) until it stands, keeps the disc clear of every sensed
        person's envelope (see the class) by `stop_margin` at every step's end.

        A person the AGV already touches forbids any motion. Otherwise a person may also
        be left closer than the margin if the AGV draws away faster than they can follow
        (their worst-case gap never shrinks): so it may leave someone who stands beside it.
        """
        people = self._people_near(agv, crowd)
        if people is None:
            return True
        pos, radii, drift, spread = people
        a = self.spec.max_accel
        v1 = candidate.speed
        brake = v1 / a
        tb = np.minimum(np.arange(math.ceil(brake / dt - 1e-9) + 1) * dt, brake)
        sb = v1 * tb - 0.5 * a * tb * tb
        route = follower.points_ahead(float(sb[-1]) + 0.5 * v1 * dt + self.frame.resolution)
        travel = math.hypot(candidate.x - agv.x, candidate.y - agv.y)
        if len(route) >= 2 and sb[-1] > 0:
            arc = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(route, axis=0).T))))
            at = np.clip(travel + sb, 0.0, arc[-1])
            xs = np.interp(at, arc, route[:, 0])
            ys = np.interp(at, arc, route[:, 1])
            xs += candidate.x - xs[0]  # the AGV's offset from the path where it brakes
            ys += candidate.y - ys[0]
        else:
            xs, ys = np.full(len(tb), candidate.x), np.full(len(tb), candidate.y)
        frac = np.linspace(0.0, 1.0, 4)[1:]  # the step itself
        xs = np.concatenate((agv.x + frac * (candidate.x - agv.x), xs))
        ys = np.concatenate((agv.y + frac * (candidate.y - agv.y), ys))
        ts = np.concatenate((frac * dt, dt + tb))
        body = radii + self.spec.radius
        now = np.hypot(agv.x - pos[:, 0], agv.y - pos[:, 1]) - body
        if (now < 0.0).any():
            return False
        px = pos[None, :, 0] + drift[None, :, 0] * ts[:, None]
        py = pos[None, :, 1] + drift[None, :, 1] * ts[:, None]
        worst = np.hypot(xs[:, None] - px, ys[:, None] - py) - body - spread * ts[:, None]
        return bool(((worst >= self.stop_margin) | (worst >= now[None, :])).all())

    def pose_is_safe(self, agv: AgvState, x: float, y: float, crowd: PedestrianCrowd) -> bool:
        """Whether the AGV may move from `agv` to (x, y): never into or deeper into an
        obstacle, never to where it touches a person (exact); standing still always may."""
        if not self.frame.contains_point(x, y):
            return False
        new = self.clearance(x, y)
        if new < 0.0 and new < self.clearance(agv.x, agv.y):
            return False
        if len(crowd) and (x, y) != (agv.x, agv.y):
            gaps = np.hypot(*(crowd.positions() - (x, y)).T) - crowd.radii() - self.spec.radius
            if (gaps < 0.0).any():
                return False
        return True

    def separations(self, agv: AgvState, crowd: PedestrianCrowd) -> NDArray[np.float64]:
        """Exact gap (m) between the AGV's disc and each person's (negative: overlap)."""
        if len(crowd) == 0:
            return np.empty(0)
        pos = crowd.positions()
        return np.hypot(*(pos - (agv.x, agv.y)).T) - crowd.radii() - self.spec.radius

    def measure(self, agv: AgvState, moving: bool, crowd: PedestrianCrowd) -> bool:
        """Update the figures after a step; True when the AGV touches anything now.

        `moving`: whether the AGV had speed or moved during the step.
        """
        clear = self.clearance(agv.x, agv.y)
        self.min_sep_obstacles = min(self.min_sep_obstacles, clear)
        touched = clear < 0.0
        if touched:
            self.contacts_obstacles += 1
        sep = self.separations(agv, crowd)
        if sep.size:
            least = float(sep.min())
            self.min_sep_people = min(self.min_sep_people, least)
            if least < 0.0:
                touched = True
                if moving:
                    self.contacts_agv_moving += 1
                else:
                    self.contacts_person_into_stopped_agv += 1
        return touched


def trial_step(
    follower: PathFollower, agv: AgvState, dt: float, limit: float | None
) -> tuple[AgvState, PathFollower]:
    """What the follower would do this step, without committing it (a copy steps)."""
    trial = copy.copy(follower)
    return trial.step(agv, dt, limit), trial

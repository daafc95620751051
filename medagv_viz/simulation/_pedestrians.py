"""Pedestrians: people who walk their routes, by one of two crowd models chosen per run.

- "oblivious" (the paper's corridor, §4): people keep to their routes at their speed and
  never yield to the AGV.
- "social": the social force model (Helbing & Molnár 1995, `_social.py`): people head for
  their next route point and avoid each other, the walls and the AGV.

In both, no person ever crosses a wall: every move goes through a `WallGuard`, which keeps
the body no deeper in a wall or obstacle than it already is (exact geometry), so a person
walks up to a wall and stops or slides, whether walking, dragged or released.

World metres and seconds (REP-103). Pure numerics: every random choice is drawn from the
`numpy.random.Generator` passed in, so a seeded crowd replays exactly.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from medagv_viz.planning import CostField
from medagv_viz.simulation._social import SocialForceParams, social_acceleration
from medagv_viz.ward import CrowdModel, Pedestrian, Point

FreeTest = Callable[[float, float], bool]
"""Whether a world point (x, y) is free for a person to stand on."""

Mode = Literal["loop", "bounce", "random", "manual"]
MODES: tuple[Mode, ...] = ("loop", "bounce", "random", "manual")

# A blocked random walker tries this many fresh headings before it stands still for a step.
_HEADING_TRIES = 8

# How fast (per m/s of a person's speed) the protective field widens the prediction of
# someone who steers by themself along their velocity: the turns it misses.
SOCIAL_SPREAD = 0.25


def _always_free(x: float, y: float) -> bool:
    return True


class WallGuard:
    """Keeps people's bodies out of walls and obstacles, in exact geometry (`field`: the true
    world, occupied squares and circles).

    A move from `old` to `new` is cut short where the body would come closer to an obstacle
    than min(radius, how close it is at `old`): nobody walks into a wall, and whoever stands
    too close already (a route drawn along a wall) may only move away or along it.
    """

    def __init__(self, field: CostField) -> None:
        self.field = field

    def gap(self, x: float, y: float) -> float:
        return float(self.field.surface_distance(np.array([x]), np.array([y]))[0])

    def _clears(self, a: Point, b: Point, need: float) -> bool:
        d = float(self.field.segment_distance(np.array([a, b]), cap=need + 1e-3)[0])
        return d >= need and d > 0.0

    def clamp(self, old: Point, new: Point, radius: float, gap: float | None = None) -> Point:
        """The furthest point of the segment old -> new the body may reach (see the class).

        `gap`: `self.gap(*old)` when the caller has it already.
        """
        if old == new:
            return new
        if not self.field.frame.contains_point(*new):
            return old
        gap = self.gap(*old) if gap is None else gap
        need = min(radius, gap)
        # no point of the segment is nearer to an obstacle than `gap` minus its length
        if need > 0.0 and gap - math.hypot(new[0] - old[0], new[1] - old[1]) > need + 1e-9:
            return new
        if self._clears(old, new, need):
            return new
        lo, hi = 0.0, 1.0  # the prefix [0, t] clears for t <= lo, fails for t >= hi
        dx, dy = new[0] - old[0], new[1] - old[1]
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            if self._clears(old, (old[0] + mid * dx, old[1] + mid * dy), need):
                lo = mid
            else:
                hi = mid
        return (old[0] + lo * dx, old[1] + lo * dy)


class PedestrianAgent:
    """One person, advanced by `step`.

    "loop" and "bounce" walk their route at constant speed by exact arc length (a waypoint's
    overshoot carries over into the next leg); "random" wanders from the first route point,
    drawing a new heading every `turn_interval` seconds (uniform range) and whenever the next
    position is not free; "manual" stands still. Any agent can be picked up: between
    `hold()` and `release()` it stays where `set_position` puts it and its velocity is the
    smoothed drag velocity (time constant `drag_smoothing`), so the conservative model still
    sees a moving person. A route walker moved off its route walks back to the nearest route
    point and carries on from there.
    """

    # The route as legs, (re)built by `_build_legs` (from __init__ and when the route changes).
    _xs: list[float]
    _ys: list[float]
    _units: list[Point]
    _arc: list[float]
    _length: float
    _period: float

    def __init__(
        self,
        name: str,
        route: Sequence[Point],
        speed: float = 1.0,
        mode: Mode = "bounce",
        radius: float = 0.3,
        *,
        turn_interval: tuple[float, float] = (2.0, 5.0),
        drag_smoothing: float = 0.25,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"pedestrian {name!r}: mode must be one of {MODES}, got {mode!r}")
        if len(route) == 0:
            raise ValueError(f"pedestrian {name!r}: the route needs at least one point")
        if speed < 0 or radius < 0:
            raise ValueError(f"pedestrian {name!r}: speed and radius must be >= 0")
        if not 0 < turn_interval[0] <= turn_interval[1]:
            raise ValueError(f"pedestrian {name!r}: turn_interval must be 0 < lo <= hi")
        if not drag_smoothing > 0:
            raise ValueError(f"pedestrian {name!r}: drag_smoothing must be > 0")
        self._name = name
        self._route: tuple[Point, ...] = tuple((float(x), float(y)) for x, y in route)
        self._mode: Mode = mode
        self.speed = float(speed)
        self.radius = float(radius)
        self._turn_interval = turn_interval
        self._drag_smoothing = drag_smoothing
        self.position: Point = self._route[0]
        self.velocity: Point = (0.0, 0.0)
        self._held = False
        self._anchor: Point = self.position
        self._heading = (1.0, 0.0)
        self._turn_in = 0.0
        self._detour: tuple[float, float, float] | None = None
        self._build_legs()
        self._u = 0.0
        self._sense = 1.0  # +1 walks a loop forwards, -1 backwards
        self._target: int | None = None  # the route point steered for (social model)
        self._step_sign = 1
        if self._period > 0:
            self._place()

    @classmethod
    def from_spec(cls, spec: Pedestrian) -> PedestrianAgent:
        return cls(spec.name, spec.route, spec.speed, spec.mode, spec.radius)

    def _build_legs(self) -> None:
        """Legs of the walked polyline (closed for "loop"); the phase `_u` runs over
        [0, period): one lap for "loop", there and back for "bounce"."""
        pts = [self._route[0]]
        for p in self._route[1:]:
            if p != pts[-1]:
                pts.append(p)
        if self._mode == "loop" and len(pts) > 1 and pts[-1] != pts[0]:
            pts.append(pts[0])
        self._xs = [p[0] for p in pts]
        self._ys = [p[1] for p in pts]
        self._units = []
        self._arc = [0.0]
        for (x0, y0), (x1, y1) in zip(pts, pts[1:], strict=False):
            d = math.hypot(x1 - x0, y1 - y0)
            self._units.append(((x1 - x0) / d, (y1 - y0) / d))
            self._arc.append(self._arc[-1] + d)
        self._length = self._arc[-1]
        laps = {"loop": 1.0, "bounce": 2.0}.get(self._mode, 0.0)
        self._period = laps * self._length

    # -- read-only description ----------------------------------------------------------

    @property
    def name(self) -> str:
        return self._name

    @property
    def route(self) -> tuple[Point, ...]:
        return self._route

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def held(self) -> bool:
        return self._held

    def conservative_radius(self, horizon: float) -> float:
        """Radius of the disc this person may reach within `horizon` seconds at their
        current velocity: radius + |v| * horizon (the paper's conservative model)."""
        return self.radius + math.hypot(*self.velocity) * max(horizon, 0.0)

    def set_phase(self, fraction: float) -> None:
        """Start a route walker `fraction` (0..1) of the way round its walk (seeded variety)."""
        if self._period > 0 and not self._held:
            self._detour = None
            self._u = (fraction % 1.0) * self._period
            self._place()

    def turn_back(self) -> None:
        """Walk the other way: a person who finds the way blocked gives up and turns round."""
        if self._mode == "bounce" and self._period > 0:
            self._detour = None
            self._u = (self._period - self._u) % self._period
            self._place()
        elif self._mode == "loop" and self._period > 0:
            self._detour = None
            self._sense = -self._sense
            self._place()
        elif self._mode == "random":
            self._heading = (-self._heading[0], -self._heading[1])

    def place_at(self, x: float, y: float, vx: float, vy: float) -> None:
        """Set position and velocity as a crowd model computed them (no route bookkeeping)."""
        self.position = (float(x), float(y))
        self.velocity = (float(vx), float(vy))

    def walk_target(self, arrive: float) -> Point | None:
        """The point a person steering by themself heads for: the next point of the walk
        ("loop" cycles, "bounce" turns at the ends; a random walker's heading a step ahead),
        None when standing. Passed within `arrive` (m), it moves on to the next."""
        if self._held or self._mode == "manual" or self._period == 0 and self._mode != "random":
            return None
        x, y = self.position
        if self._mode == "random":
            return (x + self._heading[0], y + self._heading[1])
        if self._detour is not None:
            tx, ty, u = self._detour
            if math.hypot(tx - x, ty - y) > arrive:
                return (tx, ty)
            self._detour = None
            self._u = u
            self._target = None
        n = len(self._xs)
        if self._target is None:
            self._target = self._next_index()
        tx, ty = self._xs[self._target], self._ys[self._target]
        if math.hypot(tx - x, ty - y) <= arrive:
            self._target, self._step_sign = self._advance_index(self._target, self._step_sign, n)
            tx, ty = self._xs[self._target], self._ys[self._target]
        return (tx, ty)

    def _next_index(self) -> int:
        """The route point ahead of the current phase (the end of the leg being walked)."""
        u = self._u
        forward = u <= self._length
        a = u if forward else self._period - u
        i = min(bisect_right(self._arc, a) - 1, len(self._units) - 1)
        if self._mode == "loop":
            self._step_sign = 1 if self._sense > 0 else -1
            return (i + 1) % (len(self._xs) - 1) if self._sense > 0 else i
        self._step_sign = 1 if forward else -1
        return i + 1 if forward else i

    def _advance_index(self, i: int, sign: int, n: int) -> tuple[int, int]:
        if self._mode == "loop":  # the last point repeats the first
            return (i + sign) % (n - 1), sign
        if not 0 <= i + sign < n:
            sign = -sign
        return i + sign, sign

    def bumped(self) -> None:
        """The guard cut this step short at a wall: a random walker turns away next step."""
        if self._mode == "random":
            self._turn_in = 0.0

    def wander_heading(self, dt: float, rng: np.random.Generator) -> None:
        """Advance a random walker's heading clock (draws a new heading when due)."""
        self._turn_in -= dt
        if self._turn_in <= 0.0:
            self._new_heading(rng)

    # -- user interaction -----------------------------------------------------------------

    def move(self, x: float, y: float) -> None:
        """Teleport to (x, y); a route walker then heads back to the nearest route point."""
        self.position = (float(x), float(y))
        self._anchor = self.position
        self.velocity = (0.0, 0.0)
        self._detour = self._rejoin() if self._period > 0 and not self._held else None
        self._target = None

    def hold(self) -> None:
        """Pick the person up: they stop walking and follow `set_position` until `release`."""
        self._held = True
        self._anchor = self.position
        self.velocity = (0.0, 0.0)

    def set_position(self, x: float, y: float) -> None:
        """A drag update while held (the velocity is estimated at the next `step`); a
        teleport (`move`) otherwise."""
        if self._held:
            self.position = (float(x), float(y))
        else:
            self.move(x, y)

    def release(self) -> None:
        """Put the person down where they are; they resume their mode from there."""
        self._held = False
        self.move(*self.position)

    def _rejoin(self) -> tuple[float, float, float]:
        """The nearest point of the route and its phase, keeping a bouncer's direction."""
        x, y = self.position
        x0, y0 = np.array(self._xs[:-1]), np.array(self._ys[:-1])
        ex, ey = np.array(self._units).T
        t = np.clip((x - x0) * ex + (y - y0) * ey, 0.0, np.diff(self._arc))
        qx, qy = x0 + t * ex, y0 + t * ey
        i = int(np.argmin((qx - x) ** 2 + (qy - y) ** 2))
        a = self._arc[i] + float(t[i])
        backward = self._mode == "bounce" and self._u > self._length
        return (float(qx[i]), float(qy[i]), 2 * self._length - a if backward else a)

    # -- motion ---------------------------------------------------------------------------

    def step(self, dt: float, rng: np.random.Generator, is_free: FreeTest = _always_free) -> None:
        """Advance by `dt` seconds. `is_free` keeps a random walker out of walls; route
        walkers trust their route."""
        if self._held:
            x, y = self.position
            ax, ay = self._anchor
            beta = -math.expm1(-dt / self._drag_smoothing)
            vx, vy = self.velocity
            self.velocity = (
                vx + beta * ((x - ax) / dt - vx),
                vy + beta * ((y - ay) / dt - vy),
            )
            self._anchor = self.position
        elif self._mode == "random":
            self._wander(dt, rng, is_free)
        elif self._period > 0:
            travel = self.speed * dt
            if self._detour is not None:
                travel = self._walk_detour(travel)
            if self._detour is None:
                self._u = (self._u + self._sense * travel) % self._period
                self._place()
        else:
            self.velocity = (0.0, 0.0)

    def _walk_detour(self, travel: float) -> float:
        """Walk towards the rejoin point; the travel left over once it is reached."""
        assert self._detour is not None
        tx, ty, u = self._detour
        x, y = self.position
        gap = math.hypot(tx - x, ty - y)
        if travel < gap:
            ux, uy = (tx - x) / gap, (ty - y) / gap
            self.position = (x + travel * ux, y + travel * uy)
            self.velocity = (self.speed * ux, self.speed * uy)
            return 0.0
        self._detour = None
        self._u = u
        return travel - gap

    def _place(self) -> None:
        """Position and velocity from the phase `_u` (a bouncer walks back in its second half)."""
        u = self._u
        length = self._length
        forward = u <= length
        a = u if forward else self._period - u
        nseg = len(self._units)
        if forward:
            i = min(bisect_right(self._arc, a) - 1, nseg - 1)
        else:
            i = max(bisect_left(self._arc, a) - 1, 0)
        ux, uy = self._units[i]
        off = a - self._arc[i]
        self.position = (self._xs[i] + off * ux, self._ys[i] + off * uy)
        v = self._sense * (self.speed if forward else -self.speed)
        self.velocity = (v * ux, v * uy)

    def _wander(self, dt: float, rng: np.random.Generator, is_free: FreeTest) -> None:
        """One random-walk step; a blocked next position makes the walker pick a new
        heading, and stand still for the step when none of `_HEADING_TRIES` works."""
        self._turn_in -= dt
        if self._turn_in <= 0.0:
            self._new_heading(rng)
        x, y = self.position
        travel = self.speed * dt
        hx, hy = self._heading
        nx, ny = x + travel * hx, y + travel * hy
        if not is_free(nx, ny):
            for _ in range(_HEADING_TRIES):
                self._new_heading(rng)
                hx, hy = self._heading
                nx, ny = x + travel * hx, y + travel * hy
                if is_free(nx, ny):
                    break
            else:
                self.velocity = (0.0, 0.0)
                return
        self.position = (nx, ny)
        self.velocity = (self.speed * hx, self.speed * hy)

    def _new_heading(self, rng: np.random.Generator) -> None:
        heading = rng.uniform(0.0, math.tau)
        self._heading = (math.cos(heading), math.sin(heading))
        self._turn_in = rng.uniform(*self._turn_interval)


class PedestrianCrowd:
    """All pedestrians of a ward, addressed by name and stepped together in insertion order.

    One `rng` drives every random walker, so a crowd built from the same specs and seed
    replays the same walk. `is_free` (public, replace it when the map changes) keeps random
    walkers in free space; `guard` (if given) keeps every body out of the walls; `model`
    is the crowd model ("oblivious" or "social").
    """

    def __init__(
        self,
        rng: np.random.Generator,
        is_free: FreeTest | None = None,
        *,
        model: CrowdModel = "oblivious",
        guard: WallGuard | None = None,
        social: SocialForceParams | None = None,
    ) -> None:
        self._rng = rng
        self.is_free: FreeTest = is_free or _always_free
        self.model: CrowdModel = model
        self.guard = guard
        self.social = social or SocialForceParams()
        self._agents: dict[str, PedestrianAgent] = {}

    @classmethod
    def from_specs(
        cls,
        specs: Iterable[Pedestrian],
        rng: np.random.Generator,
        is_free: FreeTest | None = None,
        *,
        model: CrowdModel = "oblivious",
        guard: WallGuard | None = None,
    ) -> PedestrianCrowd:
        crowd = cls(rng, is_free, model=model, guard=guard)
        for spec in specs:
            crowd.add(spec)
        return crowd

    def add(self, person: Pedestrian | PedestrianAgent) -> PedestrianAgent:
        """Add a person from a spec (or a ready agent); names must be unique."""
        agent = person if isinstance(person, PedestrianAgent) else PedestrianAgent.from_spec(person)
        if agent.name in self._agents:
            raise ValueError(f"a pedestrian named {agent.name!r} already exists")
        self._agents[agent.name] = agent
        return agent

    def remove(self, name: str) -> None:
        del self._agents[self[name].name]

    def move(self, name: str, x: float, y: float) -> None:
        """Teleport (an edit): the guard stops the person at a wall on the straight way."""
        agent = self[name]
        x, y = self._guarded(agent, (x, y))
        agent.move(x, y)

    def hold(self, name: str) -> None:
        self[name].hold()

    def set_position(self, name: str, x: float, y: float) -> None:
        """A drag: the person follows it through free space only (stops at a wall)."""
        agent = self[name]
        x, y = self._guarded(agent, (x, y))
        agent.set_position(x, y)

    def release(self, name: str) -> None:
        self[name].release()

    def _guarded(self, agent: PedestrianAgent, target: Point) -> Point:
        if self.guard is None:
            return target
        return self.guard.clamp(agent.position, target, agent.radius)

    def step(self, dt: float, agv: tuple[float, float, float, float, float] | None = None) -> None:
        """Advance everyone by `dt`; `agv` = (x, y, vx, vy, radius) for the social model."""
        rng, is_free = self._rng, self.is_free
        agents = list(self._agents.values())
        before = [a.position for a in agents]
        if self.model == "social":
            self._social_step(agents, dt, agv)
        else:
            for agent in agents:
                agent.step(dt, rng, is_free)
        if self.guard is None or not agents:
            return
        start = np.array(before, dtype=np.float64)
        gaps = self.guard.field.surface_distance(start[:, 0], start[:, 1]).tolist()
        for agent, old, gap in zip(agents, before, gaps, strict=True):
            if agent.position != old:
                x, y = self.guard.clamp(old, agent.position, agent.radius, gap)
                if (x, y) != agent.position:
                    vx, vy = (x - old[0]) / dt, (y - old[1]) / dt
                    if agent.held:
                        agent.set_position(x, y)
                    else:
                        agent.place_at(x, y, vx, vy)
                        agent.bumped()

    def _social_step(
        self,
        agents: list[PedestrianAgent],
        dt: float,
        agv: tuple[float, float, float, float, float] | None,
    ) -> None:
        """One explicit Euler step of the social force model for everyone not held."""
        p = self.social
        free = [a for a in agents if not a.held]
        for agent in agents:
            if agent.held:
                agent.step(dt, self._rng, self.is_free)  # the drag velocity
        if not free:
            return
        pos = np.array([a.position for a in free], dtype=np.float64)
        vel = np.array([a.velocity for a in free], dtype=np.float64)
        desired = np.zeros_like(pos)
        v0 = np.array([a.speed for a in free])
        for i, agent in enumerate(free):
            if agent.mode == "random":
                agent.wander_heading(dt, self._rng)
            target = agent.walk_target(arrive=max(0.5, agent.radius))
            if target is None:
                continue
            d = np.subtract(target, pos[i])
            norm = float(np.hypot(*d))
            if norm > 1e-9:
                desired[i] = v0[i] * d / norm
        held = [a for a in agents if a.held]
        others_pos = [pos] + [np.array([a.position for a in held]).reshape(-1, 2)]
        others_vel = [vel] + [np.array([a.velocity for a in held]).reshape(-1, 2)]
        shift = [np.zeros(len(free)), np.zeros(len(held))]
        bodies = None
        if agv is not None:
            ax, ay, avx, avy, radius = agv
            others_pos.append(np.array([[ax, ay]]))
            others_vel.append(np.array([[avx, avy]]))
            shift.append(np.array([max(radius - p.body, 0.0)]))
            bodies = np.array([[ax, ay, radius]])
        if self.guard is not None:
            gap, point = self.guard.field.nearest_surface(pos[:, 0], pos[:, 1], cap=1.0)
        else:
            gap, point = np.full(len(free), np.inf), np.full((len(free), 2), np.nan)
        acc = social_acceleration(
            pos,
            vel,
            desired,
            np.vstack(others_pos),
            np.vstack(others_vel),
            np.concatenate(shift),
            gap,
            point,
            p,
            bodies,
        )
        vel = vel + acc * dt
        speed = np.hypot(vel[:, 0], vel[:, 1])
        cap = p.max_speed_factor * v0
        over = speed > cap
        vel[over] *= (cap[over] / speed[over])[:, None]
        pos = pos + vel * dt
        for i, agent in enumerate(free):
            agent.place_at(pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._agents)

    def positions(self) -> NDArray[np.float64]:
        """`(N, 2)` positions [x, y] in insertion order."""
        return np.array([a.position for a in self._agents.values()], dtype=np.float64).reshape(
            -1, 2
        )

    def velocities(self) -> NDArray[np.float64]:
        """`(N, 2)` velocities [vx, vy] in insertion order."""
        return np.array([a.velocity for a in self._agents.values()], dtype=np.float64).reshape(
            -1, 2
        )

    def radii(self) -> NDArray[np.float64]:
        return np.array([a.radius for a in self._agents.values()], dtype=np.float64)

    def envelopes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Where each person may be `t` seconds from now, for the AGV's protective field: a
        disc around position + drift * t whose radius grows by spread * t (m/s). Returns
        `(drift (N, 2), spread (N,))`.

        People who ignore the AGV (oblivious walkers) may turn at any moment, as a route's
        end or corner turns them, so no velocity foretells them: no drift, spread at their
        top speed (any heading, as ISO/TS 15066's speed and separation monitoring assumes).
        People who steer by the social force turn away from the AGV: their velocity, the
        disc widening at `SOCIAL_SPREAD` times their speed for the turns it misses. Someone
        standing in "manual" mode stands; a held person is predicted as they are dragged.
        """
        drift = self.velocities()
        spread = np.empty(len(self._agents))
        for i, a in enumerate(self._agents.values()):
            speed = math.hypot(*a.velocity)
            if a.held or self.model == "social":
                spread[i] = SOCIAL_SPREAD * speed
            elif a.mode == "manual":
                spread[i] = 0.0
            else:
                drift[i] = 0.0
                spread[i] = max(speed, a.speed)
        return drift, spread

    def conservative_radii(self, horizon: float) -> NDArray[np.float64]:
        """Each person's `conservative_radius(horizon)`, in insertion order."""
        return self.radii() + np.hypot(*self.velocities().T) * max(horizon, 0.0)

    def __getitem__(self, name: str) -> PedestrianAgent:
        try:
            return self._agents[name]
        except KeyError:
            raise KeyError(f"no pedestrian named {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._agents

    def __iter__(self) -> Iterator[PedestrianAgent]:
        return iter(self._agents.values())

    def __len__(self) -> int:
        return len(self._agents)

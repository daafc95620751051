"""One deterministic simulation of the ward: the AGV drives, senses, meets people and replans.

No display code: the browser app and the CLI both drive `Simulation.step()`; what happens is
published on one event stream (`subscribe`). Edits arrive through `submit()` from any thread
and are applied between steps, so a recording of (step, batch, edit) triples replays exactly.
"""

from __future__ import annotations

import hashlib
import logging
import math
import struct
import threading
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from medagv_viz.paths import SmoothedPath, smooth_path
from medagv_viz.planning import (
    CostField,
    CostModel,
    DStarLite,
    Planner,
    PlanResult,
    make_planner,
)
from medagv_viz.simulation._agv import AgvState, PathFollower
from medagv_viz.simulation._edits import (
    AddObstacle,
    AddPedestrian,
    Edit,
    EditRefused,
    MovePedestrian,
    ReleasePedestrian,
    RemoveObstacle,
    RemovePedestrian,
    SetAgvPose,
    SetGoal,
    SetPlanner,
)
from medagv_viz.simulation._events import (
    Arrived,
    Collision,
    Discovered,
    EditApplied,
    EStop,
    Event,
    EventStream,
    MissionDone,
    NoPath,
    PathFound,
    Refused,
    Replanned,
    Resumed,
    Subscriber,
    Subscription,
)
from medagv_viz.simulation._obstacles import Obstacles
from medagv_viz.simulation._pedestrians import PedestrianAgent, PedestrianCrowd, WallGuard
from medagv_viz.simulation._safety import Safety, trial_step
from medagv_viz.ward import (
    CROWD_MODELS,
    PRESETS,
    SMOOTHINGS,
    Circle,
    CrowdModel,
    Pedestrian,
    PlannerDefaults,
    Preset,
    Smoothing,
    Stop,
    Ward,
)

log = logging.getLogger("medagv_viz.simulation")

MAX_WEIGHT = 1e6  # a cost weight beyond this is a typo; it also keeps keys far from overflow
# With `focused_repairs`, D* Lite prepares its repairs (the band potential, 40-180 ms on
# hospital_ward) on a thread after a plan for a new goal and again every BAND_EVERY_S while
# driving (the band focuses on the path and the robot's place when it was made); each is put
# in use BAND_DELAY_S of sim time later (a new goal's first one also at the next batch of
# edits if that comes first, so that a paused app gets it): fixed points of the run, so
# replays repeat them.
BAND_DELAY_S = 0.5
BAND_EVERY_S = 2.0
# The band's margin (m): repairs whose path gets at most this much dearer stay focused. The
# planner's default 2.5 m left clicks 2-8 m ahead on hospital_ward expanding up to 48k states
# (~25 ms); 3.5 m: 207k -> 131k states over 20 clicks, the largest 48k -> 26k (4 m and 5 m
# changed nothing more), for 46 -> 89 ms of the band's thread per band.
BAND_MARGIN_M = 3.5

AgvMode = Literal["driving", "dwelling", "waiting", "e-stop", "done"]


@dataclass(frozen=True)
class SimConfig:
    """How the world is simulated; everything that makes a run reproducible besides edits."""

    seed: int = 0
    dt: float = 0.05
    preset: Preset = "improved"
    planner: PlannerDefaults | None = None
    smoothing: Smoothing = "chord"
    pedestrian_horizon: float = 0.3
    stop_margin: float = 0.15
    resume_after: float = 0.5
    creep_after: float = 2.0
    creep_speed: float = 0.15
    pedestrians: CrowdModel | None = None  # the crowd model; None: the ward's [crowd] model
    retry_every: float = 1.0
    dynamic_count: int | None = None
    start: tuple[float, float] | None = None  # instead of the map's start place
    goal: tuple[float, float] | None = None  # instead of the map's mission: drive here
    focused_repairs: bool = False  # D* Lite's band potential, kept fresh (the live app's)

    def __post_init__(self) -> None:
        """Refuse what would make the run meaningless or crash it later (a config read back
        from a session log can hold anything)."""
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ValueError(f"seed: expected a whole number in 0..2^63-1, got {seed!r}")
        for name, high in (("dt", 1.0), ("pedestrian_horizon", 60.0), ("creep_speed", 10.0)):
            value = getattr(self, name)
            if not _is_number(value) or not 0 < value <= high:
                raise ValueError(f"{name}: expected a number in (0, {high:g}], got {value!r}")
        for name in ("stop_margin", "resume_after", "creep_after", "retry_every"):
            value = getattr(self, name)
            if not _is_number(value) or not 0 <= value <= 3600:
                raise ValueError(f"{name}: expected a number in [0, 3600], got {value!r}")
        if self.preset not in PRESETS:
            raise ValueError(f"preset: expected one of {', '.join(PRESETS)}, got {self.preset!r}")
        if self.smoothing not in SMOOTHINGS:
            raise ValueError(
                f"smoothing: expected one of {', '.join(SMOOTHINGS)}, got {self.smoothing!r}"
            )
        if self.pedestrians is not None and self.pedestrians not in CROWD_MODELS:
            raise ValueError(
                f"pedestrians: expected one of {', '.join(CROWD_MODELS)}, got {self.pedestrians!r}"
            )
        if self.planner is not None and not isinstance(self.planner, PlannerDefaults):
            raise ValueError(f"planner: expected planner settings, got {self.planner!r}")
        if not isinstance(self.focused_repairs, bool):
            got = self.focused_repairs
            raise ValueError(f"focused_repairs: expected true or false, got {got!r}")
        count = self.dynamic_count
        if count is not None and (isinstance(count, bool) or not isinstance(count, int)):
            raise ValueError(f"dynamic_count: expected a whole number or null, got {count!r}")
        if count is not None and count < 0:
            raise ValueError(f"dynamic_count: expected a number >= 0, got {count!r}")
        for name in ("start", "goal"):
            point = getattr(self, name)
            if point is None:
                continue
            if not (isinstance(point, tuple | list) and len(point) == 2):
                raise ValueError(f"{name}: expected [x, y] in metres or null, got {point!r}")
            if not all(_is_number(v) for v in point):
                raise ValueError(f"{name}: expected two finite numbers, got {point!r}")
            object.__setattr__(self, name, (float(point[0]), float(point[1])))


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Outcome:
    """What a run achieved; `trajectory_sha256` identifies the exact trajectory."""

    reached: list[dict[str, Any]]
    done: bool
    sim_time: float
    distance_m: float
    replans: int
    replan_ms_total: float
    replan_ms_max: float
    expansions: int
    collisions: int
    contacts_agv_moving: int
    contacts_person_into_stopped_agv: int
    contacts_obstacles: int
    min_clearance_obstacles_m: float
    min_separation_people_m: float
    pedestrians: CrowdModel
    e_stops: int
    no_path_waits: int
    trajectory_sha256: str

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out


PATH_TOLERANCE = 0.01  # m: how far the AGV may be put back onto a path it is refused beside

STALL_AFTER_S = 120.0  # sim seconds without headway after which `run(inf)` gives up


class Simulation:
    """The ward in motion: fixed time step, seeded, with an edit API applied between steps."""

    def __init__(
        self,
        ward: Ward,
        config: SimConfig | None = None,
        subscribers: Iterable[Subscriber] = (),
    ) -> None:
        """`subscribers` also hear what happens while the world is set up (the first plan)."""
        self.ward = ward
        self.config = config = config or SimConfig()
        self.time = 0.0
        self.steps = 0
        self.stream = EventStream()
        for subscriber in subscribers:
            self.stream.subscribe(subscriber)
        self._pending: deque[Edit] = deque()
        self._batch = 0
        self._lock = threading.Lock()  # guards the queue of pending edits
        self.lock = threading.RLock()
        """Held while the world changes (a step, a batch of edits): hold it to read the
        world from another thread, or to validate an edit against it."""
        self._rng = np.random.default_rng(config.seed)
        self._defaults = config.planner or ward.planner
        self._preset: Preset = config.preset
        self._hash = hashlib.sha256()

        agv = ward.agv
        hidden = list(ward.unknown_obstacles) + list(
            ward.dynamic_obstacles[: config.dynamic_count]
            if config.dynamic_count is not None
            else ward.dynamic_obstacles
        )
        self.model = CostModel.preset(self._preset, self._defaults, agv.radius)
        self.obstacles = Obstacles(ward, self.model, hidden)
        self.safety = Safety(ward.frame, agv, self.obstacles.truth, config.stop_margin)

        self.crowd_model: CrowdModel = config.pedestrians or ward.crowd
        self.crowd = PedestrianCrowd.from_specs(
            ward.pedestrians,
            self._rng,
            self._walkable,
            model=self.crowd_model,
            guard=WallGuard(self.obstacles.truth),
        )
        for agent in self.crowd:  # the seed decides where along their walks people start
            agent.set_phase(float(self._rng.random()))
        self._pedestrian_counter = len(ward.pedestrians)
        self.follower = PathFollower(agv)
        self.mission: list[Stop] = list(ward.mission) or [Stop("goal")]
        if config.goal is not None:
            self.mission = [Stop(f"goal@{config.goal[0]!r},{config.goal[1]!r}")]
        start = config.start if config.start is not None else self._place("start")
        self.agv = AgvState(x=start[0], y=start[1], yaw=self._initial_yaw(start))
        self._progress_anchor = start
        self._progress_at = 0.0
        self.stop_index = 0
        self.mode: AgvMode = "driving"
        self.reached: list[dict[str, Any]] = []
        self._dwell_left = 0.0
        self._clear_for = 0.0
        self._stopped_for = 0.0
        self._since_retry = 0.0
        self._could_reach = True  # whether the last `_may_reach` while waiting said so
        self._refused_for = -1.0  # s the pose check has refused the AGV's moves; < 0: not
        self._needs_replan = False
        self.goal = self._place(self.mission[0].place)
        self.goal_yaw: float | None = None  # a 2D Nav Goal's heading, faced on arrival

        self.planner: Planner = self._make_planner()
        self._band_wanted = False  # prepare D* Lite's repairs once this goal has a path
        self._band_at: float | None = None  # when the band is next begun or put in use
        self._band_first = False  # the one being prepared is the goal's first
        self._result: PlanResult | None = None  # the first plan, below, sets it
        # the flat ids of the result's cells and their 4 neighbours, as a mask over the grid
        self._near_path: tuple[PlanResult | None, NDArray[np.bool_]] = (None, np.zeros(0, bool))
        self.smoothed: SmoothedPath | None = None
        self.replan_log: list[tuple[float, float, int]] = []  # (time, ms, expansions)
        self.distance_m = 0.0
        self.trajectory: list[tuple[float, float, float]] = [(self.agv.x, self.agv.y, self.agv.yaw)]
        self.e_stops = 0
        self.no_path_waits = 0
        self._sense()
        self._plan_from_scratch("start")

    # ------------------------------------------------------------------ events and edits

    def subscribe(self, callback: Subscriber, *, past_edits: bool = False) -> Subscription:
        """Hear every later event, on the stepping thread; see `EventStream.subscribe`."""
        return self.stream.subscribe(callback, past_edits=past_edits)

    def submit(self, edit: Edit, check: bool = True) -> None:
        """Queue an edit (thread-safe); it is applied at the start of the next step.

        With `check`, raises EditRefused at once for an edit the world as it stands refuses
        (off the map, on the AGV). Either way it is judged again when applied, against the
        world it is applied to: a refusal then is a `Refused` event, never an exception.
        """
        if check:
            self.validate(edit)
        with self._lock:
            self._pending.append(edit)

    def validate(self, edit: Edit) -> None:
        """Raise EditRefused if the edit cannot be applied to the world as it stands now."""
        with self.lock:
            self._validate(edit)

    def _validate(self, edit: Edit) -> None:
        frame = self.ward.frame
        placed = AddObstacle | AddPedestrian | SetGoal | MovePedestrian | SetAgvPose
        if isinstance(edit, placed):
            x, y = edit.x, edit.y
            if not (_finite(x) and _finite(y)):
                raise EditRefused(f"({x}, {y}) is not a point: coordinates must be finite")
            if not frame.contains_point(x, y):
                raise EditRefused(
                    f"({x:.2f}, {y:.2f}) lies outside the map "
                    f"({frame.width_m:g} m x {frame.height_m:g} m)"
                )
        if isinstance(edit, AddObstacle):
            if not (_finite(edit.radius) and edit.radius > 0):
                raise EditRefused(f"obstacle radius must be a finite number > 0, got {edit.radius}")
            gap = math.hypot(edit.x - self.agv.x, edit.y - self.agv.y)
            if gap < edit.radius + self.ward.agv.radius + 0.05:
                raise EditRefused("an obstacle there would overlap the AGV")
        if isinstance(edit, RemoveObstacle) and not (
            _finite(edit.x) and _finite(edit.y) and _finite(edit.reach) and edit.reach > 0
        ):
            raise EditRefused(f"remove: ({edit.x}, {edit.y}) within {edit.reach} m is not a place")
        if isinstance(edit, AddPedestrian) and not (
            _finite(edit.radius) and 0 < edit.radius <= 5 and _finite(edit.speed)
        ):
            raise EditRefused(f"a pedestrian needs a radius in (0, 5] m, got {edit.radius}")
        if isinstance(edit, AddPedestrian | MovePedestrian):
            radius = edit.radius if isinstance(edit, AddPedestrian) else self._radius_of(edit.name)
            gap = math.hypot(edit.x - self.agv.x, edit.y - self.agv.y)
            if gap < radius + self.ward.agv.radius + 0.05:
                raise EditRefused("a pedestrian there would overlap the AGV")
            if not self.obstacles.truth.is_free(edit.x, edit.y):
                raise EditRefused(f"({edit.x:.2f}, {edit.y:.2f}) is inside a wall or obstacle")
        if isinstance(edit, SetGoal) and self.field.blocked[frame.world_to_cell(edit.x, edit.y)]:
            raise EditRefused(f"goal ({edit.x:.2f}, {edit.y:.2f}) lies inside an obstacle")
        if isinstance(edit, SetAgvPose):
            self._validate_pose(edit)
        named = MovePedestrian | ReleasePedestrian | RemovePedestrian
        if isinstance(edit, named) and edit.name not in self.crowd:
            raise EditRefused(f"no pedestrian named {edit.name!r}")
        if isinstance(edit, SetPlanner):
            self._planner_model(edit)

    def _planner_model(self, edit: SetPlanner) -> tuple[PlannerDefaults, CostModel]:
        """The defaults and cost model a planner edit asks for; EditRefused if invalid."""
        defaults = self._defaults
        if edit.weights is not None:
            weights = tuple(edit.weights)
            ok = len(weights) == 4 and all(_finite(w) and 0 <= w <= MAX_WEIGHT for w in weights)
            if not ok:
                raise EditRefused(
                    f"weights must be four finite numbers in [0, {MAX_WEIGHT:g}], got {weights}"
                )
            if not weights[0] > 0:
                raise EditRefused(f"weight a (cost so far) must be > 0, got {weights[0]:g}")
            a, b, c, d = (float(w) for w in weights)
            defaults = replace(defaults, weights=(a, b, c, d))
        if edit.threat is not None:
            defaults = replace(defaults, threat=edit.threat)
        if edit.turn is not None:
            defaults = replace(defaults, turn=edit.turn)
        try:
            model = CostModel.preset(edit.preset, defaults, self.ward.agv.radius)
        except ValueError as exc:
            raise EditRefused(str(exc)) from None
        return defaults, model

    def _validate_pose(self, edit: SetAgvPose) -> None:
        """The AGV's body at the new pose must touch no wall, obstacle or person."""
        radius = self.ward.agv.radius
        x, y = np.array([edit.x]), np.array([edit.y])
        if self.obstacles.truth.surface_distance(x, y)[0] < radius:
            raise EditRefused(
                f"the AGV at ({edit.x:.2f}, {edit.y:.2f}) would be inside a wall or obstacle"
            )
        for agent in self.crowd:
            px, py = agent.position
            if math.hypot(px - edit.x, py - edit.y) < agent.radius + radius:
                raise EditRefused(
                    f"the AGV at ({edit.x:.2f}, {edit.y:.2f}) would overlap {agent.name}"
                )

    def _radius_of(self, name: str) -> float:
        return self.crowd[name].radius if name in self.crowd else 0.3

    def _apply(self, edit: Edit) -> None:
        match edit:
            case AddObstacle(x=x, y=y, radius=radius):
                self._changed(self.obstacles.add(Circle(x, y, radius)))
            case RemoveObstacle(x=x, y=y, reach=reach):
                self._changed(self.obstacles.remove_near(x, y, reach), force=True)
            case AddPedestrian():
                self._pedestrian_counter += 1
                name = edit.name or f"visitor {self._pedestrian_counter}"
                route = ((edit.x, edit.y),)
                mode = edit.mode if edit.mode in ("manual", "random") else "manual"
                self.crowd.add(Pedestrian(name, route, edit.speed, mode, edit.radius))
            case MovePedestrian(name=name, x=x, y=y, held=held):
                agent = self.crowd[name]
                if held:
                    if not agent.held:
                        agent.hold()
                    self.crowd.set_position(name, x, y)
                else:
                    self.crowd.move(name, x, y)
            case ReleasePedestrian(name=name):
                if self.crowd[name].held:
                    self.crowd.release(name)
            case RemovePedestrian(name=name):
                self.crowd.remove(name)
                changed = self.obstacles.untrack(name)
                if changed is not None:
                    self._changed(changed, force=True)
            case SetGoal(x=x, y=y, yaw=yaw):
                self.mission = self.mission[: self.stop_index] + [Stop(f"goal@{x:.2f},{y:.2f}")]
                self.goal = (x, y)
                self.goal_yaw = yaw
                self.mode = "driving"
                self._plan_from_scratch("goal")
            case SetAgvPose(x=x, y=y, yaw=yaw):
                self._set_pose(x, y, yaw)
            case SetPlanner():
                self._switch_planner(edit)

    def _set_pose(self, x: float, y: float, yaw: float) -> None:
        """2D Pose Estimate: the AGV stands at rest at the new pose and, unless it is dwelling
        or done, replans from there (D* Lite repairs its search for the moved start)."""
        self.agv = AgvState(x=x, y=y, yaw=yaw)
        self.follower.clear()
        self._progress_anchor, self._progress_at = (x, y), self.time
        if self.mode in ("e-stop", "waiting"):
            self.mode = "driving"
            self._clear_for = self._stopped_for = 0.0
        self._needs_replan = True

    def _switch_planner(self, edit: SetPlanner) -> None:
        defaults, model = self._planner_model(edit)  # before anything changes
        self._defaults = defaults
        self._preset = edit.preset
        self.model = model
        self.obstacles.rebuild(self.model)
        self.planner = self._make_planner()
        self._plan_from_scratch("planner")

    def hide_obstacle(self, circle: Circle) -> None:
        """An obstacle that is there from now on but unknown to the planner until the AGV
        senses it: the paper's dynamic obstacles, which appear in front of the AGV."""
        self.obstacles.hide(circle)

    # ------------------------------------------------------------------ stepping

    def apply_pending(self) -> None:
        """Apply the queued edits now (and replan if they ask for it) without advancing time.

        `step()` starts with this; a paused app calls it so edits show at once. Each call is
        one batch of the current step, which the session log records, so replays repeat it.
        """
        with self._lock:
            edits = list(self._pending)
            self._pending.clear()
        if not edits:
            return
        with self.lock:
            self._tend_band(edits=True)  # the edits' repair should have it
            for edit in edits:
                try:
                    self._validate(edit)  # against the world it is applied to, now
                    self._apply(edit)
                except EditRefused as exc:
                    self._emit(Refused, edit=edit, reason=str(exc))
                    continue
                except Exception as exc:  # a bug must not take the world down with it
                    log.exception("applying %r failed", edit)
                    reason = f"internal error ({type(exc).__name__}: {exc}); see the terminal"
                    self._emit(Refused, edit=edit, reason=reason)
                    continue
                self._emit(EditApplied, edit=edit)
            if self._needs_replan and self.mode not in ("done", "dwelling"):
                self._replan("edit")
            self._batch += 1

    def refuse_pending(self, reason: str) -> None:
        """Refuse the queued edits unapplied, each as a Refused event: the world they were
        meant for is being replaced (Reset, a map switch), so none is dropped unheard."""
        with self._lock:
            edits = list(self._pending)
            self._pending.clear()
        for edit in edits:
            self._emit(Refused, edit=edit, reason=reason)

    def step(self) -> None:
        """Advance one time step; what happens is published on the event stream."""
        dt = self.config.dt
        with self.lock:
            self._tend_band(edits=False)
            self.apply_pending()
            self._step_pedestrians(dt)
            self._sense()
            if self.mode not in ("done", "dwelling") and (
                self._needs_replan or self._retry_due(dt)
            ):
                self._replan()
            self._drive(dt)
            self.time = round(self.time + dt, 9)
            self._track_progress()
            self.steps += 1
            self._batch = 0
            self._record_trajectory()

    def run(self, until: float, stop_when_done: bool = True) -> Outcome:
        """Step until `until` s (or the mission is done); with `until = inf`, also stop once
        the mission can no longer progress (see `stalled`)."""
        endless = math.isinf(until)
        while self.time < until - 1e-9 and not (stop_when_done and self.mode == "done"):
            if endless and self.stalled:
                break
            self.step()
        return self.outcome()

    @property
    def result(self) -> PlanResult:
        """The latest plan: there is one from construction on (`__init__` plans)."""
        assert self._result is not None
        return self._result

    @property
    def stalled(self) -> bool:
        """No stop reached and no 0.5 m of headway for `STALL_AFTER_S` of sim time: the
        mission cannot progress (a goal walled in, an AGV that cannot reach its goal)."""
        return self.mode != "done" and self.time - self._progress_at >= STALL_AFTER_S

    def _track_progress(self) -> None:
        ax, ay = self._progress_anchor
        if self.mode == "dwelling" or math.hypot(self.agv.x - ax, self.agv.y - ay) >= 0.5:
            self._progress_anchor = (self.agv.x, self.agv.y)
            self._progress_at = self.time

    def outcome(self) -> Outcome:
        ms = [m for _, m, _ in self.replan_log]
        return Outcome(
            reached=list(self.reached),
            done=self.mode == "done",
            sim_time=self.time,
            distance_m=self.distance_m,
            replans=len(ms),
            replan_ms_total=float(sum(ms)),
            replan_ms_max=float(max(ms, default=0.0)),
            expansions=sum(e for _, _, e in self.replan_log),
            collisions=self.safety.collisions,
            contacts_agv_moving=self.safety.contacts_agv_moving,
            contacts_person_into_stopped_agv=self.safety.contacts_person_into_stopped_agv,
            contacts_obstacles=self.safety.contacts_obstacles,
            min_clearance_obstacles_m=self.safety.min_sep_obstacles,
            min_separation_people_m=self.safety.min_sep_people,
            pedestrians=self.crowd_model,
            e_stops=self.e_stops,
            no_path_waits=self.no_path_waits,
            trajectory_sha256=self._hash.hexdigest(),
        )

    # ------------------------------------------------------------------ internals

    def _emit(self, kind: Callable[..., Event], **data: Any) -> None:
        self.stream.publish(kind(step=self.steps, batch=self._batch, time=self.time, **data))

    def _place(self, name: str) -> tuple[float, float]:
        if name.startswith("goal@"):
            x, y = name[5:].split(",")
            return (float(x), float(y))
        try:
            return self.ward.places[name]
        except KeyError:
            raise EditRefused(
                f"{self.ward.name}: the mission names place {name!r}, which the map lacks"
            ) from None

    def _initial_yaw(self, start: tuple[float, float]) -> float:
        target = self._place(self.mission[0].place)
        return math.atan2(target[1] - start[1], target[0] - start[0])

    def _walkable(self, x: float, y: float) -> bool:
        return self.obstacles.truth.is_free(x, y)

    def _make_planner(self) -> Planner:
        return make_planner(self.field, incremental=self._preset != "astar")

    def _agv_cell(self) -> tuple[int, int]:
        frame = self.ward.frame
        row, col = frame.world_to_cell(self.agv.x, self.agv.y)
        return (min(max(row, 0), frame.rows - 1), min(max(col, 0), frame.cols - 1))

    def _changed(self, cells: NDArray[np.int64], force: bool = False) -> None:
        if cells.size == 0:
            return
        self.planner.notify_changed(cells)
        if force or self._touches_path(cells):
            self._needs_replan = True

    def _touches_path(self, cells: NDArray[np.int64]) -> bool:
        """Whether changed cells lie on, or beside, the remaining grid path.

        Without a path the AGV waits and retries on a timer instead (`retry_every`): in a
        crowd every step changes something, and a search that finds no path is the costly one.
        """
        if self._result is None or not self._result.reachable:  # None: sensing in __init__
            return False
        result = self._result
        if self._near_path[0] is not result:
            frame = self.ward.frame
            cols, size = frame.cols, frame.rows * frame.cols
            path = result.cells
            flat = path[:, 0] * cols + path[:, 1]
            near = (flat[:, None] + np.array([0, -1, 1, -cols, cols])[None, :]).ravel()
            mask = np.zeros(size, dtype=bool)
            mask[near[(near >= 0) & (near < size)]] = True
            self._near_path = (result, mask)
        return bool(self._near_path[1][cells].any())

    def _retry_due(self, dt: float) -> bool:
        if self.mode != "waiting":
            return False
        self._since_retry += dt
        reach = self._may_reach()
        opened, self._could_reach = reach and not self._could_reach, reach
        if opened or (reach and self._since_retry >= self.config.retry_every):
            self._since_retry = 0.0
            return True  # a way may have opened just now, or on the timer
        return False

    def _may_reach(self) -> bool:
        """Whether the goal's cell is 8-connected to the AGV's through free cells: planning
        moves never leave that set, so when it fails a search (the costly kind, which
        exhausts the map) would find no path either."""
        frame = self.ward.frame
        free = ~self.field.blocked
        start = self._agv_cell()
        free[start] = True
        labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
        goal = frame.world_to_cell(*self.goal)
        return bool(frame.contains_cell(*goal) and labels[goal] == labels[start])

    def _plan_from_scratch(self, reason: str) -> None:
        cell = self._agv_cell()
        goal = self.ward.frame.world_to_cell(*self.goal)
        self.planner.set_goal(goal)
        self.planner.move_start(cell, self.agv.yaw)
        self._needs_replan = True
        self._band_wanted = self.config.focused_repairs
        self._replan(reason)

    def _begin_band(self) -> None:
        """Start preparing D* Lite's focused repairs (`DStarLite.begin_prepare`, on a thread)
        from where the AGV is now."""
        self._band_first = self._band_wanted
        self._band_wanted = False
        planner = self.planner
        begun = isinstance(planner, DStarLite) and planner.begin_prepare(
            BAND_MARGIN_M, base=self.obstacles.without_transient()
        )
        self._band_at = self.time + (BAND_DELAY_S if begun else BAND_EVERY_S)

    def _tend_band(self, edits: bool) -> None:
        """Put the band being prepared in use when it is due, or when `edits` come for a
        goal's first (waiting for its thread if need be), and begin the next one when that is
        due, while driving."""
        planner = self.planner
        if self._band_at is None or not isinstance(planner, DStarLite):
            return
        if not (edits and self._band_first) and self.time < self._band_at - 1e-9:
            return
        if planner.preparing:
            planner.finish_prepare()
            self._band_first = False
            self._band_at = self.time + BAND_EVERY_S - BAND_DELAY_S
        elif not edits and self.mode == "driving":
            self._begin_band()

    def _replan(self, reason: str = "change") -> None:
        self._needs_replan = False
        self.planner.move_start(self._agv_cell(), self.agv.yaw)
        result = self.planner.replan()
        self._result = result
        self.replan_log.append((self.time, result.plan_ms, result.expanded))
        if self._band_wanted and result.reachable:
            self._begin_band()
        if not result.reachable:
            if self.mode != "waiting":
                self.no_path_waits += 1
                self._emit(NoPath, reason=reason)
            self.mode = "waiting"
            self.smoothed = None
            self.follower.clear()
        else:
            points = result.points.copy()
            points[0] = (self.agv.x, self.agv.y)
            if self.config.smoothing == "none":
                self.smoothed = None
                self.follower.set_path(points)
            else:
                self.smoothed = smooth_path(
                    points, self.field, method=self.config.smoothing, start_heading=self.agv.yaw
                )
                self.follower.set_path(self.smoothed.xy)
            if self.mode == "waiting":
                self._emit(PathFound)
                self.mode = "driving"
        self._emit(Replanned, reason=reason, result=result, smoothed=self.smoothed, goal=self.goal)

    def _step_pedestrians(self, dt: float) -> None:
        """Walk everyone by the run's crowd model; the social one sees the AGV."""
        a = self.agv
        v = (a.speed * math.cos(a.yaw), a.speed * math.sin(a.yaw))
        self.crowd.step(dt, agv=(a.x, a.y, v[0], v[1], self.ward.agv.radius))

    def _sense(self) -> None:
        """Reveal hidden obstacles in range; track pedestrians in range as conservative circles."""
        ax, ay, rng = self.agv.x, self.agv.y, self.ward.agv.sensor_range
        obstacles = self.obstacles
        for circle in list(obstacles.hidden):
            if math.hypot(circle.x - ax, circle.y - ay) - circle.radius <= rng:
                changed = obstacles.reveal(circle)
                self._emit(Discovered, circle=circle)
                self._changed(changed, force=True)
        horizon = self.config.pedestrian_horizon
        seen = set()
        for agent in self.crowd:
            x, y = agent.position
            if math.hypot(x - ax, y - ay) - agent.radius > rng:
                continue
            radius = self._conservative(agent, horizon)
            if radius <= 0.0:
                continue  # too close to show without covering the AGV: the field keeps it
            seen.add(agent.name)
            moved = obstacles.track(agent.name, Circle(x, y, radius))
            if moved is not None:
                self._changed(moved)
        for name in [n for n in obstacles.tracked_names() if n not in seen]:
            gone = obstacles.untrack(name)
            assert gone is not None
            self._changed(gone, force=True)

    def _conservative(self, agent: PedestrianAgent, horizon: float) -> float:
        """The disc the person may reach within the horizon, but never over the AGV itself.

        It is at least the person plus the e-stop margin, so that planned paths keep clear of
        the zone in which the AGV would stop for them. Near the AGV it shrinks to stop short
        of it (<= 0: someone too close to show without blocking the AGV's own cell, whom the
        planner then ignores: a way out must not be refused because of them).
        """
        floor = agent.radius + self.config.stop_margin + self.ward.frame.resolution
        radius = max(agent.conservative_radius(horizon), floor)
        x, y = agent.position
        gap = math.hypot(x - self.agv.x, y - self.agv.y) - self.ward.agv.radius
        return min(radius, gap - self.ward.frame.resolution)

    def _drive(self, dt: float) -> None:
        """One step of the AGV: the motion the follower intends, if the protective field
        allows it (`Safety.braking_is_safe`), else a braking step (an e-stop); after
        `creep_after` s stopped it may creep at `creep_speed` where that is safe."""
        spec = self.ward.agv
        if self.mode == "done":
            return
        if self.mode == "dwelling":
            self._dwell_left -= dt
            if self._dwell_left <= 1e-9:
                self._next_stop()
            return
        agv, safety = self.agv, self.safety
        limit = 0.0 if self.mode == "waiting" else None
        new, trial = trial_step(self.follower, agv, dt, limit)
        safe = safety.braking_is_safe(agv, new, trial, self.crowd, dt)
        if self.mode == "e-stop":
            self._stopped_for += dt
            if safe:
                self._clear_for += dt
                if self._clear_for >= self.config.resume_after:
                    self.mode = "driving"
                    self._emit(Resumed)
            else:
                self._clear_for = 0.0
            if self.mode == "e-stop":
                creep = (
                    self.config.creep_speed if self._stopped_for >= self.config.creep_after else 0.0
                )
                new, trial = trial_step(self.follower, agv, dt, creep)
                if creep > 0 and not safety.braking_is_safe(agv, new, trial, self.crowd, dt):
                    new, trial = trial_step(self.follower, agv, dt, 0.0)
        elif not safe:
            if self.mode != "waiting":
                self.mode = "e-stop"
                self._stopped_for = 0.0
                self._clear_for = 0.0
                self.e_stops += 1
                self._emit(EStop, speed=agv.speed)
            new, trial = trial_step(self.follower, agv, dt, 0.0)
        self.follower = trial
        allowed = safety.pose_is_safe(agv, new.x, new.y, self.crowd)
        if not allowed:
            snap = trial.onto_path(agv, new, PATH_TOLERANCE)  # the path itself clears
            if snap is not None and safety.pose_is_safe(agv, snap.x, snap.y, self.crowd):
                new, allowed = snap, True
        if allowed:
            self._refused_for = -1.0
        else:
            # Last resort (a contact now still counts as moving): stop dead and turn towards
            # the path; at once and every `retry_every` s while refused, look for a new way.
            new = trial.turn_in_place(agv, dt)
            if self._refused_for < 0.0 or self._refused_for >= self.config.retry_every:
                self._refused_for = 0.0
                self._needs_replan = True
            self._refused_for += dt
        moving = agv.speed > 0.0 or (new.x, new.y) != (agv.x, agv.y)
        self.distance_m += math.hypot(new.x - agv.x, new.y - agv.y)
        self.agv = new
        if safety.measure(self.agv, moving, self.crowd):
            self._emit(Collision, x=self.agv.x, y=self.agv.y)
        if self.mode == "driving" and self.follower.done:
            # The path ends at the centre of the goal's cell, which lies up to half a cell
            # diagonal from a goal that is not itself a cell centre.
            reach = max(0.2, spec.radius) + self.ward.frame.resolution * math.sqrt(0.5)
            gx, gy = self.goal
            if math.hypot(self.agv.x - gx, self.agv.y - gy) <= reach and self._face_goal(dt):
                self._arrive()

    def _face_goal(self, dt: float) -> bool:
        """Turn in place (at the AGV's yaw-rate limit) toward a 2D Nav Goal's heading;
        True once facing it, or at once for a goal without one."""
        if self.goal_yaw is None:
            return True
        error = (self.goal_yaw - self.agv.yaw + math.pi) % (2 * math.pi) - math.pi
        turn = math.copysign(min(abs(error), self.ward.agv.max_yaw_rate * dt), error)
        if abs(error) > 1e-6:
            self.agv = replace(self.agv, yaw=self.agv.yaw + turn, speed=0.0, yaw_rate=turn / dt)
        return abs(error - turn) <= 1e-6

    def _arrive(self) -> None:
        stop = self.mission[self.stop_index]
        self.reached.append({"place": stop.place, "time": self.time})
        self._emit(Arrived, place=stop.place)
        self.agv = replace(self.agv, speed=0.0, yaw_rate=0.0)
        self.follower.clear()
        self._dwell_left = stop.dwell
        self.mode = "dwelling"
        if stop.dwell <= 0:
            self._next_stop()

    def _next_stop(self) -> None:
        self.stop_index += 1
        if self.stop_index >= len(self.mission):
            self.mode = "done"
            self._emit(MissionDone)
            return
        self.goal = self._place(self.mission[self.stop_index].place)
        self.goal_yaw = None
        self.mode = "driving"
        self._plan_from_scratch("next-stop")

    def _record_trajectory(self) -> None:
        a = self.agv
        self.trajectory.append((a.x, a.y, a.yaw))
        self._hash.update(
            struct.pack("<4q", *(round(v * 1e6) for v in (self.time, a.x, a.y, a.yaw)))
        )

    # ------------------------------------------------------------------ views

    @property
    def field(self) -> CostField:
        """The planner's map (replaced when the planner preset changes)."""
        return self.obstacles.field

    @property
    def truth(self) -> CostField:
        """The physical world: every real obstacle, no inflation."""
        return self.obstacles.truth

    @property
    def discovered(self) -> list[Circle]:
        return self.obstacles.discovered

    @property
    def user_obstacles(self) -> dict[int, Circle]:
        return self.obstacles.user_obstacles

    @property
    def collisions(self) -> int:
        return self.safety.collisions

    @property
    def min_sep_people(self) -> float:
        return self.safety.min_sep_people

    @property
    def min_sep_obstacles(self) -> float:
        return self.safety.min_sep_obstacles

    def tracked_radii(self) -> dict[str, float]:
        """Radius of each sensed pedestrian's conservative circle in the planner's map."""
        return self.obstacles.tracked_radii()

    def removable_obstacles(self) -> list[Circle]:
        return self.obstacles.removable()


def _finite(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)

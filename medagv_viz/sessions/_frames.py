"""A session log re-run as a sequence of frames: what every exporter draws or writes per step.

The exporters (MCAP, ROS 2 bag, video) all consume `SessionRun.frames()`, so they show the same
run, and the run is the one `replay` checks: the same `trajectory_sha256`. The simulation's
events reach the frames through `_EventTap`, the one place that knows how events are delivered.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from medagv_viz.sessions._log import Replayer, Session
from medagv_viz.simulation import (
    Event,
    Outcome,
    Replanned,
    Simulation,
    event_record,
)
from medagv_viz.ward import Circle, GridFrame, Ward

Progress = Callable[[int, int | None], None]
"""Called after each frame with (steps done, total steps or None for a cut-off log)."""

MAX_SIM_TIME = 3600.0  # a cut-off log whose AGV never finishes stops here, as `replay` does


@dataclass(frozen=True)
class Wavefront:
    """One replan's expanded cells as world points, each cell once, in the order of its first
    expansion (the heading lattice expands a cell once per arrival heading: ~8x as many);
    `raised` marks the cells whose cost rose in any of their expansions."""

    xy: NDArray[np.float64]
    raised: NDArray[np.bool_]
    reason: str


@dataclass(frozen=True)
class Plan:
    """The path the AGV follows after a replan: grid path points and the smoothed curve."""

    raw_xy: NDArray[np.float64]
    raw_yaw: NDArray[np.float64]
    smooth_xy: NDArray[np.float64]
    smooth_yaw: NDArray[np.float64]
    reachable: bool


@dataclass(frozen=True)
class Person:
    name: str
    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class Frame:
    """The world after one step (step 0 is the initial state).

    `plan` and `obstacles_changed` say what changed since the previous frame, so that writers
    send the map-sized things only when they change; `wavefronts` holds one entry per replan
    made during the step, `events` the step's events as JSON-ready dicts.
    """

    step: int
    time: float
    x: float
    y: float
    yaw: float
    speed: float
    mode: str
    goal: tuple[float, float]
    pedestrians: tuple[Person, ...]
    obstacles: dict[str, tuple[Circle, ...]]  # "static", "user", "discovered"
    obstacles_changed: bool
    plan: Plan | None
    wavefronts: tuple[Wavefront, ...]
    events: tuple[dict[str, Any], ...]
    metrics: dict[str, Any]


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _headings(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """The direction of travel at each point of a polyline (the last repeats the one before)."""
    if len(xy) < 2:
        return np.zeros(len(xy))
    d = np.diff(xy, axis=0)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return np.append(yaw, yaw[-1])


def _wavefront(
    frame: GridFrame, cells: NDArray[np.int64], raised: NDArray[np.bool_], reason: str
) -> Wavefront:
    unique, first, inverse = np.unique(cells, return_index=True, return_inverse=True)
    rose = np.zeros(len(unique), dtype=bool)
    np.logical_or.at(rose, inverse.ravel(), np.asarray(raised, dtype=bool))
    order = np.argsort(first, kind="stable")
    flat = unique[order]
    xy = frame.cells_to_world(np.column_stack((flat // frame.cols, flat % frame.cols)))
    return Wavefront(xy, rose[order], reason)


class FrameBuilder:
    """Turns a simulation's state and its event stream into `Frame`s, one per call.

    It subscribes to the simulation's events; `frame()` takes those published since the last
    call. The first frame also carries the initial plan's wavefront (made before anyone
    could subscribe).
    """

    def __init__(self, simulation: Simulation) -> None:
        self.simulation = simulation
        self.ward: Ward = simulation.ward
        self._events: list[Event] = []
        self._subscription = simulation.subscribe(self._events.append)
        self._first = True
        self._result: object = None
        self._circles: tuple[tuple[Circle, ...], ...] | None = None

    def close(self) -> None:
        self._subscription.close()

    @property
    def pending(self) -> bool:
        """Whether events arrived since the last frame."""
        return bool(self._events)

    def frame(self) -> Frame:
        sim = self.simulation
        events = list(self._events)
        self._events.clear()
        initial = sim.result.wavefront if self._first else None
        self._first = False
        return self._frame(events, initial)

    def _frame(self, events: list[Event], initial: Any) -> Frame:
        sim = self.simulation
        frame = self.ward.frame
        wavefronts = []
        if initial is not None:
            wavefronts.append((initial, "start"))
        for event in events:
            if isinstance(event, Replanned):
                wavefronts.append((event.wavefront, event.reason))
        waves = tuple(_wavefront(frame, w.cells, w.raised, reason) for w, reason in wavefronts)
        user = tuple(sim.user_obstacles.values())
        static = tuple(c for c in sim.removable_obstacles() if c not in set(user))
        circles = (static, user, tuple(sim.discovered))
        changed = circles != self._circles
        self._circles = circles
        plan = None
        result = sim.result
        if result is not self._result:
            self._result = result
            if result.reachable:
                raw = np.asarray(result.points, dtype=np.float64)
                smooth = sim.smoothed
                sxy = smooth.xy if smooth is not None else raw
                syaw = smooth.yaw if smooth is not None else _headings(raw)
                plan = Plan(raw, _headings(raw), np.asarray(sxy), np.asarray(syaw), True)
            else:
                empty = np.zeros((0, 2))
                plan = Plan(empty, np.zeros(0), empty, np.zeros(0), False)
        people = tuple(
            Person(a.name, float(a.position[0]), float(a.position[1]), float(a.radius))
            for a in sim.crowd
        )
        last = sim.replan_log[-1] if sim.replan_log else (0.0, 0.0, 0)
        metrics = {
            "time": sim.time,
            "step": sim.steps,
            "mode": sim.mode,
            "speed": sim.agv.speed,
            "distance_m": sim.distance_m,
            "replans": len(sim.replan_log),
            "last_replan_ms": last[1],
            "last_expanded": last[2],
            "path_length_m": result.length_m if result is not None and result.reachable else None,
            "e_stops": sim.e_stops,
            "collisions": sim.collisions,
            "no_path_waits": sim.no_path_waits,
            "min_separation_pedestrians_m": _finite(sim.min_sep_people),
            "min_separation_obstacles_m": _finite(sim.min_sep_obstacles),
            "stops_reached": len(sim.reached),
        }
        records = tuple(_jsonable(event_record(e)) for e in events)
        return Frame(
            step=sim.steps,
            time=sim.time,
            x=sim.agv.x,
            y=sim.agv.y,
            yaw=sim.agv.yaw,
            speed=sim.agv.speed,
            mode=sim.mode,
            goal=(float(sim.goal[0]), float(sim.goal[1])),
            pedestrians=people,
            obstacles={"static": static, "user": user, "discovered": circles[2]},
            obstacles_changed=changed,
            plan=plan,
            wavefronts=waves,
            events=records,
            metrics=metrics,
        )


class SessionRun:
    """Re-runs a session log headless and yields one `Frame` per step."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.replayer = Replayer(session)
        self.simulation: Simulation = self.replayer.simulation
        self.ward: Ward = self.simulation.ward
        self._builder = FrameBuilder(self.simulation)

    @property
    def dt(self) -> float:
        return self.session.config.dt

    @property
    def total_steps(self) -> int | None:
        return self.session.end_steps

    def outcome(self) -> Outcome:
        return self.simulation.outcome()

    def frames(self, progress: Progress | None = None) -> Iterator[Frame]:
        """The initial state, then one frame after every step until the log's end."""
        sim = self.simulation
        yield self._builder.frame()
        while not self.replayer.finished and sim.time < MAX_SIM_TIME - 1e-9:
            self.replayer.step()
            yield self._builder.frame()
            if progress is not None:
                progress(sim.steps, self.total_steps)


COLORS: dict[str, tuple[float, float, float, float]] = {
    "wall": (0.30, 0.32, 0.36, 1.0),
    "static": (0.55, 0.30, 0.75, 1.0),  # the paper's purple static circles
    "user": (0.90, 0.45, 0.10, 1.0),
    "discovered": (0.12, 0.12, 0.12, 1.0),  # the paper's black dynamic circles
    "pedestrian": (0.20, 0.50, 0.90, 1.0),
    "agv": (0.10, 0.70, 0.40, 1.0),
    "goal": (0.90, 0.10, 0.50, 1.0),
    "raw": (0.90, 0.20, 0.20, 1.0),
    "smooth": (0.10, 0.60, 1.00, 1.0),
    "lowered": (0.20, 0.80, 0.90, 0.6),
    "raised": (1.00, 0.60, 0.10, 0.6),
}
"""RGBA (0..1) of each kind of thing, shared by every export format."""


def wall_boxes(occupied: NDArray[np.bool_]) -> list[tuple[int, int, int, int]]:
    """Occupied cells as few axis-aligned rectangles `(row0, col0, rows, cols)`.

    Runs along each row are merged with the identical run of the rows below, so a wall of
    any thickness is one box: a scene of hundreds of boxes, not tens of thousands of cells.
    """
    open_boxes: dict[tuple[int, int], list[int]] = {}  # (col0, col1) -> [row0, rows]
    boxes: list[tuple[int, int, int, int]] = []
    for row in range(occupied.shape[0]):
        line = np.concatenate(([False], occupied[row], [False]))
        edges = np.flatnonzero(line[1:] != line[:-1])
        runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)}
        for span in [s for s in open_boxes if s not in runs]:
            row0, rows = open_boxes.pop(span)
            boxes.append((row0, span[0], rows, span[1] - span[0]))
        for span in runs:
            if span in open_boxes:
                open_boxes[span][1] += 1
            else:
                open_boxes[span] = [row, 1]
    for span, (row0, rows) in open_boxes.items():
        boxes.append((row0, span[0], rows, span[1] - span[0]))
    return sorted(boxes)

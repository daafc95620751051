"""The simulation's one event stream: every applied edit, replan, discovery, e-stop, arrival and
refusal is a frozen event stamped with its step, edit batch and sim time.

The session log, the live view, recordings and tests all subscribe to the same stream. Applied
edits are kept, so that a late subscriber (the Record button) can ask for them from step 0.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, fields
from types import TracebackType
from typing import Any, ClassVar

from medagv_viz.paths import SmoothedPath
from medagv_viz.planning import PlanResult, Wavefront
from medagv_viz.simulation._edits import Edit, edit_to_dict
from medagv_viz.ward import Circle


@dataclass(frozen=True)
class Stamp:
    """When an event happened: the step it belongs to, the edit batch within that step (the
    number of edit batches applied in the step before it) and the sim time (s)."""

    kind: ClassVar[str] = "event"  # the name in JSON records (exports, logs)

    step: int
    batch: int
    time: float


@dataclass(frozen=True)
class EditApplied(Stamp):
    """An edit took effect; the session log records exactly these."""

    kind: ClassVar[str] = "edit"

    edit: Edit


@dataclass(frozen=True)
class Refused(Stamp):
    """A queued edit could not be applied to the world as it stood."""

    kind: ClassVar[str] = "refused"

    edit: Edit
    reason: str


@dataclass(frozen=True)
class Replanned(Stamp):
    """The planner answered; `smoothed` is the path the AGV now follows (None without one)."""

    kind: ClassVar[str] = "replan"

    reason: str
    result: PlanResult
    smoothed: SmoothedPath | None
    goal: tuple[float, float]

    @property
    def ms(self) -> float:
        return self.result.plan_ms

    @property
    def expanded(self) -> int:
        return self.result.expanded

    @property
    def reachable(self) -> bool:
        return self.result.reachable

    @property
    def wavefront(self) -> Wavefront:
        return self.result.wavefront


@dataclass(frozen=True)
class NoPath(Stamp):
    """The goal became unreachable: the AGV waits and retries."""

    kind: ClassVar[str] = "no-path"

    reason: str


@dataclass(frozen=True)
class PathFound(Stamp):
    """A waiting AGV has a path again and drives on."""

    kind: ClassVar[str] = "path-found"


@dataclass(frozen=True)
class Discovered(Stamp):
    """The sensor revealed an obstacle the map did not show."""

    kind: ClassVar[str] = "discovered"

    circle: Circle


@dataclass(frozen=True)
class EStop(Stamp):
    """Someone is within the stop distance: the AGV brakes from `speed` (m/s)."""

    kind: ClassVar[str] = "e-stop"

    speed: float


@dataclass(frozen=True)
class Resumed(Stamp):
    """The stop zone stayed clear long enough: the AGV drives on after an e-stop."""

    kind: ClassVar[str] = "resume"


@dataclass(frozen=True)
class Arrived(Stamp):
    """The AGV reached a mission stop."""

    kind: ClassVar[str] = "arrived"

    place: str


@dataclass(frozen=True)
class MissionDone(Stamp):
    """The last mission stop was reached."""

    kind: ClassVar[str] = "mission-done"


@dataclass(frozen=True)
class Collision(Stamp):
    """The AGV's body overlapped an obstacle or a person at (x, y)."""

    kind: ClassVar[str] = "collision"

    x: float
    y: float


Event = (
    EditApplied
    | Refused
    | Replanned
    | NoPath
    | PathFound
    | Discovered
    | EStop
    | Resumed
    | Arrived
    | MissionDone
    | Collision
)
Subscriber = Callable[[Event], None]


def event_record(event: Event) -> dict[str, Any]:
    """A JSON-ready record of an event: time, step, batch, kind and the event's own data
    (a replan gives its figures, not its path; edits as in the session log)."""
    match event:
        case Replanned():
            data: dict[str, Any] = {
                "reason": event.reason,
                "ms": event.ms,
                "expanded": event.expanded,
                "reachable": event.reachable,
            }
        case Discovered(circle=c):
            data = {"x": c.x, "y": c.y, "radius": c.radius}
        case _:
            stamp = {f.name for f in fields(Stamp)}
            data = {f.name: getattr(event, f.name) for f in fields(event) if f.name not in stamp}
    if "edit" in data:
        data["edit"] = edit_to_dict(data["edit"])
    return {
        "time": event.time,
        "step": event.step,
        "batch": event.batch,
        "kind": event.kind,
        "data": data,
    }


class Subscription:
    """A subscriber's handle: `close()` (or leaving a `with` block) stops the deliveries."""

    def __init__(self, stream: EventStream, callback: Subscriber) -> None:
        self._stream = stream
        self._callback: Subscriber | None = callback

    def close(self) -> None:
        if self._callback is not None:
            self._stream.unsubscribe(self._callback)
            self._callback = None

    def __enter__(self) -> Subscription:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()


class EventStream:
    """Publishes events to subscribers, in order, on the thread that steps the simulation."""

    def __init__(self) -> None:
        self._subscribers: list[Subscriber] = []
        self._edits: list[EditApplied] = []
        self._lock = threading.RLock()

    def subscribe(self, callback: Subscriber, *, past_edits: bool = False) -> Subscription:
        """Deliver every later event to `callback`; with `past_edits`, first every edit
        applied so far (what a session log needs to replay from step 0)."""
        with self._lock:
            if past_edits:
                for event in self._edits:
                    callback(event)
            self._subscribers.append(callback)
        return Subscription(self, callback)

    def unsubscribe(self, callback: Subscriber) -> None:
        with self._lock:
            self._subscribers.remove(callback)

    def publish(self, event: Event) -> None:
        with self._lock:
            if isinstance(event, EditApplied):
                self._edits.append(event)
            subscribers = list(self._subscribers)
        for callback in subscribers:
            callback(event)

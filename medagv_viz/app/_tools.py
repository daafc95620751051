"""What a click or a drag across the floor does, under each browser's own tool.

Tools only build edits and hand them to `submit`; the simulation applies them between steps.
They run on the simulation thread (the controller queues them there), so reading the world to
decide what a click hits or how far a dragged person may go never races a step.
Obstacles are remembered per browser, so that "Clear my obstacles" removes only one's own.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import viser

from medagv_viz.app._scene import WardScene
from medagv_viz.app._views import ClientViews
from medagv_viz.simulation import (
    AddObstacle,
    AddPedestrian,
    Edit,
    MovePedestrian,
    ReleasePedestrian,
    RemoveObstacle,
    RemovePedestrian,
    SetAgvPose,
    SetGoal,
    Simulation,
)
from medagv_viz.ward import Circle

POSE_TOOL = "2D Pose Estimate (drag)"
NAV_GOAL_TOOL = "2D Nav Goal (drag)"
MEASURE_TOOL = "Measure"
_MIN_HEADING_DRAG_M = 0.2  # a shorter drag is a click: it sets no heading

Submit = Callable[[Edit, viser.ClientHandle | None, bool], bool]
"""`submit(edit, client, quiet)`: hand an edit to the simulation; False if it was refused."""


class EditTools:
    """Turns clicks and floor drags into edits according to the browser's chosen tool."""

    def __init__(
        self,
        views: ClientViews,
        submit: Submit,
        simulation: Callable[[], Simulation | None],
        scene: Callable[[], WardScene],
        radius: Callable[[], float],
    ) -> None:
        self.views = views
        self._submit = submit
        self._simulation = simulation
        self._scene = scene
        self._radius = radius
        self._lock = threading.Lock()
        self._mine: dict[int, list[Circle]] = {}  # client id -> obstacles it placed
        self._last_paint: dict[int, tuple[float, float]] = {}
        self._erased: set[Circle] = set()  # removals submitted, not to be submitted twice
        self._held: dict[str, tuple[float, float]] = {}  # dragged person -> last free spot
        self._anchor: dict[int, tuple[float, float]] = {}  # where a pose/goal/measure drag began
        self._measure_from: dict[int, tuple[float, float]] = {}  # a measurement's first click

    def forget(self) -> None:
        """A new world (Reset, map switch): nobody owns an obstacle any more."""
        with self._lock:
            self._mine.clear()
            self._last_paint.clear()
            self._erased.clear()
            self._held.clear()
            self._anchor.clear()
            self._measure_from.clear()

    def owned(self, client_id: int) -> list[Circle]:
        with self._lock:
            return list(self._mine.get(client_id, ()))

    def click(self, client: viser.ClientHandle, x: float, y: float) -> None:
        tool = self.views.tool(client.client_id)
        sim = self._simulation()
        if sim is not None:
            self.views.show_readout(client.client_id, cell_readout(sim, x, y))
        if tool == MEASURE_TOOL:
            with self._lock:
                first = self._measure_from.pop(client.client_id, None)
                if first is None:
                    self._measure_from[client.client_id] = (x, y)
            self.views.show_measure(client.client_id, first or (x, y), (x, y) if first else None)
            return
        scene = self._scene()
        person = scene.pick_pedestrian(x, y, tolerance=0.3)
        if tool == "Remove pedestrian":
            sim = self._simulation()
            if person is None or sim is None or person >= len(sim.crowd.names):
                self._submit_notice(client, "No pedestrian there", "Click on a person.")
                return
            self._submit(RemovePedestrian(sim.crowd.names[person]), client, False)
            return
        if person is not None:
            return  # a click on a person is the start of a drag, not an edit
        radius = self._radius()
        if tool in ("Add obstacle", "Paint obstacles (drag)"):
            self._add_obstacle(client, x, y, radius, quiet=False)
        elif tool in ("Remove obstacle", "Erase obstacles (drag)"):
            self._submit(RemoveObstacle(x, y, reach=max(1.0, radius)), client, False)
        elif tool == "Add pedestrian":
            self._submit(AddPedestrian(x, y, mode="manual"), client, False)
        elif tool in ("Set goal", NAV_GOAL_TOOL):
            self._submit(SetGoal(x, y), client, False)
        elif tool == POSE_TOOL and sim is not None:
            self._submit(SetAgvPose(x, y, sim.agv.yaw), client, False)

    def drag(self, client: viser.ClientHandle, x: float, y: float, phase: str) -> None:
        """Paint a line of obstacles, erase the obstacles the cursor passes over, or set a pose,
        a goal or a measurement from where the drag began to where it ends. The readout
        follows the cursor while it drags (viser reports no cursor moves otherwise)."""
        tool = self.views.tool(client.client_id)
        key = client.client_id
        radius = self._radius()
        sim = self._simulation()
        if sim is not None:
            self.views.show_readout(key, cell_readout(sim, x, y))
        if tool in (POSE_TOOL, NAV_GOAL_TOOL, MEASURE_TOOL):
            self._drag_segment(client, tool, x, y, phase)
        elif tool == "Paint obstacles (drag)":
            with self._lock:
                last = self._last_paint.get(key) if phase != "start" else None
            if last is None:
                self._add_obstacle(client, x, y, radius, quiet=True)
                last = (x, y)
            else:
                # Obstacles one radius apart: a continuous wall however fast the cursor moves.
                gap = math.hypot(x - last[0], y - last[1])
                steps = int(gap / radius)
                for i in range(1, steps + 1):
                    t = i * radius / gap
                    px, py = last[0] + t * (x - last[0]), last[1] + t * (y - last[1])
                    self._add_obstacle(client, px, py, radius, quiet=True)
                    last = (px, py)
            with self._lock:
                if phase == "end":
                    self._last_paint.pop(key, None)
                else:
                    self._last_paint[key] = last
        elif tool == "Erase obstacles (drag)":
            self._erase_near(client, x, y, max(radius, 0.3))

    def _drag_segment(
        self, client: viser.ClientHandle, tool: str, x: float, y: float, phase: str
    ) -> None:
        """RViz's 2D Pose Estimate / 2D Nav Goal: the drag's start is the position, its
        direction the heading; the measure tool shows the drag's length as it goes."""
        key = client.client_id
        with self._lock:
            if phase == "start" or key not in self._anchor:
                self._anchor[key] = (x, y)
            x0, y0 = self._anchor.pop(key) if phase == "end" else self._anchor[key]
        if tool == MEASURE_TOOL:
            self.views.show_measure(key, (x0, y0), (x, y))
            return
        if phase != "end":
            return
        long = math.hypot(x - x0, y - y0) >= _MIN_HEADING_DRAG_M
        yaw = math.atan2(y - y0, x - x0) if long else None
        if tool == NAV_GOAL_TOOL:
            self._submit(SetGoal(x0, y0, yaw), client, False)
            return
        sim = self._simulation()
        if sim is not None:
            self._submit(SetAgvPose(x0, y0, sim.agv.yaw if yaw is None else yaw), client, False)

    def drag_pedestrian(self, index: int, x: float, y: float, phase: str) -> None:
        """Move a dragged person toward the cursor, but never into a wall or obstacle: the
        body stops where it would touch one, on the near side, and is released there."""
        sim = self._simulation()
        if sim is None or index >= len(sim.crowd.names):
            return
        name = sim.crowd.names[index]
        agent = sim.crowd[name]
        with self._lock:
            if phase == "start" or name not in self._held:
                self._held[name] = tuple(agent.position)  # type: ignore[assignment]
            x0, y0 = self._held[name]
        x, y = _reach_free(sim, x0, y0, x, y, agent.radius)
        if self._submit(MovePedestrian(name, x, y), None, True):
            with self._lock:
                self._held[name] = (x, y)
        if phase == "end":
            with self._lock:
                self._held.pop(name, None)
            self._submit(ReleasePedestrian(name), None, True)

    def clear_mine(self, client: viser.ClientHandle) -> None:
        """Remove the obstacles this browser placed that are still there."""
        sim = self._simulation()
        if sim is None:
            return
        present = set(sim.user_obstacles.values())
        with self._lock:
            mine = [c for c in self._mine.pop(client.client_id, []) if c in present]
        for circle in mine:
            self._submit(RemoveObstacle(circle.x, circle.y, reach=0.01), client, True)
        client.add_notification(
            "Cleared", f"Removed {len(mine)} of your obstacles.", auto_close_seconds=3.0
        )

    def _add_obstacle(
        self, client: viser.ClientHandle, x: float, y: float, radius: float, quiet: bool
    ) -> None:
        if self._submit(AddObstacle(x, y, radius), client, quiet):
            with self._lock:
                self._mine.setdefault(client.client_id, []).append(Circle(x, y, radius))

    def _erase_near(self, client: viser.ClientHandle, x: float, y: float, reach: float) -> None:
        sim = self._simulation()
        if sim is None:
            return
        present = list(sim.user_obstacles.values())
        with self._lock:
            self._erased &= set(present)  # removed ones may be placed (and erased) again
        for circle in present:
            if math.hypot(circle.x - x, circle.y - y) - circle.radius > reach:
                continue
            with self._lock:
                if circle in self._erased:
                    continue
                self._erased.add(circle)
            self._submit(RemoveObstacle(circle.x, circle.y, reach=0.01), client, True)

    def _submit_notice(self, client: viser.ClientHandle, title: str, body: str) -> None:
        client.add_notification(title, body, auto_close_seconds=3.0, color="orange")


def _reach_free(
    sim: Simulation, x0: float, y0: float, x: float, y: float, radius: float
) -> tuple[float, float]:
    """The point nearest (x, y) on the segment from free (x0, y0) up to where a body of
    `radius` would first touch a wall or obstacle (in steps of a quarter cell)."""
    frame = sim.truth.frame
    distance = sim.truth.distance  # derived per call (a whole-map array): read it once

    def free(px: float, py: float) -> bool:
        row, col = frame.world_to_cell(px, py)
        return frame.contains_cell(row, col) and distance[row, col] >= radius

    length = math.hypot(x - x0, y - y0)
    if free(x, y) and length < frame.resolution:
        return x, y
    steps = max(1, math.ceil(length / (frame.resolution / 4)))
    best = (x0, y0)
    for i in range(1, steps + 1):
        t = i / steps
        px, py = x0 + t * (x - x0), y0 + t * (y - y0)
        if not free(px, py):
            break
        best = (px, py)
    return best


def cell_readout(sim: Simulation, x: float, y: float) -> str:
    """World x, y and what the planner thinks of that cell: threat J, the step-cost factor
    1 + d * J, and the clearance to the nearest obstacle (or that the AGV cannot stand there)."""
    field = sim.field
    row, col = field.frame.world_to_cell(x, y)
    if not field.frame.contains_cell(row, col):
        return f"x {x:.2f} m, y {y:.2f} m: off the map"
    where = f"x {x:.2f} m, y {y:.2f} m (cell {row}, {col})"
    if field.blocked[row, col]:
        return f"{where}: blocked for the AGV"
    return (
        f"{where}: threat J {field.threat[row, col]:.2f}, step cost x"
        f"{field.multiplier[row, col]:.2f}, clearance {field.clearance[row, col]:.2f} m"
    )

"""What the live view and an exported player both draw of a simulation, each frame and each
replan, so that a player shows the run as the live view did."""

from __future__ import annotations

import numpy as np

from medagv_viz.app._scene import WardScene
from medagv_viz.simulation import EditApplied, Event, Replanned, SetAgvPose, Simulation

_NO_PATH = np.empty((0, 2))


def draw_moving(scene: WardScene, sim: Simulation) -> None:
    """The AGV and the pedestrians (with their names and conservative discs)."""
    scene.set_agv(sim.agv.x, sim.agv.y, sim.agv.yaw)
    crowd = sim.crowd
    tracked = sim.tracked_radii()
    scene.set_pedestrians(
        crowd.positions(),
        crowd.radii(),
        np.array([tracked.get(n, 0.0) for n in crowd.names]),
        crowd.names,
    )


def draw_circles(scene: WardScene, sim: Simulation) -> None:
    """The user's obstacles and the discovered ones (after they changed)."""
    scene.set_circles("static", list(sim.user_obstacles.values()))
    scene.set_circles("discovered", list(sim.discovered))


def draw_plan(scene: WardScene, plan: Replanned, goal_yaw: float | None) -> None:
    """A replan's raw and smoothed paths and the goal it leads to."""
    raw = plan.result.points
    smooth = plan.smoothed.xy if plan.smoothed is not None else raw
    scene.set_paths(raw, smooth)
    scene.set_goal(*plan.goal, goal_yaw)


def show_wavefront(
    scene: WardScene, event: Replanned, replay: float = 0.0, now: float | None = None
) -> None:
    """A replan's wavefront (an empty one keeps the last); `replay` > 0 reveals it slowly."""
    wavefront = event.wavefront
    if len(wavefront) == 0:
        return
    path = event.result.cells if event.reachable else None
    scene.wavefront.show(wavefront.cells, wavefront.raised, path, replay=replay, now=now)


def leaves_no_path(event: Event, sim: Simulation) -> bool:
    """A pose set while the AGV is done (or dwelling) moves it without a replan: the path on
    show no longer starts where the AGV stands, and it follows none until its next plan."""
    return (
        isinstance(event, EditApplied)
        and isinstance(event.edit, SetAgvPose)
        and sim.mode in ("done", "dwelling")
    )


def clear_paths(scene: WardScene) -> None:
    scene.set_paths(_NO_PATH, _NO_PATH)

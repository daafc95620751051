"""The paper's experiment: every planner drives the same map with 0..k dynamic obstacles,
judged by one ruler (the decaying threat on the world as it really is)."""

from __future__ import annotations

from typing import Any

import numpy as np

from medagv_viz.paths import path_metrics
from medagv_viz.planning import CostField, CostModel
from medagv_viz.simulation import SimConfig, Simulation
from medagv_viz.ward import Ward

PLANNERS = ("traditional", "improved", "astar")


def evaluation_field(ward: Ward, count: int) -> CostField:
    """The world as it really is (every obstacle present), priced with the decaying threat,
    so that all planners are judged by the same ruler."""
    d = ward.planner
    model = CostModel(
        d=1.0, threat="decay", threat_margin=d.threat_margin, robot_radius=ward.agv.radius
    )
    circles = list(ward.static_obstacles) + list(ward.unknown_obstacles)
    circles += list(ward.dynamic_obstacles[:count])
    return CostField(ward.frame, ward.occupied, model, circles)


def compare(ward: Ward, counts: list[int], seed: int, until: float) -> list[dict[str, Any]]:
    rows = []
    for count in counts:
        field = evaluation_field(ward, count)
        for planner in PLANNERS:
            for smoothing in ("none", "chord"):
                config = SimConfig(
                    seed=seed, preset=planner, dynamic_count=count, smoothing=smoothing
                )
                sim = Simulation(ward, config)
                outcome = sim.run(until)
                traj = np.asarray(sim.trajectory)
                metrics = path_metrics(traj[:, :2], field, yaw=traj[:, 2]).as_dict()
                rows.append(
                    {
                        "dynamic": count,
                        "planner": planner,
                        "path": "raw" if smoothing == "none" else "smoothed",
                        "reached": outcome.done,
                        "sim_time": outcome.sim_time,
                        **metrics,
                        "replans": outcome.replans,
                        "replan_ms_total": outcome.replan_ms_total,
                        "replan_ms_max": outcome.replan_ms_max,
                        "collisions": outcome.collisions,
                    }
                )
    return rows


def claim_holds(rows: list[dict[str, Any]], count: int, path: str) -> dict[str, bool]:
    """Whether improved beats traditional on heading change and threat exposure."""
    pick = {r["planner"]: r for r in rows if r["dynamic"] == count and r["path"] == path}
    imp, trad = pick["improved"], pick["traditional"]
    return {
        "heading_change": imp["heading_change_deg"] < trad["heading_change_deg"],
        "threat_exposure": imp["threat_exposure"] < trad["threat_exposure"],
    }

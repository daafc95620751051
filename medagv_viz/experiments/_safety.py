"""The safety report: seeded missions per crowd model, their contacts, clearances and times.

Plain results (no printing): `safety_runs` runs one mission per seed; `safety_summary`
reduces them to the figures the issue asks for (completion within the time limit,
time-to-complete p50/p95, contacts, the least clearance and separation).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from medagv_viz.simulation import SimConfig, Simulation
from medagv_viz.ward import CrowdModel, Ward


def safety_run(ward: Ward, crowd: CrowdModel, seed: int, until: float = 600.0) -> dict[str, Any]:
    """One seeded mission; the outcome's safety fields and when it completed (None: not)."""
    sim = Simulation(ward, SimConfig(seed=seed, pedestrians=crowd))
    outcome = sim.run(until)
    return {
        "pedestrians": crowd,
        "seed": seed,
        "done": outcome.done,
        "time_s": outcome.sim_time if outcome.done else None,
        "contacts_agv_moving": outcome.contacts_agv_moving,
        "contacts_person_into_stopped_agv": outcome.contacts_person_into_stopped_agv,
        "contacts_obstacles": outcome.contacts_obstacles,
        "min_clearance_obstacles_m": outcome.min_clearance_obstacles_m,
        "min_separation_people_m": outcome.min_separation_people_m,
        "e_stops": outcome.e_stops,
    }


def safety_runs(
    ward: Ward, crowd: CrowdModel, seeds: Iterable[int], until: float = 600.0
) -> list[dict[str, Any]]:
    return [safety_run(ward, crowd, seed, until) for seed in seeds]


def safety_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Completion rate, time-to-complete p50/p95 (completed runs), contacts and extremes."""
    times = np.array([r["time_s"] for r in rows if r["done"]], dtype=np.float64)
    return {
        "runs": len(rows),
        "completed": int(sum(r["done"] for r in rows)),
        "completion_rate": float(np.mean([r["done"] for r in rows])) if rows else 0.0,
        "time_p50_s": float(np.percentile(times, 50)) if times.size else None,
        "time_p95_s": float(np.percentile(times, 95)) if times.size else None,
        "contacts_agv_moving": int(sum(r["contacts_agv_moving"] for r in rows)),
        "contacts_person_into_stopped_agv": int(
            sum(r["contacts_person_into_stopped_agv"] for r in rows)
        ),
        "contacts_obstacles": int(sum(r["contacts_obstacles"] for r in rows)),
        "min_clearance_obstacles_m": float(min(r["min_clearance_obstacles_m"] for r in rows)),
        "min_separation_people_m": float(min(r["min_separation_people_m"] for r in rows)),
    }

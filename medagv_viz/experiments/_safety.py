"""The safety report: seeded missions per crowd model, their contacts, clearances and times.

Plain results (no printing): `safety_run` runs one mission; `iter_safety_runs` runs many,
in worker processes when asked, and yields each as it ends; `safety_summary` reduces them
to the figures the issue asks for (completion within the time limit, time-to-complete
p50/p95, contacts, the least clearance and separation).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

import numpy as np

from medagv_viz.planning import warm_up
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


def iter_safety_runs(
    ward: Ward,
    crowds: Iterable[CrowdModel],
    seeds: Iterable[int],
    until: float = 600.0,
    jobs: int = 1,
) -> Iterator[dict[str, Any]]:
    """Every (crowd model, seed) mission, each yielded as it ends (seed by seed, every crowd
    model for a seed before the next, so that a report cut short still covers them all; with
    `jobs` > 1 in as many worker processes, as they finish). Runs are independent and
    seeded, so the rows do not depend on `jobs`."""
    models = list(crowds)
    tasks = [(crowd, seed) for seed in seeds for crowd in models]
    if jobs <= 1:
        for crowd, seed in tasks:
            yield safety_run(ward, crowd, seed, until)
        return
    # fork: the workers inherit the loaded kernels; warm_up again is then a no-op.
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(jobs, mp_context=context, initializer=warm_up) as pool:
        pending: set[Future[dict[str, Any]]] = {
            pool.submit(safety_run, ward, crowd, seed, until) for crowd, seed in tasks
        }
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()


def safety_runs(
    ward: Ward, crowd: CrowdModel, seeds: Iterable[int], until: float = 600.0, jobs: int = 1
) -> list[dict[str, Any]]:
    """One crowd model's runs, ordered by seed."""
    rows = iter_safety_runs(ward, [crowd], seeds, until, jobs)
    return sorted(rows, key=lambda r: r["seed"])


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

"""A run's trajectory as a table: one row per step, the AGV then every map pedestrian.

Columns `t,x,y,yaw,v` (s, m, m, rad, m/s) for the AGV, then `NAME_x,NAME_y` for each
pedestrian of the map, named as in the map (empty once a person has been removed). Written
atomically: a temporary file in the same folder, renamed over the target.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from pathlib import Path

from medagv_viz.simulation import Outcome, Simulation


class TrajectoryTable:
    """Samples a simulation after every step it drives (`run`), from its current state on."""

    def __init__(self, simulation: Simulation) -> None:
        self.simulation = simulation
        self.names = [p.name for p in simulation.ward.pedestrians]
        self.rows: list[list[float | str]] = []
        self.sample()

    @property
    def header(self) -> list[str]:
        people = [f"{name}_{axis}" for name in self.names for axis in ("x", "y")]
        return ["t", "x", "y", "yaw", "v", *people]

    def sample(self) -> None:
        sim = self.simulation
        a = sim.agv
        row: list[float | str] = [round(sim.time, 9), a.x, a.y, a.yaw, a.speed]
        for name in self.names:
            if name in sim.crowd:
                row.extend(sim.crowd[name].position)
            else:
                row.extend(("", ""))
        self.rows.append(row)

    def run(self, until: float) -> Outcome:
        """Step to `until` (or the end of the mission), sampling every step."""
        sim = self.simulation
        while sim.time < until - 1e-9 and sim.mode != "done":
            sim.step()
            self.sample()
        return sim.outcome()

    def write(self, path: str | os.PathLike[str]) -> Path:
        target = Path(path)
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(self.header)
        writer.writerows(self.rows)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
                f.write(buffer.getvalue())
            os.chmod(tmp, 0o644)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return target

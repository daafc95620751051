"""What a sweep's Parquet output says: per setting the means with 95% CIs, the Pareto front of
heading change vs threat exposure vs length, and each planner's best settings."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from medagv_viz.experiments._compare import mean_ci
from medagv_viz.experiments._sweep import SpecError

OBJECTIVES = ("heading_change_deg", "threat_exposure", "length_m")
MEASURES = (*OBJECTIVES, "turns", "sim_time", "replan_ms_total")
_PER_RUN = ("map", "seed", "dynamic")  # averaged over; the rest of the parameters is a setting


@dataclass(frozen=True)
class SweepReport:
    """`settings` are dicts: the setting's parameters, `runs`, `reached` (share of runs that
    reached every stop) and per measure `MEASURE` (mean over the runs that reached) and
    `MEASURE_ci` (95% half-width, Student t). `front` indexes the Pareto-optimal settings
    (all planners together); `best` is one dict per planner and criterion."""

    setting_columns: tuple[str, ...]
    settings: list[dict[str, Any]]
    front: list[int]
    best: list[dict[str, Any]]


def read_results(path: str | os.PathLike[str]) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
    """A sweep output's parameter columns and rows; a file that is not one names itself."""
    import pyarrow.parquet as pq

    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: file: not found; run `medagv-viz sweep SPEC --out {path}`")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises several types for a non-Parquet file
        raise SpecError(f"{path}: not a readable Parquet file ({exc})") from None
    raw = (table.schema.metadata or {}).get(b"medagv_sweep")
    if not raw:
        raise SpecError(f"{path}: not a medagv-viz sweep output (no sweep metadata)")
    return tuple(json.loads(raw)["columns"]), table.to_pylist()


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the points no other point dominates (<= in every objective, < in one)."""
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            keep.append(i)
    return np.asarray(keep, dtype=np.int64)


def _mean_ci(values: list[float]) -> tuple[float, float]:
    """compare's mean and 95% half-width; no interval from one value. An infinite value (a
    drive through an inflated or blocked cell) makes the mean infinite: it is not hidden."""
    x = [v for v in values if v is not None]
    if any(not math.isfinite(v) for v in x):
        return (math.inf if any(math.isinf(v) for v in x) else math.nan), math.nan
    if len(x) < 2:
        return (float(x[0]) if x else math.nan), math.nan
    return mean_ci(x)


def sweep_report(path: str | os.PathLike[str]) -> SweepReport:
    columns, rows = read_results(path)
    setting_columns = tuple(c for c in columns if c not in _PER_RUN)
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[c] for c in setting_columns), []).append(row)
    settings = []
    for key, members in groups.items():
        reached = [r for r in members if r["reached"]]
        entry: dict[str, Any] = dict(zip(setting_columns, key, strict=True))
        entry["runs"] = len(members)
        entry["reached"] = len(reached) / len(members)
        for m in MEASURES:
            entry[m], entry[m + "_ci"] = _mean_ci([r[m] for r in reached])
        settings.append(entry)
    points = np.array([[s[m] for m in OBJECTIVES] for s in settings], dtype=np.float64)
    finite = np.flatnonzero(np.isfinite(points).all(axis=1)) if len(points) else np.array([])
    front = [int(finite[i]) for i in pareto_front(points[finite])] if len(finite) else []
    return SweepReport(setting_columns, settings, front, _best(settings, points, finite))


def _best(settings: list[dict[str, Any]], points: np.ndarray, finite: np.ndarray) -> list[dict]:
    """Per planner: the best setting by each objective, and the balanced one (its own Pareto
    member with the least sum of objectives scaled to [0, 1] over all settings)."""
    if not len(finite):
        return []
    lo, hi = points[finite].min(axis=0), points[finite].max(axis=0)
    scaled = (points - lo) / np.where(hi > lo, hi - lo, 1.0)
    best = []
    for planner in dict.fromkeys(s["planner"] for s in settings):
        mine = [i for i in finite if settings[i]["planner"] == planner]
        if not mine:
            continue
        for j, m in enumerate(OBJECTIVES):
            i = min(mine, key=lambda k: float(points[k, j]))
            best.append({"criterion": m, "index": int(i), **settings[i]})
        own = [mine[k] for k in pareto_front(points[mine])]
        i = min(own, key=lambda i: scaled[i].sum())
        best.append({"criterion": "balanced", "index": int(i), **settings[i]})
    return best


def pareto_figure(report: SweepReport, out_dir: str | os.PathLike[str]) -> list[Path]:
    """`pareto.png` and `pareto.svg`: every setting's means in the three pairwise planes,
    coloured by planner, the Pareto-optimal settings ringed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = {
        "heading_change_deg": "heading change (deg)",
        "threat_exposure": "threat exposure (∫J ds)",
        "length_m": "length (m)",
    }
    pairs = [(0, 1), (0, 2), (1, 2)]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), layout="constrained")
    planners = list(dict.fromkeys(s["planner"] for s in report.settings))
    colours = {p: f"C{i}" for i, p in enumerate(planners)}
    front = set(report.front)
    for ax, (i, j) in zip(axes, pairs, strict=True):
        xi, yj = OBJECTIVES[i], OBJECTIVES[j]
        for planner in planners:
            idx = [k for k, s in enumerate(report.settings) if s["planner"] == planner]
            xs = [report.settings[k][xi] for k in idx]
            ys = [report.settings[k][yj] for k in idx]
            ax.scatter(xs, ys, s=22, color=colours[planner], alpha=0.6, label=planner)
            on = [k for k in idx if k in front]
            ax.scatter(
                [report.settings[k][xi] for k in on],
                [report.settings[k][yj] for k in on],
                s=90,
                facecolors="none",
                edgecolors="black",
                linewidths=1.2,
                label="Pareto front" if planner == planners[0] else None,
            )
        # threat exposure spans orders of magnitude between planners
        if xi == "threat_exposure":
            ax.set_xscale("symlog", linthresh=1.0)
        if yj == "threat_exposure":
            ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xlabel(labels[xi])
        ax.set_ylabel(labels[yj])
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle(
        f"Sweep: {len(report.settings)} settings (means over maps, seeds and dynamic counts); "
        f"{len(report.front)} Pareto-optimal in heading change, threat exposure and length"
    )
    paths = [out / "pareto.png", out / "pareto.svg"]
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    return paths

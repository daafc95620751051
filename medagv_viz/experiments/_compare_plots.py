"""Figures of the paper's experiment, like its Figs 5-9: one per dynamic count (the map, each
planner's driven trajectory, its dynamic obstacles and where it met each) and a summary.

matplotlib (the `plot` extra) is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from medagv_viz.experiments._compare import METRICS, PLANNERS, Run
from medagv_viz.ward import Ward

COLOURS = {"traditional": "#d62728", "improved": "#1f77b4", "astar": "#2ca02c"}
STYLES = {"traditional": "-", "improved": "-", "astar": "--"}
LABELS = {
    "heading_change_deg": "total heading change (deg)",
    "threat_exposure": "threat exposure (∫J ds)",
    "length_m": "length (m)",
}
STATIC = "#9467bd"  # the paper's purple static circles


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out: Path, stem: str) -> list[Path]:
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    for path in paths:
        fig.savefig(path, dpi=110)
    return paths


def _draw_map(ax: Any, ward: Ward) -> None:
    """Walls (grey raster), static circles (purple) with the AGV-radius halo, start, goal."""
    plt = _pyplot()
    f = ward.frame
    extent = (f.origin[0], f.origin[0] + f.width_m, f.origin[1], f.origin[1] + f.height_m)
    if ward.occupied.any():
        ax.imshow(
            np.where(ward.occupied, 0.45, 1.0), cmap="gray", vmin=0, vmax=1, origin="lower",
            extent=extent, interpolation="nearest",
        )  # fmt: skip
    for c in list(ward.static_obstacles) + list(ward.unknown_obstacles):
        ax.add_patch(plt.Circle((c.x, c.y), c.radius + ward.agv.radius, color=STATIC, alpha=0.2))
        ax.add_patch(plt.Circle((c.x, c.y), c.radius, color=STATIC, alpha=0.85))
    sx, sy = ward.places["start"]
    gx, gy = ward.places["goal"]
    ax.plot([sx], [sy], marker="o", color="black", markersize=7, linestyle="none")
    ax.plot([gx], [gy], marker="*", color="black", markersize=12, linestyle="none")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def dynamic_figure(ward: Ward, runs: Sequence[Run], count: int, out: Path) -> list[Path]:
    """One dynamic count: every planner's driven trajectory, its own dynamic obstacles
    (black, ringed in the planner's colour) and a cross where it sensed each."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 7))
    _draw_map(ax, ward)
    for run in runs:
        planner = run.row["planner"]
        colour = COLOURS.get(planner, "grey")
        for c in run.dynamic:
            ax.add_patch(plt.Circle((c.x, c.y), c.radius, color="black", alpha=0.8))
            ax.add_patch(plt.Circle((c.x, c.y), c.radius, fill=False, color=colour, lw=2))
        ax.plot(
            run.trajectory[:, 0], run.trajectory[:, 1], STYLES.get(planner, "-"), color=colour,
            lw=2, label=f"{planner}: {run.row['heading_change_deg']:.0f}°, "
            f"threat {run.row['threat_exposure']:.1f}, {run.row['length_m']:.1f} m",
        )  # fmt: skip
        if run.met_at:
            met = np.asarray(run.met_at)
            ax.plot(met[:, 0], met[:, 1], "x", color=colour, markersize=10, mew=3)
    ax.set_title(f"{ward.name}: {count} dynamic obstacle{'s' if count != 1 else ''}")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    paths = _save(fig, out, f"compare_dynamic_{count}")
    plt.close(fig)
    return paths


def summary_figure(ward: Ward, runs: Sequence[Run], out: Path) -> list[Path]:
    """Heading change, threat exposure and length per planner and dynamic count (an
    infinite exposure, a drive into an obstacle's inflation, is drawn as a hatched bar)."""
    plt = _pyplot()
    counts = sorted({r.row["dynamic"] for r in runs})
    planners = [p for p in PLANNERS if any(r.row["planner"] == p for r in runs)]
    fig, axes = plt.subplots(1, len(METRICS), figsize=(13, 4.2))
    width = 0.8 / max(len(planners), 1)
    for ax, metric in zip(axes, METRICS, strict=True):
        table = {(r.row["dynamic"], r.row["planner"]): r.row[metric] for r in runs}
        finite = [v for v in table.values() if math.isfinite(v)]
        top = max(finite, default=1.0) * 1.15 or 1.0
        for j, planner in enumerate(planners):
            xs = np.arange(len(counts)) + (j - (len(planners) - 1) / 2) * width
            values = [table.get((c, planner), math.nan) for c in counts]
            shown = [v if math.isfinite(v) else top for v in values]
            bars = ax.bar(xs, shown, width, color=COLOURS.get(planner, "grey"), label=planner)
            for bar, v in zip(bars, values, strict=True):
                if not math.isfinite(v):
                    bar.set_hatch("//")
                    bar.set_alpha(0.5)
        ax.set_xticks(np.arange(len(counts)), [str(c) for c in counts])
        ax.set_xlabel("dynamic obstacles")
        ax.set_title(LABELS[metric])
        ax.set_ylim(0, top * 1.05)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{ward.name}: improved vs traditional D* (hatched: entered an inflation zone)")
    fig.tight_layout()
    paths = _save(fig, out, "compare_summary")
    plt.close(fig)
    return paths


def compare_figures(
    out_dir: str | os.PathLike[str], ward: Ward, runs: Sequence[Run], path: str = "smoothed"
) -> list[Path]:
    """`compare_dynamic_K.png/.svg` for every dynamic count and `compare_summary.png/.svg`,
    drawn from the runs of one path kind ("smoothed" or "raw")."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    chosen = [r for r in runs if r.row["path"] == path]
    paths: list[Path] = []
    for count in sorted({r.row["dynamic"] for r in chosen}):
        paths += dynamic_figure(ward, [r for r in chosen if r.row["dynamic"] == count], count, out)
    paths += summary_figure(ward, chosen, out)
    return paths

"""A run's report beside the HTML player: the metrics table and a plot of speed and clearance
against sim time, as plain HTML with inline SVG (no script, nothing fetched), so that the
self-contained player still opens offline from `file://`.

`RunSeries` samples a running simulation (once per sim time); `report_html` renders it with
the run's `Outcome`; `with_report` puts the report in a side column of viser's player page.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence

import numpy as np

from medagv_viz.simulation import Outcome, Simulation

REPORT_WIDTH_PX = 380
_PLOT_W, _PLOT_H, _PAD_L, _PAD_B, _PAD_T = 326, 130, 44, 22, 18
_MAX_POINTS = 600  # per line: enough for the eye, small in the file
_CAP_M = 10.0  # clearance beyond this is drawn at it (the plot is about coming close)


class RunSeries:
    """Speed (m/s), clearance to walls and obstacles (m) and separation from people (m) of
    the AGV's body, sampled from a simulation at each new sim time it is shown."""

    def __init__(self, simulation: Simulation) -> None:
        self.simulation = simulation
        self.rows: list[tuple[float, float, float, float]] = []
        self.sample()

    def sample(self) -> None:
        sim = self.simulation
        if self.rows and self.rows[-1][0] == sim.time:
            return
        a, radius = sim.agv, sim.ward.agv.radius
        wall = sim.truth.surface_distance(np.array([a.x]), np.array([a.y]), cap=_CAP_M)[0]
        xy, radii = sim.crowd.positions(), sim.crowd.radii()
        people = (
            float((np.hypot(xy[:, 0] - a.x, xy[:, 1] - a.y) - radii).min()) - radius
            if len(xy)
            else math.nan
        )
        self.rows.append((sim.time, a.speed, min(float(wall), _CAP_M) - radius, people))

    def columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        data = np.array(self.rows, dtype=np.float64).reshape(-1, 4)
        return data[:, 0], data[:, 1], data[:, 2], data[:, 3]


def _metres(value: float) -> str:
    return f"{value:.2f} m" if math.isfinite(value) else "none met"


def metrics_rows(outcome: Outcome) -> list[tuple[str, str]]:
    """The run's figures as (name, value) rows, in the units the README uses."""
    reached = ", ".join(f"{r['place']} at {r['time']:.1f} s" for r in outcome.reached)
    return [
        ("Sim time", f"{outcome.sim_time:.1f} s"),
        (
            "Mission",
            ("done" if outcome.done else "not done") + (f" ({reached})" if reached else ""),
        ),
        ("Path driven", f"{outcome.distance_m:.2f} m"),
        ("Replans", f"{outcome.replans} ({outcome.expansions} cells expanded)"),
        ("Replan time", f"{outcome.replan_ms_total:.1f} ms total, {outcome.replan_ms_max:.1f} max"),
        (
            "Contacts",
            f"{outcome.collisions} (AGV moving {outcome.contacts_agv_moving}, person into "
            f"stopped AGV {outcome.contacts_person_into_stopped_agv}, obstacles "
            f"{outcome.contacts_obstacles})",
        ),
        ("Least clearance to obstacles", _metres(outcome.min_clearance_obstacles_m)),
        ("Least separation from people", _metres(outcome.min_separation_people_m)),
        ("E-stops / waits for a path", f"{outcome.e_stops} / {outcome.no_path_waits}"),
        ("Pedestrians", outcome.pedestrians),
        ("Trajectory SHA-256", outcome.trajectory_sha256[:16] + "…"),
    ]


def _thin(t: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    step = max(1, math.ceil(len(t) / _MAX_POINTS))
    return tuple(a[::step] for a in (t, *ys))


def svg_plot(
    title: str,
    unit: str,
    t: np.ndarray,
    lines: Sequence[tuple[str, np.ndarray, str]],
) -> str:
    """One small line chart: `lines` of (label, values, colour) against sim time `t` (s)."""
    finite = [v[np.isfinite(v)] for _, v, _ in lines]
    values = np.concatenate(finite) if finite else np.zeros(0)
    top = float(values.max()) if values.size else 1.0
    low = min(0.0, float(values.min())) if values.size else 0.0
    top = top if top > low else low + 1.0
    t_end = float(t[-1]) if len(t) and t[-1] > 0 else 1.0
    w, h = _PLOT_W - _PAD_L, _PLOT_H - _PAD_B

    def xy(ts: np.ndarray, vs: np.ndarray) -> str:
        px = _PAD_L + ts / t_end * w
        py = h - (vs - low) / (top - low) * (h - _PAD_T)
        return " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px, py, strict=True))

    parts = [
        f'<svg class="plot" width="{_PLOT_W}" height="{_PLOT_H}" '
        f'viewBox="0 0 {_PLOT_W} {_PLOT_H}" role="img" aria-label="{html.escape(title)}">',
        f'<text x="0" y="10" font-size="11" font-weight="600">{html.escape(title)}</text>',
        f'<line x1="{_PAD_L}" y1="{h}" x2="{_PLOT_W}" y2="{h}" stroke="#888"/>',
        f'<line x1="{_PAD_L}" y1="{_PAD_T}" x2="{_PAD_L}" y2="{h}" stroke="#888"/>',
        f'<text x="{_PAD_L - 4}" y="{_PAD_T + 4}" font-size="10" text-anchor="end">'
        f"{top:.2g} {unit}</text>",
        f'<text x="{_PAD_L - 4}" y="{h}" font-size="10" text-anchor="end">{low:.2g}</text>',
        f'<text x="{_PAD_L}" y="{h + 14}" font-size="10" text-anchor="middle">0 s</text>',
        f'<text x="{_PAD_L + w / 2}" y="{h + 14}" font-size="10" text-anchor="middle">'
        "sim time</text>",
        f'<text x="{_PLOT_W}" y="{h + 14}" font-size="10" text-anchor="end">{t_end:.1f} s</text>',
    ]
    for i, (label, values, colour) in enumerate(lines):
        ts, vs = _thin(t, values)
        ok = np.isfinite(vs)
        if ok.sum() >= 2:
            parts.append(
                f'<polyline fill="none" stroke="{colour}" stroke-width="1.5" '
                f'points="{xy(ts[ok], vs[ok])}"/>'
            )
        parts.append(
            f'<text x="{_PLOT_W - 100 * i}" y="10" font-size="10" fill="{colour}" '
            f'text-anchor="end">— {html.escape(label)}</text>'
        )
    parts.append("</svg>")
    return "".join(parts)


def report_html(outcome: Outcome, series: RunSeries, title: str) -> str:
    """The report column: a heading, the metrics table and the speed and clearance plots."""
    t, speed, wall, people = series.columns()
    rows = "".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
        for k, v in metrics_rows(outcome)
    )
    clearance = [("walls, obstacles", wall, "#6a3d9a")]
    if np.isfinite(people).any():
        clearance.append(("people", people, "#0a8773"))
    return (
        f'<aside id="medagv-report"><h2>{html.escape(title)}</h2>'
        f'<table class="metrics">{rows}</table>'
        + svg_plot("AGV speed", "m/s", t, [("speed", speed, "#1446c8")])
        + svg_plot("Clearance", "m", t, clearance)
        + "<p>The scene on the left replays the recording (play, pause, seek below it).</p>"
        "</aside>"
    )


_STYLE = f"""<style>
#root {{ position: fixed !important; top: 0; left: 0; height: 100vh !important;
  width: calc(100vw - {REPORT_WIDTH_PX}px) !important; }}
#medagv-report {{ position: fixed; top: 0; right: 0; bottom: 0; width: {REPORT_WIDTH_PX - 24}px;
  overflow: auto; padding: 8px 12px; background: #fafaf8; border-left: 1px solid #ddd;
  font: 12px/1.35 system-ui, sans-serif; color: #222; }}
#medagv-report h2 {{ font-size: 15px; margin: 4px 0 8px; }}
#medagv-report table {{ border-collapse: collapse; margin-bottom: 10px; }}
#medagv-report th {{ text-align: left; font-weight: 500; padding: 2px 8px 2px 0;
  vertical-align: top; }}
#medagv-report td {{ padding: 2px 0; }}
</style>"""


def with_report(player_html: str, report: str) -> str:
    """viser's self-contained player page with `report` in a column on its right."""
    if "</body>" not in player_html:
        raise ValueError("not an HTML page with a body")
    head, tail = player_html.rsplit("</body>", 1)  # the last one: scripts come before it
    return head + _STYLE + report + "</body>" + tail

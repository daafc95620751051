"""The report beside the HTML player (issue 11): its series agree with the simulation's own
safety figures, its plot lines stay inside their boxes, and the player page keeps working.

Oracles: the `Outcome`'s least clearance and separation (measured by `Safety` each step), the
SVG read back with the standard library's XML parser."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from medagv_viz.sessions import RunSeries, metrics_rows, report_html, with_report
from medagv_viz.simulation import SimConfig, Simulation
from medagv_viz.ward import load_ward


def _run(steps: int) -> tuple[Simulation, RunSeries]:
    sim = Simulation(load_ward("hospital_ward"), SimConfig(seed=1))
    series = RunSeries(sim)
    for _ in range(steps):
        sim.step()
        series.sample()
        series.sample()  # twice at one sim time (a paused frame): one row
    return sim, series


def test_the_series_meet_the_runs_own_least_clearance_and_separation() -> None:
    sim, series = _run(200)
    t, speed, wall, people = series.columns()
    assert len(t) == 201 and np.all(np.diff(t) > 0)
    outcome = sim.outcome()
    assert math.isclose(wall.min(), outcome.min_clearance_obstacles_m, abs_tol=1e-9)
    assert math.isclose(np.nanmin(people), outcome.min_separation_people_m, abs_tol=1e-9)
    assert speed.max() > 0.5 and speed[0] == 0.0
    rows = dict(metrics_rows(outcome))
    assert rows["Path driven"] == f"{outcome.distance_m:.2f} m"
    assert rows["Replans"].startswith(f"{outcome.replans} ")


def test_the_report_sits_beside_the_player_and_its_lines_stay_in_their_plots() -> None:
    sim, series = _run(100)
    report = report_html(sim.outcome(), series, "hospital <ward>")
    aside = ET.fromstring(report)  # well-formed: the title is escaped
    assert aside.findtext("h2") == "hospital <ward>"
    plots = aside.findall("svg")
    assert len(plots) == 2
    for svg in plots:
        width, height = float(svg.get("width", "nan")), float(svg.get("height", "nan"))
        for line in svg.findall("polyline"):
            pairs = [p.split(",") for p in line.get("points", "").split()]
            xy = np.array(pairs, dtype=np.float64)
            assert len(xy) > 20
            assert xy[:, 0].min() >= 0 and xy[:, 0].max() <= width + 1e-6
            assert xy[:, 1].min() >= 0 and xy[:, 1].max() <= height + 1e-6
    page = (
        "<html><head><script>x = '</body>';</script></head><body><div id=root></div></body></html>"
    )
    out = with_report(page, report)
    assert out.startswith(page[: page.rindex("</body>")]) and out.endswith("</body></html>")
    assert out.index("medagv-report") > out.index("<div id=root>")

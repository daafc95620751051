"""The paper's experiment: dynamic obstacles met by every planner, readings, random maps."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats
from test_planning import free_cell, oracle_cost, random_world

from medagv_viz.experiments import (
    PLANNERS,
    DynamicSchedule,
    Readings,
    Run,
    claim_holds,
    compare_runs,
    paper_like_ward,
    random_map_rows,
    random_map_stats,
    simulate_run,
)
from medagv_viz.planning import AStar, CostField, CostModel, FormSearch
from medagv_viz.ward import Ward, load_ward


@pytest.fixture(scope="module")
def paper_runs() -> tuple[Ward, list[Run]]:
    ward = load_ward("paper_100")
    return ward, compare_runs(ward, [0, 1, 2, 3, 4], seed=0, until=300.0)


def test_every_planner_meets_each_of_its_dynamic_obstacles(
    paper_runs: tuple[Ward, list[Run]],
) -> None:
    ward, runs = paper_runs
    times = DynamicSchedule().times
    for run in runs:
        row = run.row
        assert row["collisions"] == 0 and row["contacts_agv_moving"] == 0, row
        # Traditional D*'s raw path passes a circle with no clearance at all at 3 and 4
        # obstacles: the AGV drives it on the path itself (pure pursuit's cross-track error
        # would touch), so every run arrives, and never touches anything (exact).
        assert row["reached"], row
        assert row["min_clearance_obstacles_m"] >= 0.0, row
        assert row["dynamic_met"] == row["dynamic"] == len(run.dynamic) == len(run.met_at), row
        for i, (circle, (mx, my)) in enumerate(zip(run.dynamic, run.met_at, strict=True)):
            assert circle.radius == ward.dynamic_obstacles[i].radius
            # it appeared on the path ahead, where the sensor sees it at once
            assert math.hypot(circle.x - mx, circle.y - my) - circle.radius <= ward.agv.sensor_range
            # ... at its time: the trajectory sample then is within a step of where it was met
            k = round(times[i] / 0.05)
            near = np.hypot(*(run.trajectory[k : k + 3, :2] - (mx, my)).T).min()
            assert near < 0.2
            # and the AGV drove around it
            gap = np.hypot(*(run.trajectory[:, :2] - (circle.x, circle.y)).T).min()
            assert gap >= circle.radius + ward.agv.radius - 0.5 * ward.frame.resolution


def test_the_claim_on_paper_100(paper_runs: tuple[Ward, list[Run]]) -> None:
    """Without dynamic obstacles both halves of the claim hold, raw and smoothed; with them,
    improved never meets more threat than traditional (both may touch an inflation zone
    when an obstacle appears ahead: an infinite exposure) and turns less in most rows."""
    _, runs = paper_runs
    rows = [run.row for run in runs]
    assert {r["planner"] for r in rows} == set(PLANNERS)
    for path in ("raw", "smoothed"):
        assert claim_holds(rows, 0, path) == {"heading_change": True, "threat_exposure": True}
    turned_less = 0
    for count in range(5):
        for path in ("raw", "smoothed"):
            pick = {r["planner"]: r for r in rows if r["dynamic"] == count and r["path"] == path}
            imp, trad = pick["improved"], pick["traditional"]
            assert imp["threat_exposure"] <= trad["threat_exposure"], (count, path)
            turned_less += claim_holds(rows, count, path)["heading_change"]
    assert turned_less >= 6


def test_paper_like_wards_are_seeded_and_sound() -> None:
    a, b = paper_like_ward(3), paper_like_ward(3)
    assert a.static_obstacles == b.static_obstacles
    assert a.static_obstacles != paper_like_ward(4).static_obstacles
    assert a.frame.shape == (100, 100) and a.frame.resolution == 1.0
    assert len(a.static_obstacles) == 20 and len(a.dynamic_obstacles) == 4
    assert all(2.0 <= c.radius <= 6.0 for c in a.static_obstacles)
    assert a.places["start"] == (9.5, 9.5) and a.places["goal"] == (90.5, 90.5)
    for place in ("start", "goal"):
        x, y = a.places[place]
        assert all(math.hypot(c.x - x, c.y - y) > c.radius + 2.5 for c in a.static_obstacles)


def test_random_map_statistics_match_scipy() -> None:
    """Mean, 95% CI and the paired Wilcoxon test computed again here from the rows."""
    rows = random_map_rows(5, [0], first_seed=10)
    assert all(r["reached"] for r in rows)
    summary = {s["metric"]: s for s in random_map_stats(rows)}
    for metric in ("heading_change_deg", "threat_exposure", "length_m"):
        pairs = [
            (rows[i][metric], rows[i + 1][metric])
            for i in range(0, len(rows), 2)
            if rows[i]["planner"] == "traditional"
        ]
        trad = [t for t, i in pairs if math.isfinite(t) and math.isfinite(i)]
        imp = [i for t, i in pairs if math.isfinite(t) and math.isfinite(i)]
        s = summary[metric]
        n = len(imp)
        assert s["n"] == n >= 3
        assert s["traditional_infinite"] == sum(not math.isfinite(t) for t, _ in pairs)
        assert s["improved_mean"] == pytest.approx(np.mean(imp))
        half = stats.t.ppf(0.975, n - 1) * np.std(trad, ddof=1) / math.sqrt(n)
        assert s["traditional_ci95"] == pytest.approx(half)
        assert s["p_value"] == pytest.approx(stats.wilcoxon(imp, trad).pvalue)
        assert s["improved_lower"] == sum(i < t for i, t in zip(imp, trad, strict=True))
    # the threat half of the claim on these maps: improved never meets more threat
    threat = [r["threat_exposure"] for r in rows]  # traditional, improved, per map
    assert all(imp <= trad for trad, imp in zip(threat[::2], threat[1::2], strict=True))
    assert summary["threat_exposure"]["improved_infinite"] == 0


def test_euclidean_and_paper_cost_forms_against_dijkstra() -> None:
    """FormSearch with a Euclidean heuristic is still optimal (the heuristic is admissible);
    eq. (9)'s node terms with c = d = 0 are plain A*."""
    rng = np.random.default_rng(5)
    models = [
        CostModel(corner_cutting=True, diagonal=math.sqrt(2), heuristic="euclidean"),
        CostModel(cost_form="paper", robot_radius=0.3),
    ]
    for model in models:
        for _ in range(20):
            frame, occupied, circles = random_world(rng, int(rng.integers(8, 25)), 6)
            field = CostField(frame, occupied, model, circles)
            if (~field.blocked).sum() < 2:
                continue
            start, goal = free_cell(field, rng), free_cell(field, rng)
            expected = oracle_cost(field, model, start, goal)
            assert FormSearch(field).plan(start, goal).cost == pytest.approx(expected, abs=1e-9)


def test_paper_cost_form_threat_term_keeps_away_from_obstacles() -> None:
    """d·J(X) in the key: the search prefers nodes of low threat, so the path's threat
    exposure is no larger than that of the plain shortest path."""
    ward = load_ward("paper_100")
    frame = ward.frame
    base = CostModel(cost_form="paper", threat_margin=2.0, robot_radius=0.5)
    start, goal = frame.world_to_cell(9.5, 9.5), frame.world_to_cell(90.5, 90.5)
    plain = CostField(frame, ward.occupied, base, ward.static_obstacles)
    near = AStar(plain).plan(start, goal)
    threat = CostField(frame, ward.occupied, replace(base, d=5.0), ward.static_obstacles)
    far = FormSearch(threat).plan(start, goal)
    exposure = lambda cells: float(threat.threat[cells[:, 0], cells[:, 1]].sum())  # noqa: E731
    assert exposure(far.cells) < exposure(near.cells)


def test_readings_change_the_planners() -> None:
    ward = load_ward("paper_100")
    default = simulate_run(ward, "improved", 0, until=120.0)
    literal = simulate_run(ward, "improved", 0, until=120.0, readings=Readings(cost_form="paper"))
    assert default.row["reached"] and literal.row["reached"]
    assert not np.array_equal(default.trajectory, literal.trajectory)


def test_compare_cli_random_maps_and_bad_counts(capsys: pytest.CaptureFixture[str]) -> None:
    from medagv_viz.cli import main

    assert main(["compare", "--random-maps", "2", "--dynamic", "0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["rows"]) == 4 and {r["map_seed"] for r in data["rows"]} == {0, 1}
    metrics = {s["metric"] for s in data["stats"]}
    assert metrics == {"heading_change_deg", "threat_exposure", "length_m"}
    assert main(["compare", "--random-maps", "0"]) == 2
    assert "--random-maps 0" in capsys.readouterr().err

"""The benchmark's figure functions on tiny maps: structure and sanity, never speed."""

from __future__ import annotations

import argparse
import copy
import math
from typing import Any

import numpy as np
import pytest

from medagv_viz.cli._common import UsageError
from medagv_viz.cli.bench import _parse_sizes, add_bench_parser, format_report
from medagv_viz.experiments import (
    IMPROVED,
    PAPER_SIM,
    PLAIN,
    SCENARIOS,
    BenchMap,
    CostCheck,
    build_report,
    evaluate_targets,
    floor_map,
    hospital_floor,
    mission_legs,
    model_figures,
    random_map,
    ward_map,
    with_crossing_pedestrians,
)
from medagv_viz.planning import CostField
from medagv_viz.ward import load_ward


@pytest.fixture(scope="module")
def tiny() -> BenchMap:
    return random_map(40, seed=0, density=0.3)


@pytest.fixture(scope="module")
def report(tiny: BenchMap) -> dict[str, Any]:
    paper = load_ward("paper_100")
    sims = [(PAPER_SIM, with_crossing_pedestrians(paper))]
    return build_report([tiny], sims, repeat=2, sim_seconds=0.5, moves=6, placements=3)


def test_random_map_connects_free_start_and_goal(tiny: BenchMap) -> None:
    blocked = CostField(tiny.frame, tiny.occupied, tiny.models[PLAIN], tiny.circles).blocked
    assert tiny.frame.shape == (40, 40)
    assert len(tiny.circles) == 12
    assert not blocked[tiny.start] and not blocked[tiny.goal]
    assert max(abs(a - b) for a, b in zip(tiny.start, (2, 2), strict=True)) <= 10
    assert not tiny.models[PLAIN].uses_lattice and tiny.models[IMPROVED].uses_lattice
    again = random_map(40, seed=0, density=0.3)
    assert again.circles == tiny.circles and again.seed == tiny.seed


def test_model_figures_agree_with_astar_on_both_models(tiny: BenchMap) -> None:
    for label in (PLAIN, IMPROVED):
        check = CostCheck()
        figures = model_figures(tiny, label, repeat=2, check=check, moves=8, placements=4)
        assert check.mismatches == []
        # initial plan x repeat, one per pedestrian move, one per add and per remove
        assert check.checked == 2 + 8 + 2 * figures["replan"]["obstacle_added"]["changes"]
        initial = figures["initial"]
        assert initial["reachable"] and math.isfinite(initial["cost"])
        assert initial["states"] == 40 * 40 * (8 if figures["lattice"] else 1)
        assert initial["ratio_dstar_astar"] == pytest.approx(
            initial["dstar_ms"] / initial["astar_ms"]
        )
        for name in SCENARIOS:
            r = figures["replan"][name]
            assert r["changes"] > 0
            for key, value in r.items():
                assert value >= 0, (label, name, key)
            assert r["dstar_ms_p50"] <= r["dstar_ms_p99"]
            assert r["ratio_astar_dstar"] == pytest.approx(r["astar_ms_p50"] / r["dstar_ms_p50"])
        assert figures["replan"]["pedestrian_step"]["changes"] == 8


def test_pyastar2d_only_on_the_plain_grid(tiny: BenchMap) -> None:
    check = CostCheck()
    plain = model_figures(tiny, PLAIN, repeat=1, check=check, moves=2, placements=1)
    lattice = model_figures(tiny, IMPROVED, repeat=1, check=check, moves=2, placements=1)
    p = plain["pyastar2d"]
    assert p["path_cells"] > 0
    assert p["ratio_dstar_pyastar2d"] == pytest.approx(plain["initial"]["dstar_ms"] / p["ms"])
    assert lattice["pyastar2d"] is None


def test_cost_check_reports_a_mismatch() -> None:
    check = CostCheck()
    check("same", 12.5, 12.5)
    check("both unreachable", math.inf, math.inf)
    check("off", 12.5, 12.75)
    assert check.checked == 3
    assert len(check.mismatches) == 1 and check.mismatches[0].startswith("off:")


def test_ward_map_uses_the_maps_places_and_models() -> None:
    ward = load_ward("paper_100")
    bmap = ward_map(ward)
    assert bmap.start == ward.frame.world_to_cell(*ward.places["start"])
    assert bmap.goal == ward.frame.world_to_cell(*ward.places["goal"])
    assert bmap.circles == ward.static_obstacles
    assert bmap.models[PLAIN].c == 0 and bmap.models[IMPROVED].c == ward.planner.weights[2]


def test_crossing_pedestrians_walk_free_routes() -> None:
    ward = load_ward("paper_100")
    crowded = with_crossing_pedestrians(ward, count=4)
    added = crowded.pedestrians[len(ward.pedestrians) :]
    assert len(added) == 4 and all(p.mode == "bounce" for p in added)
    circles = (*ward.static_obstacles, *ward.dynamic_obstacles)
    for person in added:
        (ax, ay), (bx, by) = person.route
        for x, y in np.linspace((ax, ay), (bx, by), 9):
            assert all(math.hypot(x - c.x, y - c.y) > c.radius for c in circles)


def test_report_holds_every_figure_and_formats(report: dict[str, Any]) -> None:
    assert report["mismatches"] == [] and report["cost_checks"] > 0
    memory = report["memory"]
    assert memory["lattice_bytes_per_cell"] > memory["plain_2d_bytes_per_cell"] > 0
    models = report["maps"][0]["models"]
    assert memory["plain_2d_bytes_per_cell"] == models[PLAIN]["initial"]["bytes_per_cell"]
    (sim,) = report["simulation"]
    assert sim["name"] == PAPER_SIM and sim["pedestrians"] == 4
    assert sim["steps"] == 10 and sim["steps_per_s"] > 0
    assert 0 <= sim["ms_per_step_p50"] <= sim["ms_per_step_p99"]
    targets = {t["target"]: t for t in report["targets"]}
    assert targets["1000² initial plan (plain 2D D*)"]["met"] is None  # not run
    memory_target = targets["D* state on the plain 2D grid"]
    assert memory_target["met"] == (memory["plain_2d_bytes_per_cell"] <= 40)
    click_target = "live click -> new path p99, server side, drawing excluded (hospital_ward)"
    assert targets[click_target]["met"] is None  # no hospital in this report
    with_click = copy.deepcopy(report)
    with_click["live_click"] = {"ms_p99": 60.0}
    click = {t["target"]: t for t in evaluate_targets(with_click)}[click_target]
    assert click["value"] == 60.0 and click["met"] is False
    step = targets["pedestrian-step replan p50 (random 40², plain 2D)"]
    assert step["value"] == models[PLAIN]["replan"]["pedestrian_step"]["dstar_ms_p50"]
    text = format_report(report)
    for needle in ("Initial plan", "Replanning", "Memory", "Simulation", "Targets", "random 40²"):
        assert needle in text
    assert "MISMATCH" not in text


def test_live_frames_are_measured_last_and_their_targets_evaluated_once(tiny: BenchMap) -> None:
    """The bench command hands the app's frames to `build_report`, which evaluates the
    targets once over everything; the JSON keeps the targets before the frames."""
    frames = {"click_ms_p99": 12.0, "replan_ms_max": 40.0, "after_replan_ms_max": None}
    calls: list[int] = []

    def live_frames() -> dict[str, Any]:
        calls.append(1)
        return frames

    report = build_report([tiny], [], repeat=1, moves=2, placements=1, live_frames=live_frames)
    assert calls == [1] and report["live_frames"] is frames
    assert list(report)[-2:] == ["targets", "live_frames"]
    assert report["targets"] == evaluate_targets(report)
    slowest = {t["target"]: t for t in report["targets"]}[
        "live view: slowest frame with a replan or right after one (hospital_ward, 1x)"
    ]
    assert slowest["value"] == 40.0 and slowest["met"] is False


def test_parser_and_size_validation() -> None:
    parser = argparse.ArgumentParser()
    add_bench_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["bench", "--quick", "--json", "--sizes", "100,300"])
    assert args.quick and args.json and args.repeat is None and callable(args.run)
    assert _parse_sizes("100, 300") == [100, 300]
    for bad in ("", "abc", "10,100"):
        with pytest.raises(UsageError):
            _parse_sizes(bad)


def test_hospital_floor_is_a_connected_floor_plan() -> None:
    frame, occupied, places = hospital_floor(20.0, 10.0, 0.05, seed=3)
    assert frame.shape == (200, 400) and frame.resolution == 0.05
    assert 0.03 < occupied.mean() < 0.3  # walls, furniture and speckles, mostly free floor
    bmap = floor_map(80_000, seed=3)
    blocked = CostField(bmap.frame, bmap.occupied, bmap.models[PLAIN]).blocked
    assert not blocked[bmap.start] and not blocked[bmap.goal]
    (sx, sy), (gx, gy) = (bmap.frame.cell_to_world(*c) for c in (bmap.start, bmap.goal))
    assert gx - sx > 10.0 and gy - sy > 3.0  # opposite corners of the floor
    again = hospital_floor(20.0, 10.0, 0.05, seed=3)[1]
    assert (again == occupied).all()


def test_real_map_sections_agree_with_astar_and_format() -> None:
    hospital = load_ward("hospital_ward")
    assert mission_legs(hospital) == [
        ("start", "conveyor"),
        ("conveyor", "lab"),
        ("start", "lab"),
    ]
    report = build_report(
        [random_map(40, seed=0, density=0.3)],
        [],
        repeat=1,
        moves=2,
        placements=1,
        hospital=hospital,
        events=2,
        floor=floor_map(80_000),
        memory=False,
        scale_sizes=[60_000],
    )
    assert report["mismatches"] == []
    assert [leg["events"] for leg in report["legs"]] == [2, 2, 2]
    for leg in report["legs"]:
        assert leg["dstar_ms_p50"] <= leg["dstar_ms_p99"]
        assert leg["ratio_astar_dstar"] == pytest.approx(leg["astar_ms_p50"] / leg["dstar_ms_p50"])
        assert leg["band_states"] > 0 and leg["prepare_ms"] > 0  # the lattice's band, timed
    assert sum(d["events"] for d in report["distance"]) == 6
    click = report["live_click"]
    assert click["clicks"] >= 1
    assert click["ms_p50"] <= click["ms_p99"] and click["cpu_ms_p50"] <= click["cpu_ms_p99"]
    floor = report["floor"]
    assert floor["lattice_bytes_per_cell"] > floor["plain_bytes_per_cell"] > 0
    for which in ("lattice", "plain"):  # preparing adds the potentials and field copies
        assert floor[f"{which}_prepared_bytes_per_cell"] > floor[f"{which}_bytes_per_cell"]
    # the lattice's state is paged in where the search wrote: less than was allocated
    assert 0 < floor["lattice_resident_bytes_per_cell"] < floor["lattice_bytes_per_cell"]
    smoothing = floor["smoothing"]  # the floor's improved path, smoothed beside a bare spline
    assert smoothing["points"] == floor["path_cells"] and not smoothing["fallback"]
    assert smoothing["ratio_to_bare_spline"] == pytest.approx(
        smoothing["ms_p50"] / smoothing["bare_spline_ms_p50"]
    )
    assert [r["model"] for r in report["scaling"]] == [PLAIN, IMPROVED]
    for r in report["scaling"]:
        assert r["ratio_astar_repair"] == pytest.approx(r["astar_ms"] / r["repair_ms_p50"])
        assert r["ratio_astar_prepared"] == pytest.approx(
            r["astar_ms"] / r["prepared_repair_ms_p50"]
        )
    targets = {t["target"]: t for t in report["targets"]}
    p99 = targets["lattice repair p99, hospital_ward start -> lab (improved)"]
    assert p99["value"] == report["legs"][2]["dstar_ms_p99"]
    assert p99["met"] == (p99["value"] <= 33.0)
    text = format_report(report)
    for needle in (
        "mission legs",
        "distance from the change",
        "Live click",
        "floor plan",
        "after prepare_repairs",
        "map size",
    ):
        assert needle in text


def test_live_frames_time_the_apps_ticks_and_clicks(report: dict[str, Any]) -> None:
    """The live app's frames while obstacles are clicked onto the path (paper_100 here): the
    clicks replan and get drawn, the figures reach the targets and the report's text."""
    from medagv_viz.app import live_frame_figures

    frames = live_frame_figures(load_ward("paper_100"), clicks=3)
    # 3 s of 30 fps ticks, and the clicks' frames between ticks (the app's own thread: a
    # late tick is not made up)
    assert 30 <= frames["frames"] <= 100 and frames["clicks"] >= 2
    assert frames["replan_frames"] >= 2 and frames["replans_between_ticks"] >= 1
    assert 0 < frames["ms_p50"] <= frames["ms_p99"]
    assert frames["replan_ms_p50"] <= frames["replan_ms_max"]
    assert 0 < frames["replan_plan_ms_p50"] < frames["replan_ms_max"]
    assert 0 < frames["click_ms_p50"] <= frames["click_ms_p99"]
    with_frames = dict(report, live_frames=frames)
    targets = {t["target"]: t for t in evaluate_targets(with_frames)}
    slowest = targets[
        "live view: slowest frame with a replan or right after one (hospital_ward, 1x)"
    ]
    worst = max(frames["replan_ms_max"], frames["after_replan_ms_max"] or 0.0)
    assert slowest["value"] == worst
    assert slowest["met"] == (worst <= 33.0)
    text = format_report(with_frames)
    assert "Live view frames" in text and f"{frames['replan_frames']} frames with a replan" in text

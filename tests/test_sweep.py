"""Sweeps on a real Dask LocalCluster: rows and columns against direct simulations, resume,
interruption (a run limit, and SIGINT to a running `medagv-viz sweep`), bad specs, and the
report's statistics against numpy/scipy computed here."""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image
from scipy import stats

from medagv_viz.cli import main
from medagv_viz.experiments import (
    RESULT_COLUMNS,
    SpecError,
    load_maps,
    load_spec,
    open_client,
    paper_like_ward,
    pareto_front,
    plan_sweep,
    run_grid,
    run_one,
    run_sweep,
    simulate_run,
    sweep_report,
)
from medagv_viz.simulation import SimConfig, Simulation
from medagv_viz.ward import load_ward

if TYPE_CHECKING:
    from distributed import Client

ROOT = Path(__file__).resolve().parent.parent
TINY = """
[sweep]
maps = ["paper_100"]
seeds = [0]
planners = ["improved", "traditional"]
dynamic = [0, 1]
until = 90
[sweep.weights]
c = [0.25, 1.0]
"""
PARAMS = ["map", "seed", "planner", "dynamic", "a", "b", "c", "d"]


def write(tmp: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def client() -> Iterator[Client]:
    """A real LocalCluster of two single-threaded worker processes."""
    with open_client(workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory, client: Client) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("tiny")
    spec = write(tmp, TINY)
    out = tmp / "results.parquet"
    summary = run_sweep(load_spec(spec), out, client)
    # traditional ignores c: its two c values share one simulation per (dynamic) pair
    assert (summary.total, summary.ran, summary.simulated, summary.stored) == (8, 8, 6, 8)
    assert not summary.interrupted
    return spec, out


def test_one_row_per_run_with_the_issue_columns(tiny: tuple[Path, Path]) -> None:
    spec_path, out = tiny
    table = pq.read_table(out)
    assert table.column_names == PARAMS + list(RESULT_COLUMNS)
    rows = table.to_pylist()
    keys = {(r["planner"], r["dynamic"], r["c"]) for r in rows}
    assert keys == set(itertools.product(["improved", "traditional"], [0, 1], [0.25, 1.0]))
    ward = load_ward("paper_100")
    assert all(
        (r["a"], r["b"], r["d"]) == ward.planner.weights[:2] + ward.planner.weights[3:]
        for r in rows
    )  # weights the spec omits keep the map's value
    assert not out.with_name(out.name + ".parts").exists()
    for dynamic in (0, 1):
        trad = [r for r in rows if r["planner"] == "traditional" and r["dynamic"] == dynamic]
        assert len({r["trajectory_sha256"] for r in trad}) == 1 and len(trad) == 2
    # Oracle: the same runs simulated here, with compare's own function, and for no dynamic
    # obstacles with a bare Simulation (no compare machinery at all).
    copied = [r for r in rows if r["planner"] == "traditional" and r["c"] == 1.0]
    for r in rows[::3] + copied[:1]:
        planner = replace(ward.planner, weights=(r["a"], r["b"], r["c"], r["d"]))
        run = simulate_run(
            replace(ward, planner=planner), r["planner"], r["dynamic"], seed=r["seed"], until=90.0
        )
        assert r["trajectory_sha256"] == run.outcome.trajectory_sha256
        for key in ("reached", "sim_time", "length_m", "heading_change_deg", "turns", "replans"):
            assert r[key] == pytest.approx(run.row[key]), key
        traj = run.trajectory
        assert r["length_m"] == pytest.approx(np.hypot(*np.diff(traj[:, :2], axis=0).T).sum())
    for r in [r for r in rows if r["dynamic"] == 0][:2]:
        planner = replace(ward.planner, weights=(r["a"], r["b"], r["c"], r["d"]))
        config = SimConfig(seed=r["seed"], preset=r["planner"], planner=planner, dynamic_count=0)
        assert r["trajectory_sha256"] == Simulation(ward, config).run(90.0).trajectory_sha256


def test_resume_with_nothing_left(
    tiny: tuple[Path, Path], client: Client, capsys: pytest.CaptureFixture[str]
) -> None:
    spec_path, out = tiny
    before = pq.read_table(out).to_pylist()
    summary = run_sweep(load_spec(spec_path), out, client)
    assert (summary.skipped, summary.ran, summary.stored) == (8, 0, 8)
    assert pq.read_table(out).to_pylist() == before
    # The command says so without starting a cluster.
    assert main(["sweep", str(spec_path), "--out", str(out)]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_limit_then_resume_completes_the_grid(tmp_path: Path, client: Client) -> None:
    spec = load_spec(write(tmp_path, TINY))
    out = tmp_path / "r.parquet"
    first = run_sweep(spec, out, client, limit=3, batch=1)
    assert (first.ran, first.stored) == (3, 3)
    assert len(pq.read_table(out)) == 3
    second = run_sweep(spec, out, client)
    assert (second.skipped, second.ran, second.stored) == (3, 5, 8)
    rows = pq.read_table(out).to_pylist()
    keys = [tuple(r[c] for c in PARAMS) for r in rows]
    grid = run_grid(spec, load_maps(spec))
    assert sorted(keys) == sorted(tuple(r[c] for c in PARAMS) for r in grid)
    assert keys == [tuple(r[c] for c in PARAMS) for r in grid]  # merged in grid order


def test_sigint_keeps_finished_runs_and_a_rerun_finishes(tmp_path: Path, client: Client) -> None:
    spec_path = write(
        tmp_path,
        TINY.replace("seeds = [0]", "seeds = [0, 1, 2]").replace("until = 90", "until = 600"),
    )
    out = tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [
        sys.executable,
        "-m",
        "medagv_viz",
        "sweep",
        str(spec_path),
        "--out",
        str(out),
        "--workers",
        "1",
        "--batch",
        "1",
    ]
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as in a terminal
    )
    try:
        deadline = time.monotonic() + 120
        while not list(parts.glob("part-*.parquet")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no part file written"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl+C reaches the whole group
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "interrupted" in stdout
    kept = pq.read_table(out).to_pylist()
    assert 0 < len(kept) < 24
    assert not parts.exists()
    summary = run_sweep(load_spec(spec_path), out, client)
    assert (summary.skipped, summary.ran, summary.stored) == (len(kept), 24 - len(kept), 24)
    rows = pq.read_table(out).to_pylist()
    assert len({tuple(r[c] for c in PARAMS) for r in rows}) == 24
    before = {tuple(r[c] for c in PARAMS): r for r in kept}
    after = {tuple(r[c] for c in PARAMS): r for r in rows}
    assert all(after[k] == r for k, r in before.items())  # finished runs kept as they were


def test_leftover_parts_are_read_and_deduplicated(tiny: tuple[Path, Path], tmp_path: Path) -> None:
    """A killed sweep leaves part files: they count as stored and merge without duplicates."""
    spec_path, out = tiny
    spec = load_spec(spec_path)
    copy = tmp_path / "results.parquet"
    rows = pq.read_table(out).to_pylist()
    plan = plan_sweep(spec, copy)
    plan.store.write_part(rows[:5])
    plan.store.write_part(rows[3:])  # overlapping, as after a crash mid-merge
    again = plan_sweep(spec, copy)
    assert again.todo == []
    assert again.store.merge() == 8
    assert pq.read_table(copy).to_pylist() == rows


def test_random_maps_are_compares_paper_like_maps(tmp_path: Path) -> None:
    text = TINY.replace('maps = ["paper_100"]', "maps = []\nrandom_maps = 2")
    spec = load_spec(write(tmp_path, text))
    wards = load_maps(spec)
    assert list(wards) == ["random-0", "random-1"]
    for i, name in enumerate(wards):
        assert wards[name].static_obstacles == paper_like_ward(i).static_obstacles
    grid = run_grid(spec, wards)
    assert len(grid) == 2 * 8 and {r["map"] for r in grid} == {"random-0", "random-1"}


def test_pedestrian_model_is_swept_into_the_simulation(tmp_path: Path) -> None:
    """`pedestrians` lists crowd models: a column of its own, and each run simulates with it
    (oracle: compare's simulate_run given that SimConfig setting directly)."""
    text = (
        TINY.replace('"paper_100"', '"hospital_ward"')
        .replace("dynamic = [0, 1]", "dynamic = [0]")
        .replace("until = 90", 'until = 20\npedestrians = ["oblivious", "social"]')
    )
    spec = load_spec(write(tmp_path, text))
    assert spec.param_columns == (*PARAMS, "pedestrians")
    wards = load_maps(spec)
    grid = run_grid(spec, wards)
    assert {r["pedestrians"] for r in grid} == {"oblivious", "social"}
    ward = wards["hospital_ward"]
    for run in [r for r in grid if r["planner"] == "improved" and r["dynamic"] == 0][:2]:
        row = run_one(ward, run, spec.until)
        planner = replace(ward.planner, weights=(run["a"], run["b"], run["c"], run["d"]))
        direct = simulate_run(
            replace(ward, planner=planner),
            "improved",
            0,
            seed=0,
            until=20.0,
            config={"pedestrians": run["pedestrians"]},
        )
        assert direct.outcome.pedestrians == run["pedestrians"]
        assert row["trajectory_sha256"] == direct.outcome.trajectory_sha256


BAD = [
    ("[other]\nx = 1\n", "sweep"),
    (TINY.replace("seeds = [0]", "seed = [0]"), "sweep.seed"),
    (TINY.replace("seeds = [0]", 'seeds = ["zero"]'), "sweep.seeds"),
    (TINY.replace("seeds = [0]\n", ""), "sweep.seeds"),
    (TINY.replace('"traditional"', '"fast"'), "sweep.planners"),
    (TINY.replace("c = [0.25, 1.0]", "e = [1.0]"), "sweep.weights.e"),
    (TINY.replace("c = [0.25, 1.0]", "a = [0.0]"), "sweep.weights.a"),
    (TINY.replace("c = [0.25, 1.0]", "c = []"), "sweep.weights.c"),
    (TINY.replace("until = 90", "until = -1"), "sweep.until"),
    (TINY.replace("until = 90", 'until = 90\nthreat = ["bogus"]'), "sweep.threat"),
    (TINY.replace("until = 90", 'until = 90\npedestrians = ["polite"]'), "sweep.pedestrians"),
    (TINY.replace("until = 90", "until = 90\nrandom_maps = -1"), "sweep.random_maps"),
    (TINY.replace('maps = ["paper_100"]', "maps = []"), "sweep.maps"),
    (TINY.replace("[sweep.weights]", "[sweep.weights"), "not valid TOML"),
]


@pytest.mark.parametrize(("text", "key"), BAD)
def test_bad_spec_is_one_line_naming_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, key: str
) -> None:
    spec = write(tmp_path, text, "bad.toml")
    with pytest.raises(SpecError, match="bad.toml"):
        load_spec(spec)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "r.parquet")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.toml" in err and key in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (TINY.replace('"paper_100"', '"no_such_map"'), "sweep.maps[0]"),
        (TINY.replace("dynamic = [0, 1]", "dynamic = [0, 9]"), "sweep.dynamic"),
    ],
)
def test_bad_maps_name_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, key: str
) -> None:
    spec = write(tmp_path, text, "bad.toml")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "r.parquet")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key in err


def test_output_of_another_spec_is_refused(tiny: tuple[Path, Path], tmp_path: Path) -> None:
    _, out = tiny
    other = load_spec(write(tmp_path, TINY.replace("until = 90", "until = 91")))
    with pytest.raises(SpecError, match="sweep.until"):
        plan_sweep(other, out)
    swept = load_spec(write(tmp_path, TINY + "d = [1.0]\n", "s2.toml"))
    plan_sweep(swept, out)  # d listed with the map's value: same columns, same runs
    more = load_spec(
        write(tmp_path, TINY.replace("until = 90", 'until = 90\nturn = ["angle"]'), "s3.toml")
    )
    with pytest.raises(SpecError, match="swept over"):
        plan_sweep(more, out)
    not_parquet = write(tmp_path, "hello", "x.parquet")
    with pytest.raises(SpecError, match="x.parquet"):
        plan_sweep(other, not_parquet)


def test_report_means_cis_and_front(
    tiny: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, out = tiny
    rows = pq.read_table(out).to_pylist()
    report = sweep_report(out)
    assert report.setting_columns == ("planner", "a", "b", "c", "d")
    assert len(report.settings) == 4
    for s in report.settings:
        mine = [r for r in rows if r["planner"] == s["planner"] and r["c"] == s["c"]]
        reached = [r for r in mine if r["reached"]]
        assert s["runs"] == len(mine) == 2
        assert s["reached"] == len(reached) / len(mine)
        for m in ("heading_change_deg", "length_m", "threat_exposure"):
            x = np.array([r[m] for r in reached])
            if not np.isfinite(x).all():  # an infinite exposure is reported, not dropped
                assert s[m] == math.inf
            elif len(x) >= 2:
                lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
                assert s[m] == pytest.approx(x.mean())
                assert s[m + "_ci"] == pytest.approx((hi - lo) / 2)
    pts = np.array(
        [
            [s[m] for m in ("heading_change_deg", "threat_exposure", "length_m")]
            for s in report.settings
        ]
    )
    ok = [i for i in range(len(pts)) if np.isfinite(pts[i]).all()]
    brute = [
        i for i in ok if not any((pts[j] <= pts[i]).all() and (pts[j] < pts[i]).any() for j in ok)
    ]
    assert report.front == brute
    # every planner with a finite setting has its best ones (a drive into an inflation zone
    # has an infinite threat exposure: traditional D* cuts corners)
    assert {b["planner"] for b in report.best} == {report.settings[i]["planner"] for i in ok}
    assert "improved" in {b["planner"] for b in report.best}
    assert main(["sweep-report", str(out), "--plot", str(tmp_path / "fig")]) == 0
    printed = capsys.readouterr().out
    assert "Pareto front" in printed and "Best settings per planner" in printed
    png = np.asarray(Image.open(tmp_path / "fig" / "pareto.png").convert("L"), dtype=float)
    assert png.std() > 10  # not blank
    svg = (tmp_path / "fig" / "pareto.svg").read_text()
    assert "heading change" in svg and "threat exposure" in svg


def test_pareto_front_against_a_sort_based_oracle() -> None:
    """In 2-D the front is what a sweep by x (then y) keeps with a falling y minimum."""
    rng = np.random.default_rng(3)
    pts = rng.integers(0, 8, size=(60, 2)).astype(float)
    expect: list[int] = []
    best_y = math.inf
    for i in sorted(range(len(pts)), key=lambda i: (pts[i, 0], pts[i, 1])):
        if pts[i, 1] < best_y or (expect and (pts[i] == pts[expect[-1]]).all()):
            expect.append(i)
            best_y = min(best_y, pts[i, 1])
    assert sorted(pareto_front(pts).tolist()) == sorted(expect)


def test_report_of_a_missing_or_foreign_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep-report", str(tmp_path / "none.parquet")]) == 2
    assert "none.parquet" in capsys.readouterr().err
    pq.write_table(pq.read_table(_plain_table(tmp_path)), tmp_path / "plain.parquet")
    assert main(["sweep-report", str(tmp_path / "plain.parquet")]) == 2
    assert "not a medagv-viz sweep output" in capsys.readouterr().err


def _plain_table(tmp_path: Path) -> Path:
    import pyarrow as pa

    path = tmp_path / "t.parquet"
    pq.write_table(pa.table({"x": [1, 2]}), path)
    return path

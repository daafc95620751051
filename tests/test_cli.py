"""The command line: JSON shapes, exports, the MovingAI runner against scipy, and one-line
errors with exit code 2."""

from __future__ import annotations

import json
import math
import socket
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from medagv_viz.cli import main
from medagv_viz.ward import bundled_maps_dir

MAPS = bundled_maps_dir()


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plan_json_has_the_documented_fields(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "plan", "--map", str(MAPS / "paper_100.toml"), "--json")
    assert code == 0
    data = json.loads(out)
    for key in (
        "reachable",
        "cost",
        "length_m",
        "expanded",
        "plan_ms",
        "path",
        "cells",
        "smoothed",
        "metrics",
    ):
        assert key in data
    assert data["reachable"] and data["cells"][0] == [9, 9] and data["cells"][-1] == [90, 90]
    assert len(data["smoothed"][0]) == 3
    assert data["smoothed"][0][:2] == pytest.approx(data["path"][0])


def test_plain_octile_path(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys,
        "plan",
        "--map",
        str(MAPS / "paper_100.toml"),
        "--robot-radius",
        "0",
        "--weights",
        "1,1,0,0",
        "--start",
        "2.5,2.5",
        "--goal",
        "2.5,12.5",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert data["cost"] == pytest.approx(10.0) and data["length_m"] == pytest.approx(10.0)


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_export(capsys: pytest.CaptureFixture[str], tmp_path: Path, suffix: str) -> None:
    target = tmp_path / f"path{suffix}"
    code, _, _ = run(
        capsys,
        "plan",
        "--map",
        str(MAPS / "hospital_ward.toml"),
        "--planner",
        "traditional",
        "--export",
        str(target),
    )
    assert code == 0 and target.exists()
    if suffix == ".json":
        data = json.loads(target.read_text())
        assert data["header"]["frame_id"] == "map"
        q = data["poses"][0]["pose"]["orientation"]
        assert set(q) == {"x", "y", "z", "w"}
        assert q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1.0)
    else:
        assert target.read_text().splitlines()[0] == "x,y,yaw,qx,qy,qz,qw"


def _movingai(tmp_path: Path) -> tuple[Path, list[tuple[int, int, int, int, float]]]:
    """A random .map and a .scen whose optimal lengths come from scipy's Dijkstra."""
    rng = np.random.default_rng(4)
    h, w = 24, 31
    grid = rng.random((h, w)) < 0.25
    rows = ["".join("@" if grid[r, c] else "." for c in range(w)) for r in range(h)]
    (tmp_path / "bench.map").write_text(
        f"type octile\nheight {h}\nwidth {w}\nmap\n" + "\n".join(rows) + "\n"
    )
    free = ~grid
    n = h * w
    src, dst, wts = [], [], []
    for r in range(h):
        for c in range(w):
            if not free[r, c]:
                continue
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if (dr, dc) == (0, 0) or not (0 <= rr < h and 0 <= cc < w):
                        continue
                    if not free[rr, cc] or (dr and dc and not (free[r, cc] and free[rr, c])):
                        continue
                    src.append(r * w + c)
                    dst.append(rr * w + cc)
                    wts.append(math.sqrt(2) if dr and dc else 1.0)
    dist = dijkstra(csr_matrix((wts, (src, dst)), shape=(n, n)))
    cells = np.argwhere(free)
    problems: list[tuple[int, int, int, int, float]] = []
    while len(problems) < 15:
        (r0, c0), (r1, c1) = cells[rng.integers(len(cells), size=2)]
        d = dist[r0 * w + c0, r1 * w + c1]
        if math.isfinite(d) and d > 0:
            problems.append((int(c0), int(r0), int(c1), int(r1), float(d)))
    lines = ["version 1"] + [
        f"0\tbench.map\t{w}\t{h}\t{sx}\t{sy}\t{gx}\t{gy}\t{d:.8f}" for sx, sy, gx, gy, d in problems
    ]
    (tmp_path / "bench.scen").write_text("\n".join(lines) + "\n")
    return tmp_path / "bench.scen", problems


def test_scen_matches_scipy_dijkstra(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    scen, problems = _movingai(tmp_path)
    code, out, _ = run(capsys, "scen", str(scen), "--json")
    data = json.loads(out)
    assert code == 0 and data["mismatches"] == 0 and data["count"] == len(problems)
    for row, (*_, d) in zip(data["rows"], problems, strict=True):
        assert row["found"] == pytest.approx(d, abs=1e-4)


def test_plan_with_movingai_cells(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    scen, problems = _movingai(tmp_path)
    sx, sy, gx, gy, d = problems[0]
    code, out, _ = run(
        capsys,
        "plan",
        "--map",
        str(tmp_path / "bench.map"),
        "--cells",
        "--start",
        f"{sx},{sy}",
        "--goal",
        f"{gx},{gy}",
        "--diagonal",
        str(math.sqrt(2)),
        "--robot-radius",
        "0",
        "--weights",
        "1,1,0,0",
        "--json",
    )
    assert code == 0
    assert json.loads(out)["cost"] == pytest.approx(d, abs=1e-4)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["plan", "--map", "nowhere.toml"], "nowhere.toml"),
        (["plan", "--map", str(MAPS / "paper_100.toml"), "--start", "x"], "--start"),
        (["plan", "--map", str(MAPS / "paper_100.toml"), "--start", "500,5"], "outside the map"),
        (["plan", "--map", str(MAPS / "paper_100.toml"), "--weights", "1,2"], "--weights"),
        (["plan", "--map", str(MAPS / "paper_100.toml"), "--diagonal", "3"], "--diagonal"),
        (["plan", "--map", str(MAPS / "paper_100.toml"), "--export", "/tmp/p.txt"], ".json"),
        (["simulate", "--map", str(MAPS / "paper_100.toml"), "--dt", "0"], "--dt"),
        (["compare", "--dynamic", "0..9"], "--dynamic"),
        (["replay", "missing.jsonl"], "missing.jsonl"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_start_inside_an_obstacle(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(capsys, "plan", "--map", str(MAPS / "paper_100.toml"), "--start", "30,30")
    assert code == 2 and "inside an obstacle" in err and err.count("\n") == 1


def test_serve_refuses_a_busy_port(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code, _, err = run(capsys, "serve", "--port", str(port))
    assert code == 2 and f"port {port}" in err and "busy" in err


def test_unreachable_goal_is_reported_not_raised(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "walled.map").write_text(
        "type octile\nheight 5\nwidth 5\nmap\n.....\n.@@@.\n.@.@.\n.@@@.\n.....\n"
    )
    code, out, _ = run(
        capsys,
        "plan",
        "--map",
        str(tmp_path / "walled.map"),
        "--cells",
        "--start",
        "0,0",
        "--goal",
        "2,2",
        "--robot-radius",
        "0",
        "--json",
    )
    assert code == 1 and json.loads(out)["reachable"] is False

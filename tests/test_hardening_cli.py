"""Every bad input from the command line and from files is one line on stderr naming the
option or the file (and line), exit code 2, and never a traceback (issue 10, part A)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from medagv_viz.cli import main
from medagv_viz.sessions import SessionFormatError, SessionRecorder, load_session
from medagv_viz.simulation import AddObstacle, SimConfig
from medagv_viz.ward import MAX_CELLS, WardFormatError, bundled_maps, load_ward

PAPER = bundled_maps()["paper_100"]
WEIGHTS = next(line for line in PAPER.read_text().splitlines() if line.startswith("weights ="))


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], *needles: str) -> str:
    """Run `argv`; it must fail with exit 2 and one line on stderr holding every needle."""
    code, _, err = run(capsys, *argv)
    assert code == 2, err
    assert "Traceback" not in err
    # the one-time kernel compile notice may precede the error on a fresh checkout
    lines = [line for line in err.strip().splitlines() if "compiling the planner" not in line]
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def ros_map(tmp_path: Path) -> Path:
    """A 10 x 10 m ROS map with a negative origin (as TurtleBot3's) and no places."""
    pixels = np.full((40, 40), 254, np.uint8)
    pixels[18:22, 10:30] = 0
    Image.fromarray(pixels).save(tmp_path / "room.pgm")
    path = tmp_path / "room.yaml"
    path.write_text("image: room.pgm\nresolution: 0.25\norigin: [-5.0, -5.0, 0.0]\n")
    return path


# ---------------------------------------------------------------- options


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["plan", "--robot-radius", "nan"], ["--robot-radius", "'nan'"]),
        (["plan", "--robot-radius", "inf"], ["--robot-radius", "'inf'"]),
        (["plan", "--robot-radius", "-1"], ["--robot-radius", ">= 0"]),
        (["plan", "--threat-margin", "nan"], ["--threat-margin"]),
        (["plan", "--threat-margin", "inf"], ["--threat-margin"]),
        (["plan", "--threat-margin", "-2"], ["--threat-margin"]),
        (["plan", "--diagonal", "nan"], ["--diagonal"]),
        (["plan", "--weights", "-1,1,0,0"], ["--weights", ">= 0"]),
        (["plan", "--weights", "0,1,0,0"], ["--weights", "must be > 0"]),
        (["plan", "--weights", "1,nan,0,0"], ["--weights"]),
        (["plan", "--start", "-3.5,2"], ["--start -3.5,2", "outside the map"]),
        (["plan", "--start", "nan,2"], ["--start", "finite"]),
        (["simulate", "--dt", "inf"], ["--dt", "'inf'"]),
        (["simulate", "--dt", "0"], ["--dt"]),
        (["simulate", "--dt", "nan"], ["--dt"]),
        (["simulate", "--seed", "-1"], ["--seed", "'-1'"]),
        (["simulate", "--seed=-1"], ["--seed"]),
        (["simulate", "--until", "nan"], ["--until", "'nan'"]),
        (["simulate", "--until", "-5"], ["--until", "'-5'"]),
        (["simulate", "--until", "0"], ["--until"]),
        (["simulate", "--threat-margin", "nan"], ["--threat-margin"]),
        (["simulate", "--start", "-3.5,2"], ["--start -3.5,2", "outside the map"]),
        (["compare", "--until", "nan"], ["--until"]),
        (["compare", "--seed", "-3"], ["--seed"]),
        (["serve", "--threat-margin", "nan"], ["--threat-margin"]),
        (["serve", "--seed=-1"], ["--seed"]),
        (["serve", "--port", "70000"], ["--port"]),
        (["--port", "-1"], ["--port"]),
        (["bench", "--repeat", "0"], ["--repeat"]),
        (["bench", "--sizes", "100000"], ["--sizes", "4096"]),
    ],
)
def test_bad_option_is_one_line(
    capsys: pytest.CaptureFixture[str], argv: list[str], needles: list[str]
) -> None:
    command = argv[:1] if not argv[0].startswith("-") else []
    rest = argv[len(command) :]
    needs_map = command and command[0] in ("plan", "simulate", "serve")
    one_line_error(
        capsys, [*command, *(["--map", "paper_100"] if needs_map else []), *rest], *needles
    )


@pytest.mark.parametrize("value", ["0", "nan", "-1", "inf", "3"])
def test_scen_diagonal_is_checked(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, value: str
) -> None:
    scen = tmp_path / "x.scen"
    scen.write_text("version 1\n")
    one_line_error(capsys, ["scen", str(scen), "--diagonal", value], "--diagonal", repr(value))


def test_negative_numbers_parse_as_written(
    capsys: pytest.CaptureFixture[str], ros_map: Path
) -> None:
    """`--start -3.5,-4` with a space is a value, as ROS's negative origins need."""
    code, out, err = run(
        capsys, "plan", "--map", str(ros_map), "--start", "-3.5", "--goal", "3,4", "--json"
    )
    assert code == 2 and "--start '-3.5'" in err  # one number is not a point, but it parsed
    code, out, err = run(
        capsys, "plan", "--map", str(ros_map), "--start", "-3.5,-4", "--goal", "3,4", "--json"
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["reachable"]
    # the centre of the cell holding (-3.5, -4): floor((v + 5) / 0.25) = 6 and 4
    assert data["start"] == pytest.approx([-5 + 6.5 * 0.25, -5 + 4.5 * 0.25])


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda tmp: "", "empty path"),
        (lambda tmp: (tmp / "file.txt").write_text("x") and str(tmp / "file.txt"), "is a file"),
        (lambda tmp: (tmp / "f").write_text("x") and str(tmp / "f" / "sub"), "cannot write"),
        (lambda tmp: "/proc/medagv-no-such-dir", "cannot write"),
    ],
    ids=["empty", "file", "under-a-file", "unwritable"],
)
@pytest.mark.parametrize("command", ["simulate", "serve"])
def test_record_dir_is_checked_before_running(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    make: Callable[[Path], str],
    needle: str,
    command: str,
) -> None:
    target = make(tmp_path)
    one_line_error(capsys, [command, "--map", "paper_100", "--record", target], "--record", needle)


def test_record_into_a_missing_directory_creates_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    target = tmp_path / "new" / "dir"
    code, _, err = run(
        capsys, "simulate", "--map", "paper_100", "--until", "1", "--record", str(target)
    )
    assert code == 0, err
    assert len(list(target.glob("session-*.jsonl"))) == 1


# ---------------------------------------------------------------- maps without places


@pytest.mark.parametrize("command", ["simulate", "compare", "serve"])
def test_a_map_without_places_asks_for_start_and_goal(
    capsys: pytest.CaptureFixture[str], ros_map: Path, command: str
) -> None:
    one_line_error(capsys, [command, "--map", str(ros_map)], "no 'start' place", "--start X,Y")
    one_line_error(
        capsys,
        [command, "--map", str(ros_map), "--start", "-3.5,-4"],
        "no 'goal' place",
        "--goal X,Y",
    )
    one_line_error(
        capsys,
        [command, "--map", str(ros_map), "--start", "0,0", "--goal", "3,4"],
        "--start 0,0",
        "inside a wall",
    )


def test_simulate_a_map_without_places_with_start_and_goal(
    capsys: pytest.CaptureFixture[str], ros_map: Path
) -> None:
    code, out, err = run(
        capsys,
        "simulate",
        "--map",
        str(ros_map),
        "--start",
        "-3.5,-4",
        "--goal",
        "3,4",
        "--until",
        "inf",
        "--json",
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["done"] and not data["stalled"]


def test_compare_a_map_without_places(capsys: pytest.CaptureFixture[str], ros_map: Path) -> None:
    code, out, err = run(
        capsys, "compare", "--map", str(ros_map), "--start", "-3.5,-4", "--goal", "3,4", "--json"
    )
    assert code == 0, err
    rows = json.loads(out)["rows"]
    assert len(rows) == 6 and any(r["reached"] for r in rows)  # 3 planners x raw/smoothed


# ---------------------------------------------------------------- TOML limits


def _paper_with(tmp_path: Path, old: str, new: str) -> Path:
    text = PAPER.read_text()
    assert old in text
    path = tmp_path / "ward.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "needles"),
    [
        ("width_m = 100.0", "width_m = 1e300", ["[map] .width_m", "1e+300"]),
        ("width_m = 100.0", "width_m = 1e308", ["[map] .width_m"]),
        ("resolution = 1.0", "resolution = 1e-5", ["[map] .resolution", f"{MAX_CELLS:,}"]),
        ("resolution = 1.0", "resolution = 1e-300", ["[map] .resolution", "limit"]),
        (
            "width_m = 100.0\nheight_m = 100.0",
            "width_m = 20000.0\nheight_m = 20000.0",
            ["400,000,000 cells", f"the limit is {MAX_CELLS:,}"],
        ),
        ("resolution = 1.0", "resolution = 1.0\norigin = [1e300, 0]", ["[map] .origin"]),
        ("resolution = 1.0", "resolution = 1.0\norigin = [-1e308, 0]", ["[map] .origin"]),
        ("radius = 5.0", "radius = 1e300", ["[[obstacle]] #1 .radius"]),
        ("x = 27.0", "x = 1e300", ["[[obstacle]] #1 .x"]),
        ("radius = 0.5\n", "radius = 1e300\n", ["[agv] .radius"]),
        ("threat_margin = 2.0", "threat_margin = 1e300", ["[planner] .threat_margin"]),
        (
            WEIGHTS,
            "weights = [0, 1, 0, 0]",
            ["a (cost so far) must be > 0"],
        ),
        (WEIGHTS, "weights = [1, 1e300, 0, 0]", ["[planner] .weights"]),
    ],
)
def test_toml_extremes_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, needles: list[str]
) -> None:
    path = _paper_with(tmp_path, old, new)
    with pytest.raises(WardFormatError) as info:
        load_ward(path)
    assert str(info.value).startswith(f"{path}: ")
    one_line_error(capsys, ["plan", "--map", str(path)], str(path), *needles)


def test_toml_weights_b_c_d_may_be_zero(tmp_path: Path) -> None:
    path = _paper_with(tmp_path, WEIGHTS, "weights = [1, 0, 0, 0]")
    assert load_ward(path).planner.weights == (1.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------- ROS images


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        (b"P5\n100000 100000\n255\n", "10,000,000,000 pixels"),
        (b"P5\n10000 10000\n255\n", "100,000,000 cells"),
        (b"P5\nxx yy\n255\n", "cannot read"),
        (b"P5\n10 10\n99999999\n", "cannot read"),
        (b"\x00garbage\xff" * 10, "cannot read"),
        (b"P5\n3 3\n255\nab", "cannot read"),
        (b"P5\n99999999999999999999 3\n255\n", "cannot read"),
        (b"", "cannot read"),
    ],
    ids=[
        "huge",
        "large",
        "garbage-size",
        "bad-maxval",
        "garbage",
        "truncated",
        "long-token",
        "empty",
    ],
)
def test_pgm_garbage_and_huge_headers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: bytes, needle: str
) -> None:
    (tmp_path / "m.pgm").write_bytes(body)
    path = tmp_path / "m.yaml"
    path.write_text("image: m.pgm\nresolution: 0.05\norigin: [-10, -10, 0]\n")
    line = one_line_error(capsys, ["plan", "--map", str(path)], f"{path}: image:", needle)
    if "limit" in line:
        assert f"{MAX_CELLS:,}" in line


# ---------------------------------------------------------------- session logs


@pytest.fixture
def good_log(tmp_path: Path) -> Path:
    ward = load_ward(PAPER)
    recorder = SessionRecorder.create(tmp_path / "rec", ward, SimConfig(seed=1))
    sim = recorder.simulation
    sim.submit(AddObstacle(40.0, 45.0, 2.0))
    for _ in range(20):
        sim.step()
    return recorder.close(sim.outcome())


def _lines(log: Path) -> list[dict]:
    return [json.loads(line) for line in log.read_text().splitlines()]


def _write(tmp_path: Path, lines: list) -> Path:
    path = tmp_path / "bad.jsonl"
    path.write_text("".join((x if isinstance(x, str) else json.dumps(x)) + "\n" for x in lines))
    return path


def _header_with(log: Path, **changes: object) -> list:
    lines = _lines(log)
    lines[0].update(changes)
    return lines


def _config_with(log: Path, **changes: object) -> list:
    lines = _lines(log)
    lines[0]["config"].update(changes)
    return lines


def _edit_with(log: Path, **changes: object) -> list:
    lines = _lines(log)
    lines[1]["edit"].update(changes)
    return lines


MALFORMED = {
    "config-string": (lambda log: _header_with(log, config="seed=1"), ":1:", "config"),
    "config-list": (lambda log: _header_with(log, config=[1, 2]), ":1:", "config"),
    "config-dt-zero": (lambda log: _config_with(log, dt=0), ":1:", "dt"),
    "config-dt-string": (lambda log: _config_with(log, dt="fast"), ":1:", "dt"),
    "config-seed": (lambda log: _config_with(log, seed=-1), ":1:", "seed"),
    "config-preset": (lambda log: _config_with(log, preset="fastest"), ":1:", "preset"),
    "config-planner-string": (lambda log: _config_with(log, planner="x"), ":1:", "planner"),
    "config-weights": (
        lambda log: _config_with(log, planner={"weights": [0, 1, 0, 0]}),
        ":1:",
        "weights",
    ),
    "map-number": (lambda log: _header_with(log, map=5), ":1:", "'map'"),
    "map-missing": (lambda log: _header_with(log, map="/no/such/map.toml"), ":1:", "no longer"),
    "version": (lambda log: _header_with(log, version="1"), ":1:", "version"),
    "edit-nan": (lambda log: _edit_with(log, x=float("nan")), ":2:", "not a number JSON"),
    "edit-string": (lambda log: _edit_with(log, x="left"), ":2:", "AddObstacle.x"),
    "edit-radius": (lambda log: _edit_with(log, radius=-1), ":2:", "radius"),
    "edit-not-object": (
        lambda log: [
            _lines(log)[0],
            {"type": "edit", "step": 0, "batch": 0, "edit": 5},
            *_lines(log)[2:],
        ],
        ":2:",
        "edit",
    ),
    "edit-unknown-type": (lambda log: _edit_with(log, type="Explode"), ":2:", "Explode"),
    "edit-step-bool": (
        lambda log: [_lines(log)[0], {**_lines(log)[1], "step": True}, *_lines(log)[2:]],
        ":2:",
        "step",
    ),
    "edit-step-negative": (
        lambda log: [_lines(log)[0], {**_lines(log)[1], "step": -4}, *_lines(log)[2:]],
        ":2:",
        "step",
    ),
    "end-outcome-list": (
        lambda log: [*_lines(log)[:-1], {**_lines(log)[-1], "outcome": [1]}],
        "",
        "outcome",
    ),
    "deep-json": (lambda log: [_lines(log)[0], "[" * 100_000 + "]" * 100_000], ":2:", "deeply"),
    "not-an-object": (lambda log: [_lines(log)[0], "[1, 2]"], ":2:", "JSON object"),
    "header-missing": (lambda log: _lines(log)[1:], ":1:", "'session' header"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_session_logs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good_log: Path, case: str
) -> None:
    make, where, needle = MALFORMED[case]
    path = _write(tmp_path, make(good_log))
    with pytest.raises(SessionFormatError) as info:
        load_session(path)
    assert str(info.value).startswith(f"{path}{where}"), str(info.value)
    one_line_error(capsys, ["replay", str(path)], str(path), needle)


def test_unknown_pedestrian_in_a_log_is_refused_not_raised(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], good_log: Path
) -> None:
    """A drag of a person nobody added parses, and at replay it is a refusal, not a crash."""
    lines = _lines(good_log)
    lines.insert(
        2,
        {
            "type": "edit",
            "step": 3,
            "batch": 0,
            "edit": {
                "type": "MovePedestrian",
                "name": "nobody",
                "x": 50.0,
                "y": 50.0,
                "held": True,
            },
        },
    )
    path = _write(tmp_path, lines)
    code, out, err = run(capsys, "replay", str(path), "--json")
    assert "Traceback" not in err
    assert json.loads(out)["steps" if False else "sim_time"] > 0
    assert code in (0, 1)


@pytest.mark.parametrize(
    "make",
    [
        lambda tmp: (tmp / "x.jsonl").write_bytes(bytes(range(256)) * 40) and tmp / "x.jsonl",
        lambda tmp: (
            (tmp / "x.viser").write_bytes(b"\x28\xb5\x2f\xfd" + bytes(300)) and tmp / "x.viser"
        ),
        lambda tmp: (tmp / "x.jsonl").write_bytes(b"\xff\xfe{}\n") and tmp / "x.jsonl",
        lambda tmp: tmp,
        lambda tmp: (tmp / "empty.jsonl").write_text("") == 0 and tmp / "empty.jsonl",
    ],
    ids=["binary", "viser", "not-utf8", "directory", "empty"],
)
@pytest.mark.parametrize("command", ["replay", "serve --replay"])
def test_not_a_session_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make: Callable[[Path], Path], command: str
) -> None:
    path = make(tmp_path)
    line = one_line_error(capsys, [*command.split(), str(path)], str(path))
    if path.suffix == ".viser":
        assert ".html player" in line


# ---------------------------------------------------------------- until inf, arrival


@pytest.fixture
def readme_example(tmp_path: Path) -> Path:
    """The example map of the maps README, copied from it (so the test follows the docs)."""
    text = (PAPER.parent / "README.md").read_text()
    start = text.index("```toml\n[map]") + len("```toml\n")
    path = tmp_path / "example.toml"
    path.write_text(text[start : text.index("```", start)])
    return path


def test_the_readme_example_completes_its_mission(
    capsys: pytest.CaptureFixture[str], readme_example: Path
) -> None:
    ward = load_ward(readme_example)
    gx, gy = ward.places["goal"]
    centre = ward.frame.cell_to_world(*ward.frame.world_to_cell(gx, gy))
    assert math.hypot(centre[0] - gx, centre[1] - gy) > ward.agv.radius  # the case at hand
    code, out, err = run(
        capsys, "simulate", "--map", str(readme_example), "--until", "inf", "--json"
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["done"] and data["reached"][0]["place"] == "goal"


def test_until_inf_ends_when_the_mission_cannot_progress(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, readme_example: Path
) -> None:
    walled = tmp_path / "walled.toml"
    walled.write_text(
        readme_example.read_text()
        + "\n[[wall]]\nrect = [7.5, 5.5, 10.0, 6.0]\n\n[[wall]]\nrect = [7.5, 5.5, 8.0, 8.0]\n"
    )
    code, out, err = run(capsys, "simulate", "--map", str(walled), "--until", "inf", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert not data["done"] and data["stalled"] and math.isfinite(data["sim_time"])

"""The map loaders: exact grids from tiny hand-made files, every error path, the bundled maps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from medagv_viz.ward import (
    AgvSpec,
    Circle,
    PlannerDefaults,
    Scenario,
    Stop,
    Ward,
    WardFormatError,
    bundled_maps_dir,
    load_scenarios,
    load_ward,
    movingai_cell,
)

MAPS = bundled_maps_dir()
T, F = True, False


def grid(*rows_top_first: list[bool]) -> NDArray[np.bool_]:
    """An expected `occupied` array written as it looks on screen: top row first."""
    return np.flipud(np.array(rows_top_first, dtype=bool))


def expect_error(path: Path, *fragments: str) -> pytest.ExceptionInfo[WardFormatError]:
    """Load `path` and check the error is one line that names the file and each fragment."""
    load = load_scenarios if path.suffix == ".scen" else load_ward
    with pytest.raises(WardFormatError) as info:
        load(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    for fragment in fragments:
        assert fragment in message
    return info


# --- Project TOML ------------------------------------------------------------------------

BASE_TOML = """\
[map]
name = "tiny"
width_m = 10.0
height_m = 8.0
resolution = 0.5

[[wall]]
rect = [0.0, 0.0, 10.0, 0.5]

[[wall]]
polyline = [[0.25, 0.5], [0.25, 8.0]]
thickness = 0.5

[[obstacle]]
x = 3.0
y = 3.0
radius = 1.0

[[obstacle]]
x = 5.0
y = 5.0
radius = 0.5

[[obstacle]]
x = 7.0
y = 3.0
radius = 1.5

[[unknown]]
x = 5.0
y = 2.0
radius = 0.5

[[dynamic]]
x = 8.0
y = 6.0
radius = 0.5

[places]
start = [1.0, 1.0]
goal = [9.0, 7.0]
lab = [6.0, 6.0]

[[pedestrian]]
name = "nurse"
route = [[2.0, 6.0], [8.0, 6.0]]
speed = 1.2
mode = "loop"
radius = 0.25

[agv]
radius = 0.3
sensor_range = 4.0

[planner]
preset = "traditional"
weights = [1.0, 2.0, 0.0, 3.0]
threat = "paper"
threat_margin = 1.5
turn = "deviation"
diagonal = 1.4142

[[mission]]
place = "lab"
dwell = 2.5

[[mission]]
place = "goal"
"""


def write(tmp_path: Path, text: str, name: str = "ward.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def variant(old: str, new: str) -> str:
    assert old in BASE_TOML
    return BASE_TOML.replace(old, new, 1)


def test_toml_reads_every_table(tmp_path: Path) -> None:
    path = write(tmp_path, BASE_TOML)
    ward = load_ward(path)
    assert ward.name == "tiny" and ward.source == path
    assert ward.frame.shape == (16, 20) and ward.frame.resolution == 0.5
    expected = np.zeros((16, 20), dtype=bool)
    expected[0, :] = True  # the rect along the bottom
    expected[:, 0] = True  # the polyline up the left side
    np.testing.assert_array_equal(ward.occupied, expected)
    assert ward.static_obstacles == (Circle(3, 3, 1), Circle(5, 5, 0.5), Circle(7, 3, 1.5))
    assert ward.unknown_obstacles == (Circle(5, 2, 0.5),)
    assert ward.dynamic_obstacles == (Circle(8, 6, 0.5),)
    assert ward.places == {"start": (1.0, 1.0), "goal": (9.0, 7.0), "lab": (6.0, 6.0)}
    (nurse,) = ward.pedestrians
    assert (nurse.name, nurse.route, nurse.speed, nurse.mode, nurse.radius) == (
        "nurse",
        ((2.0, 6.0), (8.0, 6.0)),
        1.2,
        "loop",
        0.25,
    )
    assert ward.agv == AgvSpec(radius=0.3, sensor_range=4.0)
    assert ward.planner == PlannerDefaults(
        preset="traditional",
        weights=(1.0, 2.0, 0.0, 3.0),
        threat="paper",
        threat_margin=1.5,
        turn="deviation",
        diagonal=1.4142,
    )
    assert ward.mission == (Stop("lab", 2.5), Stop("goal", 0.0))


def test_toml_minimal_map_takes_defaults(tmp_path: Path) -> None:
    text = "[map]\nwidth_m = 3\nheight_m = 2\nresolution = 1\n[places]\nstart = [0.5, 0.5]\n"
    ward = load_ward(write(tmp_path, text + "goal = [2.5, 1.5]\n", "plain.toml"))
    assert ward.name == "plain"
    assert ward.frame.origin == (0.0, 0.0)
    assert not ward.occupied.any()
    assert ward.agv == AgvSpec() and ward.planner == PlannerDefaults()
    assert ward.mission == (Stop("goal"),)
    assert ward.pedestrians == () and ward.static_obstacles == ()


def test_toml_rect_and_polyline_use_cell_centres_and_origin(tmp_path: Path) -> None:
    text = """\
[map]
width_m = 4.0
height_m = 3.0
resolution = 1.0
origin = [10.0, 20.0]
[[wall]]
rect = [11.0, 23.0, 10.0, 20.0]  # corners in any order: column 0
[[wall]]
polyline = [[11.5, 22.5], [13.5, 22.5]]
thickness = 0.2
[places]
start = [11.5, 20.5]
goal = [13.5, 20.5]
"""
    ward = load_ward(write(tmp_path, text))
    np.testing.assert_array_equal(
        ward.occupied,
        grid(
            [T, T, T, T],
            [T, F, F, F],
            [T, F, F, F],
        ),
    )
    assert ward.frame.cell_to_world(0, 0) == (10.5, 20.5)


@pytest.mark.parametrize(
    ("thickness", "band"),
    [(1.0, 0), (1.5, 1)],  # off-diagonal centres are 0.707 m from the diagonal
)
def test_toml_diagonal_polyline_band(tmp_path: Path, thickness: float, band: int) -> None:
    text = f"""\
[map]
width_m = 5
height_m = 5
resolution = 1
[[wall]]
polyline = [[0.5, 0.5], [4.5, 4.5]]
thickness = {thickness}
[places]
start = [4.5, 0.5]
goal = [0.5, 4.5]
"""
    ward = load_ward(write(tmp_path, text))
    rows, cols = np.indices((5, 5))
    np.testing.assert_array_equal(ward.occupied, np.abs(rows - cols) <= band)


TOML_ERRORS = [
    ("syntax", variant("width_m = 10.0", "width_m = "), "line 3, column 11: invalid TOML"),
    ("duplicate-key", variant('name = "tiny"', 'name = "tiny"\nname = "x"'), "line 3"),
    ("unknown-table", BASE_TOML + "[colour]\nwall = 1\n", "[colour]: unknown table"),
    ("top-level-key", 'title = "x"\n' + BASE_TOML, "[title]: unknown top-level key"),
    ("table-not-array", variant("[[unknown]]", "[unknown]"), "[[unknown]]: expected an array"),
    ("array-not-table", variant("[agv]", "[[agv]]"), "[agv]: expected a table"),
    ("no-map", variant("[map]", "[[dynamic]]"), "[map]: missing"),
    ("no-resolution", variant("resolution = 0.5\n", ""), "[map] .resolution: missing"),
    ("resolution-string", variant("resolution = 0.5", 'resolution = "5cm"'), ".resolution"),
    ("map-typo", variant("resolution = 0.5", "resolutoin = 0.5"), "[map] .resolutoin: unknown"),
    (
        "not-multiple",
        variant("width_m = 10.0", "width_m = 10.2"),
        "[map] .width_m: expected a whole",
    ),
    (
        "origin-shape",
        variant('name = "tiny"', "origin = [1, 2, 3]"),
        "[map] .origin: expected [x, y]",
    ),
    (
        "wall-both",
        variant("thickness = 0.5", "thickness = 0.5\nrect = [0, 0, 1, 1]"),
        "[[wall]] #2: expected exactly one of rect",
    ),
    ("wall-neither", variant("rect = [0.0, 0.0, 10.0, 0.5]", "thickness = 1"), "[[wall]] #1: exp"),
    ("rect-shape", variant("10.0, 0.5]", "10.0]"), "[[wall]] #1 .rect: expected [x0, y0, x1, y1]"),
    (
        "rect-thickness",
        variant("rect = [0.0, 0.0, 10.0, 0.5]", "rect = [0, 0, 1, 1]\nthickness = 1"),
        "[[wall]] #1 .thickness: only applies to a polyline",
    ),
    ("no-thickness", variant("thickness = 0.5\n", ""), "[[wall]] #2 .thickness: missing"),
    ("one-point", variant("[[0.25, 0.5], [0.25, 8.0]]", "[[0.25, 0.5]]"), "#2 .polyline: expected"),
    (
        "wall-covers-nothing",
        variant("rect = [0.0, 0.0, 10.0, 0.5]", "rect = [0.0, 0.0, 10.0, 0.1]"),
        "[[wall]] #1: covers no cell centre",
    ),
    ("wall-outside", variant("[0.0, 0.0, 10.0, 0.5]", "[20, 20, 30, 30]"), "#1: covers no cell"),
    ("obstacle-missing-x", variant("x = 5.0\ny = 5.0", "y = 5.0"), "[[obstacle]] #2 .x: missing"),
    ("obstacle-typo", variant("radius = 1.0", "raduis = 1.0"), "[[obstacle]] #1 .raduis: unknown"),
    (
        "obstacle-outside",
        variant("x = 7.0", "x = 70.0"),
        "[[obstacle]] #3: centre (70, 3) lies out",
    ),
    ("unknown-bool", variant("y = 2.0\nradius = 0.5", "y = 2.0\nradius = true"), "got true"),
    (
        "dynamic-zero",
        variant("y = 6.0\nradius = 0.5", "y = 6.0\nradius = 0"),
        "[[dynamic]] #1 .rad",
    ),
    (
        "no-places",
        variant("[places]\nstart = [1.0, 1.0]\ngoal = [9.0, 7.0]\nlab = [6.0, 6.0]\n", ""),
        "[places]: missing; add a [places] table",
    ),
    ("no-start", variant("start = [1.0, 1.0]\n", ""), "[places] .start: missing"),
    (
        "place-outside",
        variant("goal = [9.0, 7.0]", "goal = [9.0, 17.0]"),
        "[places] .goal: (9, 17)",
    ),
    (
        "place-in-wall",
        variant("lab = [6.0, 6.0]", "lab = [0.1, 4.0]"),
        "[places] .lab: (0.1, 4) lies",
    ),
    (
        "place-not-point",
        variant("lab = [6.0, 6.0]", 'lab = "room 5"'),
        "[places] .lab: expected [x",
    ),
    (
        "ped-mode",
        variant('mode = "loop"', 'mode = "walk"'),
        "[[pedestrian]] #1 .mode: expected one",
    ),
    (
        "ped-short",
        variant("[[2.0, 6.0], [8.0, 6.0]]", "[[2.0, 6.0]]"),
        "#1 .route: expected a list",
    ),
    ("ped-outside", variant("[8.0, 6.0]]", "[80.0, 6.0]]"), "#1 .route: point (80, 6) lies out"),
    ("ped-speed", variant("speed = 1.2", "speed = 0"), "[[pedestrian]] #1 .speed: expected a pos"),
    ("ped-name", variant('name = "nurse"', "name = 7"), "[[pedestrian]] #1 .name: expected a non"),
    (
        "ped-duplicate",
        BASE_TOML + '[[pedestrian]]\nname = "nurse"\nroute = [[2.0, 2.0]]\nmode = "manual"\n',
        '[[pedestrian]] #2 .name: duplicate name "nurse"',
    ),
    ("agv-typo", variant("sensor_range = 4.0", "sensor = 4.0"), "[agv] .sensor: unknown key"),
    ("agv-radius", variant("radius = 0.3", "radius = -0.3"), "[agv] .radius: expected a positive"),
    ("threat", variant('threat = "paper"', 'threat = "exp"'), "[planner] .threat: expected one of"),
    ("turn", variant('turn = "deviation"', 'turn = "yaw"'), "[planner] .turn: expected one of"),
    ("preset", variant('preset = "traditional"', 'preset = "rrt"'), "[planner] .preset: expected"),
    (
        "weights",
        variant("[1.0, 2.0, 0.0, 3.0]", "[1, 2, 3]"),
        "[planner] .weights: expected a list",
    ),
    ("weights-neg", variant("[1.0, 2.0, 0.0, 3.0]", "[1, 2, -3, 4]"), "[planner] .weights: exp"),
    ("diagonal", variant("diagonal = 1.4142", "diagonal = 141"), "[planner] .diagonal: expected a"),
    ("margin", variant("threat_margin = 1.5", "threat_margin = -2"), "[planner] .threat_margin"),
    ("mission-place", variant('place = "lab"', 'place = "pharmacy"'), "[[mission]] #1 .place: unk"),
    (
        "mission-dwell",
        variant("dwell = 2.5", "dwell = -1"),
        "[[mission]] #1 .dwell: expected a num",
    ),
    ("mission-no-place", variant('place = "goal"', "dwell = 1"), "[[mission]] #2 .place: missing"),
]


@pytest.mark.parametrize(
    ("text", "fragment"), [c[1:] for c in TOML_ERRORS], ids=[c[0] for c in TOML_ERRORS]
)
def test_toml_errors_name_file_and_field(tmp_path: Path, text: str, fragment: str) -> None:
    expect_error(write(tmp_path, text), fragment)


def test_toml_error_message_is_exact(tmp_path: Path) -> None:
    path = write(tmp_path, variant("radius = 1.5", "radius = -1"))
    info = expect_error(path)
    assert str(info.value) == f"{path}: [[obstacle]] #3 .radius: expected a positive number, got -1"


# --- ROS map_server ----------------------------------------------------------------------

# Shades chosen around the default thresholds: occupancy 1 - p is 1, 0, 0.498, 0.216, 0.608...
PIXELS = [
    [0, 255, 128, 255],
    [255, 255, 255, 10],
    [200, 100, 255, 0],
]


def write_ros(
    tmp_path: Path, pixels: object = PIXELS, image_file: str = "map.pgm", **keys: object
) -> Path:
    """A map.yaml and its image; a key given as None is left out of the yaml."""
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / image_file)
    doc = {"image": image_file, "resolution": 0.05, "origin": [-1.5, 2.0, 0.0], **keys}
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump({k: v for k, v in doc.items() if v is not None}))
    return path


def test_ros_trinary_flips_rows_and_keeps_origin(tmp_path: Path) -> None:
    ward = load_ward(write_ros(tmp_path))
    np.testing.assert_array_equal(
        ward.occupied,
        grid(
            [T, F, T, F],
            [F, F, F, T],
            [F, T, F, T],
        ),
    )
    assert ward.name == "map" and ward.places == {}
    assert ward.frame.shape == (3, 4) and ward.frame.resolution == 0.05
    assert ward.frame.origin == (-1.5, 2.0)
    # The image's bottom-left pixel (200: free) is cell (0, 0), at the origin.
    assert not ward.occupied[0, 0] and ward.frame.world_to_cell(-1.49, 2.01) == (0, 0)


def test_ros_negate_swaps_black_and_white(tmp_path: Path) -> None:
    ward = load_ward(write_ros(tmp_path, negate=1))
    np.testing.assert_array_equal(
        ward.occupied,
        grid(
            [F, T, T, T],
            [T, T, T, F],
            [T, T, T, F],
        ),
    )


def test_ros_scale_and_thresholds(tmp_path: Path) -> None:
    # With free_thresh 0.5 the 128 shade (occupancy 0.498) becomes free; 100 (0.608) stays out.
    ward = load_ward(write_ros(tmp_path, mode="scale", free_thresh=0.5, occupied_thresh=0.9))
    np.testing.assert_array_equal(
        ward.occupied,
        grid(
            [T, F, F, F],
            [F, F, F, T],
            [F, T, F, T],
        ),
    )


def test_ros_raw_uses_pixel_values(tmp_path: Path) -> None:
    raw = [[0, 100, 0, 50], [255, 0, 0, 0], [0, 0, 1, 100]]
    ward = load_ward(write_ros(tmp_path, raw, mode="raw", negate=1))  # raw ignores negate
    np.testing.assert_array_equal(
        ward.occupied,
        grid(
            [F, T, F, T],
            [T, F, F, F],
            [F, F, T, T],
        ),
    )


def test_ros_png_averages_channels_and_ignores_alpha(tmp_path: Path) -> None:
    rgba = [
        [[255, 255, 255, 0], [255, 0, 0, 255]],  # transparent white: free; red: p 1/3, occupied
        [[255, 255, 0, 255], [255, 255, 128, 255]],  # yellow: p 2/3, unknown; p 0.83: free
    ]
    path = tmp_path / "map.png"
    Image.fromarray(np.asarray(rgba, dtype=np.uint8), "RGBA").save(path)
    yaml_path = tmp_path / "ward.yml"
    yaml_path.write_text("image: map.png\nresolution: 1\norigin: [0, 0, 0]\n")
    np.testing.assert_array_equal(load_ward(yaml_path).occupied, grid([F, T], [T, F]))


ROS_ERRORS = [
    ("no-image", {"image": None}, "image: missing"),
    ("no-resolution", {"resolution": None}, "resolution: missing"),
    ("bad-resolution", {"resolution": -0.05}, "resolution: expected a positive number, got -0.05"),
    ("no-origin", {"origin": None}, "origin: missing"),
    ("origin-shape", {"origin": [1.0, 2.0]}, "origin: expected [x, y, yaw]"),
    (
        "rotated",
        {"origin": [0.0, 0.0, 0.5]},
        "origin: yaw 0.5 rad: rotated origins are unsupported",
    ),
    ("negate", {"negate": 2}, "negate: expected 0 or 1, got 2"),
    ("mode", {"mode": "fancy"}, 'mode: expected one of "trinary", "scale", "raw"'),
    ("threshold", {"occupied_thresh": 1.5}, "occupied_thresh: expected a number in [0, 1]"),
    ("thresholds-order", {"free_thresh": 0.7}, "free_thresh: expected at most occupied_thresh"),
    ("typo", {"occupied_tresh": 0.6}, "occupied_tresh: unknown key"),
]


@pytest.mark.parametrize(
    ("keys", "fragment"), [c[1:] for c in ROS_ERRORS], ids=[c[0] for c in ROS_ERRORS]
)
def test_ros_errors_name_yaml_and_key(
    tmp_path: Path, keys: dict[str, object], fragment: str
) -> None:
    # pixels and image file given first, so that `keys` can only be yaml keys
    expect_error(write_ros(tmp_path, PIXELS, "map.pgm", **keys), fragment)


def test_ros_missing_image_file(tmp_path: Path) -> None:
    path = write_ros(tmp_path)
    path.write_text(path.read_text().replace("map.pgm", "gone.pgm"))
    expect_error(path, "image: file not found: ", "gone.pgm")


def test_ros_image_that_is_not_an_image(tmp_path: Path) -> None:
    path = write_ros(tmp_path)
    (tmp_path / "map.pgm").write_text("not a picture")
    expect_error(path, "image: cannot read ", "as an image")


def test_ros_sixteen_bit_image(tmp_path: Path) -> None:
    path = write_ros(tmp_path, image_file="map.png")
    Image.fromarray(np.full((2, 2), 1000, dtype=np.uint16)).save(tmp_path / "map.png")
    expect_error(path, "image: unsupported pixel mode")


def test_ros_yaml_syntax_error(tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text("image: map.pgm\nresolution: [0.05\norigin: [0, 0, 0]\n")
    expect_error(path, ": line 3: invalid YAML")


def test_ros_yaml_not_a_mapping(tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text("- image\n- map.pgm\n")
    expect_error(path, ": file: expected a mapping")


# --- MovingAI ------------------------------------------------------------------------------

TINY_MAP = "type octile\nheight 3\nwidth 4\nmap\n@...\n.T.G\nSW.O\n"


def test_movingai_map_upper_left_is_file_origin(tmp_path: Path) -> None:
    ward = load_ward(write(tmp_path, TINY_MAP, "tiny.map"))
    assert ward.name == "tiny" and ward.frame.resolution == 1.0 and ward.frame.origin == (0, 0)
    np.testing.assert_array_equal(
        ward.occupied,
        grid(
            [T, F, F, F],
            [F, T, F, F],
            [F, F, F, T],
        ),
    )
    assert movingai_cell(ward, 0, 0) == (2, 0) and ward.occupied[movingai_cell(ward, 0, 0)]
    assert movingai_cell(ward, 1, 1) == (1, 1) and ward.occupied[1, 1]
    assert movingai_cell(ward, 3, 2) == (0, 3) and ward.occupied[0, 3]
    assert movingai_cell(3, 3, 0) == (2, 3)


def test_movingai_map_is_parsed_leniently(tmp_path: Path) -> None:
    text = "HEIGHT 2\r\nWidth 3\r\nMAP\r\n..@\r\n@..  \r\n\r\n\r\n"
    ward = load_ward(write(tmp_path, text, "loose.MAP"))
    np.testing.assert_array_equal(ward.occupied, grid([F, F, T], [T, F, F]))


@pytest.mark.parametrize(("x", "y"), [(0, 3), (0, -1), (4, 0), (-1, 0)])
def test_movingai_cell_outside(tmp_path: Path, x: int, y: int) -> None:
    ward = load_ward(write(tmp_path, TINY_MAP, "tiny.map"))
    with pytest.raises(ValueError, match="outside"):
        movingai_cell(ward, x, y)


MAP_ERRORS = [
    ("too-few-rows", TINY_MAP.replace("SW.O\n", ""), "line 4: expected 3 grid rows", "found 2"),
    ("too-many-rows", TINY_MAP + "....\n", "line 4: expected 3 grid rows", "found 4"),
    ("row-width", TINY_MAP.replace(".T.G", ".T."), "line 6: row has 3 cells, expected 4"),
    ("terrain", TINY_MAP.replace(".T.G", ".T#G"), "line 6: column 3: unknown terrain '#'"),
    ("non-ascii", TINY_MAP.replace(".T.G", ".Té."), "line 6: column 3: unknown terrain 'é'"),
    ("no-map-line", TINY_MAP.replace("map\n", ""), "line 4: unexpected '@...'"),
    ("map-only", "height 3\nwidth 4\n", "end of file: no 'map' line"),
    ("bad-height", TINY_MAP.replace("height 3", "height three"), "line 2: expected 'height N'"),
    ("zero-width", TINY_MAP.replace("width 4", "width 0"), "line 3: expected 'width N'"),
    ("no-width", TINY_MAP.replace("width 4\n", ""), "line 3: 'map' before 'width'"),
]


@pytest.mark.parametrize(
    ("text", "fragments"), [(c[1], c[2:]) for c in MAP_ERRORS], ids=[c[0] for c in MAP_ERRORS]
)
def test_movingai_map_errors_name_line(tmp_path: Path, text: str, fragments: tuple[str]) -> None:
    expect_error(write(tmp_path, text, "bad.map"), *fragments)


SCEN = (
    "version 1\n"
    "0\tarena.map\t49\t49\t1\t11\t1\t12\t1.00000000\n"
    "3\tarena.map\t49\t49\t2\t3\t40\t45\t55.84\n"
)


def test_scenarios_tab_separated(tmp_path: Path) -> None:
    first, second = load_scenarios(write(tmp_path, SCEN, "arena.map.scen"))
    assert first == Scenario(0, "arena.map", 49, 49, (1, 11), (1, 12), 1.0)
    assert second.bucket == 3 and second.goal == (40, 45)
    assert second.optimal_length == pytest.approx(55.84)


def test_scenarios_without_version_and_with_spaces(tmp_path: Path) -> None:
    text = "\n1 maze.map 4 3  0 0   3 2 3.82842712\n"
    (only,) = load_scenarios(write(tmp_path, text, "maze.scen"))
    assert only.start == (0, 0) and only.goal == (3, 2)
    assert movingai_cell(only.height, *only.goal) == (0, 3)


SCEN_ERRORS = [
    ("field-count", "version 1\n0\ta.map\t4\t4\t1\t1\t2\t2\n", "line 2: expected 9 fields"),
    ("not-int", "0 a.map 4 4 1 x 2 2 1.0\n", "line 1: start_y: expected an integer, got 'x'"),
    ("outside", "0 a.map 4 4 1 1 4 2 1.0\n", "line 1: goal_x: expected 0..3 (width)"),
    ("length", "0 a.map 4 4 1 1 2 2 far\n", "line 1: optimal_length: expected a number >= 0"),
    ("late-version", "0 a.map 4 4 1 1 2 2 1\nversion 1\n", "line 2: expected 9 fields"),
]


@pytest.mark.parametrize(
    ("text", "fragment"), [c[1:] for c in SCEN_ERRORS], ids=[c[0] for c in SCEN_ERRORS]
)
def test_scenario_errors_name_line(tmp_path: Path, text: str, fragment: str) -> None:
    expect_error(write(tmp_path, text, "bad.scen"), fragment)


# --- Files and suffixes -------------------------------------------------------------------


def test_unknown_suffix(tmp_path: Path) -> None:
    expect_error(write(tmp_path, "x", "ward.json"), "file name: unknown map format '.json'")


@pytest.mark.parametrize("name", ["gone.toml", "gone.yaml", "gone.map", "gone.scen"])
def test_missing_file(tmp_path: Path, name: str) -> None:
    expect_error(tmp_path / name, "file: not found")


def test_file_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin.toml"
    path.write_bytes(b'[map]\nname = "caf\xe9"\n')
    expect_error(path, "file: not UTF-8 text")


# --- The bundled maps ---------------------------------------------------------------------


def blocked_for(ward: Ward, clearance: float, circles: tuple[Circle, ...]) -> NDArray[np.bool_]:
    """Cells where a disc of radius `clearance` would touch a wall or one of the circles.

    A cell is blocked when its centre is closer than `clearance` to an occupied cell centre
    (Euclidean distance transform, metres) or to the edge of a circle.
    """
    walls = ndimage.distance_transform_edt(~ward.occupied) * ward.frame.resolution
    blocked = walls < clearance
    xs, ys = ward.frame.cell_centres()
    for c in circles:
        blocked |= np.hypot(xs - c.x, ys - c.y) < c.radius + clearance
    return blocked


def connected(ward: Ward, blocked: NDArray[np.bool_], places: list[str]) -> bool:
    """Whether the places share one 4-connected free region (8-connected without corner cuts)."""
    labels, _ = ndimage.label(~blocked)
    ids = {labels[ward.frame.world_to_cell(*ward.places[p])] for p in places}
    return len(ids) == 1 and 0 not in ids


def path_cost(ward: Ward, blocked: NDArray[np.bool_], diagonal: float = 1.41) -> float:
    """Octile shortest path cost start -> goal in cells, diagonals only beside free cells."""
    rows, cols = blocked.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    free = ~blocked
    edges = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = (
            slice(max(0, -dr), rows - max(0, dr)),
            slice(max(0, dr), rows - max(0, -dr) or None),
        )
        c0, c1 = (
            slice(max(0, -dc), cols - max(0, dc)),
            slice(max(0, dc), cols - max(0, -dc) or None),
        )
        ok = free[r0, c0] & free[r1, c1]
        if dr and dc:  # no corner cutting: both orthogonal neighbours free
            ok &= free[r1, c0] & free[r0, c1]
        edges.append((index[r0, c0][ok], index[r1, c1][ok], diagonal if dr and dc else 1.0))
    src = np.concatenate([e[0] for e in edges])
    dst = np.concatenate([e[1] for e in edges])
    cost = np.concatenate([np.full(len(e[0]), e[2]) for e in edges])
    graph = coo_matrix((cost, (src, dst)), shape=(rows * cols, rows * cols)).tocsr()
    start = index[ward.frame.world_to_cell(*ward.places["start"])]
    goal = index[ward.frame.world_to_cell(*ward.places["goal"])]
    return float(dijkstra(graph, directed=False, indices=start)[goal])


def test_paper_map_matches_the_paper() -> None:
    ward = load_ward(MAPS / "paper_100.toml")
    assert ward.frame.shape == (100, 100) and ward.frame.resolution == 1.0
    assert ward.frame.world_to_cell(*ward.places["start"]) == (9, 9)
    assert ward.frame.world_to_cell(*ward.places["goal"]) == (90, 90)
    assert not ward.occupied.any()
    assert 15 <= len(ward.static_obstacles) <= 25
    assert all(2 <= c.radius <= 6 for c in ward.static_obstacles)
    assert len(ward.dynamic_obstacles) == 4
    assert all(2 <= c.radius <= 3 for c in ward.dynamic_obstacles)
    assert ward.agv == AgvSpec(radius=0.5, max_speed=2.0, sensor_range=8.0)
    assert ward.planner.weights == (1.0, 1.0, 0.5, 0.1) and ward.planner.threat_margin == 2.0
    assert ward.mission == (Stop("goal"),)


def test_paper_map_blocks_the_diagonal_but_leaves_a_margin() -> None:
    ward = load_ward(MAPS / "paper_100.toml")
    t = np.linspace(0.0, 1.0, 1000)[:, None]
    (sx, sy), (gx, gy) = ward.places["start"], ward.places["goal"]
    line = np.hstack((sx + t * (gx - sx), sy + t * (gy - sy)))
    hits = [
        c
        for c in ward.static_obstacles
        if np.hypot(line[:, 0] - c.x, line[:, 1] - c.y).min() < c.radius + ward.agv.radius
    ]
    assert len(hits) >= 3
    clearance = ward.agv.radius + ward.planner.threat_margin
    assert connected(ward, blocked_for(ward, clearance, ward.static_obstacles), ["start", "goal"])


def test_paper_map_each_dynamic_obstacle_forces_a_detour() -> None:
    ward = load_ward(MAPS / "paper_100.toml")
    costs = [
        path_cost(
            ward,
            blocked_for(ward, ward.agv.radius, ward.static_obstacles + ward.dynamic_obstacles[:k]),
        )
        for k in range(5)
    ]
    assert all(math.isfinite(c) for c in costs)
    assert all(after > before + 0.5 for before, after in zip(costs, costs[1:], strict=False))


def test_hospital_ward_layout() -> None:
    ward = load_ward(MAPS / "hospital_ward.toml")
    assert ward.frame.shape == (250, 400) and ward.frame.resolution == 0.1
    assert {"start", "conveyor", "lab", "goal"} <= set(ward.places)
    assert ward.places["goal"] == ward.places["lab"]
    assert ward.mission == (Stop("conveyor", 5.0), Stop("lab", 0.0))
    assert len(ward.pedestrians) == 10
    assert all(0.6 <= p.speed <= 1.4 and p.radius == 0.3 for p in ward.pedestrians)
    assert {p.mode for p in ward.pedestrians} <= {"bounce", "loop"}
    assert ward.agv.radius == 0.35 and ward.agv.sensor_range == 3.0 and ward.agv.max_speed == 1.0
    assert ward.planner.weights == (1.0, 1.0, 0.5, 0.1) and ward.planner.threat_margin == 0.6
    assert ward.static_obstacles == () and ward.dynamic_obstacles == ()


def test_hospital_construction_blocks_the_straight_way() -> None:
    ward = load_ward(MAPS / "hospital_ward.toml")
    (site,) = ward.unknown_obstacles
    assert 1.0 <= site.radius <= 1.2
    (sx, sy), (cx, cy) = ward.places["start"], ward.places["conveyor"]
    t = np.clip(
        ((site.x - sx) * (cx - sx) + (site.y - sy) * (cy - sy)) / ((cx - sx) ** 2 + (cy - sy) ** 2),
        0,
        1,
    )
    assert math.hypot(sx + t * (cx - sx) - site.x, sy + t * (cy - sy) - site.y) < site.radius


@pytest.mark.parametrize(
    ("clearance", "why"),
    [(0.35, "the AGV's radius"), (0.75, "every door and the detour are at least 1.5 m wide")],
)
def test_hospital_places_are_reachable(clearance: float, why: str) -> None:
    ward = load_ward(MAPS / "hospital_ward.toml")
    assert ward.agv.radius <= clearance
    blocked = blocked_for(ward, clearance, ward.unknown_obstacles)
    assert connected(ward, blocked, ["start", "conveyor", "lab"]), why


def test_hospital_pedestrian_routes_stay_in_free_space() -> None:
    ward = load_ward(MAPS / "hospital_ward.toml")
    walls = ndimage.distance_transform_edt(~ward.occupied) * ward.frame.resolution
    for person in ward.pedestrians:
        route = person.route + ((person.route[0],) if person.mode == "loop" else ())
        for (x0, y0), (x1, y1) in zip(route, route[1:], strict=False):
            for t in np.linspace(0.0, 1.0, 200):
                cell = ward.frame.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
                assert walls[cell] >= person.radius + ward.frame.resolution, person.name

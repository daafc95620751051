"""The scene layer in a real browser: it renders, clicks map to the floor, updates show up."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
import viser
from browser import (
    canvas_is_blank,
    canvas_pixels,
    click_world,
    drag_world,
    open_viser,
    save_canvas,
    wait_for,
    world_to_canvas,
)
from playwright.sync_api import Page

from medagv_viz.app._legend import (
    layouts_beside,
    legend_image,
    legend_layout,
    legend_swatches,
)
from medagv_viz.app._scene import (
    CAMERA_FOV,
    FLOOR_RGB,
    PANEL_PX,
    WardScene,
    fitted_camera,
    frame_box,
    occupied_boxes,
    threat_image,
    union,
    wall_mesh,
)
from medagv_viz.app._wavefront import SLICES, WAVE_LOWERED_RGB, WAVE_RAISED_RGB, cell_boxes
from medagv_viz.ward import Circle, GridFrame, Ward

SCREENSHOT = "/tmp/scene.png"


def small_ward() -> Ward:
    """20 m x 12 m at 0.1 m: outer walls, a partition with a door, a pillar, two circles."""
    frame = GridFrame(rows=120, cols=200, resolution=0.1)
    occ = np.zeros(frame.shape, dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[:, 119:122] = True
    occ[50:70, 119:122] = False  # door
    occ[80:95, 40:60] = True  # a 2 m x 1.5 m block
    return Ward(
        name="test ward",
        frame=frame,
        occupied=occ,
        static_obstacles=(Circle(8.0, 3.0, 0.4), Circle(16.0, 9.0, 0.6)),
        places={"start": (2.0, 2.0), "lab": (17.5, 3.0)},
    )


@pytest.fixture
def scene() -> Iterator[WardScene]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    ward_scene = WardScene(server, small_ward())
    ward_scene.set_agv(4.0, 6.0, 0.5)
    ward_scene.set_pedestrians(
        np.array([[14.0, 3.0], [15.5, 6.0]]), np.array([0.3, 0.3]), np.array([0.8, 0.8])
    )
    ward_scene.set_circles("discovered", [Circle(7.5, 10.0, 0.5)])
    ward_scene.set_paths(
        np.array([[4.0, 6.0], [8.0, 6.0], [12.0, 6.0], [16.0, 4.0], [17.5, 3.0]]),
        np.array([[4.0, 6.0], [8.0, 6.1], [12.0, 5.8], [16.0, 4.1], [17.5, 3.0]]),
    )
    yield ward_scene
    server.stop()


def test_scene_renders_and_follows_set_agv(page: Page, scene: WardScene) -> None:
    """The first frame shows the ward; a later `set_agv` moves the AGV on screen."""
    client = open_viser(page, scene.server.get_port(), scene.server)
    assert client is not None
    wait_for(lambda: not canvas_is_blank(page), 10.0, "the canvas to show the ward")
    save_canvas(page, SCREENSHOT)

    def patch() -> np.ndarray:
        u, v = world_to_canvas(client, page, 10.0, 9.0)
        pixels = canvas_pixels(page)
        return pixels[int(v) - 25 : int(v) + 25, int(u) - 25 : int(u) + 25].astype(np.int16)

    before = patch()
    scene.set_agv(10.0, 9.0, 1.2)
    wait_for(lambda: np.abs(patch() - before).max(axis=2).mean() > 20, 10.0, "the AGV at (10, 9)")


def test_floor_click_reaches_the_floor_point(page: Page, scene: WardScene) -> None:
    hits: list[tuple[float, float] | None] = []
    clicked = threading.Event()

    @scene.server.scene.on_click()  # before the page loads: the client learns of it on connect
    def _(event: viser.SceneClickEvent) -> None:
        hits.append(scene.floor_point(event.ray_origin, event.ray_direction))
        clicked.set()

    client = open_viser(page, scene.server.get_port(), scene.server)
    assert client is not None

    target = (13.0, 8.5)
    click_world(page, client, *target)
    assert clicked.wait(10.0), "the click never reached the server"
    assert hits[0] is not None
    assert np.hypot(hits[0][0] - target[0], hits[0][1] - target[1]) < 0.2


def test_dragging_a_pedestrian_reports_floor_positions(page: Page, scene: WardScene) -> None:
    client = open_viser(page, scene.server.get_port(), scene.server)
    assert client is not None
    wait_for(lambda: not canvas_is_blank(page), 10.0, "the first frame")
    moves: list[tuple[int, float, float, str]] = []
    ended = threading.Event()

    @scene.on_pedestrian_drag
    def _(index: int, x: float, y: float, phase: str) -> None:
        moves.append((index, x, y, phase))
        if phase == "end":
            ended.set()

    drag_world(page, client, (14.0, 3.0, 1.0), (12.0, 4.5, 1.0))
    assert ended.wait(10.0), f"no drag end; got {moves}"
    index, x, y = moves[-1][:3]
    assert index == 0
    assert np.hypot(x - 12.0, y - 4.5) < 0.3
    assert moves[0][3] == "start"
    assert scene.pick_pedestrian(x, y) == 0


# Server-side checks: no browser, milliseconds each.


def test_wall_boxes_tile_the_occupied_cells_exactly() -> None:
    ward = small_ward()
    boxes = occupied_boxes(ward.occupied)
    cover = np.zeros(ward.frame.shape, dtype=int)
    for r0, r1, c0, c1 in boxes:
        cover[r0:r1, c0:c1] += 1
    assert np.array_equal(cover, ward.occupied.astype(int))
    assert len(boxes) <= 8
    mesh = wall_mesh(ward.frame, ward.occupied, 1.0)
    assert len(mesh.faces) == 10 * len(boxes)
    assert np.allclose(mesh.bounds, [[0.0, 0.0, 0.0], [20.0, 12.0, 1.0]])


def test_floor_point_rejects_misses(scene: WardScene) -> None:
    assert scene.floor_point((5.0, 5.0, 40.0), (0.0, 0.0, -1.0)) == (5.0, 5.0)
    assert scene.floor_point((5.0, 5.0, 40.0), (0.0, 0.0, 1.0)) is None  # looks up
    assert scene.floor_point((5.0, 5.0, 40.0), (1.0, 0.0, 0.0)) is None  # parallel
    assert scene.floor_point((25.0, 5.0, 40.0), (0.0, 0.0, -1.0)) is None  # off the map


def test_wavefront_replays_slice_by_slice_holds_then_fades(scene: WardScene) -> None:
    cols = scene.frame.cols
    cells = 40 * cols + np.arange(30, 90)  # a row of 60 cells in expansion order
    raised = np.arange(60) % 3 == 0
    layer = scene.wavefront
    layer.hold, layer.fade = 5.0, 1.0
    scene.wavefront.show(cells, raised, np.array([[41, 30], [41, 31]]), replay=3.0, now=100.0)
    assert layer.cells == 60
    assert layer._visible[0] and not any(layer._visible[1:])  # the first slice only
    scene.tick(101.6)
    assert sum(layer._visible[:SLICES]) == 7 and not layer._visible[SLICES]
    scene.tick(103.1)  # replay over: every slice and the path band
    assert all(layer._visible[g] for g in range(SLICES + 1) if layer.nodes()[g])
    scene.tick(107.9)  # held for 5 s after the replay
    opacity = scene.opacity["wavefront"]
    assert all(n.opacity == opacity for nodes in layer.nodes() for n in nodes)
    scene.tick(108.6)  # halfway through the fade
    assert all(
        n.opacity is not None and 0 < n.opacity < opacity for nodes in layer.nodes() for n in nodes
    )
    scene.tick(109.2)
    assert not layer.showing
    scene.wavefront.replay(2.0, now=200.0)
    assert layer._visible[0] and not layer._visible[SLICES]


def test_wavefront_meshes_cover_exactly_the_expanded_cells(scene: WardScene) -> None:
    """Every expanded cell is drawn once, in the colour of its last expansion."""
    rng = np.random.default_rng(3)
    frame = scene.frame
    cells = rng.integers(0, frame.rows * frame.cols, 3000)
    raised = rng.random(3000) < 0.3
    scene.wavefront.show(cells, raised)
    drawn: dict[tuple[int, int], list[tuple[int, ...]]] = {}
    for nodes in scene.wavefront.nodes():
        for node in nodes:
            quads = node.vertices.reshape(-1, 4, 3)
            for quad in quads:
                (x0, y0), (x1, y1) = quad[:, :2].min(axis=0), quad[:, :2].max(axis=0)
                for row in range(round(y0 / frame.resolution), round(y1 / frame.resolution)):
                    for col in range(round(x0 / frame.resolution), round(x1 / frame.resolution)):
                        drawn.setdefault((row, col), []).append(tuple(node.color))
    last = {int(c): bool(r) for c, r in zip(cells, raised, strict=True)}  # later ones win
    assert sorted(drawn) == sorted(divmod(c, frame.cols) for c in last)
    for (row, col), colours in drawn.items():
        expected = WAVE_RAISED_RGB if last[row * frame.cols + col] else WAVE_LOWERED_RGB
        assert colours == [expected]


def test_cell_boxes_tile_a_label_grid() -> None:
    rng = np.random.default_rng(7)
    labels = rng.integers(0, 4, (37, 53)) * (rng.random((37, 53)) < 0.6)
    labels[9:21, 4:31] = 0
    labels[10:20, 5:30] = 2  # an isolated block: one box
    flat = np.flatnonzero(labels)
    boxes, lab = cell_boxes(flat, labels.reshape(-1)[flat], labels.shape[1])
    cover = np.zeros(labels.shape, dtype=int)
    for (r0, r1, c0, c1), value in zip(boxes, lab, strict=True):
        assert (labels[r0:r1, c0:c1] == value).all()
        cover[r0:r1, c0:c1] += 1
    assert np.array_equal(cover, (labels != 0).astype(int))
    assert [10, 20, 5, 30] in boxes.tolist()


def test_pedestrian_count_changes_and_picking(scene: WardScene) -> None:
    scene.set_pedestrians(np.array([[2.0, 2.0], [5.0, 5.0], [8.0, 2.0]]), np.full(3, 0.3))
    assert scene.pick_pedestrian(5.1, 5.1) == 1
    assert scene.pick_pedestrian(3.5, 3.5) is None
    scene.set_pedestrians(np.empty((0, 2)), np.empty(0))
    assert scene.pick_pedestrian(5.0, 5.0) is None


@pytest.mark.parametrize("size", [(1600, 950), (1000, 700), (600, 900), (2400, 700)])
def test_fitted_camera_puts_the_whole_map_and_legend_left_of_the_panel(
    size: tuple[int, int],
) -> None:
    """Project the corners of the map and of its legend through a pinhole camera at the
    fitted pose: all of them land inside the canvas and, when the canvas can spare the
    panel's width, left of the panel."""
    width, height = size
    frame = small_ward().frame
    legend = legend_layout(frame).box
    position, look_at = fitted_camera(union(frame_box(frame), legend), width, height)
    assert np.allclose(position[:2], look_at[:2], atol=1e-2)  # straight down
    focal = height / 2 / np.tan(CAMERA_FOV / 2)
    free = width - PANEL_PX if width >= 2 * PANEL_PX else width
    x0, y0 = frame.origin
    for box in ((x0, y0, x0 + frame.width_m, y0 + frame.height_m), legend):
        for x in (box[0], box[2]):
            for y in (box[1], box[3]):
                u = width / 2 + focal * (x - position[0]) / position[2]
                v = height / 2 - focal * (y - position[1]) / position[2]
                assert 0 < u < free and 0 < v < height, (x, y, u, v)


@pytest.mark.parametrize("shape", [(120, 200), (400, 400), (300, 100)])
def test_the_legend_is_sized_in_metres_and_lies_beside_the_map(shape: tuple[int, int]) -> None:
    """The same extent at two resolutions gives the same legend; it never overlaps the map;
    it sits where the fitted view of map and legend is largest of the two sides tried."""
    rows, cols = shape
    fine, coarse = GridFrame(rows, cols, 0.05), GridFrame(rows // 2, cols // 2, 0.1)
    layout = legend_layout(fine)
    assert layout == legend_layout(coarse)
    x0, y0, x1, y1 = layout.box
    assert x0 >= fine.width_m or y1 <= 0.0  # right of the map or below it
    ward = frame_box(fine)

    def spans(box: tuple[float, float, float, float]) -> float:
        """Metres the fitted view spans at 1600 x 950 (fitted_camera's own height, scaled)."""
        return float(fitted_camera(box, 1600, 950)[0][2])

    chosen = spans(union(ward, layout.box))
    w, h = layout.width_m, layout.height_m
    for other in layouts_beside(ward, w, h, layout.em):
        assert chosen <= spans(union(ward, other.box)) + 1e-9
    image = legend_image(layout, 15.0)
    assert image.shape[0] / image.shape[1] == pytest.approx(h / w, rel=0.02)  # not stretched


def test_the_legend_threat_scale_is_the_maps_own_colours_over_the_floor() -> None:
    """The gradient at 3 %, 50 % and 97 % of its length lies between the threat image's own
    colours for J a few % either side of that share of the largest J (the ramp is monotone),
    blended over the floor as the browser blends them; the infinite swatch is the image's
    colour for inf."""
    top = 15.0
    shares = np.array([0.001, 0.06, 0.47, 0.53, 0.94, 1.0, np.inf])
    rgba = threat_image(shares[None, :] * top).astype(float)[0]
    alpha = rgba[:, 3:] / 255
    over = np.round(alpha * rgba[:, :3] + (1 - alpha) * np.array(FLOOR_RGB))
    swatches = {name: rgb for name, _, rgb in legend_swatches(legend_layout(small_ward().frame))}
    for name, (lo, hi) in (("3%", (0, 1)), ("50%", (2, 3)), ("97%", (4, 5))):
        low, high = np.minimum(over[lo], over[hi]), np.maximum(over[lo], over[hi])
        colour = np.array(swatches[f"threat J at {name}"])
        assert np.all(colour >= low - 1) and np.all(colour <= high + 1), (name, colour, low, high)
    assert tuple(swatches["infinite threat"]) == tuple(over[6])


def test_layer_opacity_fades_the_threat_map_and_the_paths_on_screen(
    page: Page, scene: WardScene
) -> None:
    """Opacity 0 leaves the floor as it is without the layer; opacity 1 shows it."""
    client = open_viser(page, scene.server.get_port(), scene.server)
    assert client is not None
    wait_for(lambda: not canvas_is_blank(page), 10.0, "the first frame")

    def patch(x: float, y: float, half: int = 4) -> np.ndarray:
        u, v = world_to_canvas(client, page, x, y)
        pixels = canvas_pixels(page).astype(np.int16)
        return pixels[int(v) - half : int(v) + half, int(u) - half : int(u) + half]

    def settled(x: float, y: float, like: np.ndarray, close: bool) -> bool:
        diff = float(np.abs(patch(x, y, len(like) // 2) - like).max(axis=2).mean())
        return diff < 6 if close else diff > 25

    def steady(x: float, y: float, half: int = 4) -> np.ndarray:
        """The patch once two looks 0.3 s apart agree (the first frame may precede the
        floor's texture on a loaded machine)."""
        last = [patch(x, y, half)]

        def same() -> bool:
            time.sleep(0.3)
            now = patch(x, y, half)
            agree = float(np.abs(now - last[0]).max(axis=2).mean()) < 2
            last[0] = now
            return agree

        wait_for(same, 10.0, "a steady view")
        return last[0]

    bare = steady(6.0, 9.0)  # open floor: no path, no circle
    threat = np.zeros(scene.frame.shape)
    threat[80:100, 50:70] = 15.0  # a 2 m x 2 m block of high threat around (6, 9)
    scene.set_threat(threat)
    scene.layers["threat"].visible = True
    wait_for(lambda: settled(6.0, 9.0, bare, close=False), 10.0, "the threat block")
    scene.set_layer_opacity("threat", 0.0)
    wait_for(lambda: settled(6.0, 9.0, bare, close=True), 10.0, "the threat faded out")
    scene.set_layer_opacity("threat", 1.0)
    wait_for(lambda: settled(6.0, 9.0, bare, close=False), 10.0, "the threat back")

    floor = patch(10.0, 3.0, half=2)  # open floor, like the path's surroundings
    on_path = patch(10.0, 6.0, half=2)
    assert np.abs(on_path - floor).max(axis=2).mean() > 25  # the path shows
    scene.set_layer_opacity("paths", 0.0)
    wait_for(lambda: settled(10.0, 6.0, floor, close=True), 10.0, "the paths faded out")

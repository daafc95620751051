"""The scene layer in a real browser: it renders, clicks map to the floor, updates show up."""

from __future__ import annotations

import threading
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

from medagv_viz.app._scene import WardScene, occupied_boxes, wall_mesh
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
    index, x, y, _ = moves[-1]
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


def test_wavefront_replays_then_fades_out(scene: WardScene) -> None:
    xy = np.column_stack((np.linspace(3.0, 9.0, 50), np.full(50, 4.0)))
    raised = np.arange(50) % 2 == 0
    scene.set_wavefront(xy, raised, now=100.0)
    scene.wavefront_until(10, now=100.0)
    cloud = scene._wave
    assert cloud.visible and cloud.points.shape == (10, 3)
    fresh = cloud.colors.copy()
    scene.tick(100.0 + scene.wavefront_fade / 2)
    assert np.abs(cloud.colors.astype(int) - fresh).max() > 20  # halfway to the floor colour
    scene.tick(100.0 + scene.wavefront_fade + 0.01)
    assert not cloud.visible


def test_pedestrian_count_changes_and_picking(scene: WardScene) -> None:
    scene.set_pedestrians(np.array([[2.0, 2.0], [5.0, 5.0], [8.0, 2.0]]), np.full(3, 0.3))
    assert scene.pick_pedestrian(5.1, 5.1) == 1
    assert scene.pick_pedestrian(3.5, 3.5) is None
    scene.set_pedestrians(np.empty((0, 2)), np.empty(0))
    assert scene.pick_pedestrian(5.0, 5.0) is None

"""The paper's claim on realistic SLAM maps: a hospital floor plan rendered at 0.05 m with
map_saver's shades, ragged walls, speckles and unknown patches, loaded as a ROS map."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage

from medagv_viz.paths import path_metrics, smooth_path
from medagv_viz.planning import AStar, CostField, CostModel
from medagv_viz.ward import GridFrame, load_ward

RES = 0.05


Point = tuple[float, float]


def floor_plan(
    seed: int, width_m: float = 40.0, height_m: float = 24.0, specks: float = 4e-4
) -> tuple[NDArray[np.uint8], Point, Point]:
    """A SLAM-like map_saver image (top row first) of a corridor with five rooms either side.

    Free 254, occupied 0, unknown 205 (also outside the building and in blobs inside rooms:
    glass, beds the lidar saw under); wall edges lose and gain pixels at random; free floor
    carries speckles (single pixels, some grown to 3 x 3). Doorways stay clean, as a robot
    that mapped the floor drove through them. Returns (image, start, goal) in metres.
    """
    rng = np.random.default_rng(seed)
    rows, cols = round(height_m / RES), round(width_m / RES)
    occ = np.zeros((rows, cols), bool)  # row 0 at the bottom
    unknown = np.ones((rows, cols), bool)
    doors = np.zeros((rows, cols), bool)

    def cells(x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice]:
        return slice(round(y0 / RES), round(y1 / RES)), slice(round(x0 / RES), round(x1 / RES))

    t, m = 0.15, 1.0
    unknown[cells(m, m, width_m - m, height_m - m)] = False
    for box in (
        (m - t, m - t, width_m - m + t, m),
        (m - t, height_m - m, width_m - m + t, height_m - m + t),
        (m - t, m - t, m, height_m - m + t),
        (width_m - m, m - t, width_m - m + t, height_m - m + t),
    ):
        occ[cells(*box)] = True
    cy0, cy1 = height_m / 2 - 1.5, height_m / 2 + 1.5  # a 3 m corridor
    occ[cells(m, cy0 - t, width_m - m, cy0)] = True
    occ[cells(m, cy1, width_m - m, cy1 + t)] = True
    room_w = (width_m - 2 * m) / 5
    for i in range(5):
        x0 = m + i * room_w
        if i > 0:
            occ[cells(x0 - t / 2, m, x0 + t / 2, cy0)] = True
            occ[cells(x0 - t / 2, cy1, x0 + t / 2, height_m - m)] = True
        for y0, y1 in ((cy0 - t, cy0), (cy1, cy1 + t)):
            door = x0 + rng.uniform(1.0, room_w - 2.2)
            occ[cells(door, y0, door + 1.2, y1)] = False
            doors[cells(door, y0 - 0.6, door + 1.2, y1 + 0.6)] = True
        for y_lo, y_hi in ((m + 0.3, m + 1.2), (height_m - m - 1.2, height_m - m - 0.3)):
            for _ in range(2):  # beds and benches along the outer walls
                fx = x0 + rng.uniform(0.5, room_w - 2.5)
                occ[cells(fx, y_lo, fx + 2.0, y_hi)] = True
        for y_lo, y_hi in ((m + 1.5, cy0 - 1.8), (cy1 + 1.0, height_m - m - 2.3)):
            for _ in range(2):  # unknown patches inside the room
                px, py = x0 + rng.uniform(0.8, room_w - 1.5), rng.uniform(y_lo, y_hi)
                yy, xx = np.mgrid[0:16, 0:16]
                blob = (xx - 8) ** 2 / rng.uniform(20, 64) + (yy - 8) ** 2 / rng.uniform(20, 64)
                r0, c0 = round(py / RES), round(px / RES)
                unknown[r0 : r0 + 16, c0 : c0 + 16] |= blob < 1
    edge = occ & ~ndimage.binary_erosion(occ)
    rim = ndimage.binary_dilation(occ) & ~occ & ~doors
    occ = (occ & ~(edge & (rng.random(occ.shape) < 0.25))) | (rim & (rng.random(occ.shape) < 0.3))
    free = ~occ & ~unknown & ~doors
    dots = free & (rng.random(occ.shape) < specks)
    dots |= ndimage.binary_dilation(dots & (rng.random(occ.shape) < 0.3)) & free
    occ |= dots
    image = np.full((rows, cols), 254, np.uint8)
    image[unknown & ~occ] = 205
    image[occ] = 0
    return image[::-1], (m + room_w / 2, m + 3.0), (width_m - m - room_w / 2, height_m - m - 3.0)


def write_ros_map(folder: Path, seed: int, **options: float) -> tuple[Path, Point, Point]:
    """The floor plan as map_saver writes it: a PGM and a yaml with its thresholds."""
    image, start, goal = floor_plan(seed, **options)
    Image.fromarray(image, mode="L").save(folder / f"floor{seed}.pgm")
    yaml = folder / f"floor{seed}.yaml"
    yaml.write_text(
        f"image: floor{seed}.pgm\nresolution: {RES}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return yaml, start, goal


def _free_near(field: CostField, xy: tuple[float, float]) -> tuple[int, int]:
    """The free cell nearest to a point, with some room around it (a speck may sit there)."""
    clear = np.argwhere(~ndimage.binary_dilation(field.blocked, iterations=6))
    here = np.array(field.frame.world_to_cell(*xy))
    row, col = clear[np.argmin(np.abs(clear - here).sum(axis=1))]
    return int(row), int(col)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_improved_turns_less_and_meets_less_threat_on_a_slam_map(tmp_path: Path, seed: int) -> None:
    path, start, goal = write_ros_map(tmp_path, seed)
    ward = load_ward(path)
    assert ward.frame.resolution == RES and ward.occupied.shape == (480, 800)
    ruler = CostField(ward.frame, ward.occupied, CostModel(d=1.0, robot_radius=ward.agv.radius))
    measured = {}
    for preset in ("traditional", "improved"):
        field = CostField(
            ward.frame, ward.occupied, CostModel.preset(preset, ward.planner, ward.agv.radius)
        )
        s, g = _free_near(field, start), _free_near(field, goal)
        result = AStar(field).plan(s, g, math.pi / 2)
        assert result.reachable
        smoothed = smooth_path(result.points, field, start_heading=math.pi / 2)
        measured[preset] = (path_metrics(result.points, ruler), path_metrics(smoothed.xy, ruler))
    for i, kind in enumerate(("raw", "smoothed")):
        imp, trad = measured["improved"][i], measured["traditional"][i]
        assert imp.heading_change_deg < trad.heading_change_deg, (kind, imp, trad)
        assert imp.threat_exposure < trad.threat_exposure, (kind, imp, trad)


def test_specks_block_but_radiate_no_threat() -> None:
    frame = GridFrame(60, 60, RES)
    occ = np.zeros(frame.shape, bool)
    occ[30, 10] = True  # a speck
    occ[25:35, 40:50] = True  # a 0.5 m box
    model = CostModel(d=1.0, threat_margin=0.5, robot_radius=0.2)
    field = CostField(frame, occ, model)
    rr, cc = np.mgrid[0:60, 0:60]
    near_speck = np.hypot(rr - 30, cc - 10) * RES
    assert field.blocked[near_speck < 0.2 - RES].all()  # inflated like any obstacle
    ring = (near_speck > 0.3) & (near_speck < 0.6) & (cc < 25)
    assert (field.threat[ring] == 0).all()
    beside_box = field.threat[30, 54:58]  # 0.2-0.35 m from the box's surface
    assert (beside_box > 0).all() and np.isfinite(beside_box).all()
    plain = CostField(frame, occ, replace(model, speck_area=0.0))
    assert (plain.threat[ring] > 0).any()
    np.testing.assert_array_equal(plain.blocked, field.blocked)

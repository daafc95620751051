"""The live view's 3D scene: the ward, obstacles, AGV, pedestrians, paths and the wavefront.

Drawing only: the scene takes plain numpy arrays (world metres on the z = 0 floor, REP-103:
x east, y north, yaw counter-clockwise) and imports nothing from the simulation. Every node
is added once in `__init__`; updates assign handle properties, which viser merges and sends
in ~1/60 s windows, so a frame of AGV + pedestrians costs about 1 ms; the wavefront is sent
once per replan (see `_wavefront`).
Layers hang under one group node each (`layers`), so a panel can toggle `.visible` without
fighting the scene, which hides and shows the leaf nodes itself (e.g. an empty path).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np
import trimesh
import viser
from numpy.typing import ArrayLike, NDArray

from medagv_viz.app._assets import FOOTPRINT_RADIUS, agv_glb_bytes
from medagv_viz.app._scopes import Scope, ScopeKey, atomic_all, client_scope, shared_scope
from medagv_viz.app._wavefront import WavefrontLayer
from medagv_viz.ward import Circle, GridFrame, Ward

CircleKind = Literal["map", "static", "discovered", "dynamic"]
"""Circle layers: the map's own circles, user-added ones, revealed unknown obstacles (the
construction site) and the paper's dynamic (black) circles."""

DragPhase = Literal["start", "update", "end"]
PedestrianDragCallback = Callable[[int, float, float, DragPhase], None]
"""`callback(index, x, y, phase)`: pedestrian `index` is being dragged to world (x, y)."""
FloorDragCallback = Callable[[viser.ClientHandle, float, float, DragPhase], None]
"""`callback(client, x, y, phase)`: a browser drags across the floor, now at world (x, y)."""

RGB = tuple[int, int, int]
Box = tuple[float, float, float, float]
"""An axis-aligned world rectangle: x0, y0, x1, y1 (metres)."""

FLOOR_RGB: RGB = (246, 246, 243)
WALL_RGB: RGB = (62, 68, 82)
_GRID_LINE_RGB: RGB = (228, 229, 224)
CIRCLE_RGB: dict[CircleKind, RGB] = {
    "map": (112, 40, 150),
    "static": (150, 50, 190),
    "discovered": (225, 100, 10),
    "dynamic": (30, 30, 32),
}
PEDESTRIAN_RGB: RGB = (10, 135, 115)
_HEAD_RGB: RGB = (200, 140, 100)
PLACE_RGB: RGB = (25, 145, 75)
RAW_PATH_RGB: RGB = (127, 140, 141)
SMOOTH_PATH_RGB: RGB = (214, 40, 90)
_AGV_DISC_RGB: RGB = (38, 110, 190)
AGV_RGB: RGB = (20, 70, 200)
GOAL_RGB: RGB = (200, 20, 60)

# Heights (m) of the flat layers. Three.js sorts transparent nodes by their origin's depth,
# which for a top-down camera is their height: node origins carry the layer's height.
_Z_THREAT = 0.004
_Z_HALO = 0.008
_Z_CONSERVATIVE = 0.012
_Z_WAVE = 0.016
_Z_RAW_PATH = 0.03
_Z_SMOOTH_PATH = 0.04
_Z_AGV_DISC = 0.02
_Z_AGV_ARROW = 0.05

_HALO_OPACITY = 0.22
_DISC_OPACITY = 0.2
DEFAULT_OPACITY = {
    "threat": 1.0,
    "wavefront": 0.8,
    "paths": 1.0,
    "inflation": 1.0,
    "conservative": 1.0,
}
"""The layers whose opacity each browser sets itself (`WardScene.set_layer_opacity`), and
their opacity until it does."""
OPACITY_LAYERS = tuple(DEFAULT_OPACITY)

CAMERA_FOV = math.radians(16.0)
"""Narrow vertical fov: viser has no orthographic camera, so look down from high above."""
_VIEW_MARGIN = 1.06
_MIN_FLOOR_PIXELS = 1200
_PEDESTRIAN_HEIGHT = 1.45
LABEL_MIN_PX_PER_M = 45.0
"""Pedestrians' names show in a browser whose view spans at least this many pixels per metre
(at its orbit target): about 1.7x the fitted whole-ward view of the hospital ward at
1600 x 950 (27 px/m). Zoomed out, ten 12 px names in a 3 m corridor overlap each other and
the path; zoomed in, each name has room beside its person."""
_HEAD_RADIUS = 0.11
_IDENTITY_WXYZ = np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)


PANEL_PX = 350
"""Canvas pixels that viser's floating panel covers on the right: 20 em of 16 px at the
"medium" control width, plus 15 px of padding either side."""
NOMINAL_CANVAS = (1600, 950)
"""The canvas the initial camera is fitted to, before a browser reports its own size."""


def frame_box(frame: GridFrame) -> Box:
    """The map's rectangle in world metres."""
    x0, y0 = frame.origin
    return x0, y0, x0 + frame.width_m, y0 + frame.height_m


def union(a: Box, b: Box) -> Box:
    """The smallest box holding both."""
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def fitted_camera(
    box: Box,
    width_px: int,
    height_px: int,
    fov: float = CAMERA_FOV,
    panel_px: int = PANEL_PX,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Camera position and look-at that show the whole `box` (the map, and the legend beside
    it), north up, in the part of a `width_px` x `height_px` canvas left of the control panel.

    A canvas too narrow to spare the panel's width (under twice of it) fits the whole canvas.
    The tiny -y offset gives the orbit controls a defined "screen up" (+y) while the view
    stays straight down.
    """
    free = width_px - panel_px if width_px >= 2 * panel_px else width_px
    width_m, height_m = box[2] - box[0], box[3] - box[1]
    half_h = _VIEW_MARGIN * max(height_m, width_m * height_px / free) / 2
    height = half_h / math.tan(fov / 2)
    metres_per_px = 2 * half_h / height_px
    cx = box[0] + width_m / 2 + metres_per_px * (width_px - free) / 2
    cy = box[1] + height_m / 2
    return np.array([cx, cy - 1e-3, height]), np.array([cx, cy, 0.0])


def occupied_boxes(occupied: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Cover the occupied cells with few boxes: row runs, then identical runs merged upwards.

    Returns `(B, 4)` half-open `[row0, row1, col0, col1]` boxes that tile `occupied` exactly.
    """
    padded = np.zeros((occupied.shape[0], occupied.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = occupied
    step = np.diff(padded, axis=1)
    rows, c0 = np.nonzero(step == 1)  # row-major order, so starts and ends pair up
    _, c1 = np.nonzero(step == -1)
    if rows.size == 0:
        return np.empty((0, 4), dtype=np.int64)
    order = np.lexsort((rows, c0, c1))
    rows, c0, c1 = rows[order], c0[order], c1[order]
    new = np.ones(rows.size, dtype=bool)
    new[1:] = (c0[1:] != c0[:-1]) | (c1[1:] != c1[:-1]) | (rows[1:] != rows[:-1] + 1)
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], rows.size) - 1
    return np.column_stack((rows[starts], rows[ends] + 1, c0[starts], c1[starts])).astype(np.int64)


# Unit cube corners (bit 0: x, bit 1: y, bit 2: z) and its faces wound outwards; no bottom.
_CUBE = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=np.float64)
_CUBE_FACES = np.array(
    [
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 7, 3],
        [2, 6, 7],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ],
    dtype=np.int64,
)


def wall_mesh(frame: GridFrame, occupied: NDArray[np.bool_], height: float) -> trimesh.Trimesh:
    """The occupied cells extruded to `height` as one mesh (open at the bottom)."""
    boxes = occupied_boxes(occupied)
    res, (ox, oy) = frame.resolution, frame.origin
    lo = np.column_stack((ox + boxes[:, 2] * res, oy + boxes[:, 0] * res, np.zeros(len(boxes))))
    hi = np.column_stack(
        (ox + boxes[:, 3] * res, oy + boxes[:, 1] * res, np.full(len(boxes), height))
    )
    vertices = lo[:, None, :] + _CUBE[None, :, :] * (hi - lo)[:, None, :]
    faces = _CUBE_FACES[None, :, :] + 8 * np.arange(len(boxes))[:, None, None]
    return trimesh.Trimesh(vertices.reshape(-1, 3), faces.reshape(-1, 3), process=False)


def floor_image(frame: GridFrame, occupied: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """The occupancy grid as an RGB image (row 0 at the bottom, as viser lays images down).

    Upsampled with np.repeat so that viser's texture smoothing keeps cell edges sharp, with
    faint lines every world metre once a metre spans enough pixels to carry them.
    """
    factor = max(1, math.ceil(_MIN_FLOOR_PIXELS / max(frame.rows, frame.cols)))
    image = np.empty((*occupied.shape, 3), dtype=np.uint8)
    image[:] = FLOOR_RGB
    big = image.repeat(factor, axis=0).repeat(factor, axis=1)
    px_per_m = factor / frame.resolution
    if px_per_m >= 8:
        for axis, origin, size in (
            (1, frame.origin[0], frame.width_m),
            (0, frame.origin[1], frame.height_m),
        ):
            metres = np.arange(math.ceil(origin), math.floor(origin + size) + 1)
            idx = np.round((metres - origin) * px_per_m).astype(np.int64)
            idx = idx[(idx >= 0) & (idx < big.shape[axis])]
            if axis == 1:
                big[:, idx] = _GRID_LINE_RGB
            else:
                big[idx, :] = _GRID_LINE_RGB
    walls = occupied.repeat(factor, axis=0).repeat(factor, axis=1)
    big[walls] = WALL_RGB
    return big


THREAT_LOW_RGB: RGB = (255, 226, 90)
THREAT_HIGH_RGB: RGB = (214, 40, 40)
THREAT_INSIDE_RGBA = (140, 20, 30, 120)
"""Cells the AGV cannot enter (infinite threat)."""


def threat_rgba(t: NDArray[np.floating]) -> NDArray[np.float64]:
    """The threat colour scale: RGBA (0-255) for t = J / max J in (0, 1], yellow and faint to
    red and dense. The map and the legend's gradient both come from here."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    rgba = np.empty((*t.shape[:-1], 4), dtype=np.float64)
    rgba[..., :3] = (1 - t) * np.array(THREAT_LOW_RGB) + t * np.array(THREAT_HIGH_RGB)
    rgba[..., 3] = 50 + 150 * t[..., 0]
    return rgba


def threat_top(threat: NDArray[np.floating]) -> float:
    """The largest finite threat J: the top of the colour scale."""
    finite = np.isfinite(threat)
    return float(threat[finite].max()) if finite.any() else 0.0


def threat_image(threat: NDArray[np.floating], opacity: float = 1.0) -> NDArray[np.uint8]:
    """Threat as RGBA: clear where 0, the `threat_rgba` scale up to the largest finite J, dark
    red where infinite; `opacity` scales every alpha (images have no opacity of their own)."""
    threat = np.asarray(threat, dtype=np.float64)
    finite = np.isfinite(threat)
    top = threat_top(threat)
    t = np.where(finite & (threat > 0), threat / top if top > 0 else 0.0, 0.0)
    rgba = threat_rgba(t)
    rgba[t <= 0, 3] = 0
    rgba[~finite] = THREAT_INSIDE_RGBA
    rgba[..., 3] *= opacity
    return rgba.astype(np.uint8)


def floor_px_per_metre(camera: viser.CameraHandle) -> float | None:
    """Screen pixels per world metre at the camera's orbit target (None before the browser
    has reported its camera): a perspective view's scale at the point it looks at."""
    try:
        distance = float(np.linalg.norm(np.subtract(camera.position, camera.look_at)))
        height_px, fov = camera.image_height, camera.fov
    except AssertionError:
        return None
    if distance <= 0 or height_px <= 0:
        return None
    return height_px / (2 * distance * math.tan(fov / 2))


def planar_wxyz(yaw: float) -> NDArray[np.float64]:
    """Viser's quaternion order (w, x, y, z) for a rotation of `yaw` about +z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _ray_to_plane(origin: ArrayLike, direction: ArrayLike, z: float) -> NDArray[np.float64] | None:
    """Where a ray meets the horizontal plane at height z, or None if it never does."""
    o, d = np.asarray(origin, dtype=np.float64), np.asarray(direction, dtype=np.float64)
    if abs(d[2]) < 1e-9:
        return None
    t = (z - o[2]) / d[2]
    return None if t < 0 else o[:2] + t * d[:2]


def _unit_cylinder(sections: int = 32) -> trimesh.Trimesh:
    """Radius 1, z from 0 to 1: scale per instance by (r, r, height)."""
    return trimesh.creation.cylinder(
        radius=1.0,
        height=1.0,
        sections=sections,
        transform=trimesh.transformations.translation_matrix((0, 0, 0.5)),
    )


def _unit_disc(sections: int = 48) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A radius-1 disc at z = 0 facing up, as (vertices, faces)."""
    angles = np.linspace(0.0, 2 * math.pi, sections, endpoint=False)
    rim = np.column_stack((np.cos(angles), np.sin(angles), np.zeros(sections)))
    vertices = np.vstack(([0.0, 0.0, 0.0], rim))
    idx = np.arange(1, sections + 1)
    faces = np.column_stack((np.zeros(sections, dtype=np.int64), idx, np.roll(idx, -1)))
    return vertices, faces


def _as_circles(circles: Sequence[Circle] | NDArray[np.floating]) -> NDArray[np.float64]:
    if isinstance(circles, np.ndarray):
        return np.asarray(circles, dtype=np.float64).reshape(-1, 3)
    return np.array([(c.x, c.y, c.radius) for c in circles], dtype=np.float64).reshape(-1, 3)


class _Batch:
    """A batched mesh whose instance count may change, drawn in one or more scopes (the shared
    scene, and each browser's own for a layer whose opacity browsers set themselves).

    A count change re-creates the node with all its instances in one message: updating the
    instance arrays one by one let the client draw a frame with the new instance at the
    origin (an obstacle flashing at the ward's corner), and a hidden node re-shown with stale
    instances (a removed obstacle flashing back after Reset).
    """

    def __init__(
        self,
        scope: Scope,
        name: str,
        vertices: NDArray[np.floating],
        faces: NDArray[np.integer],
        rgb: RGB,
        *,
        z: float = 0.0,
        opacity: float | None = None,
        layer: str | None = None,
    ) -> None:
        """`opacity` is the mesh's own; a scope's opacity for `layer` scales it."""
        self._name = name
        self._mesh = (vertices, faces, rgb, z)
        self._opacity, self._layer = opacity, layer
        self._drag_callbacks: list[Callable[..., Any]] = []
        self._positions = np.zeros((0, 3), dtype=np.float32)
        self._scales = np.zeros((0, 3), dtype=np.float32)
        self._scopes: dict[ScopeKey, Scope] = {}
        self._handles: dict[ScopeKey, viser.BatchedMeshHandle] = {}
        self.add_scope(scope)

    def _shown_opacity(self, scope: Scope) -> float | None:
        if self._opacity is None or self._layer is None:
            return self._opacity
        return self._opacity * scope.opacity[self._layer]

    def _create(self, scope: Scope) -> viser.BatchedMeshHandle:
        vertices, faces, rgb, z = self._mesh
        n = len(self._positions)
        positions = self._positions if n else np.zeros((1, 3), dtype=np.float32)
        scales = self._scales if n else np.ones((1, 3), dtype=np.float32)
        handle = scope.scene.add_batched_meshes_simple(
            self._name,
            vertices,
            faces,
            batched_wxyzs=np.broadcast_to(_IDENTITY_WXYZ, (len(positions), 4)),
            batched_positions=positions,
            batched_scales=scales,
            batched_colors=rgb,
            opacity=self._shown_opacity(scope),
            flat_shading=True,  # smooth normals round a cylinder's cap into a dome
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            position=(0.0, 0.0, z),
            visible=n > 0,
        )
        if scope.key is None:
            for callback in self._drag_callbacks:
                handle.on_drag(callback)
        self._handles[scope.key] = handle
        return handle

    def add_scope(self, scope: Scope) -> None:
        """Draw the batch in one more scope too, as it is now."""
        self._scopes[scope.key] = scope
        self._create(scope)

    def drop_scope(self, key: ScopeKey, remove: bool) -> None:
        """Stop drawing in a scope; `remove` its node too (else it went with its browser)."""
        self._scopes.pop(key, None)
        handle = self._handles.pop(key, None)
        if handle is not None and remove:
            handle.remove()

    @property
    def handle(self) -> viser.BatchedMeshHandle:
        """The node in the shared scene."""
        return self._handles[None]

    def set_opacity(self, key: ScopeKey) -> None:
        """Send one scope's opacity (after it changed there), kept for re-creations."""
        scope = self._scopes.get(key)
        if scope is not None:
            self._handles[key].opacity = self._shown_opacity(scope)

    def on_drag(self, callback: Callable[..., Any]) -> None:
        """Register a drag callback (on the shared node) that survives re-creation."""
        self._drag_callbacks.append(callback)
        self.handle.on_drag(callback)

    @property
    def visible(self) -> bool:
        return len(self._positions) > 0

    def update(self, positions: NDArray[np.floating], scales: NDArray[np.floating]) -> None:
        """Positions `(N, 3)` relative to the node, scales `(N, 3)`; N = 0 hides the node."""
        n, count = len(positions), len(self._positions)
        self._positions = np.asarray(positions, dtype=np.float32)
        self._scales = np.asarray(scales, dtype=np.float32)
        for key, scope in self._scopes.items():
            if n == count:
                if n:
                    handle = self._handles[key]
                    handle.batched_positions = self._positions
                    handle.batched_scales = self._scales
            elif n == 0:
                self._handles[key].visible = False
            else:
                self._create(scope)

    def move(self, positions: NDArray[np.floating]) -> None:
        """New positions for as many instances as there are (a drag in progress)."""
        self._positions = np.asarray(positions, dtype=np.float32)
        for handle in self._handles.values():
            handle.batched_positions = self._positions


class WardScene:
    """Draws a `Ward` into a viser server and keeps the dynamic layers up to date.

    Call the `set_*` methods and `tick` from any thread (they share one lock); wrap one
    frame's calls in `server.atomic()` so that clients apply them together.
    """

    # Layers and their state, created by the `_add_*` builders that __init__ calls.
    _floor: viser.ImageHandle
    _threat: viser.ImageHandle
    _circle_height: float
    _circle_bodies: dict[CircleKind, _Batch]
    _circle_halos: dict[CircleKind, _Batch]
    _agv: viser.FrameHandle
    _goal: viser.FrameHandle
    _goal_heading: viser.MeshHandle
    _ped_bodies: _Batch
    _ped_heads: _Batch
    _ped_discs: _Batch
    _ped_xy: NDArray[np.float64]
    _ped_radii: NDArray[np.float64]
    _ped_names: list[str]
    _ped_labels: list[viser.LabelHandle]
    _label_xy: NDArray[np.float64]
    _label_groups: dict[int, viser.FrameHandle]
    _label_lock: threading.Lock

    def __init__(
        self,
        server: viser.ViserServer,
        ward: Ward,
        *,
        wall_height: float = 1.0,
        view_box: Box | None = None,
    ) -> None:
        """`view_box`: what the initial camera fits (default the map; the live app adds its
        legend beside the map)."""
        self.server = server
        self.ward = ward
        self.frame = ward.frame
        self._lock = threading.RLock()
        self._drag_callbacks: list[PedestrianDragCallback] = []
        self._floor_callbacks: list[FloorDragCallback] = []
        self._drags: dict[int, tuple[int, NDArray[np.float64], NDArray[np.float64]]] = {}
        scene = server.scene
        self.layers: dict[str, viser.SceneNodeHandle] = {
            name: scene.add_frame(f"/{path}", show_axes=False)
            for name, path in (
                ("floor", "floor"),
                ("walls", "walls"),
                ("threat", "threat"),
                ("obstacles", "obstacles"),
                ("inflation", "inflation"),
                ("places", "places"),
                ("goal", "goal"),
                ("wavefront", "wavefront"),
                ("raw_path", "paths/raw"),
                ("smoothed_path", "paths/smoothed"),
                ("pedestrians", "pedestrians"),
                ("conservative", "pedestrians/conservative"),
                ("agv", "agv"),
            )
        }
        self.layers["threat"].visible = False
        self.opacity: dict[str, float] = dict(DEFAULT_OPACITY)  # the shared scene's
        self._shared = shared_scope(server, self.opacity)
        self._scopes: dict[ScopeKey, Scope] = {None: self._shared}
        self._threat_values: NDArray[np.floating] | None = None
        self._threat_nodes: dict[ScopeKey, viser.ImageHandle] = {}
        self._path_nodes: dict[ScopeKey, tuple[viser.LineSegmentsHandle, ...]] = {}
        self._path_xy: tuple[NDArray[np.floating], NDArray[np.floating]] = (
            np.empty((0, 2)),
            np.empty((0, 2)),
        )
        self.set_initial_camera(view_box or frame_box(self.frame))
        self._set_lighting()
        self._add_map(wall_height)
        self._floor.on_drag(self._on_floor_drag)
        self._add_circle_layers()
        self._add_agv()
        self._add_pedestrians()
        self._add_places()
        self._add_goal()
        self._add_paths()
        self.wavefront = WavefrontLayer(self._shared, self.frame, "/wavefront", _Z_WAVE)

    # -- camera ------------------------------------------------------------------------

    def set_initial_camera(
        self, box: Box, canvas: tuple[int, int] = NOMINAL_CANVAS, panel_px: int = PANEL_PX
    ) -> None:
        """The view a page starts from (and a recording's player shows): `box` fitted to a
        `canvas` of width x height px whose right `panel_px` are covered."""
        position, look_at = fitted_camera(box, *canvas, panel_px=panel_px)
        cam = self.server.initial_camera
        cam.fov = CAMERA_FOV
        cam.up = (0.0, 0.0, 1.0)
        cam.position = position
        cam.look_at = look_at
        cam.near = max(0.05, position[2] / 400)
        cam.far = max(1000.0, 20 * position[2])

    def _set_lighting(self) -> None:
        """Default lights without shadows plus a hemisphere fill, and no environment map.

        Prefiltering viser's default HDR environment took 6-7 s of software WebGL before the
        first frame (against 0.3 s without), and its bright sky washed out the top faces,
        which is all a top-down view shows.
        """
        scene = self.server.scene
        scene.configure_environment_map(None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_hemisphere(
            "/lights/fill",
            sky_color=(255, 255, 255),
            ground_color=(120, 120, 120),
            intensity=1.5,
            position=(0.0, 0.0, 1.0),  # three.js takes the sky direction from the position
        )

    def reset_camera(self, client: viser.ClientHandle, box: Box | None = None) -> None:
        """Back to the top-down view of the whole map (or `box`), fitted to this client's
        canvas."""
        try:
            size = client.camera.image_width, client.camera.image_height
        except AssertionError:
            return  # no camera report yet: the client starts from the initial top-down view
        if min(size) <= 0:
            return
        position, look_at = fitted_camera(box or frame_box(self.frame), *size)
        with client.atomic():
            client.camera.fov = CAMERA_FOV
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = position
            client.camera.look_at = look_at

    def centre_camera_on(self, client: viser.ClientHandle, x: float, y: float) -> None:
        """Keep this client's zoom but look straight down at (x, y), as "follow AGV" does."""
        try:
            height = float(client.camera.position[2])
        except AssertionError:
            return
        with client.atomic():
            client.camera.position = (x, y - 1e-3, height)
            client.camera.look_at = (x, y, 0.0)

    # -- static map --------------------------------------------------------------------

    def _add_map(self, wall_height: float) -> None:
        f, scene = self.frame, self.server.scene
        centre = (f.origin[0] + f.width_m / 2, f.origin[1] + f.height_m / 2)
        self._floor = scene.add_image(
            "/floor/grid",
            floor_image(f, self.ward.occupied),
            f.width_m,
            f.height_m,
            format="png",
            position=(*centre, 0.0),
            cast_shadow=False,
            receive_shadow=False,
        )
        walls = wall_mesh(f, self.ward.occupied, wall_height)
        if len(walls.faces):
            scene.add_mesh_simple(
                "/walls/mesh",
                walls.vertices,
                walls.faces,
                color=WALL_RGB,
                flat_shading=True,
                cast_shadow=False,
                receive_shadow=False,
            )
        self._draw_threat(self._shared)

    def _draw_threat(
        self, scope: Scope, coloured: dict[float, NDArray[np.uint8]] | None = None
    ) -> None:
        """The threat heat map in one scope, at that scope's opacity (re-sent whole: an
        image has no opacity of its own); `coloured` keeps the images made for the other
        scopes of one repaint, by opacity, so browsers at the same opacity share one."""
        f = self.frame
        values = self._threat_values
        opacity = scope.opacity["threat"]
        rgba = (coloured or {}).get(opacity)
        if rgba is None:
            rgba = (
                np.zeros((1, 1, 4), dtype=np.uint8)
                if values is None
                else threat_image(values, opacity)
            )
            if coloured is not None:
                coloured[opacity] = rgba
        node = self._threat_nodes.get(scope.key)
        if node is not None:
            node.image = rgba
            return
        self._threat_nodes[scope.key] = scope.scene.add_image(
            "/threat/heat",
            rgba,
            f.width_m,
            f.height_m,
            format="png",
            position=(f.origin[0] + f.width_m / 2, f.origin[1] + f.height_m / 2, _Z_THREAT),
            cast_shadow=False,
            receive_shadow=False,
        )

    def set_threat(self, threat: NDArray[np.floating]) -> float:
        """Repaint the threat heat map from a `[row, col]` array (inf = blocked); returns the
        largest finite J, the top of its colour scale.

        Costs tens of ms on a 400 x 250 grid (colouring plus PNG): call it when the field
        changes, not every frame. The layer starts hidden: `layers["threat"].visible = True`.
        """
        if threat.shape != self.frame.shape:
            raise ValueError(f"threat has shape {threat.shape}, the map is {self.frame.shape}")
        with self._lock:
            self._threat_values = threat
            coloured: dict[float, NDArray[np.uint8]] = {}
            for scope in self._scopes.values():
                self._draw_threat(scope, coloured)
        return threat_top(threat)

    # -- each browser's own view of the layers it sets the opacity of ---------------------

    def _own_layers(self) -> list[_Batch]:
        return [*self._circle_halos.values(), self._ped_discs]

    def add_view(self, client: viser.ClientHandle, opacity: dict[str, float]) -> None:
        """Draw the layers of `OPACITY_LAYERS` on this browser's own scene too, at its own
        `opacity` (layer -> 0-1, the defaults for missing ones), as they are now."""
        own = {**DEFAULT_OPACITY, **{k: v for k, v in opacity.items() if k in DEFAULT_OPACITY}}
        scope = client_scope(client, own)
        with self._lock, scope.atomic():
            self._scopes[scope.key] = scope
            self._draw_threat(scope)
            self._draw_paths(scope)
            for batch in self._own_layers():
                batch.add_scope(scope)
            self.wavefront.add_scope(scope)
        with self._label_lock:
            self._label_groups[client.client_id] = client.scene.add_frame(
                "/pedestrians/labels", show_axes=False, visible=self._names_shown(client)
            )

    def drop_view(self, client_id: int, remove: bool = False) -> None:
        """Stop drawing for a browser: it left (its nodes went with it), or, with `remove`,
        the scene is being replaced (a map switch) and its nodes must go."""
        with self._lock:
            scope = self._scopes.pop(client_id, None)
            if scope is None:
                return
            for nodes in (
                [self._threat_nodes.pop(client_id, None)],
                self._path_nodes.pop(client_id, ()),
            ):
                for node in nodes:
                    if node is not None and remove:
                        node.remove()
            for batch in self._own_layers():
                batch.drop_scope(client_id, remove)
            self.wavefront.drop_scope(client_id, remove)
        with self._label_lock:
            group = self._label_groups.pop(client_id, None)
        if group is not None and remove:
            group.remove()

    def set_layer_opacity(self, layer: str, opacity: float, client_id: int | None = None) -> None:
        """Opacity (0-1) of one of `OPACITY_LAYERS` in one browser's view (`client_id`), or
        in the shared scene (what recordings capture). Each layer is drawn differently, so
        each takes it its own way: meshes by their opacity, the threat image by its alpha
        (re-sent), the path lines by blending toward the floor's colour."""
        if layer not in self.opacity:
            raise ValueError(f"no opacity for layer {layer!r}; one of {', '.join(self.opacity)}")
        opacity = float(np.clip(opacity, 0.0, 1.0))
        with self._lock:
            scope = self._scopes.get(client_id)
            if scope is None:
                return  # a browser that left
            with scope.atomic():
                scope.opacity[layer] = opacity
                if layer == "threat" and self._threat_values is not None:
                    self._draw_threat(scope)
                elif layer == "inflation":
                    for batch in self._circle_halos.values():
                        batch.set_opacity(client_id)
                elif layer == "conservative":
                    self._ped_discs.set_opacity(client_id)
                elif layer == "wavefront":
                    self.wavefront.set_opacity(client_id, opacity)
                elif layer == "paths":
                    self._draw_paths(scope)

    # -- circles -----------------------------------------------------------------------

    def _add_circle_layers(self) -> None:
        cylinder = _unit_cylinder()
        disc_v, disc_f = _unit_disc()
        self._circle_height = 0.8  # lower than the walls: no z-fighting where they overlap
        self._circle_bodies = {}
        self._circle_halos = {}
        for kind, rgb in CIRCLE_RGB.items():
            self._circle_bodies[kind] = _Batch(
                self._shared, f"/obstacles/{kind}", cylinder.vertices, cylinder.faces, rgb
            )
            self._circle_halos[kind] = _Batch(
                self._shared,
                f"/inflation/{kind}",
                disc_v,
                disc_f,
                rgb,
                z=_Z_HALO,
                opacity=_HALO_OPACITY,
                layer="inflation",
            )
        self.set_circles("map", self.ward.static_obstacles)

    def set_circles(
        self, kind: CircleKind, circles: Sequence[Circle] | NDArray[np.floating]
    ) -> None:
        """Replace one circle layer: `Circle`s or an `(N, 3)` array of x, y, radius.

        Each circle also gets its inflation halo of radius r + the AGV's radius.
        """
        xyr = _as_circles(circles)
        positions = np.column_stack((xyr[:, :2], np.zeros(len(xyr))))
        r = xyr[:, 2:3]
        halo = r + self.ward.agv.radius
        with self._lock, self.server.atomic():
            self._circle_bodies[kind].update(
                positions, np.column_stack((r, r, np.full(len(xyr), self._circle_height)))
            )
            self._circle_halos[kind].update(
                positions, np.column_stack((halo, halo, np.ones(len(xyr))))
            )

    # -- AGV ---------------------------------------------------------------------------

    def _add_agv(self) -> None:
        radius = self.ward.agv.radius
        scene = self.server.scene
        self._agv = scene.add_frame("/agv/pose", show_axes=False, visible=False)
        scene.add_glb("/agv/pose/body", agv_glb_bytes(), scale=radius / FOOTPRINT_RADIUS)
        self._add_flat_disc("/agv/pose/footprint", radius, _AGV_DISC_RGB, 0.25, _Z_AGV_DISC)
        # A heading arrow sized to the ward, so the AGV reads at the default zoom.
        size = max(2.2 * radius, max(self.frame.width_m, self.frame.height_m) / 45)
        self._add_arrow("/agv/pose/arrow", size, AGV_RGB)

    def _add_flat_disc(self, name: str, radius: float, rgb: RGB, opacity: float, z: float) -> None:
        """A translucent disc lying on the floor at height `z` (a footprint, a ring)."""
        disc_v, disc_f = _unit_disc()
        self.server.scene.add_mesh_simple(
            name,
            disc_v * (radius, radius, 1.0),
            disc_f,
            color=rgb,
            opacity=opacity,
            cast_shadow=False,
            receive_shadow=False,
            position=(0.0, 0.0, z),
        )

    def _add_arrow(
        self, name: str, size: float, rgb: RGB, visible: bool = True
    ) -> viser.MeshHandle:
        """A flat arrowhead pointing along the node's +x, `size` m from its centre to its tip."""
        arrow = np.array([[size, 0.0, 0.0], [-0.6 * size, 0.6 * size, 0.0], [-0.3 * size, 0, 0]])
        return self.server.scene.add_mesh_simple(
            name,
            np.vstack((arrow, arrow[1:] * (1.0, -1.0, 1.0))),
            np.array([[0, 1, 2], [0, 4, 3]]),
            color=rgb,
            opacity=0.85,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
            position=(0.0, 0.0, _Z_AGV_ARROW),
            visible=visible,
        )

    def set_agv(self, x: float, y: float, yaw: float) -> None:
        """Place the AGV at (x, y) heading `yaw` (rad, counter-clockwise from +x)."""
        with self._lock, self.server.atomic():
            self._agv.position = (x, y, 0.0)
            self._agv.wxyz = planar_wxyz(yaw)
            self._agv.visible = True

    # -- pedestrians -------------------------------------------------------------------

    def _add_pedestrians(self) -> None:
        body = _unit_cylinder(20)
        head = trimesh.creation.icosphere(subdivisions=2, radius=_HEAD_RADIUS)
        head.apply_translation((0.0, 0.0, _PEDESTRIAN_HEIGHT + _HEAD_RADIUS * 0.8))
        disc_v, disc_f = _unit_disc()
        self._ped_bodies = _Batch(
            self._shared, "/pedestrians/bodies", body.vertices, body.faces, PEDESTRIAN_RGB
        )
        self._ped_heads = _Batch(
            self._shared, "/pedestrians/heads", head.vertices, head.faces, _HEAD_RGB
        )
        self._ped_discs = _Batch(
            self._shared,
            "/pedestrians/conservative/discs",
            disc_v,
            disc_f,
            PEDESTRIAN_RGB,
            z=_Z_CONSERVATIVE,
            opacity=_DISC_OPACITY,
            layer="conservative",
        )
        self._ped_xy = np.empty((0, 2))
        self._ped_names = []
        self._ped_labels = []
        # The labels hang under one group; each browser's own node of that name shadows the
        # shared one (viser 1.1.1 shows a browser's variant of a name in its place, whichever
        # arrives first, and keeps the name's children), so its visibility is that browser's
        # alone while the labels and their moves stay shared: a zoom costs that browser one
        # visibility message, a pedestrian's move no more than before.
        self.server.scene.add_frame("/pedestrians/labels", show_axes=False)
        self._label_groups = {}
        self._label_lock = threading.Lock()
        self._label_xy = np.empty((0, 2))
        self._ped_radii = np.empty(0)
        for batch in (self._ped_bodies, self._ped_heads):
            batch.on_drag(self._on_pedestrian_drag)

    def set_pedestrians(
        self,
        xy: NDArray[np.floating],
        radii: NDArray[np.floating],
        conservative_radii: NDArray[np.floating] | None = None,
        names: Sequence[str] | None = None,
    ) -> None:
        """Pedestrian centres `(N, 2)`, body radii `(N,)`, optional conservative discs `(N,)`
        and names, shown as labels beside the heads."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if names is not None:
            self._label_pedestrians(xy, list(names))
        radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(xy),))
        with self._lock, self.server.atomic():
            self._ped_xy, self._ped_radii = xy.copy(), np.array(radii, dtype=np.float64)
            positions = np.column_stack((xy, np.zeros(len(xy))))
            ones = np.ones(len(xy))
            self._ped_bodies.update(
                positions, np.column_stack((radii, radii, _PEDESTRIAN_HEIGHT * ones))
            )
            self._ped_heads.update(positions, np.column_stack((ones, ones, ones)))
            if conservative_radii is None:
                self._ped_discs.update(positions[:0], positions[:0])
            else:
                c = np.broadcast_to(np.asarray(conservative_radii, dtype=np.float64), (len(xy),))
                self._ped_discs.update(positions, np.column_stack((c, c, ones)))

    def _label_pedestrians(self, xy: NDArray[np.float64], names: list[str]) -> None:
        """Labels follow their people; they are rebuilt only when the names change."""
        with self._lock, self.server.atomic():
            if names != self._ped_names:
                for label in self._ped_labels:
                    label.remove()
                self._ped_labels = [
                    self.server.scene.add_label(
                        f"/pedestrians/labels/p{i}",
                        name,
                        position=(x + 0.3, y, _PEDESTRIAN_HEIGHT),
                        anchor="center-left",
                        font_screen_scale=1.0,
                    )
                    for i, (name, (x, y)) in enumerate(zip(names, xy, strict=True))
                ]
                self._ped_names = names
                self._label_xy = xy.copy()
                return
            moved = np.abs(xy - self._label_xy).max(axis=1) > 0.02 if len(xy) else []
            for i in np.flatnonzero(moved):
                self._ped_labels[i].position = (xy[i, 0] + 0.3, xy[i, 1], _PEDESTRIAN_HEIGHT)
                self._label_xy[i] = xy[i]

    def _names_shown(self, client: viser.ClientHandle) -> bool:
        """Whether this browser's view is zoomed in far enough for the names to fit."""
        scale = floor_px_per_metre(client.camera)
        return scale is not None and scale >= LABEL_MIN_PX_PER_M

    def follow_zoom(self, client: viser.ClientHandle) -> None:
        """Show or hide the pedestrians' names in this browser as its camera zooms (call on
        each camera update; sends a message only when the answer changes)."""
        with self._label_lock:
            group = self._label_groups.get(client.client_id)
            shown = self._names_shown(client)
            if group is not None and group.visible != shown:
                group.visible = shown

    def pick_pedestrian(self, x: float, y: float, tolerance: float = 0.15) -> int | None:
        """The pedestrian whose body, grown by `tolerance`, covers floor point (x, y)."""
        with self._lock:
            if len(self._ped_xy) == 0:
                return None
            d = np.hypot(self._ped_xy[:, 0] - x, self._ped_xy[:, 1] - y) - self._ped_radii
            best = int(np.argmin(d))
            return best if d[best] <= tolerance else None

    def on_pedestrian_drag(self, callback: PedestrianDragCallback) -> PedestrianDragCallback:
        """Call `callback(index, x, y, phase)` while the user drags a pedestrian (~20 Hz).

        The callback runs on viser's event loop, in phase order: keep it short (record the
        position, hand work to the simulation thread). The dragged figure moves at once; the
        next `set_pedestrians` call overrides it. Usable as a decorator.
        """
        self._drag_callbacks.append(callback)
        return callback

    async def _on_pedestrian_drag(self, event: viser.SceneNodeDragEvent) -> None:
        """Keep the grabbed point under the cursor: move by the cursor's shift on the grab plane.

        `end_position` lies on a camera-facing plane, so re-intersect the camera ray with the
        horizontal plane through the grab point (async: phases arrive in order).
        """
        key = event.client_id
        if event.phase == "start":
            index = event.instance_index
            with self._lock:
                if index is None or index >= len(self._ped_xy):
                    return
                xy0 = self._ped_xy[index].copy()
            self._drags[key] = (index, np.asarray(event.start_position, dtype=np.float64), xy0)
        state = self._drags.pop(key, None) if event.phase == "end" else self._drags.get(key)
        if state is None:
            return
        index, grab, xy0 = state
        camera = np.asarray(event.client.camera.position, dtype=np.float64)
        hit = _ray_to_plane(camera, np.asarray(event.end_position) - camera, float(grab[2]))
        if hit is None:
            return
        f = self.frame
        x = float(np.clip(xy0[0] + hit[0] - grab[0], f.origin[0], f.origin[0] + f.width_m))
        y = float(np.clip(xy0[1] + hit[1] - grab[1], f.origin[1], f.origin[1] + f.height_m))
        with self._lock:
            if index < len(self._ped_xy):
                self._ped_xy[index] = (x, y)
                positions = np.column_stack((self._ped_xy, np.zeros(len(self._ped_xy)))).astype(
                    np.float32
                )
                with atomic_all(self._scopes.values()):
                    for batch in (self._ped_bodies, self._ped_heads, self._ped_discs):
                        if batch.visible:
                            batch.move(positions)
        for callback in self._drag_callbacks:
            callback(index, x, y, event.phase)

    # -- places ------------------------------------------------------------------------

    def _add_goal(self) -> None:
        """The goal's own marker (a red pin, a ring and a label) that follows `set_goal`."""
        scene = self.server.scene
        self._goal = scene.add_frame("/goal", show_axes=False, visible=False)
        pin = trimesh.creation.cone(radius=0.25, height=0.7, sections=24)
        pin.apply_transform(trimesh.transformations.rotation_matrix(math.pi, (1.0, 0.0, 0.0)))
        pin.apply_translation((0.0, 0.0, 0.7))
        scene.add_mesh_simple("/goal/pin", pin.vertices, pin.faces, color=GOAL_RGB)
        ring = max(0.5, max(self.frame.width_m, self.frame.height_m) / 70)
        self._add_flat_disc("/goal/ring", ring, GOAL_RGB, 0.35, _Z_RAW_PATH - 0.005)
        scene.add_label(
            "/goal/label",
            "goal",
            position=(0.0, -0.35, 0.8),
            anchor="top-center",
            font_screen_scale=0.9,
        )
        # A 2D Nav Goal's heading: an arrow from the pin to the ring's edge and beyond.
        self._goal_heading = self._add_arrow("/goal/heading", ring, GOAL_RGB, visible=False)

    def set_goal(self, x: float, y: float, yaw: float | None = None) -> None:
        """Move the goal marker; with `yaw` (rad) an arrow shows the heading to face there."""
        with self._lock, self.server.atomic():
            self._goal.position = (x, y, 0.0)
            self._goal.visible = True
            self._goal_heading.visible = yaw is not None
            if yaw is not None:
                self._goal_heading.wxyz = planar_wxyz(yaw)

    def _add_places(self) -> None:
        """Named places as green pins; "goal" is drawn by its own marker, which moves."""
        places = {k: v for k, v in self.ward.places.items() if k != "goal"}
        if not places:
            return
        xy = np.array(list(places.values()), dtype=np.float64).reshape(-1, 2)
        marker = trimesh.creation.cone(radius=1.0, height=1.0, sections=24)
        marker.apply_transform(trimesh.transformations.rotation_matrix(math.pi, (1.0, 0.0, 0.0)))
        marker.apply_translation((0.0, 0.0, 1.0))  # an upside-down cone: a pin touching the floor
        batch = _Batch(self._shared, "/places/markers", marker.vertices, marker.faces, PLACE_RGB)
        size = np.tile((0.18, 0.18, 0.45), (len(xy), 1))
        batch.update(np.column_stack((xy, np.zeros(len(xy)))), size)
        for i, (name, (x, y)) in enumerate(places.items()):
            self.server.scene.add_label(
                f"/places/label_{i}",
                name,
                position=(x, y + 0.25, 0.5),
                anchor="bottom-center",
                font_screen_scale=0.85,
            )

    # -- paths -------------------------------------------------------------------------

    def _add_paths(self) -> None:
        self._draw_paths(self._shared)

    def set_paths(self, raw_xy: NDArray[np.floating], smoothed_xy: NDArray[np.floating]) -> None:
        """The planner's raw cell path and the smoothed curve, each `(N, 2)` world points."""
        with self._lock:
            self._path_xy = (raw_xy, smoothed_xy)
            for scope in self._scopes.values():
                self._draw_paths(scope)

    def _draw_paths(self, scope: Scope) -> None:
        """Both path lines in one scope, at that scope's opacity."""
        nodes = self._path_nodes.get(scope.key)
        if nodes is None:
            dummy = np.zeros((1, 2, 3), dtype=np.float32)
            nodes = tuple(
                scope.scene.add_line_segments(
                    name, dummy, rgb, thickness=thickness, position=(0, 0, z), visible=False
                )
                for name, rgb, thickness, z in (
                    ("/paths/raw/lines", RAW_PATH_RGB, 0.05, _Z_RAW_PATH),
                    ("/paths/smoothed/lines", SMOOTH_PATH_RGB, 0.09, _Z_SMOOTH_PATH),
                )
            )
            self._path_nodes[scope.key] = nodes
        alpha = scope.opacity["paths"]
        with scope.atomic():
            for handle, xy, rgb in zip(
                nodes, self._path_xy, (RAW_PATH_RGB, SMOOTH_PATH_RGB), strict=True
            ):
                xy = np.asarray(xy, dtype=np.float32).reshape(-1, 2)
                if len(xy) < 2 or alpha <= 0.0:
                    handle.visible = False
                    continue
                xyz = np.column_stack((xy, np.zeros(len(xy), dtype=np.float32)))
                handle.points = np.stack((xyz[:-1], xyz[1:]), axis=1)
                # Lines have no opacity in viser: blend toward the floor they lie on (which
                # renders a little darker under the lights: at 0 the lines are hidden).
                shade = np.round(alpha * np.array(rgb) + (1 - alpha) * np.array(FLOOR_RGB))
                handle.colors = np.broadcast_to(shade.astype(np.uint8), (len(xy) - 1, 2, 3))
                handle.visible = True

    # -- wavefront ---------------------------------------------------------------------

    def tick(self, now: float | None = None) -> None:
        """Advance the wavefront's replay and fade: a few small messages, whatever its size."""
        self.wavefront.tick(now)

    # -- clicks and floor drags --------------------------------------------------------

    def on_floor_drag(self, callback: FloorDragCallback) -> FloorDragCallback:
        """Call `callback(client, x, y, phase)` while a browser drags across the floor
        (~20 Hz, in phase order on viser's event loop: keep it short). A drag on the floor
        no longer orbits the camera; the right button still pans. Usable as a decorator."""
        self._floor_callbacks.append(callback)
        return callback

    async def _on_floor_drag(self, event: viser.SceneNodeDragEvent) -> None:
        """A drag's points off the map are dropped, except its end, which is moved onto the
        map's edge: the tools that act at the end (pose, goal) must hear of it."""
        camera = np.asarray(event.client.camera.position, dtype=np.float64)
        hit = _ray_to_plane(camera, np.asarray(event.end_position) - camera, 0.0)
        if hit is None:
            return
        x, y = float(hit[0]), float(hit[1])
        if not self.frame.contains_point(x, y):
            if event.phase != "end":
                return
            f, inset = self.frame, 1e-6
            x = min(max(x, f.origin[0] + inset), f.origin[0] + f.width_m - inset)
            y = min(max(y, f.origin[1] + inset), f.origin[1] + f.height_m - inset)
        for callback in self._floor_callbacks:
            callback(event.client, x, y, event.phase)

    def floor_point(
        self, ray_origin: ArrayLike, ray_direction: ArrayLike
    ) -> tuple[float, float] | None:
        """Where a click ray meets the floor (z = 0), or None if it misses the map."""
        hit = _ray_to_plane(ray_origin, ray_direction, 0.0)
        if hit is None or not self.frame.contains_point(float(hit[0]), float(hit[1])):
            return None
        return float(hit[0]), float(hit[1])

"""The D* wavefront as a layer people can study: the cells a replan expanded, drawn once.

A replan's expanded cells are merged into rectangles of one colour (lowered, raised, or on
the new path) and sent once, as a few batched meshes: one per slice of the expansion order,
so that a slow-motion replay only toggles visibility, and fading only changes one opacity
per node. What a frame costs therefore does not grow with the wavefront's size; what a
replan costs is ~72 bytes per rectangle (four vertices, two triangles).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import viser
from numpy.typing import NDArray

from medagv_viz.app._scopes import Scope, ScopeKey, atomic_all
from medagv_viz.ward import GridFrame

RGB = tuple[int, int, int]

# Lit meshes render lighter than their colour (e.g. 52, 130, 219 shows as 95, 168, 225): these
# show as a clear blue, orange and green.
WAVE_LOWERED_RGB: RGB = (20, 90, 200)
WAVE_RAISED_RGB: RGB = (235, 105, 0)
WAVE_PATH_RGB: RGB = (40, 150, 20)
_WAVE_RGB = (WAVE_LOWERED_RGB, WAVE_RAISED_RGB)
LAYER = "wavefront"
"""The layer's name in a scope's opacities."""
SLICES = 12
"""Slices of the expansion order; a replay reveals one after the other."""
_QUAD_F = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
_NO_VERTICES = np.zeros((3, 3), dtype=np.float32)  # a hidden mesh's stand-in: one flat triangle
_NO_FACES = np.array([[0, 1, 2]], dtype=np.uint32)


def cell_boxes(
    flat: NDArray[np.int64], labels: NDArray[np.int64], cols: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Cover the cells `flat` (`row * cols + col`, ascending, unique) labelled `labels`
    (non-zero; every other cell is 0) with few boxes of one label each; the work grows with
    the cells, not with the map.

    Row runs of equal labels, then identical runs in consecutive rows merged upwards.
    Returns `(B, 4)` half-open `[row0, row1, col0, col1]` boxes that tile the labelled
    cells exactly, and each box's label `(B,)`.
    """
    if flat.size == 0:
        return np.empty((0, 4), dtype=np.int64), np.empty(0, dtype=np.int64)
    rows, col = np.divmod(flat, cols)
    start = np.ones(flat.size, dtype=bool)  # where a row run of one label begins
    start[1:] = (flat[1:] != flat[:-1] + 1) | (rows[1:] != rows[:-1]) | (labels[1:] != labels[:-1])
    first = np.flatnonzero(start)
    last = np.append(first[1:], flat.size) - 1
    rows, c0, c1, lab = rows[first], col[first], col[last] + 1, labels[first]
    order = np.lexsort((rows, c0, c1, lab))
    rows, c0, c1, lab = rows[order], c0[order], c1[order], lab[order]
    new = np.ones(rows.size, dtype=bool)
    new[1:] = (
        (lab[1:] != lab[:-1])
        | (c0[1:] != c0[:-1])
        | (c1[1:] != c1[:-1])
        | (rows[1:] != rows[:-1] + 1)
    )
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], rows.size) - 1
    boxes = np.column_stack((rows[starts], rows[ends] + 1, c0[starts], c1[starts]))
    return boxes.astype(np.int64), lab[starts].astype(np.int64)


def wavefront_labels(
    shape: tuple[int, int],
    cells: NDArray[np.integer],
    raised: NDArray[np.bool_],
    path_cells: NDArray[np.integer] | None = None,
    slices: int = SLICES,
    path_halo: int = 1,
) -> tuple[NDArray[np.int64], NDArray[np.int64], int]:
    """Label each labelled cell by its last expansion: `1 + 2 * slice + raised`, and
    `1 + 2 * slices` for the new path's cells and the `path_halo` cells around them (which
    win over both), so that the band shows on either side of the path's line. Returns the
    labelled flat cells (ascending), their labels (every other cell is 0) and how many
    cells were expanded. No map-sized array: a replan frame pays for the cells it shows
    (the page faults of fresh map-sized arrays were most of the layer's cost)."""
    rows_n, cols_n = shape
    cells = np.asarray(cells, dtype=np.int64).reshape(-1)
    raised = np.asarray(raised, dtype=bool).reshape(-1)
    k = len(cells)
    expanded = np.empty(0, dtype=np.int64)
    labels = np.empty(0, dtype=np.int64)
    if k:
        expanded, first = np.unique(cells[::-1], return_index=True)
        last = k - 1 - first  # index of each cell's last expansion
        labels = 1 + 2 * (last * slices // k) + raised[last].astype(np.int64)
    if path_cells is None or len(path_cells) == 0:
        return expanded, labels, expanded.size
    r, c = np.divmod(np.asarray(path_cells, dtype=np.int64).reshape(-1), cols_n)
    span = np.arange(-path_halo, path_halo + 1)
    hr = (r[:, None, None] + span[None, :, None]).repeat(len(span), axis=2).reshape(-1)
    hc = (c[:, None, None] + span[None, None, :]).repeat(len(span), axis=1).reshape(-1)
    inside = (hr >= 0) & (hr < rows_n) & (hc >= 0) & (hc < cols_n)
    halo = hr[inside] * cols_n + hc[inside]
    both = np.concatenate((halo, expanded))
    marks = np.concatenate((np.full(halo.size, 1 + 2 * slices, dtype=np.int64), labels))
    flat, pick = np.unique(both, return_index=True)  # the first: the halo wins
    return flat, marks[pick], expanded.size


@dataclass
class _Copy:
    """The layer's meshes in one scope: every (slice, colour) mesh ever made there, reused by
    later replans (creating a viser handle costs ~1 ms: it reads its type hints), and the ones
    in use per slice."""

    scope: Scope
    pool: dict[tuple[int, int], viser.MeshHandle] = field(default_factory=dict)
    nodes: list[list[viser.MeshHandle]] = field(
        default_factory=lambda: [[] for _ in range(SLICES + 1)]
    )

    @property
    def opacity(self) -> float:
        return self.scope.opacity[LAYER]


class WavefrontLayer:
    """The last replan's wavefront, under one scene node, shown until the next replan.

    `show()` sends the cells once; `tick()` (every frame) reveals slices during a replay,
    then, if `hold` is finite, fades the layer out over `fade` seconds. It is drawn in every
    scope (`add_scope`: the shared scene and each browser's own), each at its own opacity.
    """

    def __init__(
        self,
        scope: Scope,
        frame: GridFrame,
        root: str,
        z: float,
        *,
        hold: float = math.inf,
        fade: float = 1.0,
    ) -> None:
        self.frame, self.root, self.z = frame, root, z
        self.hold = hold
        self.fade = fade
        self._lock = threading.RLock()
        self._copies: dict[ScopeKey, _Copy] = {scope.key: _Copy(scope)}
        self._geometry: dict[tuple[int, int], tuple[NDArray[np.float32], NDArray[np.uint32]]] = {}
        self._visible = [False] * (SLICES + 1)
        self._left = 1.0  # the share of each scope's opacity shown (the fade lowers it)
        self._t0: float | None = None  # when the layer (or its replay) started
        self._replay = 0.0  # seconds the current reveal takes (0: all at once)
        self.cells = 0  # expanded cells in the layer
        self.boxes = 0  # rectangles they were merged into
        self._fill(self._copies[scope.key])

    @property
    def showing(self) -> bool:
        return any(self._visible)

    def nodes(self, key: ScopeKey = None) -> list[list[viser.MeshHandle]]:
        """The meshes in use per slice in one scope (the shared scene by default)."""
        return self._copies[key].nodes

    def show(
        self,
        cells: NDArray[np.integer],
        raised: NDArray[np.bool_],
        path_cells: NDArray[np.integer] | None = None,
        *,
        replay: float = 0.0,
        now: float | None = None,
    ) -> None:
        """Replace the layer with one replan's expanded flat cells (`row * cols + col`,
        expansion order), which of them rose in cost, and the new path's cells `(N, 2)` as
        rows and columns. It stays until the next replan (or `hold` s); `replay` > 0 reveals
        it slice by slice over that many seconds."""
        frame = self.frame
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        raised = np.asarray(raised, dtype=bool).reshape(-1)
        if len(raised) != len(cells):
            raise ValueError(f"{len(cells)} cells but {len(raised)} raised flags")
        flat = None
        if path_cells is not None:
            rc = np.asarray(path_cells, dtype=np.int64).reshape(-1, 2)
            flat = rc[:, 0] * frame.cols + rc[:, 1]
        labelled, labels, expanded = wavefront_labels(frame.shape, cells, raised, flat)
        boxes, lab = cell_boxes(labelled, labels, frame.cols)
        res, (ox, oy) = frame.resolution, frame.origin
        x0, y0 = ox + boxes[:, 2] * res, oy + boxes[:, 0] * res
        x1, y1 = ox + boxes[:, 3] * res, oy + boxes[:, 1] * res
        zeros = np.zeros(len(boxes))
        corners = np.stack(
            (
                np.column_stack((x0, y0, zeros)),
                np.column_stack((x1, y0, zeros)),
                np.column_stack((x1, y1, zeros)),
                np.column_stack((x0, y1, zeros)),
            ),
            axis=1,
        ).astype(np.float32)  # (B, 4, 3), counter-clockwise seen from above
        geometry = {}
        for g in range(SLICES + 1):
            for colour in range(1 if g == SLICES else 2):
                mine = lab == 1 + 2 * g + colour
                if mine.any():
                    quads = corners[mine]
                    faces = (
                        _QUAD_F[None, :, :]
                        + 4 * np.arange(len(quads), dtype=np.uint32)[:, None, None]
                    )
                    geometry[(g, colour)] = (quads.reshape(-1, 3), faces.reshape(-1, 3))
        with self._lock:
            self._t0 = time.monotonic() if now is None else now
            self._replay = replay
            self._left = 1.0
            self.cells, self.boxes = expanded, len(boxes)
            self._geometry = geometry
            self._visible = [replay <= 0] * (SLICES + 1)
            for copy in self._copies.values():
                self._draw(copy)
        self.tick(self._t0)

    def _draw(self, copy: _Copy) -> None:
        """Put the current geometry into one scope, reusing its meshes, in one batch there:
        the browser never pairs new faces with old vertices."""
        shown = round(copy.opacity * self._left, 2)
        copy.nodes = [[] for _ in range(SLICES + 1)]
        with copy.scope.atomic():
            for key, unused in copy.pool.items():
                if key not in self._geometry and unused.visible:
                    unused.visible = False
            for (g, colour), (vertices, faces) in self._geometry.items():
                node = copy.pool.get((g, colour))
                if node is None:
                    node = self._add_node(copy, g, colour, vertices, faces, shown)
                else:
                    node.vertices, node.faces = vertices, faces
                    node.opacity, node.visible = shown, self._visible[g]
                copy.nodes[g].append(node)

    def _add_node(
        self,
        copy: _Copy,
        g: int,
        colour: int,
        vertices: NDArray[np.float32],
        faces: NDArray[np.uint32],
        opacity: float,
    ) -> viser.MeshHandle:
        """One (slice, colour) mesh of a scope, kept in its pool."""
        node = copy.scope.scene.add_mesh_simple(
            f"{self.root}/slice_{g:02d}_{colour}",
            vertices,
            faces,
            color=WAVE_PATH_RGB if g == SLICES else _WAVE_RGB[colour],
            opacity=opacity,
            flat_shading=True,
            cast_shadow=False,
            receive_shadow=False,
            position=(0.0, 0.0, self.z),
            visible=self._visible[g] and (g, colour) in self._geometry,
        )
        copy.pool[(g, colour)] = node
        return node

    def _fill(self, copy: _Copy) -> None:
        """Every (slice, colour) mesh of a scope made now, hidden, so that no replan pays for
        making them (~1 ms each, 25 in all)."""
        with copy.scope.atomic():
            for g in range(SLICES + 1):
                for colour in range(1 if g == SLICES else 2):
                    if (g, colour) not in copy.pool:
                        self._add_node(copy, g, colour, _NO_VERTICES, _NO_FACES, copy.opacity)

    def add_scope(self, scope: Scope) -> None:
        """Draw the layer in one more scope (a browser that connected), as it is now."""
        with self._lock:
            copy = _Copy(scope)
            self._copies[scope.key] = copy
            self._fill(copy)
            self._draw(copy)

    def drop_scope(self, key: ScopeKey, remove: bool) -> None:
        """Stop drawing in a scope; `remove` its meshes too (else they went with it)."""
        with self._lock:
            copy = self._copies.pop(key, None)
            if copy is not None and remove:
                for node in copy.pool.values():
                    node.remove()

    def replay(self, duration: float, now: float | None = None) -> None:
        """Reveal the layer again, slice by slice in expansion order, over `duration` s."""
        with self._lock:
            if not self._geometry:
                return
            self._t0 = time.monotonic() if now is None else now
            self._replay = duration
            self._set_fade(1.0)
            for g in range(SLICES + 1):
                self._set_visible(g, False)
        self.tick(self._t0)

    def set_opacity(self, key: ScopeKey, opacity: float) -> None:
        """One scope's opacity while shown (a fade scales it down)."""
        with self._lock:
            copy = self._copies.get(key)
            if copy is None:
                return
            copy.scope.opacity[LAYER] = float(opacity)
            shown = round(copy.opacity * self._left, 2)
            with copy.scope.atomic():
                for nodes in copy.nodes:
                    for node in nodes:
                        node.opacity = shown

    def clear(self) -> None:
        with self._lock, atomic_all(c.scope for c in self._copies.values()):
            for g in range(SLICES + 1):
                self._set_visible(g, False)
            for copy in self._copies.values():
                copy.nodes = [[] for _ in range(SLICES + 1)]
            self._geometry = {}
            self._t0 = None
            self.cells = self.boxes = 0

    def tick(self, now: float | None = None) -> None:
        """Reveal due slices, then fade out once `hold` seconds have passed since the reveal."""
        now = time.monotonic() if now is None else now
        with self._lock, atomic_all(c.scope for c in self._copies.values()):
            if self._t0 is None:
                return
            age = now - self._t0
            if self._replay > 0 and age < self._replay:
                due = int(age / self._replay * SLICES) + 1
                for g in range(SLICES):
                    self._set_visible(g, g < due)
                self._set_visible(SLICES, False)
                return
            for g in range(SLICES + 1):
                self._set_visible(g, True)
            shown_for = age - max(self._replay, 0.0)
            if shown_for < self.hold:
                self._set_fade(1.0)
                return
            left = 1.0 - (shown_for - self.hold) / self.fade if self.fade > 0 else 0.0
            if left <= 0:
                for g in range(SLICES + 1):
                    self._set_visible(g, False)
                self._t0 = None
                return
            self._set_fade(round(left, 2))

    def _set_visible(self, g: int, visible: bool) -> None:
        if self._visible[g] == visible:
            return
        self._visible[g] = visible
        for copy in self._copies.values():
            with copy.scope.atomic():
                for node in copy.nodes[g]:
                    node.visible = visible

    def _set_fade(self, left: float) -> None:
        """Show `left` (0-1) of every scope's opacity."""
        if left == self._left:
            return
        self._left = left
        for copy in self._copies.values():
            shown = round(copy.opacity * left, 2)
            with copy.scope.atomic():
                for nodes in copy.nodes:
                    for node in nodes:
                        node.opacity = shown

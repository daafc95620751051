"""The metric frame of an occupancy grid: resolution, origin and the world<->cell mapping."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MAX_CELLS = 4096 * 4096  # ~17 M cells: the planner's arrays stay well under a few GB
MAX_COORD_M = 1e6  # |x|, |y| of any world point; beyond, float64 loses sub-micron steps


def grid_size_problem(rows: float, cols: float) -> str | None:
    """Why a grid of rows x cols cells may not be allocated, or None; checked before any
    array is made, so a typo in a size never exhausts the memory."""
    if rows * cols <= MAX_CELLS:
        return None
    return (
        f"{_count(cols)} x {_count(rows)} = {_count(rows * cols)} cells; the limit is "
        f"{MAX_CELLS:,} cells (e.g. 4096 x 4096): use a coarser resolution or a smaller map"
    )


def _count(value: float) -> str:
    return f"{value:,.0f}" if value < 1e12 else f"{value:.3g}"


@dataclass(frozen=True)
class GridFrame:
    """Where a `[row, col]` grid lies in the world (ROS REP-103: x east, y north, metres).

    Row 0 is the bottom row and `origin` is the world position of the lower-left corner of
    cell (0, 0), as in a ROS map_server map.
    """

    rows: int
    cols: int
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def width_m(self) -> float:
        return self.cols * self.resolution

    @property
    def height_m(self) -> float:
        return self.rows * self.resolution

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The `(row, col)` containing world point (x, y): floor((p - origin) / resolution)."""
        return (
            math.floor((y - self.origin[1]) / self.resolution),
            math.floor((x - self.origin[0]) / self.resolution),
        )

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """The world position of the centre of cell `(row, col)`."""
        return (
            self.origin[0] + (col + 0.5) * self.resolution,
            self.origin[1] + (row + 0.5) * self.resolution,
        )

    def cells_to_world(self, cells: NDArray[np.integer]) -> NDArray[np.float64]:
        """Centres of an `(N, 2)` array of `[row, col]` cells as `(N, 2)` `[x, y]` points."""
        rc = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        return np.column_stack(
            (
                self.origin[0] + (rc[:, 1] + 0.5) * self.resolution,
                self.origin[1] + (rc[:, 0] + 0.5) * self.resolution,
            )
        )

    def contains_cell(self, row: int, col: int) -> bool:
        return 0 <= row < self.rows and 0 <= col < self.cols

    def contains_point(self, x: float, y: float) -> bool:
        return self.contains_cell(*self.world_to_cell(x, y))

    def cell_centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World x and y of every cell centre, each shaped `(rows, cols)`."""
        xs = self.origin[0] + (np.arange(self.cols) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(self.rows) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

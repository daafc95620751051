"""The planners behind one small typed API: incremental D* Lite and from-scratch A*.

Both price moves with the same `CostModel` over the same `CostField` and return a
`PlanResult` carrying the path, its cost, the work done and the wavefront of the search.
"""

from __future__ import annotations

import logging
import math
import mmap
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from medagv_viz.planning import _kernels as k
from medagv_viz.planning._field import CostField
from medagv_viz.planning._model import CostModel

Cell = tuple[int, int]
LOG_CAPACITY = 1 << 20
HEAP_START = 256  # D* Lite's first heap capacity (states); it grows as the search needs
HEAP_GROWTH = 1.5  # by this factor: doubling left up to half of a large heap unused
BAND_MARGIN_M = 2.5  # how much dearer (m) a repaired path may get and keep the band's focus
COMPILE_NOTICE = "compiling the planner's kernels once (about 15 s; cached afterwards)"
log = logging.getLogger(__name__)


class PlanningError(ValueError):
    """A query the planner cannot answer: start or goal off the map or inside an obstacle."""


@dataclass(frozen=True)
class Wavefront:
    """The cells a (re)plan expanded, in expansion order.

    `raised[i]` is True where the cell's cost rose (D* Lite's under-consistent expansion,
    the wave that clears stale costs after a new obstacle) and False where it fell.
    `truncated` says the log filled up before the search ended.
    """

    cells: NDArray[np.int64]
    raised: NDArray[np.bool_]
    truncated: bool = False

    def __len__(self) -> int:
        return int(self.cells.shape[0])


_NO_WAVEFRONT = Wavefront(np.empty(0, dtype=np.int64), np.empty(0, dtype=np.bool_))
_NO_WAVEFRONT.cells.flags.writeable = False
_NO_WAVEFRONT.raised.flags.writeable = False


@dataclass(frozen=True)
class PlanResult:
    """The answer of one plan or replan. `cost` (m) is +inf and `cells` empty when unreachable."""

    reachable: bool
    cost: float
    cells: NDArray[np.int64]
    points: NDArray[np.float64]
    headings: NDArray[np.float64]
    expanded: int
    plan_ms: float
    wavefront: Wavefront

    @property
    def length_m(self) -> float:
        if self.points.shape[0] < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


class Planner(Protocol):
    """What the simulation needs of a planner: plan, then tell it what changed and ask again."""

    field: CostField
    model: CostModel

    def plan(self, start: Cell, goal: Cell, heading: float = 0.0) -> PlanResult: ...
    def move_start(self, start: Cell, heading: float = 0.0) -> None: ...
    def set_goal(self, goal: Cell) -> None: ...
    def notify_changed(self, cells: NDArray[np.int64]) -> None: ...
    def replan(self) -> PlanResult: ...


def heading_index(yaw: float) -> int:
    """The nearest of the 8 lattice headings (0 = east, counter-clockwise)."""
    return int(round(yaw / (math.pi / 4.0))) % 8


class _GridSearch:
    """What both planners share: the field, the packed model parameters, result building."""

    def __init__(self, field: CostField, model: CostModel | None = None) -> None:
        self.field = field
        self.model = model or field.model
        self.heads = 8 if self.model.uses_lattice else 1
        self._rows, self._cols = field.frame.shape
        turn = k.TURN_NONE
        if self.model.c > 0:
            turn = k.TURN_ANGLE if self.model.turn == "angle" else k.TURN_DEVIATION
        self._ip = np.array(
            [self.heads, int(self.model.corner_cutting), turn, -1, -1, 0, 0, 0], dtype=np.int64
        )
        # The kernels count in cell lengths: a cost in metres divided by the resolution. The
        # model's c is in metres per radian turned (so c / res cell lengths), or in metres
        # per metre travelled and radian deviated (the same in cell lengths per cell length).
        self._res = field.frame.resolution
        turn_w = self.model.c / self._res if self.model.turn == "angle" else self.model.c
        self._fp = np.array(
            [self.model.diagonal, turn_w, self.model.heuristic_weight], dtype=np.float64
        )
        self._mult = field.multiplier.reshape(-1)
        self._emask = field.edge_blocked.reshape(-1)
        self._log = np.empty(LOG_CAPACITY, dtype=np.int32)
        # the last descent: its states, cells, points and headings
        self._geometry: (
            tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]
            | None
        ) = None
        self.start: Cell | None = None
        self.goal: Cell | None = None
        self._start_heading = 0

    @property
    def n_states(self) -> int:
        return self._rows * self._cols * self.heads

    def _check(self, cell: Cell, what: str) -> Cell:
        row, col = int(cell[0]), int(cell[1])
        if not self.field.frame.contains_cell(row, col):
            raise PlanningError(
                f"{what} cell ({row}, {col}) lies outside the {self._rows}x{self._cols} map"
            )
        if self.field.blocked[row, col]:
            x, y = self.field.frame.cell_to_world(row, col)
            raise PlanningError(
                f"{what} ({x:.2f}, {y:.2f}) lies inside an obstacle (inflated by the AGV radius "
                f"{self.model.robot_radius} m); choose a free point"
            )
        return (row, col)

    def set_goal(self, goal: Cell) -> None:
        raise NotImplementedError

    def move_start(self, start: Cell, heading: float = 0.0) -> None:
        raise NotImplementedError

    def replan(self) -> PlanResult:
        raise NotImplementedError

    def plan(self, start: Cell, goal: Cell, heading: float = 0.0) -> PlanResult:
        """Plan from scratch; start and goal must be free cells of the map."""
        self._check(start, "start")
        self.set_goal(goal)
        self.move_start(start, heading)
        return self.replan()

    def _place_start(self, start: Cell, heading: float) -> None:
        start = (int(start[0]), int(start[1]))
        if not self.field.frame.contains_cell(*start):
            raise PlanningError(
                f"start cell {start} lies outside the {self._rows}x{self._cols} map"
            )
        self.start = start
        self._start_heading = heading_index(heading)

    def _start_state(self) -> int:
        assert self.start is not None
        return (self.start[0] * self._cols + self.start[1]) * self.heads + (
            self._start_heading if self.heads == 8 else 0
        )

    def _set_goal_params(self, goal: Cell) -> None:
        self.goal = goal
        self._ip[k.IP_GOAL_R] = goal[0]
        self._ip[k.IP_GOAL_C] = goal[1]

    def _result(
        self, states: NDArray[np.int64], cost: float, expanded: int, logged: int, ms: float
    ) -> PlanResult:
        if logged == 0:
            wavefront = _NO_WAVEFRONT  # a replan that expanded nothing (most pedestrian steps)
        else:
            expanded_cells, raised = k.decode_log(self._log[:logged])
            wavefront = Wavefront(expanded_cells, raised, truncated=logged >= LOG_CAPACITY)
        if self._geometry is not None and self._geometry[0] is states:
            cells, points, headings = self._geometry[1:]  # the same descent as last time
        else:
            frame = self.field.frame
            x0, y0 = (float(v) for v in frame.origin)
            shift = self.heads.bit_length() - 1
            start_yaw = self._start_heading * math.pi / 4.0
            cells, points, headings = k.path_geometry(
                states, shift, self._cols, x0, y0, self._res, start_yaw
            )
            self._geometry = (states, cells, points, headings)
        reachable = states.shape[0] > 0 and math.isfinite(cost)
        return PlanResult(
            reachable=reachable,
            cost=float(cost) * self._res if reachable else math.inf,
            cells=cells,
            points=points,
            headings=headings,
            expanded=int(expanded),
            plan_ms=ms,
            wavefront=wavefront,
        )

    def path_cost(self, cells: NDArray[np.int64], heading: float = 0.0) -> float:
        """The cost model's price (m) of a cell path (for checking one planner against another)."""
        flat = cells[:, 0] * self._cols + cells[:, 1]
        if self.heads == 8:
            states = flat * 8
            states[0] += heading_index(heading)
            moves = np.diff(cells, axis=0)
            for i, (dr, dc) in enumerate(moves, start=1):
                states[i] += _move_index(int(dr), int(dc))
        else:
            states = flat
        cost = k.path_cost(
            self._mult, self._emask, self._rows, self._cols, states, self._ip, self._fp
        )
        return float(cost) * self._res


def warm_up(notice_after: float = 2.0) -> None:
    """Load (or compile, once: ~15 s) every planner kernel on a tiny grid, so that no later
    plan, replan or benchmark pays for compilation.

    Loading numba's cache takes about a second; when warming up takes longer than
    `notice_after` seconds, numba is compiling, and one INFO record (`COMPILE_NOTICE`, on this
    module's logger, which the CLI shows) says so while it runs.
    """
    from medagv_viz.planning._form_search import FormSearch
    from medagv_viz.ward import GridFrame

    timer = threading.Timer(notice_after, log.info, (COMPILE_NOTICE,))
    timer.daemon = True
    timer.start()
    try:
        frame = GridFrame(6, 6, 1.0)
        for model in (
            CostModel(d=1.0),
            CostModel(c=0.5, turn="angle"),
            CostModel(c=0.5, turn="deviation"),
        ):
            field = CostField(frame, np.zeros(frame.shape, dtype=np.bool_), model)
            for planner in (DStarLite(field), DStarLite(field, wide=True), AStar(field)):
                planner.plan((0, 0), (5, 5))
                _add_and_remove_a_circle(field, planner)
                if isinstance(planner, DStarLite):
                    planner.warm_up_repair()
            for d in (DStarLite(field), DStarLite(field, wide=True)):
                d.plan((0, 0), (5, 5))
                if d.prepare_repairs():  # the lattice: its band kernels (band_lower on a change)
                    _add_and_remove_a_circle(field, d)
                    _prepare_in_the_background(field, d)
            for form in (replace(model, cost_form="paper"), replace(model, heuristic="euclidean")):
                FormSearch(CostField(frame, field.occupied, form)).plan((0, 0), (5, 5))
    finally:
        timer.cancel()


def _add_and_remove_a_circle(field: CostField, planner: Planner) -> None:
    """Replan after a circle appears near (3.5, 2.5) and again after it goes (warm-up)."""
    from medagv_viz.ward import Circle

    handle, changed = field.add_circle(Circle(3.5, 2.5, 0.4))
    planner.notify_changed(changed)
    planner.replan()
    planner.notify_changed(field.remove_circle(handle))
    planner.replan()


def _prepare_in_the_background(field: CostField, planner: DStarLite) -> None:
    """A band begun on a given field in the background, put in use after a cell got cheaper
    than that field (warm-up)."""
    from medagv_viz.ward import Circle

    handle, changed = field.add_circle(Circle(3.5, 2.5, 0.4))
    planner.notify_changed(changed)
    planner.begin_prepare(base=(field.multiplier.copy(), field.edge_blocked.copy()))
    planner.notify_changed(field.remove_circle(handle))
    planner.finish_prepare()
    planner.replan()


def _move_index(dr: int, dc: int) -> int:
    for i in range(8):
        if k.DR[i] == dr and k.DC[i] == dc:
            return i
    raise ValueError(f"({dr}, {dc}) is not a move between neighbouring cells")


def _lazy_zeros(
    n: int, dtypes: tuple[type[np.generic], ...], dense: bool
) -> tuple[NDArray[Any], ...]:
    """Arrays of `n` zeros of each of `dtypes`, views of one block whose memory the OS maps
    only where a search writes or reads it.

    A `dense` search (the plain grid: it touches 50-90 % of the 4 KB pages of its state)
    takes numpy's zeros, which ask for 2 MB huge pages for a block of 4 MiB or more: a few
    faults instead of thousands (a 4 KB fault costs 2-3 us on this kind of VM, and a fresh
    1000² plan reads, then writes, ~2,900 pages: ~5,400 faults, 8 ms of a 22 ms plan; one
    block also gets huge pages where each array alone, 3.8 MiB of uint32, would not). A
    sparse one (the lattice: ~15 % of its pages) takes a private anonymous mmap of 4 KB
    pages, so it pays memory for the part of the map it touches; huge pages there would map
    nearly all of it, and asking for them on fresh memory can stall on compaction (seen:
    0.2 s -> 1.5 s plans). A shared mapping (mmap's default) would be shmem, whose faults
    cost more still.
    """
    sizes = [np.dtype(t).itemsize * n for t in dtypes]
    total = sum(-(-size // 8) * 8 for size in sizes)  # each view 8-byte aligned
    if dense:
        block = np.zeros(max(total, 1), dtype=np.uint8)
    else:
        flags = mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS
        block = np.frombuffer(mmap.mmap(-1, max(total, 1), flags=flags), dtype=np.uint8)
    out = []
    offset = 0
    for t, size in zip(dtypes, sizes, strict=True):
        out.append(block[offset : offset + size].view(t))
        offset += -(-size // 8) * 8
    return tuple(out)


@dataclass
class _BandJob:
    """What `DStarLite.begin_prepare` computes, and the field it is built on (flat
    multipliers and edge bits): on the lattice the band potential `epot`; on the plain grid
    the potential `pot` (from cell `anchor`)."""

    mult: NDArray[np.float32]
    emask: NDArray[np.uint8]
    epot: NDArray[np.uint32]
    pot: NDArray[np.float64] | None = None
    anchor: int = 0
    settled: int = 0
    thread: threading.Thread | None = None


class DStarLite(_GridSearch):
    """Incremental D* Lite (Koenig & Likhachev) searching back from the goal.

    Plan once with `plan(start, goal)`; afterwards tell it that the robot moved
    (`move_start`) or that cells changed cost (`notify_changed`, after the `CostField`
    changed) and call `replan()`: only the affected part of the search is repaired.
    State per cell on the plain grid: g (a uint32 count of cost quanta, see `kernels.load`;
    float64 for a map whose costs outgrow it) and the heap slot (int32) = 8 bytes, plus the
    potential (float64 per cell) once `prepare_repairs` ran; on the
    lattice 8 states per cell plus the potential (float64 per cell) = 72 bytes, and once
    `prepare_repairs` ran, the band potential (uint32 per state) and the multiplier and edge
    bits last seen and those the band was built on (5 + 5 bytes per cell). rhs is held only
    for the queued states, which are the inconsistent ones (every other state has rhs = g),
    in the heap beside their key and node (float64, int32, g's dtype: 16 bytes; the second
    key is derived, see `kernels._slot_k2`): the heap's arrays grow as the search queues more.
    """

    # g and heap slots: made afresh by `_new_state` for each goal, with the heap's rhs
    _g: NDArray[Any]
    _hpos: NDArray[np.int32]
    _hval: NDArray[Any]

    def __init__(
        self, field: CostField, model: CostModel | None = None, wide: bool = False
    ) -> None:
        super().__init__(field, model)
        self._wide = wide  # g and rhs in float64 (it turns True when a cost outgrows uint32)
        # the heap: key, node and rhs of the queued states, grown as the search needs
        cap = min(HEAP_START, self.n_states)
        self._hk1 = np.empty(cap)
        self._hnode = np.empty(cap, dtype=np.int32)
        self._new_state()
        self._cnt = np.zeros(4, dtype=np.int64)
        self._km = 0.0
        self._last_start: int | None = None
        # the last descent: (start state, states)
        self._path: tuple[int, NDArray[np.int64]] | None = None
        self._touched: list[NDArray[np.int64]] = []  # cells changed since the descent
        # On the lattice (with b = a) the heuristic is a plain-grid cost from the start, which
        # knows the walls: `_pot_ready` says it has been computed for the current goal's search.
        # On the plain grid (b = a) it is the exact cost from the start, so each goal's first
        # search keeps the octile (as fast as A*) and `prepare_repairs` brings the potential.
        use_pot = self.heads == 8 and self.model.heuristic_weight == 1.0
        self._pot_later = self.heads == 1 and self.model.heuristic_weight == 1.0
        self._ip[k.IP_POT] = int(use_pot)
        self._pot = np.full(self._rows * self._cols if use_pot else 1, np.inf)
        self._pot_ready = False
        # the band potential (uint32 quanta per state once `prepare_repairs` ran) and the
        # multipliers and edge bits it was built on
        self._epot = np.zeros(1, dtype=np.uint32)
        self._band_mult = np.empty(1, dtype=np.float32)
        self._band_emask = np.empty(1, dtype=np.uint8)
        self._pot_anchor = 0  # the cell the potential is the cost from
        # what the search last saw of the field (kept once `prepare_repairs` ran: it tells
        # the changes that can make edges cheaper)
        self._seen_mult = np.empty(1, dtype=np.float32)
        self._seen_emask = np.empty(1, dtype=np.uint8)
        self._band_job: _BandJob | None = None  # a band potential being prepared
        self._fresh = True  # g, rhs and hpos hold their initial values (no goal set yet)
        self._searched = False

    def _new_state(self) -> None:
        """Fresh g (0: +inf, see `kernels.load`) and heap slots (slot + 1; 0: not queued), as
        views of one block of zeros (`_lazy_zeros`); the heap's rhs of g's dtype."""
        value = np.float64 if self._wide else np.uint32
        self._g, self._hpos = _lazy_zeros(self.n_states, (value, np.int32), self.heads == 1)
        self._hval = np.empty(self._hnode.shape[0], dtype=value)

    @property
    def bytes_per_cell(self) -> float:
        """Allocated bytes of the search state per map cell (`state_arrays`)."""
        return sum(a.nbytes for a in self.state_arrays()) / (self._rows * self._cols)

    def state_arrays(self) -> tuple[NDArray[Any], ...]:
        """The arrays of the search state: g, heap slots, the heap (key, node, rhs), and on
        the lattice (and the plain grid once prepared) the potential (float64 per cell); on
        the lattice what it last saw of the field and what the band was built on (float32
        and uint8 per cell each) and the band potential (uint32 per state)."""
        arrays = (self._g, self._hpos, self._hk1, self._hnode, self._hval)
        band = (
            self._pot,
            self._epot,
            self._seen_mult,
            self._seen_emask,
            self._band_mult,
            self._band_emask,
        )
        return (*arrays, *band) if self._ip[k.IP_POT] else arrays

    def set_goal(self, goal: Cell) -> None:
        """A new goal invalidates every cost-to-goal: the search starts afresh."""
        goal = self._check(goal, "goal")
        self._set_goal_params(goal)
        if not self._fresh:  # fresh untouched pages rather than writing zeros over them all
            self._new_state()
        self._fresh = False
        self._searched = False  # this goal's search has not run yet (`_choose_width`)
        self._cnt[:] = 0
        self._km = 0.0
        self._path = None
        self._pot_ready = False
        if self._pot_later:  # the octile again, until this goal's `prepare_repairs`
            self._ip[k.IP_POT] = 0
            self._pot = np.full(1, np.inf)
        self._drop_band()
        self._band_job = None  # a band being prepared for the old goal
        self._last_start = self._start_state() if self.start is not None else None
        base = (goal[0] * self._cols + goal[1]) * self.heads
        start = self._start_state() if self.start is not None else base
        for h in range(self.heads):
            self._reserve(1)
            k.dstar_set_rhs(self._cols, base + h, 0.0, *self._search_state(start))

    def move_start(self, start: Cell, heading: float = 0.0) -> None:
        """The robot is now at `start`; km grows by the heuristic distance it moved."""
        self._place_start(start, heading)
        state = self._start_state()
        if self._last_start is not None and not self._ip[k.IP_POT]:
            self._km += k.heuristic(
                self._last_start // self.heads, state // self.heads, self._cols, self._fp
            )
        self._last_start = state

    def notify_changed(self, cells: NDArray[np.int64]) -> None:
        """Cells (flat `row * cols + col`) whose multiplier or edge bits changed in the field."""
        if self.goal is None:
            return
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        if cells.size == 0:
            return
        if self._path is not None:
            self._touched.append(cells)
        self._reserve(9 * cells.size * self.heads)  # each cell re-queues at most 9 cells' states
        k.dstar_notify(
            self._mult,
            self._emask,
            self._rows,
            self._cols,
            cells,
            self._pot_ready,
            self._seen_mult,
            self._seen_emask,
            self._band_mult,
            self._band_emask,
            *self._search_state(self._start_state()),
        )

    def _remember(self, start: int, states: NDArray[np.int64]) -> None:
        self._path = (start, states)
        self._touched = []

    def warm_up_repair(self) -> None:
        """Run the descent-repair kernel once on this search (for `warm_up`: a tiny grid
        rarely takes the path that calls it)."""
        states = self._path[1] if self._path is not None else np.zeros(1, dtype=np.int64)
        k.repaired_descent(
            self._mult,
            self._emask,
            self._rows,
            self._cols,
            self._g,
            states,
            states[:1] // self.heads,
            self._log[:0],
            self._ip,
            self._fp,
        )

    def _cached_descent(self, start: int) -> NDArray[np.int64] | None:
        """The last descent, repaired, when the robot stayed put and this replan's
        expansions were all logged; None when it must be walked again from the start.

        Then only the steps beside a changed or an expanded cell can now go elsewhere:
        those are decided again, and from each that differs the descent is walked until it
        rejoins the path (`kernels.repaired_descent`). Walking the whole path again would
        otherwise be most of such a replan's cost: 0.25 ms for a 930-state path.
        """
        if self._path is None or self._path[0] != start or not self._path[1].size:
            return None  # (no path: the start's g was +inf, where `extract_path` stops)
        logged = int(self._cnt[k.C_LOG])
        if logged >= LOG_CAPACITY:
            return None  # some expanded cells are not in the log
        states = self._path[1]
        if not self._touched and logged == 0:
            return states
        touched, self._touched = self._touched, []
        changed = touched[0] if len(touched) == 1 else np.concatenate([states[:0], *touched])
        repaired, differs = k.repaired_descent(
            self._mult,
            self._emask,
            self._rows,
            self._cols,
            self._g,
            states,
            changed,
            self._log[:logged],
            self._ip,
            self._fp,
        )
        if not differs:
            return states
        self._remember(start, repaired)
        return repaired

    def _reserve(self, extra: int) -> None:
        """Grow the heap arrays (by HEAP_GROWTH, at most one slot per state) to hold `extra`
        more."""
        cap, need = self._hnode.shape[0], int(self._cnt[k.C_HEAP]) + extra
        if need <= cap or cap == self.n_states:
            return
        size = min(max(int(HEAP_GROWTH * cap), need), self.n_states)
        used = int(self._cnt[k.C_HEAP])
        for name in ("_hk1", "_hnode", "_hval"):
            old = getattr(self, name)
            grown = np.empty(size, dtype=old.dtype)
            grown[:used] = old[:used]
            setattr(self, name, grown)

    def _search_state(self, start: int) -> tuple:
        """The kernels' search arguments, in their order: g, heap, counters, key terms."""
        return (
            self._g,
            self._hk1,
            self._hnode,
            self._hval,
            self._hpos,
            self._cnt,
            start,
            self._km,
            self._ip,
            self._fp,
            self._pot,
            self._epot,
        )

    def _drop_band(self) -> None:
        """Stop using the band potential and give its memory back (the next one comes with
        its own array); queued keys are the caller's to refresh."""
        self._ip[k.IP_BAND] = 0
        self._epot = np.zeros(1, dtype=np.uint32)
        self._band_mult = np.empty(1, dtype=np.float32)
        self._band_emask = np.empty(1, dtype=np.uint8)

    def prepare_repairs(self, margin_m: float = BAND_MARGIN_M) -> int:
        """Focus later repairs on the planned path (call after a plan).

        On the lattice, computes the band potential (`kernels.band_potential`): a bound of
        the lattice cost from the start, exact on the states of paths at most `margin_m`
        dearer than the optimum, which tightens the heuristic. A repair whose path gets at
        most `margin_m` dearer then expands only states on old paths within the detour of
        the optimum, however far the change lies from the robot. On the plain grid (heuristic
        weight 1), the heuristic becomes the cost from the start (`kernels.potential_from`),
        exact on the field it was computed on, so a repair expands only states on paths
        cheaper than the repaired one (`margin_m` plays no part). Returns the number of
        states where the bound is exact (0 when there is nothing to prepare).
        """
        self.begin_prepare(margin_m, background=False)
        return self.finish_prepare()

    def begin_prepare(
        self,
        margin_m: float = BAND_MARGIN_M,
        background: bool = True,
        base: tuple[NDArray[np.float32], NDArray[np.uint8]] | None = None,
    ) -> bool:
        """Start `prepare_repairs`' work; `finish_prepare` puts the band in use.

        The band is built on copies of the multipliers and edge bits taken now, or on `base`
        (copies shaped like the field's, nowhere dearer than it: the field without the people
        a simulation tracks, say), with a potential of its own there: E is then consistent on
        every field at least as dear, and only cells that get cheaper than those make it
        follow. In the `background` (a thread: the kernels release the GIL) replans and
        changes go on meanwhile with the heuristic as it was. Returns False when there is
        nothing to prepare.
        """
        self._band_job = None
        plain = self._pot_later
        if not (self._ip[k.IP_POT] or plain) or self.start is None or self.goal is None:
            return False
        start = self._start_state()
        if not k.load(self._g, start) < math.inf:
            return False  # no path (or no plan yet): its backward search would sweep the map
        if plain:
            return self._begin_potential(start // self.heads, background, base)
        self._refresh_potential(start)
        if self._seen_mult.shape != self._mult.shape:  # the first time: what the band needs
            self._seen_mult = self._mult.copy()
            self._seen_emask = self._emask.copy()
        mult, emask = self._job_field(base)
        if base is None:
            pot = self._pot.copy() if background else self._pot
        else:
            pot = np.empty_like(self._pot)
        ip = self._ip.copy()
        ip[k.IP_BAND] = 0  # its own search reads P + T alone
        n = self.n_states
        (epot,) = _lazy_zeros(n, (np.uint32,), False)
        job = _BandJob(mult, emask, epot)
        rows, cols, fp, anchor = self._rows, self._cols, self._fp, self._pot_anchor
        scratch = _lazy_zeros(n, (np.float64, np.uint8, np.float64), False)
        margin = k.quantize(margin_m / self._res)

        def run() -> None:
            if base is not None:
                k.potential_from(mult, emask, rows, cols, anchor, pot, ip, fp)
            job.settled = int(
                k.band_potential(
                    mult, emask, rows, cols, start, ip, fp, pot, job.epot, margin, *scratch
                )
            )

        return self._launch(job, run, background)

    def _job_field(
        self, base: tuple[NDArray[np.float32], NDArray[np.uint8]] | None
    ) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
        """The flat multipliers and edge bits a job is built on: copies taken now, or `base`."""
        if base is None:
            return self._mult.copy(), self._emask.copy()
        return base[0].reshape(-1), base[1].reshape(-1)

    def _launch(self, job: _BandJob, run: Callable[[], None], background: bool) -> bool:
        """Run `job`'s work (`run`) on a thread or now; `finish_prepare` puts it in use."""
        if background:
            job.thread = threading.Thread(target=run, name="medagv-prepare", daemon=True)
            job.thread.start()
        else:
            run()
        self._band_job = job
        return True

    def _cheaper_since(self, job: _BandJob) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The cells cheaper than `job`'s field now (its copy was taken, or in `base`) and
        those with their neighbours (`kernels.cheaper_near`): both empty when none."""
        cells = np.flatnonzero((self._mult < job.mult) | ((job.emask & ~self._emask) != 0))
        if not cells.size:
            return cells, cells
        near = k.cheaper_near(
            cells, self._mult, self._emask, job.mult, job.emask, self._rows, self._cols
        )
        return cells, near

    def _begin_potential(
        self,
        anchor: int,
        background: bool,
        base: tuple[NDArray[np.float32], NDArray[np.uint8]] | None,
    ) -> bool:
        """`begin_prepare` on the plain grid: the potential from cell `anchor`, on copies of
        the field (or on `base`) as the band is."""
        mult, emask = self._job_field(base)
        job = _BandJob(mult, emask, np.zeros(1, dtype=np.uint32), np.empty(mult.shape[0]), anchor)
        rows, cols, ip, fp = self._rows, self._cols, self._ip.copy(), self._fp
        assert job.pot is not None

        def run() -> None:
            cap = k.potential_from(mult, emask, rows, cols, anchor, job.pot, ip, fp)
            job.settled = int(np.count_nonzero(job.pot < cap))

        return self._launch(job, run, background)

    def _finish_potential(self, job: _BandJob) -> int:
        """`finish_prepare` on the plain grid: the potential becomes the heuristic (km is 0
        under it); lowered where the field got cheaper than the one it was computed on."""
        assert job.pot is not None
        if not job.settled:
            return 0
        self._pot, self._pot_anchor = job.pot, job.anchor
        self._ip[k.IP_POT] = 1
        self._ip[k.IP_POT_HEAD] = 0
        self._pot_ready = True
        self._km = 0.0
        start = self._start_state()
        _, near = self._cheaper_since(job)
        if near.size:
            k.potential_lower(
                self._mult, self._emask, self._rows, self._cols, near, *self._search_state(start)
            )
        k.dstar_rekey(self._cols, *self._search_state(start))
        return job.settled

    @property
    def preparing(self) -> bool:
        """Whether a band begun by `begin_prepare` waits for `finish_prepare`."""
        return self._band_job is not None

    def finish_prepare(self) -> int:
        """Put the band that `begin_prepare` computes in use (waiting for it if need be);
        returns its `prepare_repairs` count, 0 when none is pending (a new goal or potential
        since drops it: it would not fit)."""
        job, self._band_job = self._band_job, None
        if job is None:
            return 0
        if job.thread is not None:
            job.thread.join()
        if job.pot is not None:
            return self._finish_potential(job)
        start = self._start_state()
        was_on = self._ip[k.IP_BAND]
        self._drop_band()
        if not job.settled:
            if was_on:
                k.dstar_rekey(self._cols, *self._search_state(start))
            return 0
        self._epot, self._band_mult, self._band_emask = job.epot, job.mult, job.emask
        self._ip[k.IP_BAND] = k.BAND_ALONE
        cells, near = self._cheaper_since(job)
        if cells.size and k.band_follow(
            self._mult, self._emask, self._rows, self._cols, near, cells[:0],
            *self._search_state(start),
        ):  # fmt: skip
            self._ip[k.IP_BAND] = k.BAND_FOLLOWS
        k.dstar_rekey(self._cols, *self._search_state(start))
        return job.settled

    def _refresh_potential(self, start: int) -> None:
        """(Re)compute the potential from the start cell when it is missing or cannot bound
        the cost from the start (the start is unreachable from its anchor), and re-key."""
        if not self._ip[k.IP_POT]:
            return
        cell = start // self.heads
        if self._pot_ready and self._pot[cell] < np.inf:
            return
        self._ip[k.IP_POT_HEAD] = start % self.heads
        self._drop_band()  # a new anchor: keys are refreshed below
        self._band_job = None
        self._pot_anchor = cell
        k.potential_from(
            self._mult, self._emask, self._rows, self._cols, cell, self._pot, self._ip, self._fp
        )
        k.dstar_rekey(self._cols, *self._search_state(start))
        self._pot_ready = True

    def replan(self) -> PlanResult:
        if self.start is None or self.goal is None:
            raise PlanningError("plan(start, goal) must come before replan()")
        t0 = time.perf_counter()
        if not self._searched:
            self._choose_width()
        self._cnt[k.C_LOG] = 0
        start = self._start_state()
        self._refresh_potential(start)
        self._cnt[k.C_EXP] = 0
        while not k.dstar_compute(
            self._mult, self._emask, self._rows, self._cols, *self._search_state(start), self._log
        ):
            self._reserve(8)
        states = self._cached_descent(start)
        if states is None:
            states = k.extract_path(
                self._mult, self._emask, self._rows, self._cols, self._g, start, self._ip, self._fp
            )
            self._remember(start, states)
        cost = k.load(self._g, start)
        if cost == math.inf and self._saturated():
            return self._widen()
        ms = (time.perf_counter() - t0) * 1e3
        return self._result(states, cost, int(self._cnt[k.C_EXP]), int(self._cnt[k.C_LOG]), ms)

    def _choose_width(self) -> None:
        """Before a goal's first search: float64 g and rhs from the start when the straight
        (octile) cost alone reaches half of what uint32 quanta hold, since a route that long
        would likely saturate and be planned twice."""
        assert self.start is not None and self.goal is not None
        dr, dc = abs(self.start[0] - self.goal[0]), abs(self.start[1] - self.goal[1])
        octile = self.model.diagonal * min(dr, dc) + abs(dr - dc)
        if not self._wide and octile >= k.WIDE_LIMIT / 2:
            self._wide = True
            self.set_goal(self.goal)
        self._searched = True

    def _saturated(self) -> bool:
        """Whether a cost outgrew the uint32 quanta (so +inf at the start may be a false one)."""
        return not self._wide and bool(self._cnt[k.C_SAT])

    def _widen(self) -> PlanResult:
        """Plan the current query again from scratch with float64 g and rhs."""
        assert self.goal is not None
        log.info("costs beyond %.0f cell lengths: D* Lite switches to float64", k.WIDE_LIMIT)
        self._wide = True
        self.set_goal(self.goal)
        return self.replan()

    def cost_to_goal(self, cell: Cell) -> float:
        """The settled cost-to-goal (m) of a cell (min over arrival headings on the lattice);
        +inf for a blocked cell but the robot's: nothing can enter one, so the search keeps
        no cost there."""
        base = (cell[0] * self._cols + cell[1]) * self.heads
        return min(k.load(self._g, base + h) for h in range(self.heads)) * self._res


class AStar(_GridSearch):
    """A* from scratch on every query, with the same cost model: the baseline for D* Lite."""

    def set_goal(self, goal: Cell) -> None:
        self._set_goal_params(self._check(goal, "goal"))

    def move_start(self, start: Cell, heading: float = 0.0) -> None:
        self._place_start(start, heading)

    def notify_changed(self, cells: NDArray[np.int64]) -> None:
        """Nothing to repair: every replan searches from scratch."""

    def replan(self) -> PlanResult:
        if self.start is None or self.goal is None:
            raise PlanningError("plan(start, goal) must come before replan()")
        t0 = time.perf_counter()
        states, cost, expanded, logged = k.astar(
            self._mult,
            self._emask,
            self._rows,
            self._cols,
            self._start_state(),
            self._ip,
            self._fp,
            self._log,
        )
        ms = (time.perf_counter() - t0) * 1e3
        return self._result(states, cost, expanded, logged, ms)

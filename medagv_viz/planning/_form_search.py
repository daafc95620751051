"""The paper's cost function read literally (eqs 5/9) and eq. (6)'s Euclidean heuristic.

Eq. (9) adds the turn term c·thr(X) and the threat term d·J(X) to the priority f of a node,
not to the cost of reaching it. Such terms reorder the search without being summed along the
path, so they are no heuristic the incremental D* Lite kernels could keep consistent; this
module searches them from scratch with A* (closed set, first goal popped wins), which is
what a literal implementation of eq. (9) does. The edges cost their length only (metres);
the key terms are in metres too (c per radian, d per unit of threat). The same kernel also
offers the Euclidean heuristic the paper's traditional D* uses (eq. 6).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from medagv_viz.planning import _kernels as k
from medagv_viz.planning._field import CostField
from medagv_viz.planning._model import CostModel
from medagv_viz.planning._planners import (
    AStar,
    DStarLite,
    Planner,
    PlanningError,
    PlanResult,
    _GridSearch,
)

# Node-term parameters (nw): turn weight, threat weight (cell lengths), Euclidean flag.
NW_TURN, NW_THREAT, NW_EUCLID = 0, 1, 2


@njit(cache=True)
def _heuristic(r0, c0, r1, c1, qdiag, euclid):
    dr = abs(r0 - r1)
    dc = abs(c0 - c1)
    if euclid:
        return math.sqrt(dr * dr + dc * dc)
    lo = min(dr, dc)
    return qdiag * lo + (max(dr, dc) - lo)


@njit(cache=True)
def form_astar(mult, emask, threat, rows, cols, start, ip, fp, nw, turn_model, log):
    """A* from `start` with f = a·g + b·h + node terms (eq. 9); returns like `k.astar`.

    `mult` is 1 on free cells and inf on blocked ones, `emask` the field's edge bits (moves
    whose swept disc touches an obstacle, see `CostField.edge_blocked`); `turn_model` picks
    the node's turn term: the angle between the move into X and the move before it (lattice
    states) or the deviation of the move into X from X's bearing to the goal.
    """
    model = k._model(ip, fp)
    shift = k._state_shift(ip)
    hmask = ip[k.IP_HEADS] - 1
    n_states = (rows * cols) << shift
    gr = ip[k.IP_GOAL_R]
    gc = ip[k.IP_GOAL_C]
    goal_cell = gr * cols + gc
    qdiag = k.quantize(fp[k.FP_DIAG])
    w = fp[k.FP_HEUR_W]
    wt = nw[NW_TURN]
    wd = nw[NW_THREAT]
    euclid = nw[NW_EUCLID] > 0
    scell = start >> shift
    sr = scell // cols
    h0 = w * _heuristic(sr, scell - sr * cols, gr, gc, qdiag, euclid)
    g, parent, hk1, hk2, hnode, hpos, cnt = k.forward_arrays(n_states, start, h0)
    found = -1
    while cnt[k.C_HEAP] > 0:
        u, r, c = k.pop_closed(hk1, hk2, hnode, hpos, cnt, log, shift, cols)
        if u >> shift == goal_cell:
            found = u
            break
        head = u & hmask
        g_u = g[u]
        for i in range(8):
            move = k.ORDER[i]
            nr = r + k.DR[move]
            nc = c + k.DC[move]
            if not k._on_map(rows, cols, nr, nc):
                continue
            cost = k.edge_cost(mult, emask, cols, r, c, head, move, model)
            if cost == k.INF:
                continue
            v = ((nr * cols + nc) << shift) | (move & hmask)
            pos = hpos[v]
            if pos == k.CLOSED:
                continue
            nv = g_u + cost
            if pos == 0 or nv < g[v]:
                g[v] = nv
                parent[v] = u
                node = wd * threat[nr * cols + nc]
                if wt > 0:
                    if turn_model == k.TURN_ANGLE:
                        d = abs(head - move)
                        if d > 4:
                            d = 8 - d
                        node += wt * d * (math.pi / 4.0)
                    elif nr != gr or nc != gc:
                        node += wt * k._deviation(move, gr - nr, gc - nc)
                f = nv + w * _heuristic(nr, nc, gr, gc, qdiag, euclid) + node
                k.heap_set(hk1, hk2, hnode, hpos, cnt, v, f, -nv)
    if found < 0:
        return np.empty(0, dtype=np.int64), k.INF, cnt[k.C_EXP], cnt[k.C_LOG]
    return k.trace(parent, found), g[found], cnt[k.C_EXP], cnt[k.C_LOG]


class FormSearch(_GridSearch):
    """A* from scratch on every query, for the models the D* Lite kernels do not price:
    eq. (9)'s node terms (`cost_form="paper"`) and eq. (6)'s Euclidean heuristic.

    With the paper's cost form the edges cost their length (no threat multiplier, no turn
    term) and the turn and threat enter f only; `cost` is then the path's length in metres.
    """

    def __init__(self, field: CostField, model: CostModel | None = None) -> None:
        super().__init__(field, model)
        m = self.model
        paper = m.cost_form == "paper"
        self._turn_model = int(self._ip[k.IP_TURN])
        if paper:
            self._ip[k.IP_TURN] = k.TURN_NONE  # the turn enters f, not the edges
        res = field.frame.resolution
        self._nw = np.array(
            [
                m.c / res if paper else 0.0,
                m.d / res if paper else 0.0,
                1.0 if m.heuristic == "euclidean" else 0.0,
            ]
        )
        self._paper = paper

    def set_goal(self, goal: tuple[int, int]) -> None:
        self._set_goal_params(self._check(goal, "goal"))

    def move_start(self, start: tuple[int, int], heading: float = 0.0) -> None:
        self._place_start(start, heading)

    def notify_changed(self, cells: np.ndarray) -> None:
        """Nothing to repair: every replan searches from scratch."""

    def replan(self) -> PlanResult:
        if self.start is None or self.goal is None:
            raise PlanningError("plan(start, goal) must come before replan()")
        t0 = time.perf_counter()
        field = self.field
        mult = np.where(field.blocked, np.inf, 1.0).reshape(-1) if self._paper else self._mult
        threat = np.where(field.blocked, 0.0, field.threat).reshape(-1)
        states, cost, expanded, logged = form_astar(
            mult,
            self._emask,
            threat,
            self._rows,
            self._cols,
            self._start_state(),
            self._ip,
            self._fp,
            self._nw,
            self._turn_model,
            self._log,
        )
        ms = (time.perf_counter() - t0) * 1e3
        return self._result(states, cost, expanded, logged, ms)


def make_planner(field: CostField, incremental: bool = True) -> Planner:
    """The planner for the field's model: D* Lite (or A* when not `incremental`), or
    `FormSearch` for the models only it prices."""
    if field.model.needs_form_search:
        return FormSearch(field)
    return DStarLite(field) if incremental else AStar(field)

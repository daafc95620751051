"""Compiled search kernels: one edge-cost function, an indexed heap, D* Lite and A*.

State lives in plain arrays passed in by the Python classes (numba caches functions, not
jitclasses). A search state is `cell * heads + heading`: `heads` is 1 on the plain grid and 8
on the heading lattice, where `heading` is the direction of the move that entered the cell.

Every edge cost is rounded to a multiple of 2^-20, so that sums of costs, the heuristic and
km are exact in float64: two equal keys are bit-for-bit equal and the search never stops
early on a rounding tie.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

QUANTUM = 1048576.0  # 2^20
INF = np.inf

# The 8 moves, counter-clockwise from east; heading k points at angle k * pi / 4.
# Rows grow northwards (row 0 at the bottom), columns eastwards.
DR = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
DC = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
# Orthogonal moves first, so that strict "<" prefers them on equal cost (paper §3.2).
ORDER = np.array([0, 2, 4, 6, 1, 3, 5, 7], dtype=np.int64)

# Integer parameters (ip): heads, corner_cutting, turn model, goal row, goal col, log capacity.
IP_HEADS, IP_CORNER, IP_TURN, IP_GOAL_R, IP_GOAL_C = 0, 1, 2, 3, 4
TURN_NONE, TURN_ANGLE, TURN_DEVIATION = 0, 1, 2
# Float parameters (fp): diagonal step, turn weight c, heuristic weight b/a.
FP_DIAG, FP_TURN_W, FP_HEUR_W = 0, 1, 2
# Counters (cnt): heap size, log length, expansions (this call), total expansions.
C_HEAP, C_LOG, C_EXP = 0, 1, 2


@njit(cache=True)
def quantize(x: float) -> float:
    return math.floor(x * QUANTUM + 0.5) / QUANTUM


@njit(cache=True)
def edge_cost(mult, rows, cols, cell, head, k, ip, fp):
    """Cost of leaving `cell` (arrived with `head`) by move `k`, and the cell entered.

    Entering a blocked cell, leaving the map, or (without corner cutting) a diagonal past a
    blocked orthogonal neighbour costs +inf. A blocked cell can always be left, so that an
    AGV that a new obstacle has swallowed can still escape.
    """
    r = cell // cols
    c = cell - r * cols
    nr = r + DR[k]
    nc = c + DC[k]
    if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
        return INF, -1
    nxt = nr * cols + nc
    m = mult[nxt]
    if m == INF:
        return INF, nxt
    diagonal = k & 1
    if (
        diagonal == 1
        and ip[IP_CORNER] == 0
        and (mult[r * cols + nc] == INF or mult[nr * cols + c] == INF)
    ):
        return INF, nxt
    step = fp[FP_DIAG] if diagonal == 1 else 1.0
    cost = step * m
    turn_model = ip[IP_TURN]
    if turn_model == TURN_ANGLE and ip[IP_HEADS] == 8:
        d = abs(head - k) % 8
        if d > 4:
            d = 8 - d
        cost += fp[FP_TURN_W] * d * (math.pi / 4.0)
    elif turn_model == TURN_DEVIATION:
        gr = ip[IP_GOAL_R]
        gc = ip[IP_GOAL_C]
        if nr != gr or nc != gc:
            bearing = math.atan2(gr - nr, gc - nc)
            dev = abs((bearing - k * (math.pi / 4.0) + math.pi) % (2.0 * math.pi) - math.pi)
            cost += fp[FP_TURN_W] * dev
    return quantize(cost), nxt


@njit(cache=True)
def octile(r0, c0, r1, c1, fp):
    """Eq. (8) with the diagonal step quantized like the edge costs (so it stays admissible)."""
    dr = abs(r0 - r1)
    dc = abs(c0 - c1)
    lo = min(dr, dc)
    return quantize(fp[FP_DIAG]) * lo + (max(dr, dc) - lo)


@njit(cache=True)
def heuristic(a_cell, b_cell, cols, fp):
    h = octile(a_cell // cols, a_cell % cols, b_cell // cols, b_cell % cols, fp)
    w = fp[FP_HEUR_W]
    return h if w == 1.0 else quantize(w * h)


# ---------------------------------------------------------------- indexed binary heap


@njit(cache=True)
def _less(hk1, hk2, i, j):
    return hk1[i] < hk1[j] or (hk1[i] == hk1[j] and hk2[i] < hk2[j])


@njit(cache=True)
def _swap(hk1, hk2, hnode, hpos, i, j):
    hk1[i], hk1[j] = hk1[j], hk1[i]
    hk2[i], hk2[j] = hk2[j], hk2[i]
    hnode[i], hnode[j] = hnode[j], hnode[i]
    hpos[hnode[i]] = i
    hpos[hnode[j]] = j


@njit(cache=True)
def _sift_up(hk1, hk2, hnode, hpos, i):
    while i > 0:
        p = (i - 1) >> 1
        if _less(hk1, hk2, i, p):
            _swap(hk1, hk2, hnode, hpos, i, p)
            i = p
        else:
            break


@njit(cache=True)
def _sift_down(hk1, hk2, hnode, hpos, i, n):
    while True:
        left = 2 * i + 1
        if left >= n:
            break
        best = left
        right = left + 1
        if right < n and _less(hk1, hk2, right, left):
            best = right
        if _less(hk1, hk2, best, i):
            _swap(hk1, hk2, hnode, hpos, i, best)
            i = best
        else:
            break


@njit(cache=True)
def heap_set(hk1, hk2, hnode, hpos, cnt, node, k1, k2):
    """Insert `node` with key (k1, k2), or move it there if it is queued already."""
    i = hpos[node]
    if i < 0:
        i = cnt[C_HEAP]
        cnt[C_HEAP] += 1
        hnode[i] = node
        hpos[node] = i
        hk1[i] = k1
        hk2[i] = k2
        _sift_up(hk1, hk2, hnode, hpos, i)
        return
    hk1[i] = k1
    hk2[i] = k2
    _sift_up(hk1, hk2, hnode, hpos, i)
    _sift_down(hk1, hk2, hnode, hpos, hpos[node], cnt[C_HEAP])


@njit(cache=True)
def heap_remove(hk1, hk2, hnode, hpos, cnt, node):
    i = hpos[node]
    if i < 0:
        return
    last = cnt[C_HEAP] - 1
    cnt[C_HEAP] = last
    hpos[node] = -1
    if i == last:
        return
    hk1[i] = hk1[last]
    hk2[i] = hk2[last]
    hnode[i] = hnode[last]
    moved = hnode[i]
    hpos[moved] = i
    _sift_up(hk1, hk2, hnode, hpos, i)
    _sift_down(hk1, hk2, hnode, hpos, hpos[moved], last)


# ---------------------------------------------------------------- D* Lite


@njit(cache=True)
def _successor(mult, rows, cols, s, k, ip, fp):
    """Edge from state s by move k: (cost, next state)."""
    heads = ip[IP_HEADS]
    cost, nxt = edge_cost(mult, rows, cols, s // heads, s % heads, k, ip, fp)
    if nxt < 0:
        return INF, -1
    return cost, nxt * heads + (k if heads == 8 else 0)


@njit(cache=True)
def _predecessor(mult, rows, cols, s, k, ip, fp):
    """The k-th edge into state s: (cost, previous state); -1 when it leaves the map."""
    heads = ip[IP_HEADS]
    cell = s // heads
    move = s % heads if heads == 8 else k
    r = cell // cols - DR[move]
    c = cell % cols - DC[move]
    if r < 0 or r >= rows or c < 0 or c >= cols:
        return INF, -1
    prev_head = k if heads == 8 else 0
    cost, _ = edge_cost(mult, rows, cols, r * cols + c, prev_head, move, ip, fp)
    return cost, (r * cols + c) * heads + prev_head


@njit(cache=True)
def _is_goal(s, ip, cols):
    cell = s // ip[IP_HEADS]
    return cell == ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]


@njit(cache=True)
def _best_rhs(mult, rows, cols, s, g, ip, fp):
    best = INF
    for k in range(8):
        cost, nxt = _successor(mult, rows, cols, s, k, ip, fp)
        if cost < INF:
            v = cost + g[nxt]
            if v < best:
                best = v
    return best


@njit(cache=True)
def _key(s, g, rhs, start, km, cols, fp, heads):
    """D* Lite's key with a focussing tie-break that keeps the search exact.

    k1 = min(g, rhs) + h(start, s) + km. On equal k1, under-consistent states (g < rhs,
    whose stale g could mislead the path) come first; among the rest the one nearer the
    start (larger cost-to-goal) comes first, so open floors expand only a corridor.
    """
    m = min(g[s], rhs[s])
    k1 = m + heuristic(start // heads, s // heads, cols, fp) + km
    k2 = -INF if g[s] < rhs[s] else -m
    return k1, k2


@njit(cache=True)
def _update_vertex(s, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, cols, fp, heads):
    if g[s] != rhs[s]:
        k1, k2 = _key(s, g, rhs, start, km, cols, fp, heads)
        heap_set(hk1, hk2, hnode, hpos, cnt, s, k1, k2)
    else:
        heap_remove(hk1, hk2, hnode, hpos, cnt, s)


@njit(cache=True)
def dstar_update_cells(
    mult, rows, cols, cells, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, ip, fp
):
    """Re-derive rhs of every state whose outgoing edges may have changed with `cells`.

    A cell's multiplier prices the edges into it and, by the corner rule, the diagonals
    between its neighbours: both kinds leave from the cell's 8 neighbours (and the cell).
    """
    heads = ip[IP_HEADS]
    for i in range(cells.shape[0]):
        cell = cells[i]
        r0 = cell // cols
        c0 = cell % cols
        for dr in range(-1, 2):
            r = r0 + dr
            if r < 0 or r >= rows:
                continue
            for dc in range(-1, 2):
                c = c0 + dc
                if c < 0 or c >= cols:
                    continue
                for h in range(heads):
                    s = (r * cols + c) * heads + h
                    if not _is_goal(s, ip, cols):
                        rhs[s] = _best_rhs(mult, rows, cols, s, g, ip, fp)
                    _update_vertex(
                        s, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, cols, fp, heads
                    )


@njit(cache=True)
def dstar_compute(mult, rows, cols, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, ip, fp, log):
    """D* Lite's ComputeShortestPath; logs expanded cells (lowered s, raised ~s) in order."""
    heads = ip[IP_HEADS]
    cap = log.shape[0]
    cnt[C_EXP] = 0
    while cnt[C_HEAP] > 0:
        ms = min(g[start], rhs[start])
        sk1 = ms + km
        sk2 = -ms
        tk1 = hk1[0]
        tk2 = hk2[0]
        top_less = tk1 < sk1 or (tk1 == sk1 and tk2 < sk2)
        if not top_less and rhs[start] == g[start]:
            break
        u = hnode[0]
        nk1, nk2 = _key(u, g, rhs, start, km, cols, fp, heads)
        if tk1 < nk1 or (tk1 == nk1 and tk2 < nk2):
            heap_set(hk1, hk2, hnode, hpos, cnt, u, nk1, nk2)
            continue
        cnt[C_EXP] += 1
        cell = u // heads
        if g[u] > rhs[u]:
            g[u] = rhs[u]
            heap_remove(hk1, hk2, hnode, hpos, cnt, u)
            if cnt[C_LOG] < cap:
                log[cnt[C_LOG]] = cell
                cnt[C_LOG] += 1
            for k in range(8):
                cost, p = _predecessor(mult, rows, cols, u, k, ip, fp)
                if p < 0 or cost == INF or _is_goal(p, ip, cols):
                    continue
                v = cost + g[u]
                if v < rhs[p]:
                    rhs[p] = v
                    _update_vertex(
                        p, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, cols, fp, heads
                    )
        else:
            g_old = g[u]
            g[u] = INF
            if cnt[C_LOG] < cap:
                log[cnt[C_LOG]] = ~cell
                cnt[C_LOG] += 1
            _update_vertex(u, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, cols, fp, heads)
            for k in range(8):
                cost, p = _predecessor(mult, rows, cols, u, k, ip, fp)
                if p < 0 or cost == INF or _is_goal(p, ip, cols):
                    continue
                if rhs[p] == cost + g_old:
                    rhs[p] = _best_rhs(mult, rows, cols, p, g, ip, fp)
                    _update_vertex(
                        p, g, rhs, hk1, hk2, hnode, hpos, cnt, start, km, cols, fp, heads
                    )


@njit(cache=True)
def extract_path(mult, rows, cols, g, start, ip, fp):
    """Greedy descent from `start`: the state sequence of the planned path (orthogonal on ties).

    Returns an empty array when the start has no finite cost. The walk is bounded by the
    number of states, so a corrupt field can never make it loop forever.
    """
    n_states = g.shape[0]
    out = np.empty(0, dtype=np.int64)
    if g[start] == INF:
        return out
    buf = np.empty(1024, dtype=np.int64)
    n = 0
    s = start
    for n in range(n_states):  # noqa: B007 - n is the path length so far
        if n == buf.shape[0]:
            grown = np.empty(2 * n, dtype=np.int64)
            grown[:n] = buf
            buf = grown
        buf[n] = s
        if _is_goal(s, ip, cols):
            return buf[: n + 1].copy()
        best = INF
        best_s = -1
        for i in range(8):
            cost, nxt = _successor(mult, rows, cols, s, ORDER[i], ip, fp)
            if cost < INF:
                v = cost + g[nxt]
                if v < best:
                    best = v
                    best_s = nxt
        if best_s < 0:
            return out
        s = best_s
    return out


@njit(cache=True)
def path_cost(mult, rows, cols, states, ip, fp):
    """Sum of edge costs along a state sequence (inf if any edge is missing)."""
    total = 0.0
    for i in range(states.shape[0] - 1):
        found = INF
        for k in range(8):
            cost, nxt = _successor(mult, rows, cols, states[i], k, ip, fp)
            if nxt == states[i + 1]:
                found = cost
                break
        total += found
    return total


# ---------------------------------------------------------------- A*


@njit(cache=True)
def astar(mult, rows, cols, start, ip, fp, log):
    """Forward A* from state `start` to any state of the goal cell.

    Ties on f go to the larger cost-so-far (deeper first), so on open floors the search
    expands little more than the corridor around the path. Returns (states, cost,
    expansions, logged).
    """
    heads = ip[IP_HEADS]
    n_states = rows * cols * heads
    goal_cell = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    g = np.full(n_states, INF)
    parent = np.full(n_states, -1, dtype=np.int64)
    closed = np.zeros(n_states, dtype=np.bool_)
    hk1 = np.empty(n_states)
    hk2 = np.empty(n_states)
    hnode = np.empty(n_states, dtype=np.int32)
    hpos = np.full(n_states, -1, dtype=np.int32)
    cnt = np.zeros(3, dtype=np.int64)
    cap = log.shape[0]
    g[start] = 0.0
    heap_set(hk1, hk2, hnode, hpos, cnt, start, heuristic(start // heads, goal_cell, cols, fp), 0.0)
    expansions = 0
    found = -1
    while cnt[C_HEAP] > 0:
        u = hnode[0]
        heap_remove(hk1, hk2, hnode, hpos, cnt, u)
        closed[u] = True
        expansions += 1
        if cnt[C_LOG] < cap:
            log[cnt[C_LOG]] = u // heads
            cnt[C_LOG] += 1
        if u // heads == goal_cell:
            found = u
            break
        for i in range(8):
            cost, v = _successor(mult, rows, cols, u, ORDER[i], ip, fp)
            if cost == INF or closed[v]:
                continue
            nv = g[u] + cost
            if nv < g[v]:
                g[v] = nv
                parent[v] = u
                f = nv + heuristic(v // heads, goal_cell, cols, fp)
                heap_set(hk1, hk2, hnode, hpos, cnt, v, f, -nv)
    if found < 0:
        return np.empty(0, dtype=np.int64), INF, expansions, cnt[C_LOG]
    length = 1
    s = found
    while parent[s] >= 0:
        s = parent[s]
        length += 1
    states = np.empty(length, dtype=np.int64)
    s = found
    for i in range(length - 1, -1, -1):
        states[i] = s
        s = parent[s]
    return states, g[found], expansions, cnt[C_LOG]

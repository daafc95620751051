"""Compiled search kernels: one edge-cost function, an indexed heap, D* Lite and A*.

State lives in plain arrays passed in by the Python classes (numba caches functions, not
jitclasses). A search state is `cell * heads + heading`: `heads` is 1 on the plain grid and 8
on the heading lattice, where `heading` is the direction of the move that entered the cell.

Every edge cost is rounded to a multiple of 2^-20, so that sums of costs, the heuristic and
km are exact in float64: two equal keys are bit-for-bit equal and the search never stops
early on a rounding tie.

Speed notes. As `heads` is a power of two, a state splits with a shift and a mask, and the
kernels carry a cell's row and column along rather than divide by the number of columns
again (integer division is the slowest arithmetic in the inner loops). The small helpers are
inlined by LLVM (`forceinline=True`): a call would pass every array as seven arguments. Each
helper is compiled, and its reference counting of the arrays it takes pruned, on its own
before it is inlined; LLVM drops an incref/decref pair only if no loop lies between them on
one path and an early exit on another. So a helper that takes arrays reads them before it
branches (`edge_cost`, whose callers check the map bounds) or ends where all of its paths
meet (`_place`, `heap_remove`, which requires a queued node), if need be by handing its
arrays to `_hold` there (`_set_rhs`). A pair left in costs two atomic operations per array
and call: `_set_rhs` kept 7 pairs, a third of a repair's time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

QUANTUM = 1048576.0  # 2^20
INF = np.inf
BAND_CAP = 4294967295.0  # the largest band potential stored (uint32 quanta)

# The 8 moves, counter-clockwise from east; heading k points at angle k * pi / 4.
# Rows grow northwards (row 0 at the bottom), columns eastwards.
DR = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
DC = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
# Orthogonal moves first, so that strict "<" prefers them on equal cost (paper §3.2).
ORDER = np.array([0, 2, 4, 6, 1, 3, 5, 7], dtype=np.int64)
# The direction of the move (dr, dc), in (-pi, pi], at [(dr + 1) * 3 + dc + 1].
YAW = np.array([math.atan2(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])

# Integer parameters (ip): heads, corner_cutting, turn model, goal row, goal col, whether
# D* Lite's heuristic is the potential (a plain-grid cost-from-start) rather than the octile,
# the heading the potential's anchor state had, and whether the band potential (`band_potential`)
# tightens it: BAND_ALONE while it is as built (consistent on its own field and any dearer
# one), BAND_FOLLOWS once lowered on a cheaper one (then it relies on the field since and on P).
IP_HEADS, IP_CORNER, IP_TURN, IP_GOAL_R, IP_GOAL_C, IP_POT, IP_POT_HEAD = 0, 1, 2, 3, 4, 5, 6
IP_BAND = 7
BAND_FOLLOWS, BAND_ALONE = 1, 2
TURN_NONE, TURN_ANGLE, TURN_DEVIATION = 0, 1, 2
# Float parameters (fp): diagonal step, turn weight c, heuristic weight b/a.
FP_DIAG, FP_TURN_W, FP_HEUR_W = 0, 1, 2
# Counters (cnt): heap size, log length, expansions (this call), whether a D* Lite cost
# saturated (uint32 g and rhs, see `_decode`).
C_HEAP, C_LOG, C_EXP, C_SAT = 0, 1, 2, 3
# The potential settles cells up to POT_REACH x the goal's plain cost + POT_SLACK (cells).
POT_REACH, POT_SLACK = 1.25, 64.0
# A descent repair gives way to walking the whole descent again where the bounding box of
# the changed and expanded cells holds more cells than this per path state
# (`repaired_descent`).
REPAIR_BOX_PER_STATE = 64
# hpos holds a queued state's heap slot + 1: 0 is "not queued", so its array starts as
# np.zeros, whose pages the OS maps only when written. CLOSED marks a state A* has closed.
CLOSED = -1


@njit(cache=True, nogil=True, forceinline=True)
def quantize(x: float) -> float:
    """`x` rounded to the nearest multiple of 2^-20 (halves upwards)."""
    return np.floor(x * QUANTUM + 0.5) / QUANTUM


@njit(cache=True, nogil=True, forceinline=True)
def _state_shift(ip):
    """log2(heads): a state is `cell << shift | heading`."""
    return 3 if ip[IP_HEADS] == 8 else 0


@njit(cache=True, nogil=True, forceinline=True)
def _model(ip, fp):
    """The parameters `edge_cost` needs, as scalars read once per kernel call.

    (heads, corner_cutting, turn model, goal row, goal col, diagonal step, turn weight c).
    """
    return (
        ip[IP_HEADS], ip[IP_CORNER], ip[IP_TURN], ip[IP_GOAL_R], ip[IP_GOAL_C],
        fp[FP_DIAG], fp[FP_TURN_W],
    )  # fmt: skip


# ---------------------------------------------------------------- edge costs


@njit(cache=True, nogil=True)
def _deviation(k, dr, dc):
    """Angle (rad) between move `k` and the bearing (dr, dc) to the goal (eq. 4)."""
    bearing = math.atan2(dr, dc)
    return abs((bearing - k * (math.pi / 4.0) + math.pi) % (2.0 * math.pi) - math.pi)


@njit(cache=True, nogil=True, forceinline=True)
def _on_map(rows, cols, r, c):
    """Whether cell (r, c) lies on the map."""
    return 0 <= r < rows and 0 <= c < cols


@njit(cache=True, nogil=True, forceinline=True)
def edge_cost(mult, emask, cols, r, c, head, k, model):
    """Cost of leaving cell (r, c), arrived with `head`, by move `k`; +inf if there is no edge.

    The move must stay on the map (callers check with `_on_map`). Entering a blocked cell, a
    move whose swept disc touches an obstacle (bit k of `emask` at the cell it leaves, see
    `CostField.edge_blocked`) or (without corner cutting) a diagonal past a blocked
    orthogonal neighbour costs +inf. A
    blocked cell can always be left, so that an AGV that a new obstacle has swallowed can
    still escape. Costs are in cell lengths (metres / resolution; the model scales `turn_w`
    to match): the step (1 or the diagonal) times the multiplier of the entered cell, plus
    the turn term (turn_w times the heading change on the lattice, or times the step and the
    deviation from the bearing to the goal: a deviation is paid per metre travelled), is
    quantized. Every kernel prices its edges here (or, for the 8 headings of a cell at once,
    through the same two parts: `_move_cost` and `_turn_cost`), so that the same edge
    always costs the same, bit for bit.
    """
    cost = _move_cost(mult, emask, cols, r, c, k, model)
    if cost == INF:
        return INF
    return quantize(cost + _turn_cost(head, k, model))


@njit(cache=True, nogil=True, forceinline=True)
def _move_cost(mult, emask, cols, r, c, k, model):
    """`edge_cost` before its heading-change term and the rounding: the step times the
    entered cell's multiplier, plus the deviation term; +inf where there is no edge. The
    same for every heading the move leaves with."""
    heads, corner, turn_model, gr, gc, diag, turn_w = model
    nr = r + DR[k]
    nc = c + DC[k]
    m = mult[nr * cols + nc]
    # The orthogonal neighbours a diagonal passes (the two end cells of an orthogonal move).
    side_a = mult[r * cols + nc]
    side_b = mult[nr * cols + c]
    swept = (emask[r * cols + c] >> k) & 1
    if m == INF or swept:
        return INF
    step = 1.0
    if k & 1:
        if corner == 0 and (side_a == INF or side_b == INF):
            return INF
        step = diag
    cost = step * m
    if turn_model == TURN_DEVIATION and (nr != gr or nc != gc):
        cost += turn_w * step * _deviation(k, gr - nr, gc - nc)
    return cost


@njit(cache=True, nogil=True, forceinline=True)
def _turn_cost(head, k, model):
    """`edge_cost`'s heading-change term of move `k` from `head` (lattice, angle model)."""
    heads, corner, turn_model, gr, gc, diag, turn_w = model
    if turn_model == TURN_ANGLE and heads == 8:
        d = abs(head - k)
        if d > 4:
            d = 8 - d
        return turn_w * d * (math.pi / 4.0)
    return 0.0


@njit(cache=True, nogil=True, forceinline=True)
def _octile(r0, c0, r1, c1, qdiag, w):
    """Eq. (8) between two cells, times the heuristic weight `w` = b/a (then quantized).

    `qdiag` is the diagonal step quantized like the edge costs, so the heuristic stays
    admissible and sums with it stay exact.
    """
    dr = abs(r0 - r1)
    dc = abs(c0 - c1)
    lo = min(dr, dc)
    h = qdiag * lo + (max(dr, dc) - lo)
    return h if w == 1.0 else quantize(w * h)


@njit(cache=True, nogil=True)
def heuristic(a_cell, b_cell, cols, fp):
    """The search heuristic between two flat cells."""
    ar = a_cell // cols
    br = b_cell // cols
    return _octile(
        ar, a_cell - ar * cols, br, b_cell - br * cols, quantize(fp[FP_DIAG]), fp[FP_HEUR_W]
    )


# ---------------------------------------------------------------- indexed 4-ary heap
# A heap is the arrays (hk1, hk2, hnode, hval, hpos): the keys, the node and a value of each
# slot, and each state's slot + 1 (0: not queued). A*'s heap stores both keys and no value
# (hval None). D* Lite's stores no second key (hk2 None): its value is the queued state's rhs
# (of g's dtype), and its node is `~state` for an under-consistent state (g < rhs), so the
# second key is derived from the slot: -inf under-consistent, else -rhs (see `_key_of`),
# compared in the heap as a code in that order (`_k2_code`). That is 16 bytes per queued
# state rather than 20 plus an rhs for every state. Reading rhs from the slot of a queued
# state costs a random access (the floor's lattice plan 1.11x slower, measured); four
# children per node in D* Lite's heap (half the levels, the four keys of a sift's step in
# one cache line) won that back. A*'s heap stays binary: four children made A* on the
# floor's lattice 1.29x slower (823 -> 1,062 ms, measured).
_INLINED = {"cache": True, "nogil": True, "forceinline": True}  # these overloads' jit options


@njit(cache=True, nogil=True, forceinline=True)
def _before(a1, a2, b1, b2):
    """Whether key (a1, a2) sorts strictly before key (b1, b2) (branch-free)."""
    return (a1 < b1) | ((a1 == b1) & (a2 < b2))


def _k2_code(code, x):  # compiled only, through its overload
    """D* Lite's second key of a slot of node `code` and rhs element `x`, as the heap
    compares it: -inf or -rhs (float64 rhs), else an integer in the same order (uint32
    quanta: -2^40 for -inf, else -x), which spares decoding rhs at every level of a sift."""
    raise NotImplementedError


@overload(_k2_code, jit_options=_INLINED)
def _k2_code_impl(code, x):
    if isinstance(x, types.Integer):
        return lambda code, x: np.int64(-(1 << 40)) if code < 0 else -np.int64(x)
    return lambda code, x: -INF if code < 0 else -_decode(x)


def _slot_k2(hk2, hnode, hval, j):  # compiled only, through its overload
    """The second key of heap slot `j` (as `_k2_code` where the heap derives it)."""
    raise NotImplementedError


@overload(_slot_k2, jit_options=_INLINED)
def _slot_k2_impl(hk2, hnode, hval, j):
    if isinstance(hk2, types.NoneType):
        return lambda hk2, hnode, hval, j: _k2_code(hnode[j], hval[j])
    return lambda hk2, hnode, hval, j: hk2[j]


def _fan_shift(hk2):  # compiled only, through its overload
    """log2 of the children per node: 4 in D* Lite's heap (no hk2), 2 in A*'s."""
    raise NotImplementedError


@overload(_fan_shift, jit_options=_INLINED)
def _fan_shift_impl(hk2):
    if isinstance(hk2, types.NoneType):
        return lambda hk2: 2
    return lambda hk2: 1


def _slot_state(hk2, code):  # compiled only, through its overload
    """The state a heap node `code` stands for (D* Lite marks under-consistent ones ~s)."""
    raise NotImplementedError


@overload(_slot_state, jit_options=_INLINED)
def _slot_state_impl(hk2, code):
    if isinstance(hk2, types.NoneType):

        def marked(hk2, code):
            if code < 0:
                return np.int64(~code)
            return np.int64(code)

        return marked
    return lambda hk2, code: code


def _put(a, i, x):  # compiled only, through its overload
    """a[i] = x, where the heap has the array `a` (not None)."""
    raise NotImplementedError


@overload(_put, jit_options=_INLINED)
def _put_impl(a, i, x):
    if isinstance(a, types.NoneType):
        return lambda a, i, x: None

    def put(a, i, x):
        a[i] = x

    return put


def _get(a, i):  # compiled only, through its overload
    """a[i], or 0 where the heap has no such array."""
    raise NotImplementedError


@overload(_get, jit_options=_INLINED)
def _get_impl(a, i):
    if isinstance(a, types.NoneType):
        return lambda a, i: 0
    return lambda a, i: a[i]


@njit(cache=True, nogil=True, forceinline=True)
def _fill_slot(hk1, hk2, hnode, hval, hpos, i, j, k1, k2):
    """Move the node of slot `j` (its keys k1, k2) into slot `i` (one level of a sift)."""
    hk1[i] = k1
    _put(hk2, i, k2)
    code = hnode[j]
    hnode[i] = code
    _put(hval, i, _get(hval, j))
    hpos[_slot_state(hk2, code)] = i + 1


@njit(cache=True, nogil=True, forceinline=True)
def _prefer(hk1, hk2, hnode, hval, child, best, bk1, bk2):
    """Slot `child` and its keys if they sort before slot `best`'s (bk1, bk2), else the
    latter (one step of picking the least child)."""
    ck1 = hk1[child]
    ck2 = _slot_k2(hk2, hnode, hval, child)
    return _least(best, bk1, bk2, child, ck1, ck2)


@njit(cache=True, nogil=True, forceinline=True)
def _least(a, ak1, ak2, b, bk1, bk2):
    """Slot `b` and its keys if they sort strictly before slot `a`'s, else `a`'s."""
    take = _before(bk1, bk2, ak1, ak2)
    # the first key of the one taken is the lesser of the two either way (a tie on it is
    # broken by the second): as a min, it compiles to minsd rather than a select, which
    # LLVM lowers to a branch (mispredicted half the time among a node's children)
    return (b if take else a), (bk1 if bk1 < ak1 else ak1), (bk2 if take else ak2)


@njit(cache=True, nogil=True, forceinline=True)
def _place(hk1, hk2, hnode, hval, hpos, i, n, code, val, k1, k2):
    """Put node `code` (value `val`) with key (k1, k2) into the free slot `i` of a heap of `n`
    elements.

    The hole moves up while the key sorts before the parent's, otherwise down while the
    least of the children (2 or 4, `_fan_shift`) sorts before the key, one copy per level.
    This is where the classic swapping sift-up then sift-down puts the node: once it has
    moved up, its new children sort after the parent it displaced, so sifting down would
    not move it. A slot `i` >= n is just filled.
    """
    fan = _fan_shift(hk2)
    up = False
    if 0 < i < n:
        p = (i - 1) >> fan
        up = _before(k1, k2, hk1[p], _slot_k2(hk2, hnode, hval, p))
    if up:
        while i > 0:
            p = (i - 1) >> fan
            pk1 = hk1[p]
            pk2 = _slot_k2(hk2, hnode, hval, p)
            if not _before(k1, k2, pk1, pk2):
                break
            _fill_slot(hk1, hk2, hnode, hval, hpos, i, p, pk1, pk2)
            i = p
    else:
        while True:
            best = (i << fan) + 1
            if best >= n:
                break
            bk1 = hk1[best]
            bk2 = _slot_k2(hk2, hnode, hval, best)
            if fan == 1:  # as a loop, the binary case made A* 1.2x slower (measured)
                if best + 1 < n:
                    best, bk1, bk2 = _prefer(hk1, hk2, hnode, hval, best + 1, best, bk1, bk2)
            elif best + 3 < n:  # all four children: two pairs, then their winners
                best, bk1, bk2 = _prefer(hk1, hk2, hnode, hval, best + 1, best, bk1, bk2)
                other = (i << fan) + 3
                ok1 = hk1[other]
                ok2 = _slot_k2(hk2, hnode, hval, other)
                other, ok1, ok2 = _prefer(hk1, hk2, hnode, hval, other + 1, other, ok1, ok2)
                best, bk1, bk2 = _least(best, bk1, bk2, other, ok1, ok2)
            else:
                for child in range(best + 1, n):
                    best, bk1, bk2 = _prefer(hk1, hk2, hnode, hval, child, best, bk1, bk2)
            if not _before(bk1, bk2, k1, k2):
                break
            _fill_slot(hk1, hk2, hnode, hval, hpos, i, best, bk1, bk2)
            i = best
    hk1[i] = k1
    _put(hk2, i, k2)
    hnode[i] = code
    _put(hval, i, val)
    hpos[_slot_state(hk2, code)] = i + 1


@njit(cache=True, nogil=True, forceinline=True)
def _heap_set(hk1, hk2, hnode, hval, hpos, cnt, node, code, val, k1, k2):
    """Insert state `node` (as `code`, with `val`) at key (k1, k2), or move it there if it
    is queued already."""
    i = hpos[node] - 1
    n = cnt[C_HEAP]
    if i < 0:
        i = n
        n += 1
    cnt[C_HEAP] = n
    _place(hk1, hk2, hnode, hval, hpos, i, n, code, val, k1, k2)


@njit(cache=True, nogil=True, forceinline=True)
def _heap_remove(hk1, hk2, hnode, hval, hpos, cnt, node):
    """Take the queued state `node` out of the heap; the last element fills its slot.

    If `node` is the last element, `_place` just writes it back to the freed slot.
    """
    i = hpos[node] - 1
    last = cnt[C_HEAP] - 1
    cnt[C_HEAP] = last
    _place(
        hk1, hk2, hnode, hval, hpos, i, last, hnode[last], _get(hval, last), hk1[last],
        _slot_k2(hk2, hnode, hval, last),
    )  # fmt: skip
    hpos[node] = 0


@njit(cache=True, nogil=True, forceinline=True)
def heap_set(hk1, hk2, hnode, hpos, cnt, node, k1, k2):
    """Insert `node` with key (k1, k2) into a heap of both keys (A*'s), or move it there."""
    _heap_set(hk1, hk2, hnode, None, hpos, cnt, node, node, 0, k1, k2)


@njit(cache=True, nogil=True, forceinline=True)
def heap_remove(hk1, hk2, hnode, hpos, cnt, node):
    """Take the queued `node` out of a heap of both keys (A*'s)."""
    _heap_remove(hk1, hk2, hnode, None, hpos, cnt, node)


# ---------------------------------------------------------------- D* Lite
# D* Lite's g and rhs arrays start as zeros, whose pages the OS maps only when touched, so a
# search pays memory for the part of the map it touches; 0 stands for +inf. They are uint32
# counts of cost quanta (2^-20 cell lengths) plus one: exact, as every value is a sum of
# quantized edge costs, and half the bytes of float64. A value of WIDE_LIMIT or more does not
# fit: it is stored as SATURATED and read as +inf, which leaves every state whose cost is
# below the limit exact (costs only grow along a path, so no cheaper value depends on it);
# the planner re-plans with float64 arrays when the start reads +inf and some value
# saturated. Float64 arrays hold +0.0 for +inf, -0.0 for 0 and every other value as it is.
SATURATED = 0xFFFFFFFF
WIDE_LIMIT = (SATURATED - 1) / QUANTUM  # the least cost a uint32 g or rhs cannot hold


def _decode(x):  # compiled only, through its overload
    """The cost an element of g or rhs stands for."""
    raise NotImplementedError


@overload(_decode, inline="always")
def _decode_impl(x):
    if isinstance(x, types.Integer):

        def from_quanta(x):
            if x == 0 or x == SATURATED:
                return INF
            return (np.float64(x) - 1.0) * (1.0 / QUANTUM)

        return from_quanta

    def from_float(x):
        if x == 0.0 and math.copysign(1.0, x) > 0.0:
            return INF
        return np.float64(x)

    return from_float


def _encode(a, v):  # compiled only, through its overload
    """The element of g or rhs (of `a`'s dtype) that stands for the cost `v`."""
    raise NotImplementedError


@overload(_encode, inline="always")
def _encode_impl(a, v):
    if isinstance(a.dtype, types.Integer):

        def to_quanta(a, v):
            if v == INF:
                return np.uint32(0)
            x = v * QUANTUM + 1.0
            if x >= SATURATED:
                return np.uint32(SATURATED)
            return np.uint32(x)

        return to_quanta

    def to_float(a, v):
        if v == INF:
            return 0.0
        if v == 0.0:
            return -0.0
        return v

    return to_float


@njit(cache=True, nogil=True, forceinline=True)
def load(a, s):
    """The value of g or rhs of state `s`."""
    return _decode(a[s])


@njit(cache=True, nogil=True, forceinline=True)
def _store(a, s, v):
    """Set g or rhs of state `s` to `v`."""
    a[s] = _encode(a, v)


@njit(cache=True, nogil=True)
def store(a, s, v):
    """`_store` for callers outside the kernels."""
    _store(a, s, v)


@njit(cache=True, nogil=True, forceinline=True)
def _predecessor(rows, cols, r, c, head, k, hmask):
    """The k-th edge into a state at cell (r, c) entered with `head`.

    Returns (row, col, heading) of the state it leaves and its move; row is -1 when that
    state lies off the map. Plain grid: the move is k, from heading 0; lattice: the move is
    `head`, from heading k.
    """
    move = head if hmask else k
    r0 = r - DR[move]
    c0 = c - DC[move]
    if not _on_map(rows, cols, r0, c0):
        return -1, -1, 0, move
    return r0, c0, k & hmask, move


@njit(cache=True, nogil=True, forceinline=True)
def _best_rhs(mult, emask, rows, cols, r, c, head, g, model, shift, hmask):
    """min over the edges out of the state at cell (r, c) with `head` of cost + g(successor)."""
    best = INF
    for k in range(8):
        nr = r + DR[k]
        nc = c + DC[k]
        if _on_map(rows, cols, nr, nc):
            g_next = load(g, ((nr * cols + nc) << shift) | (k & hmask))
            if g_next < best:  # costs are >= 0: else this edge cannot win
                v = edge_cost(mult, emask, cols, r, c, head, k, model) + g_next
                if v < best:
                    best = v
    return best


@njit(cache=True, nogil=True, forceinline=True)
def _best_rhs_heads(mult, emask, rows, cols, r, c, g, model, shift, best):
    """`_best_rhs` of all 8 headings at lattice cell (r, c), into `best`: they share the
    successors' g and the moves' prices but for the heading change, so each is read and
    priced once (8 edge prices instead of 64)."""
    for h in range(8):
        best[h] = INF
    for k in range(8):
        nr = r + DR[k]
        nc = c + DC[k]
        if not _on_map(rows, cols, nr, nc):
            continue
        g_next = load(g, ((nr * cols + nc) << shift) | k)
        if g_next == INF:
            continue
        move = _move_cost(mult, emask, cols, r, c, k, model)
        if move == INF:
            continue
        for h in range(8):
            if g_next < best[h]:  # costs are >= 0: else this edge cannot win
                v = quantize(move + _turn_cost(h, k, model)) + g_next
                if v < best[h]:
                    best[h] = v


@njit(cache=True, nogil=True, forceinline=True)
def _key_params(start, km, cols, ip, fp, pot, epot, shift):
    """What every key needs: (start row, start col, km, quantized diagonal, weight b/a,
    whether the potential is the heuristic, the potential, cols, the anchor's heading, the
    least cost of a 45 degree turn (0 on the plain grid, which has no headings), whether the
    band potential is on, the band potential)."""
    scell = start >> shift
    sr = scell // cols
    turn45 = max(np.floor((fp[FP_TURN_W] * (math.pi / 4.0) - 1.0 / QUANTUM) * QUANTUM), 0.0)
    if shift == 0:
        turn45 = 0.0
    return (
        sr, scell - sr * cols, km, quantize(fp[FP_DIAG]), fp[FP_HEUR_W], ip[IP_POT] != 0, pot,
        cols, ip[IP_POT_HEAD], turn45 / QUANTUM, ip[IP_BAND] != 0, epot,
    )  # fmt: skip


@njit(cache=True, nogil=True, forceinline=True)
def _h(r, c, head, key_params):
    """The heuristic of the state at cell (r, c) entered with `head`: octile distance from
    the start, or the potential.

    The potential is P(cell) + T(head): P a consistent lower bound of the plain-grid cost
    from a fixed anchor cell (the start when it was computed), T a lower bound of the turns
    from the anchor's heading to `head` (a path that arrives with `head` has turned at least
    that far). Path costs split into steps and turns, so P(s) + T(s) - P(start) - T(start)
    bounds the lattice cost from the start to s below, and is consistent. Its term
    -P(start) - T(start) is the same for every key, so keys store P(s) + T(s) and the start's
    key adds P(start) + T(start) instead: the robot moving changes no stored key and km
    stays 0. T(k) is a multiple of 2^-20 one quantum below the turn's price per 45 degrees,
    so that rounding the edge costs cannot break consistency. With the band potential on,
    the heuristic is max(P + T, E): E a consistent lattice bound (see `band_potential`).
    """
    sr, sc, km, qdiag, w, use_pot, pot, cols, anchor_head, turn45 = key_params[:10]
    if use_pot:
        d = abs(head - anchor_head)
        if d > 4:
            d = 8 - d
        cell = r * cols + c
        return _with_band(pot[cell] + turn45 * d, key_params, (cell << 3) | head)
    return _octile(sr, sc, r, c, qdiag, w)


def _with_band(v, key_params, s):  # compiled only, through its overload
    """The heuristic `v` of state `s`, tightened by the band potential where it is on."""
    raise NotImplementedError


@overload(_with_band, inline="always")
def _with_band_impl(v, key_params, s):
    if len(key_params) > 10:

        def tightened(v, key_params, s):
            if key_params[10]:
                return max(v, key_params[11][s] / QUANTUM)
            return v

        return tightened
    return lambda v, key_params, s: v  # key terms without the band (`_without_band`)


@njit(cache=True, nogil=True, forceinline=True)
def _without_band(key_params):
    """The key terms without the band potential's flag and array, for a search the band
    does not tighten: one array fewer carried through the inlined helpers makes the
    initial plan's loop ~1.5x faster (plain 1000² 14.2 -> 9.1 ms, measured)."""
    return key_params[:10]


@njit(cache=True, nogil=True, forceinline=True)
def _rhs(g, hval, hpos, s):
    """rhs of state `s`: in its heap slot while it is queued (inconsistent), else its g.

    Both are read before the choice (an unqueued state reads the last slot, unused), so
    that the arrays' reference counts are pruned (see the module notes)."""
    i = hpos[s]
    queued = _decode(hval[i - 1])
    own = load(g, s)
    return queued if i > 0 else own


@njit(cache=True, nogil=True, forceinline=True)
def _key_of(r, c, head, g_s, rhs_s, key_params):
    """D* Lite's key of the state at cell (r, c) entered with `head`, whose g and rhs are
    `g_s` and `rhs_s`.

    k1 = min(g, rhs) + h(start, s) + km. On equal k1, under-consistent states (g < rhs,
    whose stale g could mislead the path) come first; among the rest the one nearer the
    start (larger cost-to-goal) comes first, so open floors expand only a corridor.
    """
    km = key_params[2]
    m = min(g_s, rhs_s)
    k1 = m + _h(r, c, head, key_params) + km
    k2 = -INF if g_s < rhs_s else -m
    return k1, k2


@njit(cache=True, nogil=True, forceinline=True)
def _set_rhs(s, r, c, v, g, hk1, hnode, hval, hpos, cnt, key_params):
    """Set rhs of state `s` (at cell (r, c)) to `v`, then D* Lite's UpdateVertex: queue `s`
    at its key if it is inconsistent (its rhs goes into its heap slot), else unqueue it
    (its rhs is then its g)."""
    x = _encode(hval, v)
    v = _decode(x)
    cnt[C_SAT] |= (v == INF) & (x != 0)  # only a saturated uint32 reads +inf but for 0
    g_s = load(g, s)
    if g_s != v:
        k1 = _key_of(r, c, s & 7, g_s, v, key_params)[0]
        code = ~s if g_s < v else s
        _heap_set(hk1, None, hnode, hval, hpos, cnt, s, code, x, k1, _k2_code(code, x))
    elif hpos[s] > 0:
        _heap_remove(hk1, None, hnode, hval, hpos, cnt, s)
    _hold(hk1, hnode, hval, hpos, cnt, key_params)


@njit(cache=True, nogil=True, forceinline=True)
def _hold(*values):
    """Nothing. A helper that uses arrays on some of its paths only calls this where all
    of its paths meet: the arrays' references are then dropped there, in one block that
    every path reaches, and pruned with those taken on entry; dropped on each path, a loop
    on some of them, they are kept (see the module notes)."""


@njit(cache=True, nogil=True, forceinline=True)
def _update_vertex(s, r, c, g, hk1, hnode, hval, hpos, cnt, key_params):
    """D* Lite's UpdateVertex of state `s` (at cell (r, c)) as its g and rhs stand: also
    what gives a queued state its key under a changed heuristic."""
    rhs_s = _rhs(g, hval, hpos, s)
    _set_rhs(s, r, c, rhs_s, g, hk1, hnode, hval, hpos, cnt, key_params)


@njit(cache=True, nogil=True)
def dstar_set_rhs(cols, s, v, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot, epot):
    """`_set_rhs` for callers that hold only state numbers (a new goal's states)."""
    shift = _state_shift(ip)
    cell = s >> shift
    r = cell // cols
    key_params = _key_params(start, km, cols, ip, fp, pot, epot, shift)
    _set_rhs(s, r, cell - r * cols, v, g, hk1, hnode, hval, hpos, cnt, key_params)


@njit(cache=True, nogil=True, forceinline=True)
def _dead_end(mult, cell, start_cell, goal_cell):
    """Whether D* Lite may leave the states of `cell` at +inf, unqueued: a blocked cell
    other than the robot's and the goal's. Nothing enters a blocked cell (`edge_cost`), so
    no other state's cost can come through one; only a robot inside an obstacle needs its
    cost (to get out), which `_compute` derives for the start. Keeping them exact cost an
    obstacle's repair a fifth of its expansions and a quarter of its re-derived states, all
    inside the obstacle."""
    return mult[cell] == INF and cell != start_cell and cell != goal_cell


@njit(cache=True, nogil=True)
def dstar_update_sources(
    mult, emask, rows, cols, sources, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot,
    epot,
):  # fmt: skip
    """Re-derive rhs of every state of the `sources` cells, whose outgoing edges changed.

    A cell's multiplier prices the edges into it and, by the corner rule, the diagonals
    between its neighbours; its edge bits price the moves out of it (and, symmetric, the
    moves into it): all leave from the cell's 8 neighbours (and the cell), which the caller
    gathers, once each, into `sources`. On the lattice a cell's 8 headings are derived
    together (`_best_rhs_heads`). The states of a blocked cell are dead ends (`_dead_end`):
    they are set to +inf and leave the queue.
    """
    model = _model(ip, fp)
    heads = ip[IP_HEADS]
    shift = _state_shift(ip)
    hmask = heads - 1
    goal_cell = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    key_params = _key_params(start, km, cols, ip, fp, pot, epot, shift)
    start_cell = start >> shift
    best = np.empty(8)
    for i in range(sources.shape[0]):
        cell = sources[i]
        r = cell // cols
        c = cell - r * cols
        if _dead_end(mult, cell, start_cell, goal_cell):
            for h in range(heads):  # +inf and unqueued: consistent as far as anyone can tell
                s = (cell << shift) | h
                _store(g, s, INF)
                if hpos[s] > 0:  # unqueued, its rhs is its g
                    _heap_remove(hk1, None, hnode, hval, hpos, cnt, s)
            continue
        if heads == 8 and cell != goal_cell:
            _best_rhs_heads(mult, emask, rows, cols, r, c, g, model, shift, best)
        for h in range(heads):
            s = (cell << shift) | h
            if cell == goal_cell:
                _update_vertex(s, r, c, g, hk1, hnode, hval, hpos, cnt, key_params)
                continue
            v = (
                best[h]
                if heads == 8
                else _best_rhs(mult, emask, rows, cols, r, c, 0, g, model, shift, hmask)
            )
            _set_rhs(s, r, c, v, g, hk1, hnode, hval, hpos, cnt, key_params)


@njit(cache=True, nogil=True, forceinline=True)
def _near_box(cells, n, rows, cols):
    """The bounding box, on the map, of the first `n` of `cells` and their 8 neighbours:
    (first row, first column, last row, last column); empty when n is 0."""
    r0, c0, r1, c1 = rows, cols, -1, -1
    for j in range(n):
        r, c = _row_col(cells[j], cols)
        r0, r1, c0, c1 = min(r0, r), max(r1, r), min(c0, c), max(c1, c)
    return max(r0 - 1, 0), max(c0 - 1, 0), min(r1 + 1, rows - 1), min(c1 + 1, cols - 1)


@njit(cache=True, nogil=True, forceinline=True)
def _near_mask(cells, n, rows, cols):
    """The first `n` of `cells` and their 8 neighbours on the map, marked on a bitmap of
    their bounding box (`_near_box`): (mask, first row, first column, width)."""
    r0, c0, r1, c1 = _near_box(cells, n, rows, cols)
    w = max(c1 - c0 + 1, 0)
    mask = np.zeros(max(r1 - r0 + 1, 0) * w, dtype=np.bool_)
    for j in range(n):
        r, c = _row_col(cells[j], cols)
        for nr in range(max(r - 1, r0), min(r + 2, r1 + 1)):
            for nc in range(max(c - 1, c0), min(c + 2, c1 + 1)):
                mask[(nr - r0) * w + nc - c0] = True
    return mask, r0, c0, w


@njit(cache=True, nogil=True)
def _neighbourhood(cells, n, rows, cols):
    """The first `n` of `cells` and their 8 neighbours on the map, each once (sorted).

    Read back in order from `_near_mask`: sorting the 9n candidates took 36 us for a 0.3 m
    obstacle's 322 cells, the bitmap 8 us."""
    mask, r0, c0, w = _near_mask(cells, n, rows, cols)
    near = np.empty(np.count_nonzero(mask), dtype=np.int64)
    m = 0
    for i in range(mask.shape[0]):
        if mask[i]:
            near[m] = (r0 + i // w) * cols + c0 + i % w
            m += 1
    return near


@njit(cache=True, nogil=True)
def cheaper_near(cells, mult, emask, ref_mult, ref_emask, rows, cols):
    """The `cells` whose multiplier is below `ref_mult`'s or that lost an edge bit of
    `ref_emask`, and their neighbours (each once): the edges that got cheaper leave them."""
    cheaper = np.empty(cells.shape[0], dtype=np.int64)
    n = 0
    for j in range(cells.shape[0]):
        x = cells[j]
        if mult[x] < ref_mult[x] or (ref_emask[x] & ~emask[x]) != 0:
            cheaper[n] = x
            n += 1
    return _neighbourhood(cheaper, n, rows, cols)


@njit(cache=True, nogil=True)
def dstar_notify(
    mult, emask, rows, cols, cells, pot_ready, seen_mult, seen_emask, band_mult, band_emask, g,
    hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot, epot,
):  # fmt: skip
    """Everything a change of the `cells`' multipliers asks of the search, in one call.

    The edges that changed leave the cells' 8 neighbours and the cells themselves: each of
    those is gathered once and their states' rhs are re-derived. With the potential on
    (`pot_ready`) it is kept a bound around the cells that may have made an edge cheaper:
    all of them, or, where the planner keeps what the search last saw (`seen_mult`,
    `seen_emask`, full-size once `prepare_repairs` ran; updated here), those with a lower
    multiplier or a cleared edge bit. The band potential is kept consistent: while it is as
    built (BAND_ALONE) only around cells cheaper than the field it was built on
    (`band_mult`, `band_emask`): people walking off a field built without them make none;
    once that lowered it (BAND_FOLLOWS), around the cells cheaper than last seen and those
    whose P fell.
    """
    state = (g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot, epot)
    sources = _neighbourhood(cells, cells.shape[0], rows, cols)
    cheap = sources
    if seen_mult.shape[0] == mult.shape[0]:
        cheap = cheaper_near(cells, mult, emask, seen_mult, seen_emask, rows, cols)
        for j in range(cells.shape[0]):
            x = cells[j]
            seen_mult[x] = mult[x]
            seen_emask[x] = emask[x]
    if pot_ready and cheap.shape[0] > 0:
        lowered = potential_lower(mult, emask, rows, cols, cheap, *state)
        if ip[IP_BAND] == BAND_FOLLOWS:
            band_follow(mult, emask, rows, cols, cheap, lowered, *state)
    if ip[IP_BAND] == BAND_ALONE:
        near = cheaper_near(cells, mult, emask, band_mult, band_emask, rows, cols)
        if near.shape[0] > 0 and band_follow(mult, emask, rows, cols, near, near[:0], *state):
            ip[IP_BAND] = BAND_FOLLOWS
    dstar_update_sources(mult, emask, rows, cols, sources, *state)


@njit(cache=True, nogil=True)
def dstar_compute(
    mult, emask, rows, cols, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot, epot,
    log,
):  # fmt: skip
    """D* Lite's ComputeShortestPath (`_compute`), with the band's key terms only where the
    band potential is on."""
    key_params = _key_params(start, km, cols, ip, fp, pot, epot, _state_shift(ip))
    args = (mult, emask, rows, cols, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp)
    if ip[IP_BAND] != 0:
        return _compute(*args, key_params, log)
    return _compute(*args, _without_band(key_params), log)


@njit(cache=True, nogil=True, forceinline=True)
def _compute(
    mult, emask, rows, cols, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, key_params,
    log,
):  # fmt: skip
    """D* Lite's ComputeShortestPath; logs expanded cells (lowered s, raised ~s) in order.

    Returns False, with the search consistent so far, when the heap arrays may not hold the
    next expansion's states: the caller grows them and calls again (the heap is sized to
    what the search queues, not to every state). Expansions are counted on in cnt.

    An expansion lowers g to rhs (over-consistent state) or raises it to +inf
    (under-consistent) and then updates the predecessors whose rhs may follow: after a
    lowering, those it now offers a cheaper edge; after a raise, those whose rhs came
    through it. Predecessors in blocked cells are left at +inf (`_dead_end`); the start's
    rhs is derived first when the robot stands in one.
    """
    model = _model(ip, fp)
    hmask = ip[IP_HEADS] - 1
    shift = _state_shift(ip)
    goal_cell = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    scell = start >> shift
    sr = scell // cols
    h_start = _h(sr, scell - sr * cols, start & ((1 << shift) - 1), key_params)
    cap = log.shape[0]
    room = hnode.shape[0] if hnode.shape[0] < g.shape[0] else g.shape[0] + 8
    best = np.empty(8)  # a lattice cell's 8 rhs, derived together (`_best_rhs_heads`)
    if mult[scell] == INF and scell != goal_cell and cnt[C_HEAP] < room:
        # a robot inside an obstacle: its cost was not kept while the cell was blocked
        sc = scell - sr * cols
        head = start & hmask
        v = _best_rhs(mult, emask, rows, cols, sr, sc, head, g, model, shift, hmask)
        _set_rhs(start, sr, sc, v, g, hk1, hnode, hval, hpos, cnt, key_params)
    while cnt[C_HEAP] > 0:
        if cnt[C_HEAP] + 8 > room:
            return False  # an expansion queues at most 8 states: the caller grows the heap
        g_start = load(g, start)
        rhs_start = _rhs(g, hval, hpos, start)
        ms = min(g_start, rhs_start)
        sk1 = ms + h_start + km
        sk2 = -ms
        tk1 = hk1[0]
        code = hnode[0]
        rhs_u = load(hval, 0)
        tk2 = -INF if code < 0 else -rhs_u
        if not _before(tk1, tk2, sk1, sk2) and rhs_start == g_start:
            break
        u = _slot_state(None, code)
        cell = u >> shift
        r = cell // cols
        c = cell - r * cols
        g_old = load(g, u)
        nk1, nk2 = _key_of(r, c, u & 7, g_old, rhs_u, key_params)
        if _before(tk1, tk2, nk1, nk2):
            k2 = _k2_code(code, hval[0])
            _heap_set(hk1, None, hnode, hval, hpos, cnt, u, code, hval[0], nk1, k2)
            continue
        cnt[C_EXP] += 1
        lowered = g_old > rhs_u
        if lowered:
            g[u] = hval[0]  # stored alike
            _heap_remove(hk1, None, hnode, hval, hpos, cnt, u)
            logged = cell
        else:
            _store(g, u, INF)
            _set_rhs(u, r, c, rhs_u, g, hk1, hnode, hval, hpos, cnt, key_params)
            logged = ~cell
        if cnt[C_LOG] < cap:
            log[cnt[C_LOG]] = logged
            cnt[C_LOG] += 1
        g_u = load(g, u)
        head = u & hmask
        if hmask:
            # lattice: every edge into u leaves the same cell by the same move, `head`
            pr = r - DR[head]
            pc = c - DC[head]
            if not _on_map(rows, cols, pr, pc):
                continue
            pcell = pr * cols + pc
            if pcell == goal_cell or _dead_end(mult, pcell, scell, goal_cell):
                continue
            move = _move_cost(mult, emask, cols, pr, pc, head, model)
            if move == INF:
                continue
            derived = False  # whether `best` holds the 8 headings' rhs of that cell
            for ph in range(8):
                p = (pcell << 3) | ph
                rhs_p = _rhs(g, hval, hpos, p)
                if lowered and rhs_p <= g_u + 1.0:
                    continue  # as below
                cost = quantize(move + _turn_cost(ph, head, model))
                if lowered:
                    v = cost + g_u
                    if not v < rhs_p:
                        continue
                elif rhs_p == cost + g_old:
                    if not derived:
                        _best_rhs_heads(mult, emask, rows, cols, pr, pc, g, model, shift, best)
                        derived = True
                    v = best[ph]
                else:
                    continue
                _set_rhs(p, pr, pc, v, g, hk1, hnode, hval, hpos, cnt, key_params)
            continue
        for k in range(8):
            pr, pc, ph, move = _predecessor(rows, cols, r, c, head, k, hmask)
            if pr < 0:
                continue
            pcell = pr * cols + pc
            if pcell == goal_cell or _dead_end(mult, pcell, scell, goal_cell):
                continue
            p = (pcell << shift) | ph
            rhs_p = _rhs(g, hval, hpos, p)
            if lowered and rhs_p <= g_u + 1.0:
                continue  # an edge costs at least 1: no cheaper way through u, whatever its price
            cost = edge_cost(mult, emask, cols, pr, pc, ph, move, model)
            if cost == INF:
                continue
            if lowered:
                v = cost + g_u
                if not v < rhs_p:
                    continue
            elif rhs_p == cost + g_old:
                v = _best_rhs(mult, emask, rows, cols, pr, pc, ph, g, model, shift, hmask)
            else:
                continue
            _set_rhs(p, pr, pc, v, g, hk1, hnode, hval, hpos, cnt, key_params)
    return True


# ---------------------------------------------------------------- potential (heuristic)


@njit(cache=True, nogil=True, forceinline=True)
def _plain(model):
    """The plain-grid version of `model`: the same steps and multipliers, no turn term.

    Its edge costs are at most the lattice's (quantizing is monotone and turns add >= 0).
    """
    heads, corner, turn_model, gr, gc, diag, turn_w = model
    return (1, corner, TURN_NONE, gr, gc, diag, 0.0)


@njit(cache=True, nogil=True, forceinline=True)
def _lazy_push(keys, items, n, key, item):
    """Push onto a binary heap of (key, item) that allows duplicates; grows by doubling."""
    if n == keys.shape[0]:
        grown_k = np.empty(2 * n, dtype=np.float64)
        grown_i = np.empty(2 * n, dtype=np.int64)
        grown_k[:n] = keys
        grown_i[:n] = items
        keys = grown_k
        items = grown_i
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if not key < keys[p]:
            break
        keys[i] = keys[p]
        items[i] = items[p]
        i = p
    keys[i] = key
    items[i] = item
    return keys, items, n + 1


@njit(cache=True, nogil=True, forceinline=True)
def _lazy_pop(keys, items, n):
    """Remove the least (key, item); returns it and the new size."""
    key = keys[0]
    item = items[0]
    n -= 1
    lk = keys[n]
    li = items[n]
    i = 0
    while True:
        best = 2 * i + 1
        if best >= n:
            break
        if best + 1 < n and keys[best + 1] < keys[best]:
            best += 1
        if not keys[best] < lk:
            break
        keys[i] = keys[best]
        items[i] = items[best]
        i = best
    keys[i] = lk
    items[i] = li
    return key, item, n


@njit(cache=True, nogil=True, forceinline=True)
def _spread_potential(mult, emask, rows, cols, pot, keys, items, n, model, dstar):
    """Dijkstra over the plain grid from the queued cells, lowering `pot` where it can; the
    queued D* Lite states of every lowered cell get their new keys (`dstar` = g, D* Lite's
    heap, cnt, key_params, shift, heads). Returns the lowered cells (each once:
    a cell is queued again only with a strictly lower value)."""
    g, hk1, hnode, hval, hpos, cnt, key_params, shift, heads = dstar
    out = np.empty(16, dtype=np.int64)
    lowered = 0
    while n > 0:
        key, u, n = _lazy_pop(keys, items, n)
        if key > pot[u]:
            continue
        if lowered == out.shape[0]:
            grown = np.empty(2 * lowered, dtype=np.int64)
            grown[:lowered] = out
            out = grown
        out[lowered] = u
        lowered += 1
        r = u // cols
        c = u - r * cols
        for h in range(heads):
            s = (u << shift) | h
            if hpos[s] > 0:
                _update_vertex(s, r, c, g, hk1, hnode, hval, hpos, cnt, key_params)
        for k in range(8):
            nr = r + DR[k]
            nc = c + DC[k]
            if not _on_map(rows, cols, nr, nc):
                continue
            cost = edge_cost(mult, emask, cols, r, c, 0, k, model)
            v = nr * cols + nc
            nv = key + cost
            if nv < pot[v]:
                pot[v] = nv
                keys, items, n = _lazy_push(keys, items, n, nv, v)
    return out[:lowered]


@njit(cache=True, nogil=True)
def potential_from(mult, emask, rows, cols, anchor, pot, ip, fp):
    """Fill `pot` with min(plain-grid cost from cell `anchor`, cap); returns the cap.

    The Dijkstra stops once it has settled every cell up to POT_REACH times the goal's cost
    plus POT_SLACK: the lattice search only looks that far when the detour it needs stays
    below that, so a goal nearby costs little. min(P, cap) is still a consistent lower
    bound (cells not settled cost at least the cap). The cap is +inf when the goal is not
    reachable.

    Its queue is Dinitz's buckets of the least edge cost (1: a step costs its length, at
    least 1, times a multiplier of at least 1): a cell in the lowest bucket is settled, since
    its cheapest predecessor lies a whole bucket lower, so the cells of one bucket go in any
    order. Each bucket is a stack; a cell lowered into another bucket is pushed again, and
    its old entry is skipped when popped (its value no longer lies in that bucket). Buckets
    are kept modulo a power of two above the dearest edge. (Doubly linked buckets, which
    moved a cell in O(1), took 48.2 ms on the 0.6 M floor against 30.9 ms: their two
    cell-sized arrays of links were read and written at random.)
    """
    model = _plain(_model(ip, fp))
    goal = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    n_cells = rows * cols
    dearest = 1.0
    for i in range(n_cells):
        if mult[i] < INF and mult[i] > dearest:
            dearest = mult[i]
    dearest *= max(fp[FP_DIAG], 1.0)
    n_buckets = 2
    while n_buckets < dearest + 3.0:
        n_buckets *= 2
    wrap = n_buckets - 1
    stacks = [np.empty(1024, dtype=np.int32) for _ in range(n_buckets)]
    size = np.zeros(n_buckets, dtype=np.int64)
    pot[:] = INF
    pot[anchor] = 0.0
    stacks[0][0] = anchor
    size[0] = 1
    queued = 1
    level = 0
    limit = INF
    while queued > 0 and level <= limit:
        b = level & wrap
        if size[b] == 0:
            level += 1
            continue
        size[b] -= 1
        queued -= 1
        u = stacks[b][size[b]]
        key = pot[u]
        if np.int64(key) != level:
            continue  # lowered into an earlier bucket since it was pushed here: done
        if u == goal:
            limit = key * POT_REACH + POT_SLACK
        r = u // cols
        c = u - r * cols
        for k in range(8):
            nr = r + DR[k]
            nc = c + DC[k]
            if not _on_map(rows, cols, nr, nc):
                continue
            v = nr * cols + nc
            old = pot[v]
            if old <= key + 1.0:
                continue  # an edge costs at least 1: settled cells (half of them) need no price
            nv = key + edge_cost(mult, emask, cols, r, c, 0, k, model)
            if nv < old:
                pot[v] = nv
                nb = np.int64(nv) & wrap
                if size[nb] == stacks[nb].shape[0]:
                    grown = np.empty(2 * size[nb], dtype=np.int32)
                    grown[: size[nb]] = stacks[nb]
                    stacks[nb] = grown
                stacks[nb][size[nb]] = v
                size[nb] += 1
                queued += 1
    if limit < INF:
        for i in range(n_cells):
            if pot[i] > limit:
                pot[i] = limit
    return limit


@njit(cache=True, nogil=True)
def potential_lower(
    mult, emask, rows, cols, targets, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot,
    epot,
):  # fmt: skip
    """Keep `pot` a consistent lower bound after edges into the `targets` cells changed.

    Dearer edges leave it a lower bound; where an edge got cheaper, the potential is lowered
    and the decrease spread. Queued D* Lite states of a lowered cell are re-keyed, as their
    keys must not exceed the current ones. Returns the cells lowered.
    """
    model = _plain(_model(ip, fp))
    keys = np.empty(64, dtype=np.float64)
    items = np.empty(64, dtype=np.int64)
    n = 0
    for i in range(targets.shape[0]):
        t = targets[i]
        r = t // cols
        c = t - r * cols
        best = pot[t]
        for k in range(8):
            pr = r - DR[k]
            pc = c - DC[k]
            if _on_map(rows, cols, pr, pc) and pot[pr * cols + pc] < best:
                v = edge_cost(mult, emask, cols, pr, pc, 0, k, model) + pot[pr * cols + pc]
                if v < best:
                    best = v
        if best < pot[t]:
            pot[t] = best
            keys, items, n = _lazy_push(keys, items, n, best, t)
    shift = _state_shift(ip)
    key_params = _key_params(start, km, cols, ip, fp, pot, epot, shift)
    dstar = (g, hk1, hnode, hval, hpos, cnt, key_params, shift, ip[IP_HEADS])
    return _spread_potential(mult, emask, rows, cols, pot, keys, items, n, model, dstar)


@njit(cache=True, nogil=True)
def dstar_rekey(cols, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp, pot, epot):
    """Give every queued state its key under the current heuristic (after a new potential)."""
    shift = _state_shift(ip)
    key_params = _key_params(start, km, cols, ip, fp, pot, epot, shift)
    n = cnt[C_HEAP]
    nodes = hnode[:n].copy()
    values = hval[:n].copy()
    for i in range(n):
        hpos[_slot_state(None, nodes[i])] = 0
    cnt[C_HEAP] = 0
    for i in range(n):
        s = _slot_state(None, nodes[i])
        cell = s >> shift
        r = cell // cols
        rhs_s = _decode(values[i])
        k1 = _key_of(r, cell - r * cols, s & 7, load(g, s), rhs_s, key_params)[0]
        k2 = _k2_code(nodes[i], values[i])
        _heap_set(hk1, None, hnode, hval, hpos, cnt, s, nodes[i], values[i], k1, k2)


@njit(cache=True, nogil=True, forceinline=True)
def _row_col(cell, cols):
    """The row and column of a flat cell."""
    r = cell // cols
    return r, cell - r * cols


@njit(cache=True, nogil=True, forceinline=True)
def _to_fixed(v):
    """A band potential value (a multiple of 2^-20, >= 0) as its uint32 count of quanta,
    capped: min(E, cap) is as consistent as E."""
    x = v * QUANTUM
    return np.uint32(x) if x < BAND_CAP else np.uint32(BAND_CAP)


@njit(cache=True, nogil=True)
def band_potential(mult, emask, rows, cols, start, ip, fp, pot, epot, margin, g, closed, dist):
    """Fill `epot` (zeros) with E, a lattice lower bound of the cost from `start` that is
    exact near the optimal paths; returns the number of states where it is exact (0 if the
    goal cannot be reached).

    A backward A* from the goal (heuristic h = P + T) settles every state with
    g* + h < K = C* + h(start) + `margin`; every other state has g* >= K - h, so
    H = (g* where settled, else K - h) is a consistent lower bound of the cost to the goal.
    E(s) = min(d(s), L - H(s)) + h(start), with d the lattice cost from the start and
    L = C* + margin, is then consistent (a min of consistent functions) and never below h:
    d on the band d + H < L (a forward A* from the start with H as its heuristic), K - g* on
    the other settled states, h elsewhere. It is consistent for this field and any dearer
    one, so `mult` and `emask` may be a lower version of the planner's (without the people
    it tracks, say), and `pot` a potential of them, not the planner's: people who walk away
    later then make no edge cheaper than E knows (no lowering to spread). A repair
    whose new cost stays below L then expands only states of old paths within its detour of
    the optimum: every other state's key is at least L. D* Lite's own search is left as it
    is, so its repairs touch no more states than before. `g`, `dist` (float64, stored as
    D* Lite's g) and `closed` (uint8: 1 settled backwards, 2 forwards too) are zeroed
    scratch arrays of one slot per state.
    """
    model = _model(ip, fp)
    shift = _state_shift(ip)
    key_params = _key_params(start, 0.0, cols, ip, fp, pot, epot, shift)
    goal_cell = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    scell = start >> shift
    sr = scell // cols
    h_start = _h(sr, scell - sr * cols, start & 7, key_params)
    keys = np.empty(64, dtype=np.float64)
    items = np.empty(64, dtype=np.int64)
    n = 0
    gr = ip[IP_GOAL_R]
    gc = ip[IP_GOAL_C]
    for head in range(8):
        s = (goal_cell << shift) | head
        _store(g, s, 0.0)
        keys, items, n = _lazy_push(keys, items, n, _h(gr, gc, head, key_params), s)
    bound = INF
    while n > 0:
        f, u, n = _lazy_pop(keys, items, n)
        if f >= bound:
            break
        if closed[u]:
            continue
        closed[u] = 1
        g_u = load(g, u)
        if u == start:
            bound = f + margin  # C* + h(start) + margin
        cell = u >> shift
        r = cell // cols
        c = cell - r * cols
        for k in range(8):
            pr, pc, ph, move = _predecessor(rows, cols, r, c, u & 7, k, 7)
            if pr < 0 or pr * cols + pc == goal_cell:
                continue
            p = ((pr * cols + pc) << shift) | ph
            v = g_u + edge_cost(mult, emask, cols, pr, pc, ph, move, model)
            if not closed[p] and v < load(g, p):
                _store(g, p, v)
                keys, items, n = _lazy_push(keys, items, n, v + _h(pr, pc, ph, key_params), p)
    if bound == INF:
        return 0
    # every state settled so far has g + h < K: E = K - g there, until the band lowers it;
    # elsewhere E = h, written out so that E stands on its own (consistent on this field and
    # on any dearer one, whatever becomes of `pot` later)
    for cell in range(rows * cols):
        r, c = _row_col(cell, cols)
        for head in range(8):
            s = (cell << shift) | head
            if closed[s]:
                epot[s] = _to_fixed(bound - load(g, s))
            else:
                epot[s] = _to_fixed(_h(r, c, head, key_params))
    c_start = load(g, start)
    limit = c_start + margin
    _store(dist, start, 0.0)
    keys, items, n = _lazy_push(keys, items, 0, c_start, start)
    settled = 0
    while n > 0:
        f, u, n = _lazy_pop(keys, items, n)
        if f >= limit:
            break
        if closed[u] == 2:
            continue
        closed[u] = 2
        settled += 1
        d_u = load(dist, u)
        epot[u] = _to_fixed(d_u + h_start)
        r, c = _row_col(u >> shift, cols)
        for k in range(8):
            nr = r + DR[k]
            nc = c + DC[k]
            if not _on_map(rows, cols, nr, nc):
                continue
            t = ((nr * cols + nc) << shift) | k
            if closed[t] != 1:  # not settled backwards (H = K - h: outside the band) or done
                continue
            nd = d_u + edge_cost(mult, emask, cols, r, c, u & 7, k, model)
            f_t = nd + load(g, t)
            if f_t < limit and nd < load(dist, t):
                _store(dist, t, nd)
                keys, items, n = _lazy_push(keys, items, n, f_t, t)
    return settled


@njit(cache=True, nogil=True)
def band_follow(
    mult, emask, rows, cols, near, lowered, g, hk1, hnode, hval, hpos, cnt, start, km, ip, fp,
    pot, epot,
):  # fmt: skip
    """Keep the band potential consistent after edges got cheaper and P fell: E must stay
    below h(p) + cost on the edges out of the `near` cells (the cells that got cheaper and
    their neighbours: the edges that got cheaper leave them) and out of the `lowered` cells,
    whose h = max(P + T, E) may have fallen with P (where `band_lower` made E rely on it).
    Returns the number of states lowered."""
    sources = near if lowered.shape[0] == 0 else np.concatenate((near, lowered))
    shift = _state_shift(ip)
    key_params = _key_params(start, km, cols, ip, fp, pot, epot, shift)
    dstar = (g, hk1, hnode, hval, hpos, cnt, key_params, shift, ip[IP_HEADS])
    return band_lower(mult, emask, rows, cols, sources, _model(ip, fp), dstar)


@njit(cache=True, nogil=True)
def band_lower(mult, emask, rows, cols, sources, model, dstar):
    """Keep the band potential consistent after the edges out of the `sources` cells changed.

    Dearer edges leave it consistent. Where an edge p -> t now costs less than
    h(t) - h(p), E(t) is lowered to h(p) + cost and the decrease spread along the edges out
    of t (a state whose E is 0 uses P + T, which is kept consistent on its own); queued
    D* Lite states whose E fell get their new keys (`dstar` as for `_spread_potential`).
    Returns the number of states lowered.
    """
    g, hk1, hnode, hval, hpos, cnt, key_params, shift, heads = dstar
    epot = key_params[-1]
    keys = np.empty(64, dtype=np.float64)
    items = np.empty(64, dtype=np.int64)
    n = 0
    for i in range(sources.shape[0]):
        u = sources[i]
        for head in range(8):
            keys, items, n = _band_relax(
                mult, emask, rows, cols, (u << shift) | head, epot, key_params, model, keys,
                items, n,
            )  # fmt: skip
    lowered = 0
    while n > 0:
        v, t, n = _lazy_pop(keys, items, n)
        if v * QUANTUM != epot[t]:
            continue  # lowered again since
        lowered += 1
        if hpos[t] > 0:
            cell = t >> shift
            r = cell // cols
            _update_vertex(t, r, cell - r * cols, g, hk1, hnode, hval, hpos, cnt, key_params)
        keys, items, n = _band_relax(
            mult, emask, rows, cols, t, epot, key_params, model, keys, items, n
        )
    return lowered


@njit(cache=True, nogil=True, forceinline=True)
def _band_relax(mult, emask, rows, cols, p, epot, key_params, model, keys, items, n):
    """Lower E of the successors of state `p` that its heuristic plus the edge now undercut,
    queueing each on (keys, items, n)."""
    cell = p >> 3
    r = cell // cols
    c = cell - r * cols
    h_p = _h(r, c, p & 7, key_params)
    for k in range(8):
        nr = r + DR[k]
        nc = c + DC[k]
        if not _on_map(rows, cols, nr, nc):
            continue
        t = ((nr * cols + nc) << 3) | k
        if epot[t] == 0:
            continue
        v = h_p + edge_cost(mult, emask, cols, r, c, p & 7, k, model)
        if v * QUANTUM < epot[t]:
            epot[t] = _to_fixed(v)
            keys, items, n = _lazy_push(keys, items, n, v, t)
    return keys, items, n


@njit(cache=True, nogil=True, forceinline=True)
def _best_move(mult, emask, rows, cols, g, r, c, head, model, shift, hmask):
    """The move the greedy descent takes from (r, c, head): least edge cost + g, orthogonal
    first on ties (strict "<" over ORDER); -1 when every move is blocked."""
    best = INF
    best_k = -1
    for i in range(8):
        k = ORDER[i]
        nr = r + DR[k]
        nc = c + DC[k]
        if not _on_map(rows, cols, nr, nc):
            continue
        g_next = load(g, ((nr * cols + nc) << shift) | (k & hmask))
        if g_next < best:  # costs are >= 0: else this move cannot win
            v = edge_cost(mult, emask, cols, r, c, head, k, model) + g_next
            if v < best:
                best = v
                best_k = k
    return best_k


@njit(cache=True, nogil=True)
def _divergence_from(mult, emask, rows, cols, g, states, begin, near_mask, model, shift, hmask):
    """The first position i >= `begin` of the cached path `states` whose step to i + 1 the
    greedy descent would now take differently, among those a change can affect: a step
    into or out of a cell marked on `near_mask` (`_near_mask` of the changed cells, whose
    multiplier prices the edges into them and the diagonals past them, and of the expanded
    ones, whose g the steps into them read); -1 when it follows the path at all of them.
    The marks are a bitmap, so the path needs no sorted index."""
    mask, r0, c0, w = near_mask
    height = mask.shape[0] // w if w > 0 else 0
    near_here = False
    for i in range(begin, states.shape[0]):
        r, c = _row_col(states[i] >> shift, cols)
        near = 0 <= r - r0 < height and 0 <= c - c0 < w and mask[(r - r0) * w + c - c0]
        if i > begin and (near or near_here):  # the step from i - 1 may now go elsewhere
            step = _descend(mult, emask, rows, cols, g, states[i - 1], model, shift, hmask)
            if step != states[i]:  # (-1 where it finds no way on)
                return i - 1
        near_here = near
    return -1


@njit(cache=True, nogil=True)
def repaired_descent(mult, emask, rows, cols, g, states, changed, expanded, ip, fp):
    """The greedy descent from the start of the cached path `states` as it goes now, after
    the `changed` cells' multipliers or edge bits changed and the search expanded the cells
    of `expanded` (its log: cell, or ~cell for a raise); and whether it differs from
    `states`.

    A step of the descent reads the g of its cell's 8 neighbours and the prices of its
    edges; g changes only where a state is expanded (and in blocked cells, which nothing
    enters). So only the steps out of cells beside a changed or an expanded cell can now go
    elsewhere (`_divergence_from`). From each that does, the descent is walked until it
    stands on a state of the cached path again; from there it is the cached path's, up to
    its next step near a change or an expansion. Same states as walking the whole descent
    again (`extract_path`), at a fraction of its cost: 50 us against 210 (cold caches) for
    a person crossing the bench's 930-state path, 25 expansions. It walks the whole descent
    instead where there are more changed and expanded cells than path states, or their
    bounding box (`_near_box`, the bitmap's size) holds more than REPAIR_BOX_PER_STATE
    cells per path state: there the marking, and the re-deciding and walking over the
    wide change, cost as much as the whole walk or more (seen: 1,980 cells, 190 us against
    220; 2,800 cells in a box of 450 per state, 190 against 220; 20,000, 880 against 200).

    The rejoin is found with one pointer into the cached path, which passes the cached
    states whose g (+inf in a blocked cell) lies above the walk's: g falls along the walk,
    so it cannot meet them any more. The walk has rejoined when it stands on the state the
    pointer is at. Without an expansion the cached g fall strictly too, so this finds the
    first state the walk meets. An expanded state's g may be out of that order, and the
    pointer may stop short of a meeting, at a state with g no higher than the walk's: the
    walk then goes on (at worst to the goal, as `extract_path` would from there). Either
    way a rejoin is a state of the cached path, from which every step near a change or an
    expansion is decided again, so the states are the same. Empty when the descent finds
    no way on."""
    n_path = states.shape[0]
    n_changed = changed.shape[0]
    cells = np.empty(n_changed + expanded.shape[0], dtype=np.int64)
    cells[:n_changed] = changed
    for j in range(expanded.shape[0]):
        x = expanded[j]
        cells[n_changed + j] = x if x >= 0 else ~x
    r0, c0, r1, c1 = _near_box(cells, cells.shape[0], rows, cols)
    box = (r1 - r0 + 1) * (c1 - c0 + 1)
    if cells.shape[0] > n_path or box > REPAIR_BOX_PER_STATE * n_path:
        return extract_path(mult, emask, rows, cols, g, states[0], ip, fp), True
    near_mask = _near_mask(cells, cells.shape[0], rows, cols)
    model = _model(ip, fp)
    shift = _state_shift(ip)
    hmask = ip[IP_HEADS] - 1
    goal_cell = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    d = _divergence_from(mult, emask, rows, cols, g, states, 0, near_mask, model, shift, hmask)
    if d < 0:
        return states, False
    out = np.empty(n_path + 64, dtype=np.int64)
    n = 0
    pos = 0
    for _ in range(n_path):  # each round starts further along the cached path
        for i in range(pos, d):
            out, n = _push(out, n, states[i])
        s = states[d]
        j = d + 1
        rejoined = -1
        for _step in range(g.shape[0]):
            out, n = _push(out, n, s)
            if s >> shift == goal_cell:
                return out[:n].copy(), True
            s = _descend(mult, emask, rows, cols, g, s, model, shift, hmask)
            if s < 0:
                return np.empty(0, dtype=np.int64), True
            g_s = load(g, s)
            while j < n_path and load(g, states[j]) > g_s:
                j += 1
            if j < n_path and states[j] == s:
                rejoined = j
                break
        if rejoined < 0:
            return np.empty(0, dtype=np.int64), True  # the walk outgrew the map: no path
        pos = rejoined
        d = _divergence_from(
            mult, emask, rows, cols, g, states, pos, near_mask, model, shift, hmask
        )
        if d < 0:
            break
    for i in range(pos, n_path):
        out, n = _push(out, n, states[i])
    return out[:n].copy(), True


@njit(cache=True, nogil=True, forceinline=True)
def _push(stack, n, x):
    """Append `x` to the first `n` elements of an int64 array; grows it by doubling."""
    if n == stack.shape[0]:
        grown = np.empty(2 * n, dtype=np.int64)
        grown[:n] = stack
        stack = grown
    stack[n] = x
    return stack, n + 1


@njit(cache=True, nogil=True)
def extract_path(mult, emask, rows, cols, g, start, ip, fp):
    """Greedy descent from `start`: the state sequence of the planned path (orthogonal on ties).

    Returns an empty array when the start has no finite cost. The walk is bounded by the
    number of states, so a corrupt field can never make it loop forever.
    """
    n_states = g.shape[0]
    out = np.empty(0, dtype=np.int64)
    if load(g, start) == INF:
        return out
    model = _model(ip, fp)
    shift = _state_shift(ip)
    hmask = ip[IP_HEADS] - 1
    goal_cell = ip[IP_GOAL_R] * cols + ip[IP_GOAL_C]
    buf = np.empty(1024, dtype=np.int64)
    s = start
    cell = s >> shift
    r = cell // cols
    c = cell - r * cols
    head = s & hmask
    for n in range(n_states):
        if n == buf.shape[0]:
            grown = np.empty(2 * n, dtype=np.int64)
            grown[:n] = buf
            buf = grown
        buf[n] = s
        if cell == goal_cell:
            return buf[: n + 1].copy()
        best_k = _best_move(mult, emask, rows, cols, g, r, c, head, model, shift, hmask)
        if best_k < 0:
            return out
        r += DR[best_k]
        c += DC[best_k]
        head = best_k & hmask
        cell = r * cols + c
        s = (cell << shift) | head
    return out


@njit(cache=True, nogil=True, forceinline=True)
def _descend(mult, emask, rows, cols, g, s, model, shift, hmask):
    """The state the greedy descent steps to from state `s` (`_best_move`); -1 where it
    finds no way on."""
    r, c = _row_col(s >> shift, cols)
    k = _best_move(mult, emask, rows, cols, g, r, c, s & hmask, model, shift, hmask)
    if k < 0:
        return -1
    return (((r + DR[k]) * cols + c + DC[k]) << shift) | (k & hmask)


@njit(cache=True, nogil=True)
def path_geometry(states, shift, cols, x0, y0, res, start_yaw):
    """The (row, col) cells of a state sequence, their centres (x, y) (what
    `GridFrame.cells_to_world` gives) and the heading at each: the direction of the move
    that leaves it (`YAW`; the last: its arrival; `start_yaw` for a single state). One
    pass, without an arctan2 per point: numpy's diff, arctan2 and append cost a replan that
    changed its path more than the whole pass."""
    n = states.shape[0]
    cells = np.empty((n, 2), dtype=np.int64)
    points = np.empty((n, 2))
    headings = np.empty(n)
    for i in range(n):
        r, c = _row_col(states[i] >> shift, cols)
        cells[i, 0] = r
        cells[i, 1] = c
        points[i, 0] = x0 + (c + 0.5) * res
        points[i, 1] = y0 + (r + 0.5) * res
        if i > 0:
            headings[i - 1] = YAW[(r - cells[i - 1, 0] + 1) * 3 + c - cells[i - 1, 1] + 1]
    if n == 1:
        headings[0] = start_yaw
    elif n > 1:
        headings[n - 1] = headings[n - 2]
    return cells, points, headings


@njit(cache=True, nogil=True)
def decode_log(log):
    """The cells of an expansion log (entries cell, or ~cell for a raise) and which were
    raised: one pass instead of four numpy calls, each dearer than it."""
    n = log.shape[0]
    cells = np.empty(n, dtype=np.int64)
    raised = np.empty(n, dtype=np.bool_)
    for i in range(n):
        x = log[i]
        raised[i] = x < 0
        cells[i] = ~x if x < 0 else x
    return cells, raised


@njit(cache=True, nogil=True)
def path_cost(mult, emask, rows, cols, states, ip, fp):
    """Sum of edge costs along a state sequence (inf if any edge is missing)."""
    model = _model(ip, fp)
    shift = _state_shift(ip)
    hmask = ip[IP_HEADS] - 1
    total = 0.0
    for i in range(states.shape[0] - 1):
        cell = states[i] >> shift
        r = cell // cols
        c = cell - r * cols
        found = INF
        for k in range(8):
            nr = r + DR[k]
            nc = c + DC[k]
            if not _on_map(rows, cols, nr, nc):
                continue
            if ((nr * cols + nc) << shift) | (k & hmask) == states[i + 1]:
                found = edge_cost(mult, emask, cols, r, c, states[i] & hmask, k, model)
                break
        total += found
    return total


# ---------------------------------------------------------------- A*


@njit(cache=True, nogil=True)
def forward_arrays(n_states, start, h0):
    """The arrays of a search from scratch (g, parent, the heap's keys, nodes and slots,
    counters) with `start` queued at key (h0, 0). Only `hpos` is initialised in full."""
    g = np.empty(n_states)
    parent = np.empty(n_states, dtype=np.int64)
    hk1 = np.empty(n_states)
    hk2 = np.empty(n_states)
    hnode = np.empty(n_states, dtype=np.int32)
    hpos = np.zeros(n_states, dtype=np.int32)
    cnt = np.zeros(3, dtype=np.int64)
    g[start] = 0.0
    parent[start] = -1
    heap_set(hk1, hk2, hnode, hpos, cnt, start, h0, 0.0)
    return g, parent, hk1, hk2, hnode, hpos, cnt


@njit(cache=True, nogil=True, forceinline=True)
def pop_closed(hk1, hk2, hnode, hpos, cnt, log, shift, cols):
    """Take the least state off the heap, mark it CLOSED, count the expansion and log its
    cell (while the log has room); returns the state and its cell's row and column."""
    u = int(hnode[0])
    heap_remove(hk1, hk2, hnode, hpos, cnt, u)
    hpos[u] = CLOSED
    cnt[C_EXP] += 1
    cell = u >> shift
    if cnt[C_LOG] < log.shape[0]:
        log[cnt[C_LOG]] = cell
        cnt[C_LOG] += 1
    r = cell // cols
    return u, r, cell - r * cols


@njit(cache=True, nogil=True)
def trace(parent, found):
    """The states from the search's start to `found`, following `parent` back."""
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
    return states


@njit(cache=True, nogil=True)
def astar(mult, emask, rows, cols, start, ip, fp, log):
    """Forward A* from state `start` to any state of the goal cell.

    Ties on f go to the larger cost-so-far (deeper first), so on open floors the search
    expands little more than the corridor around the path. Returns (states, cost,
    expansions, logged). Only `hpos` is initialised in full: it tells unseen states (0, whose
    g and parent are not set), queued ones (their heap slot) and closed ones (CLOSED) apart.
    """
    model = _model(ip, fp)
    shift = _state_shift(ip)
    hmask = ip[IP_HEADS] - 1
    n_states = (rows * cols) << shift
    gr = ip[IP_GOAL_R]
    gc = ip[IP_GOAL_C]
    goal_cell = gr * cols + gc
    qdiag = quantize(fp[FP_DIAG])
    w = fp[FP_HEUR_W]
    scell = start >> shift
    sr = scell // cols
    h0 = _octile(sr, scell - sr * cols, gr, gc, qdiag, w)
    g, parent, hk1, hk2, hnode, hpos, cnt = forward_arrays(n_states, start, h0)
    found = -1
    while cnt[C_HEAP] > 0:
        u, r, c = pop_closed(hk1, hk2, hnode, hpos, cnt, log, shift, cols)
        if u >> shift == goal_cell:
            found = u
            break
        head = u & hmask
        g_u = g[u]
        for i in range(8):
            k = ORDER[i]
            nr = r + DR[k]
            nc = c + DC[k]
            if not _on_map(rows, cols, nr, nc):
                continue
            cost = edge_cost(mult, emask, cols, r, c, head, k, model)
            if cost == INF:
                continue
            v = ((nr * cols + nc) << shift) | (k & hmask)
            pos = hpos[v]
            if pos == CLOSED:
                continue
            nv = g_u + cost
            if pos == 0 or nv < g[v]:
                g[v] = nv
                parent[v] = u
                f = nv + _octile(nr, nc, gr, gc, qdiag, w)
                heap_set(hk1, hk2, hnode, hpos, cnt, v, f, -nv)
    if found < 0:
        return np.empty(0, dtype=np.int64), INF, cnt[C_EXP], cnt[C_LOG]
    return trace(parent, found), g[found], cnt[C_EXP], cnt[C_LOG]

"""Compiled inner loops of the router's GA (numba), used by every routing method.

A sub-problem has n points (local indices 0..n-1) and m vehicles.  ``D`` (n, n) holds the
costs between points, ``Ds`` (m, n) the cost from vehicle k's start to each point (legs are
symmetric, so it is also the cost back for closed routes).  A vehicle's objective value is
``length * inv_speed[k] + dwell[k] * count + 100 * inv_speed[k] * max(0, length - endurance[k])``:
the mission time in hours (or the length, with inv_speed 1 and dwell 0), with a steep penalty
for a route longer than the vehicle's endurance.

An individual of the dual-chromosome GA is a permutation ``seq`` of the n points and m-1 split
points ``splits`` (non-decreasing in 0..n): vehicle k visits seq[splits[k-1]:splits[k]].  The
paper's method keeps them strictly increasing in 1..n-1 (every vehicle visits a point); the
default method's kernels take ``empty_ok``: a vehicle may then be left with an empty route (it
stays at its start) where that lowers the objective.

Random numbers come from a small xorshift64* generator whose state (a uint64[1]) the caller
seeds from its numpy Generator, so one seed gives one result.

Every kernel is compiled for the one signature it declares (see :mod:`.jit`): point indices,
split points and counts are int64 throughout, arrays C-contiguous.  The default method's local
search and kicks are in :mod:`._search_kernels`, compiled only for the runs that use them.
"""

from __future__ import annotations

import numpy as np
from numba import boolean, float64, int64, uint64, void

from .jit import KernelSet

EPS = 1e-9
ENDURANCE_PENALTY = 100.0
SPLIT_WINDOW = 8  # split descent looks this many points either side of a split point
SPLIT_DESCENT_ROUNDS = 2  # enough to follow a child's sequence; more rounds cost more than they give
SMALL_SORT = 15  # argsort: insertion sort below this many items (as numba's np.argsort)
SORT_STACK = 100  # argsort: pending partitions (it pushes the larger part: log2(n) of them at most)

i8, f8, b1 = int64, float64, boolean
I1, I2 = int64[::1], int64[:, ::1]
F1, F2 = float64[::1], float64[:, ::1]
B1, U1 = boolean[::1], uint64[::1]

KERNELS = KernelSet("GA", about_s=7)


# ---------------------------------------------------------------- random numbers
@KERNELS.kernel(uint64(U1), inner=True)
def _next(state):
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    return x * np.uint64(2685821657736338717)


@KERNELS.kernel(i8(U1, i8))
def rand_int(state, n):
    """Uniform integer in [0, n)."""
    return np.int64((_next(state) >> np.uint64(11)) % np.uint64(n))


@KERNELS.kernel(f8(U1), inner=True)
def rand_float(state):
    return np.float64(_next(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# ---------------------------------------------------------------- costs
@KERNELS.kernel(f8(f8, i8, i8, F1, F1, F1), inner=True)
def fval(L, c, k, inv, dwell, endur):
    f = L * inv[k] + dwell[k] * c
    if L > endur[k]:
        f += ENDURANCE_PENALTY * inv[k] * (L - endur[k])
    return f


@KERNELS.kernel(f8(I1, i8, i8, i8, F2, F2, b1), inner=True)
def segment_length(seq, a, e, k, D, Ds, closed):
    """Length of vehicle k's route over seq[a:e]."""
    if e <= a:
        return 0.0
    L = Ds[k, seq[a]]
    for t in range(a, e - 1):
        L += D[seq[t], seq[t + 1]]
    if closed:
        L += Ds[k, seq[e - 1]]
    return L


@KERNELS.kernel(f8(I1, I1, F2, F2, F1, F1, F1, b1, F1))
def evaluate(seq, splits, D, Ds, inv, dwell, endur, closed, fk):
    """Objective values of every vehicle into fk; returns the largest."""
    m = Ds.shape[0]
    n = seq.shape[0]
    a = 0
    worst = 0.0
    for k in range(m):
        e = splits[k] if k < m - 1 else n
        L = segment_length(seq, a, e, k, D, Ds, closed)
        f = fval(L, e - a, k, inv, dwell, endur)
        fk[k] = f
        if f > worst:
            worst = f
        a = e
    return worst


@KERNELS.kernel(b1(f8, f8, f8, f8), inner=True)
def better(new_max, new_sum, old_max, old_sum):
    """Lexicographic (largest, sum) comparison: the longest route first, then the rest."""
    if new_max < old_max - EPS:
        return True
    return new_max <= old_max + EPS and new_sum < old_sum - EPS


# ---------------------------------------------------------------- sorting
@KERNELS.kernel(b1(f8, f8), inner=True)
def _sorts_before(a, b):
    """a < b, NaN after every number (numba's order for floats)."""
    return a < b or (np.isnan(b) and not np.isnan(a))


@KERNELS.kernel(I1(F1))
def argsort(a):
    """``np.argsort(a)`` exactly as numba computes it, ties in the same order (median-of-three
    quicksort, insertion sort below SMALL_SORT items, the smaller part first): numba's own
    np.argsort is generic code that took a seventh of the router's whole compile time."""
    n = a.shape[0]
    r = np.empty(n, dtype=np.int64)
    for t in range(n):
        r[t] = t
    if n < 2:
        return r
    stack = np.empty((SORT_STACK, 2), dtype=np.int64)
    stack[0, 0] = 0
    stack[0, 1] = n - 1
    top = 1
    while top > 0:
        top -= 1
        low = stack[top, 0]
        high = stack[top, 1]
        while high - low >= SMALL_SORT:
            mid = (low + high) >> 1
            if _sorts_before(a[r[mid]], a[r[low]]):
                r[low], r[mid] = r[mid], r[low]
            if _sorts_before(a[r[high]], a[r[mid]]):
                r[high], r[mid] = r[mid], r[high]
            if _sorts_before(a[r[mid]], a[r[low]]):
                r[low], r[mid] = r[mid], r[low]
            pivot = a[r[mid]]
            r[high], r[mid] = r[mid], r[high]  # the pivot waits at the end
            i = low
            j = high - 1
            while True:
                while i < high and _sorts_before(a[r[i]], pivot):
                    i += 1
                while j >= low and _sorts_before(pivot, a[r[j]]):
                    j -= 1
                if i >= j:
                    break
                r[i], r[j] = r[j], r[i]
                i += 1
                j -= 1
            r[i], r[high] = r[high], r[i]
            if high - i > i - low:  # push the larger part, go on with the smaller
                if high > i:
                    stack[top, 0] = i + 1
                    stack[top, 1] = high
                    top += 1
                high = i - 1
            else:
                if i > low:
                    stack[top, 0] = low
                    stack[top, 1] = i - 1
                    top += 1
                low = i + 1
        for i in range(low + 1, high + 1):
            k = r[i]
            v = a[k]
            j = i
            while j > low and _sorts_before(v, a[r[j - 1]]):
                r[j] = r[j - 1]
                j -= 1
            r[j] = k
    return r


# ---------------------------------------------------------------- GA operators
@KERNELS.kernel(void(I1, I1), inner=True)
def _copy(src, dst):
    """dst[:] = src (a loop: numba's slice assignment compiles its broadcasting and error messages)."""
    for t in range(src.shape[0]):
        dst[t] = src[t]


@KERNELS.kernel(void(I1, I1, I1, B1, U1), inner=True)
def nc_crossover(p1, p2, child, used, state):
    """The paper's neighbourhood-constrained crossover: keep P1[x1:x2] in place, fill the
    vacant positions left to right with the other points in P2's order."""
    n = p1.shape[0]
    if n < 2:
        _copy(p1, child)
        return
    x1 = rand_int(state, n + 1)
    x2 = rand_int(state, n + 1)
    while x1 == x2:
        x2 = rand_int(state, n + 1)
    if x1 > x2:
        x1, x2 = x2, x1
    for t in range(n):
        used[t] = False
    for t in range(x1, x2):
        child[t] = p1[t]
        used[p1[t]] = True
    pos = 0
    for t in range(n):
        g = p2[t]
        if not used[g]:
            if pos == x1:
                pos = x2
            child[pos] = g
            pos += 1


@KERNELS.kernel(void(I1, I1, I1, B1, U1), inner=True)
def order_crossover(p1, p2, child, used, state):
    """Davis' order crossover OX1 (the baseline): keep P1[x1:x2], fill from x2 on, cyclically,
    with P2's points taken cyclically from x2."""
    n = p1.shape[0]
    if n < 2:
        _copy(p1, child)
        return
    x1 = rand_int(state, n)
    x2 = rand_int(state, n)
    if x1 > x2:
        x1, x2 = x2, x1
    x2 += 1
    for t in range(n):
        used[t] = False
    for t in range(x1, x2):
        child[t] = p1[t]
        used[p1[t]] = True
    pos = x2 % n
    for t in range(n):
        g = p2[(x2 + t) % n]
        if not used[g]:
            child[pos] = g
            pos = (pos + 1) % n


@KERNELS.kernel(void(I1, U1), inner=True)
def invert_segment(seq, state):
    n = seq.shape[0]
    if n < 2:
        return
    i = rand_int(state, n)
    j = rand_int(state, n)
    if i > j:
        i, j = j, i
    while i < j:
        seq[i], seq[j] = seq[j], seq[i]
        i += 1
        j -= 1


@KERNELS.kernel(void(I1, U1), inner=True)
def swap_two(seq, state):
    n = seq.shape[0]
    if n < 2:
        return
    i = rand_int(state, n)
    j = rand_int(state, n)
    seq[i], seq[j] = seq[j], seq[i]


@KERNELS.kernel(void(I1, I1, F2, F2, F1, F1, F1, b1, F1, U1))
def split_mutation(seq, splits, D, Ds, inv, dwell, endur, closed, fk, state):
    """The paper's split-point perturbation, in the balancing direction: the boundary s_i
    between vehicles i and i+1 moves by one point away from the heavier vehicle
    (delta = -1 when L_i > L_{i+1}, +1 when L_i < L_{i+1}, random when equal)."""
    m = Ds.shape[0]
    n = seq.shape[0]
    if m < 2:
        return
    evaluate(seq, splits, D, Ds, inv, dwell, endur, closed, fk)
    i = rand_int(state, m - 1)
    if fk[i] > fk[i + 1]:
        d = -1
    elif fk[i] < fk[i + 1]:
        d = 1
    else:
        d = 1 if rand_int(state, 2) == 1 else -1
    lo = 1 if i == 0 else splits[i - 1] + 1
    hi = n - 1 if i == m - 2 else splits[i + 1] - 1
    s = splits[i] + d
    if lo <= s <= hi:
        splits[i] = s


@KERNELS.kernel(void(I1, I1, F2, F2, F1, F1, F1, b1, F1, b1))
def split_descent(seq, splits, D, Ds, inv, dwell, endur, closed, pref, empty_ok):
    """Moves each split point, within SPLIT_WINDOW points, to where the larger of its two
    neighbouring routes is least (prefix sums make each candidate O(1)); a few rounds.
    ``empty_ok``: a split may move onto its neighbour's (one of the two routes left empty)."""
    m = Ds.shape[0]
    n = seq.shape[0]
    if m < 2:
        return
    pref[0] = 0.0
    for t in range(1, n):
        pref[t] = pref[t - 1] + D[seq[t - 1], seq[t]]
    for _round in range(SPLIT_DESCENT_ROUNDS):
        moved = False
        for i in range(m - 1):
            a = 0 if i == 0 else splits[i - 1]
            e = n if i == m - 2 else splits[i + 1]
            best_s = splits[i]
            best_max = 1e300
            best_sum = 1e300
            lo = a if empty_ok else a + 1
            hi = e + 1 if empty_ok else e
            for s in range(max(lo, splits[i] - SPLIT_WINDOW), min(hi, splits[i] + SPLIT_WINDOW + 1)):
                L1 = 0.0
                if s > a:
                    L1 = Ds[i, seq[a]] + pref[s - 1] - pref[a]
                    if closed:
                        L1 += Ds[i, seq[s - 1]]
                L2 = 0.0
                if e > s:
                    L2 = Ds[i + 1, seq[s]] + pref[e - 1] - pref[s]
                    if closed:
                        L2 += Ds[i + 1, seq[e - 1]]
                f1 = fval(L1, s - a, i, inv, dwell, endur)
                f2 = fval(L2, e - s, i + 1, inv, dwell, endur)
                mx = f1 if f1 > f2 else f2
                if better(mx, f1 + f2, best_max, best_sum):
                    best_max = mx
                    best_sum = f1 + f2
                    best_s = s
            if best_s != splits[i]:
                splits[i] = best_s
                moved = True
        if not moved:
            break


@KERNELS.kernel(i8(F1, U1), inner=True)
def _pick_roulette(cum, state):
    r = rand_float(state) * cum[-1]
    lo = 0
    hi = cum.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if cum[mid] < r:
            lo = mid + 1
        else:
            hi = mid
    return lo


@KERNELS.kernel(i8(F1, U1), inner=True)
def _pick_tournament(obj, state):
    a = rand_int(state, obj.shape[0])
    b = rand_int(state, obj.shape[0])
    return a if obj[a] <= obj[b] else b


@KERNELS.kernel(void(I2, I2, F1, F2, F2, F1, F1, F1, b1, i8, i8, f8, f8, i8, U1, F1, F1, F1, i8, b1))
def ga_generations(
    pop_seq, pop_split, pop_obj, D, Ds, inv, dwell, endur, closed,
    n_gens, elite, pc, pm, style, state, hist_best, hist_mean, hist_worst, g0, empty_ok,
):
    """Runs n_gens generations in place on the population; records statistics from g0 on.

    style 0: the paper (roulette selection on fitness 1/(max C_k + 1e-8), neighbourhood-constrained
    crossover, inversion and directed split mutation); style 1: this project's default (the same
    operators with binary tournaments and a split descent after each child); style 2: the
    baseline single-vehicle TSP GA (tournament, OX1, swap or inversion mutation).  ``empty_ok``
    (style 1): the split descent may leave a vehicle's route empty.
    """
    P, n = pop_seq.shape
    m = Ds.shape[0]
    # One np.empty per dtype and rank throughout the kernels: numba compiles each variant it meets.
    new_seq = np.empty((P, n), dtype=np.int64)
    new_split = np.empty((P, pop_split.shape[1]), dtype=np.int64)
    new_obj = np.empty(P, dtype=np.float64)
    used = np.zeros(n, dtype=np.bool_)
    fk = np.empty(m, dtype=np.float64)
    pref = np.empty(n, dtype=np.float64)
    cum = np.empty(P, dtype=np.float64)
    for g in range(n_gens):
        order = argsort(pop_obj)
        for e in range(elite):
            _copy(pop_seq[order[e]], new_seq[e])
            _copy(pop_split[order[e]], new_split[e])
            new_obj[e] = pop_obj[order[e]]
        if style == 0:
            acc = 0.0
            for i in range(P):
                acc += 1.0 / (pop_obj[i] + 1e-8)
                cum[i] = acc
        for c in range(elite, P):
            if style == 0:
                p1 = _pick_roulette(cum, state)
                p2 = _pick_roulette(cum, state)
            else:
                p1 = _pick_tournament(pop_obj, state)
                p2 = _pick_tournament(pop_obj, state)
            child = new_seq[c]
            if rand_float(state) < pc:
                if style == 2:
                    order_crossover(pop_seq[p1], pop_seq[p2], child, used, state)
                else:
                    nc_crossover(pop_seq[p1], pop_seq[p2], child, used, state)
            else:
                _copy(pop_seq[p1], child)
            _copy(pop_split[p1], new_split[c])
            if rand_float(state) < pm:
                if style == 2 and rand_int(state, 2) == 0:
                    swap_two(child, state)
                else:
                    invert_segment(child, state)
            if m > 1 and rand_float(state) < pm:
                split_mutation(child, new_split[c], D, Ds, inv, dwell, endur, closed, fk, state)
            if style == 1:
                split_descent(child, new_split[c], D, Ds, inv, dwell, endur, closed, pref, empty_ok)
            new_obj[c] = evaluate(child, new_split[c], D, Ds, inv, dwell, endur, closed, fk)
        lo = np.inf
        hi = -np.inf
        total = 0.0  # summed in order, as numba's ndarray.mean does
        for i in range(P):
            _copy(new_seq[i], pop_seq[i])
            _copy(new_split[i], pop_split[i])
            v = new_obj[i]
            pop_obj[i] = v
            lo = min(lo, v)
            hi = max(hi, v)
            total += v
        hist_best[g0 + g] = lo
        hist_mean[g0 + g] = total / P
        hist_worst[g0 + g] = hi


@KERNELS.kernel(I1(F2, F2, i8))
def nearest_neighbour_tour(D, Ds, k):
    """A greedy tour from vehicle k's start."""
    n = D.shape[0]
    seq = np.empty(n, dtype=np.int64)
    used = np.zeros(n, dtype=np.bool_)
    cur = -1
    for t in range(n):
        best = -1
        bd = 1e300
        for j in range(n):
            if not used[j]:
                d = Ds[k, j] if cur < 0 else D[cur, j]
                if d < bd:
                    bd = d
                    best = j
        seq[t] = best
        used[best] = True
        cur = best
    return seq

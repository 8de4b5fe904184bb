"""Compiled local search and kicks of the router's default method (numba).

The routes of a sub-problem (see :mod:`._kernels` for D, Ds and the objective) are laid out as
rows of ``R`` (m, n) with counts ``cnt``.  Only the default method uses these kernels: the
paper's method and the baseline never compile them.  As in :mod:`._kernels`, each kernel is
compiled for the one signature it declares.
"""

from __future__ import annotations

import numpy as np
from numba.types import Tuple, UniTuple

from ._kernels import B1, EPS, F1, F2, I1, I2, U1, better, b1, evaluate, f8, fval, i8, rand_float, rand_int, void
from ._kernels import KERNELS as K_KERNELS
from .jit import KernelSet

DOUBLE_BRIDGE_SPAN = 12
CHAIN_MOVES = 3  # an ejection chain moves at most this many points (through CHAIN_MOVES + 1 routes)

KERNELS = KernelSet("local search", about_s=10, needs=(K_KERNELS,))


@KERNELS.kernel(f8(i8, i8, i8, F2, F2, b1), inner=True)
def link(a, b, k, D, Ds, closed):
    """Cost of the leg a->b of vehicle k's route; -1 stands for the start (in front) or the end."""
    if a >= 0 and b >= 0:
        return D[a, b]
    if a < 0 and b >= 0:
        return Ds[k, b]
    if b < 0 and a >= 0:
        return Ds[k, a] if closed else 0.0
    return 0.0


# ---------------------------------------------------------------- local search
@KERNELS.kernel(void(I1, I1, I2, I1), inner=True)
def to_routes(seq, splits, R, cnt):
    m = R.shape[0]
    n = seq.shape[0]
    a = 0
    for k in range(m):
        e = splits[k] if k < m - 1 else n
        cnt[k] = e - a
        for t in range(a, e):
            R[k, t - a] = seq[t]
        a = e


@KERNELS.kernel(Tuple((I2, I1))(I1, I1, i8), inner=True)
def _laid_out(seq, splits, m):
    """The m routes of a giant tour and its splits as rows of a new (m, n) array, and their counts."""
    R = np.zeros((m, seq.shape[0]), dtype=np.int64)
    cnt = np.zeros(m, dtype=np.int64)
    to_routes(seq, splits, R, cnt)
    return R, cnt


@KERNELS.kernel(void(I2, I1, I1, I1), inner=True)
def from_routes(R, cnt, seq, splits):
    m = R.shape[0]
    p = 0
    for k in range(m):
        for t in range(cnt[k]):
            seq[p] = R[k, t]
            p += 1
        if k < m - 1:
            splits[k] = p


@KERNELS.kernel(f8(I2, I1, i8, F2, F2, b1), inner=True)
def route_length(R, cnt, k, D, Ds, closed):
    c = cnt[k]
    if c == 0:
        return 0.0
    L = Ds[k, R[k, 0]]
    for t in range(c - 1):
        L += D[R[k, t], R[k, t + 1]]
    if closed:
        L += Ds[k, R[k, c - 1]]
    return L


@KERNELS.kernel(i8(I2, I1, i8, i8), inner=True)
def _at(R, cnt, k, t):
    """Route k's node at position t, -1 beyond either end (the start or the end)."""
    if t < 0 or t >= cnt[k]:
        return -1
    return R[k, t]


@KERNELS.kernel(void(I2, I1, i8, i8, i8), inner=True)
def _remove_segment(R, cnt, k, i, s):
    c = cnt[k]
    for t in range(i, c - s):
        R[k, t] = R[k, t + s]
    cnt[k] = c - s


@KERNELS.kernel(void(I2, I1, i8, i8, I1, i8), inner=True)
def _insert_segment(R, cnt, k, q, seg, s):
    c = cnt[k]
    for t in range(c - 1, q - 1, -1):
        R[k, t + s] = R[k, t]
    for t in range(s):
        R[k, q + t] = seg[t]
    cnt[k] = c + s


@KERNELS.kernel(void(I2, i8, i8, i8), inner=True)
def _reverse(R, k, i, j):
    while i < j:
        R[k, i], R[k, j] = R[k, j], R[k, i]
        i += 1
        j -= 1


@KERNELS.kernel(void(I2, I1, i8, F2, F1, F1, I1, I1, F2, F2, F1, F1, F1, b1), inner=True)
def _refresh(R, cnt, k, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed):
    """Positions, prefix lengths, length and objective value of route k after a change."""
    c = cnt[k]
    L = 0.0
    for t in range(c):
        node = R[k, t]
        route_of[node] = k
        pos_of[node] = t
        L += Ds[k, node] if t == 0 else D[R[k, t - 1], node]
        pre[k, t] = L
    if closed and c > 0:
        L += Ds[k, R[k, c - 1]]
    Lk[k] = L
    fk[k] = fval(L, c, k, inv, dwell, endur)


@KERNELS.kernel(Tuple((F2, F1, F1, I1, I1))(I2, I1, F2, F2, F1, F1, F1, b1), inner=True)
def _route_state(R, cnt, D, Ds, inv, dwell, endur, closed):
    """Prefix lengths, lengths, values, and each point's route and position, of the laid-out routes."""
    m, n = R.shape[0], R.shape[1]
    pre = np.empty((m, n), dtype=np.float64)
    Lk = np.empty(m, dtype=np.float64)
    fk = np.empty(m, dtype=np.float64)
    route_of = np.empty(n, dtype=np.int64)
    pos_of = np.empty(n, dtype=np.int64)
    for k in range(m):
        _refresh(R, cnt, k, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
    return pre, Lk, fk, route_of, pos_of


@KERNELS.kernel(void(B1, i8, i8, i8, i8), inner=True)
def _wake(active, a, b, c, d):
    """Don't-look bits: points next to a change are examined again."""
    if a >= 0:
        active[a] = True
    if b >= 0:
        active[b] = True
    if c >= 0:
        active[c] = True
    if d >= 0:
        active[d] = True


@KERNELS.kernel(b1(I2, I1, i8, i8, I1, I1, F2, F2, b1, B1), inner=True)
def _try_two_opt(R, cnt, u, v, route_of, pos_of, D, Ds, closed, active):
    """Reversal in u's route that makes u and its neighbour v adjacent; returns True if applied."""
    k = route_of[u]
    i = pos_of[u]
    j = pos_of[v]
    if j > i + 1:  # reverse [i+1..j]: edges (u, v) and (R[i+1], after v)
        a1 = R[k, i + 1]
        nj = _at(R, cnt, k, j + 1)
        delta = D[u, v] + link(a1, nj, k, D, Ds, closed) - D[u, a1] - link(v, nj, k, D, Ds, closed)
        if delta < -EPS:
            _wake(active, u, a1, v, nj)
            _reverse(R, k, i + 1, j)
            return True
    elif j < i - 1:  # reverse [j+1..i]: edges (v, u) and (R[j+1], after u)
        b1 = R[k, j + 1]
        ni = _at(R, cnt, k, i + 1)
        delta = D[v, u] + link(b1, ni, k, D, Ds, closed) - D[v, b1] - link(u, ni, k, D, Ds, closed)
        if delta < -EPS:
            _wake(active, v, b1, u, ni)
            _reverse(R, k, j + 1, i)
            return True
    return False


@KERNELS.kernel(b1(I2, I1, i8, F2, F2, b1, B1), inner=True)
def _try_head_reversal(R, cnt, k, D, Ds, closed, active):
    """Reverses a leading part of route k where the start then sees a nearer first point."""
    c = cnt[k]
    if c < 2:
        return False
    r0 = R[k, 0]
    for j in range(1, c):
        nj = _at(R, cnt, k, j + 1)
        delta = Ds[k, R[k, j]] + link(r0, nj, k, D, Ds, closed) - Ds[k, r0] - link(R[k, j], nj, k, D, Ds, closed)
        if delta < -EPS:
            _wake(active, r0, R[k, j], nj, -1)
            _reverse(R, k, 0, j)
            return True
    return False


@KERNELS.kernel(UniTuple(i8, 2)(I2, I1, i8, I2, I1, I1, F1, F1, F2, F2, F1, F1, F1, b1, I1, B1, b1), inner=True)
def _try_relocate(R, cnt, u, nbr, route_of, pos_of, Lk, fk, D, Ds, inv, dwell, endur, closed, seg, active, empty_ok):
    """Moves a segment of 1-3 points that begins or ends at u next to one of u's neighbours,
    in u's route or another (``empty_ok``: even its last points, and into an empty route: an
    idle vehicle has no point to be a neighbour); returns the routes changed (a, b) or (-1, -1)."""
    a = route_of[u]
    i = pos_of[u]
    ca = cnt[a]
    m = cnt.shape[0]
    idle = False
    if empty_ok:
        for k in range(m):
            if cnt[k] == 0:
                idle = True
                break
    for s in range(1, 4):
        for end in range(2):
            if s == 1 and end == 1:
                continue
            i0 = i if end == 0 else i - s + 1
            if i0 < 0 or i0 + s > ca:
                continue
            f = R[a, i0]
            l = R[a, i0 + s - 1]
            prev = _at(R, cnt, a, i0 - 1)
            nxt = _at(R, cnt, a, i0 + s)
            seg_len = 0.0
            for t in range(i0, i0 + s - 1):
                seg_len += D[R[a, t], R[a, t + 1]]
            rem = link(prev, nxt, a, D, Ds, closed) - link(prev, f, a, D, Ds, closed) - link(l, nxt, a, D, Ds, closed) - seg_len
            for t_ in range(nbr.shape[1]):
                v = nbr[u, t_]
                b = route_of[v]
                j = pos_of[v]
                if b == a and i0 <= j < i0 + s:
                    continue
                if b != a and ca - s < 1 and not empty_ok:
                    continue
                for side in range(2):
                    if side == 0:  # after v
                        x = v
                        if b == a and j + 1 == i0:
                            y = nxt
                        else:
                            y = _at(R, cnt, b, j + 1)
                        rev = end == 1  # u must come first
                    else:  # before v
                        y = v
                        if b == a and j - 1 == i0 + s - 1:
                            x = prev
                        else:
                            x = _at(R, cnt, b, j - 1)
                        rev = end == 0  # u must come last
                    h = l if rev else f
                    tl = f if rev else l
                    ins = link(x, h, b, D, Ds, closed) + seg_len + link(tl, y, b, D, Ds, closed) - link(x, y, b, D, Ds, closed)
                    if b == a:
                        if rem + ins >= -EPS:
                            continue
                    else:
                        La = Lk[a] + rem
                        Lb = Lk[b] + ins
                        fa = fval(La, ca - s, a, inv, dwell, endur)
                        fb = fval(Lb, cnt[b] + s, b, inv, dwell, endur)
                        if not better(max(fa, fb), fa + fb, max(fk[a], fk[b]), fk[a] + fk[b]):
                            continue
                    for t in range(s):
                        seg[t] = R[a, i0 + s - 1 - t] if rev else R[a, i0 + t]
                    _wake(active, prev, nxt, f, l)
                    _wake(active, x, y, -1, -1)
                    jr = j if (b != a or j < i0) else j - s
                    q = jr + 1 if side == 0 else jr
                    _remove_segment(R, cnt, a, i0, s)
                    _insert_segment(R, cnt, b, q, seg, s)
                    return a, b
            if not idle:
                continue
            for b in range(m):  # the segment alone, either way round, in an idle vehicle's route
                if cnt[b] != 0:
                    continue
                for rv in range(2 if s > 1 else 1):
                    h = l if rv == 1 else f
                    tl = f if rv == 1 else l
                    fa = fval(Lk[a] + rem, ca - s, a, inv, dwell, endur)
                    fb = fval(link(-1, h, b, D, Ds, closed) + seg_len + link(tl, -1, b, D, Ds, closed), s, b,
                              inv, dwell, endur)
                    if not better(max(fa, fb), fa + fb, max(fk[a], fk[b]), fk[a] + fk[b]):
                        continue
                    for t in range(s):
                        seg[t] = R[a, i0 + s - 1 - t] if rv == 1 else R[a, i0 + t]
                    _wake(active, prev, nxt, f, l)
                    _remove_segment(R, cnt, a, i0, s)
                    _insert_segment(R, cnt, b, 0, seg, s)
                    return a, b
    return -1, -1


@KERNELS.kernel(i8(I2, I1, i8, I2, I1, I1, F1, F1, F2, F2, F1, F1, F1, b1, B1), inner=True)
def _try_swap(R, cnt, u, nbr, route_of, pos_of, Lk, fk, D, Ds, inv, dwell, endur, closed, active):
    """Exchanges u with the point before or after a neighbour v in another route."""
    a = route_of[u]
    i = pos_of[u]
    pa = _at(R, cnt, a, i - 1)
    na = _at(R, cnt, a, i + 1)
    out_u = link(pa, u, a, D, Ds, closed) + link(u, na, a, D, Ds, closed)
    for t_ in range(nbr.shape[1]):
        v = nbr[u, t_]
        b = route_of[v]
        if b == a:
            continue
        j = pos_of[v]
        for dj in (-1, 1):
            w = _at(R, cnt, b, j + dj)
            if w < 0:
                continue
            kk = j + dj
            pb = _at(R, cnt, b, kk - 1)
            nb = _at(R, cnt, b, kk + 1)
            La = Lk[a] - out_u + link(pa, w, a, D, Ds, closed) + link(w, na, a, D, Ds, closed)
            Lb = Lk[b] - link(pb, w, b, D, Ds, closed) - link(w, nb, b, D, Ds, closed) + link(pb, u, b, D, Ds, closed) + link(u, nb, b, D, Ds, closed)
            fa = fval(La, cnt[a], a, inv, dwell, endur)
            fb = fval(Lb, cnt[b], b, inv, dwell, endur)
            if better(max(fa, fb), fa + fb, max(fk[a], fk[b]), fk[a] + fk[b]):
                _wake(active, pa, na, pb, nb)
                _wake(active, u, w, -1, -1)
                R[a, i] = w
                R[b, kk] = u
                return b
    return -1


@KERNELS.kernel(i8(I2, I1, i8, I2, I1, I1, F2, F1, F1, F2, F2, F1, F1, F1, b1, I1, B1, b1), inner=True)
def _try_tails(R, cnt, u, nbr, route_of, pos_of, pre, Lk, fk, D, Ds, inv, dwell, endur, closed, tmp, active, empty_ok):
    """2-opt*: u's route keeps its points up to u and continues with a neighbour v and the rest
    of v's route; v's route continues with what followed u (``empty_ok``: even with nothing)."""
    a = route_of[u]
    i = pos_of[u]
    ca = cnt[a]
    for t_ in range(nbr.shape[1]):
        v = nbr[u, t_]
        b = route_of[v]
        if b == a:
            continue
        j = pos_of[v]
        cb = cnt[b]
        if j == 0 and i + 1 >= ca and not empty_ok:
            continue  # b would be left empty
        La = pre[a, i] + D[u, v] + (pre[b, cb - 1] - pre[b, j])
        last_a = R[b, cb - 1]
        if i + 1 < ca:
            tail = pre[a, ca - 1] - pre[a, i + 1]
            Lb = (pre[b, j - 1] + D[R[b, j - 1], R[a, i + 1]] if j >= 1 else Ds[b, R[a, i + 1]]) + tail
            last_b = R[a, ca - 1]
        elif j >= 1:
            Lb = pre[b, j - 1]
            last_b = R[b, j - 1]
        else:  # b is left empty
            Lb = 0.0
            last_b = -1
        if closed:
            La += Ds[a, last_a]
            if last_b >= 0:
                Lb += Ds[b, last_b]
        na = i + 1 + cb - j
        nb = j + ca - i - 1
        fa = fval(La, na, a, inv, dwell, endur)
        fb = fval(Lb, nb, b, inv, dwell, endur)
        if better(max(fa, fb), fa + fb, max(fk[a], fk[b]), fk[a] + fk[b]):
            _wake(active, u, v, _at(R, cnt, a, i + 1), _at(R, cnt, b, j - 1))
            m_ = 0
            for t in range(i + 1, ca):
                tmp[m_] = R[a, t]
                m_ += 1
            for t in range(j, cb):
                R[a, i + 1 + t - j] = R[b, t]
            for t in range(m_):
                R[b, j + t] = tmp[t]
            cnt[a] = na
            cnt[b] = nb
            return b
    return -1


@KERNELS.kernel(void(I2, I1, F2, F1, F1, I1, I1, F2, F2, I2, F1, F1, F1, b1, I1, I1, B1, b1, B1, i8), inner=True)
def _descend(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, seg, tmp, active, empty_ok,
             touched, max_passes):
    """The passes of :func:`local_search` on routes laid out in ``R`` (with their positions, prefix
    lengths and values up to date).  Head reversals are tried on the routes flagged in
    ``touched`` (all of them for a whole search; after a kick, those it changed: the others are
    at a local optimum already), and every route a move changes is flagged there."""
    m = cnt.shape[0]
    n = route_of.shape[0]
    for _pass in range(max_passes):
        improved = False
        for k in range(m):
            if not touched[k]:
                continue
            while _try_head_reversal(R, cnt, k, D, Ds, closed, active):
                _refresh(R, cnt, k, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                improved = True
        for u in range(n):
            if not active[u]:
                continue
            active[u] = False
            for t_ in range(nbr.shape[1]):
                v = nbr[u, t_]
                if route_of[v] == route_of[u] and _try_two_opt(R, cnt, u, v, route_of, pos_of, D, Ds, closed, active):
                    _refresh(R, cnt, route_of[u], pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                    touched[route_of[u]] = True
                    improved = True
            a, b = _try_relocate(R, cnt, u, nbr, route_of, pos_of, Lk, fk, D, Ds, inv, dwell, endur, closed, seg, active,
                                  empty_ok)
            if a >= 0:
                _refresh(R, cnt, a, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                if b != a:
                    _refresh(R, cnt, b, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                touched[a] = True
                touched[b] = True
                improved = True
            if m > 1:
                a = route_of[u]
                b = _try_swap(R, cnt, u, nbr, route_of, pos_of, Lk, fk, D, Ds, inv, dwell, endur, closed, active)
                if b >= 0:
                    _refresh(R, cnt, a, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                    _refresh(R, cnt, b, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                    touched[a] = True
                    touched[b] = True
                    improved = True
                a = route_of[u]
                b = _try_tails(R, cnt, u, nbr, route_of, pos_of, pre, Lk, fk, D, Ds, inv, dwell, endur, closed, tmp, active,
                               empty_ok)
                if b >= 0:
                    _refresh(R, cnt, a, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                    _refresh(R, cnt, b, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
                    touched[a] = True
                    touched[b] = True
                    improved = True
        if not improved:
            break


@KERNELS.kernel(f8(I1, I1, F2, F2, I2, F1, F1, F1, b1, i8, B1, b1))
def local_search(seq, splits, D, Ds, nbr, inv, dwell, endur, closed, max_passes, active, empty_ok):
    """Granular local search (moves that make a point adjacent to one of its nearest
    neighbours): 2-opt and segment relocation (or-opt) within a route, relocation, swap and
    tail exchange (2-opt*) between routes, until a whole pass finds nothing.  Moves between
    routes are accepted when they shorten the longer of the two routes (or keep it and
    shorten their sum).  Only points flagged in ``active`` are examined, and points next to a
    change are flagged again (don't-look bits).  ``empty_ok``: a move may take a route's last
    points.  Works in place; returns the largest objective value."""
    m = Ds.shape[0]
    n = seq.shape[0]
    R, cnt = _laid_out(seq, splits, m)
    pre, Lk, fk, route_of, pos_of = _route_state(R, cnt, D, Ds, inv, dwell, endur, closed)
    seg = np.empty(3, dtype=np.int64)
    tmp = np.empty(n, dtype=np.int64)
    touched = np.ones(m, dtype=np.bool_)
    _descend(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, seg, tmp, active, empty_ok,
             touched, max_passes)
    from_routes(R, cnt, seq, splits)
    worst = 0.0
    for k in range(m):
        if fk[k] > worst:
            worst = fk[k]
    return worst


@KERNELS.kernel(b1(I2, I1, i8, U1, B1, I1), inner=True)
def _double_bridge(R, cnt, w, state, active, tmp):
    """A B C D -> A C B D on route w, B and C of at most DOUBLE_BRIDGE_SPAN points (a route of 8
    points or more); returns True if applied."""
    c = cnt[w]
    if c < 8:
        return False
    p0 = 1 + rand_int(state, c - 3)
    p1 = p0 + 1 + rand_int(state, DOUBLE_BRIDGE_SPAN)
    p2 = p1 + 1 + rand_int(state, DOUBLE_BRIDGE_SPAN)
    if p2 >= c:
        return False
    _wake(active, R[w, p0 - 1], R[w, p0], R[w, p1 - 1], R[w, p1])
    _wake(active, R[w, p2 - 1], R[w, p2], -1, -1)
    o = 0
    for t in range(p1, p2):
        tmp[o] = R[w, t]
        o += 1
    for t in range(p0, p1):
        tmp[o] = R[w, t]
        o += 1
    for t in range(o):
        R[w, p0 + t] = tmp[t]
    return True


@KERNELS.kernel(i8(I2, I1, i8, I1, I1, I2, U1, B1, b1, I1), inner=True)
def _move_out(R, cnt, w, route_of, pos_of, nbr, state, active, empty_ok, seg):
    """A random point of route w moved next to its nearest neighbour that another vehicle visits
    (before or after it), else to a random place in another route; returns that route, or -1
    when route w has no point to give (``empty_ok``: even its last one)."""
    m = cnt.shape[0]
    if cnt[w] < 1 or (cnt[w] == 1 and not empty_ok):
        return -1
    i = rand_int(state, cnt[w])
    u = R[w, i]
    b = -1
    q = 0
    for t in range(nbr.shape[1]):
        v = nbr[u, t]
        if route_of[v] != w:
            b = route_of[v]
            q = pos_of[v] + rand_int(state, 2)  # before or after v
            break
    if b < 0:
        b = rand_int(state, m - 1)
        if b >= w:
            b += 1
        q = rand_int(state, cnt[b] + 1)
    seg[0] = u
    _wake(active, u, _at(R, cnt, w, i - 1), _at(R, cnt, w, i + 1), -1)
    _remove_segment(R, cnt, w, i, 1)
    _wake(active, _at(R, cnt, b, q - 1), _at(R, cnt, b, q), -1, -1)
    _insert_segment(R, cnt, b, q, seg, 1)
    return b


@KERNELS.kernel(void(I1, I1, F2, F2, I2, F1, F1, F1, b1, i8, i8, U1, B1, b1))
def perturb(seq, splits, D, Ds, nbr, inv, dwell, endur, closed, strength, bridge, state, active, empty_ok):
    """A random kick for iterated local search: a local double bridge (segments of at most
    ``DOUBLE_BRIDGE_SPAN`` points) inside route ``bridge`` (the worst route when it is negative),
    and ``strength`` random points of the worst route
    moved next to one of their nearest neighbours that another vehicle visits (or to a random
    place in another route; ``empty_ok``: even its last point).  Flags the points next to each
    change in ``active``."""
    m = Ds.shape[0]
    n = seq.shape[0]
    fk = np.empty(m, dtype=np.float64)
    evaluate(seq, splits, D, Ds, inv, dwell, endur, closed, fk)
    R, cnt = _laid_out(seq, splits, m)
    w = 0
    for k in range(m):
        if fk[k] > fk[w]:
            w = k
    seg = np.empty(3, dtype=np.int64)
    _double_bridge(R, cnt, w if bridge < 0 else bridge, state, active, np.empty(n, dtype=np.int64))
    if m > 1:
        route_of = np.empty(n, dtype=np.int64)
        pos_of = np.empty(n, dtype=np.int64)
        for _ in range(strength):
            for k in range(m):
                for t in range(cnt[k]):
                    route_of[R[k, t]] = k
                    pos_of[R[k, t]] = t
            if _move_out(R, cnt, w, route_of, pos_of, nbr, state, active, empty_ok, seg) < 0:
                break
    from_routes(R, cnt, seq, splits)


@KERNELS.kernel(void(I1, i8, U1), inner=True)
def _shuffle(a, count, state):
    """The first ``count`` items of ``a`` in random order (Fisher-Yates)."""
    for t in range(count - 1, 0, -1):
        j = rand_int(state, t + 1)
        a[t], a[j] = a[j], a[t]


@KERNELS.kernel(f8(F1), inner=True)
def _largest(fk):
    worst = fk[0]
    for k in range(1, fk.shape[0]):
        worst = max(worst, fk[k])
    return worst


@KERNELS.kernel(void(I1, I1, F2, F2, I2, F1, F1, F1, b1, i8, U1, B1, b1))
def ruin_recreate(seq, splits, D, Ds, nbr, inv, dwell, endur, closed, size, state, active, empty_ok):
    """A kick for iterated local search: take a point and up to ``size`` - 1 of its nearest
    neighbours out of their routes (no route is emptied unless ``empty_ok``; an empty route is a
    place to put points back too), and put them back one by one, in
    random order, where the largest route objective grows least (then the length grows least).
    Flags the moved points and their new neighbours in ``active``."""
    m = Ds.shape[0]
    n = seq.shape[0]
    R, cnt = _laid_out(seq, splits, m)
    route_of = np.empty(n, dtype=np.int64)
    pos_of = np.empty(n, dtype=np.int64)
    removed = np.empty(size, dtype=np.int64)
    nrem = 0
    c = rand_int(state, n)
    for t in range(-1, nbr.shape[1]):
        if nrem >= size:
            break
        u = c if t < 0 else nbr[c, t]
        for k in range(m):
            for p in range(cnt[k]):
                route_of[R[k, p]] = k
                pos_of[R[k, p]] = p
        k = route_of[u]
        if cnt[k] <= 1 and not empty_ok:
            continue
        _wake(active, _at(R, cnt, k, pos_of[u] - 1), _at(R, cnt, k, pos_of[u] + 1), -1, -1)
        _remove_segment(R, cnt, k, pos_of[u], 1)
        removed[nrem] = u
        nrem += 1
    _shuffle(removed, nrem, state)
    Lk = np.empty(m, dtype=np.float64)
    fk = np.empty(m, dtype=np.float64)
    for k in range(m):
        Lk[k] = route_length(R, cnt, k, D, Ds, closed)
        fk[k] = fval(Lk[k], cnt[k], k, inv, dwell, endur)
    seg = np.empty(1, dtype=np.int64)
    for t in range(nrem):
        u = removed[t]
        cur_max = _largest(fk)
        best_key = 1e300
        best_delta = 1e300
        bk = -1
        bq = -1
        for k in range(m):
            for q in range(cnt[k] + 1):
                x = _at(R, cnt, k, q - 1)
                y = _at(R, cnt, k, q)
                delta = link(x, u, k, D, Ds, closed) + link(u, y, k, D, Ds, closed) - link(x, y, k, D, Ds, closed)
                f = fval(Lk[k] + delta, cnt[k] + 1, k, inv, dwell, endur)
                key = f if f > cur_max else cur_max
                if key < best_key - EPS or (key <= best_key + EPS and delta < best_delta):
                    best_key, best_delta, bk, bq = key, delta, k, q
        seg[0] = u
        _wake(active, u, _at(R, cnt, bk, bq - 1), _at(R, cnt, bk, bq), -1)
        _insert_segment(R, cnt, bk, bq, seg, 1)
        Lk[bk] += best_delta
        fk[bk] = fval(Lk[bk], cnt[bk], bk, inv, dwell, endur)
    from_routes(R, cnt, seq, splits)



# ---------------------------------------------------------------- a walk of kicks in one kernel
# Spending a time limit, the final search makes many kicks a second: each of the kicks below works
# on the routes laid out once per call, changes a few of them and is repaired by the local search
# around the change, and only the routes it changed are copied back (or restored), instead of
# building the (m, n) layout from the giant tour and refreshing every route for each kick.
@KERNELS.kernel(f8(I2, I1, i8, i8, i8, F2, F2, F1, F1, F1, F1, b1, F1), inner=True)
def _insertion_key(R, cnt, k, q, u, D, Ds, Lk, inv, dwell, endur, closed, out):
    """Point u put at position q of route k: out[0] = the length it adds; returns route k's value."""
    x = _at(R, cnt, k, q - 1)
    y = _at(R, cnt, k, q)
    delta = link(x, u, k, D, Ds, closed) + link(u, y, k, D, Ds, closed) - link(x, y, k, D, Ds, closed)
    out[0] = delta
    return fval(Lk[k] + delta, cnt[k] + 1, k, inv, dwell, endur)


@KERNELS.kernel(void(I2, I1, F2, F1, F1, I1, I1, F2, F2, I2, F1, F1, F1, b1, i8, U1, B1, b1, B1, I1, I1, F1, f8),
                inner=True)
def _ruin_near(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, size, state, active,
               empty_ok, touched, removed, seg, scratch, focus):
    """:func:`ruin_recreate` on the laid-out routes, with each point put back at the best of the
    places next to one of its nearest neighbours still in a route, or first or last in a route
    (where the largest route value grows least, then the length), instead of at every place.
    ``focus``: the share of these kicks centred on a point of the worst route (the others on any point)."""
    m = cnt.shape[0]
    n = route_of.shape[0]
    nrem = 0
    c = rand_int(state, n)
    if focus > 0.0 and rand_float(state) < focus:
        w = 0
        for k in range(m):
            if fk[k] > fk[w]:
                w = k
        if cnt[w] > 0:
            c = R[w, rand_int(state, cnt[w])]
    for t in range(-1, nbr.shape[1]):
        if nrem >= size:
            break
        u = c if t < 0 else nbr[c, t]
        k = route_of[u]
        if cnt[k] <= 1 and not empty_ok:
            continue
        i = pos_of[u]
        _wake(active, _at(R, cnt, k, i - 1), _at(R, cnt, k, i + 1), -1, -1)
        _remove_segment(R, cnt, k, i, 1)
        _refresh(R, cnt, k, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
        route_of[u] = -1
        touched[k] = True
        removed[nrem] = u
        nrem += 1
    _shuffle(removed, nrem, state)
    for t in range(nrem):
        u = removed[t]
        cur_max = _largest(fk)
        best_key, best_delta, bk, bq = 1e300, 1e300, -1, -1  # the insertion key, its length, route, place
        for t_ in range(-1, nbr.shape[1]):
            if t_ >= 0:
                v = nbr[u, t_]
                k = route_of[v]
                if k < 0:
                    continue
                q0, q1 = pos_of[v], pos_of[v] + 1
            for kk in range(m if t_ < 0 else 1):
                if t_ < 0:  # first or last in every route (an empty one too)
                    k = kk
                    q0, q1 = 0, cnt[k]
                for q in (q0, q1):
                    f = _insertion_key(R, cnt, k, q, u, D, Ds, Lk, inv, dwell, endur, closed, scratch)
                    key = f if f > cur_max else cur_max
                    if key < best_key - EPS or (key <= best_key + EPS and scratch[0] < best_delta):
                        best_key, best_delta, bk, bq = key, scratch[0], k, q
        seg[0] = u
        _wake(active, u, _at(R, cnt, bk, bq - 1), _at(R, cnt, bk, bq), -1)
        _insert_segment(R, cnt, bk, bq, seg, 1)
        _refresh(R, cnt, bk, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
        touched[bk] = True


@KERNELS.kernel(void(I2, I1, F2, F1, F1, I1, I1, F2, F2, I2, F1, F1, F1, b1, i8, i8, U1, B1, b1, B1, I1, I1),
                inner=True)
def _perturb_worst(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, strength, bridge,
                   state, active, empty_ok, touched, tmp, seg):
    """:func:`perturb` on the laid-out routes: a local double bridge in route ``bridge`` (the
    worst route when it is negative) and ``strength`` points of the worst route moved next to a
    neighbour another vehicle visits."""
    m = cnt.shape[0]
    w = 0
    for k in range(m):
        if fk[k] > fk[w]:
            w = k
    r = w if bridge < 0 else bridge
    if _double_bridge(R, cnt, r, state, active, tmp):
        _refresh(R, cnt, r, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
        touched[r] = True
    if m == 1:
        return
    for _ in range(strength):
        b = _move_out(R, cnt, w, route_of, pos_of, nbr, state, active, empty_ok, seg)
        if b < 0:
            break
        _refresh(R, cnt, w, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
        _refresh(R, cnt, b, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
        touched[w] = True
        touched[b] = True


@KERNELS.kernel(f8(I2, I1, F1, i8, i8, F2, F2, b1), inner=True)
def _length_without(R, cnt, Lk, k, j, D, Ds, closed):
    """Route k's length (``Lk[k]``, kept by :func:`_refresh`) with its point at position j taken
    out (j < 0: none)."""
    if j < 0:
        return Lk[k]
    x = _at(R, cnt, k, j - 1)
    y = _at(R, cnt, k, j + 1)
    u = R[k, j]
    return Lk[k] + link(x, y, k, D, Ds, closed) - link(x, u, k, D, Ds, closed) - link(u, y, k, D, Ds, closed)


@KERNELS.kernel(f8(I2, I1, F1, i8, i8, i8, F2, F2, F1, F1, F1, b1, I1, I1), inner=True)
def _best_place(R, cnt, Lk, k, j, u, D, Ds, inv, dwell, endur, closed, tmp, place):
    """Route k with its point at position j taken out (j < 0: none) and point u put where the
    route is shortest (place[0]: that position in what is left); returns the route's value."""
    c = 0
    for t in range(cnt[k]):
        if t != j:
            tmp[c] = R[k, t]
            c += 1
    best = 1e300
    for q in range(c + 1):
        x = tmp[q - 1] if q > 0 else -1
        y = tmp[q] if q < c else -1
        delta = link(x, u, k, D, Ds, closed) + link(u, y, k, D, Ds, closed) - link(x, y, k, D, Ds, closed)
        if delta < best:
            best = delta
            place[0] = q
    return fval(_length_without(R, cnt, Lk, k, j, D, Ds, closed) + best, c + 1, k, inv, dwell, endur)


@KERNELS.kernel(b1(F1, I1, I1, F1, i8, f8, f8), inner=True)
def _chain_better(fk, ks, kept, vals, count, old_max, old_sum):
    """Whether routes ks[:count] at the values vals[:count] make the (largest, sum) of all smaller."""
    new_max = 0.0
    new_sum = old_sum
    for t in range(count):
        new_sum += vals[t] - fk[ks[t]]
        new_max = max(new_max, vals[t])
    for k in range(fk.shape[0]):
        if kept[k] == 0:
            new_max = max(new_max, fk[k])
    return better(new_max, new_sum, old_max, old_sum)


@KERNELS.kernel(i8(I2, I1, F1, F1, I1, F2, F2, I2, F1, F1, F1, b1, I1, I1, I1, I1, F1, I2, I1, I1, I1, f8, f8, i8, i8),
                inner=True)
def _chain_step(R, cnt, Lk, fk, route_of, D, Ds, nbr, inv, dwell, endur, closed, ks, kept, pos, at, vals, seen, tick,
                tmp, place, M, total, d, u):
    """Depth d of :func:`_try_chain`: point u, given away by route ks[d-1], goes into a route near
    it (one of its neighbours') or an empty one, which may give one of its own points to depth d + 1; returns the
    number of routes of the chain found, else 0."""
    tick[0] += 1
    stamp = tick[0]
    K = nbr.shape[1]
    for t_ in range(K + cnt.shape[0]):
        if t_ < K:
            b = route_of[nbr[u, t_]]
        else:  # then the empty routes (an idle vehicle has no point to be a neighbour)
            b = t_ - K
            if cnt[b] > 0:
                continue
        if kept[b] == 1 or seen[d - 1, b] == stamp:
            continue
        seen[d - 1, b] = stamp
        ks[d] = b
        kept[b] = 1
        vals[d] = _best_place(R, cnt, Lk, b, -1, u, D, Ds, inv, dwell, endur, closed, tmp, place)
        at[d] = place[0]
        if vals[d] < M - EPS and _chain_better(fk, ks, kept, vals, d + 1, M, total):
            return d + 1
        if d < CHAIN_MOVES:
            for j in range(cnt[b]):
                vals[d] = _best_place(R, cnt, Lk, b, j, u, D, Ds, inv, dwell, endur, closed, tmp, place)
                if vals[d] >= M - EPS:
                    continue
                at[d] = place[0]
                pos[d] = j
                found = _chain_step(R, cnt, Lk, fk, route_of, D, Ds, nbr, inv, dwell, endur, closed, ks, kept, pos,
                                    at, vals, seen, tick, tmp, place, M, total, d + 1, R[b, j])
                if found > 0:
                    return found
        kept[b] = 0
    return 0


@KERNELS.kernel(b1(I2, I1, F2, F1, F1, I1, I1, F2, F2, I2, F1, F1, F1, b1, b1, B1, B1, I1), inner=True)
def _try_chain(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, active,
               touched, tmp):
    """An ejection chain out of the worst route w: a point of w moves into route b, one of b's
    into route c, one of c's into route d (1 to CHAIN_MOVES moves, each route a point goes into
    going to its shortest order with it), such that every route it changes ends below w's value
    and the (largest, sum) of all routes falls.  The moves between two routes shift a point only
    where both routes end better; a chain also reaches the solutions where the route that takes a
    point must give another away.  Applies the first chain found and returns True, else False."""
    m = cnt.shape[0]
    w = 0
    total = 0.0
    for k in range(m):
        total += fk[k]
        if fk[k] > fk[w]:
            w = k
    M = fk[w]
    if cnt[w] < 1 or (cnt[w] == 1 and not empty_ok):
        return False
    ks = np.empty(CHAIN_MOVES + 1, dtype=np.int64)  # the routes of the chain, in order
    pos = np.empty(CHAIN_MOVES + 1, dtype=np.int64)  # the position each route gives away
    at = np.empty(CHAIN_MOVES + 1, dtype=np.int64)  # where each route but the first takes its new point
    vals = np.empty(CHAIN_MOVES + 1, dtype=np.float64)
    kept = np.zeros(m, dtype=np.int64)  # 1 for the routes in the chain
    seen = np.zeros((CHAIN_MOVES, m), dtype=np.int64)  # routes tried at each depth, by stamp
    tick = np.zeros(1, dtype=np.int64)
    place = np.empty(1, dtype=np.int64)
    ks[0] = w
    kept[w] = 1
    found = 0
    for i in range(cnt[w]):
        vals[0] = fval(_length_without(R, cnt, Lk, w, i, D, Ds, closed), cnt[w] - 1, w, inv, dwell, endur)
        if vals[0] >= M - EPS:
            continue
        pos[0] = i
        found = _chain_step(R, cnt, Lk, fk, route_of, D, Ds, nbr, inv, dwell, endur, closed, ks, kept, pos, at, vals,
                            seen, tick, tmp, place, M, total, 1, R[w, i])
        if found > 0:
            break
    if found == 0:
        return False
    moved = np.empty(CHAIN_MOVES, dtype=np.int64)
    one = np.empty(1, dtype=np.int64)
    for d in range(found - 1):
        moved[d] = R[ks[d], pos[d]]
    for d in range(found):  # each route gives its point away, then takes the one before it in the chain
        k = ks[d]
        if d < found - 1:
            _remove_segment(R, cnt, k, pos[d], 1)
        if d > 0:
            one[0] = moved[d - 1]
            _insert_segment(R, cnt, k, at[d], one, 1)
        _refresh(R, cnt, k, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
        touched[k] = True
        for t in range(cnt[k]):
            active[R[k, t]] = True
    return True


@KERNELS.kernel(f8(I1, I1, I1, I1, f8, F2, F2, I2, F1, F1, F1, b1, b1, i8, i8, i8, f8, f8, b1, b1, U1, I1))
def walk(cur_seq, cur_splits, best_seq, best_splits, best, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, kicks,
         patience, ruin_size, deviation, focus, spread, chain, state, counters):
    """Up to ``kicks`` steps of iterated local search from the walk's current solution
    (``cur_seq``/``cur_splits``): a kick (half of them ruin-and-recreate of ``ruin_size`` nearby
    points, half a double bridge with 1-3 moves out of the worst route; ``spread``: half these
    double bridges in a random route instead), local search around the
    changes (``chain``: then ejection chains out of the worst route, :func:`_try_chain`, each
    followed by the local search again, while one is found), and record-to-record acceptance: the walk moves to the result when it is within
    ``deviation`` (relative) of ``best``, the best value found so far.  A result better than
    ``best`` goes into ``best_seq``/``best_splits``.  ``counters[0]``: kicks since the last new
    best, carried from call to call; the walk stops when it reaches ``patience``.  Writes the
    walk's current solution back, sets ``counters[1]`` to the kicks made; returns ``best``."""
    m = Ds.shape[0]
    n = cur_seq.shape[0]
    R, cnt = _laid_out(cur_seq, cur_splits, m)
    Rc = R.copy()  # the walk's current solution; R holds the trial
    cntc = cnt.copy()
    pre, Lk, fk, route_of, pos_of = _route_state(R, cnt, D, Ds, inv, dwell, endur, closed)
    seg = np.empty(3, dtype=np.int64)
    tmp = np.empty(n, dtype=np.int64)
    removed = np.empty(max(ruin_size, 1), dtype=np.int64)
    scratch = np.empty(1, dtype=np.float64)
    active = np.zeros(n, dtype=np.bool_)
    touched = np.zeros(m, dtype=np.bool_)
    done = 0
    while done < kicks and counters[0] < patience:
        done += 1
        touched[:] = False
        if n > ruin_size and rand_int(state, 2) == 0:
            _ruin_near(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, ruin_size, state,
                       active, empty_ok, touched, removed, seg, scratch, focus)
        else:
            strength = 1 + rand_int(state, 3)
            bridge = -1
            if spread and m > 1 and rand_int(state, 2) == 0:
                bridge = rand_int(state, m)
            _perturb_worst(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, strength,
                           bridge, state, active, empty_ok, touched, tmp, seg)
        _descend(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, seg, tmp, active,
                 empty_ok, touched, 1000)
        while chain and _try_chain(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, empty_ok,
                                   active, touched, tmp):
            _descend(R, cnt, pre, Lk, fk, route_of, pos_of, D, Ds, nbr, inv, dwell, endur, closed, seg, tmp, active,
                     empty_ok, touched, 1000)
        active[:] = False
        val = 0.0
        for k in range(m):
            val = max(val, fk[k])
        if val < best - 1e-9:
            best = val
            from_routes(R, cnt, best_seq, best_splits)
            counters[0] = 0
        else:
            counters[0] += 1
        keep = val <= best * (1 + deviation) + 1e-9
        for k in range(m):
            if not touched[k]:
                continue
            if keep:
                for t in range(cnt[k]):
                    Rc[k, t] = R[k, t]
                cntc[k] = cnt[k]
            else:
                for t in range(cntc[k]):
                    R[k, t] = Rc[k, t]
                cnt[k] = cntc[k]
        if not keep:
            for k in range(m):
                if touched[k]:
                    _refresh(R, cnt, k, pre, Lk, fk, route_of, pos_of, D, Ds, inv, dwell, endur, closed)
    from_routes(Rc, cntc, cur_seq, cur_splits)
    counters[1] = done
    return best

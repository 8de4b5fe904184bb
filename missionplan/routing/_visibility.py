"""Compiled visibility tests for the cost matrix: which segments cross an obstacle edge.

A real coastline has thousands of edges, and the visibility graph asks about millions of
segments (every pair of corners, every point against every corner), so testing each
segment against every edge is far too slow.  The edges go into a uniform grid instead, and
each segment walks only the cells it passes through (a 2-D DDA), testing the edges filed
there and stopping at the first crossing.

The crossing test is the one :mod:`.costs` always used: a *proper* crossing (the two
segments' endpoints strictly on either side of each other), so a leg may touch a corner.
An edge belongs to one merged inflated shape ``k`` and is either an inflated edge or a raw
(un-inflated) one; a segment whose endpoint lies inside shape ``k`` (a point within the
safety margin) is tested against shape ``k``'s raw edges, and against the other shapes'
inflated edges.

Shortest paths among polygons turn only at convex corners, and only where the path is
tangent to the obstacle there (both neighbours of the corner on one side of the leg).
Legs that are not tangent at their corner ends can never be on a shortest path, so
:func:`corner_pairs` and :func:`node_corner_visibility` leave them out: the reduced
visibility graph has the same shortest paths and far fewer legs to test.
"""

from __future__ import annotations

import math

import numpy as np
from numba import boolean, float64, int16, int64, void
from numba.types import Tuple, UniTuple

from .jit import KernelSet, prepare_kernels

# Edges are filed in every cell their bounding box, grown by this share of a cell, touches:
# a segment that passes within rounding of a cell corner then still meets them.
_FILE_SLACK = 1e-6
TARGET_EDGES_PER_CELL = 2.0

# The kernels, each compiled once for its one signature (see .jit); about_s as
# benchmarks/first_run.py measures the set's compile.
KERNELS = KernelSet("visibility", about_s=5)
i8, f8, b1 = int64, float64, boolean
I1, F1, F2, B1 = int64[::1], float64[::1], float64[:, ::1], boolean[::1]
B2, H2 = boolean[:, ::1], int16[:, ::1]
# The grid's arguments, as EdgeGrid.args() gives them.
GRID = (F1, F1, F1, F1, I1, B1, f8, f8, f8, i8, i8, I1, I1)


class EdgeGrid:
    """Edges (E, 4) with their shape id and raw flag, filed in a uniform grid of square cells."""

    def __init__(self, edges: np.ndarray, shape_id: np.ndarray, raw: np.ndarray, extent: tuple[float, float, float, float]):
        prepare_kernels((KERNELS,))  # silently, when nobody prepared them (with progress) before
        edges = np.ascontiguousarray(edges, dtype=np.float64).reshape(-1, 4)
        self.edges = edges
        self.shape_id = np.ascontiguousarray(shape_id, dtype=np.int64)
        self.raw = np.ascontiguousarray(raw, dtype=np.bool_)
        x0, y0, x1, y1 = (float(v) for v in extent)
        if len(edges):
            x0, y0 = min(x0, edges[:, [0, 2]].min()), min(y0, edges[:, [1, 3]].min())
            x1, y1 = max(x1, edges[:, [0, 2]].max()), max(y1, edges[:, [1, 3]].max())
        span = max(x1 - x0, y1 - y0, 1e-9)
        pad = 1e-6 * span + 1e-9
        x0, y0, x1, y1 = x0 - pad, y0 - pad, x1 + pad, y1 + pad
        # Cells sized for a few edges each on average, but at most 1024 x 1024 of them.
        lengths = np.hypot(edges[:, 2] - edges[:, 0], edges[:, 3] - edges[:, 1]) if len(edges) else np.zeros(0)
        cell = max(span / 1024.0, math.sqrt(max(x1 - x0, 1e-9) * max(y1 - y0, 1e-9) * TARGET_EDGES_PER_CELL
                                            / max(1, len(edges))),
                   float(np.median(lengths)) if len(lengths) else 0.0)
        self.x0, self.y0, self.cell = x0, y0, cell
        self.nx = max(1, int(math.ceil((x1 - x0) / cell)))
        self.ny = max(1, int(math.ceil((y1 - y0) / cell)))
        slack = _FILE_SLACK * cell
        lo_x = np.minimum(edges[:, 0], edges[:, 2]) - slack
        hi_x = np.maximum(edges[:, 0], edges[:, 2]) + slack
        lo_y = np.minimum(edges[:, 1], edges[:, 3]) - slack
        hi_y = np.maximum(edges[:, 1], edges[:, 3]) + slack
        cx0 = np.clip(((lo_x - x0) // cell).astype(np.int64), 0, self.nx - 1)
        cx1 = np.clip(((hi_x - x0) // cell).astype(np.int64), 0, self.nx - 1)
        cy0 = np.clip(((lo_y - y0) // cell).astype(np.int64), 0, self.ny - 1)
        cy1 = np.clip(((hi_y - y0) // cell).astype(np.int64), 0, self.ny - 1)
        self.cell_start, self.cell_items = _file_edges(cx0, cx1, cy0, cy1, self.nx, self.ny)

    def args(self) -> tuple:
        """The arrays and numbers the kernels take, in their order."""
        e = self.edges
        return (e[:, 0].copy(), e[:, 1].copy(), e[:, 2].copy(), e[:, 3].copy(), self.shape_id, self.raw,
                self.x0, self.y0, self.cell, self.nx, self.ny, self.cell_start, self.cell_items)


@KERNELS.kernel(UniTuple(I1, 2)(I1, I1, I1, I1, i8, i8))
def _file_edges(cx0, cx1, cy0, cy1, nx, ny):
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for e in range(len(cx0)):
        for iy in range(cy0[e], cy1[e] + 1):
            for ix in range(cx0[e], cx1[e] + 1):
                counts[iy * nx + ix + 1] += 1
    for c in range(1, nx * ny + 1):  # loops, not np.cumsum and slices: numba compiles less
        counts[c] += counts[c - 1]
    start = counts
    items = np.empty(start[nx * ny], dtype=np.int64)
    fill = np.empty(nx * ny, dtype=np.int64)
    for c in range(nx * ny):
        fill[c] = start[c]
    for e in range(len(cx0)):
        for iy in range(cy0[e], cy1[e] + 1):
            for ix in range(cx0[e], cx1[e] + 1):
                c = iy * nx + ix
                items[fill[c]] = e
                fill[c] += 1
    return start, items


@KERNELS.kernel(f8(f8, f8, f8, f8, f8, f8), inner=True, inline="always")
def _orient(px, py, qx, qy, rx, ry):
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


@KERNELS.kernel(b1(f8, f8, f8, f8, i8, i8, *GRID), inner=True)
def segment_blocked(px, py, qx, qy, kp, kq, ex0, ey0, ex1, ey1, eshape, eraw, gx0, gy0, cell, nx, ny, cstart, citems):
    """Does segment p-q properly cross an edge it must respect?  kp, kq: the shape each end lies
    inside (-1: none)."""
    ix = min(max(int(math.floor((px - gx0) / cell)), 0), nx - 1)
    iy = min(max(int(math.floor((py - gy0) / cell)), 0), ny - 1)
    jx = min(max(int(math.floor((qx - gx0) / cell)), 0), nx - 1)
    jy = min(max(int(math.floor((qy - gy0) / cell)), 0), ny - 1)
    dx = qx - px
    dy = qy - py
    inf = np.inf
    if dx > 0:
        stepx, tmaxx, tdx = 1, ((ix + 1) * cell + gx0 - px) / dx, cell / dx
    elif dx < 0:
        stepx, tmaxx, tdx = -1, (ix * cell + gx0 - px) / dx, -cell / dx
    else:
        stepx, tmaxx, tdx = 0, inf, inf
    if dy > 0:
        stepy, tmaxy, tdy = 1, ((iy + 1) * cell + gy0 - py) / dy, cell / dy
    elif dy < 0:
        stepy, tmaxy, tdy = -1, (iy * cell + gy0 - py) / dy, -cell / dy
    else:
        stepy, tmaxy, tdy = 0, inf, inf
    steps = abs(jx - ix) + abs(jy - iy)
    for s in range(steps + 1):
        c = iy * nx + ix
        for t in range(cstart[c], cstart[c + 1]):
            e = citems[t]
            k = eshape[e]
            own = k == kp or k == kq
            if eraw[e] != own:
                continue
            ax, ay, bx, by = ex0[e], ey0[e], ex1[e], ey1[e]
            if max(ax, bx) < min(px, qx) or min(ax, bx) > max(px, qx):
                continue
            if max(ay, by) < min(py, qy) or min(ay, by) > max(py, qy):
                continue
            d1 = _orient(px, py, qx, qy, ax, ay)
            d2 = _orient(px, py, qx, qy, bx, by)
            if d1 * d2 >= 0:
                continue
            d3 = _orient(ax, ay, bx, by, px, py)
            d4 = _orient(ax, ay, bx, by, qx, qy)
            if d3 * d4 < 0:
                return True
        if s == steps:
            break
        # Step towards the end cell; an axis already at its end cell never steps again, so
        # rounding cannot walk past the end and exactly ``steps`` steps get there.
        if ix == jx:
            iy += stepy
            tmaxy += tdy
        elif iy == jy:
            ix += stepx
            tmaxx += tdx
        elif tmaxx < tmaxy:
            ix += stepx
            tmaxx += tdx
        else:
            iy += stepy
            tmaxy += tdy
    return False


@KERNELS.kernel(B2(F1, F1, I1, *GRID))
def pairs_blocked(x, y, shape, ex0, ey0, ex1, ey1, eshape, eraw, gx0, gy0, cell, nx, ny, cstart, citems):
    """(n, n) bool: the straight leg between nodes i and j is blocked (symmetric, diagonal False)."""
    n = len(x)
    out = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            if segment_blocked(x[i], y[i], x[j], y[j], shape[i], shape[j], ex0, ey0, ex1, ey1, eshape, eraw,
                               gx0, gy0, cell, nx, ny, cstart, citems):
                out[i, j] = True
                out[j, i] = True
    return out


@KERNELS.kernel(b1(f8, f8, f8, f8, f8, f8, f8, f8), inner=True, inline="always")
def _tangent(px, py, cx, cy, ax, ay, bx, by):
    """Is the line p-c tangent to the obstacle at corner c (its neighbours a, b on one side)?"""
    return _orient(px, py, cx, cy, ax, ay) * _orient(px, py, cx, cy, bx, by) >= 0.0


@KERNELS.kernel(Tuple((I1, I1, F1))(F1, F1, I1, F1, F1, F2, *GRID))
def node_corner_visibility(x, y, shape, cx, cy, arms, ex0, ey0, ex1, ey1, eshape, eraw, gx0, gy0, cell, nx, ny,
                           cstart, citems):
    """CSR lists of the corners each node sees along a leg tangent at the corner:
    (indptr (n + 1,), corner index, leg length).  A node inside an inflated shape (within the
    margin) sits in a corner's wedge itself: its legs are kept whatever their tangents."""
    n, v = len(x), len(cx)
    seen = np.zeros((n, v), dtype=np.bool_)
    for i in range(n):
        for w in range(v):
            if shape[i] < 0 and not _tangent(x[i], y[i], cx[w], cy[w], arms[w, 0], arms[w, 1], arms[w, 2], arms[w, 3]):
                continue
            if not segment_blocked(x[i], y[i], cx[w], cy[w], shape[i], -1, ex0, ey0, ex1, ey1, eshape, eraw,
                                   gx0, gy0, cell, nx, ny, cstart, citems):
                seen[i, w] = True
    indptr = np.zeros(n + 1, dtype=np.int64)  # loops, not sum(axis=1) and np.cumsum: numba compiles less
    for i in range(n):
        c = 0
        for w in range(v):
            c += seen[i, w]
        indptr[i + 1] = indptr[i] + c
    idx = np.empty(indptr[n], dtype=np.int64)
    dist = np.empty(indptr[n], dtype=np.float64)
    for i in range(n):
        t = indptr[i]
        for w in range(v):
            if seen[i, w]:
                idx[t] = w
                dist[t] = math.hypot(cx[w] - x[i], cy[w] - y[i])
                t += 1
    return indptr, idx, dist


@KERNELS.kernel(Tuple((I1, I1, F1))(F1, F1, F2, *GRID))
def corner_pairs(cx, cy, arms, ex0, ey0, ex1, ey1, eshape, eraw, gx0, gy0, cell, nx, ny, cstart, citems):
    """The legs (u, w, length), u < w, between corners that see each other along a leg tangent at both."""
    v = len(cx)
    keep = np.zeros((v, v), dtype=np.bool_)
    for u in range(v):
        for w in range(u + 1, v):
            if not _tangent(cx[w], cy[w], cx[u], cy[u], arms[u, 0], arms[u, 1], arms[u, 2], arms[u, 3]):
                continue
            if not _tangent(cx[u], cy[u], cx[w], cy[w], arms[w, 0], arms[w, 1], arms[w, 2], arms[w, 3]):
                continue
            if not segment_blocked(cx[u], cy[u], cx[w], cy[w], -1, -1, ex0, ey0, ex1, ey1, eshape, eraw,
                                   gx0, gy0, cell, nx, ny, cstart, citems):
                keep[u, w] = True
    m = 0
    for u in range(v):
        for w in range(u + 1, v):
            m += keep[u, w]
    a = np.empty(m, dtype=np.int64)
    b = np.empty(m, dtype=np.int64)
    d = np.empty(m, dtype=np.float64)
    t = 0
    for u in range(v):
        for w in range(u + 1, v):
            if keep[u, w]:
                a[t], b[t] = u, w
                d[t] = math.hypot(cx[w] - cx[u], cy[w] - cy[u])
                t += 1
    return a, b, d


@KERNELS.kernel(void(B2, F2, H2, I1, I1, F1, F2, H2))
def detour_costs(blocked, reach, pred, indptr, idx, dist, cost, last):
    """For each blocked pair i < j: the cheapest path i -> corners -> j, written both ways into
    ``cost``; ``last[i, j]`` is the corner before j, ``last[j, i]`` the first corner after i
    (found by walking ``pred``, node i's shortest-path predecessors over the corners, back from
    there: a predecessor below 0 is node i itself, or no path)."""
    n = blocked.shape[0]
    v = reach.shape[1]
    for i in range(n):
        for j in range(i + 1, n):
            if not blocked[i, j]:
                continue
            best = np.inf
            bw = -1
            for s in range(indptr[j], indptr[j + 1]):
                w = idx[s]
                c = reach[i, w] + dist[s]
                if c < best:
                    best = c
                    bw = w
            cost[i, j] = best
            cost[j, i] = best
            last[i, j] = bw
            u = bw
            for _ in range(v):
                if u < 0:
                    break
                p = pred[i, u]
                if p < 0:
                    break
                u = p
            last[j, i] = u

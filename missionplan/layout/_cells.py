"""Compiled geometry of Voronoi cells: the smallest circle enclosing each cell, and the vertices
of each cell clipped to the water.

The minimax iteration (:mod:`.minimax`) moves every point to the centre of the smallest
circle around its clipped cell, every round, for every point: shapely's
``minimum_bounding_circle`` then ``centroid`` on a thousand cells took most of a large
layout's time.  A cell has a few dozen vertices at most, so the incremental algorithm
(each vertex outside the current circle is on the new one; O(k) expected, O(k^3) at
worst for k vertices) over the cell's vertices, in their ring order, is quick.  The
smallest enclosing circle is unique, so this finds the circle GEOS finds, to rounding.

Then GEOS's Voronoi diagram and its clipping of the edge cells took most of the rounds' time;
:func:`clipped_cell_vertices` finds the same vertices without drawing a cell.
"""

from __future__ import annotations

import numpy as np
from numba import boolean, float64, int64
from numba.types import Tuple, UniTuple

from ..routing.jit import KernelSet, prepare_kernels

# A vertex this much (relative to the circle's radius, plus an absolute floor in nmi)
# outside the circle counts as on it: rounding must not make the algorithm restart.
_INSIDE_REL = 1e-12
_INSIDE_ABS = 1e-12

# Compiled once for their one signature each (see missionplan.routing.jit), on first use; without
# the GIL, for the pieces of a layout run in threads.
KERNELS = KernelSet("layout cells", about_s=4)
f8, i8 = float64, int64


@KERNELS.kernel(boolean(f8, f8, f8, f8, f8), inner=True, inline="always")
def _outside(x, y, cx, cy, r):
    dx, dy = x - cx, y - cy
    lim = r * (1.0 + _INSIDE_REL) + _INSIDE_ABS
    return dx * dx + dy * dy > lim * lim


@KERNELS.kernel(UniTuple(f8, 3)(f8, f8, f8, f8, f8, f8), inner=True)
def _circle3(ax, ay, bx, by, px, py):
    """The circle through three points; for (nearly) collinear ones the circle on the farthest pair."""
    bxa, bya = bx - ax, by - ay
    pxa, pya = px - ax, py - ay
    d = 2.0 * (bxa * pya - bya * pxa)
    b2 = bxa * bxa + bya * bya
    p2 = pxa * pxa + pya * pya
    if abs(d) <= 1e-300 or abs(d) < 1e-14 * (b2 + p2):
        best = -1.0
        cx = cy = r = 0.0
        for ux, uy, vx, vy in ((ax, ay, bx, by), (ax, ay, px, py), (bx, by, px, py)):
            dd = (ux - vx) ** 2 + (uy - vy) ** 2
            if dd > best:
                best = dd
                cx, cy, r = 0.5 * (ux + vx), 0.5 * (uy + vy), 0.5 * np.sqrt(dd)
        return cx, cy, r
    ux = (pya * b2 - bya * p2) / d
    uy = (bxa * p2 - pxa * b2) / d
    return ax + ux, ay + uy, np.sqrt(ux * ux + uy * uy)


@KERNELS.kernel(float64[:, ::1](float64[:, ::1], int64[::1], i8), nogil=True)
def _enclosing_circles(xy, index, n):
    """(n, 3) centre x, y and radius of the smallest circle around each geometry's vertices.

    ``xy`` (K, 2) and ``index`` (K,) are ``shapely.get_coordinates(geoms, return_index=True)``:
    the vertices of geometry ``index[k]``, grouped by geometry.  A geometry without vertices
    gets NaN."""
    out = np.empty((n, 3), dtype=np.float64)  # a loop, not np.full: numba compiles less
    for g in range(n):
        out[g, 0] = out[g, 1] = out[g, 2] = np.nan
    k = 0
    total = len(index)
    while k < total:
        g = index[k]
        end = k
        while end < total and index[end] == g:
            end += 1
        cx, cy, r = xy[k, 0], xy[k, 1], 0.0
        for i in range(k + 1, end):
            xi, yi = xy[i, 0], xy[i, 1]
            if not _outside(xi, yi, cx, cy, r):
                continue
            cx, cy, r = xi, yi, 0.0
            for j in range(k, i):
                xj, yj = xy[j, 0], xy[j, 1]
                if not _outside(xj, yj, cx, cy, r):
                    continue
                cx, cy = 0.5 * (xi + xj), 0.5 * (yi + yj)
                r = 0.5 * np.sqrt((xi - xj) ** 2 + (yi - yj) ** 2)
                for m in range(k, j):
                    xm, ym = xy[m, 0], xy[m, 1]
                    if _outside(xm, ym, cx, cy, r):
                        cx, cy, r = _circle3(xi, yi, xj, yj, xm, ym)
        out[g, 0], out[g, 1], out[g, 2] = cx, cy, r
        k = end
    return out


def enclosing_circles(xy: np.ndarray, index: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) centre x, y and radius of the smallest circle around each of ``n`` geometries'
    vertices, from ``shapely.get_coordinates(geoms, return_index=True)`` (NaN for a geometry
    without vertices)."""
    prepare_kernels((KERNELS,))  # compiled (once after an install) or loaded on first use, silently
    xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
    return _enclosing_circles(xy, np.ascontiguousarray(index, dtype=np.int64), int(n))


# A boundary edge that ends this close (relative to its length) to a cell's edge crosses it there.
_ON_EDGE = 1e-12
# A water vertex this much (relative, plus nmi) farther from a point than from its nearest is as near.
_TIE_REL = 1e-12
_TIE_ABS = 1e-12

# --- The vertices of Voronoi cells clipped to the water, without drawing the cells -------------
#
# The iteration needs, per point, only the vertices of its cell clipped to the water: the farthest
# water from the point is one of them, and so is the smallest circle around the clipped cell.
# Those vertices are (a) the Voronoi vertices (circumcentres of the Delaunay triangles) that lie
# in the water, each a vertex of its triangle's three cells; (b) the water's own vertices, each in
# the cell of its nearest point; (c) where the water's boundary crosses the cells' edges, found by
# walking each boundary edge from the cell of its first vertex to the cell of its last.  GEOS's
# Voronoi diagram and its clipping of every edge cell cost far more than this.


@KERNELS.kernel(f8[:, ::1](f8[:, ::1], i8[:, ::1]), nogil=True)
def _circumcentres(points, tri):
    """The circumcentre of each triangle (rows of ``tri``: point indices); NaN for a flat one."""
    cc = np.empty((len(tri), 2), dtype=np.float64)
    for t in range(len(tri)):
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        ax, ay = points[a, 0], points[a, 1]
        bx, by = points[b, 0] - ax, points[b, 1] - ay
        cx, cy = points[c, 0] - ax, points[c, 1] - ay
        d = 2.0 * (bx * cy - by * cx)
        if d == 0.0:
            cc[t, 0] = cc[t, 1] = np.nan
            continue
        b2, c2 = bx * bx + by * by, cx * cx + cy * cy
        cc[t, 0] = ax + (cy * b2 - by * c2) / d
        cc[t, 1] = ay + (bx * c2 - cx * b2) / d
    return cc


@KERNELS.kernel(Tuple((f8[:, ::1], i8[::1]))(f8[:, ::1], i8[::1]), inner=True)
def _grown(xy, cell):
    """Twice the room, the rows so far copied (in loops: numba compiles a slice assignment slowly)."""
    m = len(cell)
    xy2 = np.empty((2 * m, 2), dtype=np.float64)
    cell2 = np.empty(2 * m, dtype=np.int64)
    for i in range(m):
        xy2[i, 0], xy2[i, 1], cell2[i] = xy[i, 0], xy[i, 1], cell[i]
    return xy2, cell2


@KERNELS.kernel(i8[::1](i8[::1]), inner=True)
def _offsets(count):
    """Running sums: where each group starts when group g holds ``count[g + 1]`` (``count[0]`` is 0)."""
    out = np.empty(len(count), dtype=np.int64)
    acc = 0
    for g in range(len(count)):
        acc += count[g]
        out[g] = acc
    return out


@KERNELS.kernel(Tuple((f8[:, ::1], i8[::1], boolean))(
    f8[:, ::1], i8[:, ::1], i8[::1], i8[::1], f8[:, ::1], boolean[::1], f8[:, ::1], i8[::1], i8[::1], i8[::1], i8[::1]),
    nogil=True)
def _clipped_vertices(points, tri, start, nbr, cc, inside, ring_xy, ring_end, vertex_cell, tied_vertex, tied_cell):
    """The vertices of every point's Voronoi cell clipped to the water, grouped by point.

    ``tri``, ``cc``: Delaunay triangles and circumcentres (:func:`_circumcentres`); ``start``, ``nbr``:
    each point's Delaunay neighbours, point i's in ``nbr[start[i]:start[i + 1]]`` (scipy's
    ``vertex_neighbor_vertices``); ``inside``: which circumcentres lie in the water; ``ring_xy``: the
    water's rings one after another, without their closing vertex, ring i ending before ``ring_end[i]``; ``vertex_cell``: each ring vertex's nearest
    point; ``tied_vertex``, ``tied_cell``: ring vertices as near to other points too (a coast corner
    whose points were snapped onto the arc around it), and those points.  Returns (xy (K, 2),
    index (K,) in ascending order, True), or False when a walk along the boundary does not end
    (rounding; the caller draws the cells instead)."""
    n = len(points)
    # (c) with (b): boundary points and their cells, grown as needed
    bxy = np.empty((4 * len(ring_xy) + 16, 2), dtype=np.float64)
    bcell = np.empty(4 * len(ring_xy) + 16, dtype=np.int64)
    m = 0
    r0 = 0
    for r1 in ring_end:
        for i in range(r0, r1):
            j = i + 1 if i + 1 < r1 else r0
            px, py = ring_xy[i, 0], ring_xy[i, 1]
            dx, dy = ring_xy[j, 0] - px, ring_xy[j, 1] - py
            a, target = vertex_cell[i], vertex_cell[j]
            if m + 1 > len(bcell):
                bxy, bcell = _grown(bxy, bcell)
            bxy[m, 0], bxy[m, 1], bcell[m] = px, py, a
            m += 1
            t = 0.0
            steps = 0
            while a != target:
                # Leaving cell a: the first bisector with a neighbour the edge heads towards.  Every
                # step goes to a point farther along (dx, dy), so the walk ends within n steps.
                best_t, best_b, best_d = np.inf, -1, 0.0
                ax, ay = points[a, 0], points[a, 1]
                for k in range(start[a], start[a + 1]):
                    b = nbr[k]
                    ex, ey = points[b, 0] - ax, points[b, 1] - ay
                    d = dx * ex + dy * ey
                    if d <= 0.0:
                        continue
                    tb = ((0.5 * (ax + points[b, 0]) - px) * ex + (0.5 * (ay + points[b, 1]) - py) * ey) / d
                    if tb < best_t or (tb == best_t and d > best_d):
                        best_t, best_b, best_d = tb, b, d
                if best_b < 0 or best_t > 1.0 + _ON_EDGE:
                    break  # the edge ends in cell a
                t = min(max(t, best_t), 1.0)  # (a crossing at the edge's end counts for both cells)
                steps += 1
                if steps > n:
                    return np.empty((0, 2), dtype=np.float64), np.empty(0, dtype=np.int64), False
                if m + 2 > len(bcell):
                    bxy, bcell = _grown(bxy, bcell)
                x, y = px + t * dx, py + t * dy
                bxy[m, 0], bxy[m, 1], bcell[m] = x, y, a
                bxy[m + 1, 0], bxy[m + 1, 1], bcell[m + 1] = x, y, best_b
                m += 2
                a = best_b
        r0 = r1
    # (a) and the boundary points, grouped by cell (counting sort: triangles first, then the rings)
    count = np.zeros(n + 1, dtype=np.int64)
    for t in range(len(tri)):
        if inside[t]:
            for k in range(3):
                count[tri[t, k] + 1] += 1
    for i in range(m):
        count[bcell[i] + 1] += 1
    for i in range(len(tied_cell)):
        count[tied_cell[i] + 1] += 1
    pos = _offsets(count)
    total = pos[n]
    xy = np.empty((total, 2), dtype=np.float64)
    index = np.empty(total, dtype=np.int64)
    for t in range(len(tri)):
        if inside[t]:
            for k in range(3):
                g = tri[t, k]
                xy[pos[g], 0], xy[pos[g], 1], index[pos[g]] = cc[t, 0], cc[t, 1], g
                pos[g] += 1
    for i in range(m):
        g = bcell[i]
        xy[pos[g], 0], xy[pos[g], 1], index[pos[g]] = bxy[i, 0], bxy[i, 1], g
        pos[g] += 1
    for i in range(len(tied_cell)):
        g, v = tied_cell[i], tied_vertex[i]
        xy[pos[g], 0], xy[pos[g], 1], index[pos[g]] = ring_xy[v, 0], ring_xy[v, 1], g
        pos[g] += 1
    return xy, index, True


def water_rings(water) -> tuple[np.ndarray, np.ndarray]:
    """The rings of ``water`` (coasts and holes) one after another without their closing vertex,
    and where each ends: what :func:`clipped_cell_vertices` walks along."""
    import shapely  # here, not at the top: the install compiles this module's kernels with numba and numpy only
    rings = shapely.get_rings(shapely.get_parts(water))
    xy, ring = shapely.get_coordinates(rings, return_index=True)
    last = np.r_[ring[1:] != ring[:-1], True]  # each ring's closing vertex
    keep = ~last
    ends = np.cumsum(np.bincount(ring[keep], minlength=len(rings)))
    return np.ascontiguousarray(xy[keep]), ends.astype(np.int64)


def clipped_cell_vertices(points: np.ndarray, water, rings) -> tuple[np.ndarray, np.ndarray] | None:
    """The vertices of each point's Voronoi cell clipped to ``water`` (prepared), grouped by point:
    (xy (K, 2), index (K,)), the vertices ``shapely.get_coordinates(clipped_cells(points, water),
    return_index=True)`` gives, up to their order, repeats and rounding.  ``rings``:
    :func:`water_rings` of the water.  None when that fails (all points on one line, say): then
    only drawing the cells will do."""
    import shapely  # (see water_rings)
    from scipy.spatial import Delaunay, QhullError, cKDTree

    prepare_kernels((KERNELS,))
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    n = len(pts)
    if n < 3:
        return None
    try:
        # qhull's, not GEOS's: GEOS's triangles of a lattice with three points on a line include
        # a flat one, and next to it triangles that are not Delaunay (another point in their circle)
        tri = Delaunay(pts)
    except QhullError:
        return None
    simplices = np.ascontiguousarray(tri.simplices, dtype=np.int64)
    if len(tri.coplanar) or np.bincount(simplices.ravel(), minlength=n).min() == 0:
        return None  # a point in no triangle
    start, nbr = (np.ascontiguousarray(a, dtype=np.int64) for a in tri.vertex_neighbor_vertices)
    cc = _circumcentres(pts, simplices)
    inside = shapely.intersects_xy(water, cc[:, 0], cc[:, 1]) & np.isfinite(cc[:, 0])
    ring_xy, ring_end = rings
    tree = cKDTree(pts)
    dist, near = tree.query(ring_xy, k=2)
    reach = dist[:, 0] * (1.0 + _TIE_REL) + _TIE_ABS
    tied_vertex, tied_cell = [], []
    for v in np.flatnonzero(dist[:, 1] <= reach):  # a vertex of every cell it is nearest to
        for c in sorted(tree.query_ball_point(ring_xy[v], reach[v])):
            if c != near[v, 0]:
                tied_vertex.append(v)
                tied_cell.append(c)
    xy, index, ok = _clipped_vertices(pts, simplices, start, nbr, cc, np.ascontiguousarray(inside), ring_xy, ring_end,
                                      np.ascontiguousarray(near[:, 0], dtype=np.int64),
                                      np.array(tied_vertex, dtype=np.int64), np.array(tied_cell, dtype=np.int64))
    return (xy, index) if ok else None

"""Compiled geometry of Voronoi cells: the smallest circle enclosing each cell.

The minimax iteration (:mod:`.minimax`) moves every point to the centre of the smallest
circle around its clipped cell, every round, for every point: shapely's
``minimum_bounding_circle`` then ``centroid`` on a thousand cells took most of a large
layout's time.  A cell has a few dozen vertices at most, so the incremental algorithm
(each vertex outside the current circle is on the new one; O(k) expected, O(k^3) at
worst for k vertices) over the cell's vertices, in their ring order, is quick.  The
smallest enclosing circle is unique, so this finds the circle GEOS finds, to rounding.
"""

from __future__ import annotations

import numpy as np
from numba import boolean, float64, int64
from numba.types import UniTuple

from ..routing.jit import KernelSet, prepare_kernels

# A vertex this much (relative to the circle's radius, plus an absolute floor in nmi)
# outside the circle counts as on it: rounding must not make the algorithm restart.
_INSIDE_REL = 1e-12
_INSIDE_ABS = 1e-12

# Compiled once for their one signature each (see missionplan.routing.jit), on first use.
KERNELS = KernelSet("layout cells", about_s=1)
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


@KERNELS.kernel(float64[:, ::1](float64[:, ::1], int64[::1], i8))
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

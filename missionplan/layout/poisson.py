"""Poisson-disk sampling inside a polygon (Bridson 2007, candidates tested in batches).

Bridson's algorithm keeps an "active" list; each step takes one active sample,
draws ``k`` candidates in the annulus [d, outer*d] around it and keeps the first
candidate that lies in the domain and is at least ``d`` from every sample.  A
background grid of cell size d/sqrt(2) holds at most one sample per cell, so the
distance test only looks at the 5x5 cells around a candidate.  The k candidates
of a step are drawn and tested together with numpy.
"""

from __future__ import annotations

import math

import numpy as np
import shapely


def poisson_disk(domain, min_distance: float, rng: np.random.Generator, *, candidates: int = 30,
                 outer_factor: float = 2.0, seed_attempts: int = 64) -> np.ndarray:
    """Samples of ``domain`` (a shapely polygon or multipolygon), pairwise >= ``min_distance`` apart.

    Each connected piece of the domain gets its own seed, and once the active list
    empties further seeds are drawn uniformly from the domain (``seed_attempts`` of
    them) so that pieces Bridson's front cannot reach (behind an island, say) are
    sampled too.
    """
    d = float(min_distance)
    if domain.is_empty or d <= 0:
        return np.empty((0, 2))
    x0, y0, x1, y1 = domain.bounds
    cell = d / math.sqrt(2.0)
    nx = max(1, int(math.ceil((x1 - x0) / cell)) + 1)
    ny = max(1, int(math.ceil((y1 - y0) / cell)) + 1)
    grid = np.full((ny + 4, nx + 4), -1, dtype=np.int64)  # padded by 2 cells on each side
    pts: list[tuple[float, float]] = []
    d2 = d * d
    prepared = domain
    shapely.prepare(prepared)

    def cell_of(x: np.ndarray, y: np.ndarray):
        return ((y - y0) // cell).astype(np.int64) + 2, ((x - x0) // cell).astype(np.int64) + 2

    def fits(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        """Which candidates are >= d from every sample (vectorised over candidates)."""
        ok = np.ones(len(cx), dtype=bool)
        if not pts:
            return ok
        gy, gx = cell_of(cx, cy)
        arr = np.asarray(pts)
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                idx = grid[gy + dy, gx + dx]
                has = idx >= 0
                if not has.any():
                    continue
                q = arr[idx[has]]
                close = (q[:, 0] - cx[has]) ** 2 + (q[:, 1] - cy[has]) ** 2 < d2
                ok[np.flatnonzero(has)[close]] = False
        return ok

    def add(x: float, y: float) -> int:
        gy, gx = cell_of(np.array([x]), np.array([y]))
        grid[gy[0], gx[0]] = len(pts)
        pts.append((x, y))
        return len(pts) - 1

    def random_in_domain(n: int) -> np.ndarray:
        out = []
        total = 0
        while total < n:
            c = rng.uniform((x0, y0), (x1, y1), size=(max(16, 2 * n), 2))
            c = c[shapely.contains_xy(prepared, c[:, 0], c[:, 1])]
            out.append(c)
            total += len(c)
        return np.concatenate(out)[:n]

    pieces = list(getattr(domain, "geoms", [domain]))
    seeds = []
    for piece in pieces:
        if piece.area <= 0:
            continue
        s = random_in_domain_piece(piece, rng)
        if s is not None:
            seeds.append(s)
    active: list[int] = []

    def grow(sx: float, sy: float) -> None:
        if not fits(np.array([sx]), np.array([sy]))[0]:
            return
        active.append(add(sx, sy))
        while active:
            j = int(rng.integers(len(active)))
            px, py = pts[active[j]]
            rad = np.sqrt(rng.uniform(d2, (outer_factor * d) ** 2, size=candidates))  # area-uniform in the annulus
            ang = rng.uniform(0.0, 2 * math.pi, size=candidates)
            cx = px + rad * np.cos(ang)
            cy = py + rad * np.sin(ang)
            inside = shapely.contains_xy(prepared, cx, cy)
            ok = np.flatnonzero(inside)
            if len(ok):
                ok = ok[fits(cx[ok], cy[ok])]
            if len(ok):
                active.append(add(float(cx[ok[0]]), float(cy[ok[0]])))
            else:
                active[j] = active[-1]
                active.pop()

    for sx, sy in seeds:
        grow(sx, sy)
    for sx, sy in random_in_domain(seed_attempts):
        grow(float(sx), float(sy))
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def random_in_domain_piece(piece, rng: np.random.Generator):
    x0, y0, x1, y1 = piece.bounds
    for _ in range(200):
        c = rng.uniform((x0, y0), (x1, y1), size=(64, 2))
        inside = shapely.contains_xy(piece, c[:, 0], c[:, 1])
        if inside.any():
            x, y = c[np.flatnonzero(inside)[0]]
            return float(x), float(y)
    p = piece.representative_point()
    return p.x, p.y


def stratified_poisson_disk(domain, min_distance: float, rng: np.random.Generator, *, grid_factor: float = 2.3,
                            candidates: int = 30) -> np.ndarray:
    """Poisson-disk dart throwing stratified on a background grid (the paper's sampler).

    The bounding box is cut into square cells of area ``grid_factor * d**2`` (side
    d*sqrt(grid_factor), fitted to the box); the cells are visited in random order
    and each gets at most one sample: the first of ``candidates`` uniform darts in
    the cell that lies in the domain and at least ``d`` from every sample so far.
    With grid_factor >= 1 a cell is at least d wide, so only the 3 x 3 neighbouring
    cells can hold a sample that close.  This reading of Table 2's "grid factor" reproduces the paper's
    Figure 1 split: 169 samples on 100 x 100 nmi at r = 5, then about 120 added by
    the Voronoi filling.
    """
    d = float(min_distance)
    if domain.is_empty or d <= 0:
        return np.empty((0, 2))
    x0, y0, x1, y1 = domain.bounds
    side = d * math.sqrt(grid_factor)
    nx = max(1, int((x1 - x0) // side))
    ny = max(1, int((y1 - y0) // side))
    cw, ch = (x1 - x0) / nx, (y1 - y0) / ny
    shapely.prepare(domain)
    cells = shapely.box(x0 + cw * np.arange(nx)[None, :], y0 + ch * np.arange(ny)[:, None],
                        x0 + cw * (np.arange(nx)[None, :] + 1), y0 + ch * (np.arange(ny)[:, None] + 1))
    touching = shapely.intersects(domain, cells)
    reach = max(1, int(math.ceil(d / min(cw, ch))))  # 1 unless grid_factor < 1
    grid = np.full((ny + 2 * reach, nx + 2 * reach), -1, dtype=np.int64)
    pts: list[tuple[float, float]] = []
    d2 = d * d
    order = np.argwhere(touching)
    order = order[rng.permutation(len(order))]
    for iy, ix in order:
        cx = x0 + (ix + rng.random(candidates)) * cw
        cy = y0 + (iy + rng.random(candidates)) * ch
        ok = shapely.contains_xy(domain, cx, cy)
        if not ok.any():
            continue
        cx, cy = cx[ok], cy[ok]
        near = grid[iy:iy + 2 * reach + 1, ix:ix + 2 * reach + 1].ravel()
        near = near[near >= 0]
        if len(near):
            q = np.asarray(pts)[near]
            far = ((cx[:, None] - q[None, :, 0]) ** 2 + (cy[:, None] - q[None, :, 1]) ** 2 >= d2).all(axis=1)
            cx, cy = cx[far], cy[far]
        if len(cx):
            grid[iy + reach, ix + reach] = len(pts)
            pts.append((float(cx[0]), float(cy[0])))
    return np.asarray(pts, dtype=float).reshape(-1, 2)

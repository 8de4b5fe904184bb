"""Coverage, proven rather than assumed.

Every point of a value class's open water must lie within the detection radius of
a detection point of that class.  Two independent checks:

* dense samples: a square grid of ``grid_nmi`` (at most 0.25 nmi) over the class's
  water plus points every ``grid_nmi / 2`` along every boundary ring (the coast,
  each obstacle, the seams with the other class) and every boundary vertex; the
  fraction covered is what :class:`CoverageReport.fraction` reports;
* exact geometry: the class's water minus the union of polygons *inscribed* in the
  detection discs (so each polygon lies inside its disc).  If nothing of positive
  area is left, the discs cover the water; a sample grid can miss a sliver between
  its nodes, this cannot.

``verified`` is true when both agree that everything is covered.  Water no vehicle can
search (``left_out``, see :mod:`missionplan.reach`) is left out of that claim: its samples
still count in ``fraction`` (as uncovered, unless a disc reaches them), and its area is
reported as ``left_out_nmi2``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
import shapely
from scipy.spatial import cKDTree

from ..errors import UserInputError
from ..frozen import FrozenMap

# Polygons inscribed in the discs have 4*DISC_QUAD_SEGS vertices; their edges lie at
# r*cos(pi/(4*DISC_QUAD_SEGS)) = r*(1 - 7.5e-5) from the centre.  Layouts are built
# for DESIGN_RADIUS_FACTOR * r, inside that, so the exact check can succeed.
DISC_QUAD_SEGS = 64
DESIGN_RADIUS_FACTOR = 0.9995
# Leftover area below this (nmi^2, relative to the water's area) is floating-point noise.
RESIDUAL_TOLERANCE = 1e-9


@dataclass(frozen=True)
class CoverageReport:
    fraction: float  # covered samples / all samples, over every value class
    verified: bool  # samples all covered and the exact disc-union check leaves nothing
    samples: int
    per_class: Mapping[str, float] = field(default_factory=FrozenMap)
    uncovered_area: float = 0.0  # nmi^2 left by the exact check (0 when verified)
    left_out_nmi2: float = 0.0  # water no vehicle can search, left out of the claim

    def __post_init__(self) -> None:
        object.__setattr__(self, "per_class", FrozenMap(self.per_class))

    def __str__(self) -> str:
        parts = ", ".join(f"{k} {100 * v:.2f}%" for k, v in sorted(self.per_class.items()))
        state = "verified complete" if self.verified else f"{self.uncovered_area:.3g} nmi^2 uncovered"
        if self.left_out_nmi2 > 0:
            state += f" except {self.left_out_nmi2:.3g} nmi^2 no vehicle can search (left out)"
        return f"coverage {100 * self.fraction:.2f}% of {self.samples} samples ({parts}); {state}"


def boundary_samples(geom, spacing: float) -> np.ndarray:
    """Points along every ring of ``geom`` at most ``spacing`` apart, vertices included."""
    rings = []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        rings.append(poly.exterior)
        rings.extend(poly.interiors)
    out = []
    for ring in rings:
        xy = np.asarray(ring.coords)
        a, b = xy[:-1], xy[1:]
        seg = np.hypot(*(b - a).T)
        n = np.maximum(1, np.ceil(seg / spacing).astype(int))
        for p, q, k in zip(a, b, n):
            t = np.arange(k)[:, None] / k
            out.append(p + t * (q - p))
    if not out:
        return np.empty((0, 2))
    return np.concatenate(out)


def grid_samples(geom, spacing: float, *, offset: float = 0.5) -> np.ndarray:
    """Nodes of a square grid of ``spacing`` that lie inside ``geom`` (boundary included)."""
    x0, y0, x1, y1 = geom.bounds
    xs = np.arange(x0 + offset * spacing, x1, spacing)
    ys = np.arange(y0 + offset * spacing, y1, spacing)
    if len(xs) == 0 or len(ys) == 0:
        return np.empty((0, 2))
    gx, gy = np.meshgrid(xs, ys)
    gx, gy = gx.ravel(), gy.ravel()
    shapely.prepare(geom)
    keep = shapely.intersects_xy(geom, gx, gy)
    return np.column_stack([gx[keep], gy[keep]])


def coverage_samples(geom, spacing: float) -> np.ndarray:
    return np.concatenate([grid_samples(geom, spacing), boundary_samples(geom, spacing / 2.0)])


# A sample this close to left-out water counts as in it: boundary samples of a pocket's coast lie
# on its edge, where a point-in-polygon test goes either way.
LEFT_OUT_EDGE_NMI = 1e-9


def in_left_out(left_out, samples: np.ndarray) -> np.ndarray:
    """Which samples lie in (or on the edge of) water left out of the coverage claim."""
    if left_out is None or left_out.is_empty or len(samples) == 0:
        return np.zeros(len(samples), dtype=bool)
    return shapely.dwithin(left_out, shapely.points(samples), LEFT_OUT_EDGE_NMI)


def covered_mask(samples: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
    if len(samples) == 0:
        return np.ones(0, dtype=bool)
    if len(points) == 0:
        return np.zeros(len(samples), dtype=bool)
    bound = radius * (1.0 + 1e-12)
    # distance_upper_bound lets the tree stop early; farther samples come back as inf
    dist, _ = cKDTree(points).query(samples, k=1, distance_upper_bound=bound * (1.0 + 1e-9))
    return dist <= bound


def unique_points(points: np.ndarray) -> np.ndarray:
    """The points without repeats (Voronoi cells of coincident points are undefined)."""
    # np.unique(axis=0, return_index=True) does the same, four times slower: a stable sort of
    # the rounded points, the first of each run of equal ones, back in the points' order.
    r = np.round(points, 9)
    order = np.lexsort((r[:, 1], r[:, 0]))
    s = r[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (s[1:] != s[:-1]).any(axis=1)
    return points[np.sort(order[first])]


def voronoi_cells(points: np.ndarray, water) -> np.ndarray:
    """Each point's Voronoi cell, in point order, over a box around the water (unclipped: the
    diagram's own frame at least that box).  ``points`` must be distinct."""
    x0, y0, x1, y1 = water.bounds
    pad = 1.0 + 0.1 * max(x1 - x0, y1 - y0)  # the cells need only tile the water's box
    env = shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad)
    return shapely.get_parts(shapely.voronoi_polygons(shapely.multipoints(points), extend_to=env, ordered=True))


def clipped_cells(points: np.ndarray, water, grow: float = 0.0, cells: np.ndarray | None = None) -> np.ndarray:
    """Each point's Voronoi cell (grown by ``grow``) clipped to the water, in point order.
    ``points`` must be distinct; ``cells``: their :func:`voronoi_cells`, when already drawn."""
    cells = voronoi_cells(points, water) if cells is None else cells.copy()
    # Points in a straight line (snapped onto one coast) can leave a degenerate cell
    bad = ~shapely.is_valid(cells)
    if bad.any():
        cells[bad] = shapely.make_valid(cells[bad])
    if grow > 0:
        cells = shapely.buffer(cells, grow, quad_segs=1, join_style="mitre")
    shapely.prepare(water)
    # Cells wholly in the water (most of them) need no clipping
    edge = ~shapely.contains_properly(water, cells)
    cells[edge] = shapely.intersection(cells[edge], water)
    return cells


def cell_radii(points: np.ndarray, cells) -> np.ndarray:
    """Distance from each point to the farthest vertex of its clipped cell (0 for an empty cell)."""
    xy, idx = shapely.get_coordinates(cells, return_index=True)
    return vertex_radii(points, xy, idx)


def vertex_radii(points: np.ndarray, xy: np.ndarray, index: np.ndarray) -> np.ndarray:
    """:func:`cell_radii` from the cells' vertices ``xy`` and their cell ``index``
    (``shapely.get_coordinates(cells, return_index=True)``)."""
    rad = np.zeros(len(points))
    if len(xy):
        np.maximum.at(rad, index, np.hypot(*(xy - points[index]).T))
    return rad


# Below this many points the discs' union is cheap enough to take whole.
VORONOI_MIN_POINTS = 32
# Voronoi cells are grown by this much (nmi) before clipping, so that rounding leaves no gap between them.
CELL_GROW_NMI = 1e-7


def uncovered_geometry(geom, points: np.ndarray, radius: float):
    """``geom`` minus the union of polygons inscribed in the discs (empty if covered).

    Taken in two steps, to spare the union of thousands of 256-gons on a real coast: a point's
    Voronoi cell (clipped to ``geom``) whose vertices all lie within the inscribed polygon's inner
    radius of the point is inside that polygon, whatever the Voronoi computation got wrong (the
    disc is convex); the water outside those certified cells (:func:`uncertified_water`) is then
    differenced with the discs that reach it.  The result is the difference with the union of
    every disc.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) == 0:
        return geom
    pts = unique_points(points)
    if len(pts) < VORONOI_MIN_POINTS:
        discs = shapely.buffer(shapely.points(pts), radius, quad_segs=DISC_QUAD_SEGS)
        return shapely.difference(geom, shapely.union_all(discs))
    rest = uncertified_water(geom, pts, radius)
    parts = [g for g in shapely.get_parts(rest) if g.geom_type in ("Polygon", "MultiPolygon") and not g.is_empty]
    if not parts:
        return shapely.Polygon()
    # Only the discs that reach what is left are drawn; the tree files each disc by its exact
    # bounding box (a disc's vertices are its centre plus the same offsets wherever it is).
    tree = shapely.STRtree(disc_boxes(pts, radius))
    out = []
    for part in parts:
        near = tree.query(part)
        discs = shapely.buffer(shapely.points(pts[near]), radius, quad_segs=DISC_QUAD_SEGS)
        left = shapely.difference(part, shapely.union_all(discs)) if len(near) else part
        if not left.is_empty:
            out.append(left)
    return shapely.union_all(out) if out else shapely.Polygon()


# The cells' areas must add up to their box's to this (relative): they tile it.
TILE_TOLERANCE = 1e-9


def uncertified_water(geom, pts: np.ndarray, radius: float):
    """The part of ``geom`` in no certified cell: no cell whose part of ``geom`` lies within the
    inner radius of the polygon inscribed in its point's disc.  ``pts`` distinct.

    The cells of one Voronoi diagram share their vertices, so they tile the diagram's box without
    a gap; then the water outside the certified cells is the water in the others, a union of the
    few uncertified cells instead of the many certified ones.  A cell is certified whole when
    all of it lies within that radius, else by its part in the water.  A diagram that fails the
    check (an invalid cell, areas that do not add up to the box's) is taken the long way: the
    water minus the union of the certified cells, each grown a little so that rounding leaves no
    gap between them.
    """
    lim = radius * np.cos(np.pi / (4 * DISC_QUAD_SEGS)) * (1.0 - 1e-12)
    cells = voronoi_cells(pts, geom)
    x0, y0, x1, y1 = shapely.total_bounds(cells)
    box = (x1 - x0) * (y1 - y0)
    if shapely.is_valid(cells).all() and abs(shapely.area(cells).sum() - box) <= TILE_TOLERANCE * box:
        fits = cell_radii(pts, cells) <= lim
        shapely.prepare(geom)
        edge = ~fits & ~shapely.contains_properly(geom, cells)
        cells[edge] = shapely.intersection(cells[edge], geom)
        fits[edge] = cell_radii(pts[edge], cells[edge]) <= lim
        return shapely.union_all(cells[~fits])
    cells = clipped_cells(pts, geom, grow=CELL_GROW_NMI, cells=cells)
    certified = (cell_radii(pts, cells) <= lim) & shapely.is_valid(cells) & ~shapely.is_empty(cells)
    return shapely.difference(geom, shapely.union_all(cells[certified])) if certified.any() else geom


def disc_boxes(points: np.ndarray, radius: float) -> np.ndarray:
    """The bounding boxes of the discs ``uncovered_geometry`` draws around ``points``, without
    drawing them: GEOS places a buffered point's vertices at the centre plus ``radius`` times the
    cosine and sine of fixed angles, so every disc's box is the centre plus the box of one disc
    drawn at the origin."""
    lo_x, lo_y, hi_x, hi_y = shapely.bounds(shapely.buffer(shapely.Point(0.0, 0.0), radius, quad_segs=DISC_QUAD_SEGS))
    x, y = points[:, 0], points[:, 1]
    return shapely.box(x + lo_x, y + lo_y, x + hi_x, y + hi_y)


def significant_pieces(residual, water_area: float) -> list:
    tol = RESIDUAL_TOLERANCE * max(1.0, water_area)
    return [g for g in getattr(residual, "geoms", [residual]) if not g.is_empty and g.area > tol]


def check_coverage(regions, points, value_class, radius, *, grid_nmi: float = 0.25,
                   exact: bool = True, left_out: dict | None = None) -> CoverageReport:
    """Checks that every value class's water is covered by the points that serve it.

    ``regions`` is a :class:`missionplan.regions.ValueRegions`; ``points`` (n, 2),
    ``value_class`` (n,) of "high"/"low"/"all", ``radius`` (n,) per point.  ``left_out``
    (value class -> geometry): water no vehicle can search, outside the claim of ``verified``.
    """
    left_out = {vc: g for vc, g in (left_out or {}).items() if g is not None and not g.is_empty}
    if not 0 < grid_nmi <= 0.25:
        raise UserInputError(f"the coverage grid must be in (0, 0.25] nmi, got {grid_nmi!r}", key="grid_nmi")
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    classes = np.asarray(value_class, dtype=object)
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(points),))
    served = sorted(set(classes.tolist())) or ["all"]
    per_class: dict[str, float] = {}
    total = covered = missed_claim = 0
    residual_area = left_area = 0.0
    for vc in served:
        water = regions.water_of(vc)
        if water.is_empty:
            continue
        sel = classes == vc
        r = float(radius[sel].min()) if sel.any() else 0.0
        samples = coverage_samples(water, grid_nmi)
        ok = covered_mask(samples, points[sel], r)
        per_class[vc] = float(ok.mean()) if len(ok) else 1.0
        total += len(ok)
        covered += int(ok.sum())
        claim = water
        if vc in left_out:
            out = in_left_out(left_out[vc], samples)
            missed_claim += int((~ok & ~out).sum())
            claim = shapely.difference(water, left_out[vc])
            left_area += float(left_out[vc].area)
        else:
            missed_claim += int((~ok).sum())
        if exact:
            pieces = significant_pieces(uncovered_geometry(claim, points[sel], r), water.area)
            residual_area += sum(p.area for p in pieces)
    # Water of a value class that no point serves counts as uncovered.
    for vc in ("high", "low"):
        if "all" in served or vc in per_class:
            continue
        water = regions.water_of(vc)
        if not water.is_empty and water.area > 1e-9:
            n = len(coverage_samples(water, grid_nmi))
            per_class[vc] = 0.0
            total += n
            missed_claim += n
            residual_area += water.area
    fraction = covered / total if total else 1.0
    verified = missed_claim == 0 and (not exact or residual_area == 0.0)
    return CoverageReport(fraction, verified, total, per_class, residual_area, left_area)

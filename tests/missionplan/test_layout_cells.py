"""The compiled geometry of the minimax iteration (layout._cells): the smallest enclosing circles,
checked against GEOS's minimum bounding circle; the clipped cells' vertices, checked against the
cells GEOS draws and clips; and the lattice size the iteration is tried on."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from missionplan.layout import structured
from missionplan.layout._cells import clipped_cell_vertices, enclosing_circles, water_rings
from missionplan.layout.coverage import clipped_cells, unique_points, vertex_radii


def geos_circles(geoms) -> np.ndarray:
    """(n, 3) centre and radius as shapely computes them (what the iteration used before)."""
    centre = shapely.get_coordinates(shapely.centroid(shapely.minimum_bounding_circle(geoms)))
    return np.column_stack([centre, shapely.minimum_bounding_radius(geoms)])


def compiled_circles(geoms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xy, index = shapely.get_coordinates(geoms, return_index=True)
    return enclosing_circles(xy, index, len(geoms)), xy, index


@pytest.fixture(scope="module")
def coast_cells():
    """Voronoi cells of 900 random points clipped to water with an island and a reef on the coast."""
    area = shapely.Polygon([(0, 0), (60, 0), (60, 40), (0, 40)])
    water = area.difference(shapely.Polygon([(14, 9), (27, 14), (21, 27)]))
    water = water.difference(shapely.Polygon([(35, 0), (41, 0), (44, 11), (38, 9)]))
    rng = np.random.default_rng(11)
    pts = rng.uniform((0, 0), (60, 40), size=(1400, 2))
    pts = unique_points(pts[shapely.intersects_xy(water, pts[:, 0], pts[:, 1])])[:900]
    return clipped_cells(pts, water)


def test_cells_of_a_coast_get_geos_circles(coast_cells):
    got, xy, index = compiled_circles(coast_cells)
    ref = geos_circles(coast_cells)
    assert len(got) == len(coast_cells) > 800
    assert np.abs(got[:, :2] - ref[:, :2]).max() < 1e-9
    assert np.abs(got[:, 2] - ref[:, 2]).max() < 1e-9
    # every vertex inside its circle, and the radius no larger than half the widest vertex pair
    d = np.hypot(*(xy - got[index, :2]).T)
    assert np.all(d <= got[index, 2] * (1 + 1e-9) + 1e-12)
    edge_cells = shapely.get_num_geometries(coast_cells) > 1
    assert edge_cells.any()  # cells the island cuts in two are among them


@pytest.mark.parametrize("geom", [
    shapely.Point(3.0, -2.0),
    shapely.LineString([(0, 0), (4, 3)]),
    shapely.LineString([(2, 0), (0, 0), (5, 0), (1, 0), (3, 0)]),  # collinear, extremes not first
    shapely.Polygon([(math.cos(t), math.sin(t)) for t in np.linspace(0, 2 * math.pi, 13)[:-1]]),  # co-circular
    shapely.Polygon([(0, 0), (10, 0), (10, 1), (0, 1)]),  # long and thin
    shapely.Polygon([(0, 0), (4, 0), (2, 0.01)]),  # obtuse: the long side is the diameter
    shapely.MultiPolygon([shapely.box(0, 0, 1, 1), shapely.box(5, 5, 6, 7)]),
    shapely.box(0, 0, 8, 8).difference(shapely.box(2, 2, 6, 6)),  # a ring with a hole
])
def test_degenerate_and_split_geometries(geom):
    got, _, _ = compiled_circles(np.array([geom]))
    ref = geos_circles(np.array([geom]))
    assert np.allclose(got, ref, atol=1e-9, rtol=0)


def test_a_geometry_without_vertices_gets_nan_and_the_others_keep_their_place():
    geoms = np.array([shapely.box(0, 0, 2, 2), shapely.Polygon(), shapely.Point(7, 7)])
    got, _, _ = compiled_circles(geoms)
    assert np.allclose(got[0], [1, 1, math.sqrt(2)]) and np.all(np.isnan(got[1]))
    assert np.allclose(got[2], [7, 7, 0])


def test_large_lattices_are_not_handed_to_the_minimax_iteration(monkeypatch):
    """Counted: with the limit lowered below a piece's lattice, the iteration is never started;
    at the default limit it is."""
    piece = shapely.Polygon([(0, 0), (30, 0), (30, 20), (0, 20)]).difference(shapely.Polygon([(8, 6), (16, 9), (11, 15)]))
    from missionplan.layout.common import ClassDomain

    domain = ClassDomain("all", 3.0, piece, piece.buffer(-0.25))
    sizes = []
    real = structured.tighten

    def counting(points, *a, **k):
        sizes.append(len(points))
        return real(points, *a, **k)

    monkeypatch.setattr(structured, "tighten", counting)
    structured.structured_piece_layout(piece, domain, 1.0, 0.25)
    tried = list(sizes)  # the clipped lattices handed to the iteration
    assert tried and max(tried) <= structured.MINIMAX_MAX_POINTS
    sizes.clear()
    monkeypatch.setattr(structured, "MINIMAX_MAX_POINTS", min(tried) - 1)
    best = structured.structured_piece_layout(piece, domain, 1.0, 0.25)
    assert sizes == [] and "minimax" not in best.family


def _bay():
    area = shapely.Polygon([(0, 0), (60, 0), (60, 40), (0, 40)])
    water = area.difference(shapely.Polygon([(14, 9), (27, 14), (21, 27)]))
    water = water.difference(shapely.Polygon([(35, 0), (41, 0), (44, 11), (38, 9)]))
    return water.difference(shapely.Point(47, 28).buffer(2.5))  # a round island: many short edges


def _point_sets():
    water = _bay()
    rng = np.random.default_rng(5)
    scattered = unique_points(rng.uniform((-4, -4), (64, 44), size=(700, 2)))  # some on land, some cells empty
    grid = np.stack(np.meshgrid(np.arange(0, 61, 2.0), np.arange(0, 41, 2.0)), -1).reshape(-1, 2)  # co-circular, on the coast
    # staggered rows, as the layout's lattices: three points on a line along every diagonal
    rows = [np.column_stack([np.arange(0.5 + 1.75 * (j % 2), 60, 3.5), np.full(17, 1.0 + 3.0 * j)[:len(
        np.arange(0.5 + 1.75 * (j % 2), 60, 3.5))]]) for j in range(13)]
    staggered = np.vstack(rows)
    inner = water.buffer(-0.3)
    shapely.prepare(inner)
    ring = shapely.get_coordinates(shapely.segmentize(inner.exterior, 1.7))[:-1]  # on one straight coast: collinear
    snapped = unique_points(np.vstack([ring, rng.uniform((3, 3), (57, 37), size=(200, 2))]))
    return water, {"scattered": scattered, "grid": grid, "staggered": staggered, "snapped": snapped}


@pytest.mark.parametrize("name", ["scattered", "grid", "staggered", "snapped"])
def test_clipped_cell_vertices_are_those_of_the_cells_geos_clips(name):
    water, sets = _point_sets()
    pts = sets[name]
    shapely.prepare(water)
    got = clipped_cell_vertices(pts, water, water_rings(water))
    assert got is not None
    xy, index = got
    cells = clipped_cells(pts, water)
    gxy, gindex = shapely.get_coordinates(cells, return_index=True)
    n = len(pts)
    assert np.all(np.diff(index) >= 0)  # grouped by point
    empty = np.bincount(index, minlength=n) == 0
    wet = shapely.area(cells) > 0  # (a cell on land touching the water in one point may go either way)
    assert not (empty & wet).any()
    # the same farthest vertex and the same smallest circle, cell by cell
    assert np.abs(vertex_radii(pts, xy, index) - vertex_radii(pts, gxy, gindex))[wet].max() < 1e-9
    ours, theirs = enclosing_circles(xy, index, n), enclosing_circles(gxy, gindex, n)
    assert np.abs(ours[wet] - theirs[wet]).max() < 1e-9
    if name == "scattered":
        assert empty.any() and (shapely.get_num_geometries(cells) > 1).any()  # cells on land, cells cut in two


def test_points_on_one_line_leave_the_cells_to_geos():
    water = shapely.box(0, 0, 10, 10)
    pts = np.column_stack([np.linspace(1, 9, 5), np.full(5, 5.0)])
    assert clipped_cell_vertices(pts, water, water_rings(water)) is None

"""The exact coverage test, taken Voronoi cell by cell, against the plain difference of the water
with the union of every disc."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from missionplan.layout import coverage
from missionplan.layout.coverage import DISC_QUAD_SEGS, uncovered_geometry


def plain(water, pts, r):
    return shapely.difference(water, shapely.union_all(shapely.buffer(shapely.points(pts), r, quad_segs=DISC_QUAD_SEGS)))


@pytest.mark.parametrize("long_way", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_cell_by_cell_equals_the_union_of_discs(seed, long_way, monkeypatch):
    if long_way:  # the diagram refused: the water minus the union of the certified cells
        monkeypatch.setattr(coverage, "TILE_TOLERANCE", -1.0)
    rng = np.random.default_rng(seed)
    water = shapely.box(0, 0, 30, 30).difference(shapely.Point(12, 14).buffer(4)).difference(shapely.box(20, 3, 22, 25))
    r = rng.uniform(0.8, 1.6)
    # a lattice with holes punched in it (some points removed), plus a few stray points and repeats
    dx, dy = math.sqrt(3) * r * 0.99, 1.5 * r * 0.99
    rows = [np.column_stack([np.arange(-1 + (dx / 2 if j % 2 else 0), 31, dx), np.full(40, y)[:len(
        np.arange(-1 + (dx / 2 if j % 2 else 0), 31, dx))]]) for j, y in enumerate(np.arange(-1, 31, dy))]
    pts = np.vstack(rows)
    pts = pts[rng.uniform(size=len(pts)) > 0.08]
    pts = np.vstack([pts, rng.uniform(0, 30, (10, 2)), pts[:3]])
    a, b = uncovered_geometry(water, pts, r), plain(water, pts, r)
    assert b.area > 0.1
    assert shapely.symmetric_difference(a, b).area <= 1e-9 * water.area


def test_a_covered_water_leaves_nothing():
    water = shapely.box(0, 0, 10, 10)
    r = 1.0
    dx, dy = math.sqrt(3) * r * 0.98, 1.5 * r * 0.98
    pts = np.vstack([np.column_stack([np.arange(-1 + (dx / 2 if j % 2 else 0), 12, dx),
                                      np.full(len(np.arange(-1 + (dx / 2 if j % 2 else 0), 12, dx)), y)])
                     for j, y in enumerate(np.arange(-1, 12, dy))])
    assert uncovered_geometry(water, pts, r).area == 0.0 == plain(water, pts, r).area


def test_points_on_one_line():
    # GEOS's cells of collinear points are strips across the water
    water = shapely.box(0, 0, 60, 3)
    r = 1.6
    pts = np.column_stack([np.arange(0.5, 60, 1.5), np.full(40, 1.5)])
    assert len(pts) >= coverage.VORONOI_MIN_POINTS
    a, b = uncovered_geometry(water, pts, r), plain(water, pts, r)
    assert b.area > 1.0
    assert shapely.symmetric_difference(a, b).area <= 1e-9 * water.area

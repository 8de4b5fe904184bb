"""The coverage check against geometry built by hand (not by a layout method)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from missionplan.layout import CoverageReport, check_coverage
from missionplan.layout.coverage import boundary_samples, grid_samples
from missionplan.regions import ValueRegions


def regions_of(high, low=None) -> ValueRegions:
    return ValueRegions((), 0.5, high, low if low is not None else Polygon())


def square_lattice(x0, y0, x1, y1, step):
    xs = np.arange(x0, x1 + step, step)
    ys = np.arange(y0, y1 + step, step)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def test_a_square_lattice_that_covers_is_verified():
    # Points step apart cover a square when step * sqrt(2) / 2 < r (the cell centres are farthest).
    water = shapely.box(0, 0, 40, 30)
    r = 5.0
    pts = square_lattice(0, 0, 40, 30, 0.99 * r * math.sqrt(2))
    rep = check_coverage(regions_of(water), pts, ["high"] * len(pts), r)
    assert isinstance(rep, CoverageReport)
    assert rep.verified and rep.fraction == 1.0
    assert rep.per_class == {"high": 1.0}


def test_a_lattice_slightly_too_sparse_is_caught():
    water = shapely.box(0, 0, 40, 30)
    r = 5.0
    pts = square_lattice(0, 0, 40, 30, 1.05 * r * math.sqrt(2))
    rep = check_coverage(regions_of(water), pts, ["high"] * len(pts), r)
    assert not rep.verified
    # The uncovered share, estimated independently with random points.
    rng = np.random.default_rng(7)
    probe = rng.uniform((0, 0), (40, 30), size=(200_000, 2))
    d = np.min(np.hypot(*(probe[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)), axis=1)
    expected = float((d <= r).mean())
    assert 0.9 < rep.fraction < 1.0
    assert abs(rep.fraction - expected) < 0.01


def test_a_hole_between_grid_nodes_is_found_by_the_exact_test():
    # Four discs around (0.25, 0.25), each 0.72*sqrt(2) = 1.018 away: a hole of radius about
    # 0.018 there, far from every node of the 0.25-nmi grid (nodes at 0.175, 0.425, ...).
    water = shapely.box(-0.2, -0.2, 0.7, 0.7)
    c = np.array([0.25, 0.25])
    pts = c + 0.72 * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])
    rep = check_coverage(regions_of(water), pts, ["all"] * 4, 1.0)
    assert rep.fraction == 1.0  # the samples all look covered ...
    assert not rep.verified  # ... but the disc union leaves the hole
    # The hole's area, estimated independently by random points around it.
    probe = c + np.random.default_rng(3).uniform(-0.05, 0.05, size=(400_000, 2))
    far = np.min(np.hypot(*(probe[:, None, :] - pts[None, :, :]).transpose(2, 0, 1)), axis=1) > 1.0
    assert rep.uncovered_area == pytest.approx(far.mean() * 0.1**2, rel=0.05)


def test_water_of_a_class_without_points_counts_as_uncovered():
    high = shapely.box(0, 0, 10, 10)
    low = shapely.box(10, 0, 20, 10)
    pts = square_lattice(0, 0, 10, 10, 3.0)
    rep = check_coverage(regions_of(high, low), pts, ["high"] * len(pts), 3.0)
    assert rep.per_class["high"] == 1.0
    assert rep.per_class["low"] == 0.0
    assert not rep.verified
    assert 0.4 < rep.fraction < 0.6


def test_points_of_one_class_do_not_cover_the_other():
    high = shapely.box(0, 0, 10, 10)
    low = shapely.box(10, 0, 20, 10)
    # step 2, radius 1.5 > 2 * sqrt(2) / 2: each lattice covers its own box and reaches
    # 1.5 nmi (15 %) into the other
    pts = np.concatenate([square_lattice(0, 0, 10, 10, 2.0), square_lattice(10, 0, 20, 10, 2.0)])
    good = ["high"] * (len(pts) // 2) + ["low"] * (len(pts) // 2)
    assert check_coverage(regions_of(high, low), pts, good, 1.5).verified
    swapped = ["low"] * (len(pts) // 2) + ["high"] * (len(pts) // 2)
    rep = check_coverage(regions_of(high, low), pts, swapped, 1.5)
    assert rep.per_class["high"] < 0.25 and rep.per_class["low"] < 0.25


def test_boundary_samples_follow_every_ring():
    water = shapely.box(0, 0, 10, 10).difference(shapely.box(4, 4, 6, 6))
    s = boundary_samples(water, 0.1)
    dist = shapely.distance(water.boundary, shapely.points(s))
    assert np.all(dist < 1e-9)
    # Consecutive samples along a 40 + 8 nmi boundary, at most 0.1 apart: at least 480 of them.
    assert len(s) >= 480
    # Every point of the boundary is within 0.05 of a sample.
    probe = shapely.line_interpolate_point(water.exterior, np.linspace(0, 40, 4001))
    pxy = shapely.get_coordinates(probe)
    nearest = np.min(np.hypot(*(pxy[:, None, :] - s[None, :, :]).transpose(2, 0, 1)), axis=1)
    assert nearest.max() <= 0.05 + 1e-9


def test_grid_samples_lie_in_the_water():
    water = shapely.Point(0, 0).buffer(5.0)
    g = grid_samples(water, 0.25)
    assert np.all(np.hypot(g[:, 0], g[:, 1]) <= 5.0 + 1e-9)
    assert abs(len(g) * 0.25**2 - water.area) < 0.02 * water.area


def test_grid_coarser_than_a_quarter_mile_is_refused():
    from missionplan.errors import UserInputError

    with pytest.raises(UserInputError, match="grid_nmi"):
        check_coverage(regions_of(shapely.box(0, 0, 1, 1)), np.zeros((1, 2)), ["all"], 1.0, grid_nmi=0.5)

"""The minimax Lloyd iteration (layout.minimax) and the fewest-points targets it serves:
coverage re-checked without Voronoi cells (a finer grid, boundary points, a disc union
drawn with many more segments), points in the placement water, one input one result."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy.spatial import cKDTree

from missionplan import load_scenario
from missionplan.layout import make_layout
from missionplan.layout.minimax import cell_radii, clipped_cells, compact, tighten

ROOT = Path(__file__).resolve().parents[2]


def farthest_water_distance(water, pts: np.ndarray, step: float) -> float:
    """Largest distance from a water probe (grid of ``step`` plus boundary points every
    step / 4) to its nearest point: brute force, no Voronoi geometry."""
    x0, y0, x1, y1 = water.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1 + step, step), np.arange(y0, y1 + step, step))
    probes = np.column_stack([gx.ravel(), gy.ravel()])
    probes = probes[shapely.intersects_xy(water, probes[:, 0], probes[:, 1])]
    edge = shapely.segmentize(water.boundary, step / 4.0)
    probes = np.concatenate([probes, shapely.get_coordinates(edge)])
    return float(cKDTree(pts).query(probes, k=1)[0].max())


def uncovered_area(water, pts: np.ndarray, r: float) -> float:
    discs = shapely.union_all(shapely.buffer(shapely.points(pts), r, quad_segs=256))
    return shapely.difference(water, discs).area


@pytest.fixture(scope="module")
def bay():
    """50 x 36 nmi with an oblique island and a reef on the coast: edges no lattice fits."""
    area = shapely.Polygon([(0, 0), (50, 0), (50, 36), (0, 36)])
    island = shapely.Polygon([(14, 9), (27, 14), (21, 27)])
    reef = shapely.Polygon([(35, 0), (41, 0), (44, 11), (38, 9)])
    water = area.difference(island).difference(reef)
    return water, water.buffer(-0.25)


def hex_lattice(water, r: float, phase=(0.0, 0.0)) -> np.ndarray:
    """The hexagonal covering lattice (rows 1.5 r apart, sqrt(3) r along) clipped to the water."""
    x0, y0, x1, y1 = water.bounds
    a, s = math.sqrt(3.0) * r, 1.5 * r
    rows = []
    for i, y in enumerate(np.arange(y0 + phase[1], y1 + s, s)):
        xs = np.arange(x0 + phase[0] + 0.5 * a * (i % 2), x1 + a, a)
        rows.append(np.column_stack([xs, np.full(len(xs), y)]))
    pts = np.concatenate(rows)
    return pts[shapely.intersects_xy(water, pts[:, 0], pts[:, 1])]


def test_cell_radius_is_the_farthest_water_from_each_point(bay):
    water, _ = bay
    rng = np.random.default_rng(7)
    pts = rng.uniform([0, 0], [50, 36], size=(60, 2))
    pts = pts[shapely.intersects_xy(water, pts[:, 0], pts[:, 1])]
    worst = cell_radii(pts, clipped_cells(pts, water)).max()
    probe = farthest_water_distance(water, pts, 0.05)
    # The probes see the true farthest point up to their spacing, never beyond it
    assert probe <= worst + 1e-9
    assert worst - probe < 0.05


def test_tighten_closes_the_gaps_of_a_clipped_lattice(bay):
    water, place = bay
    r = 3.0
    start = hex_lattice(water, r * 0.9, phase=(1.3, 0.7))
    assert farthest_water_distance(water, start, 0.1) > 1.5 * r  # clipping left wide gaps at the edges
    pts = tighten(start, water, place, r)
    assert pts is not None and len(pts) <= len(start)
    assert shapely.distance(place, shapely.points(pts)).max() < 1e-9  # snapped onto its edge at most
    assert farthest_water_distance(water, pts, 0.1) <= r + 1e-9
    assert uncovered_area(water, pts, r * (1 + 1e-4)) < 1e-9
    again = tighten(start, water, place, r)
    np.testing.assert_array_equal(pts, again)


def test_compact_drops_points_and_keeps_the_water_covered(bay):
    water, place = bay
    r = 3.0
    start = tighten(hex_lattice(water, r * 0.8), water, place, r)  # denser than needed
    assert start is not None
    fewer = compact(start, water, place, r, max_removals=6)
    assert len(fewer) < len(start)
    assert shapely.distance(place, shapely.points(fewer)).max() < 1e-9
    assert farthest_water_distance(water, fewer, 0.1) <= r + 1e-9


def test_tighten_gives_up_when_too_few_points(bay):
    water, place = bay
    # 20 discs of radius 3 hold 20 * 2.6 * 9 = 468 nmi^2 at best, less than the water's 1500
    start = hex_lattice(water, 6.0)[:20]
    assert tighten(start, water, place, 3.0) is None


@pytest.mark.parametrize("path, most", [
    ("examples/paper/irregular-r5.toml", 222),  # issue 3, target 2
    ("examples/paper/circular-r5.toml", 55),
    ("examples/paper/rectangular-r5.toml", 102),
])
def test_fewest_points_targets_with_coverage_rechecked(path, most):
    scenario = load_scenario(ROOT / path)
    lay = make_layout(scenario, seed=1)
    assert len(lay) <= most
    assert lay.coverage.verified and lay.coverage.fraction == 1.0
    r = float(lay.radius.min())
    water = scenario.water
    assert farthest_water_distance(water, lay.points, 0.2) <= r
    assert uncovered_area(water, lay.points, r) < 1e-6
    inner = water.buffer(-scenario.planner.safety_margin_nmi)
    assert shapely.distance(inner, shapely.points(lay.points)).max() < 1e-6


def test_two_class_example_does_not_get_more_points():
    # 203 before the minimax stage: the limit, not a number this code produced
    scenario = load_scenario(ROOT / "examples/irregular.toml")
    lay = make_layout(scenario, seed=1)
    assert len(lay) <= 203 and lay.coverage.verified
    again = make_layout(scenario, seed=2)  # the default layout draws nothing at random
    np.testing.assert_array_equal(lay.points, again.points)
    for vc in ("high", "low"):
        idx = lay.indices_of(vc)
        water = lay.regions.water_of(vc)
        assert farthest_water_distance(water, lay.points[idx], 0.25) <= float(lay.radius[idx].min())

"""Layouts: coverage re-checked independently (shapely disc unions, random probes), points
in open water, seeds, the value classes and their radii, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

import missionplan.layout.paper as paper_module
from missionplan import CoverageError, ScenarioError, load_scenario, scenario_from_dict
from missionplan.layout import Layout, make_layout
from missionplan.layout.poisson import poisson_disk, stratified_poisson_disk

ROOT = Path(__file__).resolve().parents[2]
METHODS = ("default", "paper", "baseline")


def two_class_scenario(**planner) -> object:
    """60 x 40 nmi with an island and a reef, hotspots that make high and low water."""
    data = {
        "name": "two_class",
        "seed": 3,
        "origin": {"lat": 20.0, "lon": 115.0},
        "area": {"polygon": [[0, 0], [60, 0], [60, 40], [0, 40]]},
        "obstacles": [
            {"name": "island", "polygon": [[20, 12], [32, 10], [30, 24], [22, 22]]},
            {"name": "reef", "polygon": [[45, 0], [50, 0], [52, 9], [47, 8]]},
        ],
        "value_map": {"cell_size": 1.0, "generator": {"kind": "gaussian", "background": 0.1, "hotspots": [
            {"center": [10.0, 30.0], "sigma": 10.0, "weight": 1.0},
            {"center": [50.0, 15.0], "sigma": 8.0, "weight": 0.8},
        ]}},
        "subregions": {"nx": 3, "ny": 2},
        "vehicle_classes": [
            {"name": "fine", "count": 2, "detection_radius_nmi": 3.0, "serves": "high"},
            {"name": "wide", "count": 1, "detection_radius_nmi": 4.5, "serves": "low"},
        ],
        "start": {"position": [0.0, 0.0]},
        "planner": planner,
    }
    return scenario_from_dict(data, "two_class.toml")


@pytest.fixture(scope="module")
def scenario():
    return two_class_scenario()


@pytest.fixture(scope="module")
def layouts(scenario):
    return {m: make_layout(scenario, m) for m in METHODS}


def independent_uncovered_area(water, pts, r) -> float:
    """Water minus the union of 512-gons inscribed in the discs (so inside them: a sound test).

    Their edges lie at r * cos(pi / 512) = r * (1 - 1.9e-5) from the centres."""
    if len(pts) == 0:
        return water.area
    discs = shapely.buffer(shapely.points(pts), r, quad_segs=128)
    return shapely.difference(water, shapely.union_all(discs)).area


@pytest.mark.parametrize("method", METHODS)
def test_every_class_water_is_covered_by_its_own_points(layouts, method):
    lay = layouts[method]
    assert lay.coverage.verified and lay.coverage.fraction == 1.0
    for vc in ("high", "low"):
        idx = lay.indices_of(vc)
        water = lay.regions.water_of(vc)
        assert len(idx) > 0
        r = float(lay.radius[idx][0])
        assert independent_uncovered_area(water, lay.points[idx], r) <= 1e-9 * water.area
        # Random probes on a different sample set than the checker's grid.
        rng = np.random.default_rng(99)
        x0, y0, x1, y1 = water.bounds
        probe = rng.uniform((x0, y0), (x1, y1), size=(60_000, 2))
        probe = probe[shapely.contains_xy(water, probe[:, 0], probe[:, 1])]
        d, _ = cKDTree(lay.points[idx]).query(probe)
        assert d.max() <= r


@pytest.mark.parametrize("method", METHODS)
def test_points_lie_in_open_water_of_their_class(scenario, layouts, method):
    lay = layouts[method]
    pts = np.asarray(lay.points)
    water = scenario.water
    assert np.all(shapely.covers(water.buffer(1e-7), shapely.points(pts)))
    for obs in scenario.obstacles:
        assert not np.any(shapely.contains_xy(obs.polygon, pts[:, 0], pts[:, 1]))
    # Points keep the safety margin off the coast and the obstacles.
    margin = scenario.planner.safety_margin_nmi
    land = scenario.area.polygon.exterior.union(shapely.union_all([o.polygon for o in scenario.obstacles]))
    assert shapely.distance(land, shapely.points(pts)).min() >= margin - 1e-6
    for vc in ("high", "low"):
        idx = lay.indices_of(vc)
        assert np.all(shapely.covers(lay.regions.water_of(vc).buffer(1e-7), shapely.points(pts[idx])))


def test_radius_and_class_come_from_the_serving_vehicle_class(layouts):
    for lay in layouts.values():
        assert isinstance(lay, Layout)
        assert set(lay.value_class) == {"high", "low"}
        radius = np.asarray(lay.radius)
        assert np.all(radius[lay.indices_of("high")] == 3.0)
        assert np.all(radius[lay.indices_of("low")] == 4.5)
        assert len(lay.value_class) == len(lay.points) == len(radius)
        with pytest.raises(ValueError):
            lay.points[0, 0] = 1.0  # read-only


@pytest.mark.parametrize("method", METHODS)
def test_one_seed_one_layout(scenario, layouts, method):
    again = make_layout(scenario, method)
    assert np.array_equal(again.points, layouts[method].points)
    assert again.value_class == layouts[method].value_class


def test_the_default_on_threads_is_the_default_on_one(scenario, layouts, monkeypatch):
    """The pieces of a class's water are laid out in threads, one per core: same points, same order."""
    import missionplan.layout.structured as structured

    monkeypatch.setattr(structured.os, "cpu_count", lambda: 1)
    serial = make_layout(scenario, "default")
    assert any(len(st["pieces"]) > 1 for st in layouts["default"].stats.values())  # threads were used
    assert np.array_equal(serial.points, layouts["default"].points)
    assert serial.value_class == layouts["default"].value_class


@pytest.mark.parametrize("method", ("paper", "baseline"))
def test_another_seed_another_random_layout(scenario, layouts, method):
    other = make_layout(scenario, method, seed=11)
    assert other.coverage.verified
    assert len(other.points) != len(layouts[method].points) or not np.allclose(other.points, layouts[method].points)


def test_structured_default_needs_fewer_points_than_the_paper_and_the_baseline(layouts):
    assert len(layouts["default"]) < 0.85 * len(layouts["paper"])
    assert len(layouts["paper"]) < len(layouts["baseline"])


def _row_spacing(lay) -> float:
    """Median distance between the layout's row lines, found from the points alone."""
    ang = math.radians(lay.stats["all"]["pieces"][0]["angle_deg"])
    across = np.sort(np.asarray(lay.points) @ np.array([-math.sin(ang), math.cos(ang)]))
    breaks = np.flatnonzero(np.diff(across) > 1.0)
    lines = [c.mean() for c in np.split(across, breaks + 1)]
    return float(np.median(np.diff(lines)))


def test_lower_spacing_means_wider_rows_and_more_points():
    sc = load_scenario(ROOT / "examples" / "paper" / "rectangular-r5.toml")
    fewest = make_layout(sc, "default", spacing=1.0)
    wide = make_layout(sc, "default", spacing=0.3)
    assert wide.coverage.verified and fewest.coverage.verified
    assert len(wide) > len(fewest)
    r = 5.0
    # spacing 1 is the hexagonal row spacing 1.5 r; spacing 0.3 aims at r (2 - 0.15)
    assert _row_spacing(fewest) == pytest.approx(1.5 * r, rel=0.08)
    assert 1.6 * r < _row_spacing(wide) <= 2 * r


def test_poisson_samplers_keep_the_minimum_distance():
    domain = shapely.box(0, 0, 50, 40).difference(shapely.Point(25, 20).buffer(8))
    for pts in (poisson_disk(domain, 4.0, np.random.default_rng(1)),
                stratified_poisson_disk(domain, 4.0, np.random.default_rng(1), grid_factor=2.3)):
        assert len(pts) > 40
        assert pdist(pts).min() >= 4.0 - 1e-9
        assert np.all(shapely.contains_xy(domain, pts[:, 0], pts[:, 1]))


def test_paper_figure1_split_is_reproduced():
    # The paper: 100 x 100 nmi at r = 5, 169 Poisson points, then 120 added by Voronoi filling.
    sq = {
        "name": "square100", "origin": {"lat": 20.0, "lon": 115.0},
        "area": {"polygon": [[0, 0], [100, 0], [100, 100], [0, 100]]},
        "vehicle_classes": [{"name": "uuv", "count": 1, "detection_radius_nmi": 5.0}],
        "start": {"position": [0.0, 0.0]}, "planner": {"safety_margin_nmi": 0.0},
    }
    lay = make_layout(scenario_from_dict(sq), "paper", seed=2)
    st = lay.stats["all"]
    assert abs(st["poisson"] - 169) <= 8
    assert abs(st["voronoi_added"] - 120) <= 25
    assert lay.coverage.verified


def test_value_class_without_a_serving_vehicle_class_is_a_scenario_error():
    # The scenario itself may refuse such a fleet already; the layout refuses it in any case.
    base = two_class_scenario()
    with pytest.raises(ScenarioError, match="low-value water"):
        make_layout(base.with_fleet([base.vehicle_classes[0]]))


def test_bad_method_seed_or_spacing_are_user_errors(scenario):
    with pytest.raises(ScenarioError):
        make_layout(scenario, "hexagons")
    with pytest.raises(ScenarioError):
        make_layout(scenario, spacing=1.5)
    with pytest.raises(ScenarioError):
        make_layout(scenario, seed=-1)


def test_incomplete_coverage_raises_unless_accepted(monkeypatch):
    # Cut the paper's method short: one Voronoi round and no final repair.
    monkeypatch.setattr(paper_module, "ensure_covered", lambda pts, *a, **k: (pts, 0))
    strict = two_class_scenario(voronoi_fill_max_iterations=1)
    with pytest.raises(CoverageError, match="does not cover"):
        make_layout(strict, "paper")
    lenient = two_class_scenario(voronoi_fill_max_iterations=1, min_coverage=0.5)
    lay = make_layout(lenient, "paper")
    assert 0.5 <= lay.coverage.fraction < 1.0 and not lay.coverage.verified


def test_a_ring_covers_its_annulus_at_any_rotation():
    from missionplan.layout.structured import ring_for_annulus

    rng = np.random.default_rng(8)
    for lo, hi, r in ((10.0, 17.0, 5.0), (22.0, 30.0, 5.0), (3.0, 9.0, 7.0)):
        n, rho = ring_for_annulus(lo, hi, r)
        t = rng.uniform(0, 2 * np.pi, 20000)
        d = np.sqrt(rng.uniform(lo * lo, hi * hi, 20000))
        probe = np.column_stack([d * np.cos(t), d * np.sin(t)])
        phase = rng.uniform(0, 2 * np.pi)
        ang = phase + 2 * np.pi * np.arange(n) / n
        ring = rho * np.column_stack([np.cos(ang), np.sin(ang)])
        assert cKDTree(ring).query(probe)[0].max() <= r + 1e-9
        # one point fewer, spread evenly, leaves a gap somewhere in the annulus
        ang = phase + 2 * np.pi * np.arange(n - 1) / (n - 1)
        fewer = rho * np.column_stack([np.cos(ang), np.sin(ang)])
        best = min(cKDTree(rho2 * fewer / rho).query(probe)[0].max() for rho2 in np.linspace(lo, hi, 41))
        assert best > r


def test_row_spacing_formula_covers_the_staggered_lattice():
    from missionplan.layout.structured import row_geometry

    r = 5.0
    for width, rows in ((60.0, 8), (60.0, 7), (90.0, 12), (120.0, 16)):
        e, s, a = row_geometry(width, r, rows)
        assert 2 * e + (rows - 1) * s == pytest.approx(width)
        # a staggered lattice on those rows over a long strip, probed at random
        ys = e + s * np.arange(rows)
        pts = np.concatenate([np.column_stack([np.arange(-2, 40) * a + 0.5 * a * (i % 2), np.full(42, y)])
                              for i, y in enumerate(ys)])
        probe = np.random.default_rng(rows).uniform((20, 0), (60, width), size=(40000, 2))
        assert cKDTree(pts).query(probe)[0].max() <= r + 1e-9
        # and 3 % wider along the rows it no longer covers
        wider = pts * np.array([1.03, 1.0])
        assert cKDTree(wider).query(probe)[0].max() > r

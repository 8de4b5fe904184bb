"""High/low value sub-regions against a brute-force computation with matplotlib's point-in-polygon.

The reference here never calls shapely for membership: cell centres are tested against the area
and obstacle rings with matplotlib.path, boxes are cut with plain numpy comparisons, and the means
are plain numpy means.  Ties go to high.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely
from matplotlib.path import Path as MplPath

from missionplan import GeoPoint, Obstacle, Scenario, ScenarioError, SeaArea, ValueMap, VehicleClass, classify_regions, load_scenario

ROOT = Path(__file__).resolve().parents[2]
TWO_CLASSES = (VehicleClass("fine", 2, 5.0, serves="high"), VehicleClass("wide", 2, 7.0, serves="low"))


def brute_force(scenario: Scenario):
    """{(ix, iy): mean} over boxes that hold water cell centres, and the global mean over water."""
    vm = scenario.value_map
    rows, cols = vm.values.shape
    cx = vm.x0 + (np.arange(cols) + 0.5) * vm.cell_size
    cy = vm.y0 + (np.arange(rows) + 0.5) * vm.cell_size
    gx, gy = np.meshgrid(cx, cy)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    inside = MplPath(np.asarray(scenario.area.polygon.exterior.coords)).contains_points(pts)
    for obs in scenario.obstacles:
        inside &= ~MplPath(np.asarray(obs.polygon.exterior.coords)).contains_points(pts)
    vals = vm.values.ravel()
    global_mean = vals[inside].mean()
    ring = np.asarray(scenario.area.polygon.exterior.coords)
    x0, y0 = ring.min(axis=0)
    x1, y1 = ring.max(axis=0)
    nx, ny = scenario.subregions
    means = {}
    for iy in range(ny):
        for ix in range(nx):
            bx0, bx1 = x0 + (x1 - x0) * ix / nx, x0 + (x1 - x0) * (ix + 1) / nx
            by0, by1 = y0 + (y1 - y0) * iy / ny, y0 + (y1 - y0) * (iy + 1) / ny
            in_box = (pts[:, 0] >= bx0) & (pts[:, 1] >= by0)
            in_box &= (pts[:, 0] < bx1) if ix < nx - 1 else (pts[:, 0] <= bx1)
            in_box &= (pts[:, 1] < by1) if iy < ny - 1 else (pts[:, 1] <= by1)
            m = inside & in_box
            if m.any():
                means[(ix, iy)] = vals[m].mean()
    return means, global_mean


def check_against_brute_force(scenario: Scenario) -> None:
    regions = classify_regions(scenario)
    means, global_mean = brute_force(scenario)
    assert regions.global_mean == pytest.approx(global_mean, abs=1e-12)
    by_index = {(c.ix, c.iy): c for c in regions.cells}
    assert set(means) <= set(by_index)  # every box with water cells is a sub-region
    for key, mean in means.items():
        cell = by_index[key]
        assert cell.mean_value == pytest.approx(mean, abs=1e-12)
        expected = "high" if mean >= global_mean - 1e-12 else "low"
        assert cell.value_class == expected, (key, mean, global_mean)
    for key, cell in by_index.items():
        if key not in means:  # too small to hold a cell centre: classified by the value at a point of it
            p = cell.water.representative_point()
            assert cell.mean_value == scenario.value_map.sample(p.x, p.y)
    # The two classes tile the open water without overlap.
    water = scenario.water
    assert regions.high.union(regions.low).symmetric_difference(water).area < 1e-6 * water.area
    assert regions.high.intersection(regions.low).area < 1e-9 * water.area
    high_area = sum(c.water.area for c in regions.cells if c.value_class == "high")
    assert regions.high.area == pytest.approx(high_area, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("name", ["irregular", "circular", "rectangular"])
def test_examples_against_brute_force(name):
    check_against_brute_force(load_scenario(ROOT / "examples" / f"{name}.toml"))


def random_scenario(seed: int) -> Scenario:
    """A star-shaped sea area with a few triangular islands and a random value map on an offset grid."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 40))
    angles = (np.arange(n) + rng.uniform(0, 0.9, n)) * 2 * np.pi / n  # gaps < pi: the centre stays inside
    radii = rng.uniform(30, 80, n)
    centre = rng.uniform(-20, 20, 2)
    ring = centre + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
    area = SeaArea.from_vertices(ring.tolist())
    obstacles = []
    for i in range(int(rng.integers(0, 4))):
        c = centre + rng.uniform(-15, 15, 2)
        tri = c + rng.uniform(-8, 8, (3, 2))
        try:
            obs = Obstacle.from_vertices(f"island{i}", tri.tolist())
        except ScenarioError:  # a degenerate triangle: leave it out
            continue
        # Keep islands that lie in the area and off the start (the scenario would refuse the others).
        if area.polygon.contains(obs.polygon) and not obs.polygon.buffer(1.0).contains(shapely.Point(centre)):
            obstacles.append(obs)
    cell = float(rng.choice([0.7, 1.0, 1.3, 2.0]))
    bx0, by0, bx1, by1 = area.polygon.bounds
    ox, oy = bx0 - rng.uniform(0, 3), by0 - rng.uniform(0, 3)  # the grid need not start at the area's corner
    cols = int(np.ceil((bx1 - ox) / cell)) + 1
    rows = int(np.ceil((by1 - oy) / cell)) + 1
    values = rng.uniform(0, 1, (rows, cols)) ** rng.uniform(0.5, 3)
    return Scenario(
        name=f"random{seed}",
        origin=GeoPoint(10.0, 20.0),
        area=area,
        obstacles=tuple(obstacles),
        value_map=ValueMap(values, cell, ox, oy),
        vehicle_classes=TWO_CLASSES,
        starts=tuple(centre),
        subregions=(int(rng.integers(1, 8)), int(rng.integers(1, 8))),
    )


@pytest.mark.parametrize("seed", range(25))
def test_random_scenarios_against_brute_force(seed):
    check_against_brute_force(random_scenario(seed))


def _strip(values: list[float], cell: float = 0.5) -> Scenario:
    """A 4 x 1 nmi strip cut into four 1 x 1 boxes; each box holds 2 x 2 cells of its given value."""
    row = np.repeat(values, 2)
    return Scenario(
        name="strip",
        origin=GeoPoint(0.0, 0.0),
        area=SeaArea.from_vertices([(0, 0), (4, 0), (4, 1), (0, 1)]),
        obstacles=(),
        value_map=ValueMap(np.vstack([row, row]), cell, 0.0, 0.0),
        vehicle_classes=TWO_CLASSES,
        starts=(0.5, 0.5),
        subregions=(4, 1),
    )


@pytest.mark.parametrize("values", [[0.25, 0.75, 0.5, 0.5], [0.1, 0.3, 0.2, 0.2], [0.7, 0.1, 0.4, 0.4]])
def test_ties_go_to_high(values):
    regions = classify_regions(_strip(values))
    classes = {c.ix: c.value_class for c in regions.cells}
    mean = sum(values) / 4
    for ix, v in enumerate(values):
        assert classes[ix] == ("high" if v >= mean - 1e-12 else "low"), (ix, v, mean)
    assert classes[2] == classes[3] == "high"  # boxes 2 and 3 hold exactly the mean


def test_uniform_map_is_all_high():
    regions = classify_regions(_strip([0.4, 0.4, 0.4, 0.4]))
    assert {c.value_class for c in regions.cells} == {"high"}
    assert regions.low.is_empty and regions.high.area == pytest.approx(4.0)

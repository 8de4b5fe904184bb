"""The cost matrix built a block at a time: the same costs and legs whatever the block size
(test_routing_costs.py checks small blocks against an independent visibility graph too), and
little memory beyond the (n, n) costs it returns."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from missionplan.routing import costs
from missionplan.routing.costs import build_cost_matrix, distances
from missionplan.scenario import load_scenario
from test_routing_costs import water_points as shared_water_points

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def irregular():
    return load_scenario(ROOT / "examples" / "irregular.toml")


def water_points(water, n, seed):
    return shared_water_points(water, n, np.random.default_rng(seed))


def test_distances_in_blocks_equal_the_whole_table(monkeypatch):
    xy = np.random.default_rng(2).uniform(-80, 80, size=(257, 2))
    whole = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    monkeypatch.setattr(costs, "BLOCK_PAIRS", 1000)  # 3 rows a block, the last one short
    got = distances(xy)
    assert np.array_equal(got, whole)  # bit for bit: the same operations in the same order
    assert np.allclose(got, cdist(xy, xy), rtol=1e-15, atol=1e-12)


def build(irregular, pts, **kw):
    return build_cost_matrix(pts, [o.polygon for o in irregular.obstacles], area=irregular.area.polygon,
                             margin_nmi=irregular.planner.safety_margin_nmi, **kw)


def test_small_blocks_give_the_same_matrix_and_legs(irregular, monkeypatch):
    pts = water_points(irregular.water, 160, seed=4)
    one = build(irregular, pts)
    pen_one = build(irregular, pts, mode="penalty", alpha=5.0)
    monkeypatch.setattr(costs, "BLOCK_PAIRS", 501)  # Dijkstra 2 nodes a block, distances 3 rows
    many = build(irregular, pts)
    pen_many = build(irregular, pts, mode="penalty", alpha=5.0)
    assert np.array_equal(one.cost, many.cost) and np.array_equal(one.straight, many.straight)
    blocked = np.argwhere(~one.straight)
    assert len(blocked) > 1000  # the islands and the coast block many legs
    for i, j in blocked[::37]:
        assert np.array_equal(one.leg(i, j), many.leg(i, j))
    assert np.array_equal(pen_one.cost, pen_many.cost) and np.array_equal(pen_one.length, pen_many.length)
    d = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=2))  # by hand, not the code under test
    assert np.array_equal(pen_one.length, d) and np.array_equal(pen_one.straight, one.straight)
    assert np.array_equal(pen_one.cost, np.where(one.straight, d, 5.0 * d))


def test_tables_beside_the_costs_are_small(irregular):
    pts = water_points(irregular.water, 300, seed=6)
    cm = build(irregular, pts)
    v = len(cm.corners)
    assert cm.length is cm.cost  # one (n, n) float table in visibility mode
    assert cm.cost.dtype == np.float64 and cm.straight.dtype == np.bool_
    assert cm._last_corner.dtype == np.int16 and cm._pred.dtype == np.int16  # fewer than 32 767 corners
    assert cm._pred.shape == (len(pts), v)  # corners only, not (n, v + n)


def test_the_build_allocates_little_besides_its_result(irregular, monkeypatch):
    """Counted with tracemalloc (numpy reports its allocations to it): building for n nodes peaks
    near the tables it returns (8 + 2 bytes a pair) and the node-corner tables; the distances
    broadcast as (n, n, 2) differences took 35 bytes a pair."""
    monkeypatch.setattr(costs, "BLOCK_PAIRS", 20_000)
    n = 900
    pts = water_points(irregular.water, n, seed=9)
    build(irregular, pts[:30])  # imports and compiled kernels loaded outside the count
    tracemalloc.start()
    try:
        cm = build(irregular, pts)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    v = len(cm.corners)
    assert peak < 10 * n * n + 12 * n * v + 2**22, peak / (n * n)  # the broadcast build: 35 bytes a pair

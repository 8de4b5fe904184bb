"""Travel costs among obstacles, checked against shapely and hand geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.sparse.csgraph import shortest_path

from missionplan.errors import UserInputError
from missionplan.routing.costs import build_cost_matrix, prepare_obstacles
from missionplan.scenario import load_scenario

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def water_points(water, n, rng):
    x0, y0, x1, y1 = water.bounds
    out = np.empty((0, 2))
    while len(out) < n:
        p = rng.uniform((x0, y0), (x1, y1), size=(4 * n, 2))
        out = np.vstack([out, p[shapely.contains_xy(water, p[:, 0], p[:, 1])]])
    return out[:n]


def clear_of(a, b, polys) -> bool:
    line = shapely.LineString([a, b])
    return all(line.intersection(p).length <= 1e-9 for p in polys)


@pytest.fixture(scope="module")
def irregular():
    return load_scenario(ROOT / "examples" / "irregular.toml")


def test_square_detour_matches_hand_geometry():
    # square [-1, 1]^2, no margin: from (-3, 0) to (3, 0) over two corners: 2*sqrt(5) + 2
    square = shapely.box(-1, -1, 1, 1)
    cm = build_cost_matrix(np.array([[-3.0, 0.0], [3.0, 0.0], [-3.0, 5.0]]), [square], margin_nmi=0.0)
    assert cm.cost[0, 1] == pytest.approx(2 * math.sqrt(5) + 2, abs=1e-5)
    assert cm.cost[0, 2] == pytest.approx(5.0)  # clear leg: the plain distance
    leg = cm.leg(0, 1)
    assert len(leg) == 2 and np.all(np.abs(np.abs(leg) - 1.0) < 1e-5)


def test_every_leg_clear_and_lengths_add_up(irregular):
    rng = np.random.default_rng(3)
    polys = [o.polygon for o in irregular.obstacles]
    pts = water_points(irregular.water, 120, rng)
    cm = build_cost_matrix(pts, polys, margin_nmi=0.25)
    detoured = 0
    for i in range(len(pts)):
        for j in rng.choice(len(pts), 15, replace=False):
            if i == j:
                continue
            path = np.vstack([pts[i], cm.leg(i, j), pts[j]])
            detoured += len(path) > 2
            length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
            assert length == pytest.approx(cm.cost[i, j], abs=1e-6)
            for a, b in zip(path[:-1], path[1:]):
                assert clear_of(a, b, polys), (i, j)
            # never shorter than the straight line, and the straight line when it is clear
            d = np.linalg.norm(pts[i] - pts[j])
            assert cm.cost[i, j] >= d - 1e-9
            if clear_of(pts[i], pts[j], [p.buffer(0.3) for p in polys]):
                assert cm.cost[i, j] == pytest.approx(d)
    assert detoured > 50  # the instance really exercises the detours
    assert np.allclose(cm.cost, cm.cost.T)


@pytest.mark.parametrize("block_pairs", [None, 40])  # 40: Dijkstra from one node at a time
def test_costs_equal_an_independent_visibility_graph(irregular, block_pairs, monkeypatch):
    """Dijkstra over a graph whose edges shapely checks against the inflated obstacles."""
    if block_pairs is not None:
        monkeypatch.setattr("missionplan.routing.costs.BLOCK_PAIRS", block_pairs)
    rng = np.random.default_rng(5)
    polys = [o.polygon for o in irregular.obstacles]
    pts = water_points(irregular.water, 25, rng)
    margin = 0.5
    cm = build_cost_matrix(pts, polys, margin_nmi=margin)
    obs = prepare_obstacles(polys, margin)
    nodes = np.vstack([pts, obs.corners])
    # an edge is usable if it does not enter the inflated shapes (shrunk a hair so corners count)
    shrunk = [s.buffer(-1e-5) for s in obs.shapes]
    n = len(nodes)
    w = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            line = shapely.LineString([nodes[i], nodes[j]])
            if not any(line.intersects(s) for s in shrunk):
                w[i, j] = w[j, i] = np.linalg.norm(nodes[i] - nodes[j])
    ref = shortest_path(w, directed=False)[: len(pts), : len(pts)]
    assert np.allclose(cm.cost, ref, atol=1e-4)


def test_penalty_mode_is_alpha_times_distance_on_crossing_legs(irregular):
    rng = np.random.default_rng(7)
    polys = [o.polygon for o in irregular.obstacles]
    pts = water_points(irregular.water, 40, rng)
    cm = build_cost_matrix(pts, polys, margin_nmi=0.25, mode="penalty", alpha=5.0)
    inflated = [p.buffer(0.25) for p in polys]
    for i in range(len(pts)):
        for j in range(len(pts)):
            d = np.linalg.norm(pts[i] - pts[j])
            crosses = not clear_of(pts[i], pts[j], inflated)
            if abs(cm.cost[i, j] - 5 * d) > 1e-9 and abs(cm.cost[i, j] - d) > 1e-9:
                pytest.fail("cost is neither d nor 5d")
            # the chord-factor inflation is slightly larger than buffer(0.25): only check clear cases
            if not crosses and not any(shapely.LineString([pts[i], pts[j]]).intersects(p.buffer(0.28)) for p in polys):
                assert cm.cost[i, j] == pytest.approx(d)
            if not clear_of(pts[i], pts[j], polys):
                assert cm.cost[i, j] == pytest.approx(5 * d)


def test_point_inside_obstacle_is_a_user_error():
    with pytest.raises(UserInputError, match="inside an obstacle"):
        build_cost_matrix(np.array([[0.0, 0.0], [5.0, 5.0]]), [shapely.box(-1, -1, 1, 1)])


def test_points_within_the_margin_still_route_clear():
    square = shapely.box(0, 0, 10, 10)
    pts = np.array([[5.0, 10.1], [5.0, -0.1], [-0.1, 5.0], [20.0, 5.0]])  # three hug the square's sides
    cm = build_cost_matrix(pts, [square], margin_nmi=0.5)
    assert np.all(np.isfinite(cm.cost))
    for i in range(4):
        for j in range(4):
            path = np.vstack([pts[i], cm.leg(i, j), pts[j]])
            for a, b in zip(path[:-1], path[1:]):
                assert clear_of(a, b, [square])


def test_build_is_vectorised_on_the_irregular_example(irregular, monkeypatch):
    """What makes the build fast (benchmarks/cost_matrix_scaling.py times it): the segment tests are
    three compiled calls, all node pairs, corner pairs and node-corner pairs at once, however many nodes."""
    from missionplan.routing import _visibility as V

    calls = []

    def counting(name):
        real = getattr(V, name)

        def call(*args):
            calls.append((name, len(args[0])))
            return real(*args)

        monkeypatch.setattr(V, name, call)

    for name in ("pairs_blocked", "corner_pairs", "node_corner_visibility"):
        counting(name)
    pts = water_points(irregular.water, 400, np.random.default_rng(1))
    polys = [o.polygon for o in irregular.obstacles]
    seen = {}
    for n in (20, 400):
        calls.clear()
        cm = build_cost_matrix(pts[:n], polys, margin_nmi=0.25)
        seen[n] = list(calls)
        corners = len(cm.corners)
        assert sorted(calls) == sorted([("pairs_blocked", n), ("corner_pairs", corners),
                                        ("node_corner_visibility", n)])  # each once, over all of them
    assert dict(seen[20])["corner_pairs"] == dict(seen[400])["corner_pairs"] > 0  # the corner graph does not grow


def test_detours_stay_inside_the_sea_area():
    """An island touching the coast leaves no passage behind it: the detour goes the long way, inside."""
    import shapely as _shapely
    from missionplan.routing import RoutingProblem, RouteVehicle, solve_routes
    from missionplan.scenario import PlannerParams

    area = _shapely.box(0, 0, 20, 20)
    island = _shapely.Polygon([(8, 0), (12, 0), (12, 15), (8, 15)])  # a wall from the south coast
    pts = np.array([[4.0, 2.0], [16.0, 2.0]])
    problem = RoutingProblem(pts, (RouteVehicle("v", start=(2.0, 2.0)),), obstacles=(island,), area=area)
    res = solve_routes(problem, PlannerParams(population=10, generations=5, elite=1), seed=0)
    path = res.routes[0].path_xy
    assert all(area.covers(_shapely.Point(p)) for p in path)
    for a, b in zip(path[:-1], path[1:]):
        assert not _shapely.LineString([a, b]).crosses(island) and not _shapely.LineString([a, b]).within(island)
    # the only way round is north of the wall (y > 15): independent lower bound on the length
    assert path[:, 1].max() > 15.0
    detour = np.hypot(*(np.array([8, 15]) - pts[0])) + 4.0 + np.hypot(*(pts[1] - np.array([12, 15])))
    assert res.routes[0].length_nmi >= 2.0 + detour - 1e-6

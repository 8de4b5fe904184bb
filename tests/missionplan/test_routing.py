"""The router: exact optima on small instances, feasibility and lengths recomputed independently."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import shapely

from missionplan.errors import UserInputError
from missionplan.routing import (
    RouteVehicle,
    RoutingProblem,
    connected_kmeans,
    route_scenario,
    solve_routes,
    solve_tsp_baseline,
)
from missionplan.routing import _kernels as K
from missionplan.routing.decompose import link_graph
from missionplan.routing.jit import prepare_kernels
from missionplan.scenario import PlannerParams, load_scenario

ROOT = Path(__file__).resolve().parents[2]
FAST = PlannerParams(population=40, generations=150, elite=4)


def path_length(xy) -> float:
    xy = np.asarray(xy, dtype=float)
    return float(np.sqrt((np.diff(xy, axis=0) ** 2).sum(axis=1)).sum())


def brute_force_minmax(pts, vehicles, closed, objective, every_vehicle=True):
    """Every assignment of points to vehicles (each gets one at least, unless not ``every_vehicle``:
    then a vehicle may get none and costs nothing) and every order."""
    n = len(pts)

    def best_route(k, subset):
        v = vehicles[k]
        if not subset:
            return 0.0
        best = math.inf
        for perm in itertools.permutations(subset):
            xy = [v.start, *pts[list(perm)]] + ([v.start] if closed else [])
            length = path_length(xy)
            value = length / v.speed_kn + v.dwell_s * len(perm) / 3600 if objective == "time" else length
            best = min(best, value)
        return best

    m = len(vehicles)
    memo = {}
    best = math.inf
    for labels in itertools.product(range(m), repeat=n):
        if every_vehicle and len(set(labels)) < m:
            continue
        worst = 0.0
        for k in range(m):
            subset = tuple(i for i in range(n) if labels[i] == k)
            if (k, subset) not in memo:
                memo[k, subset] = best_route(k, subset)
            worst = max(worst, memo[k, subset])
        best = min(best, worst)
    return best


def check_routes(problem, result):
    """Every point once, paths from each start, lengths and times recomputed with numpy."""
    seen = sorted(p for r in result.routes for p in r.order)
    assert seen == list(range(problem.n_points))
    for v, r in zip(problem.vehicles, result.routes):
        assert r.name == v.name
        assert np.allclose(r.path_xy[0], v.start) and r.kinds[0] == "start"
        if r.idle:  # it stays at its start: no legs, no time
            assert r.order == () and r.kinds == ("start",) and r.path_xy.shape == (1, 2)
            assert r.length_nmi == 0.0 and r.time_h == 0.0 and r.feasible
            continue
        det = [i for i, k in enumerate(r.kinds) if k == "detection"]
        assert np.allclose(r.path_xy[det], problem.points[list(r.order)])
        if problem.closed:
            assert r.kinds[-1] == "return" and np.allclose(r.path_xy[-1], v.start)
        assert r.length_nmi == pytest.approx(path_length(r.path_xy), rel=1e-12)
        assert r.time_h == pytest.approx(r.length_nmi / v.speed_kn + v.dwell_s * len(r.order) / 3600)
        if v.allowed is not None:
            assert set(r.order) <= set(v.allowed.tolist())
    assert result.longest_nmi == pytest.approx(max(path_length(r.path_xy) for r in result.routes))


@pytest.mark.parametrize("closed", [False, True])
def test_joint_default_finds_the_brute_force_optimum(closed):
    rng = np.random.default_rng(11 + closed)
    pts = rng.uniform(0, 20, (7, 2))
    vehicles = (RouteVehicle("a", (0.0, 0.0)), RouteVehicle("b", (0.0, 0.0)))
    problem = RoutingProblem(pts, vehicles, closed=closed, objective="distance")
    opt = brute_force_minmax(pts, vehicles, closed, "distance")
    res = solve_routes(problem, replace(FAST, decomposition="joint"), seed=1)
    check_routes(problem, res)
    assert res.longest_nmi == pytest.approx(opt, abs=1e-7)
    paper = solve_routes(problem, replace(FAST, decomposition="joint", routing="paper"), seed=1)
    check_routes(problem, paper)
    assert paper.longest_nmi >= opt - 1e-9


def test_heterogeneous_time_objective_matches_brute_force():
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 30, (7, 2))
    vehicles = (
        RouteVehicle("slow", (0.0, 0.0), speed_kn=2.0, dwell_s=600.0),
        RouteVehicle("fast", (30.0, 30.0), speed_kn=6.0, dwell_s=0.0),
    )
    problem = RoutingProblem(pts, vehicles, objective="time")
    # the slow vehicle with its long dwell is best left at home
    opt = brute_force_minmax(pts, vehicles, False, "time", every_vehicle=False)
    res = solve_routes(problem, replace(FAST, decomposition="joint"), seed=2)
    check_routes(problem, res)
    assert res.longest_time_h == pytest.approx(opt, abs=1e-7)
    opt = brute_force_minmax(pts, vehicles, False, "time")
    res = solve_routes(problem, replace(FAST, decomposition="joint", use_every_vehicle=True), seed=2)
    check_routes(problem, res)
    assert res.longest_time_h == pytest.approx(opt, abs=1e-7)


def test_baseline_tsp_ga_reaches_the_optimum_on_a_small_open_tour():
    rng = np.random.default_rng(8)
    pts = rng.uniform(0, 10, (8, 2))
    opt = min(path_length([(0, 0), *pts[list(p)]]) for p in itertools.permutations(range(8)))
    res = solve_tsp_baseline(pts, (0.0, 0.0), PlannerParams(population=60, generations=300, elite=4), seed=0)
    (r,) = res.routes
    assert sorted(r.order) == list(range(8))
    assert opt - 1e-9 <= r.length_nmi <= 1.05 * opt
    assert len(res.history.best) == 300 and np.all(np.diff(res.history.best) <= 1e-9)


def test_split_mutation_moves_load_off_the_heavier_vehicle():
    # points 0, 10, ..., 70 on a line; vehicle 0 starts at 0, vehicle 1 at 70.  With the split
    # at 6 vehicle 0 flies 50 and vehicle 1 20 (70 -> 60 -> 70... in order 60, 70: 10 + 10):
    # the balancing direction moves the split left (the paper's printed sign would move it right)
    pts = np.column_stack([np.arange(8) * 10.0, np.zeros(8)])
    D = np.abs(pts[:, None, 0] - pts[None, :, 0])
    Ds = np.vstack([pts[:, 0], 70.0 - pts[:, 0]])
    seq = np.arange(8, dtype=np.int64)
    one, zero, big = np.ones(2), np.zeros(2), np.full(2, 1e300)
    prepare_kernels((K.KERNELS,))  # a kernel runs for its declared signature, once compiled
    for _ in range(5):
        splits = np.array([6], dtype=np.int64)
        K.split_mutation(seq, splits, D, Ds, one, zero, big, False, np.empty(2), np.array([9], dtype=np.uint64))
        assert splits[0] == 5


def test_irregular_scenario_routes_are_clear_feasible_and_per_class():
    sc = load_scenario(ROOT / "examples" / "irregular.toml")
    rng = np.random.default_rng(0)
    water = sc.water
    pts = np.empty((0, 2))
    while len(pts) < 160:
        p = rng.uniform(0, 120, (400, 2))
        pts = np.vstack([pts, p[shapely.contains_xy(water, p[:, 0], p[:, 1])]])
    pts = pts[:160]
    value_class = tuple("high" if x < 60 else "low" for x in pts[:, 0])
    layout = SimpleNamespace(points=pts, value_class=value_class)
    polys = [o.polygon for o in sc.obstacles]
    for routing, decomposition in (("default", "kmeans"), ("default", "joint"), ("paper", "kmeans")):
        s2 = replace(sc, planner=replace(sc.planner, population=30, generations=80, elite=3, routing=routing,
                                         decomposition=decomposition))
        res = route_scenario(s2, layout, seed=3)
        from missionplan.routing.scenario_routes import problem_for_scenario

        problem = problem_for_scenario(s2, layout)
        check_routes(problem, res)
        for v, r in zip(sc.vehicles, res.routes):
            assert {value_class[i] for i in r.order} == {v.vehicle_class.serves}
            assert r.feasible == (r.length_nmi <= v.vehicle_class.endurance_nmi)
        assert len(res.history.best) == 80
        assert np.all(res.history.best <= res.history.mean + 1e-9) and np.all(res.history.mean <= res.history.worst + 1e-9)
        if routing == "default":  # the default routes around the islands; the paper's penalty may not
            for r in res.routes:
                for a, b in zip(r.path_xy[:-1], r.path_xy[1:]):
                    line = shapely.LineString([a, b])
                    assert all(line.intersection(p).length <= 1e-9 for p in polys)
            assert "detour" in {k for r in res.routes for k in r.kinds}


def test_same_seed_same_routes():
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 50, (60, 2))
    problem = RoutingProblem(pts, tuple(RouteVehicle(f"v{i}", (0.0, 0.0)) for i in range(3)), objective="distance")
    a = solve_routes(problem, replace(FAST, decomposition="joint"), seed=7)
    b = solve_routes(problem, replace(FAST, decomposition="joint"), seed=7)
    assert [r.order for r in a.routes] == [r.order for r in b.routes]
    assert np.array_equal(a.history.best, b.history.best)


def test_endurance_is_honoured_when_possible_and_reported_when_not():
    pts = np.column_stack([np.linspace(1, 40, 12), np.zeros(12)])
    # two vehicles from the middle: the balanced open routes are 20 nmi each
    vehicles = (RouteVehicle("a", (20.5, 0.0), endurance_nmi=21.0), RouteVehicle("b", (20.5, 0.0), endurance_nmi=21.0))
    res = solve_routes(RoutingProblem(pts, vehicles, objective="time"), replace(FAST, decomposition="joint"), seed=0)
    assert res.feasible and all(r.length_nmi <= 21.0 for r in res.routes)
    tight = tuple(replace(v, endurance_nmi=5.0) for v in vehicles)
    res = solve_routes(RoutingProblem(pts, tight, objective="time"), replace(FAST, decomposition="joint"), seed=0)
    assert not res.feasible and res.notes and all(not r.feasible for r in res.routes)


def test_more_vehicles_than_points_leave_some_idle_unless_every_vehicle_is_to_be_used():
    problem = RoutingProblem(np.array([[1.0, 1.0], [2.0, 2.0]]),
                             tuple(RouteVehicle(f"v{i}", (0.0, 0.0)) for i in range(3)))
    res = solve_routes(problem, FAST)
    check_routes(problem, res)
    assert sum(r.idle for r in res.routes) >= 1
    # one vehicle each: the farther point from the start is the longest route
    assert res.longest_nmi == pytest.approx(math.hypot(2.0, 2.0))
    for params in (replace(FAST, use_every_vehicle=True), replace(FAST, routing="paper"),
                   replace(FAST, decomposition="kmeans")):
        with pytest.raises(UserInputError, match="at least one point"):
            solve_routes(problem, params)


def _far_starts_problem(seed, closed):
    """Six points around two near starts, two more vehicles far off: using those makes the
    longest route longer, so at the optimum they stay at home."""
    rng = np.random.default_rng(seed)
    pts = np.vstack([rng.uniform(-3, 3, (3, 2)), rng.uniform(-3, 3, (3, 2)) + (12.0, 0.0)])
    vehicles = (RouteVehicle("near_a", (0.0, 0.0)), RouteVehicle("far_b", (60.0, 45.0)),
                RouteVehicle("near_c", (12.0, 1.0)), RouteVehicle("far_d", (-50.0, -40.0)))
    return RoutingProblem(pts, vehicles, closed=closed, objective="distance")


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_idle_vehicles_where_they_shorten_the_longest_route_match_the_brute_force_optimum(closed, seed):
    problem = _far_starts_problem(seed, closed)
    free = brute_force_minmax(problem.points, problem.vehicles, closed, "distance", every_vehicle=False)
    every = brute_force_minmax(problem.points, problem.vehicles, closed, "distance")
    assert free < every - 1.0  # the instance is one where idle vehicles are optimal
    res = solve_routes(problem, replace(FAST, decomposition="joint"), seed=seed)
    check_routes(problem, res)
    assert res.longest_nmi == pytest.approx(free, abs=1e-7)
    assert {r.name for r in res.routes if r.idle} == {"far_b", "far_d"}
    # asked to use every vehicle, the router does, and reaches that optimum
    used = solve_routes(problem, replace(FAST, decomposition="joint", use_every_vehicle=True), seed=seed)
    check_routes(problem, used)
    assert not any(r.idle for r in used.routes)
    assert used.longest_nmi == pytest.approx(every, abs=1e-7)
    # the paper's method keeps its published split points: every vehicle gets a point
    paper = solve_routes(problem, replace(FAST, decomposition="joint", routing="paper"), seed=seed)
    check_routes(problem, paper)
    assert not any(r.idle for r in paper.routes) and paper.longest_nmi >= every - 1e-9


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_own_starts_and_as_many_vehicles_as_points_match_the_brute_force_optimum(seed):
    # random points and starts, 5 vehicles for 6 points: whatever the optimum leaves idle
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 20, (6, 2))
    vehicles = tuple(RouteVehicle(f"v{i}", tuple(rng.uniform(0, 20, 2))) for i in range(5))
    problem = RoutingProblem(pts, vehicles, objective="distance")
    opt = brute_force_minmax(pts, vehicles, False, "distance", every_vehicle=False)
    res = solve_routes(problem, replace(FAST, decomposition="joint"), seed=seed)
    check_routes(problem, res)
    assert res.longest_nmi == pytest.approx(opt, abs=1e-7)


def test_idle_vehicles_are_reproducible_and_time_objective_counts_no_lead_for_them():
    problem = _far_starts_problem(2, False)
    vehicles = tuple(replace(v, lead_nmi=5.0, dwell_s=60.0) for v in problem.vehicles)
    problem = RoutingProblem(problem.points, vehicles, objective="time")
    a = solve_routes(problem, replace(FAST, decomposition="joint"), seed=9)
    b = solve_routes(problem, replace(FAST, decomposition="joint"), seed=9)
    assert [r.order for r in a.routes] == [r.order for r in b.routes]
    idle = [r for r in a.routes if r.idle]
    assert idle and all(r.lead_nmi == 0.0 and r.cost == 0.0 and r.time_h == 0.0 for r in idle)


def test_connected_kmeans_never_straddles_a_wall():
    # a wall splits the points; plain k-means with 3 clusters puts a band across it
    xs, ys = np.meshgrid(np.arange(0.0, 41.0, 2.0), np.arange(0.0, 21.0, 2.0))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    pts = pts[np.abs(pts[:, 0] - 20) > 1.5]
    wall = shapely.box(19, -5, 21, 25)
    from missionplan.routing.costs import build_cost_matrix

    cm = build_cost_matrix(pts, [wall], margin_nmi=0.1)
    for seed in range(3):
        labels = connected_kmeans(pts, 3, cm.straight, cm.cost, np.random.default_rng(seed))
        assert set(labels) == {0, 1, 2}
        for c in range(3):
            sides = set(np.sign(pts[labels == c, 0] - 20))
            assert len(sides) == 1, "a cluster lies on both sides of the wall"
    links = link_graph(pts, cm.straight)
    assert not links[np.ix_(pts[:, 0] < 20, pts[:, 0] > 20)].any()


def test_closed_routes_detour_on_the_way_back_too():
    wall = shapely.box(4, -10, 5, 10)  # between the start and every point
    rng = np.random.default_rng(6)
    pts = rng.uniform((7, -8), (15, 8), (20, 2))
    vehicles = (RouteVehicle("a", (0.0, 0.0)), RouteVehicle("b", (0.0, 1.0)))
    problem = RoutingProblem(pts, vehicles, (wall,), closed=True, objective="distance", safety_margin_nmi=0.2)
    res = solve_routes(problem, replace(FAST, decomposition="joint"), seed=0)
    check_routes(problem, res)
    for r in res.routes:
        assert r.kinds.count("detour") >= 2  # around the wall out and back
        for a, b in zip(r.path_xy[:-1], r.path_xy[1:]):
            line = shapely.LineString([a, b])
            assert line.intersection(wall).length <= 1e-9 and line.distance(wall) >= 0.2 - 1e-6


class TickingClock:
    """Stands in for ``time`` in missionplan.routing.solve: every look at it moves it on 10 ms."""

    def __init__(self) -> None:
        self.now = 0.0
        self.looks = 0

    def perf_counter(self) -> float:
        self.looks += 1
        self.now += 0.01
        return self.now


def test_time_limit_stops_early_with_complete_routes(monkeypatch):
    """The solver looks at the clock between chunks of generations and stops at the limit, with
    complete routes; the clock is the test's, so the stop does not depend on how busy the machine is."""
    from missionplan.routing import solve as solve_module

    clock = TickingClock()
    monkeypatch.setattr(solve_module, "time", clock)
    rng = np.random.default_rng(9)
    pts = rng.uniform(0, 100, (150, 2))
    problem = RoutingProblem(pts, tuple(RouteVehicle(f"v{i}", (0.0, 0.0)) for i in range(4)), objective="distance")
    res = solve_routes(problem, PlannerParams(decomposition="joint", generations=100000, time_limit_s=0.5), seed=0)
    check_routes(problem, res)
    assert 0 < len(res.history.best) < 100000  # stopped early ...
    assert 0.5 <= res.seconds <= 0.6 and clock.looks <= 60  # ... within a few looks of the limit

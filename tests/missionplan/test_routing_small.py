"""Small instances under a time limit to spend (``StopRule(use_all_time=True)``): the kick that
reaches every route, and the time-limited router at the brute-forced optimum (on an injected
clock, so that the result does not depend on the machine's load)."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from missionplan.routing import RouteVehicle, RoutingProblem, StopRule, solve_routes
from missionplan.routing import _kernels as K
from missionplan.routing import _search_kernels as S
from missionplan.routing.solve import neighbour_lists, prepare_routing
from missionplan.scenario import PlannerParams


class CountedClock:
    """A clock that advances ``step`` seconds each time it is read."""

    def __init__(self, step: float):
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def route_length(start, pts, order, closed) -> float:
    xy = np.vstack([start, pts[list(order)]] + ([np.asarray(start)[None, :]] if closed else []))
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def brute_force(pts, starts, closed) -> float:
    """The least longest route over every assignment of the points to the vehicles (a vehicle may
    get none) and every order of each route."""
    n, m = len(pts), len(starts)
    memo = {}

    def best_route(k, subset):
        if not subset:
            return 0.0
        if (k, subset) not in memo:
            memo[k, subset] = min(route_length(starts[k], pts, p, closed) for p in itertools.permutations(subset))
        return memo[k, subset]

    best = math.inf
    for labels in itertools.product(range(m), repeat=n):
        best = min(best, max(best_route(k, tuple(i for i in range(n) if labels[i] == k)) for k in range(m)))
    return best


def _two_routes(n=40, seed=0):
    """Arrays for the kernels: ``n`` points, 2 vehicles from their own starts, the sequence split in half."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, (n, 2))
    starts = rng.uniform(0, 100, (2, 2))
    D = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    Ds = np.linalg.norm(starts[:, None] - pts[None], axis=2)
    seq = rng.permutation(n).astype(np.int64)
    spl = np.array([n // 2], dtype=np.int64)
    return D, Ds, neighbour_lists(D, 12), seq, spl


def _routes(seq, spl):
    return [seq[:spl[0]].tolist(), seq[spl[0]:].tolist()]


@pytest.mark.parametrize("bridge", [0, 1])
def test_the_double_bridge_kicks_the_route_it_is_given_and_no_other(bridge):
    prepare_routing(obstacles=False)
    D, Ds, nbr, seq0, spl0 = _two_routes()
    inv, dwell, endur = np.ones(2), np.zeros(2), np.full(2, 1e300)
    changed = 0
    for s in range(1, 40):
        seq, spl = seq0.copy(), spl0.copy()
        active = np.zeros(len(seq), dtype=np.bool_)
        state = np.array([s], dtype=np.uint64)
        S.perturb(seq, spl, D, Ds, nbr, inv, dwell, endur, False, 0, bridge, state, active, True)
        before, after = _routes(seq0, spl0), _routes(seq, spl)
        assert after[1 - bridge] == before[1 - bridge]  # the other route is untouched
        assert sorted(after[bridge]) == sorted(before[bridge])  # strength 0: no point changes route
        changed += after[bridge] != before[bridge]
    assert changed >= 5  # a draw gives a double bridge when its three cuts fall inside the route


def test_without_a_route_given_the_double_bridge_kicks_the_worst_route():
    prepare_routing(obstacles=False)
    D, Ds, nbr, seq0, spl0 = _two_routes(seed=1)
    inv, dwell, endur = np.ones(2), np.zeros(2), np.full(2, 1e300)
    fk = np.empty(2)
    K.evaluate(seq0, spl0, D, Ds, inv, dwell, endur, False, fk)
    worst = int(np.argmax(fk))
    for s in range(1, 20):
        seq, spl = seq0.copy(), spl0.copy()
        state = np.array([s], dtype=np.uint64)
        S.perturb(seq, spl, D, Ds, nbr, inv, dwell, endur, False, 0, -1, state, np.zeros(len(seq), np.bool_), True)
        assert _routes(seq, spl)[1 - worst] == _routes(seq0, spl0)[1 - worst]


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_time_limit_to_spend_reaches_the_brute_forced_optimum_with_own_starts(closed, seed):
    rng = np.random.default_rng(20 + seed)
    pts = rng.uniform(0, 30, (7, 2))
    starts = [tuple(s) for s in rng.uniform(0, 30, (2, 2))]
    opt = brute_force(pts, starts, closed)
    problem = RoutingProblem(pts, tuple(RouteVehicle(f"v{i}", s) for i, s in enumerate(starts)), closed=closed,
                             objective="distance")
    params = replace(PlannerParams(), population=30, generations=60, elite=3, decomposition="joint", time_limit_s=1.0)
    res = solve_routes(problem, params, seed=seed, stop=StopRule(CountedClock(1e-3), use_all_time=True))
    assert res.stopped == "time limit"
    assert sorted(p for r in res.routes for p in r.order) == list(range(len(pts)))
    longest = max(route_length(s, pts, r.order, closed) for s, r in zip(starts, res.routes))
    assert longest == pytest.approx(opt, abs=1e-7)

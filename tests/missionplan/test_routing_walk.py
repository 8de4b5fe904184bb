"""The compiled walk of kicks (``_search_kernels.walk``) that spends a time limit: what it returns
is checked against route lengths recomputed from the coordinates, against a brute-force optimum
on small instances, and for its own bookkeeping (acceptance, chunks, patience)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from missionplan.routing import _search_kernels as S
from missionplan.routing.jit import prepare_kernels
from missionplan.routing.solve import NEIGHBOURS, neighbour_lists

prepare_kernels((S.KERNELS,))  # K's kernels too, first: S's set needs them (test_kernels_compile checks the variants)


def instance(n, m, seed, own_starts):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, (n, 2))
    starts = rng.uniform(0, 100, (m, 2)) if own_starts else np.tile([50.0, 50.0], (m, 1))
    D = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    Ds = np.linalg.norm(starts[:, None] - pts[None], axis=2)
    return pts, starts, np.ascontiguousarray(D), np.ascontiguousarray(Ds)


def lengths(pts, starts, seq, splits, closed):
    """Each vehicle's route length from the coordinates (numpy, not the kernels)."""
    bounds = [0, *[int(s) for s in splits], len(seq)]
    out = []
    for k, s in enumerate(starts):
        order = seq[bounds[k]:bounds[k + 1]]
        if len(order) == 0:
            out.append(0.0)
            continue
        path = np.vstack([s, pts[order]] + ([s[None, :]] if closed else []))
        out.append(float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()))
    return out


def assert_valid(seq, splits, n, empty_ok):
    assert sorted(seq.tolist()) == list(range(n))
    b = [0, *splits.tolist(), n]
    steps = np.diff(b)
    assert (steps >= 0).all() and (empty_ok or (steps >= 1).all())


class Walk:
    """A walk's arrays: the current solution, the best one and its value, the counters."""

    def __init__(self, n, m, seed, closed=False, own_starts=False, empty_ok=True):
        self.pts, self.starts, self.D, self.Ds = instance(n, m, seed, own_starts)
        self.n, self.m, self.closed, self.empty_ok = n, m, closed, empty_ok
        self.nbr = neighbour_lists(self.D, NEIGHBOURS)
        self.inv, self.dwell, self.endur = np.ones(m), np.zeros(m), np.full(m, 1e300)
        rng = np.random.default_rng(seed + 1)
        self.cur = rng.permutation(n).astype(np.int64)
        self.cur_spl = np.round(np.linspace(0, n, m + 1)[1:-1]).astype(np.int64)
        self.best_seq, self.best_spl = self.cur.copy(), self.cur_spl.copy()
        self.best = max(lengths(self.pts, self.starts, self.cur, self.cur_spl, closed))
        self.state = np.array([seed + 12345], dtype=np.uint64)
        self.counters = np.zeros(2, dtype=np.int64)

    def run(self, kicks, patience=10**9, ruin=5, deviation=0.005, focus=0.5, spread=False, chain=False):
        self.best = S.walk(self.cur, self.cur_spl, self.best_seq, self.best_spl, self.best, self.D, self.Ds, self.nbr,
                           self.inv, self.dwell, self.endur, self.closed, self.empty_ok, kicks, patience, ruin,
                           deviation, focus, spread, chain, self.state, self.counters)
        return self

    def longest(self, seq, spl):
        return max(lengths(self.pts, self.starts, seq, spl, self.closed))


@pytest.mark.parametrize("closed,own_starts,empty_ok", [(False, False, True), (True, False, True),
                                                        (False, True, False), (True, True, False)])
def test_the_walk_reports_the_longest_route_of_the_best_solution_it_returns(closed, own_starts, empty_ok):
    w = Walk(120, 5, seed=3, closed=closed, own_starts=own_starts, empty_ok=empty_ok)
    start = w.best
    w.run(400)
    assert w.counters[1] == 400
    assert_valid(w.best_seq, w.best_spl, w.n, empty_ok)
    assert_valid(w.cur, w.cur_spl, w.n, empty_ok)
    assert w.best == pytest.approx(w.longest(w.best_seq, w.best_spl), rel=1e-9)
    assert w.best < 0.5 * start  # from a random permutation: far shorter
    # the walk's current solution is one it accepted: within the deviation of the best
    assert w.longest(w.cur, w.cur_spl) <= w.best * 1.005 + 1e-6


def test_with_no_deviation_the_current_solution_stays_at_the_best():
    """Every kick that does not reach the best is undone: the routes it changed are restored."""
    w = Walk(150, 6, seed=5).run(300, deviation=0.0)
    assert w.longest(w.cur, w.cur_spl) == pytest.approx(w.best, rel=1e-9)
    assert_valid(w.cur, w.cur_spl, w.n, True)


def test_chunks_of_kicks_give_the_same_walk_as_one_call():
    """The routes are laid out afresh at each call: 3 calls of 100 kicks are the walk of one call of 300."""
    a = Walk(100, 4, seed=7).run(300)
    b = Walk(100, 4, seed=7)
    for _ in range(3):
        b.run(100)
    assert a.best == b.best
    assert a.best_seq.tolist() == b.best_seq.tolist() and a.cur.tolist() == b.cur.tolist()
    assert a.counters[0] == b.counters[0]


def test_the_walk_stops_once_its_patience_is_spent():
    w = Walk(60, 3, seed=2)
    w.counters[0] = 50
    before = w.cur.copy()
    w.run(100, patience=50)
    assert w.counters[1] == 0 and w.cur.tolist() == before.tolist()
    w.run(1000, patience=60)  # ten kicks without a new best at most from here (a new best resets the count)
    assert w.counters[0] <= 60 and (w.counters[1] == 1000 or w.counters[0] == 60)


def brute_force_min_max(D, Ds, closed, empty_ok):
    """The least longest route over every assignment of points to vehicles and every order
    (Held-Karp per vehicle and subset of points)."""
    n, m = D.shape[0], Ds.shape[0]
    full = 1 << n
    best_path = np.full((m, full), np.inf)
    for k in range(m):
        dp = np.full((full, n), np.inf)  # dp[S, j]: from the start through S, ending at j
        for j in range(n):
            dp[1 << j, j] = Ds[k, j]
        for s in range(1, full):
            for j in range(n):
                if dp[s, j] == np.inf:
                    continue
                for t in range(n):
                    if not s >> t & 1:
                        dp[s | 1 << t, t] = min(dp[s | 1 << t, t], dp[s, j] + D[j, t])
        back = Ds[k] if closed else np.zeros(n)
        best_path[k] = (dp + back[None, :]).min(axis=1)
        best_path[k, 0] = 0.0
    best = np.inf
    for owner in itertools.product(range(m), repeat=n):
        masks = [0] * m
        for p, k in enumerate(owner):
            masks[k] |= 1 << p
        if not empty_ok and 0 in masks:
            continue
        best = min(best, max(best_path[k, masks[k]] for k in range(m)))
    return best


@pytest.mark.parametrize("seed,closed,own_starts", [(0, False, False), (1, True, False), (2, False, True),
                                                    (3, True, True)])
@pytest.mark.parametrize("spread,chain,deviation", [(False, False, 0.005), (True, False, 0.005), (True, True, 0.005),
                                                    (True, True, 0.05)])
def test_the_walk_reaches_the_brute_force_optimum_on_small_instances(seed, closed, own_starts, spread, chain,
                                                                     deviation):
    """Also with the wider threshold that small problems with many vehicles walk with (CHAIN_DEVIATION):
    the best is the optimum, and the current solution one the threshold accepts."""
    w = Walk(8, 3, seed=seed, closed=closed, own_starts=own_starts, empty_ok=True)
    w.run(3000, ruin=5, deviation=deviation, spread=spread, chain=chain)
    assert w.best == pytest.approx(brute_force_min_max(w.D, w.Ds, closed, True), rel=1e-9)
    assert w.best == pytest.approx(w.longest(w.best_seq, w.best_spl), rel=1e-9)
    assert w.longest(w.cur, w.cur_spl) <= w.best * (1 + deviation) + 1e-6


class _Clock:
    """Advances one chunk's time (WALK_CHUNK_S) each time it is read, so the walk's chunks stay
    small and the test does not depend on the machine's load."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        from missionplan.routing.solve import WALK_CHUNK_S

        self.now += WALK_CHUNK_S
        return self.now


@pytest.mark.parametrize("m,limit,wide", [(5, 40.0, 2.0), (5, 2.0, 1.0), (10, 4.0, None)])
def test_with_long_routes_the_timed_walk_runs_to_the_deadline_with_a_falling_threshold(monkeypatch, m, limit, wide):
    """120 points: 24 a vehicle (long routes) gives one walk to the deadline, its threshold held for
    half the time, then falling towards 0, from SPEND_DEVIATION, or twice that where the clock leaves time for many kicks a
    point (4 kicks a chunk: about 60 a point in 40 s, 3 in 2 s); 12 a vehicle keeps the fixed
    threshold, and a stalled walk leaves the time to fresh starts (more than one round)."""
    from dataclasses import replace

    from missionplan.routing import RouteVehicle, RoutingProblem, StopRule, solve_routes
    from missionplan.routing import solve as SV
    from missionplan.scenario import PlannerParams

    calls, rounds = [], []
    walk, search_round = S.walk, SV._search_round

    def spy_walk(*a):
        calls.append(a[16])  # the deviation
        return walk(*a)

    def spy_round(*a, **k):
        rounds.append(1)
        return search_round(*a, **k)

    monkeypatch.setattr(S, "walk", spy_walk)
    monkeypatch.setattr(SV, "_search_round", spy_round)
    pts = np.random.default_rng(3).uniform(0, 100, (120, 2))
    prob = RoutingProblem(pts, tuple(RouteVehicle(f"v{i}", (50.0, 50.0)) for i in range(m)), objective="distance")
    params = replace(PlannerParams(), population=20, generations=30, elite=2, decomposition="joint", time_limit_s=limit)
    res = solve_routes(prob, params, seed=0, stop=StopRule(_Clock(), use_all_time=True))
    assert res.stopped == "time limit"
    assert sorted(p for r in res.routes for p in r.order) == list(range(120))
    assert len(calls) > 20
    if wide is not None:
        assert len(rounds) == 1
        # SPEND_DEVIATION until the pace is known, then `wide` times that for half the time, then
        # falling to nearly 0 (the clock moves the same at each chunk: half the chunks, less the GA's)
        assert calls[0] == pytest.approx(SV.SPEND_DEVIATION, rel=0.01)
        assert calls[1] == pytest.approx(wide * SV.SPEND_DEVIATION, rel=0.05)
        assert calls[1:len(calls) * 2 // 5] == [calls[1]] * (len(calls) * 2 // 5 - 1)
        assert calls[len(calls) * 3 // 5] < 0.9 * calls[1]
        assert all(b <= a + 1e-12 for a, b in zip(calls[1:], calls[2:]))
        assert calls[-1] < 0.05 * calls[1]
    else:
        assert len(rounds) > 1
        assert set(calls) == {SV.ILS_DEVIATION}


def improving_chain(D, Ds, seq, splits, closed, empty_ok, moves=S.CHAIN_MOVES):
    """An ejection chain out of the first longest route (numpy, every chain of up to ``moves``
    points through distinct routes, each route taking its point at its shortest place) that leaves
    every route it changes below that route's length and lowers the (longest, sum), else None
    (``empty_ok`` False: a route of one point keeps it)."""
    m = Ds.shape[0]
    bounds = [0, *[int(s) for s in splits], len(seq)]
    routes = [list(seq[bounds[k]:bounds[k + 1]]) for k in range(m)]

    def length(k, r):
        if not r:
            return 0.0
        legs = [Ds[k, r[0]]] + [D[a, b] for a, b in zip(r[:-1], r[1:])] + ([Ds[k, r[-1]]] if closed else [])
        return float(sum(legs))

    old = [length(k, r) for k, r in enumerate(routes)]
    w = int(np.argmax(old))
    top, total = old[w], sum(old)
    if not empty_ok and len(routes[w]) <= 1:
        return None

    def grow(chain, given, new):  # chain: routes so far; given: the point the last one gives away
        for b in range(m):
            if b in chain:
                continue
            rest = [routes[b]] + [routes[b][:j] + routes[b][j + 1:] for j in range(len(routes[b]))]
            for j, r in enumerate(rest):
                val = min(length(b, r[:q] + [given] + r[q:]) for q in range(len(r) + 1))
                if val >= top - 1e-9:
                    continue
                vals = {**new, b: val}
                if j == 0:
                    others = [old[k] for k in range(m) if k not in vals]
                    new_max = max(others + list(vals.values()))
                    new_sum = total + sum(v - old[k] for k, v in vals.items())
                    if new_max < top - 1e-9 or (new_max <= top + 1e-9 and new_sum < total - 1e-9):
                        return chain + [b]
                elif len(chain) < moves:
                    found = grow(chain + [b], routes[b][j - 1], vals)
                    if found:
                        return found
        return None

    for i, u in enumerate(routes[w]):
        rest = routes[w][:i] + routes[w][i + 1:]
        if length(w, rest) < top - 1e-9:
            found = grow([w], u, {w: length(w, rest)})
            if found:
                return found
    return None


@pytest.mark.parametrize("closed,empty_ok", [(False, True), (True, True), (False, False)])
def test_after_ejection_chains_no_chain_out_of_the_longest_route_improves(closed, empty_ok):
    """12 points (every other point a neighbour, so every route is near) and 6 vehicles: after one
    kick with chains, no chain a brute force finds shortens the routes; without them, some do."""
    found_with, found_without = [], []
    for seed in range(8):
        for chain, found in ((True, found_with), (False, found_without)):
            w = Walk(12, 6, seed=seed, closed=closed, own_starts=True, empty_ok=empty_ok)
            w.run(1, chain=chain)
            assert_valid(w.best_seq, w.best_spl, w.n, empty_ok)
            assert w.best == pytest.approx(w.longest(w.best_seq, w.best_spl), rel=1e-9)
            found.append(improving_chain(w.D, w.Ds, w.best_seq, w.best_spl, closed, empty_ok))
    assert found_with == [None] * 8
    assert any(f is not None and len(f) > 2 for f in found_without)


@pytest.mark.parametrize("n,m,chain,deviation", [(50, 16, True, "CHAIN_DEVIATION"), (50, 4, False, "ILS_DEVIATION"),
                                                 (120, 16, False, "ILS_DEVIATION"),
                                                 (100, 5, True, "SPEND_DEVIATION")])
def test_only_small_problems_with_many_vehicles_walk_with_ejection_chains(monkeypatch, n, m, chain, deviation):
    """The timed walk's chains (CHAIN_ROUTES): at most SMALL_POINTS points and more than
    FEW_VEHICLES vehicles; without a time limit to spend the compiled walk is not used at all.
    Its threshold: CHAIN_DEVIATION with chains, unless routes are long (LONG_ROUTES points a
    vehicle: 100 x 5), else ILS_DEVIATION."""
    from dataclasses import replace

    from missionplan.routing import RouteVehicle, RoutingProblem, StopRule, solve_routes
    from missionplan.routing import solve as SV
    from missionplan.scenario import PlannerParams

    flags, deviations = [], []
    walk = S.walk

    def spy_walk(*a):
        flags.append(a[19])  # chain
        deviations.append(a[16])
        return walk(*a)

    monkeypatch.setattr(S, "walk", spy_walk)
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 100, (n, 2))
    prob = RoutingProblem(pts, tuple(RouteVehicle(f"v{i}", tuple(rng.uniform(0, 100, 2))) for i in range(m)),
                          objective="distance")
    params = replace(PlannerParams(), population=10, generations=5, elite=2, decomposition="joint", time_limit_s=1.0)
    res = solve_routes(prob, params, seed=0, stop=StopRule(_Clock(), use_all_time=True))
    assert sorted(p for r in res.routes for p in r.order) == list(range(n))
    assert flags and set(flags) == {chain}
    assert set(deviations) == {getattr(SV, deviation)}
    assert SV.CHAIN_DEVIATION != SV.ILS_DEVIATION
    flags.clear()
    res = solve_routes(prob, replace(params, time_limit_s=None), seed=0)
    assert sorted(p for r in res.routes for p in r.order) == list(range(n)) and flags == []

"""The router's memory at scale: float32 costs above a size threshold (agreeing with float64 to
float32's rounding, with the reported figures measured again in float64), neighbour lists a
block at a time, a sub-problem's costs read in place, and what routing allocates besides them."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from missionplan.routing import costs, float32, solve
from missionplan.routing.costs import build_cost_matrix
from missionplan.routing.problem import RouteVehicle, RoutingProblem
from missionplan.routing.solve import neighbour_lists, solve_routes
from missionplan.scenario import load_scenario
from test_routing_costs import water_points as shared_water_points

ROOT = Path(__file__).resolve().parents[2]
F32_EPS = 2.0**-24  # float32's relative rounding


@pytest.fixture(scope="module")
def irregular():
    return load_scenario(ROOT / "examples" / "irregular.toml")


def water_points(water, n, seed):
    return shared_water_points(water, n, np.random.default_rng(seed))


def build(sc, pts, **kw):
    return build_cost_matrix(pts, [o.polygon for o in sc.obstacles], area=sc.area.polygon,
                             margin_nmi=sc.planner.safety_margin_nmi, **kw)


def polyline(path) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(path), axis=0), axis=1).sum())


def test_the_threshold_keeps_the_examples_in_float64():
    assert float32.cost_dtype(float32.FLOAT32_NODES) == np.float64  # the largest example has ~1,300 nodes
    assert float32.cost_dtype(float32.FLOAT32_NODES + 1) == np.float32


def test_float32_costs_agree_with_float64_and_exact_costs_are_the_flown_paths(irregular):
    pts = water_points(irregular.water, 500, seed=11)
    wide = build(irregular, pts)
    narrow = build(irregular, pts, dtype=np.float32)
    assert wide.cost.dtype == np.float64 and narrow.cost.dtype == np.float32
    # The detours are found in float64 and only stored rounded: the same legs, costs within rounding.
    assert np.array_equal(wide.straight, narrow.straight)
    assert np.array_equal(wide._last_corner, narrow._last_corner)
    finite = np.isfinite(wide.cost)
    assert np.array_equal(finite, np.isfinite(narrow.cost))
    assert np.all(np.abs(narrow.cost[finite] - wide.cost[finite]) <= F32_EPS * wide.cost[finite])
    blocked = np.argwhere(~wide.straight & finite)
    assert len(blocked) > 1000
    for i, j in list(blocked[::97]) + [(0, 1), (3, 7)]:
        # by hand: the polyline through the corners flown, independent of either table
        flown = polyline([pts[i], *narrow.leg(i, j), pts[j]])
        assert narrow.exact_cost(i, j) == pytest.approx(flown, abs=1e-9)
        assert narrow.exact_cost(i, j) == pytest.approx(wide.cost[i, j], rel=1e-12)
    pen = build(irregular, pts, mode="penalty", alpha=5.0, dtype=np.float32)
    i, j = blocked[0]
    assert pen.exact_cost(i, j) == pytest.approx(5.0 * np.linalg.norm(pts[i] - pts[j]), rel=1e-12)


def test_neighbour_lists_in_blocks_equal_a_full_sort(monkeypatch):
    rng = np.random.default_rng(5)
    n, extra, k = 203, 3, 12
    D = np.round(rng.uniform(0, 50, size=(n, n + extra)), 1)  # ties on purpose
    monkeypatch.setattr(solve, "BLOCK_PAIRS", 1000)  # 4 rows a block, the last one short
    got = neighbour_lists(D, k)
    # the whole table at once, as the router did before (so the examples' routes stay the same)
    d = D[:, :n].copy()
    np.fill_diagonal(d, np.inf)
    part = np.argpartition(d, k - 1, axis=1)[:, :k]
    whole = np.take_along_axis(part, np.argsort(np.take_along_axis(d, part, axis=1), axis=1, kind="stable"), axis=1)
    assert np.array_equal(got, whole)
    for i in range(n):  # by hand: the k cheapest others, cheapest first; the wide columns ignored
        row = np.where(np.arange(n) == i, np.inf, D[i, :n])
        assert i not in got[i] and len(set(got[i])) == k
        assert np.array_equal(row[got[i]], np.sort(row)[:k])
    assert np.array_equal(neighbour_lists(np.ascontiguousarray(D[:, :n]), k), got)


def _problem(sc, pts, vehicles=2):
    starts = [tuple(pts[0] + 0.01), tuple(pts[1] + 0.01)]
    vs = tuple(RouteVehicle(f"v{k}", starts[k % 2], speed_kn=4.0) for k in range(vehicles))
    return RoutingProblem(pts, vs, tuple(o.polygon for o in sc.obstacles), area=sc.area.polygon,
                          safety_margin_nmi=sc.planner.safety_margin_nmi, objective="distance")


def test_float32_routes_report_lengths_measured_in_float64(irregular, monkeypatch):
    """Forced below its threshold, the float32 path routes (the GA's float32 kernels compiled for
    this): every point once, and each route's length and cost are its flown path's, in float64."""
    pts = water_points(irregular.water, 120, seed=3)
    problem = _problem(irregular, pts)
    params = replace(irregular.planner, routing="paper", local_search=False, generations=20, population=16,
                     elite=2, time_limit_s=None, restarts=1)
    monkeypatch.setattr(float32, "FLOAT32_NODES", 50)
    res = solve_routes(problem, params, seed=2)
    seen = np.sort(np.concatenate([r.order for r in res.routes]))
    assert np.array_equal(seen, np.arange(len(pts)))
    for r in res.routes:
        assert r.length_nmi == pytest.approx(polyline(r.path_xy), abs=1e-9)
        assert r.cost == pytest.approx(r.lead_nmi + polyline(r.path_xy), abs=1e-9)  # not rounded to float32


def test_routing_holds_little_besides_the_cost_matrix(irregular, monkeypatch):
    """tracemalloc: one sub-problem of n points routes on its cost matrix's own rows (11 bytes a
    pair in float64, no copy); the neighbour lists and the GA add O(n).  Before, a copy of the
    costs (8 bytes a pair) and the neighbour lists' copy and partition (16) came on top."""
    monkeypatch.setattr(costs, "BLOCK_PAIRS", 20_000)  # blocks far smaller than the matrix, as at scale
    monkeypatch.setattr(solve, "BLOCK_PAIRS", 20_000)
    n = 900
    pts = water_points(irregular.water, n, seed=8)
    problem = _problem(irregular, pts)
    params = replace(irregular.planner, routing="paper", local_search=False, generations=2, population=8,
                     elite=1, time_limit_s=None, restarts=1, decomposition="joint")
    solve_routes(_problem(irregular, pts[:40]), params, seed=0)  # kernels loaded outside the count
    tracemalloc.start()
    try:
        solve_routes(problem, params, seed=0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    v = len(costs.prepare_obstacles(list(costs.with_area_outside(problem.obstacles, problem.area, 0.25)),
                                    problem.safety_margin_nmi).corners)
    assert peak < 12 * n * n + 12 * n * v + 2**23, peak / (n * n)


def test_a_normal_run_compiles_no_float32_kernel():
    """In a fresh process, routing a problem below the threshold leaves every kernel with its one
    float64 signature: the float32 variants are compiled only for a problem that large."""
    code = textwrap.dedent("""
        import numpy as np
        import shapely
        from missionplan.routing import _kernels as K, _search_kernels as S, _visibility as V, float32
        from missionplan.routing.problem import RouteVehicle, RoutingProblem
        from missionplan.routing.solve import solve_routes
        from missionplan.scenario import PlannerParams
        pts = np.random.default_rng(1).uniform(-9, 9, size=(60, 2))
        pts = pts[~shapely.contains_xy(shapely.box(-2, -2, 2, 2), pts[:, 0], pts[:, 1])]
        problem = RoutingProblem(pts, (RouteVehicle("a", (-9.5, 0.0)), RouteVehicle("b", (9.5, 0.0))),
                                 (shapely.box(-1, -1, 1, 1),), safety_margin_nmi=0.1, objective="distance")
        solve_routes(problem, PlannerParams(generations=5, population=8, elite=1), seed=0)
        counts = {len(d.signatures) for s in (K.KERNELS, S.KERNELS, V.KERNELS) for d, _ in s.kernels}
        print(sorted(counts), sorted(float32._ready))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[0] == "[1] []", out.stdout

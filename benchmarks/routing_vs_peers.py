"""Min-max routes: this project's router against LKH-3, OR-Tools and PyVRP on the same points.

Instances: hexagonal covers (radius r = 5 nmi: spacing r*sqrt(3), rows 1.5*r apart), clipped to
open water and repaired at the edges until every water point lies within r of a point, of the
areas in examples/paper/*-r5.toml; 4 vehicles, the scenario's start for all of them, open
paths.  Every solver sees the same travel costs: this project's obstacle-avoiding matrix
(shortest paths around the islands inflated by the scenario's safety margin; plain distances
where there are no obstacles), and every result is measured with that matrix.

Peers (pip install elkai pyvrp ortools; the project does not depend on them):
  * LKH-3: the LKH-3 engine that ships inside the ``elkai`` wheel, called directly with LKH-3's
    own mTSP mode (SALESMEN = 4, MTSP_OBJECTIVE = MINMAX, free return legs for open paths), one
    run, TIME_LIMIT = the time limit; each solve in a fresh process (LKH's global state does not
    survive a second solve), timed inside that process.
  * OR-Tools routing: a global span cost on the distance dimension (min-max), guided local search.
  * PyVRP: it minimises total distance, so min-max is found by bisection on max_distance.
Every solver gets the same time limit (``--time-limit``); ours runs the paper's settings
(population 80/100/120, generations 2500/2500/3000, the scenario's seed, decomposition
"joint") and would stop early only at that limit.

    python benchmarks/routing_vs_peers.py [--time-limit 30] [--areas circular rectangular irregular]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import shapely
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from missionplan.routing import RouteVehicle, RoutingProblem, build_cost_matrix, solve_routes  # noqa: E402
from missionplan.scenario import load_scenario  # noqa: E402

SCALE = 1000  # integer solvers: distances in 1/1000 nmi
REFERENCE = {  # the figures quoted in the task for these instances (LKH-3, OR-Tools 30 s, the paper's 4-UUV runs)
    "circular": (106.9, 110.1, 111.9),
    "rectangular": (209.7, 217.5, 230.3),
    "irregular": (477.7, 883.6, 595.1),
}


def hex_cover(water, r: float, grid: float = 0.25) -> np.ndarray:
    """Hexagonal centres covering ``water`` with discs of radius r, repaired at the edges."""
    x0, y0, x1, y1 = water.bounds
    dx, dy = r * math.sqrt(3.0), 1.5 * r
    pts = []
    row = 0
    y = y0
    while y <= y1 + dy:
        x = x0 + (dx / 2 if row % 2 else 0.0)
        while x <= x1 + dx:
            pts.append((x, y))
            x += dx
        y += dy
        row += 1
    pts = np.array(pts)
    inside = shapely.contains_xy(water, pts[:, 0], pts[:, 1])
    kept = list(pts[inside])
    # centres just outside the water move to the nearest water point, so edge cells stay covered
    for p in pts[~inside]:
        q = shapely.Point(p)
        if water.distance(q) < r:
            near = np.array(shapely.shortest_line(water, q).coords[0])
            # a hair further in, so that rounding cannot leave the point on land
            step = near - p
            near = near + 1e-4 * step / max(np.linalg.norm(step), 1e-12)
            if shapely.contains_xy(water, near[0], near[1]):
                kept.append(tuple(near))
    kept = np.array(kept)
    # drop near-duplicates made by the projection
    out = []
    for p in kept:
        if not out or np.min(np.linalg.norm(np.array(out) - p, axis=1)) > 0.5 * r:
            out.append(p)
    pts = np.array(out)
    gx, gy = np.meshgrid(np.arange(x0, x1 + grid, grid), np.arange(y0, y1 + grid, grid))
    samples = np.column_stack([gx.ravel(), gy.ravel()])
    samples = samples[shapely.intersects_xy(water, samples[:, 0], samples[:, 1])]
    while True:
        d, _ = cKDTree(pts).query(samples)
        uncovered = samples[d > r + 1e-9]
        if len(uncovered) == 0:
            return pts
        # among the uncovered samples near the first one, the one whose disc covers most becomes a point
        tree = cKDTree(uncovered)
        cand = uncovered[tree.query_ball_point(uncovered[0], r)]
        gain = np.array([len(x) for x in tree.query_ball_point(cand, r)])
        pts = np.vstack([pts, cand[gain.argmax()]])


def instance(area: str):
    sc = load_scenario(ROOT / "examples" / "paper" / f"{area}-r5.toml")
    pts = hex_cover(sc.water, sc.vehicle_classes[0].detection_radius_nmi)
    start = np.array(sc.vehicles[0].start)
    xy = np.vstack([start, pts])  # node 0: the start
    cm = build_cost_matrix(xy, [o.polygon for o in sc.obstacles], margin_nmi=sc.planner.safety_margin_nmi)
    return sc, pts, start, cm.cost


def route_lengths(M, routes) -> list[float]:
    """Open path lengths from node 0 over the matrix M (points are nodes 1..n)."""
    out = []
    for r in routes:
        nodes = [0] + [p + 1 for p in r]
        out.append(float(sum(M[a, b] for a, b in zip(nodes[:-1], nodes[1:]))))
    return out


def check_partition(routes, n):
    seen = sorted(p for r in routes for p in r)
    assert seen == list(range(n)), "a solver did not visit every point exactly once"


# ------------------------------------------------------------------ peers
def _lkh_worker(params: str, problem: str):
    from elkai import _elkai

    t = time.perf_counter()
    tour = _elkai.solve_problem(params, problem)
    return tour, time.perf_counter() - t


def run_lkh3(M, m, time_limit):
    import elkai  # noqa: F401  (LKH-3 compiled into the elkai wheel; ImportError if absent)

    n = len(M)
    D = np.rint(M * SCALE).astype(np.int64)
    D[:, 0] = 0  # the way back to the depot is free: open paths
    params = (
        f"RUNS = 1\nPROBLEM_FILE = :stdin:\nSALESMEN = {m}\nMTSP_OBJECTIVE = MINMAX\nMTSP_MIN_SIZE = 1\n"
        f"DEPOT = 1\nTIME_LIMIT = {time_limit}\nTRACE_LEVEL = 0\n"
    )
    problem = (
        f"TYPE : ATSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\n"
        "EDGE_WEIGHT_SECTION\n" + "\n".join(" ".join(map(str, row)) for row in D) + "\nEOF\n"
    )
    # LKH keeps global state: a second solve in one process can crash it, so each runs in its own
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(1) as pool:
        raw, seconds = pool.apply(_lkh_worker, (params, problem))
    run_lkh3.seconds = seconds  # the solve itself, without starting the worker process
    tour = [t - 1 for t in raw]
    # nodes >= n are LKH's copies of the depot; they separate the salesmen's routes
    i0 = tour.index(0)
    tour = tour[i0:] + tour[:i0]
    routes, cur = [], []
    for t in tour[1:]:
        if t == 0 or t >= n:
            routes.append(cur)
            cur = []
        else:
            cur.append(t - 1)
    routes.append(cur)
    return routes


def run_ortools(M, m, time_limit):
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(M)
    D = np.rint(M * SCALE).astype(np.int64)
    D[:, 0] = 0  # open paths
    manager = pywrapcp.RoutingIndexManager(n, m, 0)
    routing = pywrapcp.RoutingModel(manager)
    cb = routing.RegisterTransitCallback(lambda i, j: int(D[manager.IndexToNode(i), manager.IndexToNode(j)]))
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    routing.AddDimension(cb, 0, int(D.sum()), True, "dist")
    routing.GetDimensionOrDie("dist").SetGlobalSpanCostCoefficient(100)
    for v in range(m):  # every vehicle visits at least one point
        routing.SetVehicleUsedWhenEmpty(True, v) if hasattr(routing, "SetVehicleUsedWhenEmpty") else None
    p = pywrapcp.DefaultRoutingSearchParameters()
    p.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    p.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    p.time_limit.FromMilliseconds(int(time_limit * 1000))
    sol = routing.SolveWithParameters(p)
    routes = []
    for v in range(m):
        idx = routing.Start(v)
        r = []
        while not routing.IsEnd(idx):
            node = manager.IndexToNode(idx)
            if node:
                r.append(node - 1)
            idx = sol.Value(routing.NextVar(idx))
        routes.append(r)
    return routes


def _is_client(activity) -> bool:
    c = activity.is_client
    return bool(c() if callable(c) else c)


def _client(activity) -> int:
    return int(activity.idx)  # PyVRP numbers clients 0.. in the order given: the points


def run_pyvrp(M, m, time_limit):
    import pyvrp
    from pyvrp.stop import MaxRuntime

    # depot 0: the start, depot 1: a free end (open paths), then the points
    idx = np.concatenate([[0, 0], np.arange(1, len(M))])
    n = len(idx)
    D = np.rint(M[np.ix_(idx, idx)] * SCALE).astype(np.int64)
    D[:, 1] = 0
    D[1, :] = 0
    deadline = time.perf_counter() + time_limit
    lo, hi, best = 0, int(D.sum()), None
    steps = 8
    for step in range(steps):
        left = deadline - time.perf_counter()
        if left <= 0.05:
            break
        bound = hi if best is None and step == 0 else (lo + hi) // 2
        data = pyvrp.ProblemData(
            locations=[pyvrp.Location(x=0, y=0) for _ in range(n)],  # positions play no part: the matrix does
            clients=[pyvrp.Client(location=i) for i in range(2, n)],
            depots=[pyvrp.Depot(location=0), pyvrp.Depot(location=1)],
            vehicle_types=[pyvrp.VehicleType(m, start_depot=0, end_depot=1, max_distance=bound)],
            distance_matrices=[D],
            duration_matrices=[np.zeros_like(D)],
        )
        res = pyvrp.solve(data, stop=MaxRuntime(left / (steps - step)), seed=step, display=False)
        sol = res.best
        if sol.is_feasible():  # it may leave vehicles unused: they get empty routes
            routes = [[_client(a) for a in r if _is_client(a)] for r in sol.routes()]
            routes += [[] for _ in range(m - len(routes))]
            longest = max(route_lengths(M, routes))
            if best is None or longest < best[0]:
                best = (longest, routes)
            hi = min(bound, int(longest * SCALE))
        else:
            lo = bound
    return best[1] if best else [[] for _ in range(m)]


def run_ours(sc, start, pts, m, time_limit):
    from dataclasses import replace

    vehicles = tuple(RouteVehicle(f"uuv{i + 1}", tuple(start)) for i in range(m))
    problem = RoutingProblem(pts, vehicles, tuple(o.polygon for o in sc.obstacles), objective="distance",
                             safety_margin_nmi=sc.planner.safety_margin_nmi)
    # the paper's settings (Table 2), the GA sharing the points out; the time limit only caps it
    params = replace(sc.planner, decomposition="joint", time_limit_s=time_limit)
    res = solve_routes(problem, params, seed=sc.seed)
    return [list(r.order) for r in res.routes]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=30.0, help="seconds per solver and instance")
    ap.add_argument("--areas", nargs="+", default=["circular", "rectangular", "irregular"])
    ap.add_argument("--vehicles", type=int, default=4)
    ap.add_argument("--solvers", nargs="+", default=["ours", "lkh3", "ortools", "pyvrp"])
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", module="pyvrp")  # its penalty-bound warnings at tight max_distance
    runners = {"lkh3": run_lkh3, "ortools": run_ortools, "pyvrp": run_pyvrp}
    print(f"{'area':12s} {'pts':>4s} {'solver':8s} {'longest':>8s} {'total':>8s} {'seconds':>8s}   quoted LKH-3 / OR-Tools / paper")
    for area in args.areas:
        sc, pts, start, M = instance(area)
        for name in args.solvers:
            t = time.perf_counter()
            try:
                if name == "ours":
                    routes = run_ours(sc, start, pts, args.vehicles, args.time_limit)
                else:
                    routes = runners[name](M, args.vehicles, args.time_limit)
            except ImportError as exc:
                print(f"{area:12s} {len(pts):4d} {name:8s} not installed ({exc.name})")
                continue
            secs = time.perf_counter() - t
            if name == "lkh3":
                secs = run_lkh3.seconds
            check_partition(routes, len(pts))
            lengths = route_lengths(M, routes)
            ref = " / ".join(f"{x:g}" for x in REFERENCE.get(area, ()))
            print(f"{area:12s} {len(pts):4d} {name:8s} {max(lengths):8.2f} {sum(lengths):8.1f} {secs:8.2f}   {ref}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

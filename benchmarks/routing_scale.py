"""Min-max routing at scale: this project's router against PyVRP at equal time, in the same run.

Instances: ``n`` points drawn uniformly at random in a 100 x 100 square (seeded), ``m``
identical vehicles, Euclidean distances; either one common start (the centre of the square) or
one start per vehicle (drawn uniformly in the square as well); open paths (a route ends at its
last point) or closed (it returns to its own start).  The objective is the longest route.

Both solvers get the same wall-clock budget per case (``--time-limit``), measured around the
whole call (building the problem included), one after the other in the same process, so that
they see the same machine load; the load average is printed with the table.
  * ours: ``missionplan.routing.standalone.route_points`` (the default method, decomposition
    "joint"), spending the whole time limit (``StopRule(use_all_time=True)``, as
    ``missionplan route --time-limit`` does).
  * PyVRP (pip install pyvrp; the project does not depend on it) minimises total distance, so
    min-max is found by bisection on every vehicle type's max_distance, as in
    benchmarks/routing_vs_peers.py, each of its 8 steps with an equal share of the budget; integer
    distances in 1/1000 of a unit.  The bisection starts from PyVRP's own unconstrained solution
    (upper bound) and the larger of two lower bounds: the farthest point from its nearest start,
    and 95% of that solution's total divided among the vehicles.  Each step after the first starts
    from the best routes found so far (PyVRP's warm start), and each stops at its share of the
    deadline, its own set-up counted: PyVRP's ``MaxRuntime`` starts counting only after the
    solve has built its first solution (a local search from a random one, which at 2000 points
    takes tens of seconds on a loaded machine), so with a fresh start every step and
    ``MaxRuntime`` the bisection ran well past its budget.  What is left of an overrun is the
    first solve's set-up, which nothing can interrupt: ``s PyVRP`` shows it.
Every result is checked (every point visited exactly once, one route per vehicle) and measured
with the same float distances.  ``gap`` is (ours - PyVRP) / PyVRP of the mean longest route:
negative means ours is shorter.  Both may leave vehicles idle (no point; the
project's router does where that shortens the longest route): ``idle`` is the most vehicles each
left without a point in any seed, ours / PyVRP's.

    python benchmarks/routing_scale.py --time-limit 10 --seeds 0 1 \
        --points 50 200 1000 2000 5000 --vehicles 2 16 50
    python benchmarks/routing_scale.py --overrun --time-limit 10 --seeds 0 --points 2000 5000 --vehicles 2 16 50
        # ours only: how far past the time limit each case ends, and its set-up before the search
    python benchmarks/routing_scale.py --ours-only --time-limit 10 --seeds 0 1 2 3 --points 50 --vehicles 16
        # ours only: the longest route per seed, to set beside a PyVRP run's figures
    python benchmarks/routing_scale.py --curve --curve-budgets 2 5 10 20 30 --seeds 0 1
        # quality against time for 2000 points x 16 vehicles: a table and routing_scale_curve.png
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from missionplan.routing.float32 import FLOAT32_NODES, prepare_float32  # noqa: E402
from missionplan.routing.solve import StopRule, kernel_sets, prepare_routing  # noqa: E402
from missionplan.routing.standalone import route_points  # noqa: E402
from missionplan.scenario import PlannerParams  # noqa: E402

SIDE = 100.0
SCALE = 1000  # PyVRP works on integers: distances in 1/1000 of a unit
BISECTION_STEPS = 8


def make_instance(n: int, m: int, per_vehicle: bool, seed: int):
    """(points (n, 2), starts (m, 2)) for one case; the same seed gives the same points whatever m."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, SIDE, (n, 2))
    if per_vehicle:
        starts = np.random.default_rng([seed, m]).uniform(0, SIDE, (m, 2))
    else:
        starts = np.tile([SIDE / 2, SIDE / 2], (m, 1))
    return pts, starts


def route_lengths(pts, starts, routes, closed: bool) -> list[float]:
    """Each vehicle's path length, recomputed from the coordinates."""
    out = []
    for s, r in zip(starts, routes):
        path = np.vstack([s, pts[list(r)]] + ([s[None, :]] if closed else []))
        out.append(float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()))
    return out


def check_routes(routes, n: int, m: int) -> None:
    assert len(routes) == m, f"{len(routes)} routes for {m} vehicles"
    seen = sorted(p for r in routes for p in r)
    assert seen == list(range(n)), "a solver did not visit every point exactly once"


# ------------------------------------------------------------------ solvers
def run_ours(pts, starts, closed: bool, time_limit: float, seed: int, progress=None):
    params = replace(PlannerParams(), decomposition="joint", time_limit_s=time_limit)
    res = route_points(pts, len(starts), starts=[tuple(s) for s in starts], closed=closed, seed=seed, params=params,
                       stop=StopRule(use_all_time=True), progress=progress)
    return [list(r.order) for r in res.routes]


def _pyvrp_routes(sol, m: int, vehicle_of_type):
    """One list of point indices per vehicle (unused vehicles get empty routes)."""
    from routing_vs_peers import _client, _is_client

    routes = [[] for _ in range(m)]
    taken = {t: list(v) for t, v in vehicle_of_type.items()}
    for r in sol.routes():
        vid = taken[r.vehicle_type()].pop(0)
        routes[vid] = [_client(a) for a in r if _is_client(a)]
    return routes


def _until(deadline: float):
    """A PyVRP stopping criterion: stop once ``deadline`` (perf_counter) has passed."""
    return lambda _best_cost: time.perf_counter() >= deadline


def _warm_start(pyvrp, data, routes, vehicle_start):
    """``routes`` (point indices per vehicle: PyVRP's client numbers) as a PyVRP solution of ``data``."""
    return pyvrp.Solution(data, [pyvrp.Route(data, list(r), int(vehicle_start[v])) for v, r in enumerate(routes) if r])


def run_pyvrp(pts, starts, closed: bool, time_limit: float, seed: int):
    import pyvrp

    m = len(starts)
    uniq, vehicle_start = np.unique(starts, axis=0, return_inverse=True)
    vehicle_start = vehicle_start.ravel()
    # locations: the starts, then (open paths) a free end every route may finish at, then the points
    nodes = [uniq] + ([] if closed else [uniq[:1]]) + [pts]
    xy = np.vstack(nodes)
    n_depots = len(xy) - len(pts)
    D = np.rint(np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2) * SCALE).astype(np.int64)
    if not closed:
        end = len(uniq)
        D[:, end] = 0
        D[end, :] = 0
    vehicle_of_type = {t: [int(v) for v in np.flatnonzero(vehicle_start == t)] for t in range(len(uniq))}
    deadline = time.perf_counter() + time_limit
    # a lower bound: the farthest point from its nearest start (there and back when closed)
    reach = np.linalg.norm(pts[:, None, :] - uniq[None, :, :], axis=2).min(axis=1).max() * (2 if closed else 1)
    lo, hi, best = int(reach * SCALE), int(D.sum()), None
    for step in range(BISECTION_STEPS):
        left = deadline - time.perf_counter()
        if left <= 0.05:
            break
        bound = hi if best is None and step == 0 else (lo + hi) // 2
        types = [pyvrp.VehicleType(len(vehicle_of_type[t]), start_depot=t, end_depot=t if closed else len(uniq),
                                   max_distance=bound) for t in range(len(uniq))]
        data = pyvrp.ProblemData(
            locations=[pyvrp.Location(x=0, y=0) for _ in range(len(xy))],  # the matrix carries the distances
            clients=[pyvrp.Client(location=n_depots + i) for i in range(len(pts))],
            depots=[pyvrp.Depot(location=i) for i in range(n_depots)],
            vehicle_types=types,
            distance_matrices=[D],
            duration_matrices=[np.zeros_like(D)],
        )
        init = None if best is None else _warm_start(pyvrp, data, best[1], vehicle_start)
        res = pyvrp.solve(data, stop=_until(time.perf_counter() + left / (BISECTION_STEPS - step)),
                          seed=seed * 100 + step, display=False, initial_solution=init)
        sol = res.best
        if sol.is_feasible():
            routes = _pyvrp_routes(sol, m, vehicle_of_type)
            lengths = route_lengths(pts, starts, routes, closed)
            longest = max(lengths)
            if step == 0:  # no route can be shorter than a fair share of the least total PyVRP found (less 5%)
                lo = max(lo, int(0.95 * sum(lengths) / m * SCALE))
            if best is None or longest < best[0]:
                best = (longest, routes)
            hi = min(bound, int(longest * SCALE))
        else:
            lo = bound
    return best[1] if best else None


SOLVERS = {"ours": run_ours, "pyvrp": run_pyvrp}


def measure(solver: str, n, m, closed, per_vehicle, seed, time_limit):
    pts, starts = make_instance(n, m, per_vehicle, seed)
    t = time.perf_counter()
    routes = SOLVERS[solver](pts, starts, closed, time_limit, seed)
    secs = time.perf_counter() - t
    if routes is None:
        return math.nan, secs, 0
    # our router returns every vehicle's route, an idle one's empty; PyVRP's unused vehicles get [] too
    check_routes(routes, n, m)
    return max(route_lengths(pts, starts, routes, closed)), secs, sum(1 for r in routes if not r)


def ours_only(args) -> None:
    """Ours alone over the grid's cases: the longest route per seed and their mean (to compare with
    a PyVRP run's figures without spending the CPU on PyVRP again)."""
    print(f"ours only; load average {os.getloadavg()[0]:.2f} at start; budget {args.time_limit:g} s per case; "
          f"seeds {' '.join(map(str, args.seeds))}", flush=True)
    print(f"{'points':>6s} {'veh':>4s} {'paths':6s} {'starts':8s} {'mean':>9s}  per seed", flush=True)
    for n, m, closed, per_vehicle in itertools.product(args.points, args.vehicles, args.closed, args.starts):
        if m > n:
            continue
        vals = [measure("ours", n, m, closed == "closed", per_vehicle == "each", seed, args.time_limit)[0]
                for seed in args.seeds]
        print(f"{n:6d} {m:4d} {closed:6s} {per_vehicle:8s} {float(np.mean(vals)):9.2f}  "
              + " ".join(f"{v:.2f}" for v in vals) + f"  load {os.getloadavg()[0]:.2f}", flush=True)


def grid(args) -> list[tuple]:
    rows = []
    print(f"load average {os.getloadavg()[0]:.2f} at start; budget {args.time_limit:g} s per solver and case; "
          f"seeds {' '.join(map(str, args.seeds))}", flush=True)
    print(f"{'points':>6s} {'veh':>4s} {'paths':6s} {'starts':8s} {'ours':>9s} {'PyVRP':>9s} {'gap':>7s} "
          f"{'s ours':>7s} {'s PyVRP':>7s} {'load':>5s} {'idle':>5s}", flush=True)
    for n, m, closed, per_vehicle in itertools.product(args.points, args.vehicles, args.closed, args.starts):
        if m > n:
            continue
        res = {s: [] for s in SOLVERS}
        secs = {s: [] for s in SOLVERS}
        idle = {s: 0 for s in SOLVERS}
        for seed in args.seeds:
            for s in SOLVERS:
                v, sec, empty = measure(s, n, m, closed == "closed", per_vehicle == "each", seed, args.time_limit)
                res[s].append(v)
                secs[s].append(sec)
                idle[s] = max(idle[s], empty)
        idle = f"{idle['ours']}/{idle['pyvrp']}"
        a, b = float(np.mean(res["ours"])), float(np.mean(res["pyvrp"]))
        row = (n, m, closed, "common" if per_vehicle == "common" else "each", a, b, (a - b) / b,
               max(secs["ours"]), max(secs["pyvrp"]), os.getloadavg()[0], idle)
        rows.append(row)
        print(f"{row[0]:6d} {row[1]:4d} {row[2]:6s} {row[3]:8s} {a:9.2f} {b:9.2f} {100 * row[6]:+6.2f}% "
              f"{row[7]:7.1f} {row[8]:7.1f} {row[9]:5.2f} {idle:>5s}", flush=True)
    lost = [r for r in rows if r[6] > 0]
    print(f"ours shorter or equal in {len(rows) - len(lost)} of {len(rows)} cases" +
          ("" if not lost else "; behind in: " + ", ".join(f"{r[0]}x{r[1]} {r[2]} {r[3]} ({100 * r[6]:+.2f}%"
                                                           + f", idle ours/PyVRP {r[10]})"
                                                           for r in lost)))
    return rows


def overrun(args) -> None:
    """Ours only: how far the wall time of each case of the grid goes past ``--time-limit``, and the
    part of it spent before the search (the cost matrix and the problem's arrays, which do not look
    at the clock): the first progress report after the "travel costs" one marks the search's start."""
    print(f"time limit {args.time_limit:g} s, ours only; seeds {' '.join(map(str, args.seeds))}; "
          f"load average {os.getloadavg()[0]:.2f} at start", flush=True)
    print(f"{'points':>6s} {'veh':>4s} {'paths':6s} {'starts':8s} {'wall s':>7s} {'over s':>7s} {'set-up s':>8s} "
          f"{'CPU s':>6s} {'load':>5s}", flush=True)
    for n, m, closed, per_vehicle in itertools.product(args.points, args.vehicles, args.closed, args.starts):
        for seed in args.seeds:
            pts, starts = make_instance(n, m, per_vehicle == "each", seed)
            marks: list[float] = []

            def progress(done, total, text=""):
                if len(marks) < 2 and not (marks and text.startswith("travel costs")):
                    marks.append(time.perf_counter())

            t0, c0 = time.perf_counter(), time.process_time()
            routes = run_ours(pts, starts, closed == "closed", args.time_limit, seed, progress)
            wall = time.perf_counter() - t0
            check_routes(routes, n, m)
            setup = marks[1] - t0 if len(marks) > 1 else math.nan
            print(f"{n:6d} {m:4d} {closed:6s} {per_vehicle:8s} {wall:7.2f} {wall - args.time_limit:+7.2f} {setup:8.2f} "
                  f"{time.process_time() - c0:6.2f} {os.getloadavg()[0]:5.2f}", flush=True)


def curve(args) -> None:
    n, m = args.curve_case
    print(f"gap curve, {n} points x {m} vehicles, open paths, common start; seeds {' '.join(map(str, args.seeds))}; "
          f"load average {os.getloadavg()[0]:.2f} at start", flush=True)
    print(f"{'budget s':>8s} {'ours':>9s} {'PyVRP':>9s} {'gap':>7s} {'s ours':>7s} {'s PyVRP':>7s} {'load':>5s}",
          flush=True)
    table = []
    for budget in args.curve_budgets:
        runs = {s: [measure(s, n, m, False, False, seed, budget) for seed in args.seeds] for s in SOLVERS}
        a, b = (float(np.mean([r[0] for r in runs[s]])) for s in SOLVERS)
        ta, tb = (float(np.mean([r[1] for r in runs[s]])) for s in SOLVERS)
        table.append((budget, a, b, ta, tb))
        print(f"{budget:8g} {a:9.2f} {b:9.2f} {100 * (a - b) / b:+6.2f}% {ta:7.1f} {tb:7.1f} {os.getloadavg()[0]:5.2f}",
              flush=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array(table)
    fig, ax = plt.subplots(figsize=(6, 4))
    # against the seconds each really took: PyVRP's first solve may overrun a short budget
    ax.plot(t[:, 3], t[:, 1], "o-", label="missionplan")
    ax.plot(t[:, 4], t[:, 2], "s-", label="PyVRP (bisection on max_distance)")
    ax.set_xscale("log")
    ax.set_xlabel("seconds taken (budgets " + ", ".join(f"{b:g}" for b in t[:, 0]) + " s)")
    ax.set_ylabel(f"longest route, mean of {len(args.seeds)} seed(s)")
    ax.set_title(f"{n} uniform points, {m} vehicles, open paths, common start")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.png, dpi=120)
    print(f"-> {args.png}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per solver and case (default 10)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--points", type=int, nargs="+", default=[50, 200, 1000, 2000, 5000])
    ap.add_argument("--vehicles", type=int, nargs="+", default=[2, 16, 50])
    ap.add_argument("--closed", nargs="+", choices=("open", "closed"), default=["open", "closed"])
    ap.add_argument("--starts", nargs="+", choices=("common", "each"), default=["common", "each"])
    ap.add_argument("--curve", action="store_true", help="the gap curve instead of the grid")
    ap.add_argument("--overrun", action="store_true",
                    help="ours only: each case's wall time against --time-limit, and its set-up before the search")
    ap.add_argument("--ours-only", action="store_true",
                    help="ours only over the grid: the longest route per seed and the mean (no PyVRP run)")
    ap.add_argument("--curve-case", type=int, nargs=2, default=[2000, 16], metavar=("POINTS", "VEHICLES"))
    ap.add_argument("--curve-budgets", type=float, nargs="+", default=[2, 5, 10, 20, 30])
    ap.add_argument("--png", default="routing_scale_curve.png", help="where --curve writes its plot")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore", module="pyvrp")  # its penalty warnings at a tight max_distance
    try:
        import pyvrp  # noqa: F401
    except ImportError:
        print("PyVRP is not installed: pip install pyvrp (or the project's bench extra)", file=sys.stderr)
        return 2
    prepare_routing(PlannerParams())  # the kernels' compile (first run after an install) is not in a budget
    if max(args.points + [args.curve_case[0]]) + max(args.vehicles) > FLOAT32_NODES:  # nor that of their float32 variants
        prepare_float32(kernel_sets(PlannerParams(), obstacles=False))
    if args.overrun:
        overrun(args)
    elif args.ours_only:
        ours_only(args)
    elif args.curve:
        curve(args)
    else:
        grid(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())

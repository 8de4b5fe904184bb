"""Wall time of the router's independent work on a Dask cluster of 1 worker beside one of several,
in the same run: the bench's cases, and a multi-start route of 5000 points.

    python benchmarks/cluster_workers.py                      # 1 vs 2 workers (this machine has 2 cores)
    python benchmarks/cluster_workers.py --workers 1,2,4 --points 2000 --restarts 4

Each cluster is a real ``distributed.LocalCluster`` of worker processes (one thread each) on
127.0.0.1, driven as ``--scheduler`` drives a remote one (``client.get_executor()``).  Its
workers load the compiled kernels before the clock starts (that load is printed apart: a
cluster pays it once).  The same seeds give the same results on every cluster: the benchmark
checks that the routes and the bench's paths are identical across the columns.  More workers
than cores only share the cores: on this 2-core machine 2 workers is the honest maximum, and
other jobs on the machine take their part of the cores too (the load average is printed).
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import time
from dataclasses import replace

import numpy as np


def warm(client) -> float:
    """Every worker loads the routing kernels (numba's cache); returns the wall time."""
    from missionplan.routing import prepare_routing

    t = time.perf_counter()
    client.run(prepare_routing)
    return time.perf_counter() - t


def bench_work(executor, args):
    from missionplan.bench.runner import run_bench

    overrides = {"population": args.bench_population, "generations": args.bench_generations, "elite": 2}
    t = time.perf_counter()
    res = run_bench(args.bench_instances, args.bench_runs, executor, seed=1, planner_overrides=overrides)
    for f in res.failures:
        print(f"  bench case {f.case.key}: {f.error}", file=sys.stderr)
    # a failed case (a plan refused) counts as done work; the same cases must fail on every cluster
    outcome = [(r.case.key, r.paths) for r in res.results] + [(f.case.key, f.error) for f in res.failures]
    return time.perf_counter() - t, len(res.results) + len(res.failures), len(res.failures), sorted(outcome)


def route_work(executor, args):
    from missionplan.routing import route_points
    from missionplan.scenario import PlannerParams

    pts = np.random.default_rng(args.seed).uniform(0, 100, (args.points, 2))
    params = replace(PlannerParams(), decomposition="joint", generations=args.generations,
                     population=args.population, elite=2, restarts=args.restarts)
    t = time.perf_counter()
    result = route_points(pts, args.vehicles, params=params, seed=args.seed, executor=executor)
    return time.perf_counter() - t, result.longest_nmi, [r.order for r in result.routes]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", default="1,2", help="cluster sizes to compare (default 1,2)")
    ap.add_argument("--points", type=int, default=5000)
    ap.add_argument("--vehicles", type=int, default=8)
    ap.add_argument("--restarts", type=int, default=4, help="starts of the route (default 4)")
    ap.add_argument("--generations", type=int, default=10, help="GA generations of each start (default 10)")
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=2, help="rounds of every cluster size, taking turns (medians)")
    ap.add_argument("--bench-instances", default="extended", help="the bench's selection (default extended)")
    ap.add_argument("--bench-runs", type=int, default=1)
    ap.add_argument("--bench-population", type=int, default=16)
    ap.add_argument("--bench-generations", type=int, default=30)
    args = ap.parse_args()

    import distributed

    sizes = [int(s) for s in args.workers.split(",")]
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    runs = {n: [] for n in sizes}
    first, same = None, True
    for round_ in range(args.repeat):  # the sizes take turns, so that a change of the machine's load hits each
        for n in sizes:
            # silence_logs: the workers' own "Compute Failed" tracebacks for the cases the planner
            # refuses (the bench records them, and this prints them once, below)
            with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                          dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL) as cluster, \
                    distributed.Client(cluster) as client:
                client.wait_for_workers(n)
                load_s = warm(client)
                ex = client.get_executor()
                b_s, b_cases, b_failed, b_paths = bench_work(ex, args)
                r_s, r_longest, r_orders = route_work(ex, args)
            runs[n].append((load_s, b_s, b_cases, r_s, r_longest, b_failed))
            if first is None:
                first = (b_paths, r_orders)
            else:
                same &= first == (b_paths, r_orders)
            print(f"  round {round_ + 1}, {n} worker(s): kernels {load_s:.1f} s, bench {b_s:.1f} s, route {r_s:.1f} s, "
                  f"load average {os.getloadavg()[0]:.1f}", file=sys.stderr)
    rows = {n: tuple(statistics.median(r[k] for r in runs[n]) for k in range(6)) for n in sizes}
    base = sizes[0]
    print(f"\nmedians of {args.repeat} round(s); each round runs every cluster size in turn")
    print(f"\n| work | {' | '.join(f'{n} worker(s)' for n in sizes)} | speed-up {base} → {sizes[-1]} |")
    print(f"|---|{'---|' * len(sizes)}---|")
    print(f"| kernel load (once per cluster) | {' | '.join(f'{rows[n][0]:.1f} s' for n in sizes)} | |")
    print(f"| bench: {rows[base][2]:.0f} cases ({args.bench_instances}, {args.bench_runs} run, population "
          f"{args.bench_population}, {args.bench_generations} generations) | "
          f"{' | '.join(f'{rows[n][1]:.1f} s' for n in sizes)} | {rows[base][1] / rows[sizes[-1]][1]:.2f}× |")
    print(f"| route: {args.points} points, {args.vehicles} vehicles, {args.restarts} starts of {args.generations} "
          f"generations (population {args.population}) | {' | '.join(f'{rows[n][3]:.1f} s' for n in sizes)} | "
          f"{rows[base][3] / rows[sizes[-1]][3]:.2f}× |")
    print(f"\nbench cases refused by the planner (the same on every cluster): {rows[base][5]:.0f}; "
          f"longest route {rows[base][4]:.3f}; results identical on every cluster: {'yes' if same else 'NO'}; "
          f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

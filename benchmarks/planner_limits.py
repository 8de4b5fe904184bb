"""The figures behind missionplan/limits.py: the preflight's estimates beside what the planner did.

Each case runs in a fresh process (so its peak memory is its own): the preflight's estimate of
the detection points, the routing memory and the cost matrix's segment tests, then the real
layout and routing (a short GA: the memory and the cost matrix do not depend on it), with the
points laid out, the CPU seconds and the peak RSS.  CPU seconds, not wall time, since the
machine's two cores are shared.

    python benchmarks/planner_limits.py [--cases square-r2 square-r1 ...] [--generations 50]

Cases: ``square-rR`` a 60 x 60 nmi square at detection radius R; ``islets-N`` N islets 18 m
across on a grid in the same square (radius 5); ``coast-N`` a square whose north coast is a
random walk of N vertices (radius 5).  The vehicles are given no geofence and room for any
mission (max_fence_vertices = 0, max_mission_items = 65535): the limits measured are the planner's.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DEFAULT_CASES = ["square-r2", "square-r1", "square-r0.5", "islets-100", "islets-200", "coast-2000"]


def scenario_tables(case: str, generations: int) -> dict:
    import numpy as np

    kind, _, arg = case.partition("-")
    square = [[0.0, 0.0], [0.0, 60.0], [60.0, 60.0], [60.0, 0.0]]
    d = {"name": case.replace(".", "_"), "seed": 1, "origin": {"lat": 20.0, "lon": 115.0}, "area": {"polygon": square},
         # the planner's limits are measured here, not a vehicle's: no fence, room for any mission
         "vehicle_classes": [{"name": "uuv", "count": 2, "detection_radius_nmi": 5.0, "speed_kn": 4.0,
                              "max_fence_vertices": 0, "max_mission_items": 65535}],
         "start": {"position": [0.5, 0.5]},
         "planner": {"generations": generations, "population": 40, "elite": 4},
         "value_map": {"uniform": 1.0, "cell_size": 1.0}}
    if kind == "square":
        d["vehicle_classes"][0]["detection_radius_nmi"] = float(arg[1:])
    elif kind == "islets":
        n = int(arg)
        g = math.ceil(math.sqrt(n))
        step = 58.0 / g
        d["obstacles"] = [{"name": f"i{i}", "polygon": [[1 + (i % g + 0.5) * step, 1 + (i // g + 0.5) * step],
                                                       [1.01 + (i % g + 0.5) * step, 1 + (i // g + 0.5) * step],
                                                       [1 + (i % g + 0.5) * step, 1.01 + (i // g + 0.5) * step]]}
                          for i in range(n)]
    elif kind == "coast":
        n = int(arg)
        rng = np.random.default_rng(0)
        ys = 55.0 + np.cumsum(rng.normal(0.0, 0.3, n))
        ys += 55.0 - ys.mean()
        xs = np.linspace(60.0, 0.0, n)
        d["area"] = {"polygon": [[0.0, 0.0], [60.0, 0.0]] + np.column_stack([xs, ys]).tolist()}
        d["value_map"] = {"uniform": 1.0, "cell_size": 1.0, "origin": [0.0, 0.0]}
    else:
        raise SystemExit(f"unknown case {case!r}")
    return d


def child(case: str, generations: int) -> dict:
    from missionplan.layout import make_layout
    from missionplan.preflight import preflight
    from missionplan.routing import route_scenario
    from missionplan.scenario import scenario_from_dict

    sc = scenario_from_dict(scenario_tables(case, generations), f"{case}.toml")
    pre = preflight(sc)
    cpu0 = time.process_time()
    layout = make_layout(pre.scenario)
    cpu1 = time.process_time()
    route_scenario(pre.scenario, layout)
    cpu2 = time.process_time()
    return {"case": case, "points_estimate": pre.points, "points": len(layout.points), "corners": pre.corners,
            "routing_bytes_estimate": pre.routing_bytes, "tests_estimate": pre.visibility_tests,
            "layout_cpu_s": cpu1 - cpu0, "routing_cpu_s": cpu2 - cpu1,
            "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=DEFAULT_CASES)
    ap.add_argument("--generations", type=int, default=50)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.generations)))
        return 0
    gib = 2.0**30
    print(f"{'case':<12} {'points est':>10} {'laid out':>9} {'corners':>8} {'routing est':>11} {'peak RSS':>9} "
          f"{'tests est':>10} {'layout CPU':>10} {'routing CPU':>11} {'tests/s':>8}")
    for case in args.cases:
        out = subprocess.run([sys.executable, __file__, "--child", case, "--generations", str(args.generations)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            print(f"{case:<12} failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rate = r["tests_estimate"] / max(r["routing_cpu_s"], 1e-9)
        print(f"{case:<12} {r['points_estimate']:>10,} {r['points']:>9,} {r['corners']:>8,} "
              f"{r['routing_bytes_estimate'] / gib:>9.2f} G {r['peak_rss_bytes'] / gib:>7.2f} G "
              f"{r['tests_estimate']:>10.2g} {r['layout_cpu_s']:>9.1f}s {r['routing_cpu_s']:>10.1f}s {rate:>8.2g}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

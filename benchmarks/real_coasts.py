"""Whole plans on real coastlines: time and memory per stage, each plan in a fresh process.

The scenarios are the real-coast examples (examples/mergui.toml: the Mergui Archipelago, 106
pieces of land in 60 x 60 nmi, at r 5 / 7 and, examples/mergui-r1.toml, at r 1 / 1.5;
examples/paros.toml; examples/maine.toml).  Each is planned in its own Python process (so the
peak resident memory is that plan's) after one warm-up plan that loads numba's compiled
kernels from their cache (compiling them is a one-off, excluded as the issue asks).  Per plan
it prints the wall time of each stage and the process's CPU time and peak RSS:

* preflight: the checks and estimates `validate` prints, the starts' fences fitted (missionplan.preflight);
* reach: the free water's pieces, pockets and the margins that open them (missionplan.reach);
* layout: the default structured layout and its coverage proof (reach excluded);
* costs: the obstacle-avoiding cost matrices (visibility graph) of the router;
* GA: the rest of routing (the genetic algorithm and local search);
* fence: each vehicle's geofence fitted to its firmware around its route, and proven;
* missions, write (files and maps).

    python benchmarks/real_coasts.py [--scenarios mergui mergui-r1 paros maine] [--no-plots]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {
    "mergui": ROOT / "examples" / "mergui.toml",
    "mergui-r1": ROOT / "examples" / "mergui-r1.toml",
    "paros": ROOT / "examples" / "paros.toml",
    "maine": ROOT / "examples" / "maine.toml",
}
WARM_UP = ROOT / "tests" / "data" / "charts" / "antiparos.toml"


def run_one(path: str, out: str, plots: bool) -> dict:
    """In the child: plan ``path`` stage by stage and report the figures as JSON."""
    sys.path.insert(0, str(ROOT))
    from missionplan import load_scenario
    from missionplan import reach as reach_mod
    from missionplan.layout import make_layout
    from missionplan.missions import build_mission
    from missionplan.fence import check_routes_inside
    from missionplan.pipeline import Plan, VehiclePlan
    from missionplan.preflight import fit_fences, preflight
    from missionplan.regions import classify_regions
    from missionplan.routing import route_scenario, solve

    def rss_mb() -> float:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

    sec, peak = {}, {}
    t0 = time.perf_counter()
    sc = load_scenario(path)
    sec["load"] = time.perf_counter() - t0
    t = time.perf_counter()
    sc = preflight(sc).scenario
    sec["preflight"] = time.perf_counter() - t
    # the reach analysis, timed on its own, is then handed to make_layout as done
    t = time.perf_counter()
    regions = classify_regions(sc)
    reach = reach_mod.check_reach(sc, regions)
    sec["reach"] = time.perf_counter() - t
    peak["reach"] = rss_mb()
    real_check = reach_mod.check_reach
    import missionplan.layout as layout_pkg

    layout_pkg.check_reach = lambda *_a, **_k: reach
    t = time.perf_counter()
    layout = make_layout(sc)
    sec["layout"] = time.perf_counter() - t
    peak["layout"] = rss_mb()
    layout_pkg.check_reach = real_check
    cost_s = [0.0]
    real_build = solve.build_cost_matrix

    def timed_build(*a, **k):
        t1 = time.perf_counter()
        try:
            return real_build(*a, **k)
        finally:
            cost_s[0] += time.perf_counter() - t1

    solve.build_cost_matrix = timed_build
    t = time.perf_counter()
    routing = route_scenario(sc, layout)
    total = time.perf_counter() - t
    sec["costs"] = cost_s[0]
    sec["GA"] = total - cost_s[0]
    peak["routing"] = rss_mb()
    t = time.perf_counter()
    by_name = {r.name: r for r in routing.routes}
    fences, notes = fit_fences(sc, {name: r.path_xy for name, r in by_name.items()})
    fence_of = {name: f for names, f in fences for name in names}
    for v in sc.vehicles:
        check_routes_inside(fence_of[v.name], [(v.name, by_name[v.name].path_xy)])
    sec["fence"] = time.perf_counter() - t
    peak["fence"] = rss_mb()
    t = time.perf_counter()
    vehicles = tuple(VehiclePlan(v, by_name[v.name], build_mission(
        sc, v, by_name[v.name].path_xy, by_name[v.name].kinds,
        fence=(fence_of[v.name].polygons, fence_of[v.name].circles))) for v in sc.vehicles)
    sec["missions"] = time.perf_counter() - t
    result = Plan(sc, layout, routing, vehicles, sc.seed, notes=tuple(notes))
    t = time.perf_counter()
    result.write(out, plots=plots)
    sec["write"] = time.perf_counter() - t
    peak["write"] = rss_mb()
    cpu = resource.getrusage(resource.RUSAGE_SELF)
    items = [len(v.mission.items) + (1 if v.mission.has_home_item else 0) for v in vehicles]
    fence = [sum(len(p.vertices) for p in v.mission.fence_polygons) + len(v.mission.fence_circles) for v in vehicles]
    return {
        "seconds": sec, "wall": time.perf_counter() - t0, "cpu": cpu.ru_utime + cpu.ru_stime, "peak_mb": peak,
        "points": len(layout.points), "vehicles": len(vehicles), "islands": len(sc.obstacles),
        "coverage": layout.coverage.fraction, "verified": layout.coverage.verified,
        "left_out_nmi2": layout.coverage.left_out_nmi2, "pockets": len(reach.pockets),
        "longest_nmi": result.longest_path_nmi, "max_items": max(items), "fence_items": max(fence),
        "unfenced": max(len(f.unfenced) for _, f in fences),
    }


def child(path: Path, plots: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, __file__, "--child", str(path), str(Path(tmp) / "out")] + ([] if plots else ["--no-plots"])
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=dict(os.environ))
    if proc.returncode != 0:
        raise SystemExit(f"{path.name}: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--no-plots", action="store_true", help="skip the maps when writing")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(run_one(args.child[0], args.child[1], not args.no_plots)))
        return 0
    t = time.perf_counter()
    child(WARM_UP, plots=False)  # numba's kernels loaded (compiled, on a first run) before any timing
    print(f"warm-up plan {WARM_UP.name}: {time.perf_counter() - t:.1f} s (numba cache loaded or compiled)",
          file=sys.stderr)
    load = os.getloadavg()[0]
    print(f"load average at start {load:.1f} on {os.cpu_count()} cores\n")
    stages = ("preflight", "reach", "layout", "costs", "GA", "fence", "missions", "write")
    print("| scenario | land | points | vehicles | " + " | ".join(stages) + " | whole plan (wall) | CPU | peak RSS "
          "| coverage | left out | max items | fence items (islands unfenced) |")
    print("|" + "---|" * (len(stages) + 11))
    for name in args.scenarios:
        r = child(SCENARIOS[name], plots=not args.no_plots)
        s = r["seconds"]
        cov = f"{100 * r['coverage']:.2f}%{' verified' if r['verified'] else ''}"
        left = f"{r['left_out_nmi2']:.2f} nmi² ({r['pockets']} pockets)" if r["pockets"] else "0"
        print(f"| {name} | {r['islands']} | {r['points']} | {r['vehicles']} | "
              + " | ".join(f"{s[k]:.1f} s" for k in stages)
              + f" | {r['wall']:.1f} s | {r['cpu']:.1f} s | {max(r['peak_mb'].values()):.0f} MB | {cov} | {left} | "
                f"{r['max_items']} | {r['fence_items']} ({r['unfenced']}) |")
        print(f"    peak RSS after each stage (MB): " + ", ".join(f"{k} {v:.0f}" for k, v in r["peak_mb"].items()),
              file=sys.stderr)
    print(f"\nload average at end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

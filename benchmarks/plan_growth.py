"""Growth of the whole plan: time and peak memory of each stage against points and vehicles.

The scenario is the irregular example (examples/irregular.toml: a 120 x 120 nmi sea area, three
islands, high- and low-value water) scaled up: both detection radii are divided by
s = sqrt(N / 165), so the default layout puts about N detection points (184 at s = 1, 675 at
s = 2, 2643 at s = 4); the vehicles are split evenly between the two classes, and each may hold
65535 mission items (a few vehicles get thousands of points, more than ArduSub's 655; the
preflight would refuse them otherwise).  Every case is one
whole ``missionplan.plan`` (then ``Plan.write`` with its maps) in a fresh Python process, after a
warm-up plan that loads numba's compiled kernels, so the peak memory is that case's own.

Stages, each timed inside the real run (the functions are wrapped, not called a second time):

* layout:   ``make_layout`` without its coverage proof (regions, reach, lattices, minimax, repair);
* coverage: the coverage proof ``check_coverage`` (dense samples and the exact disc-union test);
* costs:    the router's obstacle-avoiding cost matrices (``build_cost_matrix``);
* routing:  the rest of ``route_scenario`` (GA and local search), with the budget given below;
* missions: MAVLink missions and geofences;  write: the files and maps.

Memory per stage is the peak resident set sampled every 5 ms while the stage runs, less the
resident set when the plan began (imports and kernels loaded): what the stage itself holds.
The fitted exponent of a stage is the slope of a least-squares line through log(value) against
log(points) (or log(vehicles)): 1 is linear, 2 quadratic.  The machine may be shared: the load
average at each case's start and end is printed beside it, and "CPU s" is the process's CPU time
(the wall time a loaded machine stretches).

    python benchmarks/plan_growth.py [--points 200 500 1000 2000 5000 10000]
        [--vehicles 2 4 10 25 50 100] [--vehicle-points 1000]
        [--generations 100] [--population 40] [--png plan_growth.png] [--targets]

The routing budget of the sweep is fixed (``--generations``, ``--population``), so the routing
column measures how the cost of one generation grows.  ``--targets`` also plans, with the
example's own planner settings and ``planner.time_limit_s = --time-limit``, the issue's two
targets: a layout of 2600 points within 10 s, and a whole plan of 5000 points within 60 s and
1.5 GB.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "irregular.toml"
POINTS_AT_UNIT_SCALE = 165.0  # points ~ 165 s^2 when the radii are divided by s (fitted on s = 2, 4)
STAGES = ("layout", "coverage", "costs", "routing", "missions", "write")
SAMPLE_S = 0.005
TARGET_LAYOUT_POINTS, TARGET_LAYOUT_S = 2600, 10.0
TARGET_PLAN_POINTS, TARGET_PLAN_S, TARGET_PLAN_MB = 5000, 60.0, 1500.0


def scaled_scenario(points: int, vehicles: int, *, generations: int | None, population: int | None,
                    time_limit_s: float | None):
    """The irregular example with radii divided so that about ``points`` points are laid out and
    ``vehicles`` vehicles (half of each class)."""
    sys.path.insert(0, str(ROOT))
    from missionplan.scenario import scenario_from_dict

    data = tomllib.loads(EXAMPLE.read_text())
    s = math.sqrt(points / POINTS_AT_UNIT_SCALE)
    classes = data["vehicle_classes"]
    counts = [vehicles // len(classes) + (1 if i < vehicles % len(classes) else 0) for i in range(len(classes))]
    k = 0
    for cls, count in zip(classes, counts):
        cls["detection_radius_nmi"] = cls["detection_radius_nmi"] / s
        cls["count"] = count
        cls["names"] = [f"uuv{k + i + 1}" for i in range(count)]
        cls["max_mission_items"] = 65535  # a few vehicles with thousands of points each: more than ArduSub holds
        k += count
    planner = data.setdefault("planner", {})
    if generations is not None:
        planner["generations"] = generations
    if population is not None:
        planner["population"] = population
        planner["elite"] = min(planner.get("elite", 15), max(1, population // 8))
    if time_limit_s is not None:
        planner["time_limit_s"] = float(time_limit_s)
    data["name"] = f"irregular-{points}x{vehicles}"
    return scenario_from_dict(data, EXAMPLE)


class RssSampler:
    """The process's resident set, sampled on a thread; ``peak(t0, t1)`` is the largest sample in
    an interval (and the sample at its start, so a short stage is never empty)."""

    def __init__(self, period: float = SAMPLE_S):
        self.period = period
        self.samples: list[tuple[float, int]] = []
        self._stop = threading.Event()
        self._page = os.sysconf("SC_PAGE_SIZE")
        self._thread = threading.Thread(target=self._run, daemon=True)

    def rss(self) -> int:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * self._page

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.perf_counter(), self.rss()))
            self._stop.wait(self.period)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def peak(self, intervals) -> int:
        best = 0
        for t0, t1, *_ in intervals:
            inside = [r for t, r in self.samples if t0 <= t <= t1]
            before = [r for t, r in self.samples if t <= t0]
            best = max([best, *inside, *(before[-1:])])
        return best


def _wrap(module, name: str, intervals: list):
    real = getattr(module, name)

    def timed(*a, **k):
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return real(*a, **k)
        finally:
            intervals.append((t0, time.perf_counter(), c0, time.process_time()))

    setattr(module, name, timed)


def _minus(outer: list, inner: list) -> list:
    """The parts of the ``outer`` intervals not covered by any ``inner`` one."""
    out = []
    for a, b, *_ in outer:
        cur = a
        for c, d, *_ in sorted(inner):
            if d <= cur or c >= b:
                continue
            if c > cur:
                out.append((cur, c))
            cur = max(cur, d)
        if cur < b:
            out.append((cur, b))
    return out


def run_case(points: int, vehicles: int, generations, population, time_limit_s, plots: bool) -> dict:
    """In the child: one whole plan, timed and sampled stage by stage."""
    sys.path.insert(0, str(ROOT))
    import missionplan.layout as layout_pkg
    import missionplan.routing as routing_pkg
    from missionplan.pipeline import plan
    from missionplan.routing import solve

    sc = scaled_scenario(points, vehicles, generations=generations, population=population, time_limit_s=time_limit_s)
    # Everything the plan imports or loads, loaded before the baseline: a stage's memory is its own data
    import matplotlib.pyplot  # noqa: F401  (the maps)
    import missionplan.files  # noqa: F401
    import missionplan.maps  # noqa: F401
    from missionplan.routing import prepare_routing

    prepare_routing(sc.planner)
    spans = {k: [] for k in ("make_layout", "coverage", "route", "costs")}
    _wrap(layout_pkg, "make_layout", spans["make_layout"])
    _wrap(layout_pkg, "check_coverage", spans["coverage"])
    _wrap(routing_pkg, "route_scenario", spans["route"])
    _wrap(solve, "build_cost_matrix", spans["costs"])
    load0 = os.getloadavg()[0]
    with RssSampler() as rss, tempfile.TemporaryDirectory(prefix="plan_growth.") as tmp:
        base = rss.rss()
        t_plan, c_plan = time.perf_counter(), time.process_time()
        result = plan(sc, quiet=True)
        t_write, c_write = time.perf_counter(), time.process_time()
        result.write(Path(tmp) / "out", plots=plots)
        t_end, c_end = time.perf_counter(), time.process_time()
    intervals = {
        "layout": _minus(spans["make_layout"], spans["coverage"]),
        "coverage": spans["coverage"],
        "costs": spans["costs"],
        "routing": _minus(spans["route"], spans["costs"]),
        "missions": [(spans["route"][-1][1], t_write)],
        "write": [(t_write, t_end)],
    }
    seconds = {k: sum(iv[1] - iv[0] for iv in v) for k, v in intervals.items()}

    def cpu(name):
        return sum(c1 - c0 for _, _, c0, c1 in spans[name])

    cpu_s = {"layout": cpu("make_layout") - cpu("coverage"), "coverage": cpu("coverage"), "costs": cpu("costs"),
             "routing": cpu("route") - cpu("costs"), "missions": c_write - spans["route"][-1][3],
             "write": c_end - c_write}
    mb = {k: max(0.0, (rss.peak(v) - base) / 2**20) for k, v in intervals.items()}
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "points": len(result.layout.points), "vehicles": len(result.vehicles), "seconds": seconds, "mb": mb,
        "cpu": cpu_s, "plan_s": t_end - t_plan, "plan_cpu_s": c_end - c_plan, "peak_rss_mb": usage.ru_maxrss / 1024.0, "base_mb": base / 2**20,
        "cpu_s": usage.ru_utime + usage.ru_stime, "load": [load0, os.getloadavg()[0]],
        "verified": bool(result.layout.coverage.verified), "longest_nmi": result.longest_path_nmi,
    }


def child(points: int, vehicles: int, args, *, generations, population, time_limit_s=None) -> dict:
    cmd = [sys.executable, __file__, "--child", str(points), str(vehicles),
           "--child-budget", json.dumps([generations, population, time_limit_s])]
    if args.no_plots:
        cmd.append("--no-plots")
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}"
        raise SystemExit(f"case {points} points x {vehicles} vehicles failed: {tail}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def exponent(xs, ys) -> float:
    """Least-squares slope of log(y) against log(x) over the positive values (nan if fewer than 2)."""
    pairs = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x > 0 and y > 0]
    if len(pairs) < 2 or len({p[0] for p in pairs}) < 2:
        return math.nan
    n = len(pairs)
    mx = sum(p[0] for p in pairs) / n
    my = sum(p[1] for p in pairs) / n
    sxx = sum((p[0] - mx) ** 2 for p in pairs)
    return sum((p[0] - mx) * (p[1] - my) for p in pairs) / sxx


def print_table(title: str, key: str, rows: list[dict]) -> dict:
    print(f"\n{title}")
    head = ("| points | vehicles | " + " | ".join(f"{s} s" for s in STAGES) + " | whole s | CPU s | "
            + " | ".join(f"{s} MB" for s in STAGES) + " | peak RSS MB | load |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        print(f"| {r['points']} | {r['vehicles']} | "
              + " | ".join(f"{r['seconds'][s]:.2f}" for s in STAGES) + f" | {r['plan_s']:.1f} | {r['plan_cpu_s']:.1f} | "
              + " | ".join(f"{r['mb'][s]:.0f}" for s in STAGES)
              + f" | {r['peak_rss_mb']:.0f} | {r['load'][0]:.1f}-{r['load'][1]:.1f} |")
    xs = [r[key] for r in rows]

    def fit(values) -> float:
        return exponent(xs, values)

    fits = {s: {"wall": fit([r["seconds"][s] for r in rows]), "cpu": fit([r["cpu"][s] for r in rows]),
                "mb": fit([r["mb"][s] for r in rows])} for s in STAGES}
    fits["whole"] = {"wall": fit([r["plan_s"] for r in rows]), "cpu": fit([r["plan_cpu_s"] for r in rows]),
                     "mb": fit([r["peak_rss_mb"] - r["base_mb"] for r in rows])}

    def cell(v: float) -> str:
        return "–" if math.isnan(v) else f"{v:.2f}"

    print(f"| exponent vs {key} (wall, memory) | | " + " | ".join(cell(fits[s]["wall"]) for s in STAGES)
          + f" | {cell(fits['whole']['wall'])} | | " + " | ".join(cell(fits[s]["mb"]) for s in STAGES)
          + f" | {cell(fits['whole']['mb'])} | |")
    print(f"| exponent vs {key} (CPU) | | " + " | ".join(cell(fits[s]["cpu"]) for s in STAGES)
          + f" | | {cell(fits['whole']['cpu'])} | " + " | " * len(STAGES) + " | |")
    print("CPU seconds per stage: " + "; ".join(
        f"{r['points']}x{r['vehicles']}: " + " ".join(f"{r['cpu'][s]:.1f}" for s in STAGES) for r in rows))
    return fits


def plot(path: Path, sweeps: list[tuple[str, str, list[dict], dict]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(sweeps), figsize=(6.5 * len(sweeps), 9), squeeze=False)
    for col, (title, key, rows, fits) in enumerate(sweeps):
        xs = [r[key] for r in rows]
        for row, (what, unit) in enumerate((("seconds", "s"), ("mb", "MB"))):
            ax = axes[row][col]
            for i, s in enumerate(STAGES):
                ys = [max(r[what][s], 1e-3) for r in rows]
                slope = fits[s]["wall" if row == 0 else "mb"]
                label = f"{s} ({'–' if math.isnan(slope) else f'{slope:.2f}'})"
                ax.plot(xs, ys, "o-", color=f"C{i}", label=label)
                if row == 0:  # CPU seconds dashed: what a loaded machine does not stretch
                    cpu = [max(r["cpu"][s], 1e-3) for r in rows]
                    slope = fits[s]["cpu"]
                    ax.plot(xs, cpu, "x--", color=f"C{i}", alpha=0.6,
                            label=f"{s} CPU ({'–' if math.isnan(slope) else f'{slope:.2f}'})")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.xaxis.set_minor_formatter(plt.NullFormatter())
            ax.set_xlabel(key)
            ax.set_ylabel("wall (solid) and CPU (dashed) seconds" if row == 0 else f"memory held ({unit})")
            ax.set_title(f"{title}: {'time' if row == 0 else 'peak memory'} per stage (fitted exponent)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7, ncol=2 if row == 0 else 1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, nargs="*", default=[200, 500, 1000, 2000, 5000, 10000])
    ap.add_argument("--vehicles", type=int, nargs="*", default=[2, 4, 10, 25, 50, 100])
    ap.add_argument("--vehicle-points", type=int, default=1000, help="points of the vehicle sweep")
    ap.add_argument("--points-vehicles", type=int, default=4, help="vehicles of the points sweep")
    ap.add_argument("--generations", type=int, default=100, help="routing budget of the sweeps")
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--targets", action="store_true", help="also plan the issue's two targets")
    ap.add_argument("--time-limit", type=float, default=30.0, help="routing time limit (s) of the target plans")
    ap.add_argument("--png", type=Path, default=Path("plan_growth.png"))
    ap.add_argument("--no-plots", action="store_true", help="write the mission files without the maps")
    ap.add_argument("--child", nargs=2, type=int, help=argparse.SUPPRESS)
    ap.add_argument("--child-budget", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        g, p, tl = json.loads(args.child_budget)
        print(json.dumps(run_case(*args.child, g, p, tl, not args.no_plots)))
        return 0

    t = time.perf_counter()
    child(200, 2, args, generations=10, population=10)  # numba's kernels loaded (or compiled) before any timing
    print(f"warm-up plan: {time.perf_counter() - t:.1f} s", file=sys.stderr)
    print(f"load average at start {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; routing budget "
          f"{args.generations} generations x {args.population}; peak memory = resident set during the stage "
          "less the resident set when the plan began")
    budget = dict(generations=args.generations, population=args.population)
    sweeps = []
    if args.points:
        rows = []
        for n in args.points:
            rows.append(child(n, args.points_vehicles, args, **budget))
            print(f"  {rows[-1]['points']} points done ({rows[-1]['plan_s']:.1f} s)", file=sys.stderr)
        sweeps.append(("points", "points", rows,
                       print_table(f"Against points ({args.points_vehicles} vehicles)", "points", rows)))
    if args.vehicles:
        rows = []
        for m in args.vehicles:
            rows.append(child(args.vehicle_points, m, args, **budget))
            print(f"  {m} vehicles done ({rows[-1]['plan_s']:.1f} s)", file=sys.stderr)
        sweeps.append(("vehicles", "vehicles", rows,
                       print_table(f"Against vehicles (about {args.vehicle_points} points)", "vehicles", rows)))
    if sweeps:
        plot(args.png, sweeps)
        print(f"\nplot written to {args.png}")
    missed = []
    if args.targets:
        print(f"\nTargets (the example's planner settings, routing time limit {args.time_limit:g} s, 4 vehicles)")
        lay = child(TARGET_LAYOUT_POINTS, 4, args, generations=None, population=None, time_limit_s=args.time_limit)
        lay_s = lay["seconds"]["layout"] + lay["seconds"]["coverage"]
        ok = lay_s <= TARGET_LAYOUT_S
        lay_cpu = lay["cpu"]["layout"] + lay["cpu"]["coverage"]
        print(f"  layout of {lay['points']} points with its coverage proof: {lay_s:.1f} s ({lay_cpu:.1f} s CPU) "
              f"(target {TARGET_LAYOUT_S:g} s: {'met' if ok else 'MISSED'}; load {lay['load'][0]:.1f}-{lay['load'][1]:.1f})")
        missed += [] if ok else ["layout"]
        whole = child(TARGET_PLAN_POINTS, 4, args, generations=None, population=None, time_limit_s=args.time_limit)
        ok = whole["plan_s"] <= TARGET_PLAN_S and whole["peak_rss_mb"] <= TARGET_PLAN_MB
        print(f"  whole plan of {whole['points']} points: {whole['plan_s']:.1f} s ({whole['plan_cpu_s']:.1f} s CPU), peak RSS {whole['peak_rss_mb']:.0f} MB "
              f"(targets {TARGET_PLAN_S:g} s, {TARGET_PLAN_MB:g} MB: {'met' if ok else 'MISSED'}; "
              f"load {whole['load'][0]:.1f}-{whole['load'][1]:.1f}); stages: "
              + ", ".join(f"{s} {whole['seconds'][s]:.1f} s / {whole['mb'][s]:.0f} MB" for s in STAGES))
        missed += [] if ok else ["whole plan"]
    print(f"load average at end {os.getloadavg()[0]:.1f}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Layout speed: examples/irregular.toml (two value classes, three obstacles), default and
paper methods, plus the paper's three r = 5 areas and the irregular example scaled up to about
2600 points (``benchmarks/plan_growth.py``'s scaling).  Targets: the irregular example under 2 s,
the 2600-point layout under 10 s.

    python benchmarks/layout_speed.py [--repeat 3]

Prints the best and median wall time of ``make_layout`` (value classes, layout, and the
coverage proof included) per scenario and method, the median CPU time of the process (the
default lays out a class's pieces in threads, so CPU can exceed wall), and the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from missionplan import load_scenario  # noqa: E402
from missionplan.layout import make_layout  # noqa: E402
from plan_growth import TARGET_LAYOUT_POINTS, TARGET_LAYOUT_S, scaled_scenario  # noqa: E402

SCALED = f"irregular scaled to {TARGET_LAYOUT_POINTS} points"
CASES = [
    ("examples/irregular.toml", "default"),
    ("examples/irregular.toml", "paper"),
    ("examples/irregular.toml", "baseline"),
    ("examples/paper/circular-r5.toml", "default"),
    ("examples/paper/rectangular-r5.toml", "default"),
    ("examples/paper/irregular-r5.toml", "default"),
    ("examples/paper/irregular-r5.toml", "paper"),
    (SCALED, "default"),
]
TARGET_S = 2.0


def scenario(path: str):
    if path == SCALED:
        return scaled_scenario(TARGET_LAYOUT_POINTS, 4, generations=None, population=None, time_limit_s=None)
    return load_scenario(ROOT / path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    make_layout(load_scenario(ROOT / CASES[0][0]))  # warm up imports and caches
    medians = {}
    print(f"load average at start {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'scenario':38} {'method':9} {'points':>6} {'best s':>7} {'median s':>8} {'CPU s':>6} {'load':>8}")
    for path, method in CASES:
        sc = scenario(path)
        times, cpus, n = [], [], 0
        load0 = os.getloadavg()[0]
        for _ in range(args.repeat):
            t, c = time.perf_counter(), time.process_time()
            lay = make_layout(sc, method)
            times.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
            n = len(lay)
            assert lay.coverage.verified
        medians[path, method] = statistics.median(times), statistics.median(cpus)
        print(f"{path:38} {method:9} {n:>6} {min(times):>7.2f} {medians[path, method][0]:>8.2f} "
              f"{medians[path, method][1]:>6.2f} {load0:>3.1f}-{os.getloadavg()[0]:.1f}")
    worst_irregular = max(medians["examples/irregular.toml", m][0] for m in ("default", "paper"))
    verdict = "met" if worst_irregular < TARGET_S else "NOT met"
    print(f"irregular example, default and paper: median {worst_irregular:.2f} s (target < {TARGET_S:g} s): {verdict}")
    wall, cpu = medians[SCALED, "default"]
    verdict = "met" if wall < TARGET_LAYOUT_S else "NOT met"
    print(f"{SCALED}: median {wall:.2f} s, {cpu:.2f} s CPU (target < {TARGET_LAYOUT_S:g} s): {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Layout speed: examples/irregular.toml (two value classes, three obstacles), default and
paper methods, plus the paper's three r = 5 areas.  Target: the irregular example under 2 s.

    python benchmarks/layout_speed.py [--repeat 3]

Prints the best and median wall time of ``make_layout`` (value classes, layout, and the
coverage proof included) per scenario and method.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from missionplan import load_scenario  # noqa: E402
from missionplan.layout import make_layout  # noqa: E402

CASES = [
    ("examples/irregular.toml", "default"),
    ("examples/irregular.toml", "paper"),
    ("examples/irregular.toml", "baseline"),
    ("examples/paper/circular-r5.toml", "default"),
    ("examples/paper/rectangular-r5.toml", "default"),
    ("examples/paper/irregular-r5.toml", "default"),
    ("examples/paper/irregular-r5.toml", "paper"),
]
TARGET_S = 2.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    make_layout(load_scenario(ROOT / CASES[0][0]))  # warm up imports and caches
    worst_irregular = 0.0
    print(f"{'scenario':38} {'method':9} {'points':>6} {'best s':>7} {'median s':>8}")
    for path, method in CASES:
        sc = load_scenario(ROOT / path)
        times, n = [], 0
        for _ in range(args.repeat):
            t = time.perf_counter()
            lay = make_layout(sc, method)
            times.append(time.perf_counter() - t)
            n = len(lay)
            assert lay.coverage.verified
        print(f"{path:38} {method:9} {n:>6} {min(times):>7.2f} {statistics.median(times):>8.2f}")
        if path == "examples/irregular.toml" and method in ("default", "paper"):
            worst_irregular = max(worst_irregular, statistics.median(times))
    verdict = "met" if worst_irregular < TARGET_S else "NOT met"
    print(f"irregular example, default and paper: median {worst_irregular:.2f} s (target < {TARGET_S:g} s): {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

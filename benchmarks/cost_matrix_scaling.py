"""Build time of the obstacle-avoiding cost matrix as the number of points grows.

Points are drawn uniformly in the open water of examples/irregular.toml (three islands,
safety margin 0.25 nmi); each size is built three times and the best time is printed, with
how many legs needed a detour.

    python benchmarks/cost_matrix_scaling.py [--sizes 100 200 350 500 1000 2000] [--mode visibility|penalty]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from missionplan.routing.costs import build_cost_matrix  # noqa: E402
from missionplan.scenario import load_scenario  # noqa: E402


def water_points(water, n, rng):
    x0, y0, x1, y1 = water.bounds
    out = np.empty((0, 2))
    while len(out) < n:
        p = rng.uniform((x0, y0), (x1, y1), size=(2 * n, 2))
        out = np.vstack([out, p[shapely.contains_xy(water, p[:, 0], p[:, 1])]])
    return out[:n]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 200, 350, 500, 1000, 2000])
    ap.add_argument("--mode", choices=("visibility", "penalty"), default="visibility")
    ap.add_argument("--scenario", default=str(ROOT / "examples" / "irregular.toml"))
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    polys = [o.polygon for o in sc.obstacles]
    rng = np.random.default_rng(0)
    build_cost_matrix(water_points(sc.water, 10, rng), polys)  # imports and first calls out of the timing
    print(f"{'points':>7s} {'seconds':>8s} {'detoured legs':>14s}   ({args.mode}, {len(polys)} obstacles, margin "
          f"{sc.planner.safety_margin_nmi} nmi)")
    for n in args.sizes:
        pts = water_points(sc.water, n, rng)
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            cm = build_cost_matrix(pts, polys, margin_nmi=sc.planner.safety_margin_nmi, mode=args.mode,
                                   alpha=sc.planner.penalty_alpha)
            best = min(best, time.perf_counter() - t)
        detoured = int((~cm.straight).sum() // 2)
        print(f"{n:7d} {best:8.3f} {detoured:14d}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

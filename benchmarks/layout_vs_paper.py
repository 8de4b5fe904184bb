"""Detection points and single-vehicle path: the paper's method, its baseline and the
structured default, on the paper's three areas at radius 5 nmi (Tables 3-5).

    python benchmarks/layout_vs_paper.py [--seeds 5] [--spacings 1.0,0.6,0.4] [--runs 5]

For every layout: the number of points, whether coverage is proven complete, and the
single-vehicle path: an open path from the scenario's start through every point,
solved by LKH (the ``elkai`` package: ``pip install elkai``, a benchmark-only
dependency) on obstacle-aware distances (shortest paths around the obstacles over a
visibility graph of their vertices).  The paper's method and the baseline are random:
the median over ``--seeds`` seeds is shown, as the paper reports medians.

It also reproduces the paper's Figure 1 example (100 x 100 nmi, r = 5: 169 Poisson
points, 83 % coverage, 120 added by the Voronoi filling) and checks the targets:
(1) one spacing with >= 25 % fewer points and >= 15 % shorter path than the paper on
all three areas; (2) at spacing 1 at most 55 / 102 / 222 points.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import shapely
from scipy.sparse.csgraph import dijkstra

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from missionplan import load_scenario  # noqa: E402
from missionplan.bench.paper import PAPER  # noqa: E402
from missionplan.layout import make_layout  # noqa: E402
from missionplan.layout.common import ClassDomain  # noqa: E402
from missionplan.layout.coverage import covered_mask, grid_samples  # noqa: E402
from missionplan.layout.paper import voronoi_fill  # noqa: E402
from missionplan.layout.poisson import stratified_poisson_disk  # noqa: E402

AREAS = ("circular", "rectangular", "irregular")
TARGET_MAX_POINTS = {"circular": 55, "rectangular": 102, "irregular": 222}


def obstacle_distances(points: np.ndarray, obstacles: list) -> np.ndarray:
    """Shortest distances between points that go around the obstacles (visibility graph)."""
    n = len(points)
    if not obstacles:
        d = points[:, None, :] - points[None, :, :]
        return np.hypot(d[..., 0], d[..., 1])
    blocked_geom = shapely.union_all([o.buffer(-1e-6) for o in obstacles])
    corners = np.concatenate([np.asarray(o.buffer(1e-3, join_style="mitre").exterior.coords)[:-1] for o in obstacles])
    nodes = np.concatenate([points, corners])
    m = len(nodes)
    i, j = np.triu_indices(m, k=1)
    lines = shapely.linestrings(np.stack([nodes[i], nodes[j]], axis=1))
    shapely.prepare(blocked_geom)
    free = ~shapely.intersects(blocked_geom, lines)
    w = np.full((m, m), np.inf)
    length = np.hypot(*(nodes[i] - nodes[j]).T)
    w[i[free], j[free]] = length[free]
    w[j[free], i[free]] = length[free]
    np.fill_diagonal(w, 0.0)
    graph = np.where(np.isfinite(w), w, 0.0)
    return dijkstra(graph, directed=False, indices=np.arange(n))[:, :n]


def open_path_length(start, points: np.ndarray, obstacles: list, runs: int) -> float:
    """LKH on the asymmetric trick: returning to the start costs nothing, so the tour is an open path."""
    import elkai

    nodes = np.concatenate([np.asarray(start, dtype=float)[None, :], points])
    dist = obstacle_distances(nodes, obstacles)
    scaled = np.rint(dist * 1000).astype(np.int64)
    scaled[:, 0] = 0
    tour = elkai.DistanceMatrix(scaled.tolist()).solve_tsp(runs=runs)
    tour = tour[:-1] if tour[-1] == tour[0] else tour
    return float(sum(dist[a, b] for a, b in zip(tour[:-1], tour[1:])))


def figure1(seeds: int) -> dict:
    square = shapely.box(0, 0, 100, 100)
    samples = grid_samples(square, 0.25)
    domain = ClassDomain("all", 5.0, square, square)
    runs = []
    for seed in range(seeds):
        p = stratified_poisson_disk(square, 5.0, np.random.default_rng(seed), grid_factor=2.3)
        cov = float(covered_mask(samples, p, 5.0).mean())
        filled, added = voronoi_fill(p, domain, domain.design_radius, 1000, 0.125)
        runs.append((len(p), cov, added))
    return {
        "poisson_points": statistics.median(r[0] for r in runs),
        "poisson_coverage": round(statistics.median(r[1] for r in runs), 3),
        "voronoi_added": statistics.median(r[2] for r in runs),
        "paper": {"poisson_points": 169, "poisson_coverage": 0.83, "voronoi_added": 120},
    }


def measure(scenario, method: str, seed: int, spacing: float | None, runs: int) -> dict:
    t = time.perf_counter()
    layout = make_layout(scenario, method, seed=seed, spacing=spacing)
    layout_s = time.perf_counter() - t
    start = scenario.vehicles[0].start
    path = open_path_length(start, np.asarray(layout.points), [o.polygon for o in scenario.obstacles], runs)
    return {"points": len(layout), "verified": layout.coverage.verified, "path": round(path, 1),
            "layout_s": round(layout_s, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds for the random methods (median shown)")
    ap.add_argument("--spacings", default="1.0,0.6,0.4", help="layout_spacing values for the default method")
    ap.add_argument("--runs", type=int, default=5, help="LKH runs per path")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args(argv)
    ref = PAPER["results_single_vehicle"]
    spacings = [float(s) for s in args.spacings.split(",")]
    out: dict = {"figure1": figure1(args.seeds), "areas": {}}
    f1 = out["figure1"]
    print(f"Figure 1 example (100x100, r=5; paper 169 points, 83% coverage, +120): "
          f"{f1['poisson_points']} Poisson points, {100 * f1['poisson_coverage']:.1f}% coverage, "
          f"+{f1['voronoi_added']} by Voronoi filling (median of {args.seeds} seeds)")
    print(f"{'area':12} {'method':16} {'points':>7} {'path nmi':>9} {'vs paper pts':>13} {'vs paper path':>14} "
          f"{'verified':>8} {'layout s':>8}")
    for area in AREAS:
        sc = load_scenario(ROOT / "examples" / "paper" / f"{area}-r5.toml")
        paper_ref = ref[area]["proposed"]
        rows = {}
        for method in ("paper", "baseline"):
            res = [measure(sc, method, seed, None, args.runs) for seed in range(1, args.seeds + 1)]
            rows[method] = {
                "points": statistics.median(r["points"] for r in res),
                "path": round(statistics.median(r["path"] for r in res), 1),
                "verified": all(r["verified"] for r in res),
                "layout_s": round(statistics.median(r["layout_s"] for r in res), 2),
            }
        for sp in spacings:
            rows[f"default s={sp:g}"] = measure(sc, "default", sc.seed, sp, args.runs)
        out["areas"][area] = {"paper_reported": ref[area], "measured": rows}
        for name, r in rows.items():
            dp = 100 * (r["points"] / paper_ref["points"] - 1)
            dl = 100 * (r["path"] / paper_ref["path"] - 1)
            print(f"{area:12} {name:16} {r['points']:>7} {r['path']:>9.1f} {dp:>+12.1f}% {dl:>+13.1f}% "
                  f"{str(r['verified']):>8} {r['layout_s']:>8.2f}")
        print(f"{area:12} {'paper (reported)':16} {paper_ref['points']:>7} {paper_ref['path']:>9.1f}   "
              f"baseline reported {ref[area]['baseline']['points']} / {ref[area]['baseline']['path']}")
    # Targets
    ok1 = []
    for sp in spacings:
        name = f"default s={sp:g}"
        good = all(
            out["areas"][a]["measured"][name]["points"] <= 0.75 * ref[a]["proposed"]["points"]
            and out["areas"][a]["measured"][name]["path"] <= 0.85 * ref[a]["proposed"]["path"]
            and out["areas"][a]["measured"][name]["verified"]
            for a in AREAS
        )
        if good:
            ok1.append(sp)
    print(f"target 1 (>=25% fewer points and >=15% shorter path on all three): "
          f"{'met at spacing ' + ', '.join(f'{s:g}' for s in ok1) if ok1 else 'NOT met at the spacings tried'}")
    if 1.0 in spacings:
        pts = {a: out["areas"][a]["measured"]["default s=1"]["points"] for a in AREAS}
        ok2 = all(pts[a] <= TARGET_MAX_POINTS[a] for a in AREAS)
        print(f"target 2 (spacing 1: at most 55 / 102 / 222 points): "
              f"{pts['circular']} / {pts['rectangular']} / {pts['irregular']} -> {'met' if ok2 else 'NOT met'}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

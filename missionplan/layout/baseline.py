"""The paper's baseline layout: random sampling refined until coverage is complete
(the first stage of Wang et al., the paper's reference [40]).

Per value class, with r the serving radius:

1. random darts thrown uniformly into the class's placement water, each kept if it
   is at least r from the darts kept so far, until as many points are kept as discs
   of radius r it takes to match the water's area (area / (pi r^2)), or 30 darts per
   wanted point are spent;
2. refinement: while a coverage sample (grid of half a nautical mile plus the
   boundary every quarter) is uncovered, pick one such sample at random and add a
   random point within r of it (in open water);
3. the coverage check's own samples and the exact disc-union test confirm the result.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from .common import ClassDomain, Samples, ensure_covered, snap_into
from .coverage import covered_mask


def random_darts(domain: ClassDomain, rng: np.random.Generator, min_distance: float) -> np.ndarray:
    place = domain.place
    shapely.prepare(place)
    x0, y0, x1, y1 = place.bounds
    wanted = max(1, int(math.ceil(domain.water.area / (math.pi * domain.radius**2))))
    kept: list[np.ndarray] = []
    d2 = min_distance**2
    budget = 30 * wanted
    while len(kept) < wanted and budget > 0:
        batch = rng.uniform((x0, y0), (x1, y1), size=(64, 2))
        budget -= len(batch)
        batch = batch[shapely.contains_xy(place, batch[:, 0], batch[:, 1])]
        for p in batch:  # sequential: each dart is tested against the ones kept before it
            if not kept or (((np.asarray(kept) - p) ** 2).sum(axis=1) >= d2).all():
                kept.append(p)
                if len(kept) >= wanted:
                    break
    return np.asarray(kept, dtype=float).reshape(-1, 2)


def random_refine(points: np.ndarray, domain: ClassDomain, rng: np.random.Generator, samples: Samples) -> np.ndarray:
    rd = domain.design_radius
    pts = list(np.asarray(points, dtype=float).reshape(-1, 2))
    covered = covered_mask(samples.points, np.asarray(pts).reshape(-1, 2), rd)
    place = domain.place
    while not covered.all():
        unc = np.flatnonzero(~covered)
        iu = unc[int(rng.integers(len(unc)))]
        u = samples.points[iu]
        rad = rd * np.sqrt(rng.random(32))
        ang = rng.uniform(0, 2 * math.pi, 32)
        cand = u + np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
        ok = np.flatnonzero(shapely.contains_xy(place, cand[:, 0], cand[:, 1]))
        new = cand[ok[0]] if len(ok) else snap_into(place, u[None, :])[0]
        pts.append(new)
        hit = samples.tree.query_ball_point(new, rd)
        covered[hit] = True
        if not len(ok) and np.hypot(*(new - u)) > rd:
            covered[iu] = True  # no water within reach of this sample: the coverage check reports it
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def baseline_class_layout(domain: ClassDomain, planner, rng: np.random.Generator, grid_nmi: float):
    initial = random_darts(domain, rng, domain.radius)
    refined = random_refine(initial, domain, rng, Samples(domain, 0.5))
    final, fixed = ensure_covered(refined, domain, grid_nmi)
    return final, {"random": len(initial), "refine_added": len(refined) - len(initial), "fixed": fixed}

"""The paper's layout (Section 3.1): Poisson-disk sampling, then Voronoi gap filling.

Per value class, with r the radius of the serving vehicle class:

1. Poisson-disk samples of the class's placement water, pairwise at least r apart
   (the paper's r_min = r).  Table 2's "Poisson sampling grid factor" 2.3 is read as
   the area of the sampler's background-grid cells in units of r^2 (side r*sqrt(2.3)):
   stratified dart throwing puts at most one sample in each cell
   (:func:`stratified_poisson_disk`).  This is the reading that reproduces the paper's
   Figure 1 example: 100 x 100 nmi at r = 5 gives 169 samples, and the Voronoi
   filling adds about 120 more (paper: 169 and 120).  (A maximal Bridson sampling at
   r_min = r would give about 260 samples covering 99.8 % and leave little to fill;
   :func:`missionplan.layout.poisson.poisson_disk` is kept for comparison.)
2. Voronoi filling: the gap candidates are the Voronoi vertices of the class's
   points that lie in its water, plus points every grid/2 along every boundary of
   that water (coast, obstacles, seams with the other class) and its vertices --
   on a bounded, non-convex domain the point farthest from every sample is one of
   these (a Voronoi vertex inside, or where a Voronoi edge meets the boundary).  The
   candidate farthest from its nearest point is added (moved into the placement
   domain when it lies on the coast) while that distance exceeds r, for at most
   ``voronoi_fill_max_iterations`` rounds.
3. The coverage check's own samples and the exact disc-union test then confirm the
   result; whatever slivers between boundary samples remain are filled (counted in
   ``stats["fixed"]``, usually 0).
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.spatial import QhullError, Voronoi, cKDTree

from .common import ClassDomain, ensure_covered, snap_into
from .coverage import boundary_samples
from .poisson import stratified_poisson_disk


def voronoi_fill(points: np.ndarray, domain: ClassDomain, radius: float, max_iterations: int,
                 boundary_spacing: float) -> tuple[np.ndarray, int]:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    edge = boundary_samples(domain.water, boundary_spacing)
    water = domain.water
    shapely.prepare(water)
    added = 0
    for _ in range(max_iterations):
        cands = [edge]
        if len(pts) >= 4:
            try:
                v = Voronoi(pts).vertices
                v = v[shapely.intersects_xy(water, v[:, 0], v[:, 1])]
                cands.append(v)
            except QhullError:  # collinear or duplicate points: the boundary samples still work
                pass
        cand = np.concatenate(cands)
        if len(cand) == 0:
            break
        if len(pts) == 0:
            gap_i, gap = 0, np.inf
        else:
            dist, _ = cKDTree(pts).query(cand, k=1)
            gap_i = int(np.argmax(dist))
            gap = dist[gap_i]
        if gap <= radius:
            break
        new = snap_into(domain.place, cand[gap_i][None, :])
        pts = np.concatenate([pts, new])
        added += 1
    return pts, added


def paper_class_layout(domain: ClassDomain, planner, rng: np.random.Generator, grid_nmi: float):
    r = domain.radius
    rd = domain.design_radius
    initial = stratified_poisson_disk(domain.place, r, rng, grid_factor=planner.poisson_grid_factor,
                                      candidates=planner.poisson_candidates)
    filled, added = voronoi_fill(initial, domain, rd, planner.voronoi_fill_max_iterations, grid_nmi / 2)
    final, fixed = ensure_covered(filled, domain, grid_nmi)
    return final, {"poisson": len(initial), "voronoi_added": added, "fixed": fixed}

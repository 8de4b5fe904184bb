"""The default layout: rows fitted to the water (rings on round water), repaired at the
edges and pruned, per value class and per connected piece of its water.

Why rows: a single vehicle's path over a covering point set is driven by how many
sweeps it makes, not by how many points lie along a sweep.  So the layout spreads K
parallel rows evenly across the water's width and puts the points of neighbouring
rows half a step out of phase (a stretched hexagonal lattice).  With r the detection
radius and e the distance from the outermost rows to the edge of the water across
the rows:

* rows lie s = r + e apart and points a = 2 sqrt(r^2 - e^2) apart along a row: this
  is the widest spacing at which the staggered triangles between rows (circumradius
  (s^2 + a^2/4) / 2s) and the edge strips (e^2 + a^2/4) are covered;
* K rows fill a width W exactly when e = (W - (K - 1) r) / (K + 1).

``layout_spacing`` = sigma in (0, 1] sets the target edge offset e* = r (1 - sigma/2);
K is the fewest rows with e <= e*.  sigma = 1 is the hexagonal spacing (s = 1.5 r,
a = sqrt(3) r): the fewest points, and there K - 1 and K + 1 rows are tried too and
the fewest points win.  A lower sigma spreads the rows wider (up to s -> 2r as
sigma -> 0) and packs points closer along them: fewer rows, a shorter path, more
points; there the candidate with the shortest sweep path wins.

Round water (a piece that nearly fills its smallest enclosing circle) also gets
concentric rings: one ring per row the rule above would put across the radius, the
outermost following the coast, and a centre point.  Rings cannot be staggered (their
point counts differ), so each covers its own annulus whatever the others' rotation;
the annuli are chosen by dynamic programming for the fewest points.

Every candidate (orientation x row count x phase, plus rings) is clipped to the
water: points outside the placement water but within 0.6 r of the water are moved
to its nearest point (onto the coast, the obstacle edge or the seam
with the other value class), the others dropped; then uncovered water is repaired
greedily and points whose water others cover are pruned.  Candidates are ranked on
coarse samples; the best two are finished on the coverage check's own samples and
the exact disc-union test (slivers closed by moving a point where possible), and the
better one wins.

At the fewest-points setting (spacing 1) the clipped lattices with the fewest points
are also handed, unrepaired, to the minimax Lloyd iteration (:mod:`.minimax`): it
moves every point at once until each Voronoi cell lies within the radius, which
closes the gaps clipping leaves at the coast and the obstacles without adding
points, then drops points while that still works.  Its result wins when it has
fewer points than the finished lattices (irregular area, r = 5: 232 -> 219).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import shapely

from .common import (
    ClassDomain,
    Samples,
    ensure_covered,
    greedy_repair,
    polygons_of,
    prune,
    snap_into,
)
from .minimax import Work, compact, tighten

ANGLE_STEP_DEG = 15.0
SCREEN_KEEP = 6  # candidates repaired and pruned on coarse samples
FINALISTS = 2  # of those, finished on the fine samples and the exact check
SNAP_REACH = 0.6  # lattice points outside the water but within this many r of it are moved in
ROUND_FILL = 0.9  # a piece filling this much of its enclosing circle also gets rings
COARSE_GRID = 1.0  # nmi: sample grid on which candidates are ranked
# Lattices are built for a radius this much smaller than the design radius: at the exact
# critical spacing three discs meet in a single point, and rounding then leaves slivers.
LATTICE_SLACK = 0.002
TIGHTEN_STARTS = 3  # fewest points: clipped lattices handed to the minimax iteration
# Larger lattices are not handed to it: the whole lattice must relax at once, which takes more
# rounds the more points there are, each round costing every point's Voronoi cell.  On the
# irregular area with the radii divided by 3 and 4, pieces of 352-526 points closed their gaps,
# and every start on pieces of 919-926 points gave up (38-82 rounds, about 60 000 point-rounds each).
MINIMAX_MAX_POINTS = 700


@dataclass(frozen=True)
class Candidate:
    points: np.ndarray  # repaired and pruned on the coarse samples (what it was ranked on)
    raw: np.ndarray  # the clipped lattice before repair: the fine stage starts again from it
    family: str  # "rows" or "rings"
    angle: float  # row direction in radians (rings: 0)
    rows: int
    key: np.ndarray  # per point: a sort key giving the sweep order
    sweep_length: float  # length of that sweep order, nmi: the path estimate


def edge_offset_target(radius: float, spacing: float) -> float:
    return radius * (1.0 - spacing / 2.0)


def row_count(width: float, radius: float, spacing: float) -> int:
    e_target = edge_offset_target(radius, spacing)
    return max(1, int(math.ceil((width + radius - e_target) / (radius + e_target) - 1e-9)))


def row_geometry(width: float, radius: float, rows: int) -> tuple[float, float, float] | None:
    """(e, s, a) for ``rows`` rows across ``width``, or None if that many cannot cover it."""
    e = (width - (rows - 1) * radius) / (rows + 1)
    if rows == 1:
        e = width / 2.0
    if not (0.0 < e < radius):
        return None
    return e, radius + e, 2.0 * math.sqrt(radius * radius - e * e)


def ring_count(outer: float, radius: float, spacing: float) -> int:
    e_target = edge_offset_target(radius, spacing)
    return max(1, int(math.ceil((outer + radius) / (radius + e_target) - 1e-9)))


def _rotate(xy: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return xy @ np.array([[c, s], [-s, c]])  # rotates by +angle


def orientations(piece, radius: float) -> list[float]:
    """Row directions to try: a fan every 15 degrees plus the long edges of the piece."""
    angles = [math.radians(a) for a in np.arange(0.0, 180.0, ANGLE_STEP_DEG)]
    rings = [piece.exterior, *piece.interiors]
    edges = []
    for ring in rings:
        xy = np.asarray(ring.coords)
        d = np.diff(xy, axis=0)
        ln = np.hypot(d[:, 0], d[:, 1])
        for (dx, dy), L in zip(d, ln):
            if L >= 2 * radius:
                edges.append((L, math.atan2(dy, dx) % math.pi))
    mrr = shapely.minimum_rotated_rectangle(piece)
    if mrr.geom_type == "Polygon":
        xy = np.asarray(mrr.exterior.coords)
        dx, dy = xy[1] - xy[0]
        edges.append((math.inf, math.atan2(dy, dx) % math.pi))
    for _, a in sorted(edges, reverse=True)[:8]:
        if all(abs((a - b + math.pi / 2) % math.pi - math.pi / 2) > math.radians(3) for b in angles):
            angles.append(a)
    return angles


def _clip(points: np.ndarray, domain: ClassDomain, water) -> np.ndarray:
    """Keeps points in the placement water; moves those whose disc reaches water into it."""
    if len(points) == 0:
        return points
    inside = shapely.intersects_xy(domain.place, points[:, 0], points[:, 1])
    out = points[inside]
    rest = points[~inside]
    if len(rest):
        dist = shapely.distance(water, shapely.points(rest))
        rest = rest[dist < domain.design_radius * SNAP_REACH]
        if len(rest):
            out = np.concatenate([out, snap_into(domain.place, rest)])
    return out


def _sweep_length(points: np.ndarray, key: np.ndarray) -> float:
    if len(points) < 2:
        return 0.0
    p = points[np.lexsort(key.T[::-1])]
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def _row_keys(points: np.ndarray, angle: float, row_y: np.ndarray) -> np.ndarray:
    """Sweep order of a row layout: by row, alternating direction along the rows."""
    q = _rotate(points, -angle)
    row = np.abs(q[:, 1][:, None] - row_y[None, :]).argmin(axis=1)
    along = np.where(row % 2 == 0, q[:, 0], -q[:, 0])
    return np.column_stack([row, along])


def _ring_keys(points: np.ndarray, centre: np.ndarray, ring_rho: np.ndarray) -> np.ndarray:
    d = points - centre
    rho = np.hypot(d[:, 0], d[:, 1])
    ring = np.abs(rho[:, None] - ring_rho[None, :]).argmin(axis=1)
    ang = np.arctan2(d[:, 1], d[:, 0])
    along = np.where(ring % 2 == 0, ang, -ang)
    return np.column_stack([ring, along])


def row_candidates(piece, domain: ClassDomain, spacing: float):
    """Raw (unrepaired) row lattices: yields (points, angle, rows, row_y)."""
    r = domain.design_radius * (1.0 - LATTICE_SLACK)
    for angle in orientations(piece, domain.radius):
        rot = _rotate(np.asarray(piece.exterior.coords), -angle)
        x0, y0 = rot.min(axis=0)
        x1, y1 = rot.max(axis=0)
        width, length = y1 - y0, x1 - x0
        k0 = row_count(width, r, spacing)
        ks = (k0 - 1, k0, k0 + 1) if spacing >= 1.0 else (k0,)
        for k in ks:
            geom = row_geometry(width, r, k) if k >= 1 else None
            if geom is None:
                continue
            e, s, a = geom
            row_y = y0 + e + s * np.arange(k)
            if k == 1:
                row_y = np.array([(y0 + y1) / 2.0])
            n = max(1, int(math.ceil(length / a)))
            fitted = length / n  # stretched to fit the length: rows end on the edges
            for step, phase in ((fitted, 0.5), (a, 0.25)):
                xs = [np.arange(x0 - step + (phase + 0.5 * (i % 2)) * step, x1 + step, step) for i in range(k)]
                ys = np.repeat(row_y, [len(x) for x in xs])
                pts = _rotate(np.column_stack([np.concatenate(xs), ys]), angle)
                yield pts, angle, k, row_y


def _ring(centre: np.ndarray, rho: float, n: int, phase: float) -> np.ndarray:
    t = (np.arange(n) + phase) * 2 * math.pi / n
    return centre + rho * np.column_stack([np.cos(t), np.sin(t)])


def ring_for_annulus(lo: float, hi: float, radius: float) -> tuple[int, float] | None:
    """The fewest points n (and their radius rho) of one ring that covers lo <= |x| <= hi
    whatever the rotation of the rings inside and outside it.

    Midway between two ring points (half-angle phi = pi/n) a point at distance t from
    the centre is sqrt(rho^2 + t^2 - 2 rho t cos(phi)) from them, convex in t: the
    annulus is covered when both its edges are.  Balancing the two edges puts the ring
    at rho = (lo + hi) / (2 cos(phi)).
    """
    if hi - lo >= 2 * radius:
        return None
    r2 = radius * radius
    for n in range(3, 100000):
        c = math.cos(math.pi / n)
        rho = (lo + hi) / (2 * c)
        if rho * rho + hi * hi - 2 * rho * hi * c <= r2:
            return n, rho
    return None


def ring_plan(outer: float, radius: float, rings: int, step: float = 0.25):
    """Split [radius, outer] into ``rings`` annuli (the centre point covers the disc of
    ``radius``) with the fewest ring points, by dynamic programming over annulus edges
    ``step`` apart; returns [(n, rho), ...] from the coast inwards, or None."""
    inner = radius
    width = outer - inner
    if rings < 1 or width <= 0 or width >= 2 * radius * rings:
        return None
    edges = np.linspace(inner, outer, max(2, int(math.ceil(width / step))) + 1)
    m = len(edges)
    INF = 1 << 30
    cost: dict[tuple[int, int], tuple[int, float]] = {}
    for b in range(1, m):
        for a in range(b - 1, -1, -1):
            ring = ring_for_annulus(edges[a], edges[b], radius)
            if ring is None:
                break  # wider annuli cannot be covered either
            cost[a, b] = ring
    best = np.full((rings + 1, m), INF, dtype=np.int64)
    back = np.full((rings + 1, m), -1, dtype=np.int64)
    best[0, 0] = 0
    for i in range(1, rings + 1):
        for (a, b), (n, _) in cost.items():
            if best[i - 1, a] + n < best[i, b]:
                best[i, b] = best[i - 1, a] + n
                back[i, b] = a
    if best[rings, m - 1] >= INF:
        return None
    plan, b = [], m - 1
    for i in range(rings, 0, -1):
        a = int(back[i, b])
        plan.append(cost[a, b])
        b = a
    return plan  # from the coast inwards


def ring_candidates(piece, domain: ClassDomain, spacing: float):
    """Ring layouts for round water: yields (points, centre, ring_rho, rings).

    Concentric rings from the coast in and a centre point.  Neighbouring rings cannot
    be staggered (their point counts differ), so each ring covers its own annulus
    whatever the rotation of the others (:func:`ring_for_annulus`); the annuli are
    chosen for the fewest points.  The ring count follows the row rule for
    ``spacing`` (one ring per row across the radius).
    """
    mbc = shapely.minimum_bounding_circle(piece)
    centre = np.asarray(mbc.centroid.coords[0])
    outer = shapely.minimum_bounding_radius(piece)
    if outer <= 0 or piece.area < ROUND_FILL * math.pi * outer * outer:
        return
    r = domain.design_radius * (1.0 - LATTICE_SLACK)
    k = ring_count(outer, r, spacing) - 1  # rows across the radius, the centre point being the last
    plan = ring_plan(outer, r, k)
    if plan is None:
        return
    pts = [_ring(centre, rho, n, 0.5 * (i % 2)) for i, (n, rho) in enumerate(plan)]
    pts.append(centre[None, :])
    rho = np.array([rho for _, rho in plan] + [0.0])
    yield np.concatenate(pts), centre, rho, k + 1


def _finish(points: np.ndarray, samples: Samples, domain: ClassDomain) -> np.ndarray:
    rd = domain.design_radius
    pts = greedy_repair(points, samples, domain, rd)
    return prune(pts, samples, rd)


def _fine_finish(points: np.ndarray, fine: Samples, domain: ClassDomain, grid_nmi: float) -> np.ndarray:
    rd = domain.design_radius
    pts = greedy_repair(points, fine, domain, rd)
    pts = prune(pts, fine, rd)
    pts, _ = ensure_covered(pts, domain, grid_nmi, samples=fine, repaired=True)
    return pts


def structured_piece_layout(piece, domain: ClassDomain, spacing: float, grid_nmi: float,
                            finalists: int = FINALISTS) -> Candidate:
    """The best structured layout of one connected piece of a value class's water.

    Every candidate is clipped; the best ``SCREEN_KEEP`` on raw counts (or sweep
    lengths) are repaired and pruned on coarse samples; the best ``finalists`` of
    those are finished on the coverage check's own samples and the exact test, and
    the winner is the one with the fewest points (spacing 1) or the shortest sweep.
    """
    raw: list[tuple] = []
    for pts, angle, k, row_y in row_candidates(piece, domain, spacing):
        raw.append(("rows", _clip(pts, domain, piece), angle, k, (angle, row_y)))
    for pts, centre, rho, k in ring_candidates(piece, domain, spacing):
        raw.append(("rings", _clip(pts, domain, piece), 0.0, k, (centre, rho)))
    if not raw:
        return Candidate(np.empty((0, 2)), np.empty((0, 2)), "rows", 0.0, 0, np.empty((0, 2)), 0.0)

    def keys_of(family, pts, meta):
        return _row_keys(pts, *meta) if family == "rows" else _ring_keys(pts, *meta)

    def score(pts, sweep):
        return (len(pts), sweep) if spacing >= 1.0 else (sweep, len(pts))

    raw.sort(key=lambda item: score(item[1], _sweep_length(item[1], keys_of(item[0], item[1], item[4]))))
    coarse = Samples(domain, COARSE_GRID, candidate_spacing=0.5)
    screened = []
    for family, pts, angle, k, meta in raw[:SCREEN_KEEP]:
        done = _finish(pts, coarse, domain)
        screened.append((score(done, _sweep_length(done, keys_of(family, done, meta))), family, pts, angle, k, meta))
    screened.sort(key=lambda item: item[0])
    fine = Samples(domain, grid_nmi, candidate_spacing=0.5)
    # Fewest points: the minimax stage first; a finalist whose coarse finish already has
    # more points than its result is not worth finishing on the fine samples.
    best = _tightened(screened, fine, domain, grid_nmi, keys_of) if spacing >= 1.0 else None
    for coarse_score, family, pts, angle, k, meta in screened[:finalists]:
        if best is not None and coarse_score[0] > len(best.points):
            continue
        # The fine stage starts again from the clipped lattice: coarse pruning can drop
        # a point whose water lies between coarse samples.
        done = _fine_finish(pts, fine, domain, grid_nmi)
        key = keys_of(family, done, meta)
        cand = Candidate(done, pts, family, angle, k, key, _sweep_length(done, key))
        if best is None or score(done, cand.sweep_length) < score(best.points, best.sweep_length):
            best = cand
    return best


def _tightened(screened: list, fine: Samples, domain: ClassDomain, grid_nmi: float, keys_of) -> Candidate | None:
    """Fewest points: the clipped lattices moved as a whole until their edge gaps close
    (:mod:`.minimax`), then thinned; None unless a lattice with fewer points than every
    coarse finish gets there."""
    rd = domain.design_radius
    fewest = min(item[0][0] for item in screened)
    starts = sorted(screened, key=lambda item: len(item[2]))[:TIGHTEN_STARTS]
    work = Work()
    for _, family, pts, angle, k, meta in starts:
        if len(pts) >= fewest or len(pts) > MINIMAX_MAX_POINTS:
            continue
        moved = tighten(pts, domain.water, domain.place, rd, work=work)
        if moved is None:
            continue
        moved = compact(moved, domain.water, domain.place, rd, work=work)
        # The cells prove coverage; the check's own samples and exact test confirm it.
        done, _ = ensure_covered(moved, domain, grid_nmi, samples=fine)
        key = keys_of(family, done, meta)
        return Candidate(done, pts, f"{family}+minimax", angle, k, key, _sweep_length(done, key))
    return None


def structured_class_layout(domain: ClassDomain, spacing: float, grid_nmi: float):
    """The structured layout of one value class: each connected piece on its own."""
    pieces = polygons_of(domain.water)
    subs = []
    for piece in pieces:
        place = domain.place.intersection(piece.buffer(1e-9)) if len(pieces) > 1 else domain.place
        if place.is_empty or place.area < 1e-3 * piece.area:
            # Water with (almost) no room for a point of its own (a channel narrower than twice
            # the margin): its points stand in the placement water within reach of it.
            place = domain.place.intersection(piece.buffer(domain.design_radius))
        if place.is_empty:
            continue  # cannot happen: the class's water is what its placement water can cover
        # Prepared here, once: the pieces' layouts run in threads and must not prepare a shared geometry
        shapely.prepare([piece, place])
        subs.append(ClassDomain(domain.value_class, domain.radius, piece, place))

    def lay_out(sub: ClassDomain) -> Candidate:
        return structured_piece_layout(sub.water, sub, spacing, grid_nmi)

    # The pieces are independent (one input, one result each), and shapely and numpy release
    # the GIL for their array work, so threads lay them out side by side.
    workers = min(len(subs), os.cpu_count() or 1)
    if workers > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            chosen = list(pool.map(lay_out, subs))
    else:
        chosen = [lay_out(sub) for sub in subs]
    # Each piece is proven covered on its own (samples and exact test), so their union
    # covers the class's water; make_layout checks the whole once more.
    pts = np.concatenate([c.points for c in chosen]) if chosen else np.empty((0, 2))
    stats = {
        "pieces": [
            {"family": c.family, "angle_deg": round(math.degrees(c.angle), 1), "rows": c.rows, "points": len(c.points)}
            for c in chosen
        ],
    }
    return pts, stats

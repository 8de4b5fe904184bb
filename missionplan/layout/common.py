"""Pieces every layout method shares: the water each value class must cover, where its
points may go, and sample-based repair (add points where water is uncovered) and
pruning (drop points whose water is covered by others)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
from scipy.spatial import cKDTree

from ..geometry import polygon_parts
from ..errors import ScenarioError
from ..regions import ValueRegions
from ..scenario import Scenario
from .coverage import (
    DESIGN_RADIUS_FACTOR,
    coverage_samples,
    covered_mask,
    grid_samples,
    significant_pieces,
    uncovered_geometry,
)

NUDGE_ROUNDS = 4  # exact-check rounds that may move points before new ones are added
MIN_WATER_AREA = 1e-6  # nmi^2: less than this is a seam artefact, not water to search


@dataclass(frozen=True)
class ClassDomain:
    """One value class: the water its points must cover and where they may stand."""

    value_class: str  # "high" | "low" | "all"
    radius: float  # detection radius of the vehicle class that serves it
    water: BaseGeometry  # to cover
    place: BaseGeometry  # where the points may lie (water kept off the coast by the margin)

    @property
    def design_radius(self) -> float:
        return self.radius * DESIGN_RADIUS_FACTOR


def class_domains(scenario: Scenario, regions: ValueRegions, reach=None) -> list[ClassDomain]:
    """The value classes to cover, each with the radius of the vehicle class serving it.

    ``reach`` (:func:`missionplan.reach.analyse_reach`) says where a class's points may stand:
    in its water, outside the obstacles inflated by the safety margin, in free water its
    vehicles reach; the water they must cover leaves out what no such point can cover.
    """
    from ..reach import analyse_reach

    serving = {c.serves: c for c in scenario.vehicle_classes}
    if "all" in serving:
        wanted = ["all"]
    else:
        wanted = [vc for vc in ("high", "low") if regions.water_of(vc).area > MIN_WATER_AREA]
    for vc in wanted:
        if vc not in serving:
            raise ScenarioError(
                f"{vc}-value water ({regions.water_of(vc).area:.1f} nmi^2) has no vehicle class that serves it "
                f"(set serves = \"{vc}\" on a class)",
                file=scenario.source, key="vehicle_classes",
            )
    reach = analyse_reach(scenario, regions) if reach is None else reach
    out = []
    for vc in wanted:
        try:
            r = reach.of(vc)
        except KeyError:
            continue
        if r.water.is_empty or r.water.area <= MIN_WATER_AREA:
            continue
        out.append(ClassDomain(vc, serving[vc].detection_radius_nmi, r.water, r.place))
    return out


def polygons_of(geom) -> list:
    """The polygons of a geometry large enough to be water worth searching."""
    return [g for g in polygon_parts(geom) if g.area > MIN_WATER_AREA]


def snap_into(place, pts: np.ndarray) -> np.ndarray:
    """Moves points that lie outside ``place`` to its nearest point (points inside stay)."""
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return pts
    inside = shapely.intersects_xy(place, pts[:, 0], pts[:, 1])
    out = pts.copy()
    if (~inside).any():
        lines = shapely.shortest_line(place, shapely.points(pts[~inside]))
        out[~inside] = shapely.get_coordinates(lines).reshape(-1, 2, 2)[:, 0]
    return out


class Samples:
    """Sample points of a class's water and the candidate positions for new points."""

    def __init__(self, domain: ClassDomain, spacing: float, candidate_spacing: float | None = None):
        self.spacing = spacing
        self.points = coverage_samples(domain.water, spacing)
        self.tree = cKDTree(self.points) if len(self.points) else None
        cs = candidate_spacing or max(spacing, 0.5)
        cands = grid_samples(domain.place, cs)
        if len(cands) < 4:
            cands = snap_into(domain.place, self.points[:: max(1, len(self.points) // 64)])
        self.candidates = cands


def greedy_repair(points: np.ndarray, samples: Samples, domain: ClassDomain, radius: float,
                  max_add: int = 100000) -> np.ndarray:
    """Adds points until every sample is within ``radius``: each new point goes where it
    covers the most uncovered samples while covering the most isolated one."""
    pts = [p for p in np.asarray(points, dtype=float).reshape(-1, 2)]
    s = samples.points
    if len(s) == 0:
        return np.asarray(pts).reshape(-1, 2)
    covered = covered_mask(s, np.asarray(pts).reshape(-1, 2), radius)
    cand_tree = cKDTree(samples.candidates)
    added = 0
    while not covered.all() and added < max_add:
        unc = np.flatnonzero(~covered)
        if pts:
            dist, _ = cKDTree(np.asarray(pts)).query(s[unc], k=1)
            iu = unc[int(np.argmax(dist))]
        else:
            iu = unc[0]
        u = s[iu]
        near = cand_tree.query_ball_point(u, radius)
        cands = samples.candidates[near] if near else np.empty((0, 2))
        if len(cands) == 0:
            cands = snap_into(domain.place, u[None, :])
            if np.hypot(*(cands[0] - u)) > radius:
                covered[iu] = True  # no place within reach: leave it to the coverage check to report
                continue
        unc_tree = cKDTree(s[unc])
        score = unc_tree.query_ball_point(cands, radius, return_length=True)
        best = cands[int(np.argmax(score))]
        pts.append(best)
        added += 1
        hit = samples.tree.query_ball_point(best, radius)
        covered[hit] = True
    return np.asarray(pts, dtype=float).reshape(-1, 2)


def prune(points: np.ndarray, samples: Samples, radius: float, keep_first: int = 0) -> np.ndarray:
    """Drops points every one of whose samples another point also covers.

    Points that cover the fewest samples go first (edge points snapped to the coast,
    say); the first ``keep_first`` points are never dropped.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0 or samples.tree is None:
        return pts
    lists = samples.tree.query_ball_point(pts, radius)
    counts = np.zeros(len(samples.points), dtype=np.int64)
    for lst in lists:
        counts[lst] += 1
    alive = np.ones(len(pts), dtype=bool)
    sizes = np.array([len(lst) for lst in lists])
    for i in np.argsort(sizes, kind="stable"):
        if i < keep_first:
            continue
        lst = lists[i]
        if len(lst) == 0 or counts[lst].min() >= 2:
            alive[i] = False
            counts[lst] -= 1
    return pts[alive]


def nudge_towards(points: np.ndarray, targets: np.ndarray, samples: Samples, domain: ClassDomain,
                  radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Covers small leftover pockets by moving a nearby point instead of adding one.

    For each target (a point of an uncovered pocket) the three nearest points are
    tried: moved towards it just far enough to reach it, a move is kept when every
    sample only that point covered stays covered and the point stays in the placement
    water.  Returns (points, mask of the targets now reached).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2).copy()
    reached = np.zeros(len(targets), dtype=bool)
    if len(pts) == 0 or samples.tree is None:
        return pts, reached
    s = samples.points
    lists = [np.asarray(lst, dtype=np.int64) for lst in samples.tree.query_ball_point(pts, radius)]
    counts = np.zeros(len(s), dtype=np.int64)
    for lst in lists:
        counts[lst] += 1
    r2 = radius * radius
    tree = None  # of the points as they stand: built again only after a point has moved
    for t, u in enumerate(targets):
        if tree is None:
            tree = cKDTree(pts)
        dist, idx = tree.query(u, k=min(3, len(pts)))
        for d, j in zip(np.atleast_1d(dist), np.atleast_1d(idx)):
            if d <= radius:
                reached[t] = True
                break
            if d > 1.2 * radius:
                break
            for extra in (0.02, 0.05, 0.1):
                new = pts[j] + (u - pts[j]) / d * (d - radius + extra)
                if not shapely.intersects_xy(domain.place, new[0], new[1]):
                    continue
                own = lists[j][counts[lists[j]] == 1]
                if np.any(((s[own] - new) ** 2).sum(axis=1) > r2):
                    continue
                counts[lists[j]] -= 1
                lists[j] = np.asarray(samples.tree.query_ball_point(new, radius), dtype=np.int64)
                counts[lists[j]] += 1
                pts[j] = new
                tree = None
                reached[t] = True
                break
            if reached[t]:
                break
    return pts, reached


def ensure_covered(points: np.ndarray, domain: ClassDomain, grid_nmi: float,
                   samples: Samples | None = None, max_rounds: int = 50,
                   repaired: bool = False) -> tuple[np.ndarray, int]:
    """Makes the coverage check pass: repairs against the check's own samples, then covers
    any sliver the exact disc-union test still finds -- by moving a nearby point when
    that keeps the samples covered, else by adding one.  Returns (points, number added)."""
    rd = domain.design_radius
    n0 = len(points)
    samples = samples or Samples(domain, grid_nmi)
    # (``repaired``: the caller has just repaired against these very samples)
    pts = points if repaired else greedy_repair(points, samples, domain, rd)
    for round_ in range(max_rounds):
        pieces = significant_pieces(uncovered_geometry(domain.water, pts, rd), domain.water.area)
        if not pieces:
            break
        reps = np.array([[p.representative_point().x, p.representative_point().y] for p in pieces])
        reached = np.zeros(len(reps), dtype=bool)
        if round_ < NUDGE_ROUNDS:
            pts, reached = nudge_towards(pts, reps, samples, domain, rd)
        if not reached.any():
            pts = np.concatenate([pts, snap_into(domain.place, reps)])
    return pts, len(pts) - n0


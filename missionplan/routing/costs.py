"""Travel costs between points among obstacles.

Two modes:

* ``visibility`` (default): the cost of a leg is the length of the shortest path that keeps
  clear of the obstacles inflated by the safety margin.  Where the straight leg is clear it
  is the Euclidean distance; otherwise the path runs through corners of the inflated
  obstacles (a visibility graph).  Built vectorised: which point pairs see each other,
  which points see which corners, all-pairs corner distances (scipy), then a min-plus
  combination ``min_{u,w} d(i,u) + D(u,w) + d(w,j)`` for the blocked pairs only.
* ``penalty`` (the paper, eq. 9): ``alpha * d`` for a leg that crosses an inflated obstacle,
  ``d`` otherwise; the vehicle flies the straight leg.

Nodes are the points followed by the distinct vehicle starts.

A point closer to an obstacle than the margin (inside its inflated shape) would otherwise see
nothing; legs that touch such a point are tested against that obstacle un-inflated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
from scipy.sparse.csgraph import shortest_path

from ..errors import InternalError, UserInputError
from ..geometry import polygon_parts

# Corners are pushed this far (nmi) off the inflated obstacle so that legs between them
# touch no obstacle edge; orientation tests stay robust at coordinates of a few hundred nmi.
CORNER_PUSH_NMI = 1e-6
# The inflated shape approximates round joins by chords; enlarge it so chords keep the margin.
QUAD_SEGS = 2
_CHORD_FACTOR = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))
# Pair tests are done in blocks of about this many (segment, edge) combinations.
_BLOCK = 1 << 21


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """Inflated obstacles, merged where they overlap, with their edges and usable corners."""

    shapes: tuple  # inflated polygons (shapely), one per merged group
    edges: tuple[np.ndarray, ...]  # per shape: (E, 4) edges x0, y0, x1, y1 of every ring
    raw_edges: tuple[np.ndarray, ...]  # per shape: edges of the un-inflated obstacles inside it
    bounds: np.ndarray  # (K, 4)
    corners: np.ndarray  # (V, 2) corners that a shortest path may turn at
    raw_union: BaseGeometry  # the obstacles as given (not inflated), merged

    @property
    def empty(self) -> bool:
        return not self.shapes


def _ring_edges(ring) -> np.ndarray:
    c = np.asarray(ring.coords)[:, :2]
    return np.column_stack([c[:-1], c[1:]])


def _polygon_edges(poly) -> np.ndarray:
    parts = [_ring_edges(poly.exterior)] + [_ring_edges(r) for r in poly.interiors]
    return np.concatenate(parts) if parts else np.zeros((0, 4))


def _ring_corners(ring, obstacle_on_left: bool) -> np.ndarray:
    c = np.asarray(ring.coords)[:-1, :2]
    if len(c) < 3:
        return np.zeros((0, 2))
    a, v, b = np.roll(c, 1, axis=0), c, np.roll(c, -1, axis=0)
    u1 = v - a
    u2 = b - v
    u1 /= np.linalg.norm(u1, axis=1, keepdims=True) + 1e-300
    u2 /= np.linalg.norm(u2, axis=1, keepdims=True) + 1e-300
    turn = u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0]
    # A corner worth turning at points into the water: the ring turns towards the obstacle.
    convex = turn > 1e-9 if obstacle_on_left else turn < -1e-9
    sign = 1.0 if obstacle_on_left else -1.0  # water is on the right when the obstacle is on the left
    n1 = sign * np.column_stack([u1[:, 1], -u1[:, 0]])
    n2 = sign * np.column_stack([u2[:, 1], -u2[:, 0]])
    out = n1 + n2
    out /= np.linalg.norm(out, axis=1, keepdims=True) + 1e-300
    return (v + CORNER_PUSH_NMI * out)[convex]


def prepare_obstacles(obstacles, margin_nmi: float) -> ObstacleSet:
    polys = []
    for i, g in enumerate(obstacles):
        geom = getattr(g, "polygon", g)  # accept scenario Obstacles as well as shapely polygons
        if not hasattr(geom, "geom_type") or geom.geom_type not in ("Polygon", "MultiPolygon"):
            raise UserInputError(f"obstacle {i} is not a polygon", key=f"obstacles[{i}]")
        geom = shapely.make_valid(geom)
        polys.extend(polygon_parts(geom))
    if not polys:
        return ObstacleSet((), (), (), np.zeros((0, 4)), np.zeros((0, 2)), shapely.Polygon())
    raw_union = shapely.union_all(polys)
    if margin_nmi > 0:
        inflated = shapely.union_all(
            [p.buffer(margin_nmi * _CHORD_FACTOR, quad_segs=QUAD_SEGS) for p in polys]
        )
    else:
        inflated = raw_union
    shapes = tuple(shapely.normalize(p) for p in polygon_parts(inflated))
    edges, raw_edges, corners = [], [], []
    for shape in shapes:
        edges.append(_polygon_edges(shape))
        raw_part = polygon_parts(raw_union.intersection(shape)) if margin_nmi > 0 else [shape]
        raw_edges.append(np.concatenate([_polygon_edges(p) for p in raw_part]) if raw_part else np.zeros((0, 4)))
        for ring, is_hole in [(shape.exterior, False)] + [(r, True) for r in shape.interiors]:
            ccw = bool(shapely.is_ccw(ring))
            # exterior ring: the obstacle lies left of a counter-clockwise ring; a hole is the reverse
            corners.append(_ring_corners(ring, obstacle_on_left=(ccw != is_hole)))
    corners_xy = np.concatenate(corners) if corners else np.zeros((0, 2))
    if len(corners_xy):
        union = shapely.union_all(list(shapes))
        corners_xy = corners_xy[~shapely.contains_xy(union, corners_xy[:, 0], corners_xy[:, 1])]
    bounds = np.array([s.bounds for s in shapes], dtype=float)
    return ObstacleSet(shapes, tuple(edges), tuple(raw_edges), bounds, corners_xy, raw_union)


def _orient(px, py, qx, qy, rx, ry):
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


def _crosses_edges(p: np.ndarray, q: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Does segment p-q properly cross any of the edges?  p, q: (M, 2); returns (M,) bool."""
    out = np.zeros(len(p), dtype=bool)
    if len(p) == 0 or len(edges) == 0:
        return out
    ax, ay, bx, by = (edges[:, i][None, :] for i in range(4))
    step = max(1, _BLOCK // len(edges))
    for s in range(0, len(p), step):
        px, py = p[s : s + step, 0:1], p[s : s + step, 1:2]
        qx, qy = q[s : s + step, 0:1], q[s : s + step, 1:2]
        d1 = _orient(px, py, qx, qy, ax, ay)
        d2 = _orient(px, py, qx, qy, bx, by)
        hit = (d1 * d2) < 0
        d3 = _orient(ax, ay, bx, by, px, py)
        d4 = _orient(ax, ay, bx, by, qx, qy)
        hit &= (d3 * d4) < 0
        out[s : s + step] = hit.any(axis=1)
    return out


def segments_blocked(obs: ObstacleSet, p: np.ndarray, q: np.ndarray, inside_p: np.ndarray, inside_q: np.ndarray) -> np.ndarray:
    """For each segment p[i]-q[i], does it cross an inflated obstacle?

    ``inside_p[i, k]`` says p[i] lies within inflated shape k; such a segment is tested against
    shape k's un-inflated obstacles only.
    """
    blocked = np.zeros(len(p), dtype=bool)
    if obs.empty or len(p) == 0:
        return blocked
    lo = np.minimum(p, q)
    hi = np.maximum(p, q)
    for k in range(len(obs.shapes)):
        x0, y0, x1, y1 = obs.bounds[k]
        near = (hi[:, 0] >= x0) & (lo[:, 0] <= x1) & (hi[:, 1] >= y0) & (lo[:, 1] <= y1) & ~blocked
        raw = inside_p[:, k] | inside_q[:, k]
        for edges, sel in ((obs.edges[k], near & ~raw), (obs.raw_edges[k], near & raw)):
            idx = np.flatnonzero(sel)
            if len(idx):
                blocked[idx[_crosses_edges(p[idx], q[idx], edges)]] = True
    return blocked


def _inside(obs: ObstacleSet, xy: np.ndarray) -> np.ndarray:
    if obs.empty:
        return np.zeros((len(xy), 0), dtype=bool)
    return np.column_stack([shapely.contains_xy(s, xy[:, 0], xy[:, 1]) for s in obs.shapes])


@dataclass(frozen=True, eq=False)
class CostMatrix:
    """Costs between nodes (the points, then the starts) and how to fly each leg."""

    xy: np.ndarray  # (N, 2)
    cost: np.ndarray  # (N, N) what the optimiser minimises
    length: np.ndarray  # (N, N) geometric length of the leg flown
    n_points: int
    straight: np.ndarray  # (N, N) bool: the straight leg keeps clear of the (inflated) obstacles
    corners: np.ndarray  # (V, 2)
    _last_corner: np.ndarray | None  # (N, N) int32: corner before j on the path i->j, -1 if straight
    _first_corner: np.ndarray | None  # (N, V) int32: first corner on the path from node i to corner w
    _corner_pred: np.ndarray | None  # (V, V) scipy predecessors between corners

    def leg(self, i: int, j: int) -> np.ndarray:
        """The detour corners (k, 2) flown between node i and node j (empty if straight)."""
        if self._last_corner is None:
            return np.zeros((0, 2))
        w = int(self._last_corner[i, j])
        if w < 0:
            return np.zeros((0, 2))
        u = int(self._first_corner[i, w])
        chain = [w]
        while chain[-1] != u:
            prev = int(self._corner_pred[u, chain[-1]])
            if prev < 0:  # cannot happen for a finite cost; keep the path honest if it does
                raise InternalError(f"broken corner path {i}->{j}")
            chain.append(prev)
        return self.corners[chain[::-1]]


def with_area_outside(obstacles, area, margin_nmi: float) -> tuple:
    """The obstacles plus everything outside ``area`` (a frame around it), which routes keep out of too."""
    x0, y0, x1, y1 = area.bounds
    pad = 4.0 * margin_nmi + 1.0
    return tuple(obstacles) + (shapely.box(x0 - pad, y0 - pad, x1 + pad, y1 + pad).difference(area),)


def build_cost_matrix(
    xy: np.ndarray,
    obstacles=(),
    *,
    area=None,
    margin_nmi: float = 0.25,
    mode: str = "visibility",
    alpha: float = 5.0,
    n_points: int | None = None,
) -> CostMatrix:
    """Costs between all nodes ``xy`` (n, 2).  Raises UserInputError for a node inside an obstacle.

    With ``area`` (a polygon), everything outside it is one more obstacle, so detours keep inside
    the sea area and its margin too (an island touching the coast leaves no passage behind it).
    """
    xy = np.ascontiguousarray(np.asarray(xy, dtype=float).reshape(-1, 2))
    n = len(xy)
    n_points = n if n_points is None else n_points
    if area is not None:
        outside_xy = ~shapely.intersects_xy(area.buffer(1e-9), xy[:, 0], xy[:, 1])
        if outside_xy.any():
            i = int(np.flatnonzero(outside_xy)[0])
            what = f"point {i}" if i < n_points else f"start {tuple(xy[i])}"
            raise UserInputError(f"{what} at ({xy[i, 0]:g}, {xy[i, 1]:g}) lies outside the sea area", key="points")
        obstacles = with_area_outside(obstacles, area, margin_nmi)
    euclid = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    obs = prepare_obstacles(obstacles, margin_nmi)
    if obs.empty:
        return CostMatrix(xy, euclid, euclid, n_points, np.ones((n, n), dtype=bool), np.zeros((0, 2)), None, None, None)
    in_raw = shapely.contains_xy(obs.raw_union, xy[:, 0], xy[:, 1])
    if in_raw.any():
        i = int(np.flatnonzero(in_raw)[0])
        what = f"point {i}" if i < n_points else f"start {tuple(xy[i])}"
        raise UserInputError(f"{what} at ({xy[i, 0]:g}, {xy[i, 1]:g}) lies inside an obstacle", key="points")
    inside = _inside(obs, xy)
    iu, ju = np.triu_indices(n, 1)
    blocked_pairs = segments_blocked(obs, xy[iu], xy[ju], inside[iu], inside[ju])
    straight = np.ones((n, n), dtype=bool)
    straight[iu[blocked_pairs], ju[blocked_pairs]] = False
    straight[ju[blocked_pairs], iu[blocked_pairs]] = False
    if mode == "penalty":
        cost = euclid.copy()
        cost[iu[blocked_pairs], ju[blocked_pairs]] *= alpha
        cost[ju[blocked_pairs], iu[blocked_pairs]] *= alpha
        return CostMatrix(xy, cost, euclid, n_points, straight, np.zeros((0, 2)), None, None, None)
    if mode != "visibility":
        raise UserInputError(f"unknown cost mode {mode!r}", key="cost_mode")

    corners = obs.corners
    v = len(corners)
    no_inside = np.zeros((v, len(obs.shapes)), dtype=bool)
    # corners among themselves
    cu, cw = np.triu_indices(v, 1)
    cc_blocked = segments_blocked(obs, corners[cu], corners[cw], no_inside[cu], no_inside[cw])
    cc = np.full((v, v), np.inf)
    d = np.linalg.norm(corners[cu] - corners[cw], axis=1)
    cc[cu[~cc_blocked], cw[~cc_blocked]] = d[~cc_blocked]
    cc[cw[~cc_blocked], cu[~cc_blocked]] = d[~cc_blocked]
    np.fill_diagonal(cc, 0.0)
    corner_dist, corner_pred = shortest_path(np.where(np.isfinite(cc), cc, 0.0), method="D", directed=False,
                                             return_predecessors=True)
    # nodes to corners
    ni, nw = np.repeat(np.arange(n), v), np.tile(np.arange(v), n)
    nc_blocked = segments_blocked(obs, xy[ni], corners[nw], inside[ni], no_inside[nw]).reshape(n, v)
    to_corner = np.where(nc_blocked, np.inf, np.linalg.norm(xy[:, None, :] - corners[None, :, :], axis=2))
    # reach[i, w]: shortest from node i to corner w through corners; first[i, w]: the first corner
    reach = np.empty((n, v))
    first = np.empty((n, v), dtype=np.int32)
    step = max(1, _BLOCK // max(1, v * v))
    for s in range(0, n, step):
        tot = to_corner[s : s + step, :, None] + corner_dist[None, :, :]
        first[s : s + step] = tot.argmin(axis=1)
        reach[s : s + step] = tot.min(axis=1)

    cost = euclid.copy()
    last = np.full((n, n), -1, dtype=np.int32)
    bi, bj = iu[blocked_pairs], ju[blocked_pairs]
    step = max(1, _BLOCK // max(1, v))
    for s in range(0, len(bi), step):
        i, j = bi[s : s + step], bj[s : s + step]
        tot = reach[i] + to_corner[j]
        w = tot.argmin(axis=1)
        c = tot[np.arange(len(i)), w]
        cost[i, j] = c
        cost[j, i] = c
        last[i, j] = w
        # the reverse leg ends at the first corner of the forward one
        last[j, i] = first[i, w]
    return CostMatrix(xy, cost, cost, n_points, straight, corners, last, first, corner_pred)


def leg_is_clear(a, b, obstacles) -> bool:
    """Independent check with shapely: does the segment a-b stay out of every obstacle's interior?"""
    line = shapely.LineString([a, b])
    for o in obstacles:
        poly = getattr(o, "polygon", o)
        if line.intersection(poly).length > 1e-9 or poly.contains(line):
            return False
    return True

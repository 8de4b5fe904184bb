"""Travel costs between points among obstacles.

Two modes:

* ``visibility`` (default): the cost of a leg is the length of the shortest path that keeps
  clear of the obstacles inflated by the safety margin.  Where the straight leg is clear it
  is the Euclidean distance; otherwise the path runs through corners of the inflated
  obstacles (a visibility graph).  Built with compiled kernels (:mod:`._visibility`: the
  obstacle edges filed in a grid, each segment testing only the cells it crosses, legs not
  tangent at their corners left out): which point pairs see each other, which points see
  which corners, Dijkstra from every node over the corners (scipy), then for the blocked pairs
  only ``min_w reach(i, w) + d(w, j)`` over the corners w that node j sees.
* ``penalty`` (the paper, eq. 9): ``alpha * d`` for a leg that crosses an inflated obstacle,
  ``d`` otherwise; the vehicle flies the straight leg.

Nodes are the points followed by the distinct vehicle starts.

Memory, for N nodes and V corners: the (N, N) costs the router reads (float64; float32 above
:data:`.float32.FLOAT32_NODES` nodes), the (N, N) bool ``straight`` and, in visibility mode, an
(N, N) int16 table of each detour's last corner and the (N, V) int16 predecessors of node i's
shortest paths (11 bytes a node pair in all, 7 with float32 costs: less than one float64 table;
the penalty mode keeps the lengths too).  Building adds only the (N, V) Dijkstra distances and blocks of
``BLOCK_PAIRS``: distances go a block of rows at a time, Dijkstra a block of nodes at a time,
and the detours overwrite the blocked pairs' distances in place.

A point closer to an obstacle than the margin (inside its inflated shape) would otherwise see
nothing; legs that touch such a point are tested against that obstacle un-inflated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path

from ..errors import InternalError, UserInputError
from ..geometry import polygon_parts
from . import _visibility as V
from .float32 import cost_dtype, prepare_float32

# Corners are pushed this far (nmi) off the inflated obstacle so that legs between them
# touch no obstacle edge; orientation tests stay robust at coordinates of a few hundred nmi.
CORNER_PUSH_NMI = 1e-6
# A node this close to an inflated shape counts as inside it (less than the corners' push).
ON_EDGE_NMI = 1e-7
# The visibility graph holds a (V, V) table of corner pairs and an (N, V) one of node-corner legs:
# more corners than this is a coastline drawn too finely for routing (simplify the chart).
MAX_CORNERS = 20_000
# Dijkstra from every node keeps (N, V) distances (float64, while building) and predecessors
# (int16): 10 bytes a pair, so this many node-corner pairs is about 2 GB.
MAX_NODE_CORNER_PAIRS = 200_000_000
# Corner ids (and the codes below) fit in int16, as MAX_CORNERS does: the (N, N) table of each
# detour's last corner and the (N, V) predecessors take 2 bytes an entry.
CORNER_ID = np.int16
assert MAX_CORNERS < np.iinfo(CORNER_ID).max
# Distances and Dijkstra runs go this many pairs (or node-corner entries) at a time, so building
# holds no (N, N, 2) differences and no (N, V + N) Dijkstra tables, only blocks of them.
BLOCK_PAIRS = 1 << 20
# Predecessor codes besides corner ids: the path's own start node, and no path.
FROM_NODE, NO_PATH = -2, -1
# The inflated shape approximates round joins by chords; enlarge it so chords keep the margin.
# GEOS splits an arc into round(angle / quantum) equal chords (quantum = 90 deg / QUAD_SEGS), so
# a chord spans up to 1.5 quanta and its midpoint lies at cos(0.75 quantum) of the radius.
QUAD_SEGS = 3
_CHORD_FACTOR = 1.0 / math.cos(0.75 * (math.pi / 2) / QUAD_SEGS)


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """Inflated obstacles, merged where they overlap, with their edges and usable corners."""

    shapes: tuple  # inflated polygons (shapely), one per merged group
    edges: tuple[np.ndarray, ...]  # per shape: (E, 4) edges x0, y0, x1, y1 of every ring
    raw_edges: tuple[np.ndarray, ...]  # per shape: edges of the un-inflated obstacles inside it
    bounds: np.ndarray  # (K, 4)
    corners: np.ndarray  # (V, 2) corners that a shortest path may turn at
    raw_union: BaseGeometry  # the obstacles as given (not inflated), merged
    corner_arms: np.ndarray = None  # (V, 4) each corner's two ring neighbours (x, y, x, y): its tangents

    @property
    def empty(self) -> bool:
        return not self.shapes


def _ring_edges(ring) -> np.ndarray:
    c = np.asarray(ring.coords)[:, :2]
    return np.column_stack([c[:-1], c[1:]])


def _polygon_edges(poly) -> np.ndarray:
    parts = [_ring_edges(poly.exterior)] + [_ring_edges(r) for r in poly.interiors]
    return np.concatenate(parts) if parts else np.zeros((0, 4))


def _ring_corners(ring, obstacle_on_left: bool) -> tuple[np.ndarray, np.ndarray]:
    """The convex corners of a ring pushed into the water, and each one's two ring neighbours."""
    c = np.asarray(ring.coords)[:-1, :2]
    if len(c) < 3:
        return np.zeros((0, 2)), np.zeros((0, 4))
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
    return (v + CORNER_PUSH_NMI * out)[convex], np.column_stack([a, b])[convex]


def _polygons(obstacles) -> list:
    polys = []
    for i, g in enumerate(obstacles):
        geom = getattr(g, "polygon", g)  # accept scenario Obstacles as well as shapely polygons
        if not hasattr(geom, "geom_type") or geom.geom_type not in ("Polygon", "MultiPolygon"):
            raise UserInputError(f"obstacle {i} is not a polygon", key=f"obstacles[{i}]")
        geom = shapely.make_valid(geom)
        polys.extend(polygon_parts(geom))
    return polys


def _inflated(polys: list, raw_union, margin_nmi: float):
    """The polygons grown by the margin (chords kept outside the true margin), merged."""
    if margin_nmi <= 0:
        return shapely.union_all(polys) if raw_union is None else raw_union
    return shapely.union_all(shapely.buffer(np.asarray(polys, dtype=object), margin_nmi * _CHORD_FACTOR,
                                            quad_segs=QUAD_SEGS))


def prepare_obstacles(obstacles, margin_nmi: float) -> ObstacleSet:
    polys = _polygons(obstacles)
    if not polys:
        return ObstacleSet((), (), (), np.zeros((0, 4)), np.zeros((0, 2)), shapely.Polygon(), np.zeros((0, 4)))
    raw_union = shapely.union_all(polys)
    inflated = _inflated(polys, raw_union, margin_nmi)
    shapes = tuple(shapely.normalize(p) for p in polygon_parts(inflated))
    edges, raw_edges, corners, arms = [], [], [], []
    for shape in shapes:
        edges.append(_polygon_edges(shape))
        raw_part = polygon_parts(raw_union.intersection(shape)) if margin_nmi > 0 else [shape]
        raw_edges.append(np.concatenate([_polygon_edges(p) for p in raw_part]) if raw_part else np.zeros((0, 4)))
        for ring, is_hole in [(shape.exterior, False)] + [(r, True) for r in shape.interiors]:
            ccw = bool(shapely.is_ccw(ring))
            # exterior ring: the obstacle lies left of a counter-clockwise ring; a hole is the reverse
            c, a = _ring_corners(ring, obstacle_on_left=(ccw != is_hole))
            corners.append(c)
            arms.append(a)
    corners_xy = np.concatenate(corners) if corners else np.zeros((0, 2))
    arms_xy = np.concatenate(arms) if arms else np.zeros((0, 4))
    if len(corners_xy):
        union = shapely.union_all(list(shapes))
        outside = ~shapely.contains_xy(union, corners_xy[:, 0], corners_xy[:, 1])
        corners_xy, arms_xy = corners_xy[outside], arms_xy[outside]
    bounds = np.array([s.bounds for s in shapes], dtype=float)
    return ObstacleSet(shapes, tuple(edges), tuple(raw_edges), bounds, corners_xy, raw_union, arms_xy)


def keep_out(obstacles, area, margin_nmi: float):
    """Where the router lets no leg go: the obstacles and the outside of ``area``, inflated as
    the cost matrix inflates them.  ``area`` minus this is the free water routes may use."""
    return _inflated(_polygons(with_area_outside(obstacles, area, margin_nmi)), None, margin_nmi)


def edge_grid(obs: ObstacleSet, *points: np.ndarray) -> V.EdgeGrid:
    """Every inflated and raw edge of ``obs`` filed in a grid that also spans ``points``."""
    parts = [(e, k, False) for k, e in enumerate(obs.edges)] + [(e, k, True) for k, e in enumerate(obs.raw_edges)]
    edges = np.concatenate([e for e, _, _ in parts]) if parts else np.zeros((0, 4))
    shape_id = np.concatenate([np.full(len(e), k) for e, k, _ in parts]) if parts else np.zeros(0, dtype=np.int64)
    raw = np.concatenate([np.full(len(e), r) for e, _, r in parts]) if parts else np.zeros(0, dtype=bool)
    xy = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in points] + [np.zeros((0, 2))])
    extent = (xy[:, 0].min(), xy[:, 1].min(), xy[:, 0].max(), xy[:, 1].max()) if len(xy) else (0.0, 0.0, 0.0, 0.0)
    return V.EdgeGrid(edges, shape_id, raw, extent)


def _inside(obs: ObstacleSet, xy: np.ndarray) -> np.ndarray:
    """(n, K): node i lies inside inflated shape k, or on its boundary (within rounding: a point
    snapped onto the margin's edge must not have every leg blocked by the edge it sits on)."""
    if obs.empty:
        return np.zeros((len(xy), 0), dtype=bool)
    pts = shapely.points(xy)
    return np.column_stack([shapely.dwithin(s, pts, ON_EDGE_NMI) for s in obs.shapes])


def _shape_index(inside: np.ndarray) -> np.ndarray:
    """The merged shape each point lies inside (they are disjoint), -1 for none."""
    inside = np.asarray(inside, dtype=bool)
    if inside.shape[1] == 0:
        return np.full(len(inside), -1, dtype=np.int64)
    return np.where(inside.any(axis=1), inside.argmax(axis=1), -1).astype(np.int64)


@dataclass(frozen=True, eq=False)
class CostMatrix:
    """Costs between nodes (the points, then the starts) and how to fly each leg."""

    xy: np.ndarray  # (N, 2)
    cost: np.ndarray  # (N, N) what the optimiser minimises
    length: np.ndarray  # (N, N) geometric length of the leg flown (the same array as cost, but in penalty mode)
    n_points: int
    straight: np.ndarray  # (N, N) bool: the straight leg keeps clear of the (inflated) obstacles
    corners: np.ndarray  # (V, 2)
    _last_corner: np.ndarray | None  # (N, N) CORNER_ID: corner before j on the path i->j, -1 if straight or none
    _pred: np.ndarray | None  # (N, V) CORNER_ID: predecessor of each corner on node i's shortest paths (FROM_NODE: i)
    alpha: float = 1.0  # penalty mode: a blocked leg's cost is alpha times its length

    def exact_cost(self, i: int, j: int) -> float:
        """The cost of the leg i -> j in float64: ``cost[i, j]`` itself when the matrix is
        float64, else measured again from the coordinates (the corners flown, or alpha times the
        straight length for a blocked leg in penalty mode), so float32 storage rounds no figure."""
        if self.cost.dtype == np.float64 or not np.isfinite(self.cost[i, j]):
            return float(self.cost[i, j])
        path = np.vstack([self.xy[i], self.leg(i, j), self.xy[j]])
        d = float(np.hypot(*np.diff(path, axis=0).T).sum())
        return d if self.length is self.cost or self.straight[i, j] else self.alpha * d

    def leg(self, i: int, j: int) -> np.ndarray:
        """The detour corners (k, 2) flown between node i and node j (empty if straight)."""
        if self._last_corner is None:
            return np.zeros((0, 2))
        w = int(self._last_corner[i, j])
        if w < 0:
            return np.zeros((0, 2))
        v = len(self.corners)
        chain = [w]
        for _ in range(v):  # a shortest path visits each corner once at most
            prev = int(self._pred[i, chain[-1]])
            if prev == FROM_NODE:  # back at node i
                return self.corners[chain[::-1]]
            if prev < 0 or prev >= v:  # cannot happen for a finite cost; keep the path honest if it does
                break
            chain.append(prev)
        raise InternalError(f"broken corner path {i}->{j}")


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
    dtype=None,
) -> CostMatrix:
    """Costs between all nodes ``xy`` (n, 2).  Raises UserInputError for a node inside an obstacle.

    ``dtype``: of the costs; by default float64, float32 above FLOAT32_NODES nodes (see :mod:`.float32`).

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
    dtype = np.dtype(cost_dtype(n) if dtype is None else dtype)
    euclid = distances(xy, dtype)
    obs = prepare_obstacles(obstacles, margin_nmi)
    if obs.empty:
        return CostMatrix(xy, euclid, euclid, n_points, np.ones((n, n), dtype=bool), np.zeros((0, 2)), None, None)
    in_raw = shapely.contains_xy(obs.raw_union, xy[:, 0], xy[:, 1])
    if in_raw.any():
        i = int(np.flatnonzero(in_raw)[0])
        what = f"point {i}" if i < n_points else f"start {tuple(xy[i])}"
        raise UserInputError(f"{what} at ({xy[i, 0]:g}, {xy[i, 1]:g}) lies inside an obstacle", key="points")
    shape = _shape_index(_inside(obs, xy))
    corners = obs.corners
    if len(corners) > MAX_CORNERS or len(corners) * n > MAX_NODE_CORNER_PAIRS:
        raise UserInputError(f"the obstacles, inflated by the {margin_nmi:g}-nmi margin, have {len(corners)} corners "
                             f"for {n} nodes: more than the router takes ({MAX_CORNERS} corners, "
                             f"{MAX_NODE_CORNER_PAIRS:.0e} node-corner pairs); simplify the coastline (fewer "
                             "vertices) or split the area", key="obstacles")
    grid = edge_grid(obs, xy, corners)
    args = grid.args()
    blocked = V.pairs_blocked(xy[:, 0].copy(), xy[:, 1].copy(), shape, *args)
    if mode == "penalty":
        cost = euclid.copy()
        np.multiply(cost, alpha, out=cost, where=blocked)
        return CostMatrix(xy, cost, euclid, n_points, np.logical_not(blocked, out=blocked), np.zeros((0, 2)), None, None,
                          float(alpha))
    if mode != "visibility":
        raise UserInputError(f"unknown cost mode {mode!r}", key="cost_mode")

    v = len(corners)
    cx, cy = corners[:, 0].copy(), corners[:, 1].copy()
    arms = np.ascontiguousarray(obs.corner_arms, dtype=float)
    # The graph: corners, then the nodes; legs between corners tangent at both ends, and from
    # each node to the corners it sees along a leg tangent at the corner.  Dijkstra from every
    # node gives reach[i, w], node i to corner w through corners, and the paths themselves.
    a, b, d = V.corner_pairs(cx, cy, arms, *args)
    indptr, idx, dist = V.node_corner_visibility(xy[:, 0].copy(), xy[:, 1].copy(), shape, cx, cy, arms, *args)
    node_of = np.repeat(np.arange(n), np.diff(indptr)) + v
    rows = np.concatenate([a, b, node_of])
    cols = np.concatenate([b, a, idx])
    graph = coo_matrix((np.concatenate([d, d, dist]), (rows, cols)), shape=(v + n, v + n)).tocsr()
    reach, pred = _reach_corners(graph, v, n)

    # The detours overwrite the blocked pairs' distances in place: one (N, N) float table in all.
    cost = euclid
    last = np.full((n, n), NO_PATH, dtype=CORNER_ID)
    if dtype == np.float32:
        prepare_float32((V.KERNELS,))
    V.detour_costs(blocked, reach, pred, indptr, idx, dist, cost, last)
    del reach
    return CostMatrix(xy, cost, cost, n_points, np.logical_not(blocked, out=blocked), corners, last, pred)


def distances(xy: np.ndarray, dtype=np.float64) -> np.ndarray:
    """(n, n) Euclidean distances, computed (in float64) a block of rows at a time (no (n, n, 2)
    differences), stored as ``dtype``."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    n = len(xy)
    out = np.empty((n, n), dtype=dtype)
    x, y = xy[:, 0], xy[:, 1]
    rows = max(1, BLOCK_PAIRS // max(1, n))
    for a in range(0, n, rows):
        b = min(n, a + rows)
        dx = x[a:b, None] - x[None, :]
        dy = y[a:b, None] - y[None, :]
        dx *= dx
        dy *= dy
        dx += dy
        np.sqrt(dx, out=out[a:b])
    return out


def _reach_corners(graph, v: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from every node (graph rows v..v+n-1) over the corners: (n, v) distances and
    predecessors (a corner, FROM_NODE or NO_PATH), a block of nodes at a time so that the
    (block, v + n) tables scipy returns stay small."""
    reach = np.empty((n, v))
    pred = np.empty((n, v), dtype=CORNER_ID)
    rows = max(1, BLOCK_PAIRS // max(1, v + n))
    for a in range(0, n, rows):
        b = min(n, a + rows)
        d, p = shortest_path(graph, method="D", directed=True, indices=np.arange(v + a, v + b),
                             return_predecessors=True)
        reach[a:b] = d[:, :v]
        p = p[:, :v]
        code = np.where(p >= v, FROM_NODE, np.where(p < 0, NO_PATH, p))
        pred[a:b] = code
    return reach, pred


def leg_is_clear(a, b, obstacles) -> bool:
    """Independent check with shapely: does the segment a-b stay out of every obstacle's interior?"""
    line = shapely.LineString([a, b])
    for o in obstacles:
        poly = getattr(o, "polygon", o)
        if line.intersection(poly).length > 1e-9 or poly.contains(line):
            return False
    return True

"""A plan's geofence, fitted into what the vehicle's firmware can hold.

The fence is the sea area as inclusion and every obstacle as exclusion
(:func:`missionplan.missions.mission_fence`).  When its items do not fit the vehicle
(:mod:`missionplan.capacity`), :func:`fit_fence` simplifies it conservatively:

- the inclusion only shrinks and each exclusion only grows, each by at most the planner's
  safety margin (``tolerance`` d): the inclusion P satisfies area - d <= P <= area, an exclusion
  E satisfies obstacle <= E <= obstacle + d (checked with shapely, not assumed), and that holds
  for the fence as the firmware draws it: P is kept d/4 inside those bounds, and its lat/lon
  edges are split until they stray at most d/4 from P's local edges (10 m unsimplified);
- a polygon never moves closer than 90% of the way to what must stay inside the fence (the
  vehicles' starts, or their routes once they are known);
- a small obstacle may become one exclusion circle, when the circle stays within the tolerance;
- the smallest tolerance that fits is found by bisection, so the fence moves no more than it
  must.

:func:`check_routes_inside` then proves each route against the fitted fence: inside the
inclusion, outside every exclusion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from .capacity import Capacity
from .errors import InfeasiblePlanError, ScenarioError
from .geometry import polygon_parts
from .mission import FenceCircle, FencePolygon
from .missions import FENCE_TOLERANCE_M, clockwise_latlon
from .units import METERS_PER_NMI

BISECTION_ROUNDS = 10
CLEARANCE_SHARE = 0.9  # a polygon moves at most this share of the way to what must stay inside
CIRCLE_PAD = 1.01  # firmware measures circles on the ellipsoid; pad 1% for the frame's distortion
_EPS = 1e-9
# Offsets keep the polygon's corners (mitred, no arcs); a corner sharper than this is bevelled,
# so that no corner reaches beyond 1.3 x 0.55 d < 0.75 d, inside the bound it must keep.
MITRE_LIMIT = 1.3


@dataclass(frozen=True)
class FittedFence:
    """The fence one vehicle gets, as lat/lon items and as the local polygons they stand for."""

    polygons: tuple[FencePolygon, ...]
    circles: tuple[FenceCircle, ...]
    inclusion: object  # local shapely Polygon (None for a circle inclusion, or no fence)
    inclusion_circle: tuple[tuple[float, float], float] | None  # local (centre, radius) of a circle inclusion
    exclusions: tuple  # local shapely Polygons, circles included as polygons
    items: int
    size: int | None  # bytes (ArduPilot)
    tolerance_nmi: float  # 0: as the scenario says
    original_items: int
    capacity: Capacity

    @property
    def simplified(self) -> bool:
        return self.tolerance_nmi > 0

    def note(self) -> str | None:
        cap = self.capacity
        if cap.fence_items == 0:
            return f"no geofence: {cap.source} takes none"
        if not self.simplified:
            return None
        return (f"geofence simplified from {self.original_items} to {self.items} items ({cap.describe_fence()}): "
                f"inclusion shrunk, exclusions grown, by at most {self.tolerance_nmi:.3g} nmi")


def fit_fence(scenario, capacity: Capacity, keep_inside=None, *, who: str = "", key: str | None = None) -> FittedFence:
    """The scenario's fence fitted into ``capacity``; ``keep_inside`` (shapely geometry: starts or
    routes) must stay inside the inclusion and outside the exclusions.  Raises ScenarioError when
    even a fence moved by the whole safety margin does not fit (``who``: the vehicles, for the
    message; ``key``: the scenario key it names)."""
    frame = scenario.frame
    circle = scenario.area.circle
    obstacles = [o.polygon for o in scenario.obstacles]
    area = scenario.area.polygon
    keep = keep_inside if keep_inside is not None and not keep_inside.is_empty else None

    drawn = {}  # each polygon as drawn unsimplified (lat/lon, 10 m): what a fitted one must beat

    def unsimplified(key, poly):
        if key not in drawn:
            drawn[key] = clockwise_latlon(poly, frame)
        return drawn[key]

    def fewer(key, original, fitted, drawn_m):
        """The fitted polygon if it takes fewer items than the original, else the original."""
        mine = clockwise_latlon(fitted, frame, drawn_m) if fitted is not original else unsimplified(key, original)
        first = unsimplified(key, original)
        return (fitted, mine) if len(mine) < len(first) else (original, first)

    def build(tolerance: float) -> FittedFence:
        polys: list[FencePolygon] = []
        circles: list[FenceCircle] = []
        exclusions = []
        inclusion = None
        inclusion_circle = None
        if circle is not None:
            lat, lon = frame.to_latlon(circle.center[0], circle.center[1])
            circles.append(FenceCircle(True, (float(lat), float(lon)), float(circle.radius) * METERS_PER_NMI))
            inclusion_circle = (tuple(circle.center), float(circle.radius))
        else:
            inclusion, latlon = fewer("area", area, *_shrunk(area, tolerance, keep))
            polys.append(FencePolygon(True, latlon))
        for i, obs in enumerate(obstacles):
            grown, as_circle, drawn_m = _grown(obs, _allowed(obs.exterior, tolerance, keep), frame)
            if as_circle is not None:
                exclusions.append(grown)
                circles.append(as_circle)
            else:
                grown, latlon = fewer(i, obs, grown, drawn_m)
                exclusions.append(grown)
                polys.append(FencePolygon(False, latlon))
        items, size = capacity.fence_use([len(p.vertices) for p in polys], len(circles))
        return FittedFence(tuple(polys), tuple(circles), inclusion, inclusion_circle, tuple(exclusions), items, size,
                           tolerance, 0, capacity)

    def fits(f: FittedFence) -> bool:
        return capacity.fence_fits([len(p.vertices) for p in f.polygons], len(f.circles))

    exact = build(0.0)
    original = exact.items
    if capacity.fence_items == 0:
        return FittedFence((), (), None, None, (), 0, None, 0.0, original, capacity)
    if fits(exact):
        return _with_original(exact, original)
    margin = float(scenario.planner.safety_margin_nmi)
    widest = build(margin) if margin > 0 else exact
    if not fits(widest):
        raise ScenarioError(
            f"{who + ': ' if who else ''}the geofence needs {widest.items} items{_bytes(widest)} even moved by the "
            f"whole safety margin ({margin:g} nmi; {original} as drawn), but {capacity.describe_fence()}: raise "
            "planner.safety_margin_nmi, set max_fence_vertices if the vehicle holds more, or 0 for no geofence",
            file=scenario.source, key=key or ("obstacles" if obstacles else "area"))
    low, high = 0.0, margin
    best = widest
    for _ in range(BISECTION_ROUNDS):
        mid = 0.5 * (low + high)
        f = build(mid)
        if fits(f):
            best, high = f, mid
        else:
            low = mid
    return _with_original(best, original)


def _with_original(f: FittedFence, original: int) -> FittedFence:
    return FittedFence(f.polygons, f.circles, f.inclusion, f.inclusion_circle, f.exclusions, f.items, f.size,
                       f.tolerance_nmi, original, f.capacity)


def _bytes(f: FittedFence) -> str:
    return f" ({f.size} bytes)" if f.size is not None else ""


def _allowed(ring, tolerance: float, keep) -> float:
    """How far this polygon may move: the tolerance, kept short of what must stay inside."""
    if tolerance <= 0 or keep is None:
        return max(0.0, tolerance)
    return min(tolerance, CLEARANCE_SHARE * float(shapely.distance(ring, keep)))


def _drawing(d: float) -> float:
    """How far (nmi) the fence as drawn may stray from a polygon moved by ``d``: a quarter of it."""
    return 0.25 * d


def _shrunk(area: Polygon, d: float, keep=None) -> tuple[Polygon, float]:
    """(P, drawing tolerance in m): P with fewer vertices, ``area - d + q <= P <= area - q`` for
    q = d/4, so that P drawn within q stays between ``area - d`` and ``area``; ``area`` itself
    (drawn within 10 m, as unsimplified) when none is found.

    Where ``keep`` (a start on the coast, say) comes closer to the edge than that, P reaches out
    to it along a corridor: there the fence stays where the area's edge is.
    """
    if d <= 0:
        return area, FENCE_TOLERANCE_M
    q = _drawing(d)
    near = None
    if keep is not None:
        near = keep.difference(area.buffer(-(d + q)))  # the part of keep too close to the edge
        near = None if near.is_empty else near
    outer_bound = area.buffer(-q + _EPS)
    inner_bound = area.buffer(-(d - q))
    for share in (1.0, 0.5, 0.25):
        t = (d - 2 * q) * share
        inner = polygon_parts(area.buffer(-(q + 0.6 * t), join_style="mitre", mitre_limit=MITRE_LIMIT))
        if len(inner) != 1:
            continue  # a narrow neck splits it: one inclusion polygon cannot follow both sides
        cand = shapely.simplify(Polygon(inner[0].exterior), 0.4 * t, preserve_topology=True)
        if not isinstance(cand, Polygon) or cand.is_empty or not cand.is_valid:
            continue
        if near is not None:
            links = [shapely.shortest_line(part, cand) for part in shapely.get_parts(near)]
            bridge = shapely.union_all([near, *links]).buffer(q, quad_segs=1)
            cand = _polygon_union(cand, area.intersection(bridge))
            if cand is None or not (area.buffer(_EPS).covers(cand) and cand.buffer(_EPS).covers(keep)):
                continue
        elif not outer_bound.covers(cand):
            continue
        if cand.buffer(_EPS).covers(inner_bound):
            return cand, q * METERS_PER_NMI
    return area, FENCE_TOLERANCE_M


def _polygon_union(a: Polygon, b) -> Polygon | None:
    """``a`` and ``b`` as one polygon without holes, or None if they do not make one."""
    parts = polygon_parts(shapely.union_all([a, b]))
    if len(parts) != 1:
        return None
    return shapely.simplify(Polygon(parts[0].exterior), 0.0)


def _grown(obs: Polygon, d: float, frame) -> tuple[Polygon, FenceCircle | None, float]:
    """(E, circle or None, drawing tolerance in m): a circle around ``obs`` within ``obs + d`` when
    one fits (firmware draws circles exactly), else a polygon ``obs + q <= E <= obs + d - q`` for
    q = d/4; ``obs`` itself when neither is found."""
    if d <= 0:
        return obs, None, FENCE_TOLERANCE_M
    mbc = shapely.minimum_bounding_circle(obs)
    centre = mbc.centroid
    radius = float(shapely.minimum_bounding_radius(obs)) * CIRCLE_PAD
    disc = centre.buffer(radius / math.cos(math.pi / 64), quad_segs=16)  # circumscribed: covers the circle
    if radius > 0 and obs.buffer(d + _EPS).covers(disc):
        lat, lon = frame.to_latlon(centre.x, centre.y)
        return disc, FenceCircle(False, (float(lat), float(lon)), radius * METERS_PER_NMI), 0.0
    q = _drawing(d)
    inner_bound = obs.buffer(q)
    outer_bound = obs.buffer(d - q + _EPS)
    for share in (1.0, 0.5, 0.25):
        t = (d - 2 * q) * share
        outer = polygon_parts(obs.buffer(q + 0.6 * t, join_style="mitre", mitre_limit=MITRE_LIMIT))
        if len(outer) != 1:
            continue
        cand = shapely.simplify(Polygon(outer[0].exterior), 0.4 * t, preserve_topology=True)
        if not isinstance(cand, Polygon) or cand.is_empty or not cand.is_valid:
            continue
        if cand.buffer(_EPS).covers(inner_bound) and outer_bound.covers(cand):
            return cand, None, q * METERS_PER_NMI
    return obs, None, FENCE_TOLERANCE_M


def check_routes_inside(fence: FittedFence, routes) -> None:
    """Proves that every route (name, (n, 2) local path) lies inside the fitted inclusion and outside
    every fitted exclusion; raises InfeasiblePlanError naming the vehicle and the place if one does not."""
    if fence.capacity.fence_items == 0:
        return
    inclusion = fence.inclusion
    if inclusion is None and fence.inclusion_circle is not None:
        (cx, cy), r = fence.inclusion_circle
        inclusion = shapely.Point(cx, cy).buffer(r, quad_segs=64)
    for name, path in routes:
        xy = np.asarray(path, dtype=float).reshape(-1, 2)
        line = shapely.LineString(xy) if len(xy) > 1 else shapely.Point(xy[0])
        if inclusion is not None and not inclusion.buffer(1e-7).covers(line):
            bad = line.difference(inclusion).representative_point()
            raise InfeasiblePlanError(f"{name}'s route leaves its geofence near ({bad.x:.4f}, {bad.y:.4f}) nmi")
        for poly in fence.exclusions:
            inside = line.intersection(poly)
            if not inside.is_empty and (inside.length > 1e-7 or poly.contains(line)):
                bad = inside.representative_point()
                raise InfeasiblePlanError(f"{name}'s route enters an exclusion of its geofence near "
                                          f"({bad.x:.4f}, {bad.y:.4f}) nmi")


def keep_geometry(points) -> object:
    """What must stay inside the fence, from (n, 2) arrays of points or paths."""
    lines = []
    for p in points:
        xy = np.asarray(p, dtype=float).reshape(-1, 2)
        lines.append(shapely.LineString(xy) if len(xy) > 1 else shapely.Point(xy[0]))
    return shapely.union_all(lines) if lines else None

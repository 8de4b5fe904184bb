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
  must;
- when even the whole margin leaves too many items (an archipelago of 80 islands against
  ArduPilot's 84 fence items), the fence keeps the inclusion and as many exclusions as fit,
  moved by the whole margin: nearest to the routes (or the starts) first, the largest first
  among those as near, and :meth:`FittedFence.note` names the obstacles left unfenced.  The
  routes keep the safety margin from those too; only the firmware's backstop is missing there.
  Only a fence whose inclusion alone cannot fit is refused.

:func:`check_routes_inside` then proves each route against the fitted fence: inside the
inclusion, outside every exclusion.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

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
    unfenced: tuple[str, ...] = ()  # obstacles left out of the fence for want of room, by name

    @property
    def simplified(self) -> bool:
        return self.tolerance_nmi > 0

    def note(self) -> str | None:
        cap = self.capacity
        if cap.fence_items == 0:
            return f"no geofence: {cap.source} takes none"
        if not self.simplified:
            return None
        note = (f"geofence simplified from {self.original_items} to {self.items} items ({cap.describe_fence()}): "
                f"inclusion shrunk, exclusions grown, by at most {self.tolerance_nmi:.3g} nmi")
        if self.unfenced:
            fenced = len(self.exclusions)
            note += (f"; {fenced} of {fenced + len(self.unfenced)} obstacles fenced (nearest to the routes, or the starts, first), "
                     f"{len(self.unfenced)} not fenced for want of room (the routes keep the safety margin from "
                     f"them, the firmware's fence does not guard them): {_name_runs(self.unfenced)}")
        return note


def _name_runs(names) -> str:
    """``land001..land011, land013`` for names that number on in runs; other names as they are."""
    out: list[list] = []  # [prefix, width, first, last, first name, last name]
    for name in sorted(names):
        m = re.fullmatch(r"(.*?)(\d+)", name)
        if m and out and out[-1][0] == m.group(1) and out[-1][1] == len(m.group(2)) and out[-1][3] + 1 == int(m.group(2)):
            out[-1][3], out[-1][5] = int(m.group(2)), name
        elif m:
            out.append([m.group(1), len(m.group(2)), int(m.group(2)), int(m.group(2)), name, name])
        else:
            out.append([None, 0, 0, 0, name, name])
    def run(r) -> str:
        if r[4] == r[5]:
            return r[4]
        return f"{r[4]}, {r[5]}" if r[3] == r[2] + 1 else f"{r[4]}..{r[5]}"

    return ", ".join(run(r) for r in out)


def fit_fence(scenario, capacity: Capacity, keep_inside=None, *, who: str = "", key: str | None = None,
              extra_exclusions=()) -> FittedFence:
    """The scenario's fence fitted into ``capacity``; ``keep_inside`` (shapely geometry: starts or
    routes) must stay inside the inclusion and outside the exclusions.  ``extra_exclusions``:
    (name, local polygon) pairs the vehicles keep out of besides the obstacles (water too shallow
    for their class).  When not every exclusion fits, the nearest to ``keep_inside`` (then the
    largest) are fenced and the rest named in ``unfenced``.  Raises ScenarioError when even the
    inclusion alone, moved by the whole safety margin, does not fit (``who``: the vehicles, for the
    message; ``key``: the scenario key it names)."""
    frame = scenario.frame
    circle = scenario.area.circle
    named = [(o.name, o.polygon) for o in scenario.obstacles] + [(n, p) for n, p in extra_exclusions]
    names = [n for n, _ in named]
    obstacles = [p for _, p in named]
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

    parts: dict = {}  # (obstacle or "area", tolerance) -> its fence part, built once

    def inclusion_part(tolerance: float):
        if ("area", tolerance) not in parts:
            if circle is not None:
                lat, lon = frame.to_latlon(circle.center[0], circle.center[1])
                parts["area", tolerance] = (None, FenceCircle(True, (float(lat), float(lon)),
                                                              float(circle.radius) * METERS_PER_NMI), None)
            else:
                inclusion, latlon = fewer("area", area, *_shrunk(area, tolerance, keep))
                parts["area", tolerance] = (inclusion, None, FencePolygon(True, latlon))
        return parts["area", tolerance]

    def exclusion_part(i: int, tolerance: float):
        if (i, tolerance) not in parts:
            obs = obstacles[i]
            grown, as_circle, drawn_m = _grown(obs, _allowed(obs.exterior, tolerance, keep), frame)
            if as_circle is not None:
                parts[i, tolerance] = (grown, as_circle, None)
            else:
                grown, latlon = fewer(i, obs, grown, drawn_m)
                parts[i, tolerance] = (grown, None, FencePolygon(False, latlon))
        return parts[i, tolerance]

    def build(tolerance: float, chosen=None) -> FittedFence:
        chosen = range(len(obstacles)) if chosen is None else chosen
        inclusion, inclusion_circle_item, inclusion_poly = inclusion_part(tolerance)
        polys = [inclusion_poly] if inclusion_poly is not None else []
        circles = [inclusion_circle_item] if inclusion_circle_item is not None else []
        inclusion_circle = (tuple(circle.center), float(circle.radius)) if circle is not None else None
        exclusions = []
        for i in chosen:
            grown, as_circle, poly = exclusion_part(i, tolerance)
            exclusions.append(grown)
            if as_circle is not None:
                circles.append(as_circle)
            else:
                polys.append(poly)
        items, size = capacity.fence_use([len(p.vertices) for p in polys], len(circles))
        taken = set(chosen)
        unfenced = tuple(names[i] for i in range(len(obstacles)) if i not in taken)
        return FittedFence(tuple(polys), tuple(circles), inclusion, inclusion_circle, tuple(exclusions), items, size,
                           tolerance, 0, capacity, unfenced)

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
        return _with_original(_fence_what_fits(build, fits, widest, obstacles, keep, margin, who, original,
                                               capacity, scenario, key), original)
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


def _fence_what_fits(build, fits, widest: FittedFence, obstacles, keep, margin: float, who: str, original: int,
                     capacity: Capacity, scenario, key) -> FittedFence:
    """The inclusion and, moved by the whole margin, the exclusions that fit: nearest to ``keep``
    first (in steps of twice the margin: everything the routes pass as close counts as near), the
    largest first among those as near; an exclusion too big for the room left is skipped, and
    smaller ones after it still tried."""
    alone = build(margin, ())
    if not fits(alone):
        raise ScenarioError(
            f"{who + ': ' if who else ''}the geofence's inclusion alone needs {alone.items} items{_bytes(alone)} even "
            f"moved by the whole safety margin ({margin:g} nmi; {original} items with every obstacle as drawn), but "
            f"{capacity.describe_fence()}: simplify the area, raise planner.safety_margin_nmi, set max_fence_vertices "
            "if the vehicle holds more, or 0 for no geofence",
            file=scenario.source, key=key or "area")
    step = max(2.0 * margin, 1e-9)
    near = [math.inf if keep is None else float(shapely.distance(o, keep)) for o in obstacles]
    order = sorted(range(len(obstacles)),
                   key=lambda i: (math.ceil(near[i] / step) if math.isfinite(near[i]) else math.inf,
                                  -obstacles[i].area, i))
    chosen: list[int] = []
    best = alone
    for i in order:
        f = build(margin, sorted(chosen + [i]))
        if fits(f):
            chosen.append(i)
            best = f
    return best


def _with_original(f: FittedFence, original: int) -> FittedFence:
    return replace(f, original_items=original)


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

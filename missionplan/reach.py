"""Which water the vehicles can reach and search, and which they cannot (pockets).

Vehicles keep the safety margin from every obstacle and from the edge of the sea area.
Where islands stand closer than twice the margin, the channel between them is closed, and
the free water (where a vehicle may be) falls into pieces.  A piece no vehicle of a class
starts in, or can see from its start, is a *pocket*: that class can never stand there.

For each value class this module finds:

* ``place``: where its detection points may stand -- its water, within the free water the
  router uses (outside the obstacles inflated exactly as :func:`missionplan.routing.costs.keep_out`
  inflates them), in a piece its vehicles reach;
* ``water``: the part of its water those points can cover (within the design radius of
  ``place``): what the layout must cover;
* ``left_out``: the rest, with each piece reported -- where, how large, and the margin at
  which it would open (the narrowest channel on the way is twice that), or that no margin
  opens it (it is cut off by land or by the edge of the area).

Water left out counts as uncovered.  :func:`check_reach` refuses it unless
``planner.min_coverage`` allows that much, with a message saying where it is and what opens it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from .errors import ScenarioError
from .geometry import polygon_parts

# Water left out below this (nmi^2, relative to the class's water) is a seam artefact of the
# polygon operations, not a pocket.
LEFT_OUT_TOLERANCE = 1e-9
# The opening margin is found on a ladder of margins, then refined by bisection to this share
# of the margin.
LADDER_STEPS = 4
REFINE_ROUNDS = 3
MAX_POCKETS_NAMED = 3


@dataclass(frozen=True)
class Pocket:
    """A piece of water a value class's points cannot cover."""

    value_class: str
    vehicle_class: str
    centre: tuple[float, float]  # local nmi, a point inside the piece
    area_nmi2: float
    opens_at_margin_nmi: float | None  # a margin that opens it; None: none does (cut off by land or the area's edge)
    closed_at_margin_nmi: float  # a margin that does not: the opening margin lies between the two

    @property
    def channel_nmi(self) -> float | None:
        """Width of the narrowest channel on the way in (twice the margin that just opens it), or None."""
        if self.opens_at_margin_nmi is None:
            return None
        return self.opens_at_margin_nmi + self.closed_at_margin_nmi


@dataclass(frozen=True)
class ClassReach:
    """One value class: where its points stand, what they cover, what is left out."""

    value_class: str
    vehicle_class: str
    radius: float
    place: object  # shapely geometry
    water: object  # the class's coverable water
    left_out: object  # the class's water no point can cover
    pockets: tuple[Pocket, ...]
    free_pieces: int  # pieces of free water (any class's vehicles)
    unreached_pieces: int  # of those, pieces none of this class's vehicles reaches
    unreached_area_nmi2: float
    left_out_share: float  # share of the class's coverage samples in left-out water

    @property
    def left_out_nmi2(self) -> float:
        return 0.0 if self.left_out.is_empty else float(self.left_out.area)


@dataclass(frozen=True)
class Reach:
    classes: tuple[ClassReach, ...]

    def of(self, value_class: str) -> ClassReach:
        for c in self.classes:
            if c.value_class == value_class:
                return c
        raise KeyError(value_class)

    @property
    def left_out_nmi2(self) -> float:
        return sum(c.left_out_nmi2 for c in self.classes)

    @property
    def pockets(self) -> tuple[Pocket, ...]:
        return tuple(p for c in self.classes for p in c.pockets)


def class_obstacles(scenario, vehicle_class) -> tuple:
    """The polygons a class's vehicles keep clear of: the scenario's obstacles and the class's
    own no-go water (too shallow for it, say)."""
    own = getattr(scenario, "class_no_go", None) or {}
    return tuple(o.polygon for o in scenario.obstacles) + tuple(own.get(vehicle_class.name, ()))


def free_water(area, obstacles, margin: float):
    """The water a vehicle may be in: ``area`` outside the obstacles inflated by the margin."""
    from .routing.costs import keep_out

    return shapely.difference(area, keep_out(obstacles, area, margin))


def reached_pieces(pieces: list, starts, land) -> list[int]:
    """The indices of the ``pieces`` of free water the starts are in, or see along a leg clear of
    ``land`` (a start within the margin of the coast reaches the free water next to it)."""
    if not pieces:
        return []
    shapely.prepare(pieces)
    reached = set()
    for sx, sy in starts:
        p = shapely.Point(sx, sy)
        inside = [k for k, g in enumerate(pieces) if g.covers(p)]
        if inside:
            reached.update(inside)
            continue
        dist = shapely.distance(np.asarray(pieces, dtype=object), p)
        k = int(np.argmin(dist))
        line = shapely.shortest_line(p, pieces[k])
        if land is None or land.is_empty or not line.crosses(land) and not line.within(land):
            reached.add(k)
    return sorted(reached)


def _class_place(scenario, regions, vehicle_class, value_class: str, margin: float, cache: dict | None = None):
    """(place, free pieces, reached pieces) of one value class at ``margin``.  ``cache`` keeps the
    free water per (class no-go, margin): classes without no-go of their own share it."""
    obstacles = class_obstacles(scenario, vehicle_class)
    area = scenario.area.polygon
    key = (vehicle_class.name if scenario.class_no_go.get(vehicle_class.name) else None, round(margin, 12))
    free = cache.get(key) if cache is not None else None
    if free is None:
        free = free_water(area, obstacles, margin)
        if cache is not None:
            cache[key] = free
    land = shapely.union_all(list(obstacles)) if obstacles else None
    starts = [v.start for v in scenario.vehicles if v.vehicle_class is vehicle_class]
    pieces = polygon_parts(free)
    reached = reached_pieces(pieces, starts, land)
    reach = shapely.union_all([pieces[k] for k in reached]) if reached else shapely.Polygon()
    place = shapely.intersection(regions.water_of(value_class), reach)
    return place, pieces, reached


def analyse_reach(scenario, regions, *, grid_nmi: float | None = None) -> Reach:
    """Where each value class's points may stand and what they can cover (see the module doc)."""
    from .layout.coverage import DESIGN_RADIUS_FACTOR, coverage_samples, in_left_out

    planner = scenario.planner
    margin = planner.safety_margin_nmi
    grid = planner.coverage_grid_nmi if grid_nmi is None else grid_nmi
    serving = {c.serves: c for c in scenario.vehicle_classes}
    wanted = ["all"] if "all" in serving else [vc for vc in ("high", "low") if vc in serving]
    out = []
    cache: dict = {}
    for vc in wanted:
        cls = serving[vc]
        water = regions.water_of(vc)
        if water.is_empty or water.area <= 1e-6:
            continue
        rd = cls.detection_radius_nmi * DESIGN_RADIUS_FACTOR
        place, free_pieces, reached = _class_place(scenario, regions, cls, vc, margin, cache)
        unreached = [g for k, g in enumerate(free_pieces) if k not in set(reached)]
        reachable = shapely.buffer(place, rd * (1 - 1e-6), quad_segs=16) if not place.is_empty else shapely.Polygon()
        left = shapely.difference(water, reachable) if not reachable.is_empty else water
        tol = LEFT_OUT_TOLERANCE * max(1.0, water.area)
        left_parts = [g for g in polygon_parts(left) if g.area > tol]
        left = shapely.union_all(left_parts) if left_parts else shapely.Polygon()
        coverable = shapely.difference(water, left) if left_parts else water
        share = 0.0
        if left_parts:
            samples = coverage_samples(water, grid)
            if len(samples):
                share = float(in_left_out(left, samples).mean())
        pockets = _pockets(scenario, regions, cls, vc, left_parts, margin, rd, cache)
        out.append(ClassReach(vc, cls.name, cls.detection_radius_nmi, place, coverable, left, pockets,
                              len(free_pieces), len(unreached), float(sum(g.area for g in unreached)), share))
    return Reach(tuple(out))


def _pockets(scenario, regions, cls, vc, parts, margin: float, rd: float, cache: dict) -> tuple[Pocket, ...]:
    """Each left-out piece with the largest margin at which a point could cover it."""
    if not parts:
        return ()
    reps = np.array([[p.representative_point().x, p.representative_point().y] for p in parts])

    def opened(m: float, which: np.ndarray) -> np.ndarray:
        place, _, _ = _class_place(scenario, regions, cls, vc, m, cache)
        if place.is_empty:
            return np.zeros(len(which), dtype=bool)
        return shapely.distance(place, shapely.points(reps[which])) <= rd

    # lo[i] opens piece i (nan: none tried yet does), hi[i] does not: the opening margin lies between
    lo = np.full(len(parts), np.nan)
    hi = np.full(len(parts), margin)
    todo = np.arange(len(parts))
    for k in range(1, LADDER_STEPS + 1):
        m = margin * (1 - k / LADDER_STEPS)
        if not len(todo):
            break
        ok = opened(m, todo)
        lo[todo[ok]] = m
        hi[todo[~ok]] = m
        todo = todo[~ok]
    for _ in range(REFINE_ROUNDS):  # bisection; pieces in one bracket share the trial margins
        found = np.flatnonzero(np.isfinite(lo))
        mids = np.round((lo[found] + hi[found]) / 2, 12)
        for m in np.unique(mids):
            sel = found[mids == m]
            ok = opened(float(m), sel)
            lo[sel[ok]] = m
            hi[sel[~ok]] = m
    out = []
    for p, rep, a, b in zip(parts, reps, lo, hi):
        out.append(Pocket(vc, cls.name, (float(rep[0]), float(rep[1])), float(p.area),
                          None if not np.isfinite(a) else float(a), float(b)))
    out.sort(key=lambda q: -q.area_nmi2)
    return tuple(out)


def _where(scenario, xy) -> str:
    from .maps.chart import dm_label

    lon, lat = scenario.frame.xy_to_lonlat_array(np.asarray(xy, dtype=float))[0]
    return f"{dm_label(lat, 'lat', 0.1)} {dm_label(lon, 'lon', 0.1)}"


def describe_pocket(scenario, p: Pocket) -> str:
    """One pocket in words: where, how large, what would open it."""
    text = f"{p.area_nmi2:.3g} nmi^2 at {_where(scenario, p.centre)}"
    if p.opens_at_margin_nmi is None:
        shallow = f", water too shallow for class {p.vehicle_class}" if scenario.class_no_go.get(p.vehicle_class) else ""
        return text + f" (cut off by land{shallow} or the area's edge: no margin opens it)"
    return (text + f" (the narrowest channel on the way is about {p.channel_nmi:.2g} nmi wide: a safety margin of "
            f"{p.opens_at_margin_nmi:.3g} nmi or less opens it)")


def left_out_share(reach: Reach, regions, grid_nmi: float) -> float:
    """The share of all coverage samples (every value class's) that lie in left-out water: what
    the coverage check will count as uncovered at best."""
    from .layout.coverage import coverage_samples

    if not any(c.left_out_share > 0 for c in reach.classes):
        return 0.0
    counts = [len(coverage_samples(regions.water_of(c.value_class), grid_nmi)) for c in reach.classes]
    total = sum(counts)
    return sum(c.left_out_share * k for c, k in zip(reach.classes, counts)) / total if total else 0.0


def check_reach(scenario, regions=None, reach: Reach | None = None) -> Reach:
    """The scenario's reach; raises ScenarioError (key planner.min_coverage) when water no vehicle
    can search is more than ``planner.min_coverage`` allows to leave out."""
    from .regions import classify_regions

    regions = classify_regions(scenario) if regions is None else regions
    reach = analyse_reach(scenario, regions) if reach is None else reach
    pockets = sorted(reach.pockets, key=lambda p: -p.area_nmi2)
    if not pockets:
        return reach
    need = scenario.planner.min_coverage
    share = left_out_share(reach, regions, scenario.planner.coverage_grid_nmi)
    if share > 1.0 - need + 1e-12:
        named = "; ".join(describe_pocket(scenario, p) for p in pockets[:MAX_POCKETS_NAMED])
        more = f"; and {len(pockets) - MAX_POCKETS_NAMED} more" if len(pockets) > MAX_POCKETS_NAMED else ""
        classes = ", ".join(sorted({f"{p.value_class}-value water (class {p.vehicle_class})" for p in pockets}))
        margin = scenario.planner.safety_margin_nmi
        allow = math.floor((1.0 - share) * 1e6) / 1e6
        raise ScenarioError(
            f"{reach.left_out_nmi2:.3g} nmi^2 of water in {len(pockets)} piece(s) cannot be searched: no vehicle "
            f"can stand within its detection radius of it while keeping the {margin:g}-nmi safety margin "
            f"({classes}): {named}{more}. That is {100 * share:.3g}% of the coverage samples; set "
            f"planner.min_coverage = {allow:g} or less to plan without it, or lower planner.safety_margin_nmi",
            file=scenario.source, key="planner.min_coverage",
        )
    return reach


def reach_summary(scenario, reach: Reach) -> list[str]:
    """Lines for ``missionplan validate``: pieces of free water, pockets, water left out."""
    lines = []
    for c in reach.classes:
        text = f"  reach ({c.value_class}, class {c.vehicle_class}): free water in {c.free_pieces} piece(s)"
        if c.unreached_pieces:
            text += (f", {c.unreached_pieces} that no {c.vehicle_class} vehicle reaches "
                     f"({c.unreached_area_nmi2:.3g} nmi^2)")
        if c.pockets:
            text += f"; {c.left_out_nmi2:.3g} nmi^2 left out of the coverage ({100 * c.left_out_share:.3g}% of samples)"
        elif c.unreached_pieces:
            text += "; all within detection range of reached water"
        lines.append(text)
        for p in c.pockets[:MAX_POCKETS_NAMED]:
            lines.append(f"    pocket: {describe_pocket(scenario, p)}")
        if len(c.pockets) > MAX_POCKETS_NAMED:
            lines.append(f"    and {len(c.pockets) - MAX_POCKETS_NAMED} more pocket(s)")
    return lines

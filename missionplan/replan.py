"""Re-planning the rest of a search among the vehicles still searching.

When a vehicle is lost mid-mission, its unsearched detection points, together with every
survivor's own unsearched points, are shared out again.  Each survivor starts where its new
route begins (the waypoint it is heading for, :attr:`Survivor.start`) after the travel it has
committed to (:attr:`Survivor.lead_nmi`), with the endurance it has left, and the router of
:mod:`missionplan.routing` minimises the longest remaining mission time.

Who may search what: a point goes to the survivors whose class serves its value class.  When
no survivor serves a value class, its points go to survivors of a class that may stand in for
one of the classes serving it (``stands_in_for`` in the scenario); a point that no survivor may
search is left unassigned and reported with the water only it covers.

:func:`replan_remaining` is the default policy: ``ReplanRequest -> ReplanResult``.  A fleet
script may pass any other callable of that shape to :mod:`dispatch.live`.
:func:`continuation` turns a planned route into the mission a running vehicle is sent: what it
holds up to the item it is heading for, then the new route.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
import shapely.ops

from .errors import InternalError, UserInputError
from .mission import FencePolygon, MavCmd, Mission
from .missions import clockwise_latlon, end_items, mission_items, mission_shell, route_items
from .routing import RouteVehicle, RoutingProblem, build_cost_matrix, solve_routes
from .routing.paths import path_through
from .scenario import PlannerParams, VehicleClass
from .searchplan import SearchPlan

# A re-plan must be quick (a fleet is waiting): a smaller GA than a whole plan's, which on this
# project's 2-core machine shares 300 points among 3 survivors in about 2 s within 1-2% of the
# full run (benchmarks/replan_after_loss.py); the time limit only bounds an overloaded machine.
REPLAN_PARAMS = PlannerParams(population=40, generations=200, elite=8, time_limit_s=4.0)


@dataclass(frozen=True)
class Survivor:
    """A vehicle that can take a share of the remaining search."""

    name: str
    vehicle_class: str
    start: tuple[float, float]  # local nmi: where its new route begins
    lead_nmi: float = 0.0  # travel (and holding, as distance) it must still do before it is there
    endurance_left_nmi: float = math.inf


@dataclass(frozen=True)
class ReplanRequest:
    """Everything a policy needs: the plan, the survivors and the points still to search."""

    plan: SearchPlan
    survivors: tuple[Survivor, ...]
    remaining: tuple[int, ...]  # detection points not yet searched
    owner: dict = field(default_factory=dict)  # point -> vehicle that held it (tie-breaks only)
    reason: str = ""
    seed: int = 0


@dataclass(frozen=True, eq=False)
class PlannedRoute:
    """One survivor's new route: the points in visiting order and, if known, the path flown."""

    vehicle: str
    points: tuple[int, ...]
    path_xy: np.ndarray | None = None  # start first, then every vertex (detours included)
    kinds: tuple[str, ...] | None = None  # "start", "detection", "detour" per vertex of path_xy
    time_h: float = 0.0  # remaining mission time, lead included
    length_nmi: float = 0.0  # remaining travel, lead included
    feasible: bool = True  # within the endurance left


@dataclass(frozen=True, eq=False)
class ReplanResult:
    routes: tuple[PlannedRoute, ...]
    unassigned: tuple[int, ...] = ()  # points no survivor may search
    seconds: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def longest_h(self) -> float:
        return max((r.time_h for r in self.routes), default=0.0)

    def route(self, name: str) -> PlannedRoute:
        for r in self.routes:
            if r.vehicle == name:
                return r
        raise KeyError(name)


# --- who may search what ----------------------------------------------------------------------
def _served(cls: VehicleClass) -> frozenset[str]:
    return frozenset(("high", "low", "all")) if cls.serves == "all" else frozenset((cls.serves, "all"))


def may_search(plan: SearchPlan, survivors, remaining) -> dict[str, set[str]]:
    """Survivor name -> the value classes of ``remaining``'s water it may search: those its class
    serves, and, for water no survivor serves, those of a class it stands in for."""
    classes = {c.name: c for c in plan.classes}
    may: dict[str, set[str]] = {}
    for s in survivors:
        may[s.name] = set(_served(classes[s.vehicle_class]))
    served_by_someone = set().union(*may.values()) if may else set()
    for vc in sorted({plan.value_class[p] for p in remaining} - served_by_someone):
        # no survivor serves this water: the first class in the scenario's order that stands in
        # for a class serving it takes it over
        serving = {c.name for c in plan.classes if vc in _served(c)}
        for c in plan.classes:
            takers = [s.name for s in survivors if s.vehicle_class == c.name]
            if takers and serving & set(c.stands_in_for):
                for name in takers:
                    may[name].add(vc)
                break
    return may


def share_out(plan: SearchPlan, survivors, remaining, owner=None) -> tuple[dict[str, list[int]], list[int]]:
    """Which group of survivors searches which remaining point.

    Returns ``({group key: points}, unassigned)`` where a group key is the comma-joined names of
    survivors that may search the same value classes.  Every point lands in one group at most,
    so the router's groups never overlap."""
    owner = owner or {}
    may = may_search(plan, survivors, remaining)
    groups: dict[frozenset, list[str]] = {}
    for s in survivors:
        groups.setdefault(frozenset(may[s.name]), []).append(s.name)
    keys = {vcs: ",".join(names) for vcs, names in groups.items()}
    shares: dict[str, list[int]] = {key: [] for key in keys.values()}
    unassigned = []
    for p in remaining:
        vc = plan.value_class[p]
        candidates = [vcs for vcs in groups if vc in vcs]
        if not candidates:
            unassigned.append(int(p))
            continue
        held_by = owner.get(int(p))
        chosen = next((vcs for vcs in candidates if held_by in groups[vcs]), candidates[0])
        shares[keys[chosen]].append(int(p))
    return shares, unassigned


# --- the default policy -----------------------------------------------------------------------
def replan_remaining(request: ReplanRequest, params: PlannerParams = REPLAN_PARAMS) -> ReplanResult:
    """Shares the remaining points among the survivors, minimising the longest remaining mission time."""
    t0 = time.perf_counter()
    plan = request.plan
    classes = {c.name: c for c in plan.classes}
    by_name = {s.name: s for s in request.survivors}
    remaining = sorted({int(p) for p in request.remaining})
    shares, unassigned = share_out(plan, request.survivors, remaining, request.owner)
    notes = []
    routed: list[tuple[Survivor, list[int]]] = []
    empty: list[Survivor] = []
    for key, points in shares.items():
        members = [by_name[n] for n in key.split(",")]
        if not points:
            empty.extend(members)
            continue
        if len(points) < len(members):
            # fewer points than vehicles: the ones with the least still to do take them
            members.sort(key=lambda s: (s.lead_nmi / classes[s.vehicle_class].speed_kn, s.name))
            empty.extend(members[len(points):])
            members = members[:len(points)]
        routed.extend((s, points) for s in members)
    routes = [PlannedRoute(s.name, (), np.array([s.start], dtype=float), ("start",),
                           time_h=s.lead_nmi / classes[s.vehicle_class].speed_kn, length_nmi=s.lead_nmi,
                           feasible=s.lead_nmi <= s.endurance_left_nmi) for s in empty]
    if routed:
        points = sorted({p for _, pts in routed for p in pts})
        local = {p: i for i, p in enumerate(points)}
        vehicles = []
        for s, pts in routed:
            cls = classes[s.vehicle_class]
            endurance = max(1e-9, s.endurance_left_nmi)
            vehicles.append(RouteVehicle(s.name, snap_to_water(plan, s.start), speed_kn=cls.speed_kn,
                                         dwell_s=cls.dwell_s, endurance_nmi=endurance,
                                         allowed=np.array([local[p] for p in pts]), lead_nmi=s.lead_nmi))
        problem = RoutingProblem(plan.points[points], tuple(vehicles), plan.obstacles, area=plan.area,
                                 safety_margin_nmi=plan.safety_margin_nmi, objective="time")
        result = solve_routes(problem, params, seed=request.seed)
        notes.extend(result.notes)
        for r in result.routes:
            if r.idle:  # the router left it no points: it only ends the leg it is on, as the survivors left over above
                s = by_name[r.name]
                routes.append(PlannedRoute(r.name, (), r.path_xy, r.kinds,
                                           time_h=s.lead_nmi / classes[s.vehicle_class].speed_kn,
                                           length_nmi=s.lead_nmi, feasible=s.lead_nmi <= s.endurance_left_nmi))
                continue
            routes.append(PlannedRoute(r.name, tuple(points[i] for i in r.order), r.path_xy, r.kinds,
                                       time_h=r.time_h, length_nmi=r.length_nmi + r.lead_nmi, feasible=r.feasible))
    order = {s.name: i for i, s in enumerate(request.survivors)}
    routes.sort(key=lambda r: order[r.vehicle])
    if unassigned:
        notes.append(f"{len(unassigned)} point(s) of value class(es) "
                     f"{', '.join(sorted({plan.value_class[p] for p in unassigned}))} have no survivor allowed to "
                     "search them")
    return ReplanResult(tuple(routes), tuple(unassigned), time.perf_counter() - t0, tuple(notes))


def snap_to_water(plan: SearchPlan, xy) -> tuple[float, float]:
    """``xy`` if it lies in open water, else the nearest point of open water (a position fix
    that strays onto an obstacle or outside the area must not stop a re-plan)."""
    x, y = float(xy[0]), float(xy[1])
    water = plan.water
    if water.covers(shapely.Point(x, y)):
        return (x, y)
    inner = water.buffer(-1e-4)
    target = inner if not inner.is_empty else water
    p = shapely.ops.nearest_points(target, shapely.Point(x, y))[0]
    return (float(p.x), float(p.y))


# --- the mission a running vehicle is sent ----------------------------------------------------
def route_path(plan: SearchPlan, route: PlannedRoute, start) -> tuple[np.ndarray, tuple[str, ...]]:
    """The route's path (detours around obstacles included) from ``start``, as the router would fly
    it; used for routes a policy returned without one."""
    if route.path_xy is not None and route.kinds is not None:
        return np.asarray(route.path_xy, dtype=float), tuple(route.kinds)
    start = snap_to_water(plan, start)
    pts = list(route.points)
    xy = np.vstack([plan.points[pts].reshape(-1, 2), np.asarray([start], dtype=float)])
    cm = build_cost_matrix(xy, plan.obstacles, area=plan.area, margin_nmi=plan.safety_margin_nmi, n_points=len(pts))
    nodes = [len(pts)] + list(range(len(pts)))
    return path_through(nodes, xy[nodes], cm.leg)


# Items a vehicle never moves on from by itself, or that end its mission: a new route goes
# before them, never after.
END_COMMANDS = frozenset({MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_RETURN_TO_LAUNCH, MavCmd.NAV_LAND})


def kept_prefix(held: Mission, committed: int) -> int:
    """How many of ``held``'s items a continuation keeps for a vehicle heading for item ``committed``:
    up to and including that item, but never an end item (a loiter would never let it go on)."""
    if not held.items:
        return 0  # a vehicle called in from idle holds nothing to keep
    k = max(0, min(int(committed), len(held.items) - 1))
    while k > 0 and int(held.items[k].command) in END_COMMANDS:
        k -= 1
    return k + 1


def continuation(plan: SearchPlan, vehicle: str, held: Mission, held_points, committed: int,
                 route: PlannedRoute, start=None) -> tuple[Mission, tuple[int | None, ...]]:
    """The mission to send ``vehicle``, which holds ``held`` (item -> point map ``held_points``) and
    is heading for its item ``committed`` (an index of ``held.items``): those items unchanged,
    then ``route`` (from ``start`` when the route brings no path of its own).

    Keeping the items up to the one it is heading for unchanged means an upload while it runs
    never changes what it is doing (ArduPilot writes items in place as they arrive), and the
    items it has reached keep their meaning.  Returns the mission and its item -> point map; the
    first new item is :func:`kept_prefix` ``(held, committed)``."""
    cls = plan.vehicle(vehicle).vehicle_class
    if not held.items:
        return first_mission(plan, vehicle, held, route, start)
    keep = kept_prefix(held, committed)
    prefix = list(held.items[:keep])
    prefix_points = list(held_points[:keep])
    new: list = []
    new_points: list[int | None] = []
    if route.points:
        if start is None and route.path_xy is None:
            raise InternalError(f"the route of {vehicle} has neither a path nor a start")
        path, kinds = route_path(plan, route, start if start is not None else route.path_xy[0])
        new = route_items(plan.frame.xy_to_lonlat_array(path[1:]), kinds[1:], cls, plan.end_action)
        order = iter(route.points)
        new_points = [int(next(order)) if kind == "detection" else None for kind in kinds[1:]]
        new_points += [None] * (len(new) - len(new_points))
    else:
        last = next((it for it in reversed(prefix) if it.has_position), None)
        if last is not None:
            new = end_items((last.y, last.x), cls, plan.end_action)
            new_points = [None] * len(new)
    mission = replace(held, items=tuple(prefix) + tuple(new), current_item=keep - 1)
    return mission, tuple(prefix_points) + tuple(new_points)


def stand_in_shell(plan: SearchPlan, vehicle: str, sibling: Mission | None = None) -> Mission:
    """What a vehicle the plan left idle holds as far as a re-plan is concerned: no items, home
    and rally point at its start, and the geofence of ``sibling`` (a mission of the plan for a
    vehicle of its class, whose fence was fitted to the same firmware and water), else the sea
    area and the obstacles as they are."""
    v = plan.vehicle(vehicle)
    start = plan.frame.xy_to_lonlat_array(np.asarray([v.start], dtype=float))[0]
    if sibling is not None:
        return mission_shell(v.vehicle_class, start, sibling.fence_polygons, sibling.fence_circles)
    polygons = [FencePolygon(True, clockwise_latlon(plan.area, plan.frame))]
    polygons += [FencePolygon(False, clockwise_latlon(o, plan.frame)) for o in plan.obstacles]
    return mission_shell(v.vehicle_class, start, polygons)


def first_mission(plan: SearchPlan, vehicle: str, shell: Mission, route: PlannedRoute,
                  start=None) -> tuple[Mission, tuple[int | None, ...]]:
    """The whole mission of a vehicle that holds none (called in from idle): ``route`` from
    ``start`` as a plan's mission flies it (the class's speed, a waypoint at the start, the
    detection points, the end action; home and rally point at the start), with ``shell``'s
    fence; and its item -> point map."""
    cls = plan.vehicle(vehicle).vehicle_class
    if not route.points:
        return replace(shell, items=(), current_item=0), ()
    if start is None and route.path_xy is None:
        raise InternalError(f"the route of {vehicle} has neither a path nor a start")
    path, kinds = route_path(plan, route, start if start is not None else route.path_xy[0])
    lonlat = plan.frame.xy_to_lonlat_array(path)
    items = mission_items(lonlat, kinds, cls, plan.end_action)
    order = iter(route.points)
    points = [None] + [int(next(order)) if kind == "detection" else None for kind in kinds]
    points += [None] * (len(items) - len(points))
    # home and rally point where it sets out from, as a plan's mission has them at the vehicle's start
    here = (float(lonlat[0][1]), float(lonlat[0][0]), 0.0)
    return replace(shell, items=tuple(items), current_item=0, home=here, rally_points=(here,)), tuple(points)


def check_policy_result(request: ReplanRequest, result: ReplanResult) -> None:
    """A policy's answer must give each remaining point to at most one survivor allowed it, and
    no searched point to anyone; raises UserInputError naming what is wrong."""
    if not isinstance(result, ReplanResult):
        raise UserInputError(f"the re-planning policy returned {type(result).__name__}, not a ReplanResult",
                             key="policy")
    names = {s.name for s in request.survivors}
    remaining = set(int(p) for p in request.remaining)
    seen: set[int] = set()
    for r in result.routes:
        if r.vehicle not in names:
            raise UserInputError(f"the policy routes {r.vehicle!r}, which is not a survivor", key="policy")
        for p in r.points:
            if p not in remaining:
                raise UserInputError(f"the policy sends {r.vehicle} to point {p}, which is not left to search",
                                     key="policy")
            if p in seen:
                raise UserInputError(f"the policy gives point {p} to two vehicles", key="policy")
            seen.add(p)



"""A synthetic archipelago plan at the sizes the maps must cope with (80+ islands, 2000 points, 16 vehicles).

The scenario is real (islands, value map, two vehicle classes, fences) and so are the
missions (built by :func:`missionplan.build_mission`, fences included).  The layout and the
routes are made here, quickly, instead of by the planner: detection points on a staggered
grid in each class's water, shared among a class's vehicles by angle around the start, each
share visited in nearest-neighbour order on straight legs.  That is enough for what the map
tests check (what is drawn, where, and how fast) and takes a second rather than the minutes
the planner needs at this size; the routes may cross islands, which no real plan does.
"""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import shapely
from scipy.spatial import cKDTree

from missionplan import GeoPoint, Obstacle, PlannerParams, Scenario, SeaArea, ValueMap, VehicleClass
from missionplan.layout import Layout
from missionplan.layout.coverage import CoverageReport
from missionplan import missions
from missionplan.missions import build_mission
from missionplan.pipeline import Plan, VehiclePlan
from missionplan.regions import classify_regions
from missionplan.routing.problem import GAHistory, RoutingResult, VehicleRoute


def _islands(rng, count: int, size: float, start: tuple[float, float]) -> list[Obstacle]:
    """``count`` blob-shaped islands inside a size x size box, apart from each other and the start."""
    out, placed = [], []
    for _ in range(count * 50):
        if len(out) == count:
            break
        c = rng.uniform(0.06 * size, 0.94 * size, 2)
        r = rng.uniform(0.25, 1.4) * size / 60.0
        if math.dist(c, start) < 4 * r + 2 or any(math.dist(c, p) < r + q + 0.45 for p, q in placed):
            continue
        k = int(rng.integers(7, 15))
        t = np.sort(rng.uniform(0, 2 * math.pi, k))
        rr = r * rng.uniform(0.6, 1.0, k)
        poly = shapely.Polygon(np.column_stack([c[0] + rr * np.cos(t), c[1] + rr * np.sin(t)]))
        if not poly.is_valid:
            continue
        placed.append((c, r))
        out.append(Obstacle(f"island{len(out) + 1:03d}", shapely.normalize(poly)))
    return out


def archipelago_scenario(*, islands: int = 82, size: float = 60.0, vehicles: int = 16, radius: float = 0.8,
                         seed: int = 5, origin: tuple[float, float] = (9.6, 123.9)) -> Scenario:
    rng = np.random.default_rng(seed)
    start = (1.0, 1.0)
    area = SeaArea.from_vertices([(0, 0), (0, size), (size, size), (size, 0)])
    hot = [((0.3 * size, 0.7 * size), 0.2 * size, 1.0), ((0.75 * size, 0.3 * size), 0.18 * size, 0.9)]
    value_map = ValueMap.gaussian_hotspots(area.polygon.bounds, size / 60.0, hot, background=0.1)
    half = vehicles // 2
    fine = VehicleClass("fine", vehicles - half, radius, speed_kn=4.0, depth_m=30.0, dwell_s=60.0, serves="high")
    wide = VehicleClass("wide", half, 1.5 * radius, speed_kn=4.0, depth_m=50.0, dwell_s=60.0, serves="low",
                        firmware="px4")
    return Scenario(name="archipelago", origin=GeoPoint(*origin), area=area,
                    obstacles=tuple(_islands(rng, islands, size, start)), value_map=value_map,
                    vehicle_classes=(fine, wide), starts=start, planner=PlannerParams(), seed=seed)


def _grid_points(water, radius: float) -> np.ndarray:
    """A staggered grid of spacing radius*sqrt(3) clipped to ``water`` (not a proven cover)."""
    x0, y0, x1, y1 = water.bounds
    dx = radius * math.sqrt(3.0)
    dy = 1.5 * radius
    pts = []
    for j, y in enumerate(np.arange(y0 + dy / 2, y1, dy)):
        xs = np.arange(x0 + (dx / 2 if j % 2 else 0.0) + dx / 4, x1, dx)
        pts.append(np.column_stack([xs, np.full(len(xs), y)]))
    pts = np.vstack(pts)
    return pts[shapely.contains_xy(water, pts[:, 0], pts[:, 1])]


def _nearest_neighbour_order(start, pts: np.ndarray) -> list[int]:
    left = list(range(len(pts)))
    order, here = [], np.asarray(start, dtype=float)
    tree = cKDTree(pts)
    used = np.zeros(len(pts), dtype=bool)
    for _ in range(len(pts)):
        k = min(len(pts), 16)
        while True:
            _, idx = tree.query(here, k=k)
            idx = np.atleast_1d(idx)
            free = [i for i in idx if not used[i]]
            if free or k == len(pts):
                break
            k = min(len(pts), 4 * k)
        i = free[0] if free else left[0]
        used[i] = True
        order.append(int(i))
        here = pts[i]
    return order


def _routes(scenario, points, classes) -> tuple[list[VehiclePlan], list[VehicleRoute]]:
    """Each class's points shared among its vehicles by angle around the start, in nearest-neighbour order."""
    vehicles, routes = [], []
    for cls in scenario.vehicle_classes:
        idx = np.flatnonzero(np.asarray(classes) == cls.serves)
        members = [v for v in scenario.vehicles if v.vehicle_class is cls]
        start = np.asarray(members[0].start)
        angle = np.arctan2(points[idx, 1] - start[1], points[idx, 0] - start[0])
        shares = np.array_split(idx[np.argsort(angle, kind="stable")], len(members))
        for v, share in zip(members, shares):
            order = [int(share[i]) for i in _nearest_neighbour_order(v.start, points[share])]
            path = np.vstack([[v.start], points[order]])
            kinds = ("start",) + ("detection",) * len(order)
            length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            hours = length / cls.speed_kn + cls.dwell_s * len(order) / 3600.0
            route = VehicleRoute(v.name, tuple(order), path, kinds, length, hours, True, math.inf, length)
            routes.append(route)
            vehicles.append(VehiclePlan(v, route, build_mission(scenario, v, path, kinds)))
    return vehicles, routes


def archipelago_plan(scenario: Scenario | None = None, **kw) -> Plan:
    """A Plan of the synthetic archipelago: real missions, made-up layout and straight-leg routes."""
    scenario = scenario or archipelago_scenario(**kw)
    regions = classify_regions(scenario)
    pts, classes, radii = [], [], []
    for cls in scenario.vehicle_classes:
        p = _grid_points(regions.water_of(cls.serves), cls.detection_radius_nmi)
        pts.append(p)
        classes += [cls.serves] * len(p)
        radii.append(np.full(len(p), cls.detection_radius_nmi))
    points = np.vstack(pts)
    radius = np.concatenate(radii)
    coverage = CoverageReport(fraction=1.0, verified=False, samples=0, per_class={})
    layout = Layout(points, tuple(classes), radius, regions, coverage, "synthetic grid", 0.0, scenario.seed, 1.0)
    # Every vehicle gets the same fence; build_mission would densify its 83 rings once per vehicle.
    fence = missions.mission_fence(scenario)
    with mock.patch.object(missions, "mission_fence", lambda _scenario, _cls=None: fence):
        vehicles, routes = _routes(scenario, points, classes)
    g = np.arange(1, 501)
    best = max(r.time_h for r in routes) * (1 + 3.0 * np.exp(-g / 40.0))
    history = GAHistory(best, best * 1.05, best * 1.4, "h")
    routing = RoutingResult(tuple(routes), history, 0.0, "time")
    return Plan(scenario, layout, routing, tuple(vehicles), scenario.seed)

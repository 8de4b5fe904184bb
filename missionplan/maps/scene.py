"""What a map shows, gathered in WGS84 longitude/latitude: the hand-off to the PNG and HTML writers.

Routes and waypoints come from the missions as exported (the positioned items of each
vehicle's mission with the seq a vehicle numbers them by, their command and hold), fences
from the missions' geofences, so that a map shows what the ``.plan`` files hold.  Sea area,
islands, value-class water and detection points come from the scenario and the layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from ..geometry import polygon_parts
from ..mission import MavCmd, Mission

# Edges longer than this share of the map's span are split before projection, so that a
# straight local edge (straight in the planner's frame) is drawn where it really runs.
SEGMENT_SHARE = 1 / 64


@dataclass(frozen=True, eq=False)
class Waypoints:
    """One vehicle's positioned mission items, in mission order."""

    lonlat: np.ndarray  # (k, 2)
    seq: np.ndarray  # (k,) MAVLink seq as uploaded (ArduPilot's home is seq 0)
    command: tuple[str, ...]  # MAV_CMD names without the prefix
    hold_s: np.ndarray  # (k,) hold time in s; inf = holds until told otherwise; nan = none
    kind: tuple[str, ...]  # "start" | "detection" | "detour" | "return" | "end" | ""
    altitude_m: np.ndarray  # (k,) z in the item's frame (negative = depth)

    def __len__(self) -> int:
        return len(self.lonlat)


@dataclass(frozen=True, eq=False)
class VehicleTrack:
    """One vehicle's route as its mission flies it."""

    name: str
    vehicle_class: str
    serves: str
    firmware: str
    path: np.ndarray  # (m, 2) lon/lat: every positioned item, then home again after RETURN_TO_LAUNCH
    waypoints: Waypoints
    returns_home: bool
    detection_points: int
    path_nmi: float
    time_h: float
    feasible: bool = True


@dataclass(frozen=True, eq=False)
class Fence:
    """A geofence shape as exported: a polygon's vertices, or a circle as a ring on its geodesic circle."""

    inclusion: bool
    ring: np.ndarray  # (k, 2) lon/lat, not closed
    radius_m: float | None = None  # a circle's radius; None for a polygon
    vertices: int = 0  # fence items it takes (a circle: 1)


@dataclass(frozen=True, eq=False)
class Zone:
    """Water drawn apart: ``no_go`` (too shallow for a vehicle class, from [bathymetry]) or
    ``left_out`` (no vehicle can search it: pockets behind channels the margin closes)."""

    kind: str
    label: str
    geometry: object  # shapely, (lon, lat)


@dataclass(frozen=True, eq=False)
class MapScene:
    """Everything a map shows, in WGS84 degrees; geometries are shapely objects in (lon, lat)."""

    name: str
    title: str
    subtitle: str
    origin: tuple[float, float]  # (lat, lon) of the planner's frame: longitudes are unwrapped around it
    area: object
    obstacles: tuple[tuple[str, object], ...]  # (name, polygon)
    regions: dict  # value class -> water geometry ("high", "low"; empty when one class serves all)
    points: np.ndarray  # (n, 2) detection points
    radius_nmi: np.ndarray  # (n,)
    value_class: tuple[str, ...]  # (n,)
    owner: np.ndarray  # (n,) index into tracks, -1 when no vehicle visits the point
    starts: tuple[tuple[tuple[str, ...], np.ndarray], ...]  # (vehicle names, (lon, lat)) per distinct start
    tracks: tuple[VehicleTrack, ...] = ()
    fences: tuple[Fence, ...] = ()
    zones: tuple[Zone, ...] = ()


def _lonlat_geometry(geom, frame, segment: float):
    """A local-frame shapely geometry in (lon, lat), its long edges split first."""
    if segment > 0:
        geom = shapely.segmentize(geom, segment)
    return shapely.transform(geom, frame.xy_to_lonlat_array)


def _segment_length(scenario) -> float:
    x0, y0, x1, y1 = scenario.area.polygon.bounds
    return max(x1 - x0, y1 - y0) * SEGMENT_SHARE


def _base(scenario, layout, segment: float) -> dict:
    frame = scenario.frame
    obstacles = tuple((o.name, _lonlat_geometry(o.polygon, frame, segment)) for o in scenario.obstacles)
    regions = {}
    if "all" not in layout.value_class:  # two classes: shade each one's water
        for vc in ("high", "low"):
            water = layout.regions.water_of(vc)
            parts = polygon_parts(water)
            if parts:
                regions[vc] = _lonlat_geometry(shapely.MultiPolygon(parts), frame, segment)
    n = len(layout.points)
    points = frame.xy_to_lonlat_array(layout.points) if n else np.empty((0, 2))
    zones = []
    for name, polys in scenario.class_no_go.items():
        geom = shapely.union_all(list(polys))
        if not geom.is_empty:
            zones.append(Zone("no_go", f"too shallow for class {name} ({geom.area:.1f} nmi²)",
                              _lonlat_geometry(geom, frame, segment)))
    reach = getattr(layout, "reach", None)
    if reach is not None and reach.left_out_nmi2 > 0:
        geom = shapely.union_all([c.left_out for c in reach.classes if not c.left_out.is_empty])
        k = len(reach.pockets)
        zones.append(Zone("left_out", f"not searchable: {k} pocket{'s' if k != 1 else ''}, {geom.area:.3g} nmi²",
                          _lonlat_geometry(geom, frame, segment)))
    return dict(
        zones=tuple(zones),
        name=scenario.name,
        origin=(scenario.origin.lat, scenario.origin.lon),
        area=_lonlat_geometry(scenario.area.polygon, frame, segment),
        obstacles=obstacles,
        regions=regions,
        points=points,
        radius_nmi=np.asarray(layout.radius, dtype=float) if n else np.empty(0),
        value_class=tuple(layout.value_class) if n else (),
        owner=np.full(n, -1, dtype=np.int64),
    )


def _shared_starts(vehicles) -> tuple[tuple[tuple[str, ...], np.ndarray], ...]:
    """One start per distinct position, with the names of the vehicles that leave from it."""
    groups: dict[tuple, tuple[np.ndarray, list[str]]] = {}
    for name, lonlat in vehicles:
        key = tuple(np.round(lonlat, 7))
        groups.setdefault(key, (np.asarray(lonlat, dtype=float), []))[1].append(name)
    return tuple((tuple(names), lonlat) for lonlat, names in groups.values())


def scene_from_layout(scenario, layout, *, title: str | None = None) -> MapScene:
    """A layout's map: sea area, islands, value classes, detection points and discs, starts."""
    base = _base(scenario, layout, _segment_length(scenario))
    frame = scenario.frame
    starts = _shared_starts([(v.name, frame.xy_to_lonlat_array(v.start)[0]) for v in scenario.vehicles])
    cov = layout.coverage
    counts = ", ".join(f"{vc} {n}" for vc, n in layout.counts().items())
    return MapScene(
        title=title or f"{scenario.name}: {layout.method} layout",
        subtitle=f"{len(layout)} detection points ({counts}), coverage {100 * cov.fraction:.2f}%"
                 f"{' verified' if cov.verified else ''}",
        starts=starts, **base,
    )


def mission_waypoints(mission: Mission, route_kinds=None) -> Waypoints:
    """The positioned items of ``mission`` with the seq they go out as.

    ``route_kinds`` (the route's vertex kinds) tags the NAV_WAYPOINTs that stand for route
    vertices, when they match one to one; a last LAND/LOITER over the end point is "end".
    """
    offset = 1 if mission.has_home_item else 0
    rows = []
    for i, item in enumerate(mission.items):
        if not (item.has_position and math.isfinite(item.x) and math.isfinite(item.y)):
            continue
        cmd = int(item.command)
        if cmd in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME):
            hold = float(item.param1)
        elif cmd == MavCmd.NAV_LOITER_UNLIM:
            hold = math.inf
        else:
            hold = math.nan
        try:
            name = MavCmd(cmd).name
        except ValueError:
            name = f"MAV_CMD {cmd}"
        rows.append((item.y, item.x, i + offset, name, hold, float(item.z), cmd))
    kinds = [""] * len(rows)
    wp = [k for k, r in enumerate(rows) if r[6] == MavCmd.NAV_WAYPOINT]
    if route_kinds is not None and len(wp) >= len(route_kinds):
        for k, kind in zip(wp, route_kinds):
            kinds[k] = kind
        for k in range(len(rows)):
            if not kinds[k]:
                kinds[k] = "end"
    return Waypoints(
        lonlat=np.array([[r[0], r[1]] for r in rows], dtype=float).reshape(-1, 2),
        seq=np.array([r[2] for r in rows], dtype=np.int64),
        command=tuple(r[3] for r in rows),
        hold_s=np.array([r[4] for r in rows], dtype=float),
        kind=tuple(kinds),
        altitude_m=np.array([r[5] for r in rows], dtype=float),
    )


def _mission_fences(missions) -> tuple[Fence, ...]:
    """The distinct fence shapes of the missions, in the order first met."""
    from ..files.geojson import fence_circle_ring

    seen, out = set(), []
    for mission in missions:
        for poly in mission.fence_polygons:
            key = ("p", poly.inclusion, poly.vertices)
            if key not in seen:
                seen.add(key)
                ring = np.array([(lon, lat) for lat, lon in poly.vertices], dtype=float).reshape(-1, 2)
                out.append(Fence(poly.inclusion, ring, None, len(poly.vertices)))
        for circle in mission.fence_circles:
            key = ("c", circle.inclusion, circle.center, circle.radius_m)
            if key not in seen:
                seen.add(key)
                out.append(Fence(circle.inclusion, fence_circle_ring(circle), float(circle.radius_m), 1))
    return tuple(out)


def _track(v) -> VehicleTrack:
    mission = v.mission
    wps = mission_waypoints(mission, v.route.kinds)
    path = wps.lonlat
    returns = bool(mission.items) and int(mission.items[-1].command) == MavCmd.NAV_RETURN_TO_LAUNCH
    if returns and mission.home is not None:
        path = np.vstack([path, [[mission.home[1], mission.home[0]]]])
    cls = v.vehicle.vehicle_class
    return VehicleTrack(
        name=v.name, vehicle_class=cls.name, serves=cls.serves, firmware=cls.firmware, path=path,
        waypoints=wps, returns_home=returns, detection_points=v.detection_points, path_nmi=v.path_nmi,
        time_h=v.mission_time_h, feasible=v.feasible,
    )


def scene_from_plan(plan, *, title: str | None = None) -> MapScene:
    """A whole plan's map: everything of the layout's map, plus each vehicle's route and fences."""
    scenario, layout = plan.scenario, plan.layout
    base = _base(scenario, layout, _segment_length(scenario))
    busy = [v for v in plan.vehicles if not v.idle]  # an idle vehicle has no track, only its start
    tracks = tuple(_track(v) for v in busy)
    owner = base["owner"]
    for k, v in enumerate(busy):
        owner[np.asarray(v.route.order, dtype=np.int64)] = k
    frame = scenario.frame
    starts = _shared_starts([(t.name, t.path[0]) for t in tracks if len(t.path)]
                            + [(f"{v.name} (idle)", frame.xy_to_lonlat_array(v.route.path_xy[:1])[0])
                               for v in plan.vehicles if v.idle])
    hours = plan.longest_mission_time_h
    idle = len(plan.vehicles) - len(busy)
    n = len(plan.vehicles)
    return MapScene(
        title=title or f"{scenario.name}: plan for {n} vehicle{'s' if n != 1 else ''}",
        subtitle=(f"{len(layout.points)} detection points, longest path {plan.longest_path_nmi:.1f} nmi, "
                  f"total {plan.total_path_nmi:.1f} nmi, longest mission {hours:.1f} h"
                  + (f", {idle} idle (no points): " + ", ".join(v.name for v in plan.vehicles if v.idle)
                     if idle else "")),
        starts=starts, tracks=tracks, fences=_mission_fences(v.mission for v in busy), **base,
    )

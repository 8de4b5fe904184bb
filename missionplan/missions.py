"""Turn one vehicle's route into the MAVLink mission it should hold.

:func:`build_mission` is the entry point (:func:`mission_shell` and :func:`mission_items` are
its two halves).  The route is a polyline in the scenario's local frame (nautical miles) whose
vertices are tagged ``start``, ``detection``, ``detour`` or ``return``; every vertex becomes a
NAV_WAYPOINT.

Choices made here (see docs/firmware-notes.md §1, §5):

- Item 1 is DO_CHANGE_SPEED (speed type 1 = ground speed, the only type a
  vehicle in water can hold; param2 = cruise speed in m/s; throttle -1 = no
  change), frame MISSION, as QGC writes it.
- The start vertex is a waypoint too (hold 0): a submarine dives to its depth
  at the start instead of drifting down along the first leg, and a PX4
  mission, which has no home item, still begins where the route begins.
- Detection points hold for the class's ``dwell_s`` (param1); detours hold 0.
  ArduPilot keeps the hold time as whole seconds (it cuts 1.7 to 1), so for
  ArduPilot the dwell is rounded up: the vehicle holds at least ``dwell_s`` and
  a download compares equal to what was uploaded.
  param4 (yaw) is NaN, "keep the heading mode", as QGC writes it.
- Depth: frame GLOBAL_RELATIVE_ALT (3) with z = -depth_m (ArduSub: home is the
  surface; frames 0/5 are rejected as "Bad alt frame").  Surface craft take
  z = altitude_m (normally 0).
- End action ``return``: NAV_RETURN_TO_LAUNCH (frame MISSION, all zeros).  It
  flies straight home; a route that must go round obstacles on the way back
  already ends with ``return`` vertices, which are flown first.
- End action ``surface``: a submarine on ArduPilot gets NAV_LAND at the last
  point (ArduSub: "surface"; z = 0).  PX4 has no surfacing command for a UUV,
  so there it is a last waypoint at z = 0 over the last point.  A surface craft
  is already at the surface: nothing is added.
- End action ``hold``: nothing for ArduSub (it holds position when the mission
  ends, and a mission that ends reports MISSION_STATE COMPLETE, which
  dispatch can watch); every other vehicle gets NAV_LOITER_UNLIM at the last
  point, so a boat or rover keeps station instead of drifting or stopping
  wherever its firmware's mission-end behaviour says.
- Geofence: the sea area is the inclusion fence, every obstacle an exclusion
  polygon, and so is the water too shallow for the vehicle's class ([bathymetry]).  A circular area goes out as one inclusion *circle*: exact, one
  fence item instead of 256 vertices (ArduPilot's fence storage is small),
  and QGC, ArduPilot (AC_PolyFence_loader) and PX4 all support circles.
  Polygons are written clockwise (the winding QGC documents), their long
  edges split so that each straight lat/lon edge stays within 10 m of the
  local edge it stands for (see :func:`densified_lonlat`).
- Rally point: the start, at altitude 0 (the surface) relative to home.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from .errors import InternalError
from .mission import Autopilot, FenceCircle, FencePolygon, MavCmd, MavFrame, MavType, Mission, MissionItem
from .scenario import Scenario, Vehicle, VehicleClass
from .units import METERS_PER_NMI, knots_to_mps

ROUTE_KINDS = ("start", "detection", "detour", "return")
SPEED_TYPE_GROUND = 1.0  # SPEED_TYPE_GROUND_SPEED in common.xml
THROTTLE_NO_CHANGE = -1.0
# How far the route's first vertex may lie from the vehicle's start (nmi): rounding only.
START_TOLERANCE_NMI = 1e-6
# Largest gap allowed between a fence edge as firmware draws it (straight in lat/lon) and the
# straight local edge it stands for; well under the planner's default 0.25-nmi safety margin.
FENCE_TOLERANCE_M = 10.0

FIRMWARE_AUTOPILOT = {"ardupilot": Autopilot.ARDUPILOT, "px4": Autopilot.PX4}


def build_mission(scenario: Scenario, vehicle: Vehicle, path_xy, kinds: Sequence[str], *, fence=None) -> Mission:
    """The mission for ``vehicle`` flying ``path_xy`` (an (n, 2) array of local nmi vertices).

    ``kinds[i]`` tags vertex i: ``start`` (only the first), ``detection``,
    ``detour`` or ``return``.  ``fence`` is (polygons, circles) when the geofence was fitted to
    the vehicle (:func:`missionplan.fence.fit_fence`); by default, the scenario's.  Raises
    :class:`~missionplan.errors.InternalError` if the route does not fit the vehicle (the
    router's mistake, not the user's).
    """
    path = np.asarray(path_xy, dtype=float)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 1:
        raise InternalError(f"path_xy must be an (n, 2) array, got shape {path.shape}")
    kinds = tuple(str(k) for k in kinds)
    if len(kinds) != len(path):
        raise InternalError(f"{len(kinds)} kinds for {len(path)} vertices")
    bad = sorted(set(kinds) - set(ROUTE_KINDS))
    if bad:
        raise InternalError(f"unknown vertex kind {bad[0]!r} (known: {ROUTE_KINDS})")
    if kinds[0] != "start" or "start" in kinds[1:]:
        raise InternalError("the first vertex, and only the first, must be the start")
    if not np.all(np.isfinite(path)):
        raise InternalError("path_xy holds NaN or infinite coordinates")
    if math.dist(path[0], vehicle.start) > START_TOLERANCE_NMI:
        raise InternalError(f"the route starts at {tuple(path[0])}, not at {vehicle.name}'s start {vehicle.start}")

    cls = vehicle.vehicle_class
    lonlat = scenario.frame.xy_to_lonlat_array(path)
    polygons, circles = mission_fence(scenario, cls) if fence is None else fence
    return replace(mission_shell(cls, lonlat[0], polygons, circles),
                   items=tuple(mission_items(lonlat, kinds, cls, scenario.end_action)))


def mission_shell(cls: VehicleClass, start_lonlat, polygons=(), circles=()) -> Mission:
    """A mission of ``cls`` with no items yet: home and rally point at ``start_lonlat``, the
    class's firmware, type and speed, the geofence given.  :func:`build_mission` fills it; a
    vehicle the plan left idle holds one until a re-plan calls it in (:mod:`missionplan.replan`)."""
    speed = knots_to_mps(cls.speed_kn)
    start_lon, start_lat = (float(c) for c in start_lonlat)
    return Mission(items=(), home=(start_lat, start_lon, 0.0), autopilot=FIRMWARE_AUTOPILOT[cls.firmware],
                   vehicle_type=cls.mav_type, cruise_speed_mps=speed, hover_speed_mps=speed,
                   fence_polygons=tuple(polygons), fence_circles=tuple(circles),
                   rally_points=((start_lat, start_lon, 0.0),))


def mission_items(lonlat, kinds: Sequence[str], cls: VehicleClass, end_action: str) -> list[MissionItem]:
    """A whole mission's items: the class's speed (DO_CHANGE_SPEED), then :func:`route_items`
    through every vertex, the start's included."""
    speed = knots_to_mps(cls.speed_kn)
    items = [MissionItem(command=MavCmd.DO_CHANGE_SPEED, frame=MavFrame.MISSION,
                         param1=SPEED_TYPE_GROUND, param2=speed, param3=THROTTLE_NO_CHANGE)]
    return items + route_items(lonlat, kinds, cls, end_action)


def route_items(lonlat, kinds: Sequence[str], cls: VehicleClass, end_action: str) -> list[MissionItem]:
    """The items that fly a route: a NAV_WAYPOINT per vertex (``lonlat``, tagged by ``kinds``),
    detection points holding for the class's dwell, then what ``end_action`` asks for.

    Shared by :func:`build_mission` and by re-planning (:mod:`missionplan.replan`), which
    appends a new route to a mission a vehicle is already flying."""
    z = _class_z(cls)
    dwell = float(cls.dwell_s)
    if FIRMWARE_AUTOPILOT[cls.firmware] == Autopilot.ARDUPILOT:
        dwell = float(math.ceil(dwell))  # AP_Mission stores the hold as whole seconds (1.7 -> 1): round up
    items = [_waypoint(lat, lon, z, dwell if kind == "detection" else 0.0) for (lon, lat), kind in zip(lonlat, kinds)]
    if len(items):
        items += end_items(lonlat[-1], cls, end_action)
    return items


def end_items(last_lonlat, cls: VehicleClass, end_action: str) -> list[MissionItem]:
    """What ends a mission whose last waypoint is at ``last_lonlat`` (see the module notes)."""
    z = _class_z(cls)
    autopilot = FIRMWARE_AUTOPILOT[cls.firmware]
    is_submarine = cls.mav_type == MavType.SUBMARINE
    last_lon, last_lat = (float(c) for c in last_lonlat)
    if end_action == "return":
        return [MissionItem(command=MavCmd.NAV_RETURN_TO_LAUNCH, frame=MavFrame.MISSION)]
    if end_action == "surface" and is_submarine and z != 0.0:
        if autopilot == Autopilot.ARDUPILOT:
            return [MissionItem(command=MavCmd.NAV_LAND, frame=MavFrame.GLOBAL_RELATIVE_ALT,
                                x=last_lat, y=last_lon, z=0.0)]
        return [_waypoint(last_lat, last_lon, 0.0, 0.0)]
    if end_action == "hold" and not (is_submarine and autopilot == Autopilot.ARDUPILOT):
        return [MissionItem(command=MavCmd.NAV_LOITER_UNLIM, frame=MavFrame.GLOBAL_RELATIVE_ALT,
                            param4=math.nan, x=last_lat, y=last_lon, z=z)]
    return []


def _class_z(cls: VehicleClass) -> float:
    """The z of the class's waypoints: ArduSub depth as a negative altitude, else the altitude."""
    return -float(cls.depth_m) if cls.depth_m else float(cls.altitude_m)


def _waypoint(lat: float, lon: float, z: float, hold_s: float) -> MissionItem:
    return MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL_RELATIVE_ALT,
                       param1=hold_s, param4=math.nan, x=float(lat), y=float(lon), z=z)


def mission_fence(scenario: Scenario, vehicle_class=None) -> tuple[tuple[FencePolygon, ...], tuple[FenceCircle, ...]]:
    """The scenario's geofence: sea area included (a circle if it is one), obstacles excluded, and
    the water ``vehicle_class`` must keep out of (too shallow for it) excluded too."""
    frame = scenario.frame
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    circle = scenario.area.circle
    if circle is not None:
        lat, lon = frame.to_latlon(circle.center[0], circle.center[1])
        circles.append(FenceCircle(True, (float(lat), float(lon)), float(circle.radius) * METERS_PER_NMI))
    else:
        polygons.append(FencePolygon(True, clockwise_latlon(scenario.area.polygon, frame)))
    for obstacle in scenario.obstacles:
        polygons.append(FencePolygon(False, clockwise_latlon(obstacle.polygon, frame)))
    if vehicle_class is not None:
        for poly in scenario.class_no_go.get(vehicle_class.name, ()):
            polygons.append(FencePolygon(False, clockwise_latlon(poly, frame)))
    return tuple(polygons), tuple(circles)


def clockwise_latlon(polygon: Polygon, frame, tolerance_m: float = FENCE_TOLERANCE_M) -> tuple[tuple[float, float], ...]:
    ring = shapely.LinearRing(polygon.exterior.coords)
    coords = np.asarray(ring.coords)[:-1]  # fence polygons are not closed
    if ring.is_ccw:
        coords = coords[::-1]
    lonlat = densified_lonlat(coords, frame, tolerance_m)
    return tuple((float(lat), float(lon)) for lon, lat in lonlat)


def densified_lonlat(ring_xy: np.ndarray, frame, tolerance_m: float = FENCE_TOLERANCE_M) -> np.ndarray:
    """The (lon, lat) vertices of a closed local ring, with edges split until straight lat/lon edges
    stay within ``tolerance_m`` of the straight local edges.

    Firmware tests a fence with straight edges in latitude/longitude (PX4) or in a flat
    north-east frame (ArduPilot), not in this project's azimuthal frame; over a 120-nmi edge
    the two differ by about 0.2 nmi, enough to put a waypoint near the edge outside its
    own fence.  Each round bisects every edge whose lat/lon chord midpoint strays too far.
    """
    ring = np.asarray(ring_xy, dtype=float)
    tol_nmi = tolerance_m / METERS_PER_NMI
    out = []
    for a, b in zip(ring, np.roll(ring, -1, axis=0)):
        ts = np.array([0.0, 1.0])
        for _ in range(24):  # 2**24 pieces per edge at most: always enough
            pts = a + ts[:, None] * (b - a)
            ll = frame.xy_to_lonlat_array(pts)
            chord_mid = frame.lonlat_to_xy_array(0.5 * (ll[:-1] + ll[1:]))
            stray = _distance_to_segment(chord_mid, a, b) > tol_nmi
            if not stray.any():
                break
            mids = 0.5 * (ts[:-1] + ts[1:])[stray]
            ts = np.sort(np.concatenate([ts, mids]))
        out.append(a + ts[:-1, None] * (b - a))
    return frame.xy_to_lonlat_array(np.vstack(out))


def _distance_to_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    denom = float(ab @ ab)
    t = np.clip(((p - a) @ ab) / denom, 0.0, 1.0) if denom > 0 else np.zeros(len(p))
    return np.hypot(*(p - (a + t[:, None] * ab)).T)

"""build_mission: items, firmware conventions, fence and rally, checked against pyproj's geodesics and shapely."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import Geod

from geodesy import local_stretch_bound
from missionplan import load_scenario
from missionplan.files import read_plan, write_plan
from missionplan.mission import MavCmd, MavFrame, MissionType, wire_items
from missionplan.missions import build_mission

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GEOD = Geod(ellps="WGS84")
NMI = 1852.0


@pytest.fixture(scope="module")
def irregular():
    return load_scenario(EXAMPLES / "irregular.toml")


@pytest.fixture(scope="module")
def circular():
    return load_scenario(EXAMPLES / "circular.toml")


def serpentine_route(scenario, vehicle, spacing: float, *, back_home: bool, seed: int = 0):
    """A lawn-mower route over the open water (jittered grid), tagging every 7th vertex a detour."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = scenario.area.polygon.bounds
    water = scenario.water
    rows = []
    for j, y in enumerate(np.arange(y0 + spacing / 2, y1, spacing)):
        xs = np.arange(x0 + spacing / 2, x1, spacing)
        pts = [(x + rng.uniform(-0.2, 0.2) * spacing, y) for x in (xs if j % 2 == 0 else xs[::-1])]
        rows.extend(p for p in pts if water.contains(shapely.Point(p)))
    path = [vehicle.start] + rows
    kinds = ["start"] + ["detour" if i % 7 == 3 else "detection" for i in range(len(rows))]
    if back_home:
        path.append(vehicle.start)
        kinds.append("return")
    return np.asarray(path, dtype=float), kinds


def local_length(path) -> float:
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T)))


def test_items_follow_the_route_with_dwell_depth_and_speed(irregular):
    vehicle = irregular.vehicle("uuv1")
    cls = vehicle.vehicle_class
    path, kinds = serpentine_route(irregular, vehicle, 5.0, back_home=False)
    assert len(path) > 300  # a realistic route: hundreds of vertices
    mission = build_mission(irregular, vehicle, path, kinds)

    speed = mission.items[0]
    assert speed.command == MavCmd.DO_CHANGE_SPEED and speed.frame == MavFrame.MISSION
    assert speed.param1 == 1  # SPEED_TYPE_GROUND_SPEED
    assert speed.param2 == pytest.approx(cls.speed_kn * 1852.0 / 3600.0, rel=1e-12)
    assert mission.cruise_speed_mps == pytest.approx(cls.speed_kn * 0.514444, rel=1e-5)

    waypoints = mission.items[1:1 + len(path)]
    assert len(mission.items) == 1 + len(path)  # end action "hold" adds nothing for ArduSub
    origin = irregular.origin
    for (x, y), kind, item in zip(path, kinds, waypoints):
        assert item.command == MavCmd.NAV_WAYPOINT
        assert item.frame == MavFrame.GLOBAL_RELATIVE_ALT
        assert item.z == -cls.depth_m
        assert item.param1 == (cls.dwell_s if kind == "detection" else 0.0)
        # The local frame is azimuthal equidistant around the origin: the geodesic from the origin
        # to each waypoint has length hypot(x, y) and azimuth atan2(x, y).
        az, _, dist = GEOD.inv(origin.lon, origin.lat, item.y, item.x)
        assert dist == pytest.approx(math.hypot(x, y) * NMI, abs=1e-3)
        if math.hypot(x, y) > 1e-6:
            assert (az - math.degrees(math.atan2(x, y)) + 180) % 360 - 180 == pytest.approx(0, abs=1e-6)
    assert mission.home == (waypoints[0].x, waypoints[0].y, 0.0)
    assert mission.rally_points == ((waypoints[0].x, waypoints[0].y, 0.0),)
    assert mission.autopilot == 3 and mission.vehicle_type == 12


def test_exported_geodesic_length_matches_the_local_path(irregular, tmp_path):
    vehicle = irregular.vehicle("uuv3")
    path, kinds = serpentine_route(irregular, vehicle, 7.0, back_home=True, seed=3)
    mission = build_mission(irregular, vehicle, path, kinds)
    write_plan(mission, tmp_path / "uuv3.plan")
    back = read_plan(tmp_path / "uuv3.plan")
    pts = [(back.home[1], back.home[0])] + [(i.y, i.x) for i in back.items if i.has_position]
    lon, lat = np.asarray(pts).T
    geodesic_nmi = GEOD.line_length(lon, lat) / NMI
    local_nmi = local_length(path)
    assert local_nmi > 1000
    # never shorter, and longer by no more than the local frame stretches (0.04 % at 170 nmi out)
    bound = local_stretch_bound(np.column_stack([lon, lat]), irregular.origin)
    assert 0 < bound < 4e-4
    assert geodesic_nmi * (1 - 1e-9) <= local_nmi <= geodesic_nmi * (1 + bound)


def test_fence_includes_every_waypoint_and_excludes_obstacles(irregular):
    vehicle = irregular.vehicle("uuv2")
    path, kinds = serpentine_route(irregular, vehicle, 6.0, back_home=False)
    mission = build_mission(irregular, vehicle, path, kinds)
    assert not mission.fence_circles
    inclusion = [p for p in mission.fence_polygons if p.inclusion]
    exclusion = [p for p in mission.fence_polygons if not p.inclusion]
    assert len(inclusion) == 1 and len(exclusion) == len(irregular.obstacles) == 3
    polys = {id(p): shapely.Polygon([(lon, lat) for lat, lon in p.vertices]) for p in mission.fence_polygons}
    for p in mission.fence_polygons:
        assert not polys[id(p)].exterior.is_ccw  # clockwise, the winding QGC documents
        assert polys[id(p)].is_valid
    area = polys[id(inclusion[0])]
    for item in mission.items:
        if item.has_position:
            pt = shapely.Point(item.y, item.x)
            assert area.buffer(1e-9).covers(pt)
            assert not any(polys[id(e)].contains(pt) for e in exclusion)
    # Every obstacle vertex is a fence vertex, and the extra (densifying) vertices lie on its edges;
    # local positions come from the geodesic inverse from the origin.
    for obstacle, fence in zip(irregular.obstacles, exclusion):
        lat, lon = np.asarray(fence.vertices).T
        xy = _aeqd_local(irregular.origin, lon, lat)
        corners = np.asarray(obstacle.polygon.exterior.coords)[:-1]
        nearest = np.min(np.hypot(*(corners[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)), axis=1)
        assert nearest.max() < 1e-6
        assert shapely.distance(obstacle.polygon.exterior, shapely.points(xy)).max() < 1e-6


def _aeqd_local(origin, lon, lat):
    """Local (x, y) nmi of lon/lat points by the geodesic inverse from the origin (the aeqd definition)."""
    az, _, dist = GEOD.inv(np.full(len(lon), origin.lon), np.full(len(lat), origin.lat), lon, lat)
    r = dist / NMI
    return np.column_stack([r * np.sin(np.radians(az)), r * np.cos(np.radians(az))])


def test_fence_edges_as_firmware_draws_them_follow_the_local_edges(irregular):
    """Firmware joins fence vertices with straight lat/lon lines; they must stay within 10 m of the area."""
    vehicle = irregular.vehicle("uuv1")
    mission = build_mission(irregular, vehicle, [vehicle.start], ["start"])
    shapes = [irregular.area.polygon] + [o.polygon for o in irregular.obstacles]
    t = np.linspace(0.0, 1.0, 41)
    for fence, local in zip(mission.fence_polygons, shapes):
        latlon = np.asarray(fence.vertices)
        a, b = latlon, np.roll(latlon, -1, axis=0)
        samples = (a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]).reshape(-1, 2)
        xy = _aeqd_local(irregular.origin, samples[:, 1], samples[:, 0])
        gaps_m = shapely.distance(local.exterior, shapely.points(xy)) * NMI
        assert gaps_m.max() < 10.0
    assert len(mission.fence_polygons[0].vertices) < 40  # densified, but still small for fence storage


def test_circular_area_is_one_fence_circle(circular):
    vehicle = circular.vehicles[0]
    path, kinds = serpentine_route(circular, vehicle, 4.0, back_home=False)
    mission = build_mission(circular, vehicle, path, kinds)
    (circle,) = mission.fence_circles
    assert circle.inclusion
    assert circle.radius_m == pytest.approx(circular.area.circle.radius * NMI)
    for item in mission.items:
        if item.has_position:
            _, _, d = GEOD.inv(circle.center[1], circle.center[0], item.y, item.x)
            assert d <= circle.radius_m * (1 + 1e-6)
    assert all(not p.inclusion for p in mission.fence_polygons)


@pytest.mark.parametrize("end_action", ["return", "surface", "hold"])
def test_end_actions_for_ardusub(irregular, end_action):
    scenario = replace(irregular, end_action=end_action)
    vehicle = scenario.vehicle("uuv1")
    path, kinds = serpentine_route(scenario, vehicle, 10.0, back_home=False)
    mission = build_mission(scenario, vehicle, path, kinds)
    last = mission.items[-1]
    if end_action == "return":
        assert last.command == MavCmd.NAV_RETURN_TO_LAUNCH and last.frame == MavFrame.MISSION
        assert len(mission.items) == len(path) + 2
    elif end_action == "surface":
        assert last.command == MavCmd.NAV_LAND and last.z == 0.0
        assert (last.x, last.y) == (mission.items[-2].x, mission.items[-2].y)
    else:
        assert last.command == MavCmd.NAV_WAYPOINT and len(mission.items) == len(path) + 1


@pytest.mark.parametrize("firmware, expected", [("ardupilot", 91.0), ("px4", 90.25)])
def test_fractional_dwell(irregular, firmware, expected):
    classes = [replace(c, dwell_s=90.25, firmware=firmware) for c in irregular.vehicle_classes]
    scenario = irregular.with_fleet(classes)
    vehicle = scenario.vehicle("uuv1")
    path, kinds = serpentine_route(scenario, vehicle, 20.0, back_home=False)
    mission = build_mission(scenario, vehicle, path, kinds)
    holds = {i.param1 for i, k in zip(mission.items[1:], kinds) if k == "detection"}
    assert holds == {expected}  # ArduPilot stores whole seconds: rounded up, never below the dwell


def _px4_boat_scenario(scenario, end_action):
    classes = [replace(c, firmware="px4", vehicle_type="surface_boat", depth_m=0.0) for c in scenario.vehicle_classes]
    return replace(scenario.with_fleet(classes), end_action=end_action)


@pytest.mark.parametrize("end_action", ["return", "surface", "hold"])
def test_px4_boat_conventions(irregular, end_action):
    scenario = _px4_boat_scenario(irregular, end_action)
    vehicle = scenario.vehicle("uuv4")
    path, kinds = serpentine_route(scenario, vehicle, 10.0, back_home=True)
    mission = build_mission(scenario, vehicle, path, kinds)
    assert mission.autopilot == 12 and mission.vehicle_type == 11
    assert all(i.z == 0.0 for i in mission.items if i.has_position)
    last = mission.items[-1]
    expected = {"return": MavCmd.NAV_RETURN_TO_LAUNCH, "surface": MavCmd.NAV_WAYPOINT,
                "hold": MavCmd.NAV_LOITER_UNLIM}[end_action]
    assert last.command == expected
    if end_action == "surface":  # a boat is already at the surface: nothing is added
        assert len(mission.items) == len(path) + 1
    wire = wire_items(mission)
    assert wire[0].seq == 0 and wire[0].command == MavCmd.DO_CHANGE_SPEED  # no home item for PX4
    assert len(wire) == len(mission.items)
    assert len(wire_items(mission, MissionType.FENCE)) == sum(len(p.vertices) for p in mission.fence_polygons)


def test_ardupilot_wire_items_keep_home_at_seq0(irregular):
    vehicle = irregular.vehicle("uuv1")
    path, kinds = serpentine_route(irregular, vehicle, 10.0, back_home=False)
    mission = build_mission(irregular, vehicle, path, kinds)
    wire = wire_items(mission)
    assert len(wire) == len(mission.items) + 1
    assert wire[0].command == MavCmd.NAV_WAYPOINT
    assert (wire[0].x, wire[0].y) == (round(mission.home[0] * 1e7), round(mission.home[1] * 1e7))
    assert wire[1].command == MavCmd.DO_CHANGE_SPEED and wire[1].current == 1


def test_px4_submarine_surfaces_with_a_last_waypoint(irregular):
    classes = [replace(c, firmware="px4") for c in irregular.vehicle_classes]
    scenario = replace(irregular.with_fleet(classes), end_action="surface")
    vehicle = scenario.vehicle("uuv1")
    path, kinds = serpentine_route(scenario, vehicle, 10.0, back_home=False)
    mission = build_mission(scenario, vehicle, path, kinds)
    assert mission.items[-2].z == -30.0
    last = mission.items[-1]
    assert last.command == MavCmd.NAV_WAYPOINT and last.z == 0.0
    assert (last.x, last.y) == (mission.items[-2].x, mission.items[-2].y)


@pytest.mark.parametrize(
    "path, kinds, message",
    [
        ([[0, 0], [10, 10]], ["start"], "kinds for"),
        ([[0, 0], [10, 10]], ["detection", "detection"], "first vertex"),
        ([[0, 0], [10, 10]], ["start", "start"], "first vertex"),
        ([[0, 0], [10, 10]], ["start", "visit"], "unknown vertex kind"),
        ([[5, 5], [10, 10]], ["start", "detection"], "not at"),
        ([[0, 0], [math.nan, 10]], ["start", "detection"], "NaN"),
    ],
)
def test_bad_routes_are_refused(irregular, path, kinds, message):
    from missionplan.errors import InternalError

    with pytest.raises(InternalError, match=message):  # the router's mistake, not the user's: exit 1
        build_mission(irregular, irregular.vehicle("uuv1"), path, kinds)


def test_constants_match_mavlink():
    from pymavlink import mavutil

    from missionplan import missions
    from missionplan.files.plan import AltitudeMode

    m = mavutil.mavlink
    assert missions.SPEED_TYPE_GROUND == m.SPEED_TYPE_GROUNDSPEED
    for cmd in ("NAV_WAYPOINT", "NAV_LOITER_UNLIM", "NAV_RETURN_TO_LAUNCH", "NAV_LAND", "DO_CHANGE_SPEED"):
        assert getattr(MavCmd, cmd) == getattr(m, f"MAV_CMD_{cmd}")
    assert MavFrame.GLOBAL_RELATIVE_ALT == m.MAV_FRAME_GLOBAL_RELATIVE_ALT and MavFrame.MISSION == m.MAV_FRAME_MISSION
    assert (AltitudeMode.RELATIVE, AltitudeMode.ABSOLUTE, AltitudeMode.TERRAIN_FRAME) == (1, 2, 4)  # QGC's AltMode

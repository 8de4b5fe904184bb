"""The files `missionplan plan` writes, checked from the files alone.

Every check here reads the exported .waypoints with pymavlink's MAVWPLoader and the .plan
with MAVSDK's importer (or as raw JSON), and recomputes what it needs with pyproj and
shapely directly: the scenario's geometry (local nmi around its origin, by definition an
azimuthal equidistant projection) is converted with a pyproj transformer built here, not
with missionplan.frame; coverage, leg clearance and path lengths are recomputed on WGS84
geodesics (pyproj.Geod) or in a transverse Mercator projection of this test's own.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from pymavlink import mavwp
from pyproj import Geod, Transformer
from scipy.spatial import cKDTree

from geodesy import local_stretch_bound
from missionplan.files import read_plan

GEOD = Geod(ellps="WGS84")
NMI = 1852.0
CASES = ("irregular", "mixed")
NAV_WAYPOINT, NAV_RTL, NAV_LAND, NAV_LOITER_UNLIM, DO_CHANGE_SPEED = 16, 20, 21, 17, 178
FRAME_GLOBAL, FRAME_MISSION, FRAME_RELATIVE = 0, 2, 3


# --------------------------------------------------------------------------------- reading


class Exported:
    """One plan output folder, read with third-party parsers."""

    def __init__(self, folder: Path, scenario):
        self.folder = folder
        self.scenario = scenario
        self.summary = json.loads((folder / "summary.json").read_text())
        self.geojson = json.loads((folder / "plan.geojson").read_text())
        self.wpl = {}
        self.plan_json = {}
        for v in self.summary["vehicles"]:
            loader = mavwp.MAVWPLoader()
            n = loader.load(str(folder / v["files"]["waypoints"]))
            assert n == loader.count() and n >= 3
            self.wpl[v["name"]] = [loader.wp(i) for i in range(n)]
            self.plan_json[v["name"]] = json.loads((folder / v["files"]["plan"]).read_text())
        # The scenario's local frame, built here: aeqd around the origin, metres (1 nmi = 1852 m).
        o = scenario.origin
        self.to_lonlat = Transformer.from_crs(
            f"+proj=aeqd +lat_0={o.lat} +lon_0={o.lon} +datum=WGS84 +units=m +no_defs", "EPSG:4326", always_xy=True)

    def local_to_lonlat(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2) * NMI
        lon, lat = self.to_lonlat.transform(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])

    def positions(self, name: str) -> np.ndarray:
        """(lon, lat) of home (WPL line 0) and of every positional waypoint after it, in order."""
        out = []
        for i, wp in enumerate(self.wpl[name]):
            if i == 0 or (wp.command in (NAV_WAYPOINT, NAV_LAND, NAV_LOITER_UNLIM) and wp.frame != FRAME_MISSION):
                out.append((wp.y, wp.x))
        return np.array(out)

    def track(self, name: str) -> np.ndarray:
        """What the vehicle flies: home, its waypoints and, after an RTL, home again."""
        pts = self.positions(name)
        if self.wpl[name][-1].command == NAV_RTL:
            pts = np.vstack([pts, pts[:1]])
        return pts

    def detections(self, name: str) -> np.ndarray:
        """(lon, lat) of the waypoints that hold (the detection points: the classes here all dwell)."""
        return np.array([(wp.y, wp.x) for wp in self.wpl[name][1:]
                         if wp.command == NAV_WAYPOINT and wp.param1 > 0]).reshape(-1, 2)

    def vehicle_class(self, name: str):
        return self.scenario.vehicle(name).vehicle_class


@pytest.fixture(scope="module")
def exported(planned):
    return {name: Exported(folder, scenario) for name, (scenario, _plan, folder) in planned.items()}


def geodesic_nmi(lonlat: np.ndarray) -> float:
    return GEOD.line_length(lonlat[:, 0], lonlat[:, 1]) / NMI


# --------------------------------------------------------------------------------- third-party parsers


@pytest.mark.parametrize("case", CASES)
def test_mavsdk_imports_every_plan_with_the_items_pymavlink_reads_from_the_waypoints(exported, mavsdk_importers,
                                                                                    case):
    ex = exported[case]
    for name, wps in ex.wpl.items():
        firmware = ex.vehicle_class(name).firmware
        imported = mavsdk_importers[firmware].import_qgroundcontrol_mission(str(ex.folder / f"{name}.plan"))
        items = list(imported.mission_items)
        # ArduPilot: MAVSDK puts plannedHomePosition at seq 0, as WPL line 0 has it; PX4: no home item.
        expected = list(wps if firmware == "ardupilot" else wps[1:])
        assert len(items) == len(expected) == len(ex.plan_json[name]["mission"]["items"]) + (firmware == "ardupilot")
        if firmware == "ardupilot":  # MAVSDK's home item says frame 5 (GLOBAL_INT); the position is what counts
            home, wp = items.pop(0), expected.pop(0)
            assert home.command == NAV_WAYPOINT and (home.x, home.y) == (round(wp.x * 1e7), round(wp.y * 1e7))
        for theirs, wp in zip(items, expected):
            assert (theirs.command, theirs.frame, theirs.autocontinue) == (wp.command, wp.frame, wp.autocontinue)
            for a, b in ((theirs.param1, wp.param1), (theirs.param2, wp.param2), (theirs.param3, wp.param3),
                         (theirs.param4, wp.param4), (theirs.z, wp.z)):
                assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-6, abs=1e-6)
            if wp.frame != FRAME_MISSION:
                assert abs(theirs.x - wp.x * 1e7) <= 0.5 + 1e-3 and abs(theirs.y - wp.y * 1e7) <= 0.5 + 1e-3
        fence = list(imported.geofence_items)
        assert fence and all(f.mission_type == 1 for f in fence)
        assert [f.command for f in fence].count(5002) >= len(ex.scenario.obstacles)  # every obstacle excluded
        assert [(r.command, r.x, r.y) for r in imported.rally_items] == [
            (5100, round(wps[0].x * 1e7), round(wps[0].y * 1e7))]


# --------------------------------------------------------------------------------- firmware conventions


@pytest.mark.parametrize("case", CASES)
def test_mission_content_follows_each_vehicle_class_firmware(exported, case):
    ex = exported[case]
    for name, wps in ex.wpl.items():
        cls = ex.vehicle_class(name)
        doc = ex.plan_json[name]
        mission = doc["mission"]
        home = mission["plannedHomePosition"]
        assert mission["firmwareType"] == {"ardupilot": 3, "px4": 12}[cls.firmware]
        assert mission["vehicleType"] == {"submarine": 12, "surface_boat": 11}[cls.vehicle_type]
        # WPL line 0 is home (frame 0, current 1) and equals plannedHomePosition; it is the vehicle's start.
        assert (wps[0].seq, wps[0].current, wps[0].frame, wps[0].command) == (0, 1, FRAME_GLOBAL, NAV_WAYPOINT)
        assert (wps[0].x, wps[0].y) == pytest.approx((home[0], home[1]), abs=1e-12)
        start = ex.local_to_lonlat(ex.scenario.vehicle(name).start)[0]
        assert (wps[0].y, wps[0].x) == pytest.approx(tuple(start), abs=1e-9)
        # The .plan holds no home item among its items (QGC's convention for both firmwares).
        assert len(mission["items"]) == len(wps) - 1
        assert [i["doJumpId"] for i in mission["items"]] == list(range(1, len(wps)))
        # Item 1: speed in m/s (ground speed), then waypoints at depth (negative, frame 3) or at the surface.
        first = wps[1]
        assert (first.command, first.frame) == (DO_CHANGE_SPEED, FRAME_MISSION)
        assert first.param2 == pytest.approx(cls.speed_kn * NMI / 3600.0, rel=1e-9)
        nav = [wp for wp in wps[2:] if wp.command == NAV_WAYPOINT]
        assert nav and all(wp.frame == FRAME_RELATIVE for wp in nav)
        z = -cls.depth_m if cls.depth_m else cls.altitude_m
        assert all(wp.z == z for wp in nav)
        if cls.vehicle_type == "submarine":
            assert z < 0
        # Dwell: ArduPilot keeps whole seconds, so the hold is rounded up; PX4 keeps it as given.
        holds = {wp.param1 for wp in nav} - {0.0}
        assert holds == {float(math.ceil(cls.dwell_s)) if cls.firmware == "ardupilot" else cls.dwell_s}
        # End of mission as the scenario asks.
        last = wps[-1]
        if ex.scenario.end_action == "return":
            assert (last.command, last.frame) == (NAV_RTL, FRAME_MISSION)
            assert (wps[-2].x, wps[-2].y) == pytest.approx((wps[0].x, wps[0].y), abs=1e-9)  # closed: back at start
        elif ex.scenario.end_action == "hold" and cls.vehicle_type == "submarine" and cls.firmware == "ardupilot":
            assert last.command == NAV_WAYPOINT  # ArduSub holds where the mission ends


def test_px4_files_go_on_the_wire_without_a_home_item_and_ardupilot_with_one(exported):
    from missionplan.mission import wire_items

    kinds = set()
    for ex in exported.values():
        for name, wps in ex.wpl.items():
            cls = ex.vehicle_class(name)
            wire = wire_items(read_plan(ex.folder / f"{name}.plan"))
            kinds.add(cls.firmware)
            if cls.firmware == "px4":
                assert len(wire) == len(wps) - 1 and wire[0].command == DO_CHANGE_SPEED and wire[0].seq == 0
            else:
                assert len(wire) == len(wps) and wire[0].seq == 0 and wire[0].command == NAV_WAYPOINT
                assert (wire[0].x, wire[0].y) == (round(wps[0].x * 1e7), round(wps[0].y * 1e7))
    assert kinds == {"px4", "ardupilot"}


# --------------------------------------------------------------------------------- lengths


@pytest.mark.parametrize("case", CASES)
def test_path_lengths_agree_with_the_geodesic_length_of_the_exported_waypoints(exported, case):
    """summary.json's lengths are the local frame's: never shorter than the geodesic length of the
    exported waypoints, and longer by no more than the frame's stretch allows (see local_stretch_bound;
    about (d / R)^2 / 6 at d from the origin: 0.04 % at the irregular example's far corner)."""
    ex = exported[case]
    s = ex.summary
    lengths, bounds = {}, {}
    for v in s["vehicles"]:
        track = ex.track(v["name"])
        geo = geodesic_nmi(track)
        bound = local_stretch_bound(track, ex.scenario.origin)
        lengths[v["name"]], bounds[v["name"]] = geo, bound
        assert geo - 5e-4 <= v["path_nmi"] <= geo * (1 + bound) + 5e-4, (v["name"], v["path_nmi"], geo, bound)
        cls = ex.vehicle_class(v["name"])
        dwell_h = v["detection_points"] * cls.dwell_s / 3600.0
        rounding_h = 5e-4 / cls.speed_kn + 5e-5  # summary.json: paths to 3 decimals, times to 4
        assert v["mission_time_h"] == pytest.approx(v["path_nmi"] / cls.speed_kn + dwell_h, abs=rounding_h)
        assert geo / cls.speed_kn + dwell_h - rounding_h <= v["mission_time_h"]
        assert v["feasible"] == (v["path_nmi"] <= cls.endurance_nmi)
        assert geo <= cls.endurance_nmi or not v["feasible"]
    paths = np.array([v["path_nmi"] for v in s["vehicles"]])
    assert s["longest_path_nmi"] == pytest.approx(paths.max(), abs=5e-4)
    assert s["total_path_nmi"] == pytest.approx(paths.sum(), abs=5e-4 * len(paths))
    assert s["path_std_nmi"] == pytest.approx(paths.std(), abs=1e-3)
    worst = max(bounds.values())
    assert worst < (4e-4 if case == "irregular" else 2e-5)  # 170 nmi from the origin at most; the mixed circle 30


# --------------------------------------------------------------------------------- coverage


def value_class_of(scenario, xy: np.ndarray) -> np.ndarray:
    """'high'/'low' per local point, recomputed from the paper's rule (§3.1.1) without missionplan.regions:
    the area's bounding box cut into nx x ny boxes; a box is high-value when the mean of the value-map
    cells whose centres lie in its open water is at least the mean over all open-water cells."""
    vm = scenario.value_map
    rows, cols = vm.values.shape
    cx = vm.x0 + (np.arange(cols) + 0.5) * vm.cell_size
    cy = vm.y0 + (np.arange(rows) + 0.5) * vm.cell_size
    gx, gy = np.meshgrid(cx, cy)
    water = scenario.area.polygon
    for o in scenario.obstacles:
        water = water.difference(o.polygon)
    wet = shapely.contains_xy(water, gx, gy)
    nx, ny = scenario.subregions
    x0, y0, x1, y1 = scenario.area.polygon.bounds

    def box(x, y):
        ix = np.clip(np.floor((x - x0) / (x1 - x0) * nx).astype(int), 0, nx - 1)
        iy = np.clip(np.floor((y - y0) / (y1 - y0) * ny).astype(int), 0, ny - 1)
        return iy * nx + ix

    cell_box = box(gx[wet], gy[wet])
    vals = vm.values[wet]
    sums = np.bincount(cell_box, vals, nx * ny)
    counts = np.bincount(cell_box, minlength=nx * ny)
    assert counts.all(), "a sub-region without a value-map cell: this test's scenarios avoid that case"
    high = sums / counts >= vals.mean() - 1e-12
    return np.where(high[box(xy[:, 0], xy[:, 1])], "high", "low")


def water_samples(scenario, rng) -> np.ndarray:
    """Local points over all open water: a 0.4-nmi grid at a random offset, plus points every 0.2 nmi
    along the coast and every obstacle's shore (where coverage is hardest)."""
    water = scenario.area.polygon
    for o in scenario.obstacles:
        water = water.difference(o.polygon)
    x0, y0, x1, y1 = water.bounds
    step = 0.4
    ox, oy = rng.uniform(0, step, 2)
    gx, gy = np.meshgrid(np.arange(x0 + ox, x1, step), np.arange(y0 + oy, y1, step))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    grid = grid[shapely.contains_xy(water, grid[:, 0], grid[:, 1])]
    rings = [water.exterior, *water.interiors] if water.geom_type == "Polygon" else [
        r for p in water.geoms for r in (p.exterior, *p.interiors)]
    shore = [shapely.get_coordinates(shapely.segmentize(r, 0.2)) for r in rings]
    return np.vstack([grid, *shore])


def coverage_gaps(ex: Exported) -> dict[str, int]:
    """Per vehicle class: how many of its open-water samples no detection waypoint of the class covers
    (geodesic distance above the class's detection radius)."""
    sc = ex.scenario
    xy = water_samples(sc, np.random.default_rng(5))
    assert len(xy) > 15_000
    lonlat = ex.local_to_lonlat(xy)
    value_class = value_class_of(sc, xy)
    assert set(value_class) == {"high", "low"}
    gaps = {}
    for cls in sc.vehicle_classes:
        mine = value_class == cls.serves
        dets = np.vstack([ex.detections(v.name) for v in sc.vehicles if v.vehicle_class is cls])
        # Candidates by planar distance in the scenario's own plane (distortion < 0.1%), then the
        # geodesic distance decides.
        det_xy = np.column_stack(ex.to_lonlat.transform(*dets.T, direction="INVERSE")) / NMI
        cand = cKDTree(det_xy).query_ball_point(xy[mine], cls.detection_radius_nmi * 1.01)
        sample_idx = np.repeat(np.arange(mine.sum()), [len(c) for c in cand])
        det_idx = np.concatenate([np.asarray(c, dtype=int) for c in cand])
        s_ll, d_ll = lonlat[mine][sample_idx], dets[det_idx]
        _, _, dist_m = GEOD.inv(s_ll[:, 0], s_ll[:, 1], d_ll[:, 0], d_ll[:, 1])
        best = np.full(mine.sum(), np.inf)
        np.minimum.at(best, sample_idx, dist_m / NMI)
        gaps[cls.name] = int(np.count_nonzero(best > cls.detection_radius_nmi))
    return gaps


@pytest.mark.parametrize("case", CASES)
def test_every_open_water_sample_lies_within_the_radius_of_a_detection_waypoint_of_its_class(exported, case):
    ex = exported[case]
    assert coverage_gaps(ex) == {c.name: 0 for c in ex.scenario.vehicle_classes}
    assert sum(len(ex.detections(name)) for name in ex.wpl) == ex.summary["detection_points"]
    assert ex.summary["coverage"] == {**ex.summary["coverage"], "fraction": 1.0, "verified": True}


# --------------------------------------------------------------------------------- clearance


def leg_clearances(ex: Exported) -> list[tuple[str, float]]:
    """(vehicle, metres to the nearest obstacle) for every leg between consecutive exported waypoints,
    each leg a geodesic densified every 500 m, in a transverse Mercator of this test's own."""
    sc = ex.scenario
    o = sc.origin
    tm = Transformer.from_crs("EPSG:4326", f"+proj=tmerc +lat_0={o.lat} +lon_0={o.lon} +k=1 +datum=WGS84 "
                              "+units=m +no_defs", always_xy=True)

    def to_tm(lonlat):
        return np.column_stack(tm.transform(lonlat[:, 0], lonlat[:, 1]))

    def local_polygon(poly):  # edges are straight in the local frame: densify before converting
        return shapely.Polygon(to_tm(ex.local_to_lonlat(shapely.get_coordinates(
            shapely.segmentize(poly.exterior, 0.25)))))

    obstacles = [local_polygon(obs.polygon) for obs in sc.obstacles]
    area = local_polygon(sc.area.polygon).buffer(1.0)
    out = []
    for name in ex.wpl:
        pts = ex.track(name)
        assert all(area.covers(shapely.Point(p)) for p in to_tm(pts)), f"{name}: a waypoint outside the area"
        for (lon1, lat1), (lon2, lat2) in zip(pts[:-1], pts[1:]):
            if (lon1, lat1) == (lon2, lat2):
                continue
            n_mid = int(GEOD.inv(lon1, lat1, lon2, lat2)[2] // 500)
            mids = np.array(GEOD.npts(lon1, lat1, lon2, lat2, n_mid) if n_mid else []).reshape(-1, 2)
            line = shapely.LineString(to_tm(np.vstack([[lon1, lat1], mids, [lon2, lat2]])))
            out.append((name, min(line.distance(poly) for poly in obstacles)))
    return out


@pytest.mark.parametrize("case", CASES)
def test_every_leg_between_exported_waypoints_keeps_clear_of_every_obstacle(exported, case):
    clearances = leg_clearances(exported[case])
    assert len(clearances) > 50
    crossing = [(name, d) for name, d in clearances if not d > 0]
    assert crossing == []
    print(f"{case}: {len(clearances)} legs, closest approach to an obstacle {min(d for _, d in clearances):.0f} m")


def test_the_coverage_and_clearance_checks_catch_a_broken_plan(exported):
    """The two checks above are not vacuous: drop one vehicle's detection waypoints, or send a leg
    through an obstacle, and they report it."""
    ex = copy.copy(exported["irregular"])
    ex.wpl = dict(ex.wpl)
    name = next(iter(ex.wpl))
    victim = ex.vehicle_class(name).name
    ex.wpl[name] = [wp for wp in ex.wpl[name] if not (wp.command == NAV_WAYPOINT and wp.param1 > 0)]
    gaps = coverage_gaps(ex)
    assert gaps[victim] > 1000 and all(n == 0 for c, n in gaps.items() if c != victim)

    ex.wpl = dict(exported["irregular"].wpl)
    inside = ex.scenario.obstacles[0].polygon.representative_point()
    lon, lat = ex.local_to_lonlat((inside.x, inside.y))[0]
    wps = list(ex.wpl[name])
    wp = copy.copy(wps[5])
    wp.x, wp.y = lat, lon
    wps.insert(6, wp)
    ex.wpl[name] = wps
    crossing = [n for n, d in leg_clearances(ex) if not d > 0]
    assert crossing == [name, name]  # into the obstacle and out of it


# --------------------------------------------------------------------------------- GeoJSON


@pytest.mark.parametrize("case", CASES)
def test_plan_geojson_matches_the_exported_missions(exported, case):
    ex = exported[case]
    sc = ex.scenario
    doc = ex.geojson
    assert doc["type"] == "FeatureCollection"
    by_kind: dict[str, list] = {}
    for f in doc["features"]:
        assert f["type"] == "Feature"
        by_kind.setdefault(f["properties"]["kind"], []).append(f)
    # the area and the obstacles, as this test converts the scenario's geometry
    (area,) = by_kind["area"]
    ring = np.array(area["geometry"]["coordinates"][0])
    assert (ring[0] == ring[-1]).all() and shapely.LinearRing(ring).is_ccw  # closed, counterclockwise (RFC 7946)
    want = ex.local_to_lonlat(np.asarray(sc.area.polygon.exterior.coords)[:-1])
    assert np.array(sorted(map(tuple, ring[:-1]))) == pytest.approx(np.array(sorted(map(tuple, want))), abs=1e-9)
    assert sorted(f["properties"]["name"] for f in by_kind["obstacle"]) == sorted(o.name for o in sc.obstacles)
    # value regions: high and low, their union the open water (areas compared on the ellipsoid)
    regions = by_kind["region"]
    assert {f["properties"]["value_class"] for f in regions} == {"high", "low"}
    region_m2 = sum(abs(GEOD.geometry_area_perimeter(shapely.geometry.shape(f["geometry"]))[0]) for f in regions)
    water_m2 = abs(GEOD.geometry_area_perimeter(shapely.Polygon(ex.local_to_lonlat(
        shapely.get_coordinates(shapely.segmentize(sc.area.polygon.exterior, 0.5)))))[0])
    for o in sc.obstacles:
        water_m2 -= abs(GEOD.geometry_area_perimeter(shapely.Polygon(ex.local_to_lonlat(
            shapely.get_coordinates(shapely.segmentize(o.polygon.exterior, 0.5)))))[0])
    assert region_m2 == pytest.approx(water_m2, rel=2e-3)
    # detection points: one per holding waypoint, with its vehicle, class and radius
    dets = by_kind["detection"]
    assert len(dets) == ex.summary["detection_points"]
    for name in ex.wpl:
        cls = ex.vehicle_class(name)
        mine = [f for f in dets if f["properties"]["vehicle"] == name]
        assert all(f["properties"]["class"] == cls.name and f["properties"]["radius_nmi"] == cls.detection_radius_nmi
                   for f in mine)
        got = np.array(sorted(tuple(f["geometry"]["coordinates"]) for f in mine))
        want = np.array(sorted(map(tuple, ex.detections(name))))
        assert got.shape == want.shape and got == pytest.approx(want, abs=1e-9)
        # the route: the waypoints in flying order (from the start; closed routes end at the start)
        (route,) = [f for f in by_kind["route"] if f["properties"]["vehicle"] == name]
        line = np.array(route["geometry"]["coordinates"])
        wps = ex.wpl[name]
        # WPL: line 0 home, line 1 the speed, then one waypoint per route vertex, then at most one end item.
        vertices = wps[2: 2 + len(line)]
        assert all(wp.command == NAV_WAYPOINT for wp in vertices) and len(wps) - 2 - len(line) in (0, 1)
        assert line == pytest.approx(np.array([(wp.y, wp.x) for wp in vertices]), abs=1e-9)
        assert tuple(line[0]) == pytest.approx((wps[0].y, wps[0].x), abs=1e-12)  # from the start
        # detours: the waypoints that do not hold, other than the start and the return to it
        detours = np.array(sorted(tuple(f["geometry"]["coordinates"]) for f in by_kind.get("detour", [])
                                  if f["properties"]["vehicle"] == name)).reshape(-1, 2)
        nav = [(wp.y, wp.x) for wp in ex.wpl[name][2:] if wp.command == NAV_WAYPOINT and wp.param1 == 0]
        start = (ex.wpl[name][0].y, ex.wpl[name][0].x)
        plain = np.array(sorted(p for p in nav if not np.allclose(p, start, atol=1e-12))).reshape(-1, 2)
        assert detours.shape == plain.shape and detours == pytest.approx(plain, abs=1e-9)
    assert by_kind.get("detour")  # the obstacles force detours somewhere

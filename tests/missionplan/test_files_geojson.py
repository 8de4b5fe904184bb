"""GeoJSON output: structure per RFC 7946, checked with shapely and pyproj's geodesics."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import Geod
from shapely.geometry import shape

from missionplan import load_scenario
from missionplan.files import feature, feature_collection, write_mission
from missionplan.missions import build_mission

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
GEOD = Geod(ellps="WGS84")


def _mission(example: str, n: int = 200):
    sc = load_scenario(EXAMPLES / example)
    sc = replace(sc, end_action="surface")
    v = sc.vehicles[0]
    rng = np.random.default_rng(5)
    bounds = sc.area.polygon.bounds
    pts = rng.uniform(bounds[:2], bounds[2:], (n, 2))
    path = np.vstack([v.start, pts])
    return sc, build_mission(sc, v, path, ["start"] + ["detection"] * n)


@pytest.mark.parametrize("example", ["irregular.toml", "circular.toml"])
def test_mission_geojson(tmp_path, example):
    sc, mission = _mission(example)
    out = tmp_path / "m.geojson"
    write_mission(mission, out)
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("route") == 1 and kinds.count("home") == 1 and kinds.count("rally") == 1
    positional = [i for i in mission.items if i.has_position]
    waypoints = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    assert len(waypoints) == len(positional) == 202  # start + 200 points + the surfacing NAV_LAND
    for f, item in zip(waypoints, positional):
        assert f["geometry"] == {"type": "Point", "coordinates": [item.y, item.x]}  # [lon, lat]
        assert f["properties"]["command"] == item.command
        assert f["properties"]["altitude_m"] == item.z
    assert waypoints[-1]["properties"]["command_name"] == "NAV_LAND"
    route = next(f for f in doc["features"] if f["properties"]["kind"] == "route")
    assert route["geometry"]["coordinates"][0] == [mission.home[1], mission.home[0]]
    assert route["geometry"]["coordinates"][1:] == [[i.y, i.x] for i in positional]

    fences = [f for f in doc["features"] if f["properties"]["kind"] == "fence"]
    assert len(fences) == len(mission.fence_polygons) + len(mission.fence_circles)
    for f in fences:
        ring = f["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1]  # closed
        assert shapely.LinearRing(ring).is_ccw  # RFC 7946: exterior counterclockwise
        assert shape(f["geometry"]).is_valid
    if mission.fence_circles:
        (circle,) = mission.fence_circles
        ring = next(f for f in fences if f["properties"].get("radius_m"))["geometry"]["coordinates"][0]
        lon, lat = np.asarray(ring).T
        _, _, dist = GEOD.inv(np.full(len(lon), circle.center[1]), np.full(len(lat), circle.center[0]), lon, lat)
        assert np.allclose(dist, circle.radius_m, rtol=1e-9)
    else:
        inclusion = next(f for f in fences if f["properties"]["inclusion"])
        ring = inclusion["geometry"]["coordinates"][0][:-1]
        fence = [p for p in mission.fence_polygons if p.inclusion][0]
        assert sorted(ring) == sorted([lon, lat] for lat, lon in fence.vertices)
        lonlat = sc.frame.xy_to_lonlat_array(np.asarray(sc.area.polygon.exterior.coords))
        # the same area, up to the densified edges (the bulge they straighten out is ~0.2 % here)
        assert shape(inclusion["geometry"]).symmetric_difference(shapely.Polygon(lonlat)).area < 1e-2 * shape(
            inclusion["geometry"]).area


def test_feature_helpers():
    cw = shapely.Polygon([(0, 0), (0, 1), (1, 1), (1, 0)])  # clockwise
    f = feature(cw, kind="area", value=np.float64(0.5), count=np.int64(3), missing=math.nan)
    assert f["type"] == "Feature"
    assert shapely.LinearRing(f["geometry"]["coordinates"][0]).is_ccw
    assert f["properties"] == {"kind": "area", "value": 0.5, "count": 3, "missing": None}
    assert type(f["properties"]["count"]) is int
    g = feature({"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 1]]]})
    assert g["geometry"]["coordinates"][0][-1] == [0, 0]  # closed
    fc = feature_collection([f, g])
    json.dumps(fc, allow_nan=False)
    assert fc == {"type": "FeatureCollection", "features": [f, g]}
    with pytest.raises(TypeError):
        feature([1, 2])

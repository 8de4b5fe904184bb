"""Charts in: real coastlines (the Paros-Antiparos strait, vectorised from the GLOBE land mask by
tools/make_coastlines.py) in every format, checked against independent parses of the same files."""

from __future__ import annotations

import json
import re
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import shapely

from missionplan import load_scenario, scenario_from_dict
from missionplan.charts import read_grid, read_plan_fence, read_polygons, sample
from missionplan.cli import main
from missionplan.errors import ChartError, ScenarioError

DATA = Path(__file__).resolve().parents[1] / "data" / "charts"
SCENARIO = DATA / "antiparos.toml"


def geojson_land() -> list:
    """The GeoJSON land parsed here with json alone: (name, kind, polygon) per feature."""
    data = json.loads((DATA / "antiparos_land.geojson").read_text())
    out = []
    for f in data["features"]:
        rings = f["geometry"]["coordinates"]
        out.append((f["properties"]["name"], f["properties"]["kind"], shapely.Polygon(rings[0], rings[1:])))
    return out


def same_shape(a, b, tol_deg: float = 1e-6) -> bool:
    """The same polygons: they differ by an area no more than a strip ``tol_deg`` wide along their
    coast (1e-6 degrees: about 0.1 m; the GeoJSON has 7 decimals)."""
    a, b = shapely.union_all(list(a)), shapely.union_all(list(b))
    return shapely.symmetric_difference(a, b).area <= tol_deg * a.boundary.length


@pytest.mark.parametrize("name", ["antiparos_land.geojson", "antiparos_land.kml", "antiparos_land.shp",
                                  "antiparos.gpkg", "antiparos_land_utm35n.shp"])
def test_every_format_reads_the_same_coast(name):
    pytest.importorskip("pyogrio") if not name.endswith(".geojson") else None
    layer = read_polygons(DATA / name, layer="land" if name.endswith(".gpkg") else None)
    ref = geojson_land()
    assert layer.features == len(ref) == len(layer.polygons)
    assert same_shape(layer.polygons, [p for _, _, p in ref])
    assert layer.vertices == sum(len(shapely.get_coordinates(p)) for _, _, p in ref)
    if "utm" in name:
        assert "32635" in layer.crs
    assert sorted(n for n in layer.names if n) == sorted(n for n, _, _ in ref)


def test_kml_agrees_with_its_own_xml():
    """The KML's coordinates, read with ElementTree: the reader's polygons hold exactly them."""
    pytest.importorskip("pyogrio")
    tree = ET.parse(DATA / "antiparos_land.kml")
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    rings = []
    for el in tree.getroot().iterfind(".//k:outerBoundaryIs//k:coordinates", ns):
        pts = [tuple(map(float, c.split(",")[:2])) for c in el.text.split()]
        rings.append(shapely.Polygon(pts))
    layer = read_polygons(DATA / "antiparos_land.kml")
    assert len(rings) == len(layer.polygons) and same_shape(rings, layer.polygons, 1e-12)


def test_filter_and_layers():
    ref = geojson_land()
    islands = read_polygons(DATA / "antiparos_land.geojson", where={"kind": "island"})
    assert len(islands.polygons) == sum(1 for _, k, _ in ref if k == "island") == 3
    assert islands.features_read == len(ref)
    one = read_polygons(DATA / "antiparos_land.geojson", where={"name": ["island 002", "mainland 001"]})
    assert sorted(one.names) == ["island 002", "mainland 001"]
    with pytest.raises(ChartError, match="no feature matches"):
        read_polygons(DATA / "antiparos_land.geojson", where={"kind": "reef"})
    pytest.importorskip("pyogrio")
    with pytest.raises(ChartError, match="2 layers .*area.*land|2 layers .*land.*area"):
        read_polygons(DATA / "antiparos.gpkg")
    with pytest.raises(ChartError, match="no layer 'coast'"):
        read_polygons(DATA / "antiparos.gpkg", layer="coast")
    area = read_polygons(DATA / "antiparos.gpkg", layer="area")
    assert len(area.polygons) == 1


def test_geojson_legacy_crs_is_honoured(tmp_path):
    """The land written in Web Mercator with a 2008-style crs member reads back as the WGS84 land."""
    from pyproj import Transformer

    t = Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True)
    data = json.loads((DATA / "antiparos_land.geojson").read_text())
    for f in data["features"]:
        f["geometry"]["coordinates"] = [[list(t.transform(x, y)) for x, y in ring]
                                        for ring in f["geometry"]["coordinates"]]
    data["crs"] = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}
    path = tmp_path / "mercator.geojson"
    path.write_text(json.dumps(data))
    layer = read_polygons(path)
    assert same_shape(layer.polygons, [p for _, _, p in geojson_land()], 1e-9)


def test_plan_geofence_gives_area_and_obstacles():
    plan = json.loads((DATA / "antiparos_fence.plan").read_text())
    fence = read_plan_fence(DATA / "antiparos_fence.plan")
    polys = plan["geoFence"]["polygons"]
    assert len(fence.inclusion) == sum(p["inclusion"] for p in polys) == 1
    assert len(fence.exclusion) == sum(not p["inclusion"] for p in polys)
    assert len(fence.exclusion_circles) == 1 and fence.exclusion_circles[0][2] == 300.0
    lat0, lon0 = polys[0]["polygon"][0]
    assert shapely.Point(lon0, lat0).distance(fence.inclusion[0].exterior) < 1e-12


@pytest.fixture
def charts(tmp_path) -> Path:
    """A copy of the chart files and the test scenario, to change without touching the repository's."""
    folder = tmp_path / "charts"
    shutil.copytree(DATA, folder)
    return folder


def load(folder: Path, **tables):
    """The test scenario with some top-level tables replaced (None: removed)."""
    data = tomllib.loads(SCENARIO.read_text())
    for k, v in tables.items():
        if v is None:
            data.pop(k, None)
        else:
            data[k] = v
    return scenario_from_dict(data, folder / "antiparos.toml")


@pytest.mark.parametrize("land", ["antiparos_land.geojson", "antiparos_land.kml", "antiparos_land.shp",
                                  "antiparos.gpkg", "antiparos_land_utm35n.shp"])
def test_land_becomes_obstacles_and_water_is_area_minus_land(land, charts):
    if not land.endswith(".geojson"):
        pytest.importorskip("pyogrio")
    sc = load(charts, land={"file": land, **({"layer": "land"} if land.endswith(".gpkg") else {})})
    # independent: the box and the land, projected here with the scenario's frame
    box = json.loads((DATA / "antiparos_area.geojson").read_text())["features"][0]["geometry"]["coordinates"][0]
    area = shapely.Polygon(sc.frame.lonlat_to_xy_array(box))
    land_xy = shapely.union_all([shapely.transform(p, sc.frame.lonlat_to_xy_array) for _, _, p in geojson_land()])
    water = area.difference(land_xy)
    assert abs(sc.water.area - water.area) <= 1e-4 * water.area
    assert same_shape([sc.water], [water], 1e-4)  # nmi: 0.2 m
    assert len(sc.obstacles) == 4  # three islands and the mainland's piece inside the box
    assert [o.name for o in sc.obstacles] == ["land001", "land002", "land003", "land004"]


def test_validate_reports_what_was_read(capsys):
    assert main(["validate", str(SCENARIO)]) == 0
    out = capsys.readouterr().out
    land = next(line for line in out.splitlines() if line.strip().startswith("land:"))
    assert "4 feature(s)" in land and "67 vertices" in land and "3 islands" in land
    sc = load_scenario(SCENARIO)
    assert f"open water {sc.water.area:.1f} nmi^2" in out
    assert "value_map: antiparos_values.csv" in out
    assert "pocket:" in out and "narrowest channel" in out


def test_area_from_plan_geofence(charts):
    sc = load(charts, area={"file": "antiparos_fence.plan"}, land=None)
    fence = read_plan_fence(DATA / "antiparos_fence.plan")
    names = [o.name for o in sc.obstacles]
    assert names.count("fence_circle1") == 1
    assert sum(n.startswith("fence_exclusion") for n in names) == len(fence.exclusion)
    circle = next(o for o in sc.obstacles if o.name == "fence_circle1").polygon
    lon, lat, r = fence.exclusion_circles[0]
    x, y = sc.frame.lonlat_to_xy_array([(lon, lat)])[0]
    rho = np.hypot(*(shapely.get_coordinates(circle) - (x, y)).T) * 1852.0
    assert np.all(rho >= r * (1 - 1e-3)) and np.all(rho <= r * 1.01)  # circumscribes the 300-m circle


def test_value_map_from_csv_and_geotiff_agree_with_the_rows(charts):
    """The resampled map at each cell centre equals bilinear interpolation of the CSV rows, done here."""
    from scipy.interpolate import RegularGridInterpolator

    sc = load_scenario(SCENARIO)
    rows = np.loadtxt(DATA / "antiparos_values.csv", delimiter=",", skiprows=1)
    lats, lons = np.unique(rows[:, 0]), np.unique(rows[:, 1])
    grid = np.full((len(lats), len(lons)), np.nan)
    grid[np.searchsorted(lats, rows[:, 0]), np.searchsorted(lons, rows[:, 1])] = rows[:, 2]
    f = RegularGridInterpolator((lats, lons), grid)
    gx, gy = sc.value_map.cell_centres()
    ll = sc.frame.xy_to_lonlat_array(np.column_stack([gx.ravel(), gy.ravel()]))
    expect = f(ll[:, ::-1]).reshape(gx.shape)
    assert np.allclose(sc.value_map.values, expect, atol=1e-9)
    pytest.importorskip("tifffile")
    tif = load(charts, value_map={"file": "antiparos_values.tif", "cell_size": 0.5})
    assert np.allclose(tif.value_map.values, expect, atol=1e-6)  # float32 in the GeoTIFF


@pytest.mark.parametrize("name", ["antiparos_bathymetry.nc", "antiparos_bathymetry_nc3.nc", "antiparos_bathymetry.tif"])
def test_bathymetry_grids_read_alike(name):
    if name.endswith(".tif"):
        pytest.importorskip("tifffile")
    if name == "antiparos_bathymetry.nc":
        pytest.importorskip("h5netcdf")
    g = read_grid(DATA / name)
    ref = read_grid(DATA / "antiparos_bathymetry_nc3.nc")
    depth = g.values if "depth" in g.variable else -g.values
    assert g.values.shape == ref.values.shape
    assert np.allclose(g.x, ref.x) and np.allclose(g.y, ref.y, atol=1e-9)
    assert np.allclose(depth, ref.values, atol=0.51)  # the NetCDF-4 and GeoTIFF elevations are whole metres
    s = sample(g, np.column_stack([g.x[5:8], g.y[5:8]]))
    assert np.allclose(s.values, g.values[np.arange(5, 8), np.arange(5, 8)])


def test_bathymetry_makes_shallow_water_no_go_for_the_deep_class(charts):
    pytest.importorskip("h5netcdf")
    import h5py

    classes = [{"name": "deep", "count": 1, "detection_radius_nmi": 1.0, "depth_m": 30.0, "serves": "high"},
               {"name": "shallow", "count": 1, "detection_radius_nmi": 1.0, "depth_m": 2.0, "serves": "low"}]
    sc = load(charts, vehicle_classes=classes, bathymetry={"file": "antiparos_bathymetry.nc", "clearance_m": 5.0})
    deep = shapely.union_all(list(sc.class_no_go["deep"]))
    # independent: the grid read with h5py; a cell centre in the water shallower than 35 m lies in
    # the deep class's no-go, one deeper than 35 m with all eight neighbours deeper lies outside
    with h5py.File(DATA / "antiparos_bathymetry.nc") as f:
        lat, lon, elev = f["lat"][:], f["lon"][:], f["elevation"][:].astype(float)
    depth = -elev
    gx, gy = np.meshgrid(lon, lat)
    xy = sc.frame.lonlat_to_xy_array(np.column_stack([gx.ravel(), gy.ravel()])).reshape(*gx.shape, 2)
    inner = np.zeros_like(depth, dtype=bool)
    inner[1:-1, 1:-1] = True
    water = sc.water
    in_water = shapely.contains_xy(water, xy[..., 0], xy[..., 1]) & inner
    shallow = in_water & (depth < 35.0)
    from scipy.ndimage import minimum_filter

    deep_all = in_water & (minimum_filter(depth, size=3) >= 35.0)
    assert shallow.sum() > 20 and deep_all.sum() > 20
    assert shapely.contains_xy(deep, xy[shallow][:, 0], xy[shallow][:, 1]).all()
    assert not shapely.intersects_xy(deep, xy[deep_all][:, 0], xy[deep_all][:, 1]).any()
    assert "shallow" not in sc.class_no_go or shapely.union_all(list(sc.class_no_go["shallow"])).area < deep.area


def test_chart_mistakes_are_one_line_naming_file_and_key(charts, capsys):
    cases = [
        ('[land]\nfile = "nowhere.geojson"', "land.file", "file not found"),
        ('[land]\nfile = "antiparos_land.geojson"\nwhere = { kind = "reef" }', "land.file", "no feature matches"),
        ('[land]\nfile = "antiparos_land.geojson"\nlayr = "x"', "land.layr", "unknown key"),
        ('[land]\nfile = "antiparos_values.csv"', "land.file", "not a chart file"),
    ]
    text = SCENARIO.read_text()
    land = '[land]\nfile = "antiparos_land.geojson"\n'
    assert land in text
    for body, key, problem in cases:
        path = charts / "bad.toml"
        path.write_text(text.replace(land, body + "\n"))
        assert main(["validate", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and path.name in err[0] and key in err[0] and problem in err[0], err


def test_missing_extra_says_how_to_install(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_pyogrio(name, *a, **kw):
        if name == "pyogrio":
            raise ImportError(name)
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_pyogrio)
    with pytest.raises(ChartError, match=r"pip install 'uuv-missionplan\[charts\]'"):
        read_polygons(DATA / "antiparos.gpkg", layer="land")


def test_pocket_is_an_error_unless_min_coverage_allows(charts):
    """The bay behind a channel narrower than twice the margin: refused at min_coverage 1, with where
    it is, how large, and the margin that opens it; that margin does open it."""
    sc = load(charts, planner={"population": 30, "generations": 60})
    from missionplan.reach import check_reach

    with pytest.raises(ScenarioError) as err:
        check_reach(sc)
    text = str(err.value)
    m = re.search(r"a safety margin of ([0-9.]+) nmi or less opens it", text)
    assert "planner.min_coverage" in text and "nmi^2 at 37°" in text and m
    from dataclasses import replace

    opened = replace(sc, planner=replace(sc.planner, safety_margin_nmi=float(m.group(1))))
    assert check_reach(opened).left_out_nmi2 == 0.0
    allowed = check_reach(replace(sc, planner=replace(sc.planner, min_coverage=0.99)))
    assert allowed.pockets and allowed.left_out_nmi2 > 0


def test_from_python_land_obstacles_make_the_same_scenario():
    """read_polygons + land_obstacles in Python give the obstacles the [land] table gives."""
    from missionplan import GeoPoint, LocalFrame, SeaArea
    from missionplan.charts import land_obstacles

    sc = load_scenario(SCENARIO)
    frame = LocalFrame(GeoPoint(37.02, 25.10))
    box = read_polygons(DATA / "antiparos_area.geojson").polygons[0]
    area = SeaArea(shapely.normalize(shapely.transform(box, frame.lonlat_to_xy_array)))
    obstacles, what = land_obstacles(read_polygons(DATA / "antiparos_land.geojson"), frame, area)
    assert "3 islands" in what
    assert [name for name, _ in obstacles] == [o.name for o in sc.obstacles]
    assert all(a.equals_exact(b.polygon, 1e-9) for (_, a), b in zip(obstacles, sc.obstacles))


def test_area_from_a_plan_inclusion_circle(charts):
    """A .plan whose inclusion is a circle: the sea area is that circle (one fence circle again)."""
    plan = json.loads((charts / "antiparos_fence.plan").read_text())
    plan["geoFence"]["polygons"] = [p for p in plan["geoFence"]["polygons"] if not p["inclusion"]]
    plan["geoFence"]["circles"].append({"inclusion": True, "version": 1,
                                         "circle": {"center": [37.02, 25.10], "radius": 9000.0}})
    (charts / "circle.plan").write_text(json.dumps(plan))
    sc = load(charts, area={"file": "circle.plan"}, land=None, value_map=None, start={"latlon": [37.0, 25.08]})
    assert sc.area.circle is not None
    assert abs(sc.area.circle.radius - 9000.0 / 1852.0) < 1e-9 and np.hypot(*sc.area.circle.center) < 1e-6

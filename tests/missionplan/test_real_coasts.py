"""Plans on real coastlines (tests/data/charts: the Paros-Antiparos strait, the mainland coast at
Boothbay, Maine), checked from the outside: the points against the land with shapely, coverage on
a sample grid of our own, the routes leg by leg, and what mock vehicles received."""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from scipy.spatial import cKDTree

from missionplan import load_scenario, plan, scenario_from_dict
from missionplan.geometry import polygon_parts
from missionplan.layout import make_layout

DATA = Path(__file__).resolve().parents[1] / "data" / "charts"


@pytest.fixture(scope="module")
def antiparos_plan():
    sc = load_scenario(DATA / "antiparos.toml")
    return sc, plan(sc, quiet=True)


def reached_free_water(sc, margin: float):
    """The water at least ``margin`` from land and the area's edge (shapely's own buffer), in the
    pieces that hold or touch a start: where a vehicle may stand."""
    land = shapely.union_all([o.polygon for o in sc.obstacles])
    free = sc.area.polygon.buffer(-margin).difference(land.buffer(margin))
    starts = [shapely.Point(v.start) for v in sc.vehicles]
    return [p for p in polygon_parts(free) if any(p.distance(s) <= 1.2 * margin for s in starts)], land


@pytest.mark.parametrize("name", ["antiparos", "boothbay"])
def test_no_point_in_the_margin_or_in_water_no_vehicle_reaches(name, antiparos_plan):
    if name == "antiparos":
        sc, result = antiparos_plan
        layout = result.layout
    else:
        sc = load_scenario(DATA / f"{name}.toml")
        layout = make_layout(sc)
    margin = sc.planner.safety_margin_nmi
    pieces, land = reached_free_water(sc, margin)
    pts = shapely.points(layout.points)
    assert np.all(shapely.distance(land, pts) >= margin - 1e-6)
    assert np.all(shapely.distance(sc.area.polygon.exterior, pts) >= margin - 1e-6)
    reached = shapely.union_all(pieces).buffer(1e-6)
    assert shapely.covers(reached, pts).all()


def test_routes_keep_off_the_land_and_inside_the_area(antiparos_plan):
    sc, result = antiparos_plan
    land = shapely.union_all([o.polygon for o in sc.obstacles])
    for v in result.vehicles:
        path = v.route.path_xy
        for a, b in zip(path[:-1], path[1:]):
            leg = shapely.LineString([a, b])
            assert leg.intersection(land).length <= 1e-9, v.name
            assert sc.area.polygon.buffer(1e-9).covers(leg)


@pytest.mark.parametrize("radius", [1.0, 2.0, 5.0])
@pytest.mark.parametrize("name", ["antiparos", "boothbay"])
def test_coverage_is_complete_on_real_coasts_at_every_radius(name, radius):
    """Every sample of a 0.04-nmi grid (ours, finer than the planner's check) of the water is within
    the radius of a detection point, except the water the plan says no vehicle can search."""
    data = tomllib.loads((DATA / f"{name}.toml").read_text())
    data["vehicle_classes"][0]["detection_radius_nmi"] = radius
    sc = scenario_from_dict(data, DATA / f"{name}.toml")
    layout = make_layout(sc)
    assert layout.coverage.verified
    left_out = shapely.union_all([c.left_out for c in layout.reach.classes])
    water = sc.water
    x0, y0, x1, y1 = water.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1, 0.04), np.arange(y0, y1, 0.04))
    s = np.column_stack([gx.ravel(), gy.ravel()])
    s = s[shapely.contains_xy(water, s[:, 0], s[:, 1])]
    if not left_out.is_empty:
        s = s[~shapely.dwithin(left_out, shapely.points(s), 1e-9)]
    dist, _ = cKDTree(layout.points).query(s)
    assert dist.max() <= radius
    # what is left out is honest: no point of the plan could cover it
    if not left_out.is_empty:
        rep = [p.representative_point() for p in polygon_parts(left_out)]
        assert np.all(shapely.distance(shapely.points(layout.points)[:, None], np.array(rep)[None, :]).min(axis=0)
                      > radius * 0.999)


def test_pocket_left_out_is_reported_in_the_summary_and_the_map(antiparos_plan, tmp_path):
    sc, result = antiparos_plan
    assert result.layout.reach.pockets and result.layout.coverage.left_out_nmi2 > 0
    out = result.write(tmp_path / "out")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["coverage"]["verified"] and summary["coverage"]["fraction"] >= sc.planner.min_coverage
    from missionplan.maps import scene_from_plan

    zones = scene_from_plan(result).zones
    assert [z.kind for z in zones] == ["left_out"]


def test_shallow_water_is_no_go_for_the_deep_class(tmp_path):
    """Bathymetry: the deep class's points, routes and fences keep out of water too shallow for it."""
    pytest.importorskip("h5netcdf")
    data = tomllib.loads((DATA / "antiparos.toml").read_text())
    data["vehicle_classes"] = [
        {"name": "deep", "count": 1, "detection_radius_nmi": 1.0, "depth_m": 10.0, "serves": "low"},
        {"name": "shallow", "count": 1, "detection_radius_nmi": 1.5, "depth_m": 2.0, "serves": "high",
         "firmware": "px4"},
    ]
    data["bathymetry"] = {"file": "antiparos_bathymetry.nc", "clearance_m": 2.0}
    data["start"] = {"latlon": [36.935, 25.0]}
    data["planner"]["min_coverage"] = 0.98
    sc = scenario_from_dict(data, DATA / "antiparos.toml")
    result = plan(sc, quiet=True)
    no_go = shapely.union_all(list(sc.class_no_go["deep"]))
    deep = result.vehicle("deep1")
    pts = result.layout.points[list(deep.route.order)]
    assert not shapely.intersects_xy(no_go, pts[:, 0], pts[:, 1]).any()
    path = deep.route.path_xy
    for a, b in zip(path[:-1], path[1:]):
        assert shapely.LineString([a, b]).intersection(no_go).length <= 1e-9
    out = result.write(tmp_path / "out")
    from missionplan.files import read_plan

    # the deep vehicle's fence, read back from its file: fitted into ArduPilot's 84 items, each
    # exclusion around land or the deep class's shallow water, grown by at most the margin,
    # and the route outside them all; what did not fit is named in the plan's note
    margin = sc.planner.safety_margin_nmi
    read = read_plan(out / "deep1.plan")
    fence = read.fence_polygons
    assert sum(len(f.vertices) for f in fence) + len(read.fence_circles) <= 84
    keep_out = [o.polygon for o in sc.obstacles] + list(sc.class_no_go["deep"])
    shallow_fenced = 0
    for f in (f for f in fence if not f.inclusion):
        poly = shapely.Polygon(sc.frame.lonlat_to_xy_array(np.array([[lon, lat] for lat, lon in f.vertices])))
        inside = [k for k, o in enumerate(keep_out) if poly.buffer(1e-6).covers(o)]  # (and small ones it grew over)
        assert inside and shapely.union_all([keep_out[k] for k in inside]).buffer(margin + 1e-6).covers(poly)
        assert shapely.LineString(path).intersection(poly.buffer(-1e-6)).is_empty
        shallow_fenced += any(k >= len(sc.obstacles) for k in inside)
    assert shallow_fenced > 0
    fenced = sum(not f.inclusion for f in fence) + sum(not c.inclusion for c in read.fence_circles)
    (note,) = [n for n in result.notes if n.startswith("deep1:")]
    assert fenced == len(keep_out) or f"{fenced} of {len(keep_out)} obstacles fenced" in note, note


def test_dispatch_demo_from_a_geopackage_uploads_and_verifies(tmp_path, capsys):
    """validate -> plan -> upload to mock vehicles, from a GeoPackage chart: every vehicle verified,
    and what the mocks hold is the plan's missions and fences."""
    pytest.importorskip("pyogrio")
    import shutil

    from dispatch.cli import main as dispatch_main
    from missionplan.cli import main as plan_main

    folder = tmp_path / "charts"
    shutil.copytree(DATA, folder)
    text = (folder / "antiparos.toml").read_text()
    text = text.replace('file = "antiparos_area.geojson"', 'file = "antiparos.gpkg"\nlayer = "area"')
    text = text.replace('file = "antiparos_land.geojson"', 'file = "antiparos.gpkg"\nlayer = "land"')
    path = folder / "gpkg.toml"
    path.write_text(text)
    assert plan_main(["validate", str(path)]) == 0
    assert "antiparos.gpkg layer land" in capsys.readouterr().out
    out = tmp_path / "demo"
    assert dispatch_main(["demo", str(path), "-o", str(out), "--quiet"]) == 0
    report = json.loads((out / "upload-report.json").read_text())
    assert report["vehicles"] and all(v["verified"] for v in report["vehicles"])
    from missionplan.files import read_plan

    for v in report["vehicles"]:
        mission = read_plan(out / "plan" / f"{v['name']}.plan")
        assert sum(not f.inclusion for f in mission.fence_polygons) == 4  # the land of the box


@pytest.mark.parametrize("name", ["mergui", "mergui-r1", "paros", "maine"])
def test_real_coast_examples_validate(name, capsys):
    if name in ("mergui", "mergui-r1", "maine"):
        pytest.importorskip("pyogrio")
    from missionplan.cli import main

    path = Path(__file__).resolve().parents[2] / "examples" / f"{name}.toml"
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "land: charts/" in out and "reach (" in out


def test_keep_out_keeps_the_margin_at_every_corner():
    """The router's inflated land: every point of its edge (vertices and chord midpoints) at least
    the margin from the land, measured by shapely."""
    from missionplan.routing.costs import keep_out

    sc = load_scenario(DATA / "antiparos.toml")
    land = [o.polygon for o in sc.obstacles]
    for margin in (0.1, 0.25, 0.5):
        ko = keep_out(land, sc.area.polygon, margin)
        rings = [shapely.get_coordinates(g) for g in shapely.get_parts(ko.boundary)]
        probe = np.vstack([np.vstack([c, 0.5 * (c[:-1] + c[1:])]) for c in rings])
        probe = probe[shapely.contains_xy(sc.area.polygon.buffer(-margin), probe[:, 0], probe[:, 1])]
        d = shapely.distance(shapely.union_all(land), shapely.points(probe))
        assert d.min() >= margin * (1 - 1e-9)


def test_costs_on_a_real_coast_equal_an_independent_visibility_graph():
    """Dijkstra over every pair of nodes (points and the router's corners) whose straight segment
    shapely finds clear of the inflated land: the cost matrix's costs, on the strait's coast."""
    from scipy.sparse.csgraph import shortest_path

    from missionplan.routing.costs import build_cost_matrix, prepare_obstacles, with_area_outside

    sc = load_scenario(DATA / "antiparos.toml")
    land = [o.polygon for o in sc.obstacles]
    rng = np.random.default_rng(4)
    free = sc.water.buffer(-0.3)
    x0, y0, x1, y1 = free.bounds
    pts = rng.uniform((x0, y0), (x1, y1), size=(400, 2))
    pts = pts[shapely.contains_xy(free, pts[:, 0], pts[:, 1])][:30]
    margin = 0.25
    cm = build_cost_matrix(pts, land, area=sc.area.polygon, margin_nmi=margin)
    obs = prepare_obstacles(with_area_outside(land, sc.area.polygon, margin), margin)
    nodes = np.vstack([pts, obs.corners])
    shrunk = shapely.union_all([s.buffer(-1e-5) for s in obs.shapes])
    shapely.prepare(shrunk)
    n = len(nodes)
    iu, ju = np.triu_indices(n, 1)
    lines = shapely.linestrings(np.stack([nodes[iu], nodes[ju]], axis=1))
    clear = ~shapely.intersects(shrunk, lines)
    w = np.zeros((n, n))
    d = np.linalg.norm(nodes[iu] - nodes[ju], axis=1)
    w[iu[clear], ju[clear]] = d[clear]
    w[ju[clear], iu[clear]] = d[clear]
    ref = shortest_path(w, directed=False)[: len(pts), : len(pts)]
    assert np.allclose(cm.cost, ref, atol=1e-4)
    assert (cm.cost > np.linalg.norm(pts[:, None] - pts[None], axis=2) + 1e-6).sum() > 50  # detours exercised

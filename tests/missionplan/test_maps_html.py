"""plan.html and layout.html in a real headless Chromium (driven over the DevTools protocol).

What the page draws is checked against the exported ``.plan`` files read as plain JSON:
each vehicle's route has a vertex per positioned mission item; the start markers of six
vehicles lie on one affine lon/lat -> pixel map with east right, north up and the true
aspect (from pyproj's geodesics); the graticule's degree-minute labels, the end markers and
the fence vertices sit where that map puts their lat/lon; hovering a waypoint shows the
vehicle, the seq a vehicle numbers it by, its degE7 position and hold; vehicles toggle;
wheel, drag and fit move the map and keep waypoints under the cursor.  A synthetic
archipelago (82 islands, about 2000 points, 16 vehicles) checks the page at scale.  The
page requests nothing but itself.  Screenshots are kept in the test's tmp_path.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from browser import Browser, find_chromium
from pyproj import Geod

from missionplan.maps import scene_from_plan, write_layout_maps
from missionplan.maps.chart import parse_dm
from missionplan.maps.html import save_html

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium): "
                                                         "the interactive map is tested in a real browser")
GEOD = Geod(ellps="WGS84")
READY = "document.documentElement.dataset.ready === '1'"


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    with Browser(CHROMIUM, tmp_path_factory.mktemp("chromium-profile")) as b:
        yield b


def load(browser, path) -> dict:
    requests = browser.open(path.as_uri())
    browser.wait_for(READY)
    assert requests == [path.as_uri()], f"the page fetched more than itself: {requests}"
    return json.loads(browser.js("document.getElementById('render-report').textContent"))


def plan_file(folder, name) -> dict:
    return json.loads((folder / f"{name}.plan").read_text())


def positioned(plan: dict) -> list[dict]:
    """The mission items with a position, each with the seq it is uploaded as."""
    mission = plan["mission"]
    offset = 1 if mission["firmwareType"] == 3 else 0  # ArduPilot keeps home at seq 0
    out = []
    for i, item in enumerate(mission["items"]):
        lat, lon = item["params"][4], item["params"][5]
        if item["frame"] != 2 and item["command"] < 100 and lat is not None and (lat or lon):
            out.append({"seq": i + offset, "lat": lat, "lon": lon, "command": item["command"],
                        "hold": item["params"][0], "z": item["params"][6]})
    return out


def svg_origin(browser) -> tuple[float, float]:
    return tuple(browser.js("(r => [r.left, r.top])(document.querySelector('#map svg').getBoundingClientRect())"))


def markers(browser, kind: str) -> dict[str, tuple[float, float]]:
    rows = browser.js(f"[...document.querySelectorAll('#markers path[data-kind={kind}]')]"
                      ".map(p => [p.dataset.vehicle, +p.dataset.x, +p.dataset.y])")
    return {name: (x, y) for name, x, y in rows}


class PixelMap:
    """An affine lon/lat -> svg pixel map fitted to marker positions."""

    def __init__(self, lonlat: np.ndarray, xy: np.ndarray):
        A = np.column_stack([lonlat, np.ones(len(lonlat))])
        self.cx, res_x, *_ = np.linalg.lstsq(A, xy[:, 0], rcond=None)
        self.cy, res_y, *_ = np.linalg.lstsq(A, xy[:, 1], rcond=None)
        self.residual = float(np.abs(self(lonlat) - xy).max())

    def __call__(self, lonlat) -> np.ndarray:
        ll = np.atleast_2d(np.asarray(lonlat, dtype=float))
        A = np.column_stack([ll, np.ones(len(ll))])
        return np.column_stack([A @ self.cx, A @ self.cy])


def fit_from_starts(browser, folder, names) -> PixelMap:
    starts = markers(browser, "start")
    lonlat, xy = [], []
    for name in names:
        home = plan_file(folder, name)["mission"]["plannedHomePosition"]
        lonlat.append((home[1], home[0]))
        xy.append(starts[name])
    return PixelMap(np.array(lonlat), np.array(xy))


def test_plan_html_draws_every_vehicle_where_its_plan_file_puts_it(browser, planned, tmp_path):
    scenario, result, folder = planned["mixed"]  # six vehicles, six starts, ArduPilot and PX4, closed routes
    report = load(browser, folder / "plan.html")
    names = [v.name for v in scenario.vehicles]
    assert list(report["vehicles"]) == names
    for name in names:
        items = positioned(plan_file(folder, name))
        returns = plan_file(folder, name)["mission"]["items"][-1]["command"] == 20  # RTL: back to home at the end
        drawn = report["vehicles"][name]
        assert drawn["waypoints"] == len(items)
        assert drawn["route_vertices"] == len(items) + returns
        d = browser.js(f"document.querySelector('g[data-vehicle={name}] path.route').getAttribute('d')")
        assert len(re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", d)) == 2 * drawn["route_vertices"]
        assert drawn["bbox"][2] > 0 and drawn["bbox"][3] > 0 and drawn["length_px"] > 0

    fit = fit_from_starts(browser, folder, names)
    assert fit.residual < 1.0
    east, north = fit.cx[0], -fit.cy[1]
    assert east > 0 and north > 0 and abs(fit.cx[1]) < 1e-6 * east and abs(fit.cy[0]) < 1e-6 * north
    lat_c = float(np.mean([plan_file(folder, n)["mission"]["plannedHomePosition"][0] for n in names]))
    lon = scenario.origin.lon
    m_per_deg_lon = GEOD.inv(lon, lat_c, lon + 0.01, lat_c)[2] / 0.01
    m_per_deg_lat = GEOD.inv(lon, lat_c - 0.005, lon, lat_c + 0.005)[2] / 0.01
    assert east / north == pytest.approx(m_per_deg_lon / m_per_deg_lat, rel=0.01)  # true shape, north up

    ends = markers(browser, "end")
    for name in names:
        plan = plan_file(folder, name)
        last = positioned(plan)[-1]
        home = plan["mission"]["plannedHomePosition"]
        lat, lon = (home[0], home[1]) if plan["mission"]["items"][-1]["command"] == 20 else (last["lat"], last["lon"])
        assert np.abs(fit((lon, lat))[0] - ends[name]).max() < 1.0

    labels = browser.js("[...document.querySelectorAll('#graticule text')]"
                        ".map(t => [t.dataset.axis, t.textContent, +t.getAttribute('x'), +t.getAttribute('y')])")
    assert {a for a, *_ in labels} == {"lon", "lat"}
    for axis, text, x, y in labels:
        value = parse_dm(text)
        if axis == "lon":
            assert text[-1] in "EW" and abs(fit((value, lat_c))[0][0] - x) < 1.0
        else:
            assert text[-1] in "NS" and abs(fit((lon, value))[0][1] - (y + 3)) < 1.0  # labels sit 3 px above

    shot = browser.screenshot(tmp_path / "plan-html-mixed.png")
    print(f"screenshot: {shot}")


def _isolated_waypoint(folder, names, name) -> dict:
    """The waypoint of ``name`` farthest from every other waypoint of the plan."""
    own = positioned(plan_file(folder, name))
    others = [(w["lat"], w["lon"]) for n in names for k, w in enumerate(positioned(plan_file(folder, n)))]
    best, best_d = None, -1.0
    for w in own:
        d = min(math.hypot(w["lat"] - a, (w["lon"] - b) * math.cos(math.radians(a))) for a, b in others
                if (a, b) != (w["lat"], w["lon"]))
        if d > best_d:
            best, best_d = w, d
    return best


def test_hover_shows_a_waypoints_vehicle_seq_position_and_hold(browser, planned):
    scenario, _, folder = planned["mixed"]
    names = [v.name for v in scenario.vehicles]
    load(browser, folder / "plan.html")
    fit = fit_from_starts(browser, folder, names)
    ox, oy = svg_origin(browser)
    for name in names:
        w = _isolated_waypoint(folder, names, name)
        x, y = fit((w["lon"], w["lat"]))[0]
        browser.hover(ox + x + 2, oy + y - 2)  # a couple of pixels off: the nearest waypoint is found
        tip = browser.js("(t => ({shown: t.style.display, text: t.innerText, ...t.dataset}))(document.getElementById('tip'))")
        assert tip["shown"] == "block", name
        assert (tip["vehicle"], int(tip["seq"])) == (name, w["seq"])
        assert (int(tip["lat"]), int(tip["lon"])) == (round(w["lat"] * 1e7), round(w["lon"] * 1e7))
        assert f"hold {w['hold']:g} s" in tip["text"]
        assert (f"depth {-w['z']:g} m" if w["z"] < 0 else f"altitude {w['z']:g} m") in tip["text"]
        assert f"{w['lat']:.7f}" in tip["text"] and f"{w['lon']:.7f}" in tip["text"]
    browser.hover(ox + 3, oy + 3)  # the map's corner: outside the sea area, no waypoint near
    assert browser.js("document.getElementById('tip').style.display") == "none"


def test_vehicles_toggle_and_the_map_pans_and_zooms(browser, planned, tmp_path):
    scenario, _, folder = planned["mixed"]
    names = [v.name for v in scenario.vehicles]
    load(browser, folder / "plan.html")
    fit = fit_from_starts(browser, folder, names)
    ox, oy = svg_origin(browser)
    starts0 = markers(browser, "start")

    def centre(selector):
        return browser.js(f"(r => [r.left + r.width / 2, r.top + r.height / 2])"
                          f"(document.querySelector('{selector}').getBoundingClientRect())")

    def hover_tip(x, y):
        browser.hover(x, y)
        return browser.js("(t => t.style.display === 'block' ? t.dataset.vehicle + ' ' + t.dataset.seq : null)"
                          "(document.getElementById('tip'))")

    def displayed():
        return browser.js("[...document.querySelectorAll('g.vehicle')].filter(g => g.style.display !== 'none')"
                          ".map(g => g.dataset.vehicle)")

    w = _isolated_waypoint(folder, names, names[0])
    x, y = fit((w["lon"], w["lat"]))[0] + (ox, oy)
    assert hover_tip(x, y) == f"{names[0]} {w['seq']}"
    browser.click(*centre("#all-off"))
    assert displayed() == [] and markers(browser, "start") == {} and hover_tip(x, y) is None
    browser.click(*centre(f"input[data-vehicle={names[0]}]"))
    assert displayed() == [names[0]] and list(markers(browser, "start")) == [names[0]]
    assert hover_tip(x, y) == f"{names[0]} {w['seq']}"
    browser.click(*centre("#all-on"))
    assert displayed() == names

    scale0 = browser.js("document.getElementById('world').getCTM().a")
    browser.wheel(x, y, -600)  # zoom in around the waypoint: it stays under the cursor
    browser.wait_for(f"document.getElementById('world').getCTM().a > {2 * scale0}")
    assert hover_tip(x, y) == f"{names[0]} {w['seq']}"
    browser.drag(x, y, x + 120, y - 80)  # the map follows the pointer
    assert hover_tip(x + 120, y - 80) == f"{names[0]} {w['seq']}"
    browser.screenshot(tmp_path / "plan-html-zoomed.png")
    browser.click(*centre("#zoom button:last-child"))  # fit: back to the first view
    browser.wait_for(f"Math.abs(document.getElementById('world').getCTM().a - {scale0}) < 1e-9")
    for name, (sx, sy) in markers(browser, "start").items():
        assert (sx, sy) == pytest.approx(starts0[name], abs=0.05)


def test_fences_are_drawn_as_the_plan_files_export_them(browser, planned):
    scenario, _, folder = planned["mixed"]  # an inclusion circle and one exclusion polygon (the islet)
    names = [v.name for v in scenario.vehicles]
    report = load(browser, folder / "plan.html")
    fence = plan_file(folder, names[0])["geoFence"]
    assert report["fences"] == len(fence["polygons"]) + len(fence["circles"])
    fit = fit_from_starts(browser, folder, names)
    ox, oy = svg_origin(browser)
    rings = browser.js(
        "[...document.querySelectorAll('path[data-fence]')].map(p => {"
        " const m = p.getScreenCTM(); const parts = p.getAttribute('d').split('Z').filter(s => s.trim());"
        " return [p.dataset.fence, parts.map(s => { const n = s.match(/-?[0-9.e]+/g).map(Number), out = [];"
        "  for (let i = 0; i < n.length; i += 2) { const q = new DOMPoint(n[i], n[i + 1]).matrixTransform(m);"
        "   out.push([q.x, q.y]); } return out; })]; })")
    drawn = {kind: parts for kind, parts in rings}
    exclusions = [p for p in fence["polygons"] if not p["inclusion"]]
    assert len(drawn["exclusion"]) == len(exclusions)
    for ring, poly in zip(drawn["exclusion"], exclusions):
        expected = fit(np.array([(lon, lat) for lat, lon in poly["polygon"]])) + (ox, oy)
        assert np.abs(np.array(ring) - expected).max() < 1.0
    (circle,) = fence["circles"]
    (ring,) = drawn["inclusion"]
    ring = np.array(ring)
    lat, lon = circle["circle"]["center"]
    centre = fit((lon, lat))[0] + (ox, oy)
    radius_px = np.hypot(*(ring - centre).T)
    east_px = fit((lon + 1e-3, lat))[0][0] - fit((lon, lat))[0][0]
    m_per_px = GEOD.inv(lon, lat, lon + 1e-3, lat)[2] / east_px
    assert radius_px * m_per_px == pytest.approx(np.full(len(ring), circle["circle"]["radius"]), rel=0.01)


def test_a_map_of_82_islands_2000_points_and_16_vehicles(browser, archipelago, tmp_path):
    plan = archipelago
    n = len(plan.layout.points)
    assert n >= 1800 and len(plan.scenario.obstacles) == 82 and len(plan.vehicles) == 16
    path = tmp_path / "archipelago.html"
    save_html(scene_from_plan(plan), path)
    size = path.stat().st_size
    assert size < 1_000_000, f"{size} bytes"
    report = load(browser, path)
    assert report["obstacles"] == 82 and report["discs"] == n and report["points"] == n
    assert report["graticule_labels"] >= 4
    for v in plan.vehicles:
        drawn = report["vehicles"][v.name]
        items = sum(1 for it in v.mission.items if it.has_position and (it.x or it.y))  # PX4 adds a LOITER_UNLIM
        assert drawn["waypoints"] == drawn["route_vertices"] == items >= len(v.route.path_xy)
        assert drawn["bbox"][2] > 0 and drawn["bbox"][3] > 0
    shot = browser.screenshot(tmp_path / "plan-html-archipelago.png")
    print(f"archipelago: {n} points, {size / 1e3:.0f} kB, drawn in {report['render_ms']:.0f} ms; screenshot: {shot}")


def test_layout_html_shows_the_detection_points(browser, planned, tmp_path):
    scenario, result, _ = planned["irregular"]
    write_layout_maps(scenario, result.layout, tmp_path)
    report = load(browser, tmp_path / "layout.html")
    assert report["vehicles"] == {} and report["points"] == len(result.layout.points) == report["discs"]
    dots = browser.js("[...document.querySelectorAll('#layer-points path')].map(p => p.getAttribute('d')"
                      ".split('M').length - 1)")
    assert sum(dots) == len(result.layout.points)
    assert list(markers(browser, "start")) == [" ".join(v.name for v in scenario.vehicles)]  # one shared start
    browser.screenshot(tmp_path / "layout-html.png")

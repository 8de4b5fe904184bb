"""Hostile files, output paths and absurd scenarios (issue 13, items 5 and 9-14).

Every case ends in bounded time and memory with one line naming the file, the key or line and
the problem, exit status 2, and nothing written; nothing here allocates more than a few
hundred megabytes: the big inputs are refused from their estimate (or size) before the work,
and the tests check that the work was never started (counted calls, not clocks).
"""

from __future__ import annotations

import json
import math
import os
import threading
from pathlib import Path

import numpy as np
import pytest
import shapely

import missionplan.layout
import missionplan.pipeline
from missionplan import limits
from missionplan.cli import main
from missionplan.errors import MissionFileError, ScenarioError
from missionplan.files import read_mission, read_wpl, write_plan, write_wpl
from missionplan.frame import LocalFrame
from missionplan.mission import FencePolygon, Mission, MissionItem
from missionplan.preflight import preflight
from missionplan.scenario import GeoPoint, scenario_from_dict

QUICK = {"generations": 40, "population": 20, "elite": 2}


# ------------------------------------------------------------------------------------------- helpers


def run(capsys, argv) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def one_line_error(rc: int, err: str, *words: str) -> None:
    """Exit 2, one line on stderr holding every word, no traceback."""
    assert rc == 2, err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err


def scenario(**edits) -> dict:
    """A small valid scenario as TOML tables: a 20 x 20 nmi square, one class serving all water."""
    d = {
        "name": "hostile", "seed": 1,
        "origin": {"lat": 20.0, "lon": 115.0},
        "area": {"polygon": [[0.0, 0.0], [0.0, 20.0], [20.0, 20.0], [20.0, 0.0]]},
        "vehicle_classes": [{"name": "uuv", "count": 1, "detection_radius_nmi": 5.0, "speed_kn": 4.0,
                             "depth_m": 20.0}],
        "start": {"position": [1.0, 1.0]},
        "planner": dict(QUICK),
    }
    for key, value in edits.items():
        node = d
        *parents, last = key.split(".")
        for p in parents:
            node = node[int(p)] if p.isdigit() else node[p]
        node[int(last) if last.isdigit() else last] = value
    return d


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def write_toml(path: Path, d: dict) -> Path:
    """Writes the tables of ``scenario()`` as TOML (tables, arrays of tables, inline values)."""
    lines = []
    for k, v in d.items():
        if not isinstance(v, (dict, list)) or (isinstance(v, list) and not (v and isinstance(v[0], dict))):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for table in v:
                lines.append(f"[[{k}]]")
                lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in table.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def never(name: str):
    def fail(*args, **kwargs):
        raise AssertionError(f"{name} ran: the check should have refused first")
    return fail


def waypoint_mission(n: int, autopilot: int = 3) -> Mission:
    items = tuple(MissionItem(command=16, frame=3, param1=0.0, x=20.0 + 1e-6 * (i % 1000), y=115.0, z=-10.0)
                  for i in range(n))
    return Mission(items=items, home=(20.0, 115.0, 0.0), autopilot=autopilot)


# ------------------------------------------------------------------------------- 9-11: mission files


def test_deeply_nested_plan_is_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "deep.plan"
    bad.write_text('{"fileType": "Plan", "mission": ' + "[" * 100_000 + "]" * 100_000 + "}")
    out = tmp_path / "out.waypoints"
    rc, _, err = run(capsys, ["convert", bad, out])
    one_line_error(rc, err, str(bad), "nested too deeply")
    assert not out.exists()


def _wpl_lines(tmp_path) -> list[str]:
    path = tmp_path / "good.waypoints"
    write_wpl(waypoint_mission(4), path)
    return path.read_text().splitlines()


@pytest.mark.parametrize("column, value, what", [(8, "nan", "latitude nan"), (9, "inf", "longitude inf"),
                                                 (10, "nan", "altitude nan"), (8, "-infinity", "latitude -inf")])
def test_a_position_that_is_not_a_number_is_refused_naming_the_line(tmp_path, capsys, column, value, what):
    lines = _wpl_lines(tmp_path)
    fields = lines[3].split("\t")
    fields[column] = value
    lines[3] = "\t".join(fields)
    bad = tmp_path / "bad.waypoints"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.plan"
    rc, _, err = run(capsys, ["convert", bad, out])
    one_line_error(rc, err, str(bad), "line 4", what, "NAV_WAYPOINT")
    assert not out.exists()


def test_a_nan_home_line_is_refused(tmp_path, capsys):
    lines = _wpl_lines(tmp_path)
    fields = lines[1].split("\t")
    fields[8] = "nan"
    lines[1] = "\t".join(fields)
    bad = tmp_path / "home.waypoints"
    bad.write_text("\n".join(lines) + "\n")
    rc, _, err = run(capsys, ["convert", bad, tmp_path / "out.plan"])
    one_line_error(rc, err, "line 2", "home latitude nan")


def test_a_nan_without_a_position_still_passes(tmp_path):
    """DO_CHANGE_SPEED's x/y/z mean nothing: NaN there is what QGC and pymavlink write."""
    mission = Mission(items=(MissionItem(command=178, frame=2, param1=1.0, param2=2.0, x=math.nan, y=math.nan,
                                         z=math.nan),), home=(20.0, 115.0, 0.0))
    write_wpl(mission, tmp_path / "speed.waypoints")
    assert math.isnan(read_wpl(tmp_path / "speed.waypoints").items[0].x)


def test_a_null_waypoint_position_in_a_plan_is_refused(tmp_path):
    """A .plan params array may hold null (NaN): not where a positional command keeps its position."""
    path = tmp_path / "m.plan"
    write_plan(waypoint_mission(3), path)
    doc = json.loads(path.read_text())
    doc["mission"]["items"][1]["params"][4] = None
    path.write_text(json.dumps(doc))
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    assert "mission.items[1].params" in str(info.value) and "latitude nan" in str(info.value)


def test_a_huge_plan_is_refused_before_a_byte_is_read(tmp_path, capsys, monkeypatch):
    big = tmp_path / "big.plan"
    with open(big, "wb") as f:
        f.truncate(2 * 2**30)  # sparse: 2 GiB on paper, nothing on disk
    reads = []
    real_fdopen = os.fdopen

    def counting_fdopen(*args, **kwargs):
        f = real_fdopen(*args, **kwargs)
        real_read = f.read
        f.read = lambda *a: reads.append(a) or real_read(*a)
        return f

    monkeypatch.setattr(os, "fdopen", counting_fdopen)
    rc, _, err = run(capsys, ["convert", big, tmp_path / "out.waypoints"])
    one_line_error(rc, err, str(big), "2.0 GiB is too large", f"at most {64:.1f} MiB", "65535")
    assert reads == []


def test_a_fifo_is_refused_at_once(tmp_path, capsys):
    fifo = tmp_path / "pipe.plan"
    os.mkfifo(fifo)  # nothing ever writes to it: opening it for reading would block forever
    result = {}
    worker = threading.Thread(target=lambda: result.update(rc=main(["convert", str(fifo), str(tmp_path / "o.plan")])))
    worker.start()
    worker.join(60)  # a guard, not a timing: without the fix the thread never returns
    assert not worker.is_alive(), "convert blocked on a FIFO"
    one_line_error(result["rc"], capsys.readouterr().err, "not a regular file")


def _compact_plan(n: int, firmware: int) -> str:
    item = ('{"type":"SimpleItem","command":16,"frame":3,"autoContinue":true,'
            '"params":[0,0,0,null,20.0,115.0,-10]}')
    return ('{"fileType":"Plan","groundStation":"QGroundControl","version":1,'
            f'"mission":{{"version":2,"firmwareType":{firmware},"plannedHomePosition":[20,115,0],'
            '"items":[' + ",".join([item] * n) + ']},'
            '"geoFence":{"version":2,"polygons":[],"circles":[]},"rallyPoints":{"version":2,"points":[]}}')


@pytest.mark.parametrize("firmware, n, most", [(3, 65_535, 65_534), (12, 65_536, 65_535)])
def test_more_items_than_mavlink_numbers_are_refused(tmp_path, firmware, n, most):
    path = tmp_path / "many.plan"
    path.write_text(_compact_plan(n, firmware))
    with pytest.raises(MissionFileError, match=f"more than {most} mission items"):
        read_mission(path)


@pytest.mark.parametrize("numbered, problem", [(True, "seq 65535 is outside [0, 65534]"),
                                               (False, "more than 65534 mission items")])
def test_a_waypoints_file_stops_at_the_last_sequence_number_mavlink_has(tmp_path, numbered, problem):
    rows = ["QGC WPL 110", "0\t1\t0\t16\t0\t0\t0\t0\t20\t115\t0\t1"]  # then 65,535 items after home
    rows += [f"{i if numbered else 1}\t0\t3\t16\t0\t0\t0\t0\t20\t115\t-10\t1" for i in range(1, 65_536)]
    path = tmp_path / "many.waypoints"
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    assert info.value.key == "line 65537" and problem in str(info.value)


def test_the_writers_refuse_what_no_vehicle_could_be_sent_and_read_back_the_largest(tmp_path):
    too_many = waypoint_mission(65_535)  # ArduPilot: home takes seq 0, so 65,534 is the most
    with pytest.raises(MissionFileError, match="65535 mission items"):
        write_plan(too_many, tmp_path / "x.plan")
    with pytest.raises(MissionFileError):
        write_wpl(too_many, tmp_path / "x.waypoints")
    assert not (tmp_path / "x.plan").exists() and not (tmp_path / "x.waypoints").exists()
    largest = Mission(items=too_many.items[:-1], home=too_many.home, autopilot=too_many.autopilot)
    write_wpl(largest, tmp_path / "largest.waypoints")
    lines = (tmp_path / "largest.waypoints").read_text().splitlines()
    assert lines[-1].split("\t")[0] == "65534"  # the last seq a uint16 count allows
    assert len(read_wpl(tmp_path / "largest.waypoints").items) == 65_534


# ------------------------------------------------------------------------------- 12: output paths


def _bad_outputs(tmp_path: Path) -> dict[str, Path]:
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    (tmp_path / "regular").write_text("a file")
    (tmp_path / "folder.plan").mkdir()
    return {"under a symlink loop": tmp_path / "loop" / "x.plan", "under a regular file": tmp_path / "regular" / "x.plan",
            "onto a folder": tmp_path / "folder.plan"}


@pytest.mark.parametrize("case", ["under a symlink loop", "under a regular file", "onto a folder"])
def test_convert_checks_the_output_path_first(tmp_path, capsys, monkeypatch, case):
    good = tmp_path / "good.waypoints"
    write_wpl(waypoint_mission(3), good)
    target = _bad_outputs(tmp_path)[case]
    monkeypatch.setattr("missionplan.files.read_mission", never("read_mission"))
    rc, _, err = run(capsys, ["convert", good, target])
    one_line_error(rc, err, str(target))
    assert (tmp_path / "regular").read_text() == "a file" and (tmp_path / "folder.plan").is_dir()


@pytest.mark.parametrize("case", ["under a symlink loop", "under a regular file"])
def test_plan_checks_its_output_folder_before_planning(tmp_path, capsys, monkeypatch, case):
    toml = write_toml(tmp_path / "s.toml", scenario())
    target = _bad_outputs(tmp_path)[case].with_suffix("")
    monkeypatch.setattr(missionplan.pipeline, "plan", never("plan"))
    rc, _, err = run(capsys, ["plan", toml, "-o", target, "--quiet"])
    one_line_error(rc, err, str(target), "cannot write here")


def test_route_checks_its_output_file_before_routing(tmp_path, capsys, monkeypatch):
    csv = tmp_path / "p.csv"
    csv.write_text("x,y\n0,0\n1,1\n")
    (tmp_path / "regular").write_text("a file")
    monkeypatch.setattr("missionplan.routing.standalone.route_points", never("route_points"))
    rc, _, err = run(capsys, ["route", csv, "--vehicles", "1", "-o", tmp_path / "regular" / "r.json"])
    one_line_error(rc, err, "regular", "is a file, not a folder")


def test_dispatch_download_checks_its_output_folder_before_any_vehicle(tmp_path, capsys, monkeypatch):
    from dispatch import runner
    from dispatch.cli import main as dispatch_main

    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n')
    (tmp_path / "regular").write_text("a file")
    monkeypatch.setattr(runner, "open_session", never("open_session"))
    rc = dispatch_main(["download", "--fleet", str(fleet), "-o", str(tmp_path / "regular" / "down")])
    one_line_error(rc, capsys.readouterr().err, "regular", "is a file, not a folder")


# ------------------------------------------------------------------------------- 13: absurd scenarios


@pytest.mark.parametrize("radius", [1e-9, 1e-3, 0.05])
def test_a_tiny_detection_radius_is_refused_with_the_estimate(tmp_path, capsys, monkeypatch, radius):
    toml = write_toml(tmp_path / "s.toml", scenario(**{"vehicle_classes.0.detection_radius_nmi": radius}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "vehicle_classes.uuv.detection_radius_nmi", "detection points; at most 10,000")
    # what the line estimates is of the right size: water / hexagonal cell, checked here from the geometry
    words = err.split("about ")[1].split(" detection points")[0]
    estimate = float(words.split()[0].replace(",", "")) * (1e6 if "million" in words else 1)
    assert 0.99 * 400.0 / (2.598 * radius**2) <= estimate <= 2 * 400.0 / (2.598 * radius**2) + 1e4
    monkeypatch.setattr(missionplan.layout, "make_layout", never("make_layout"))
    rc, _, err2 = run(capsys, ["plan", toml, "-o", tmp_path / "out", "--quiet"])
    one_line_error(rc, err2, "detection points; at most 10,000")
    assert not (tmp_path / "out").exists()


def test_a_detection_radius_wider_than_the_world_is_refused(tmp_path, capsys):
    toml = write_toml(tmp_path / "s.toml", scenario(**{"vehicle_classes.0.detection_radius_nmi": 1e308}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "detection_radius_nmi", "at most 1200")


@pytest.mark.parametrize("speed", [1e-300, 1e300])
def test_an_absurd_speed_is_refused_instead_of_crashing_the_kernel(tmp_path, capsys, speed):
    toml = write_toml(tmp_path / "s.toml", scenario(**{"vehicle_classes.0.speed_kn": speed}))
    rc, _, err = run(capsys, ["plan", toml, "-o", tmp_path / "out", "--quiet"])
    one_line_error(rc, err, "vehicle_classes.uuv.speed_kn", "outside [0.01, 1000] kn")


def _ring(n: int, radius: float, centre=(10.0, 10.0), wiggle: float = 0.0) -> list:
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    r = radius + wiggle * (np.arange(n) % 2)
    return np.column_stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)]).tolist()


@pytest.mark.parametrize("what", ["area", "obstacle"])
def test_a_polygon_of_100000_close_vertices_is_simplified_and_says_so(what):
    dense = _ring(100_000, 9.5 if what == "area" else 3.0)
    edits = {"area.polygon": dense, "start.position": [10.0, 1.0]} if what == "area" else \
        {"obstacles": [{"name": "reef", "polygon": dense}]}
    original = shapely.Polygon(dense)
    pre = preflight(scenario_from_dict(scenario(**edits), "s.toml"))
    simple = pre.scenario.area.polygon if what == "area" else pre.scenario.obstacles[0].polygon
    n = len(simple.exterior.coords) - 1
    assert n < 1000
    tol = limits.SIMPLIFY_TOLERANCE_OF_RADIUS * 5.0
    assert shapely.hausdorff_distance(simple, original) <= tol * (1 + 1e-6)  # shapely's own measure of the change
    assert any(f"100,000 vertices" in note and f"simplified to {n:,}" in note for note in pre.notes)
    assert any("note: " in line and "simplified" in line for line in pre.lines())


def test_a_polygon_of_100000_distinct_vertices_is_refused(tmp_path, capsys):
    # vertices 0.01 nmi apart, each one a real corner: nothing to simplify, too much to plan around
    star = _ring(100_000, 150.0, centre=(0.0, 0.0), wiggle=0.05)
    toml = write_toml(tmp_path / "s.toml", scenario(**{"area.polygon": star, "start.position": [0.0, 0.0],
                                                       "value_map": {"uniform": 1.0, "cell_size": 1.0}}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, ": area: ", "100,000 vertices", f"at most {limits.MAX_POLYGON_VERTICES:,}")


def test_2000_islets_are_refused_before_the_cost_matrix(tmp_path, capsys, monkeypatch):
    islets = []
    for i in range(2000):
        x, y = 2.0 + 2.0 * (i % 45) + 0.1, 2.0 + 2.0 * (i // 45) + 0.1  # 2 nmi apart: their margins do not merge
        islets.append({"name": f"i{i}", "polygon": [[x, y], [x + 0.01, y], [x, y + 0.01]]})  # 18 m across
    square = [[0.0, 0.0], [0.0, 100.0], [100.0, 100.0], [100.0, 0.0]]
    toml = write_toml(tmp_path / "s.toml", scenario(obstacles=islets, **{"area.polygon": square,
                                                                         "start.position": [0.5, 0.5]}))
    monkeypatch.setattr("missionplan.routing.costs.build_cost_matrix", never("build_cost_matrix"))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, ": obstacles: ", "corners of", "at most")


def test_a_coverage_grid_too_fine_is_refused(tmp_path, capsys):
    toml = write_toml(tmp_path / "s.toml", scenario(**{"planner.coverage_grid_nmi": 1e-6}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "planner.coverage_grid_nmi", "samples", "at most 25 million")


def test_too_many_subregions_are_refused(tmp_path, capsys):
    toml = write_toml(tmp_path / "s.toml", scenario(subregions={"nx": 1000, "ny": 1000}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, ": subregions: ", "1,000,000 sub-regions; at most 40,000")


def test_a_ga_of_months_is_refused_unless_it_has_a_time_limit(tmp_path, capsys):
    big = {"planner.generations": 10**7, "planner.population": 100_000, "planner.elite": 1}
    rc, _, err = run(capsys, ["validate", write_toml(tmp_path / "a.toml", scenario(**big))])
    one_line_error(rc, err, "planner.generations", "days here", "time_limit_s")
    rc, out, _ = run(capsys, ["validate", write_toml(tmp_path / "b.toml",
                                                     scenario(**big, **{"planner.time_limit_s": 60.0}))])
    assert rc == 0 and "estimate: about" in out


def test_route_refuses_more_points_than_it_can_take(tmp_path, capsys):
    csv = tmp_path / "p.csv"
    csv.write_text("x,y\n" + "".join(f"{i % 977},{i // 977}\n" for i in range(limits.MAX_DETECTION_POINTS + 1)))
    rc, _, err = run(capsys, ["route", csv, "--vehicles", "2", "-o", tmp_path / "r.json"])
    one_line_error(rc, err, f"line {limits.MAX_DETECTION_POINTS + 2}", "at most 10,000")


# ------------------------------------------------------------------------------- 14: value maps


@pytest.mark.parametrize("value_map", [{"uniform": 0.4, "cell_size": 1.0},
                                       {"generator": {"kind": "gaussian", "background": 5.0, "hotspots": []}}])
def test_validate_refuses_a_value_map_that_leaves_a_class_nothing(tmp_path, capsys, monkeypatch, value_map):
    two_classes = [{"name": "fine", "count": 1, "detection_radius_nmi": 3.0, "serves": "high"},
                   {"name": "wide", "count": 1, "detection_radius_nmi": 5.0, "serves": "low"}]
    toml = write_toml(tmp_path / "s.toml", scenario(value_map=value_map, vehicle_classes=two_classes))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "vehicle_classes.wide", "no low-value water")
    monkeypatch.setattr(missionplan.layout, "make_layout", never("make_layout"))
    rc, _, err2 = run(capsys, ["plan", toml, "-o", tmp_path / "out", "--quiet"])
    assert rc == 2 and err2 == err  # the same line, before any layout


# ------------------------------------------------------------------------------- 5: what the vehicle holds


def _fence_scenario(**edits) -> dict:
    """A 139-vertex area (a polygon, not a circle) with ten islets: 219 fence vertices as drawn."""
    islets = [{"name": f"islet{i}", "polygon": _ring(8, 0.1, centre=(10.0 + 5.0 * math.cos(i), 10.0 + 5.0 * math.sin(i)))}
              for i in range(10)]
    return scenario(**{"area.polygon": _ring(139, 9.5), "obstacles": islets, "start.position": [10.0, 10.0],
                       **edits})


def _fence_of(plan_file: Path, frame: LocalFrame):
    doc = json.loads(plan_file.read_text())
    fence = doc["geoFence"]
    polygons = [(p["inclusion"], shapely.Polygon(frame.lonlat_to_xy_array(np.array([[v[1], v[0]] for v in p["polygon"]]))))
                for p in fence["polygons"]]
    circles = [(c["inclusion"], frame.lonlat_to_xy_array(np.array([[c["circle"]["center"][1], c["circle"]["center"][0]]]))[0],
                c["circle"]["radius"] / 1852.0) for c in fence["circles"]]
    route = frame.lonlat_to_xy_array(np.array([[i["params"][5], i["params"][4]] for i in doc["mission"]["items"]
                                                if i["command"] == 16]))
    return polygons, circles, route


def test_a_fence_too_big_for_ardupilot_is_fitted_conservatively_and_uploads(tmp_path, capsys):
    from dispatch import Fleet, VehicleLink, upload_fleet
    from sitl_mocks import MockFleet

    d = _fence_scenario()
    toml = write_toml(tmp_path / "s.toml", d)
    rc, out, _ = run(capsys, ["validate", toml])
    assert rc == 0 and "geofence simplified from 219 to" in out, out
    rc, _, err = run(capsys, ["plan", toml, "-o", tmp_path / "out", "--quiet", "--no-plots"])
    assert rc == 0 and "geofence simplified" in err, err
    sc = scenario_from_dict(d, toml)
    frame = LocalFrame(GeoPoint(20.0, 115.0))
    polygons, circles, route = _fence_of(tmp_path / "out" / "uuv1.plan", frame)
    # what ArduPilot's AC_PolyFence_loader would store, counted here from the file
    items = sum(len(p.exterior.coords) - 1 for _, p in polygons) + len(circles)
    size = 4 + sum(2 + 8 * (len(p.exterior.coords) - 1) for _, p in polygons) + 13 * len(circles) + 1
    assert items <= 84 and size <= 672
    margin = sc.planner.safety_margin_nmi
    (incl,) = [p for inclusion, p in polygons if inclusion]
    area = sc.area.polygon
    assert area.buffer(1e-6).covers(incl) and incl.buffer(1e-6).covers(area.buffer(-margin))  # only shrinks
    line = shapely.LineString(route)
    assert incl.buffer(1e-6).covers(line)
    for obs in sc.obstacles:
        corners = np.asarray(obs.polygon.exterior.coords)
        mine = [p for inclusion, p in polygons if not inclusion and p.buffer(1e-6).covers(obs.polygon)]
        mine += [(c, r) for inclusion, c, r in circles
                 if not inclusion and np.hypot(*(corners - c).T).max() <= r]  # the circle holds every corner
        assert len(mine) == 1, obs.name  # each obstacle inside an exclusion of its own
        if isinstance(mine[0], tuple):
            c, r = mine[0]
            edge = np.column_stack([c[0] + r * np.cos(np.linspace(0, 2 * math.pi, 720)),
                                    c[1] + r * np.sin(np.linspace(0, 2 * math.pi, 720))])
            assert max(obs.polygon.distance(shapely.Point(p)) for p in edge) <= margin + 1e-6  # grown <= margin
            assert line.distance(shapely.Point(c)) > r  # the route stays out of the circle
        else:
            assert obs.polygon.buffer(margin + 1e-6).covers(mine[0])  # grown by at most the margin
            assert not line.intersects(mine[0].buffer(-1e-6))
    # and a vehicle that holds what ArduPilot holds takes it
    with MockFleet(n=1, base_port=0, flavour="ardupilot") as mocks:
        v = mocks[0]
        report = upload_fleet(tmp_path / "out", Fleet((VehicleLink("uuv1", v.connection, v.system_id),)), timeout=0.5)
    (vr,) = report.vehicles
    assert vr.ok and vr.verified and vr.fence == "verified", vr.line()


def _reefs(n: int = 60) -> list:
    return [{"name": f"reef{i:02d}", "polygon": [[2.0 + 1.6 * (i % 10), 2.0 + 1.6 * (i // 10)],
                                                  [2.9 + 1.6 * (i % 10), 2.0 + 1.6 * (i // 10)],
                                                  [2.0 + 1.6 * (i % 10), 2.9 + 1.6 * (i // 10)]]} for i in range(n)]


def test_an_archipelago_too_big_for_the_fence_fences_the_nearest_islands_and_names_the_rest(tmp_path, capsys):
    """60 reefs need 184 fence items even simplified: the fence keeps the inclusion and the reefs
    that fit, nearest to the routes first, the plan names the others, and ArduPilot takes it."""
    from dispatch import Fleet, VehicleLink, upload_fleet
    from sitl_mocks import MockFleet

    d = scenario(obstacles=_reefs(), **{"start.position": [0.5, 0.5]})
    toml = write_toml(tmp_path / "s.toml", d)
    rc, out, _ = run(capsys, ["validate", toml])
    assert rc == 0 and "of 60 obstacles fenced" in out and "not fenced for want of room" in out, out
    rc, _, err = run(capsys, ["plan", toml, "-o", tmp_path / "out", "--quiet", "--no-plots"])
    assert rc == 0, err
    (note,) = [n for n in json.loads((tmp_path / "out" / "summary.json").read_text())["notes"] if "not fenced" in n]
    sc = scenario_from_dict(d, toml)
    margin = sc.planner.safety_margin_nmi
    polygons, circles, route = _fence_of(tmp_path / "out" / "uuv1.plan", LocalFrame(GeoPoint(20.0, 115.0)))
    items = sum(len(p.exterior.coords) - 1 for _, p in polygons) + len(circles)
    size = 4 + sum(2 + 8 * (len(p.exterior.coords) - 1) for _, p in polygons) + 13 * len(circles) + 1
    assert items <= 84 and size <= 672  # what AC_PolyFence_loader stores, counted from the file
    (incl,) = [p for inclusion, p in polygons if inclusion]
    line = shapely.LineString(route)
    assert incl.buffer(1e-6).covers(line) and not circles
    exclusions = [p for inclusion, p in polygons if not inclusion]
    fenced, unfenced = [], []
    for obs in sc.obstacles:
        mine = [p for p in exclusions if p.buffer(1e-6).covers(obs.polygon)]
        assert len(mine) <= 1, obs.name
        if mine:
            assert obs.polygon.buffer(margin + 1e-6).covers(mine[0])  # grown by at most the margin
            fenced.append(obs)
        else:
            unfenced.append(obs)
    assert len(fenced) == len(exclusions) >= 15 and unfenced  # every exclusion is one reef's
    assert not any(line.intersects(p.buffer(-1e-6)) for p in exclusions)
    assert f"; {len(fenced)} of 60 obstacles fenced" in note and f"{len(unfenced)} not fenced" in note, note
    # nearest first: no unfenced reef lies nearer the route than a fenced one, by more than the
    # steps (twice the margin) in which the fence counts nearness
    dist = {o.name: line.distance(o.polygon) for o in sc.obstacles}
    assert max(dist[o.name] for o in fenced) <= min(dist[o.name] for o in unfenced) + 2 * margin
    with MockFleet(n=1, base_port=0, flavour="ardupilot") as mocks:
        v = mocks[0]
        report = upload_fleet(tmp_path / "out", Fleet((VehicleLink("uuv1", v.connection, v.system_id),)), timeout=0.5)
    (vr,) = report.vehicles
    assert vr.ok and vr.verified and vr.fence == "verified", vr.line()


def test_a_fence_whose_inclusion_cannot_fit_is_refused_at_validate(tmp_path, capsys):
    teeth = _ring(240, 9.5, wiggle=-2.0)  # 120 teeth 2 nmi deep: the 0.25-nmi margin cannot smooth them
    toml = write_toml(tmp_path / "s.toml", scenario(**{"area.polygon": teeth, "start.position": [10.0, 10.0]}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "vehicle_classes.uuv", "uuv1: the geofence's inclusion alone needs",
                   "ArduPilot holds 84 fence items", "max_fence_vertices")
    # the override: a vehicle with its fence on an SD card, or none at all
    for n, words in ((2000, "of 2000 items"), (0, "no geofence")):
        for edits in ({"area.polygon": teeth, "start.position": [10.0, 10.0]},
                      {"obstacles": _reefs(), "start.position": [0.5, 0.5]}):
            toml = write_toml(tmp_path / f"s{n}.toml", scenario(**edits, **{"vehicle_classes.0.max_fence_vertices": n}))
            rc, out, err = run(capsys, ["validate", toml])
            assert rc == 0 and words in out and "not fenced" not in out, err


def test_a_mission_too_long_for_the_vehicle_is_refused_naming_vehicle_count_and_limit(tmp_path, capsys):
    # the lower bound passes (1 disc of 5 nmi cannot cover 400 nmi^2: at least 6 points), the routes do not
    toml = write_toml(tmp_path / "s.toml", scenario(**{"vehicle_classes.0.max_mission_items": 9}))
    rc, out, _ = run(capsys, ["validate", toml])
    assert rc == 0, out
    rc, _, err = run(capsys, ["plan", toml, "-o", tmp_path / "out", "--quiet", "--no-plots"])
    one_line_error(rc, err, "vehicle_classes.uuv", "uuv1's mission has", "items (home included)",
                   "max_mission_items) holds 9")
    assert not (tmp_path / "out").exists()
    # and where even the fewest points cannot fit, validate says so
    toml = write_toml(tmp_path / "t.toml", scenario(**{"vehicle_classes.0.detection_radius_nmi": 0.4}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "vehicle_classes.uuv", "at least", "items (home included), but ArduPilot holds 655")


def test_realistic_large_plans_pass_the_preflight():
    """The limits must not refuse a real survey: thousands of points, a coast of thousands of
    vertices, 80 islands (the vehicles here hold any mission and keep no geofence)."""
    rng = np.random.default_rng(3)
    ys = 95.0 + np.cumsum(rng.normal(0.0, 0.05, 3000))
    ys += 95.0 - ys.mean()
    coast = [[0.0, 0.0], [100.0, 0.0]] + np.column_stack([np.linspace(100.0, 0.0, 3000), ys]).tolist()
    islands = [{"name": f"isl{i}", "polygon": _ring(24, 0.4, centre=(8.0 + 10.0 * (i % 9), 8.0 + 9.0 * (i // 9)),
                                                     wiggle=0.05)} for i in range(81)]
    d = scenario(**{"area.polygon": coast, "obstacles": islands, "start.position": [1.0, 1.0],
                    "value_map": {"uniform": 1.0, "cell_size": 1.0, "origin": [0.0, 0.0]},
                    "vehicle_classes.0.detection_radius_nmi": 1.0, "vehicle_classes.0.count": 8,
                    "vehicle_classes.0.max_fence_vertices": 0, "vehicle_classes.0.max_mission_items": 2000})
    pre = preflight(scenario_from_dict(d, "big.toml"))
    assert 2000 < pre.points < limits.MAX_DETECTION_POINTS
    assert len(pre.scenario.area.polygon.exterior.coords) > 2000  # the coast is kept: its vertices are 0.02 nmi apart
    assert pre.routing_bytes < limits.MAX_ROUTING_BYTES and pre.visibility_tests < limits.MAX_VISIBILITY_TESTS


def test_a_poisson_grid_of_billions_of_cells_is_refused(tmp_path, capsys):
    toml = write_toml(tmp_path / "s.toml", scenario(**{"planner.layout": "paper", "planner.poisson_grid_factor": 1e-300}))
    rc, _, err = run(capsys, ["validate", toml])
    one_line_error(rc, err, "planner.poisson_grid_factor", "cells", "at most 1 million")

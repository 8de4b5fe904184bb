"""``missionplan convert`` says what a WPL file cannot carry and what it assumed, and lets the user choose.

A QGC WPL 110 file holds mission items only: no firmware, vehicle type, speeds, geofence or
rally points.  The expected values here are read from the files themselves (the WPL's columns,
the .plan's JSON), not from the converter.
"""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from missionplan.cli import main
from missionplan.files import write_plan, write_wpl
from missionplan.mission import FenceCircle, FencePolygon, Mission, MissionItem

ITEMS = (MissionItem(command=178, frame=2, param1=1.0, param2=1.75, param3=-1.0),
         MissionItem(command=16, frame=3, x=20.001, y=115.001, z=-10.0),
         MissionItem(command=16, frame=3, x=20.002, y=115.001, z=-10.0))
MISSION = Mission(items=ITEMS, home=(20.0, 115.0, 0.0), vehicle_type=12, cruise_speed_mps=1.6,
                  fence_polygons=(FencePolygon(True, ((19.9, 114.9), (19.9, 115.1), (20.1, 115.1))),),
                  fence_circles=(FenceCircle(False, (20.0, 115.05), 100.0),), rally_points=((20.0, 115.0, 0.0),))


def wpl_speed_column(path) -> float:
    """param2 of the first DO_CHANGE_SPEED line, read from the tab-separated text."""
    rows = [line.split("\t") for line in path.read_text().splitlines()[1:]]
    return float(next(r for r in rows if r[3] == "178")[5])


def test_a_wpl_to_plan_conversion_says_what_it_assumed(tmp_path, capsys):
    src, out = tmp_path / "m.waypoints", tmp_path / "m.plan"
    write_wpl(MISSION, src)
    assert main(["convert", str(src), str(out)]) == 0
    err = capsys.readouterr().err
    assert err == ("missionplan: note: m.waypoints is a WPL file, which holds no firmware, vehicle type, speeds, "
                   "geofence or rally points: m.plan says firmwareType 3 (ArduPilot, the WPL convention; --firmware "
                   "to choose), vehicleType 0 (generic; --vehicle-type to choose), cruiseSpeed 1.75 m/s (from the "
                   "DO_CHANGE_SPEED at item 1; --cruise-speed to choose); it has no geofence and no rally points\n")
    doc = json.loads(out.read_text())
    assert (doc["mission"]["firmwareType"], doc["mission"]["vehicleType"]) == (3, 0)
    assert doc["mission"]["cruiseSpeed"] == wpl_speed_column(src) == 1.75
    assert doc["geoFence"]["polygons"] == doc["geoFence"]["circles"] == doc["rallyPoints"]["points"] == []


def test_the_options_set_what_a_wpl_file_cannot_say(tmp_path, capsys):
    src, out = tmp_path / "m.waypoints", tmp_path / "m.plan"
    write_wpl(replace(MISSION, items=ITEMS[1:]), src)  # no DO_CHANGE_SPEED to take the speed from
    assert main(["convert", str(src), str(tmp_path / "default.plan")]) == 0
    assert "cruiseSpeed 15 m/s (QGroundControl's default; --cruise-speed to choose)" in capsys.readouterr().err
    assert json.loads((tmp_path / "default.plan").read_text())["mission"]["cruiseSpeed"] == 15
    assert main(["convert", str(src), str(out), "--firmware", "px4", "--vehicle-type", "surface_boat",
                 "--cruise-speed", "2.5"]) == 0
    assert capsys.readouterr().err == ("missionplan: note: m.waypoints is a WPL file, which holds no firmware, "
                                       "vehicle type, speeds, geofence or rally points: m.plan has no geofence and "
                                       "no rally points\n")
    mission = json.loads(out.read_text())["mission"]
    assert (mission["firmwareType"], mission["vehicleType"], mission["cruiseSpeed"], mission["hoverSpeed"]) == (
        12, 11, 2.5, 2.5)


def test_a_plan_to_wpl_conversion_says_what_it_leaves_out(tmp_path, capsys):
    src, out = tmp_path / "m.plan", tmp_path / "m.waypoints"
    write_plan(MISSION, src)
    assert main(["convert", str(src), str(out)]) == 0
    doc = json.loads(src.read_text())
    assert len(doc["geoFence"]["polygons"]) == len(doc["geoFence"]["circles"]) == len(doc["rallyPoints"]["points"]) == 1
    assert capsys.readouterr().err == (
        "missionplan: note: a WPL file cannot hold the geofence (1 polygon, 1 circle), 1 rally point, vehicleType 12 "
        "and cruiseSpeed 1.6 m/s of m.plan: m.waypoints leaves them out\n")
    # a cruise speed the WPL keeps in its DO_CHANGE_SPEED item is not lost
    write_plan(replace(MISSION, cruise_speed_mps=1.75, fence_polygons=(), fence_circles=(), rally_points=()), src)
    assert main(["convert", str(src), str(out)]) == 0
    assert capsys.readouterr().err == ("missionplan: note: a WPL file cannot hold vehicleType 12 of m.plan: "
                                       "m.waypoints leaves it out\n")
    write_plan(Mission(items=ITEMS, home=MISSION.home, vehicle_type=0, cruise_speed_mps=1.75), src)  # all fits
    assert main(["convert", str(src), str(out)]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("args,words", [
    (["--cruise-speed", "2"], "--cruise-speed: a .waypoints file cannot hold a cruise speed; write a .plan"),
    (["--vehicle-type", "submarine"], "--vehicle-type: a .waypoints file cannot hold a vehicle type; write a .plan "
                                      "or .geojson"),
])
def test_an_option_the_target_cannot_hold_is_refused(tmp_path, capsys, args, words):
    src, out = tmp_path / "m.plan", tmp_path / "m.waypoints"
    write_plan(MISSION, src)
    assert main(["convert", str(src), str(out), *args]) == 2
    assert capsys.readouterr().err == f"missionplan: error: {words}\n"
    assert not out.exists()


def test_another_spelling_of_a_vehicle_type_is_refused_naming_the_right_one(tmp_path, capsys):
    src = tmp_path / "m.waypoints"
    write_wpl(MISSION, src)
    with pytest.raises(SystemExit):
        main(["convert", str(src), str(tmp_path / "m.plan"), "--vehicle-type", "surface-boat"])
    assert "unknown vehicle type 'surface-boat' (use 'surface_boat')" in capsys.readouterr().err

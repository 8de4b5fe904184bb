"""Malformed mission files: each is a real bad file on disk; the reader names the file and the key or line,
and `missionplan convert` prints one line, exits 2 and writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from missionplan.cli import main
from missionplan.errors import MissionFileError, UserInputError
from missionplan.files import read_mission, write_mission

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "fixtures"  # real files, see their ORIGIN.md
GOOD_PLAN = FIXTURES / "plans" / "QGC__test_SITL_MAVLink_resources_simple_square.plan"
GOOD_WPL = FIXTURES / "waypoints" / "QGC__src_MissionManager_UnitTest_MissionPlanner.waypoints"


def _plan(edit) -> str:
    doc = json.loads(GOOD_PLAN.read_text())
    edit(doc)
    return json.dumps(doc, indent=4)


def _set(path: str, value):
    def edit(doc):
        *parents, last = path.split(".")
        node = doc
        for p in parents:
            node = node[int(p)] if p.isdigit() else node[p]
        if value is _DELETE:
            del node[last]
        else:
            node[int(last) if last.isdigit() else last] = value
    return edit


_DELETE = object()

PLAN_CASES = {
    "bad_json": ('{"fileType": "Plan", "version": 1,\n  "mission": [1, 2,,]}', "line 2", "not valid JSON"),
    "truncated": (GOOD_PLAN.read_text()[:500], "line", "not valid JSON"),
    "nan_token": (GOOD_PLAN.read_text().replace("null", "NaN", 1), None, "NaN is not valid JSON"),
    "not_an_object": ("[1, 2, 3]", None, "JSON object"),
    "wrong_file_type": (_plan(_set("fileType", "Mission")), "fileType", "expected \"Plan\""),
    "plan_version_2": (_plan(_set("version", 2)), "version", "version 2 is not supported"),
    "mission_version_3": (_plan(_set("mission.version", 3)), "mission.version", "mission version 3"),
    "no_mission": (_plan(_set("mission", _DELETE)), "mission", "missing key"),
    "no_ground_station": (_plan(_set("groundStation", _DELETE)), "groundStation", "missing key"),
    "no_geofence": (_plan(_set("geoFence", _DELETE)), "geoFence", "missing key"),
    "no_home": (_plan(_set("mission.plannedHomePosition", _DELETE)), "mission.plannedHomePosition", "missing"),
    "null_home": (_plan(_set("mission.plannedHomePosition", [47.3, None, 10])), "mission.plannedHomePosition",
                  "expected a number"),
    "home_latitude_91": (_plan(_set("mission.plannedHomePosition", [91, 8.5, 10])),
                         "mission.plannedHomePosition", "latitude 91"),
    "six_params": (_plan(_set("mission.items.1.params", [0, 0, 0, None, 47.39, 8.54])),
                   "mission.items[1].params", "expected 7 values, got 6"),
    "string_param": (_plan(_set("mission.items.2.params", [0, "fast", 0, None, 47.39, 8.54, 20])),
                     "mission.items[2].params[1]", "expected a number"),
    "latitude_91": (_plan(_set("mission.items.3.params", [0, 0, 0, None, 91.0, 8.54, 20])),
                    "mission.items[3].params", "latitude 91"),
    "longitude_200": (_plan(_set("mission.items.3.params", [0, 0, 0, None, 47.0, 200, 20])),
                      "mission.items[3].params", "longitude 200"),
    "no_command": (_plan(_set("mission.items.0.command", _DELETE)), "mission.items[0].command", "missing key"),
    "frame_300": (_plan(_set("mission.items.1.frame", 300)), "mission.items[1].frame", "outside [0, 255]"),
    "float_command": (_plan(_set("mission.items.1.command", 16.5)), "mission.items[1].command",
                      "expected an integer"),
    "autocontinue_int": (_plan(_set("mission.items.0.autoContinue", 1)), "mission.items[0].autoContinue",
                         "expected true or false"),
    "unknown_type": (_plan(_set("mission.items.0.type", "FancyItem")), "mission.items[0].type", "unknown item"),
    "complex_without_items": (_plan(_set("mission.items.0", {"type": "ComplexItem",
                                                            "complexItemType": "StructureScan"})),
                              "mission.items[0]", "no pre-generated"),
    "geofence_version_3": (_plan(_set("geoFence.version", 3)), "geoFence.version", "version 3"),
    "rally_version_7": (_plan(_set("rallyPoints.version", 7)), "rallyPoints.version", "version 7"),
    "fence_two_vertices": (_plan(_set("geoFence.polygons", [{"inclusion": True, "version": 1,
                                                            "polygon": [[47, 8], [47.1, 8]]}])),
                           "geoFence.polygons[0].polygon", "at least 3 vertices"),
    "fence_no_inclusion": (_plan(_set("geoFence.polygons", [{"version": 1,
                                                            "polygon": [[47, 8], [47.1, 8], [47, 8.1]]}])),
                           "geoFence.polygons[0].inclusion", "missing key"),
    "circle_inclusion_yes": (_plan(_set("geoFence.circles", [{"inclusion": "yes", "version": 1,
                                                             "circle": {"center": [47, 8], "radius": 10}}])),
                             "geoFence.circles[0].inclusion", "expected true or false"),
    "rally_two_values": (_plan(_set("rallyPoints.points", [[47.0, 8.0]])), "rallyPoints.points[0]",
                         "[lat, lon, alt]"),
    "jump_nowhere": (_plan(_set("mission.items.4", {"type": "SimpleItem", "command": 177, "frame": 2,
                                                   "autoContinue": True, "doJumpId": 5,
                                                   "params": [42, 1, 0, 0, 0, 0, 0]})),
                     "DO_JUMP", "could not find doJumpId 42"),
}

_wpl_lines = GOOD_WPL.read_text().splitlines()


def _wpl(line_no: int, new_line: str) -> str:
    lines = list(_wpl_lines)
    lines[line_no] = new_line
    return "\r\n".join(lines) + "\r\n"


WPL_CASES = {
    "wrong_header": ("QGC WPL 999\n" + "\n".join(_wpl_lines[1:]), "line 1", "expected the header"),
    "empty_file": ("", "line 1", "expected the header"),
    "eleven_columns": (_wpl(3, "\t".join(_wpl_lines[3].split("\t")[:11])), "line 4", "expected 12"),
    "thirteen_columns": (_wpl(2, _wpl_lines[2] + "\t0"), "line 3", "got 13"),
    "non_numeric_param": (_wpl(2, _wpl_lines[2].replace("0.000000", "zero", 1)), "line 3", "'zero' is not a number"),
    "non_numeric_command": (_wpl(4, "4\t0\t3\twaypoint" + _wpl_lines[4][len("4\t0\t3\t16"):]), "line 5",
                            "command 'waypoint' is not an integer"),
    "latitude_91": (_wpl(5, _wpl_lines[5].replace("47.659195", "91.000000")), "line 6", "latitude 91"),
    "home_latitude_minus_95": (_wpl(1, _wpl_lines[1].replace("47.660459", "-95.0")), "line 2", "latitude -95"),
    "current_2": (_wpl(2, "1\t2" + _wpl_lines[2][3:]), "line 3", "current 2 is outside"),
    "home_altitude_nan": (_wpl(1, _wpl_lines[1].replace("5.210000", "nan")), "line 2",
                          "home altitude nan: the home line needs numbers"),
    "waypoint_latitude_nan": (_wpl(3, _wpl_lines[3].replace("47.661030", "nan")), "line 4",
                              "latitude nan in a positional command (NAV_WAYPOINT)"),
    "longitude_181": (_wpl(4, _wpl_lines[4].replace("-122.101525", "181")), "line 5", "longitude 181.0 is outside"),
    # NAV_RETURN_TO_LAUNCH (20) keeps no position of its own, yet an infinite one is no place at all
    "rtl_infinite": (_wpl(5, "4\t0\t3\t20" + _wpl_lines[5][len("4\t0\t3\t16"):].replace("47.659195", "inf")),
                     "line 6", "infinite coordinate"),
}


@pytest.mark.parametrize("name", sorted(PLAN_CASES))
def test_malformed_plan(tmp_path, name):
    text, key, problem = PLAN_CASES[name]
    path = tmp_path / f"{name}.plan"
    path.write_text(text)
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    err = info.value
    assert isinstance(err, UserInputError)
    assert err.file == str(path)
    if key is not None:
        assert key in str(err)
    assert problem in str(err)
    assert "\n" not in str(err)


@pytest.mark.parametrize("name", sorted(WPL_CASES))
def test_malformed_wpl(tmp_path, name):
    text, key, problem = WPL_CASES[name]
    path = tmp_path / f"{name}.waypoints"
    path.write_text(text, newline="")
    with pytest.raises(MissionFileError) as info:
        read_mission(path)
    assert info.value.file == str(path)
    assert info.value.key == key
    assert problem in str(info.value)


def test_unreadable_files(tmp_path):
    with pytest.raises(MissionFileError, match="file not found"):
        read_mission(tmp_path / "missing.plan")
    (tmp_path / "dir.plan").mkdir()
    with pytest.raises(MissionFileError, match="is a directory"):
        read_mission(tmp_path / "dir.plan")
    (tmp_path / "latin1.waypoints").write_bytes("QGC WPL 110\n# caf\xe9\n".encode("latin-1"))
    with pytest.raises(MissionFileError, match="not UTF-8"):
        read_mission(tmp_path / "latin1.waypoints")
    (tmp_path / "m.kml").write_text("<kml/>")
    with pytest.raises(MissionFileError, match="unknown mission file extension"):
        read_mission(tmp_path / "m.kml")
    with pytest.raises(MissionFileError, match="output format only"):
        read_mission(tmp_path / "m.geojson")
    with pytest.raises(MissionFileError, match="unknown mission file extension"):
        write_mission(read_mission(GOOD_PLAN), tmp_path / "m.kml")


# ----------------------------------------------------------------------------------- missionplan convert


@pytest.mark.parametrize("name", ["bad_json", "latitude_91", "six_params"])
@pytest.mark.parametrize("out_suffix", [".waypoints", ".plan", ".geojson"])
def test_convert_refuses_a_bad_plan_and_writes_nothing(tmp_path, capsys, name, out_suffix):
    text, _, problem = PLAN_CASES[name]
    src = tmp_path / "in.plan"
    src.write_text(text)
    out = tmp_path / f"out{out_suffix}"
    assert main(["convert", str(src), str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(src) in err and problem in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == [src]  # no output, no temporary file left behind


@pytest.mark.parametrize("name", ["eleven_columns", "non_numeric_param", "latitude_91"])
def test_convert_refuses_a_bad_wpl(tmp_path, capsys, name):
    text, key, problem = WPL_CASES[name]
    src = tmp_path / "in.waypoints"
    src.write_text(text)
    assert main(["convert", str(src), str(tmp_path / "out.plan")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{src}: {key}: " in err and problem in err
    assert list(tmp_path.iterdir()) == [src]


def test_convert_does_not_touch_an_existing_output_on_failure(tmp_path, capsys):
    src = tmp_path / "in.plan"
    src.write_text(PLAN_CASES["latitude_91"][0])
    out = tmp_path / "out.waypoints"
    out.write_text("keep me\n")
    assert main(["convert", str(src), str(out)]) == 2
    assert out.read_text() == "keep me\n"


def test_convert_between_formats(tmp_path, capsys):
    wpl = tmp_path / "a.waypoints"
    plan = tmp_path / "b.plan"
    geo = tmp_path / "c.geojson"
    assert main(["convert", str(GOOD_PLAN), str(wpl)]) == 0
    assert main(["convert", str(wpl), str(plan)]) == 0
    assert main(["convert", str(plan), str(geo)]) == 0
    original = read_mission(GOOD_PLAN)
    assert read_mission(plan).items == original.items
    assert read_mission(plan).home == original.home
    assert json.loads(geo.read_text())["type"] == "FeatureCollection"
    assert main(["convert", str(geo), str(tmp_path / "d.plan")]) == 2
    assert "output format only" in capsys.readouterr().err

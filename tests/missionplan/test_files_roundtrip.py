"""Readers on every real fixture (checked against pymavlink and the raw JSON), writers against pymavlink,
and write -> read -> write round trips, also on random missions (hypothesis)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import mavwp

from missionplan import load_scenario
from missionplan.files import plan_text, read_mission, read_plan, read_wpl, write_mission, wpl_text
from missionplan.mission import POSITION_COMMANDS, FenceCircle, FencePolygon, MavCmd, MavFrame, Mission, MissionItem
from missionplan.missions import build_mission

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "fixtures"  # real files, see their ORIGIN.md
PLAN_FIXTURES = sorted((FIXTURES / "plans").glob("*.plan"))
WPL_FIXTURES = sorted(p for p in (FIXTURES / "waypoints").iterdir() if p.suffix in (".txt", ".waypoints"))
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def item_key(item: MissionItem) -> tuple:
    """Comparable form of an item (NaN == NaN)."""
    return (int(item.command), int(item.frame), bool(item.autocontinue)) + tuple(
        "nan" if math.isnan(p) else float(p) for p in item.params)


def pymavlink_items(path: Path) -> list:
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    return [loader.wp(i) for i in range(loader.count())]


def assert_matches_pymavlink(mission: Mission, path: Path) -> None:
    wps = pymavlink_items(path)
    assert len(wps) == len(mission.items) + 1
    home = wps[0]
    assert (home.x, home.y, home.z) == mission.home
    for item, wp in zip(mission.items, wps[1:]):
        assert (wp.command, wp.frame, bool(wp.autocontinue)) == (item.command, item.frame, item.autocontinue)
        for ours, theirs in zip(item.params, (wp.param1, wp.param2, wp.param3, wp.param4, wp.x, wp.y, wp.z)):
            assert same(ours, float(theirs))


def test_fixtures_are_there():
    assert len(PLAN_FIXTURES) == 4 and len(WPL_FIXTURES) == 3


@pytest.mark.parametrize("path", WPL_FIXTURES, ids=lambda p: p.name)
def test_wpl_fixture_agrees_with_pymavlink(path):
    mission = read_mission(path)
    assert_matches_pymavlink(mission, path)
    assert mission.items  # every fixture has items besides home


def test_crlf_fixture_is_read(tmp_path):
    crlf = FIXTURES / "waypoints" / "ArduPilot__Tools_autotest_ArduSub_Tests_DiveMission_sub_mission.txt"
    assert b"\r\n" in crlf.read_bytes()
    mission = read_wpl(crlf)
    assert [i.z for i in mission.items] == [-50.0, -50.0, -50.0, -25.0, -25.0]
    assert [i.command for i in mission.items] == [16, 16, 16, 18, 21]
    # The same file with LF, comments and blank lines reads the same.
    lines = crlf.read_text().splitlines()
    variant = tmp_path / "variant.waypoints"
    variant.write_text("\n".join([lines[0], "# a comment", ""] + lines[1:3] + ["", "   # indented"] + lines[3:]) + "\n")
    assert [item_key(i) for i in read_wpl(variant).items] == [item_key(i) for i in mission.items]
    assert read_wpl(variant).home == mission.home


def _raw_items(plan: dict) -> list[dict]:
    out = []
    for entry in plan["mission"]["items"]:
        if entry["type"] == "ComplexItem":
            out.extend(entry["TransectStyleComplexItem"]["Items"])
        else:
            out.append(entry)
    return out


@pytest.mark.parametrize("path", PLAN_FIXTURES, ids=lambda p: p.name)
def test_plan_fixture_agrees_with_its_json(path):
    raw = json.loads(path.read_text())
    mission = read_mission(path)
    assert mission.home == tuple(float(v) for v in raw["mission"]["plannedHomePosition"])
    assert mission.autopilot == raw["mission"]["firmwareType"]
    raw_items = _raw_items(raw)
    assert len(mission.items) == len(raw_items)
    for item, r in zip(mission.items, raw_items):
        params = r["params"] + r.get("coordinate", [])  # legacy items: coordinate holds params 5-7
        assert len(params) == 7
        expected = [math.nan if p is None else float(p) for p in params]
        assert all(same(a, b) for a, b in zip(item.params, expected))
        assert (item.command, item.frame, item.autocontinue) == (r["command"], r["frame"], r["autoContinue"])
    fence = raw["geoFence"]
    if fence.get("version") == 2:
        assert [(p.inclusion, [list(v) for v in p.vertices]) for p in mission.fence_polygons] == [
            (p["inclusion"], p["polygon"]) for p in fence["polygons"]]
    else:
        assert mission.fence_polygons == () and mission.fence_circles == ()  # V1 fences load as empty
    if raw["rallyPoints"]["version"] == 1:
        assert mission.rally_points == ()


def test_fixture_details():
    fence = read_plan(FIXTURES / "plans" / "QGC__custom_res_geofences_ce_geofence_home_base.plan")
    assert [p.inclusion for p in fence.fence_polygons] == [True, False]
    assert fence.items == ()
    sub = read_plan(FIXTURES / "plans" / "QGC__test_plans_ArduPilotSITL-ArduSub.plan")
    assert sub.vehicle_type == 12 and sub.autopilot == 3
    assert [i.z for i in sub.items if i.frame == 3] == [-5, -10, -20, 0]


# ----------------------------------------------------------------------------------- writers and round trips


@pytest.fixture(scope="module")
def built_missions():
    scenario = load_scenario(EXAMPLES / "irregular.toml")
    circ = load_scenario(EXAMPLES / "circular.toml")
    out = []
    rng = np.random.default_rng(7)
    for sc, name, n in ((scenario, "uuv1", 400), (circ, circ.vehicles[0].name, 250)):
        v = sc.vehicle(name)
        low, high = (5, 115) if sc is scenario else (-20, 20)
        path = np.vstack([v.start, rng.uniform(low, high, (n, 2))])
        kinds = ["start"] + ["detection" if i % 5 else "detour" for i in range(n)]
        out.append(build_mission(sc, v, path, kinds))
    return out


@pytest.mark.parametrize("which", [0, 1])
def test_written_wpl_loads_in_pymavlink_with_the_same_items(built_missions, tmp_path, which):
    mission = built_missions[which]
    path = tmp_path / "m.waypoints"
    write_mission(mission, path)
    assert len(mission.items) > 250
    assert_matches_pymavlink(mission, path)
    lines = path.read_text().split("\n")
    assert lines[0] == "QGC WPL 110" and lines[-1] == ""
    assert all(len(line.split("\t")) == 12 for line in lines[1:-1])
    # line 0 is home: current 1, frame 0 (absolute)
    assert lines[1].split("\t")[:4] == ["0", "1", "0", "16"]
    for line in lines[2:-1]:  # at least 8 decimals on lat/lon
        lat, lon = line.split("\t")[8:10]
        assert len(lat.split(".")[1]) >= 8 and len(lon.split(".")[1]) >= 8


@pytest.mark.parametrize("suffix", [".plan", ".waypoints", ".txt"])
def test_built_mission_round_trips(built_missions, tmp_path, suffix):
    for mission in built_missions:
        first = tmp_path / f"a{suffix}"
        second = tmp_path / f"b{suffix}"
        write_mission(mission, first)
        back = read_mission(first)
        write_mission(back, second)
        assert first.read_bytes() == second.read_bytes()
        assert [item_key(i) for i in back.items] == [item_key(i) for i in mission.items]
        assert back.home == mission.home
        if suffix == ".plan":
            assert back == Mission(**{**_fields(mission), "items": back.items})  # everything else is kept too


def _fields(mission: Mission) -> dict:
    return {name: getattr(mission, name) for name in mission.__dataclass_fields__}


def test_plan_is_written_as_qgc_writes_it(built_missions):
    mission = built_missions[0]
    text = plan_text(mission)
    data = json.loads(text)
    assert text == json.dumps(data, indent=4, sort_keys=True) + "\n"  # sorted keys, 4-space indent
    assert data["fileType"] == "Plan" and data["version"] == 1 and data["groundStation"] == "QGroundControl"
    m = data["mission"]
    assert m["version"] == 2 and m["firmwareType"] == 3 and m["vehicleType"] == 12
    assert m["plannedHomePosition"] == list(mission.home)
    assert m["globalPlanAltitudeMode"] == 1
    assert data["geoFence"]["version"] == 2 and data["rallyPoints"]["version"] == 2
    assert all(p["version"] == 1 for p in data["geoFence"]["polygons"])
    for n, (entry, item) in enumerate(zip(m["items"], mission.items), start=1):
        assert entry["doJumpId"] == n and entry["type"] == "SimpleItem" and len(entry["params"]) == 7
        positional = item.has_position
        assert ("Altitude" in entry) == positional
        if positional:
            assert entry["Altitude"] == item.z and entry["AltitudeMode"] == 1 and entry["AMSLAltAboveTerrain"] is None
            assert entry["params"][3] is None  # NaN yaw -> null
    assert "NaN" not in text


def test_do_jump_targets_are_resolved_by_doJumpId(tmp_path):
    raw = {
        "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
        "geoFence": {"circles": [], "polygons": [], "version": 2}, "rallyPoints": {"points": [], "version": 2},
        "mission": {"version": 2, "firmwareType": 3, "plannedHomePosition": [10, 20, 0], "items": [
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": 10,
             "params": [0, 0, 0, None, 10.1, 20.1, -5]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": 20,
             "params": [0, 0, 0, None, 10.2, 20.2, -5]},
            {"type": "SimpleItem", "command": 177, "frame": 2, "autoContinue": True, "doJumpId": 30,
             "params": [20, 3, 0, 0, 0, 0, 0]},
        ]},
    }
    path = tmp_path / "jump.plan"
    path.write_text(json.dumps(raw))
    mission = read_plan(path)
    assert mission.items[2].param1 == 2  # doJumpId 20 is the second item
    assert json.loads(plan_text(mission))["mission"]["items"][2]["params"][0] == 2


# ----------------------------------------------------------------------------------- hypothesis

_COMMANDS = [16, 17, 18, 19, 20, 21, 22, 93, 112, 115, 177, 178, 183, 195, 206]
_FRAMES = [0, 2, 3, 5, 6, 10, 11]
_param = st.one_of(st.just(math.nan), st.floats(-1e7, 1e7, allow_nan=False, width=64))


@st.composite
def missions(draw):
    n = draw(st.integers(0, 40))
    items = []
    for _ in range(n):
        command = draw(st.sampled_from(_COMMANDS))
        frame = draw(st.sampled_from(_FRAMES))
        p = [draw(_param) for _ in range(4)]
        # a positional command needs a real altitude (the readers refuse NaN there); others may carry NaN
        positional = command in POSITION_COMMANDS and frame != MavFrame.MISSION
        items.append(MissionItem(
            command=command, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
            x=draw(st.floats(-90, 90)), y=draw(st.floats(-180, 180)),
            z=draw(st.floats(-1e7, 1e7) if positional else _param),
            autocontinue=draw(st.booleans())))
    # a DO_JUMP names a real item number (1-based)
    items = [MissionItem(**{**{f: getattr(i, f) for f in i.__slots__},
                            "param1": float(draw(st.integers(1, n)))})
             if i.command == MavCmd.DO_JUMP else i for i in items]
    latlon = st.tuples(st.floats(-90, 90), st.floats(-180, 180))
    polygons = draw(st.lists(st.builds(FencePolygon, st.booleans(), st.lists(latlon, min_size=3, max_size=8)
                                       .map(tuple)), max_size=3))
    circles = draw(st.lists(st.builds(FenceCircle, st.booleans(), latlon, st.floats(0.5, 1e6)), max_size=2))
    rally = draw(st.lists(st.tuples(st.floats(-90, 90), st.floats(-180, 180), st.floats(-1e3, 1e3)), max_size=3))
    return Mission(
        items=tuple(items),
        home=(draw(st.floats(-90, 90)), draw(st.floats(-180, 180)), draw(st.floats(-500, 9000))),
        autopilot=draw(st.sampled_from([0, 3, 12])),
        vehicle_type=draw(st.sampled_from([0, 10, 11, 12])),
        cruise_speed_mps=draw(st.floats(0.1, 50)),
        hover_speed_mps=draw(st.floats(0.1, 50)),
        fence_polygons=tuple(polygons), fence_circles=tuple(circles), rally_points=tuple(rally),
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(missions())
def test_random_missions_round_trip_through_plan(tmp_path, mission):
    path = tmp_path / "r.plan"
    write_mission(mission, path)
    back = read_mission(path)
    assert [item_key(i) for i in back.items] == [item_key(i) for i in mission.items]
    assert back == Mission(**{**_fields(mission), "items": back.items})
    assert plan_text(back) == path.read_text()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(missions())
def test_random_missions_round_trip_through_wpl(tmp_path, mission):
    path = tmp_path / "r.waypoints"
    write_mission(mission, path)
    back = read_mission(path)
    assert [item_key(i) for i in back.items] == [item_key(i) for i in mission.items]
    assert back.home == mission.home
    assert wpl_text(back) == path.read_text()
    assert_matches_pymavlink(mission, path)

"""MAVSDK's own importers (mavsdk 4.x native, mission_raw) as an independent oracle for .plan and WPL files.

The importers need a connected vehicle (mavlink-missions.md §8); the vehicle here is a pymavlink
heartbeat sender on a loopback port chosen by the OS.  Its heartbeat's autopilot field decides whether
MAVSDK prepends plannedHomePosition as item 0 (ArduPilot) or not (PX4), so both flavours are checked.
"""

from __future__ import annotations

import copy
import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from missionplan import load_scenario  # noqa: E402
from missionplan.files import read_mission, read_plan, write_mission  # noqa: E402
from missionplan.mission import MavFrame, Mission  # noqa: E402
from missionplan.missions import build_mission  # noqa: E402

FIXTURES = Path("/work/shared/fixtures")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12


class HeartbeatVehicle:
    """A vehicle that only says HEARTBEAT (compid 1) on 127.0.0.1, on a port the OS picks."""

    def __init__(self, sysid: int, autopilot: int):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=sysid, source_component=1)
        self.port = self.conn.port.getsockname()[1]
        self.autopilot = autopilot
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        # udpin learns the ground station's address from its first packet; until then sends go nowhere.
        while not self._stop.is_set():
            self.conn.recv_match(blocking=True, timeout=0.1)
            self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_SUBMARINE, self.autopilot, 0, 0, 4)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()


def _importer(sysid: int, autopilot: int):
    vehicle = HeartbeatVehicle(sysid, autopilot)
    gcs = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    gcs.add_any_connection(f"udpout://127.0.0.1:{vehicle.port}")
    system = gcs.first_autopilot(10.0)
    if system is None:
        gcs.destroy()
        vehicle.close()
        pytest.fail("MAVSDK did not see the heartbeat vehicle within 10 s")
    return vehicle, gcs, MissionRaw(system)


@pytest.fixture(scope="module")
def importers():
    made = [_importer(41, MAV_AUTOPILOT_PX4), _importer(42, MAV_AUTOPILOT_ARDUPILOTMEGA)]
    yield {"px4": made[0][2], "ardupilot": made[1][2]}
    for vehicle, gcs, plugin in made:
        del plugin
        gcs.destroy()
        vehicle.close()


def f32(value: float) -> float:
    return float(np.float32(value))


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def wire_xy(value: float, frame: int) -> int:
    if frame == MavFrame.MISSION:
        return int(value)
    return int(round(value * 1e7))


def assert_item(theirs, command, frame, autocontinue, params, *, positions: bool = True) -> None:
    assert (theirs.command, theirs.frame, theirs.autocontinue) == (command, frame, int(autocontinue))
    for ours, got in zip(params[:4], (theirs.param1, theirs.param2, theirs.param3, theirs.param4)):
        assert same(f32(ours), got), (params, theirs)
    if positions:
        assert (theirs.x, theirs.y) == (wire_xy(params[4], frame), wire_xy(params[5], frame))
        assert same(f32(params[6]), theirs.z)


def assert_mission_items(imported, mission: Mission, *, with_home: bool, positions: bool = True) -> None:
    items = list(imported.mission_items)
    if with_home:
        home = items.pop(0)
        lat, lon, alt = mission.home
        assert home.command == 16 and (home.x, home.y) == (round(lat * 1e7), round(lon * 1e7))
        assert home.z == f32(alt)
    assert len(items) == len(mission.items)
    for theirs, item in zip(items, mission.items):
        assert_item(theirs, item.command, item.frame, item.autocontinue, item.params, positions=positions)


def assert_fence_and_rally(imported, mission: Mission) -> None:
    expected = []
    for poly in mission.fence_polygons:
        cmd = 5001 if poly.inclusion else 5002
        expected += [(cmd, len(poly.vertices), round(lat * 1e7), round(lon * 1e7)) for lat, lon in poly.vertices]
    for circle in mission.fence_circles:
        expected.append((5003 if circle.inclusion else 5004, f32(circle.radius_m),
                         round(circle.center[0] * 1e7), round(circle.center[1] * 1e7)))
    got = [(i.command, i.param1, i.x, i.y) for i in imported.geofence_items]
    assert got == expected
    assert all(i.mission_type == 1 for i in imported.geofence_items)
    rally = [(i.command, i.x, i.y, i.z, i.mission_type) for i in imported.rally_items]
    assert rally == [(5100, round(lat * 1e7), round(lon * 1e7), f32(alt), 2) for lat, lon, alt in mission.rally_points]


# ----------------------------------------------------------------------------------- fixtures


def _mavsdk_readable_copy(path: Path, tmp_path: Path) -> Path:
    """MAVSDK refuses geoFence/rallyPoints version 1, which QGC loads as empty: give it a v2 copy."""
    raw = json.loads(path.read_text())
    raw["geoFence"] = {"circles": [], "polygons": raw["geoFence"].get("polygons", []), "version": 2} \
        if raw["geoFence"].get("version") != 2 else raw["geoFence"]
    if raw["rallyPoints"].get("version") != 2:
        raw["rallyPoints"] = {"points": [], "version": 2}
    out = tmp_path / path.name
    out.write_text(json.dumps(raw))
    return out


@pytest.mark.parametrize("path", sorted((FIXTURES / "plans").glob("*.plan")), ids=lambda p: p.name)
def test_plan_fixtures_agree_with_mavsdk(importers, tmp_path, path):
    ours = read_mission(path)
    raw = json.loads(path.read_text())
    legacy = any("coordinate" in i for i in raw["mission"]["items"])
    v1 = raw["geoFence"].get("version") != 2 or raw["rallyPoints"].get("version") != 2
    target = path
    if v1:
        with pytest.raises(MissionRawError):  # stricter than QGC, as mavlink-missions.md §1.8 says
            importers["px4"].import_qgroundcontrol_mission(str(path))
        target = _mavsdk_readable_copy(path, tmp_path)
    imported = importers["px4"].import_qgroundcontrol_mission(str(target))
    # MAVSDK ignores the legacy `coordinate` key (its x/y/z come back 0/0/NaN), so only params 1-4 compare;
    # the positions of legacy items are checked against the raw JSON in test_files_roundtrip.
    assert_mission_items(imported, ours, with_home=False, positions=not legacy)
    if raw["geoFence"].get("version") == 2:
        assert_fence_and_rally(imported, ours)


def test_ardupilot_flavour_prepends_our_planned_home(importers):
    path = FIXTURES / "plans" / "QGC__test_plans_ArduPilotSITL-ArduSub.plan"
    ours = read_plan(path)
    imported = importers["ardupilot"].import_qgroundcontrol_mission(str(path))
    assert_mission_items(imported, ours, with_home=True)


def test_lf_wpl_fixture_agrees_with_mavsdk(importers):
    # MAVSDK's WPL importer rejects CRLF files ("Invalid autocontinue field: 1\r"), so only the LF fixture.
    path = FIXTURES / "waypoints" / "ArduPilot__Tools_autotest_ArduCopter_Tests_CopterMission_copter_mission_CHIAI.txt"
    ours = read_mission(path)
    imported = importers["px4"].import_mission_planner_mission(str(path))
    home = imported.mission_items[0]
    assert (home.x, home.y, home.z) == (round(ours.home[0] * 1e7), round(ours.home[1] * 1e7), f32(ours.home[2]))
    assert_mission_items(type("I", (), {"mission_items": imported.mission_items[1:]}), ours, with_home=False)


# ----------------------------------------------------------------------------------- our writers


@pytest.fixture(scope="module")
def built():
    out = {}
    rng = np.random.default_rng(11)
    for name, example, low, high in (("irregular", "irregular.toml", 5, 115), ("circular", "circular.toml", -20, 20)):
        sc = load_scenario(EXAMPLES / example)
        sc = sc if name == "irregular" else __import__("dataclasses").replace(sc, end_action="return")
        v = sc.vehicles[0]
        path = np.vstack([v.start, rng.uniform(low, high, (320, 2))])
        kinds = ["start"] + ["detection" if i % 4 else "detour" for i in range(320)]
        out[name] = build_mission(sc, v, path, kinds)
    return out


@pytest.mark.parametrize("name", ["irregular", "circular"])
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_written_plan_imports_in_mavsdk_with_the_same_items(importers, built, tmp_path, name, flavour):
    mission = built[name]
    path = tmp_path / f"{name}.plan"
    write_mission(mission, path)
    imported = importers[flavour].import_qgroundcontrol_mission(str(path))
    assert len(mission.items) > 300
    assert_mission_items(imported, mission, with_home=flavour == "ardupilot")
    assert_fence_and_rally(imported, mission)
    assert (len(mission.fence_circles), len(mission.fence_polygons)) == ((0, 4) if name == "irregular" else (1, 0))


@pytest.mark.parametrize("name", ["irregular", "circular"])
def test_written_wpl_imports_in_mavsdk_with_the_same_items(importers, built, tmp_path, name):
    mission = built[name]
    path = tmp_path / f"{name}.waypoints"
    write_mission(mission, path)
    imported = importers["px4"].import_mission_planner_mission(str(path))
    assert_mission_items(imported, mission, with_home=True)


def test_survey_complex_item_reads_as_mavsdk_reads_it(importers, tmp_path):
    base = json.loads((FIXTURES / "plans" / "QGC__test_plans_ArduPilotSITL-ArduSub.plan").read_text())
    simple = base["mission"]["items"]
    lat0, lon0 = -35.3632, 149.1652
    transect = []
    for k in range(12):  # 6 transects, two waypoints each, 20 m apart
        lat = lat0 + 0.0002 * (k // 2)
        lon = lon0 + (0.001 if (k // 2) % 2 == (k % 2) else 0.0)
        transect.append({"AMSLAltAboveTerrain": None, "Altitude": -8, "AltitudeMode": 1, "autoContinue": True,
                         "command": 16, "doJumpId": 3 + k, "frame": 3, "params": [0, 0, 0, None, lat, lon, -8],
                         "type": "SimpleItem"})
    survey = {
        "type": "ComplexItem", "complexItemType": "survey", "version": 5, "angle": 0, "entryLocation": 0,
        "flyAlternateTransects": False, "splitConcavePolygons": False,
        "polygon": [[lat0, lon0], [lat0 + 0.001, lon0], [lat0 + 0.001, lon0 + 0.001], [lat0, lon0 + 0.001]],
        "TransectStyleComplexItem": {
            "version": 2, "CameraShots": 0, "CameraTriggerInTurnAround": True, "HoverAndCapture": False,
            "Refly90Degrees": False, "TurnAroundDistance": 0,
            "CameraCalc": {"CameraName": "Manual (no camera specs)", "DistanceMode": 1, "DistanceToSurface": 8,
                           "AdjustedFootprintFrontal": 10, "AdjustedFootprintSide": 20, "version": 2},
            "VisualTransectPoints": [[t["params"][4], t["params"][5]] for t in transect],
            "Items": transect,
        },
    }
    doc = copy.deepcopy(base)
    last = copy.deepcopy(simple[-1])
    last["doJumpId"] = 15
    doc["mission"]["items"] = [simple[0], simple[3], survey, last]
    path = tmp_path / "survey.plan"
    path.write_text(json.dumps(doc, indent=4))
    ours = read_plan(path)
    assert len(ours.items) == 2 + 12 + 1
    imported = importers["px4"].import_qgroundcontrol_mission(str(path))
    assert_mission_items(imported, ours, with_home=False)

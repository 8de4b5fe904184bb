"""MAVSDK's own importers (mavsdk 4.x native, mission_raw) as an independent oracle for .plan and WPL files.

The importers need a connected vehicle (docs/firmware-notes.md §7); the vehicle here is a pymavlink
heartbeat sender on a loopback port chosen by the OS.  Its heartbeat's autopilot field decides whether
MAVSDK prepends plannedHomePosition as item 0 (ArduPilot) or not (PX4), so both flavours are checked.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw import MissionRawError  # noqa: E402

from missionplan import load_scenario  # noqa: E402
from missionplan.files import read_mission, read_plan, write_mission  # noqa: E402
from missionplan.missions import build_mission  # noqa: E402

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "fixtures"  # real files, see their ORIGIN.md
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
# The helpers live in mavsdk_oracle.py (shared with test_exported_files.py).
from mavsdk_oracle import (  # noqa: E402
    assert_fence_and_rally,
    assert_mission_items,
    f32,
)


@pytest.fixture(scope="module")
def importers(mavsdk_importers):
    return mavsdk_importers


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
        with pytest.raises(MissionRawError):  # stricter than QGC, as docs/firmware-notes.md §1 says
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

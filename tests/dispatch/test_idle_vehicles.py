"""A plan that leaves a vehicle idle (more vehicles of a class than points of its water): what
``missionplan plan`` writes for it, and ``dispatch upload`` / ``dispatch run`` skipping it.

The plan: the live tests' small scenario with 12-nmi discs and four "fine" vehicles for the
high-value water, which then holds fewer points than four, so the router must leave one of them
at home (checked from items.json, independently of the summary's word).
"""

from __future__ import annotations

import contextlib
import io
import json
import tomllib

import pytest

from dispatch import Fleet, VehicleLink, upload_fleet
from dispatch.live.engine import FleetOperation
from dispatch_helpers import holds_plan
from live_helpers import SMALL
from missionplan.cli import main as missionplan_main
from missionplan.files import read_mission
from missionplan.searchplan import load_search_plan
from sitl_mocks import MockFleet

FINE = ["uuv1", "uuv2", "uuv5", "uuv6"]
NOWHERE = 9  # links to the discard port and above: an idle vehicle's is never opened
TEXT = (SMALL.replace("FIRMWARE", "ardupilot").replace("detection_radius_nmi = 4.0", "detection_radius_nmi = 12.0")
        .replace("detection_radius_nmi = 6.0", "detection_radius_nmi = 12.0")
        .replace('count = 2\nnames = ["uuv1", "uuv2"]', f'count = 4\nnames = {json.dumps(FINE)}'))


@pytest.fixture(scope="module")
def idle_plan(tmp_path_factory):
    """(plan folder, the table ``missionplan plan`` printed)."""
    folder = tmp_path_factory.mktemp("idle")
    scenario = folder / "idle.toml"
    scenario.write_text(TEXT)
    out = folder / "plan"
    table = io.StringIO()
    with contextlib.redirect_stdout(table):
        assert missionplan_main(["plan", str(scenario), "-o", str(out), "--quiet"]) == 0
    return out, table.getvalue()


def test_the_plan_leaves_a_vehicle_idle_and_says_so_everywhere(idle_plan):
    out, table = idle_plan
    assert tomllib.loads(TEXT)["vehicle_classes"][0]["count"] == 4
    sp = load_search_plan(out)
    high = [i for i, vc in enumerate(sp.value_class) if vc == "high"]
    assert 0 < len(high) < len(FINE)  # fewer points than fine vehicles: one at least must stay home
    idle = [v.name for v in sp.vehicles if not v.points]
    assert idle and set(idle) <= set(FINE)
    summary = json.loads((out / "summary.json").read_text())
    by_name = {v["name"]: v for v in summary["vehicles"]}
    for name, v in by_name.items():
        assert v["idle"] == (name in idle)
        if name in idle:
            assert v["note"] == "idle: no points assigned" and v["files"] == {}
            assert v["detection_points"] == 0 and v["path_nmi"] == 0 and v["mission_time_h"] == 0
            assert not (out / f"{name}.plan").exists() and not (out / f"{name}.waypoints").exists()
            line = next(t for t in table.splitlines() if t.startswith(name + " "))
            assert line.endswith("idle: no points assigned")
        else:  # its files hold a mission through its points
            assert read_mission(out / v["files"]["plan"]).items
    # every point is searched by a vehicle that has a mission
    assert sorted(p for v in sp.vehicles for p in v.points) == list(range(sp.n_points))
    raw = json.loads((out / "items.json").read_text())
    assert all(v.get("idle", False) == (v["name"] in idle) for v in raw["vehicles"])
    geo = json.loads((out / "plan.geojson").read_text())
    routes = {f["properties"]["vehicle"] for f in geo["features"] if f["properties"]["kind"] == "route"}
    assert routes == set(by_name) - set(idle)
    assert {f["properties"]["vehicle"] for f in geo["features"] if f["properties"].get("idle")} == set(idle)
    assert (out / "plan.png").stat().st_size > 0 and (out / "plan.html").stat().st_size > 0


def _idle_names(out):
    return [v["name"] for v in json.loads((out / "summary.json").read_text())["vehicles"] if v["idle"]]


def test_upload_skips_the_idle_vehicle_with_a_note(idle_plan, capsys):
    out, _table = idle_plan
    idle = _idle_names(out)
    busy = [v["name"] for v in json.loads((out / "summary.json").read_text())["vehicles"] if not v["idle"]]
    with MockFleet(n=len(busy), seed=5) as mocks:
        # the idle vehicle's link leads nowhere: touching it would fail the upload
        links = [VehicleLink(n, m.connection, m.system_id) for n, m in zip(busy, mocks.vehicles)]
        links += [VehicleLink(n, f"udpout:127.0.0.1:{NOWHERE + k}", 90 + k) for k, n in enumerate(idle)]
        fleet = Fleet(tuple(links))
        report = upload_fleet(out, fleet, adaptive=True, timeout=0.5, heartbeat_timeout=3.0)
        assert report.ok, [v.line() for v in report.failed()]
        assert sorted(v.name for v in report.vehicles) == sorted(busy)
        assert all(any(n in note and "idle" in note for note in report.notes) for n in idle)
        for name, mock in zip(busy, mocks.vehicles):
            assert holds_plan(mock, read_mission(out / f"{name}.plan"))
    # the same through the command line: a note, exit 0
    fleet_toml = out.parent / "fleet.toml"
    with MockFleet(n=len(busy), seed=6) as mocks:
        rows = [(n, m.connection, m.system_id) for n, m in zip(busy, mocks.vehicles)]
        rows += [(n, f"udpout:127.0.0.1:{NOWHERE + k}", 90 + k) for k, n in enumerate(idle)]
        fleet_toml.write_text("".join(f'[vehicles.{n}]\nconnection = "{c}"\nsystem_id = {s}\n' for n, c, s in rows))
        from dispatch.cli import main as dispatch_main

        assert dispatch_main(["upload", str(out), "--fleet", str(fleet_toml), "--adaptive", "--timeout", "0.5",
                              "--quiet"]) == 0
    err = capsys.readouterr().err
    assert all(f"dispatch: note: {n} is idle in the plan" in err for n in idle)


def test_run_leaves_the_idle_vehicle_out_with_a_note_without_stand_ins(idle_plan):
    out, _table = idle_plan
    idle = _idle_names(out)
    names = [v["name"] for v in json.loads((out / "summary.json").read_text())["vehicles"]]
    fleet = Fleet(tuple(VehicleLink(n, f"udpout:127.0.0.1:{NOWHERE + k}", k + 1) for k, n in enumerate(names)))
    op = FleetOperation(out, fleet, stand_ins=False)  # not opened: nothing is sent
    assert sorted(v.name for v in op.fleet.vehicles) == sorted(set(names) - set(idle))
    assert sorted(op.missions) == sorted(set(names) - set(idle))
    assert all(any(n in note for note in op.notes) for n in idle)
    # by default it is followed as a stand-in (test_stand_ins.py), holding no mission of the plan's
    op = FleetOperation(out, fleet)
    assert sorted(v.name for v in op.fleet.vehicles) == sorted(names)
    assert sorted(op.missions) == sorted(set(names) - set(idle)) and sorted(op.standby) == sorted(idle)
    assert all(not op.standby[n].items for n in idle)
    assert all(any(n in note and "stands by" in note for note in op.notes) for n in idle)

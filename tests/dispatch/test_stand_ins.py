"""``dispatch run`` calling a vehicle the plan left idle in as a stand-in when a working one is lost.

The plan is test_idle_vehicles.py's: four "fine" vehicles for three points of high-value water, so
the router leaves one of them idle (read from items.json here, not from the summary).  The idle
vehicle's mock is fielded near the point of the fine vehicle that is then lost, so that taking
that point over is plainly its job.  Every verdict comes from the mocks' own stores and records
(what each holds, where each reached an item) and the plan's files, not from what dispatch says.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from dispatch import Fleet, VehicleLink
from dispatch.live import FleetOperation
from dispatch.live.events import ReplanStarted, StatusChanged, UploadStarted
from live_helpers import FAST, LINK, flying_fleet, mission_points, quick_policy, read_flights, visits
from missionplan.cli import main as missionplan_main
from missionplan.searchplan import load_search_plan
from sitl_mocks.schedule import FlightEvent
from test_idle_vehicles import NOWHERE, TEXT

LIMIT_S = 60.0  # a run that has not finished by then has failed
SCALE = 20_000.0  # simulated seconds per wall second: the 16-hour missions in about 3 s


def _plan(tmp_path_factory, firmware: str):
    folder = tmp_path_factory.mktemp(f"standin-{firmware}")
    (folder / "idle.toml").write_text(TEXT.replace('firmware = "ardupilot"', f'firmware = "{firmware}"'))
    with contextlib.redirect_stdout(io.StringIO()):
        assert missionplan_main(["plan", str(folder / "idle.toml"), "-o", str(folder / "plan"), "--quiet"]) == 0
    plan_dir = folder / "plan"
    sp = load_search_plan(plan_dir)
    raw = json.loads((plan_dir / "items.json").read_text())
    idle = [v["name"] for v in raw["vehicles"] if not any(p is not None for p in v.get("item_points", []))]
    assert idle == [v.name for v in sp.vehicles if v.idle] and len(idle) == 1
    assert {c.firmware for c in sp.classes} == {firmware}
    return plan_dir, sp, idle[0]


@pytest.fixture(scope="module")
def idle_plan(tmp_path_factory):
    return _plan(tmp_path_factory, "ardupilot")


@pytest.fixture(scope="module", params=["ardupilot", "px4"])
def any_plan(request, tmp_path_factory):
    """The plan for ArduSub (home at seq 0) and for PX4 (no home item: the mission starts at seq 0)."""
    return request.param, _plan(tmp_path_factory, request.param)


def _setup(sp, idle):
    """(the fine vehicle to lose, its one point, the mock options that put the idle one 1 nmi from that point)."""
    fine = [v for v in sp.vehicles if v.vehicle_class.name == sp.vehicle(idle).vehicle_class.name and not v.idle]
    victim = fine[0]
    point = victim.points[0]
    x, y = sp.points[point]
    toward = np.asarray(victim.start) - (x, y)
    spot = np.array([x, y]) + toward / np.linalg.norm(toward) * 1.0  # 1 nmi short of it, on its way out
    lat, lon = sp.frame.to_latlon(float(spot[0]), float(spot[1]))
    sysid = {v.name: i + 1 for i, v in enumerate(sp.vehicles)}
    return victim.name, point, sysid, {sysid[idle]: {"home": (float(lat), float(lon), 0.0)}}, spot


def _fleet(sp, mocks, links=None):
    links = links or {}
    return Fleet(tuple(VehicleLink(v.name, links.get(v.name, m.connection), m.system_id)
                       for v, m in zip(sp.vehicles, mocks)))


def _held_points(sp, mock):
    return mission_points(sp.points, [(i["seq"], i["command"], i["x"], i["y"]) for i in mock.mission_items()],
                          sp.frame)


def _run(plan_dir, fleet, tmp_path, **kw):
    op = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, arm=True, log=tmp_path / "run.jsonl",
                        max_seconds=LIMIT_S, **LINK, **kw)
    events = list(op)
    return op, events


def test_the_idle_vehicle_stands_in_for_a_lost_one(any_plan, tmp_path):
    firmware, (plan_dir, sp, idle) = any_plan
    home = 1 if firmware == "ardupilot" else 0  # ArduPilot's home at seq 0
    victim, point, sysid, per_vehicle, spot = _setup(sp, idle)
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", sysid[victim], 1 * 3600)]  # an hour out, some 15 nmi short of its point
    with flying_fleet(plan_dir, rec, schedule=lose, scale=SCALE, per_vehicle=per_vehicle,
                      flavour=firmware) as (mocks, _):
        op, events = _run(plan_dir, _fleet(sp, mocks), tmp_path)
        by_name = {v.name: m for v, m in zip(sp.vehicles, mocks)}
        held = {name: _held_points(sp, m) for name, m in by_name.items()}
        received = by_name[idle].stats["items_received"]
    assert op.ended.complete, op.ended.reason
    lost = [e.vehicle for e in events if isinstance(e, StatusChanged) and e.status == "lost"]
    assert lost == [victim]
    # nothing went to the idle vehicle before the loss: its first upload belongs to a re-plan
    first = next(e for e in events if isinstance(e, UploadStarted) and e.vehicle == idle)
    assert first.replan is not None and first.version == 1
    assert [e for e in events if isinstance(e, ReplanStarted)][0].stand_ins == (idle,)
    # the stand-in's mock accepted a mission (its own store), begun where it was fielded, not at the plan's
    # start.  The first one it accepted: under load a later re-plan (points searched while one was being
    # sent) may hand it a shorter one, so its final holdings need not name the point any more.
    assert received > 0
    flights = read_flights(rec, sp.frame)
    _, sent = flights[sysid[idle]].missions[0]
    assert len(sent) > 2
    seen = visits(sp.points, flights)
    reached_by_victim = {p for p, who in seen.items() if sysid[victim] in who}
    left = set(sp.vehicle(victim).points) - reached_by_victim
    assert left == {point}
    assert point in mission_points(sp.points, sent, sp.frame)  # plainly its job: 1 nmi away
    positions = [(x / 1e7, y / 1e7) for seq, command, x, y in sent if command == 16]
    first_xy = sp.frame.lonlat_to_xy_array(np.array([[positions[0][1], positions[0][0]]]))[0]
    assert math.dist(first_xy, spot) < 0.05
    # every point was reached, the stand-in's by the stand-in's mock
    assert set(seen) == set(range(sp.n_points))
    assert sysid[idle] in seen[point]
    # the report says who was called in, with the items its mock now holds (ArduPilot: home at seq 0)
    report = op.report().to_dict()
    entry, = report["stand_ins"]
    assert entry["vehicle"] == idle and entry["called_in_by_replan"] == first.replan
    assert entry["items"] == sum(1 for seq, *_ in sent if seq >= home)
    assert entry["points"] == len(mission_points(sp.points, sent, sp.frame))
    assert entry["status"] == "complete"
    assert any(f"{idle} (idle in the plan): called in as a stand-in" in line for line in op.report().lines())


def test_no_stand_ins_leaves_the_idle_vehicle_alone(idle_plan, tmp_path):
    plan_dir, sp, idle = idle_plan
    victim, point, sysid, per_vehicle, _ = _setup(sp, idle)
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", sysid[victim], 1 * 3600)]
    with flying_fleet(plan_dir, rec, schedule=lose, scale=SCALE, per_vehicle=per_vehicle) as (mocks, _):
        op, events = _run(plan_dir, _fleet(sp, mocks), tmp_path, stand_ins=False)
        mock = mocks[sysid[idle] - 1]
        received, holds = mock.stats["items_received"], mock.mission_items()
        held = {v.name: _held_points(sp, m) for v, m in zip(sp.vehicles, mocks)}
    assert op.ended.complete, op.ended.reason
    assert received == 0 and len(holds) <= 1  # nothing sent (ArduPilot keeps only its home)
    assert idle not in op.ledger.books and all(getattr(e, "vehicle", "") != idle for e in events)
    # the survivors took the lost vehicle's point
    assert point in set().union(*(held[v.name] for v in sp.vehicles if v.name not in (victim, idle)))


def test_an_unreachable_idle_vehicle_is_reported_not_an_error(idle_plan, tmp_path, capsys):
    plan_dir, sp, idle = idle_plan
    victim, point, sysid, _, _ = _setup(sp, idle)
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", sysid[victim], 1 * 3600)]
    with flying_fleet(plan_dir, rec, schedule=lose, scale=SCALE) as (mocks, _):
        # its link leads nowhere: nothing answers there
        fleet = _fleet(sp, mocks, {idle: f"udpout:127.0.0.1:{NOWHERE}"})
        op, events = _run(plan_dir, fleet, tmp_path)
    assert op.ended.complete, op.ended.reason
    assert [e.vehicle for e in events if isinstance(e, StatusChanged) and e.status == "lost"] == [victim]
    assert not any(isinstance(e, UploadStarted) and e.vehicle == idle for e in events)
    assert all(idle not in e.stand_ins for e in events if isinstance(e, ReplanStarted))
    entry, = op.report().to_dict()["stand_ins"]
    assert entry["called_in_by_replan"] is None and entry["status"] == "idle"
    assert entry["reason"].startswith("unreachable: not heard for 1 s")


@pytest.mark.parametrize("flag", [[], ["--no-stand-ins"]])
def test_dispatch_run_on_the_command_line_with_and_without_stand_ins(idle_plan, tmp_path, capsys, flag):
    from dispatch.cli import main
    from dispatch.demo import fleet_toml

    plan_dir, sp, idle = idle_plan
    victim, point, sysid, per_vehicle, _ = _setup(sp, idle)
    lose = [FlightEvent("lose", sysid[victim], 1 * 3600)]
    with flying_fleet(plan_dir, tmp_path / "record", schedule=lose, scale=SCALE, per_vehicle=per_vehicle) as (mocks, _):
        fleet_file = tmp_path / "fleet.toml"
        fleet_file.write_text(fleet_toml(_fleet(sp, mocks)) + "\n[operations]\nsilence_s = 1.0\nstall_s = 1.0\n"
                              "mode_s = 0.8\n")
        code = main(["run", str(plan_dir), "--fleet", str(fleet_file), "--arm", "--report", str(tmp_path / "r.json"),
                     "--max-time", "60", "--timeout", "0.3", "--adaptive", "--quiet", *flag])
        received = mocks[sysid[idle] - 1].stats["items_received"]
    out = capsys.readouterr()
    assert code == 0, out.err
    report = json.loads((tmp_path / "r.json").read_text())
    if flag:
        assert received == 0 and report["stand_ins"] == [] and idle not in {v["name"] for v in report["vehicles"]}
        assert f"dispatch: note: {idle} is idle in the plan (no points assigned): nothing to upload" in out.err
    else:
        entry, = report["stand_ins"]
        assert received > 0 and entry["vehicle"] == idle and entry["called_in_by_replan"] == 1
        assert f"{idle} (idle in the plan): called in as a stand-in by re-plan 1" in out.out
        assert f"dispatch: note: {idle} is idle in the plan (no points assigned): nothing is uploaded to it" in out.err


def test_a_resumed_run_finds_the_stand_in_holding_its_mission(idle_plan, tmp_path):
    """The ground station stops once the stand-in holds its mission; the one that resumes from the
    log reads it back, sends it nothing again and follows it to the end."""
    plan_dir, sp, idle = idle_plan
    victim, point, sysid, per_vehicle, _ = _setup(sp, idle)
    log = tmp_path / "run.jsonl"
    lose = [FlightEvent("lose", sysid[victim], 1 * 3600)]
    with flying_fleet(plan_dir, tmp_path / "record", schedule=lose, scale=SCALE,
                      per_vehicle=per_vehicle) as (mocks, _):
        fleet = _fleet(sp, mocks)
        first = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, arm=True, log=log,
                               max_seconds=LIMIT_S, **LINK)
        for e in first:
            if e.kind == "upload_finished" and e.vehicle == idle and e.ok:
                first.stop("ground station restarted")
        assert not first.ended.complete, first.ended.reason
        mock = mocks[sysid[idle] - 1]
        second = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, arm=True, resume=log,
                                max_seconds=LIMIT_S, **LINK)
        events = list(second)
        held = _held_points(sp, mock)
    assert second.ended.complete, second.ended.reason
    assert events[0].kind == "run_started" and events[0].resumed
    # its mission is read back, not sent again (a later re-plan may send it a new version)
    assert not any(isinstance(e, UploadStarted) and e.vehicle == idle and e.version == 1 for e in events)
    assert point in held and second.ledger.called_in(idle) is not None
    assert second.ledger.searched[point] == idle


def test_an_idle_vehicle_heard_after_the_replan_brings_on_another(tmp_path_factory, tmp_path):
    """Every working fine vehicle is lost at once while the idle one is off the air, and the wide
    ones may not stand in here: the fine water is left to nobody.  When the idle one is heard
    again, a re-plan calls it in and the search is completed."""
    import threading

    folder = tmp_path_factory.mktemp("standin-late")
    (folder / "idle.toml").write_text(TEXT.replace('stands_in_for = ["fine"]\n', ""))
    with contextlib.redirect_stdout(io.StringIO()):
        assert missionplan_main(["plan", str(folder / "idle.toml"), "-o", str(folder / "plan"), "--quiet"]) == 0
    plan_dir = folder / "plan"
    sp = load_search_plan(plan_dir)
    idle, = [v.name for v in sp.vehicles if v.idle]
    sysid = {v.name: i + 1 for i, v in enumerate(sp.vehicles)}
    fine = [v.name for v in sp.vehicles if v.vehicle_class.name == "fine" and not v.idle]
    lose = [FlightEvent("lose", sysid[n], 1 * 3600) for n in fine]
    with flying_fleet(plan_dir, tmp_path / "record", schedule=lose, scale=SCALE / 2) as (mocks, _):
        mock = mocks[sysid[idle] - 1]
        mock.flight_event("lose")  # off the air from the start
        op = FleetOperation(plan_dir, _fleet(sp, mocks), settings=FAST, policy=quick_policy, arm=True,
                            max_seconds=LIMIT_S, **LINK)
        events = []
        for e in op:
            events.append(e)
            if isinstance(e, ReplanStarted) and e.replan == 1:
                assert e.stand_ins == ()
                threading.Timer(0.5, mock.flight_event, ("return",)).start()
        received = mock.stats["items_received"]
    assert op.ended.complete, op.ended.reason
    assert sorted(e.vehicle for e in events if isinstance(e, StatusChanged) and e.status == "lost") == sorted(fine)
    high = {p for p in range(sp.n_points) if sp.value_class[p] == "high"}
    later = [e for e in events if isinstance(e, ReplanStarted) and idle in e.stand_ins]
    assert later and "is heard" in later[0].reason
    # from the mocks' records: every point reached, the fine ones the lost vehicles left by the stand-in
    seen = visits(sp.points, read_flights(tmp_path / "record", sp.frame))
    assert received > 0 and set(seen) == set(range(sp.n_points))
    left = [p for p in high if not set(seen[p]) & {sysid[n] for n in fine}]
    assert left and all(sysid[idle] in seen[p] for p in left)

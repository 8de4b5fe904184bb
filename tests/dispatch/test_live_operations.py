"""dispatch.live against flying mock fleets at 30 000 times real time.

Every verdict comes from what the mocks recorded (sitl_mocks --record), not from what the ground
station believes: the positions where each vehicle reached an item and the missions it accepted.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from dispatch.live import FleetOperation, read_log
from dispatch.live.events import ReplanFinished, ReplanStarted, StatusChanged, UploadStarted
from missionplan.searchplan import load_search_plan
from sitl_mocks.schedule import FlightEvent

from live_helpers import (FAST, LINK, SCALE, flying_fleet, mission_points, plan_small, quick_policy, read_flights,
                           small_scenario, visits, water_covered)

LIMIT_S = 60.0  # a run that has not finished by then has failed


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    plan_dir = plan_small(tmp_path_factory.mktemp("live"))
    return plan_dir, load_search_plan(plan_dir), small_scenario()


def operate(plan_dir, fleet, tmp_path, **kw):
    op = FleetOperation(plan_dir, fleet, settings=kw.pop("settings", FAST), policy=kw.pop("policy", quick_policy),
                        arm=kw.pop("arm", True), log=kw.pop("log", tmp_path / "run.jsonl"), max_seconds=LIMIT_S,
                        **LINK, **kw)
    events = list(op)
    return op, events


def judge(planned, record_dir):
    plan_dir, sp, scenario = planned
    flights = read_flights(record_dir, sp.frame)
    seen = visits(sp.points, flights)
    return flights, seen, water_covered(scenario, flights)


def test_one_vehicle_lost_mid_mission_the_others_finish_its_search(planned, tmp_path):
    plan_dir, sp, _ = planned
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", 2, 6 * 3600)]  # uuv2, six hours into its 15-hour mission
    with flying_fleet(plan_dir, rec, schedule=lose) as (mocks, fleet):
        op, events = operate(plan_dir, fleet, tmp_path)
        held = {m.system_id: m.mission_items() for m in mocks}
    assert op.ended.complete, op.ended.reason
    lost = [e for e in events if isinstance(e, StatusChanged) and e.status == "lost"]
    assert [e.vehicle for e in lost] == ["uuv2"] and "silent" in lost[0].reason
    flights, seen, covered = judge(planned, rec)
    # independent of dispatch: uuv2's points (from the plan's own file) it did not reach ...
    uuv2_points = set(sp.vehicle("uuv2").points)
    reached_by_2 = {p for p, who in seen.items() if 2 in who}
    left_by_2 = uuv2_points - reached_by_2
    assert left_by_2 and reached_by_2  # it was lost mid-mission
    # ... are all in the missions the survivors hold now (uuv1 is the only other "fine" vehicle)
    survivors = set().union(*(mission_points(sp.points, [(i["seq"], i["command"], i["x"], i["y"])
                                                         for i in held[s]], sp.frame) for s in (1, 3, 4)))
    assert left_by_2 <= survivors
    assert left_by_2 <= mission_points(sp.points, [(i["seq"], i["command"], i["x"], i["y"]) for i in held[1]],
                                       sp.frame)
    # every point reached once, by someone; the whole water covered by what was flown
    assert set(seen) == set(range(sp.n_points))
    assert all(len(who) == 1 for who in seen.values()), {p: w for p, w in seen.items() if len(w) > 1}
    assert covered == 1.0
    # the log holds the re-plan, and it gave uuv2's points to uuv1
    log = read_log(tmp_path / "run.jsonl")
    replans = [e for e in log if isinstance(e, ReplanFinished) and e.ok]
    assert replans and left_by_2 <= set(dict(replans[0].routes)["uuv1"])


def test_two_vehicles_lost_at_once(planned, tmp_path):
    plan_dir, sp, _ = planned
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", 1, 5 * 3600), FlightEvent("lose", 3, 5 * 3600)]  # one of each class
    with flying_fleet(plan_dir, rec, schedule=lose) as (mocks, fleet):
        op, events = operate(plan_dir, fleet, tmp_path)
    assert op.ended.complete, op.ended.reason
    assert sorted(e.vehicle for e in events if isinstance(e, StatusChanged) and e.status == "lost") == ["uuv1", "uuv3"]
    flights, seen, covered = judge(planned, rec)
    assert set(seen) == set(range(sp.n_points)) and covered == 1.0
    assert all(len(who) == 1 for who in seen.values())
    # each class's water went to the survivor of that class
    fine = {p for p in range(sp.n_points) if sp.value_class[p] == "high"}
    late = {p for p, who in seen.items() if who[0] in (2, 4)}
    assert all(seen[p][0] in (1, 2) for p in fine), "a wide vehicle searched fine water while uuv2 was left"
    assert late - set(sp.vehicle("uuv2").points) - set(sp.vehicle("uuv4").points)  # they took over points


def test_a_survivor_lost_during_the_replan_upload(planned, tmp_path):
    """uuv1 is lost; while its points are being sent to uuv2 (the other fine vehicle), uuv2 goes
    silent too: the wide vehicles, which may stand in for fine ones, take the fine water."""
    plan_dir, sp, _ = planned
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", 1, 4 * 3600)]
    with flying_fleet(plan_dir, rec, schedule=lose) as (mocks, fleet):
        op = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, arm=True, log=tmp_path / "run.jsonl",
                            max_seconds=LIMIT_S, **LINK)
        events, armed = [], []
        for e in op:
            events.append(e)
            if isinstance(e, UploadStarted) and e.vehicle == "uuv2" and e.replan == 1 and not armed:
                armed.append(e)
                mock, before = mocks[1], mocks[1].stats["items_received"]

                def lose_mid_upload():  # a few items in, it goes off the air
                    deadline = time.monotonic() + 5.0
                    while mock.stats["items_received"] < before + 3 and time.monotonic() < deadline:
                        time.sleep(0.002)
                    mock.flight_event("lose")

                threading.Thread(target=lose_mid_upload, daemon=True).start()
    assert armed, "no re-plan upload to uuv2"
    assert op.ended.complete, op.ended.reason
    lost = [e.vehicle for e in events if isinstance(e, StatusChanged) and e.status == "lost"]
    assert lost == ["uuv1", "uuv2"]
    assert sum(1 for e in events if isinstance(e, ReplanFinished) and e.ok) >= 2
    flights, seen, covered = judge(planned, rec)
    assert set(seen) == set(range(sp.n_points)) and covered == 1.0
    assert all(len(who) == 1 for who in seen.values())
    assert any(who[0] in (3, 4) for p, who in seen.items() if sp.value_class[p] == "high")  # stand-ins at work


def test_a_lost_vehicle_comes_back_and_gets_a_share(planned, tmp_path):
    plan_dir, sp, _ = planned
    rec = tmp_path / "record"
    scale = SCALE / 3  # slower: it must be found lost, and come back with work still left to share
    away = (FAST.silence_s + 0.6) * scale
    schedule = [FlightEvent("lose", 4, 3 * 3600), FlightEvent("return", 4, 3 * 3600 + away)]
    with flying_fleet(plan_dir, rec, schedule=schedule, scale=scale) as (mocks, fleet):
        op, events = operate(plan_dir, fleet, tmp_path)
    assert op.ended.complete, op.ended.reason
    statuses = [(e.vehicle, e.status) for e in events if isinstance(e, StatusChanged) and e.vehicle == "uuv4"]
    assert ("uuv4", "lost") in statuses and ("uuv4", "back") in statuses
    assert statuses.index(("uuv4", "back")) > statuses.index(("uuv4", "lost"))
    welcome = next(e.replan for e in events if isinstance(e, ReplanStarted) and e.reason == "uuv4 is back")
    share = next(dict(e.routes)["uuv4"] for e in events if isinstance(e, ReplanFinished) and e.replan == welcome)
    assert share  # a share of what was left (its own remaining route, or a new one then uploaded)
    flights, seen, covered = judge(planned, rec)
    back_at = next(t for t, what in flights[4].events if what == "back")
    after = [xy for t, _, xy in flights[4].reached if t > back_at]
    assert after, "uuv4 searched nothing after it came back"
    assert set(seen) == set(range(sp.n_points)) and covered == 1.0
    # back on the air, it goes on to the point it was heading for before anyone hears it: that
    # point may have been searched meanwhile; no other point is searched twice
    first = int(np.argmin(np.hypot(*(sp.points - after[0]).T)))
    twice = {p: who for p, who in seen.items() if len(who) > 1}
    assert all(p == first and who == [who[0], 4] for p, who in twice.items()), twice


def test_the_ground_station_restarts_and_resumes(planned, tmp_path):
    """The first ground station stops mid-run (a crash: the vehicles fly on); uuv3 is lost while
    nobody listens; a second one resumes from the log and the vehicles' state."""
    plan_dir, sp, _ = planned
    rec = tmp_path / "record"
    log = tmp_path / "run.jsonl"
    with flying_fleet(plan_dir, rec, schedule=[FlightEvent("lose", 3, 9 * 3600)]) as (mocks, fleet):
        first = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, arm=True, log=log,
                               max_seconds=LIMIT_S, **LINK)
        reached = 0
        for e in first:
            reached += e.kind == "reached"
            if reached >= 12:
                first.stop("ground station restarted")
        assert not first.ended.complete
        time.sleep(8 * 3600 / SCALE)  # 8 mission hours without a ground station
        second = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, resume=log, max_seconds=LIMIT_S,
                                **LINK)
        events = list(second)
    assert second.ended.complete, second.ended.reason
    assert events[0].kind == "run_started" and events[0].resumed
    assert not any(isinstance(e, UploadStarted) and e.replan is None for e in events)  # nothing re-sent
    assert any(isinstance(e, StatusChanged) and e.vehicle == "uuv3" and e.status == "lost" for e in events)
    flights, seen, covered = judge(planned, rec)
    assert set(seen) == set(range(sp.n_points)) and covered == 1.0
    # what uuv3 searched after the first ground station stopped, nobody could hear: those points
    # are searched again; no other point twice
    twice = {p: who for p, who in seen.items() if len(who) > 1}
    assert all(who[0] == 3 and 3 not in who[1:] and len(who) == 2 for who in twice.values()), twice
    # the resumed ledger counts what the others searched while it was down (heard from their MISSION_CURRENT)
    assert len(second.ledger.searched) == sp.n_points
    assert any(e.kind == "reached" and e.inferred for e in events)


def test_px4_fleet_loses_one(tmp_path_factory, tmp_path):
    folder = tmp_path_factory.mktemp("live-px4")
    plan_dir = plan_small(folder, "px4")
    sp = load_search_plan(plan_dir)
    rec = tmp_path / "record"
    with flying_fleet(plan_dir, rec, schedule=[FlightEvent("lose", 3, 8 * 3600)], flavour="px4") as (mocks, fleet):
        op, events = operate(plan_dir, fleet, tmp_path)
    assert op.ended.complete, op.ended.reason
    flights = read_flights(rec, sp.frame)
    seen = visits(sp.points, flights)
    assert set(seen) == set(range(sp.n_points))
    assert all(len(who) == 1 for who in seen.values())
    assert water_covered(small_scenario("px4"), flights) == 1.0


def test_a_refused_arming_a_stall_and_a_failsafe_leave_one_vehicle_to_search_everything(planned, tmp_path):
    """uuv1 will not arm, uuv2 stalls, uuv4 goes into failsafe: uuv3, a wide vehicle, searches
    what is left, the fine water too (its class may stand in for the fine one)."""
    plan_dir, sp, _ = planned
    rec = tmp_path / "record"
    schedule = [FlightEvent("stall", 2, 5 * 3600), FlightEvent("fail", 4, 7 * 3600)]
    with flying_fleet(plan_dir, rec, schedule=schedule,
                      per_vehicle={1: {"prearm_failure": "Leak detected"}}) as (mocks, fleet):
        op, events = operate(plan_dir, fleet, tmp_path)
    starts = {e.vehicle: e for e in events if e.kind == "start"}
    assert not starts["uuv1"].ok and "PreArm: Leak detected" in starts["uuv1"].reason
    assert "arming refused: MAV_RESULT_FAILED" in starts["uuv1"].reason
    assert all(starts[v].ok for v in ("uuv2", "uuv3", "uuv4"))
    assert op.ended.complete, op.ended.reason
    reasons = {e.vehicle: e.reason for e in events if isinstance(e, StatusChanged) and e.status == "lost"}
    assert set(reasons) == {"uuv1", "uuv2", "uuv4"}
    # uuv4: its EMERGENCY counts once it has lasted mode_s, unless a re-plan's start finds it in failsafe first
    assert "no progress" in reasons["uuv2"] and "not started" in reasons["uuv1"]
    assert "EMERGENCY" in reasons["uuv4"] or "In failsafe" in reasons["uuv4"], reasons["uuv4"]
    flights, seen, covered = judge(planned, rec)
    assert not flights[1].reached
    assert set(seen) == set(range(sp.n_points)) and covered == 1.0
    assert all(len(who) == 1 for who in seen.values())
    assert any(who == [3] for p, who in seen.items() if sp.value_class[p] == "high")


def test_water_no_survivor_may_search_is_reported(planned, tmp_path):
    """Both wide vehicles lost: the fine ones may not stand in for them (smaller radius), so the
    low-value water left is reported, where and how much, and the run ends without it."""
    plan_dir, sp, scenario = planned
    rec = tmp_path / "record"
    lose = [FlightEvent("lose", 3, 4 * 3600), FlightEvent("lose", 4, 4 * 3600)]
    with flying_fleet(plan_dir, rec, schedule=lose) as (mocks, fleet):
        op, events = operate(plan_dir, fleet, tmp_path)
    assert not op.ended.complete and "no vehicle may search" in op.ended.reason
    replan = [e for e in events if isinstance(e, ReplanFinished) and e.ok][-1]
    flights, seen, _ = judge(planned, rec)
    left = set(range(sp.n_points)) - set(seen)  # from what was flown
    assert left and set(replan.unassigned) == left and all(sp.value_class[p] == "low" for p in left)
    report = op.report()
    assert set(report.unsearched) == left
    # the water only those points cover, measured here on a grid: about what the report says
    water = scenario.water
    x0, y0, x1, y1 = water.bounds
    gx, gy = np.meshgrid(np.arange(x0, x1, 0.1) + 0.05, np.arange(y0, y1, 0.1) + 0.05)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    import shapely

    grid = grid[shapely.contains_xy(water, grid[:, 0], grid[:, 1])]
    searched = [p for p in range(sp.n_points) if p not in left]

    def within(points):
        hit = np.zeros(len(grid), dtype=bool)
        for p in points:
            hit |= np.hypot(*(grid - sp.points[p]).T) <= sp.radius[p]
        return hit

    only = within(left) & ~within(searched)
    assert report.uncovered_nmi2 == pytest.approx(only.sum() * 0.01, rel=0.05)
    assert replan.uncovered_nmi2 > 0 and report.uncovered_geojson["type"] in ("Polygon", "MultiPolygon")

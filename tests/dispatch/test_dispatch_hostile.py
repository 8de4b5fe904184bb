"""Issue 13, uploads and read-backs: vehicles that misbehave, links that lose a fifth of everything, plans
that do not fit, outputs that cannot be written, names that are not names, keys that do not match.  Each
ends in bounded time with one clear reason, and "verified" only when the vehicle holds the plan.

Bounds are counted (requests the vehicle sent, items it took, what the mock holds), never timed.
"""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
from dispatch_helpers import fleet_of, holds_plan, make_mission
from hostile import Behaviour, HostileVehicle
from test_dispatch_cli import write_fleet, write_plan_dir

from dispatch import Fleet, VehicleLink, download_fleet, load_fleet, upload_fleet
from dispatch.cli import main
from dispatch.fleet import FleetFileError
from missionplan.errors import MissionFileError
from missionplan.mission import Autopilot, FencePolygon, Mission, MissionItem
from sitl_mocks import Faults, MockFleet, MockVehicle

QUICK = dict(timeout=0.5, retries=1, heartbeat_timeout=3.0)  # the "--timeout 0.5 --retries 1"


def survey(n_waypoints: int = 3, hold_s: float = 60.0, speed: float = 2.06) -> Mission:
    """A speed change, then waypoints holding ``hold_s`` each (the planner's detection points)."""
    items = [MissionItem(command=178, frame=2, param1=1.0, param2=speed, param3=-1.0)]
    items += [MissionItem(command=16, frame=3, param1=hold_s, x=20.0 + 1e-3 * k, y=115.0, z=-30.0)
              for k in range(n_waypoints)]
    return Mission(items=tuple(items), home=(20.0, 115.0, 0.0), autopilot=Autopilot.ARDUPILOT)


def one_vehicle(hostile: HostileVehicle) -> Fleet:
    return Fleet((VehicleLink("uuv1", hostile.connection, hostile.system_id),))


# --- 1. a vehicle that keeps asking ---------------------------------------------------------------
class AsksForItem0Forever(Behaviour):
    def next_request(self, vehicle, received_seq, count):
        return 0


class Cycles012(Behaviour):
    def next_request(self, vehicle, received_seq, count):
        return (received_seq + 1) % 3


class RestartsAfterTheLastItem(Behaviour):
    def next_request(self, vehicle, received_seq, count):
        return received_seq + 1 if received_seq + 1 < count else 0


@pytest.mark.parametrize("behaviour", [AsksForItem0Forever, Cycles012, RestartsAfterTheLastItem])
def test_a_vehicle_that_keeps_asking_is_stopped(behaviour):
    """Every repeated request used to reset the wait: these uploads never ended.  Now asking again for what
    was sent is a failed round, and the upload gives up as for a silent vehicle (``--retries`` rounds in a
    row and ``--timeout`` x (``--retries`` + 1) without progress)."""
    with HostileVehicle(behaviour()) as hostile:
        report = upload_fleet({"uuv1": survey()}, one_vehicle(hostile), **QUICK)
    r = report.vehicles[0]
    assert not r.ok and not r.verified
    assert "mission upload: no progress: vehicle kept re-requesting item 0" in r.reason, r.reason
    # it really did keep asking, was answered each time, and then the uploader stopped
    assert sum(hostile.requests.values()) > 2 * 5 and hostile.counts["uploads_completed"] == 0
    assert hostile.counts["received_MISSION_ITEM_INT"] <= sum(hostile.requests.values()) + 5


class SlowButSteady(Behaviour):
    """Asks for each next item 0.6 s after taking one, and takes no item before asking: never stalled for
    the 1 s that --timeout 0.1 --retries 9 tolerates, yet slower than the budget's three timeouts an item."""

    request_delay_s = 0.6
    takes_unrequested = False


@pytest.mark.parametrize("deadline", [None, 8.0])
def test_the_transfer_budget_bounds_an_upload_that_never_stalls(deadline):
    with HostileVehicle(SlowButSteady()) as hostile:
        r = upload_fleet({"uuv1": survey(5)}, one_vehicle(hostile), deadline=deadline, timeout=0.1, retries=9,
                         heartbeat_timeout=3.0).vehicles[0]
    if deadline is None:  # --timeout 0.1 x (--retries 9 + 1 + 3 x (7 items + 1)) = 3.4 s; 7 items take 3.6 s
        expected = ("mission upload: out of time (3.4 s for 7 items: --timeout 0.1 s x "
                    "(--retries 9 + 1 + 3 x (7 + 1)); --deadline S sets another) at item ")
        assert not r.ok and r.reason.startswith(expected), r.reason
        assert hostile.counts["uploads_completed"] == 0
    else:  # --deadline gives it the time it needs
        assert r.ok and r.verified, r.reason
        assert hostile.counts["uploads_completed"] == 1


def test_the_cli_says_which_item_and_exits_1(tmp_path, capsys):
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {"uuv1": survey()})
    with HostileVehicle(AsksForItem0Forever()) as hostile:
        fleet = tmp_path / "fleet.toml"
        fleet.write_text(f'[vehicles.uuv1]\nconnection = "{hostile.connection}"\nsystem_id = 1\n')
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--timeout", "0.5", "--retries", "1",
                   "--deadline", "0.6"])
    out, err = capsys.readouterr()
    assert rc == 1 and "Traceback" not in err
    assert err.count("\n") == 1 and "uuv1: mission upload: out of time (--deadline 0.6 s)" in err
    assert "vehicle kept re-requesting item 0" in err and "uuv1 (system id 1) FAILED" in out


# --- 2. a read-back that lies ----------------------------------------------------------------------
class LiesAboutTheHold(Behaviour):
    def __init__(self, hold: float):
        self.hold = hold

    def read_back(self, vehicle, item):
        if item["command"] == 16 and item["seq"] > 0:
            item["params"] = (self.hold,) + tuple(item["params"][1:])
        return item


class LiesAboutTheSpeed(Behaviour):
    def read_back(self, vehicle, item):
        if item["command"] == 178:
            item["params"] = (item["params"][0], 1.0) + tuple(item["params"][2:])
        return item


@pytest.mark.parametrize("behaviour, expected", [
    (LiesAboutTheHold(0.0), "param1: sent 60, vehicle has 0 (the firmware keeps 60)"),
    (LiesAboutTheHold(1.0), "param1: sent 60, vehicle has 1 (the firmware keeps 60)"),
    (LiesAboutTheSpeed(), "param2: sent 2.06, vehicle has 1 (the firmware keeps 2.06)"),
])
def test_a_read_back_that_is_not_what_the_firmware_keeps_is_not_verified(behaviour, expected):
    with HostileVehicle(behaviour) as hostile:
        report = upload_fleet({"uuv1": survey()}, one_vehicle(hostile), **QUICK)
    r = report.vehicles[0]
    assert hostile.counts["uploads_completed"] == 1  # it took the mission, then lied about it
    assert not r.ok and not r.verified and "mission verification failed" in r.reason and expected in r.reason, \
        r.reason


def test_an_honest_vehicle_is_verified():
    with HostileVehicle() as hostile:
        r = upload_fleet({"uuv1": survey()}, one_vehicle(hostile), **QUICK).vehicles[0]
    assert r.ok and r.verified, r.reason


# --- 3. the final ACK lost, and the last item with it ------------------------------------------------
class LosesTheLastItemAndItsAck(Behaviour):
    """The first three copies of the last item are lost, the final ACK always is, and the vehicle is slow
    to ask again: the uploader starts the read-back while the vehicle still waits, and is DENIED."""

    rerequest_s = 30.0

    def takes(self, vehicle, seq, copy):
        return seq < vehicle.receiving["count"] - 1 or copy > 3

    def sends_final_ack(self, vehicle):
        return False


def test_a_download_denied_while_the_upload_waits_for_its_last_item_finishes_the_upload():
    mission = survey(6)
    with HostileVehicle(LosesTheLastItemAndItsAck()) as hostile:
        r = upload_fleet({"uuv1": mission}, one_vehicle(hostile), timeout=0.5, heartbeat_timeout=3.0).vehicles[0]
        held = hostile.holds()
    assert hostile.counts["denied"] >= 1  # the case of the issue happened
    assert hostile.counts["uploads_completed"] == 1 and hostile.counts["item_ignored"] == 3
    assert r.ok and r.verified, r.reason
    assert [(i["command"], i["x"]) for i in held[1:]] == [(int(m.command), round(m.x * 1e7) if m.frame != 2 else 0)
                                                           for m in mission.items]


# --- 3 and 4. lossy links, adaptive and default -----------------------------------------------------
@pytest.mark.parametrize("settings", [dict(adaptive=True, retries=10), dict()], ids=["adaptive", "default"])
def test_a_third_of_everything_lost_each_way_still_verifies(settings):
    """Few vehicles, few items, more loss than the issue's 20 %: every vehicle verified, as its store says."""
    rng = np.random.default_rng(31)
    with MockFleet(n=3, seed=17, faults=Faults(loss_up=0.3, loss_down=0.3)) as mocks:
        missions = {f"uuv{k + 1}": make_mission(40, rng, fence=k == 0, rally=1) for k in range(3)}
        report = upload_fleet(missions, fleet_of(mocks.vehicles), heartbeat_timeout=5.0, **settings)
        assert report.ok, [v.line() for v in report.failed()]
        for (name, mission), mock in zip(missions.items(), mocks.vehicles):
            assert holds_plan(mock, mission)
        assert sum(m.stats["dropped_in"] + m.stats["dropped_out"] for m in mocks.vehicles) > 100
        # the uploader repaired the losses at the link's pace: the vehicles seldom had to ask again after
        # their 1 s re-request time.  Repaired by the vehicles' re-requests instead, each lost round
        # is one: 83 with the fixed 1.5 s wait of before, 23-29 when the first TIMESYNC probes were lost
        # and a re-request was taken for a round trip (then each run took 35-41 s, not 2.5 s); now 2-5
        assert sum(m.stats["rerequests"] for m in mocks.vehicles) <= 15


# --- 5. a plan the vehicle cannot hold --------------------------------------------------------------
def _square_fence(n_vertices: int) -> FencePolygon:
    ring = np.linspace(0.0, 2 * np.pi, n_vertices, endpoint=False)
    return FencePolygon(True, tuple((20.0 + 0.01 * np.sin(a), 115.0 + 0.01 * np.cos(a)) for a in ring))


@pytest.mark.parametrize("change, expected", [
    (dict(items=743), "the mission has 743 items (744 on the wire with the home at seq 0), more than the 655 a "
                      "vehicle running ArduPilot holds"),
    (dict(fence=139), "the geofence has 139 items (1 polygon, 0 circles), more than the 84"),
    (dict(fence=84), "the geofence needs 679 bytes of fence storage (84 items), more than the 672 bytes"),
    (dict(fence=1077), "the geofence has 1077 items"),
    (dict(rally=51), "the plan has 51 rally points, more than the 50"),
])
def test_a_plan_too_big_for_the_firmware_is_refused_before_any_vehicle_is_touched(change, expected):
    rng = np.random.default_rng(5)
    base = make_mission(change.get("items", 30), rng)
    polygons = tuple(_square_fence(change["fence"]) for _ in range(change.get("fences", 1))) if "fence" in change \
        else ()
    rally = tuple((20.0, 115.0 + 1e-4 * k, 5.0) for k in range(change.get("rally", 0)))
    big = Mission(items=base.items, home=base.home, autopilot=base.autopilot, fence_polygons=polygons,
                  rally_points=rally)
    with MockFleet(n=1, seed=2) as mocks:
        old = make_mission(20, rng)
        assert upload_fleet({"uuv1": old}, fleet_of(mocks.vehicles), **QUICK).ok
        started = mocks.vehicles[0].stats["uploads_started"]
        with pytest.raises(MissionFileError) as info:
            upload_fleet({"uuv1": big}, fleet_of(mocks.vehicles), **QUICK)
        assert mocks.vehicles[0].stats["uploads_started"] == started  # not a single MISSION_COUNT
        assert holds_plan(mocks.vehicles[0], old)  # the old plan is still there, whole
    message = str(info.value)
    assert "vehicle uuv1" in message and expected in message and "nothing was sent" in message, message
    assert ("max_rally_points" if "rally" in expected else "max_fence_vertices" if "fence" in expected
            else "max_mission_items") in message


def test_the_cli_refuses_a_plan_too_big_with_one_line_and_exit_2(tmp_path, capsys):
    rng = np.random.default_rng(11)
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {"uuv1": make_mission(700, rng)})
    with MockFleet(n=1, seed=2) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, ["uuv1"])
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet"])
        assert mocks.vehicles[0].stats["uploads_started"] == 0
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and "Traceback" not in err
    assert "vehicle uuv1: the mission has 700 items (701 on the wire with the home at seq 0), more than the 655" \
        in err, err


def test_an_ardupilot_polygon_over_255_vertices_is_named():
    from dispatch.capacity import firmware_capacity, misfit

    roomy = firmware_capacity(Autopilot.ARDUPILOT, 12).with_overrides(max_fence_vertices=1000)  # 8000 bytes
    mission = Mission(items=(), fence_polygons=(_square_fence(300),))
    assert misfit(mission, roomy, 1) == ("geofence polygon 1 has 300 vertices; ArduPilot (as the fleet file says) "
                                         "keeps at most 255 in one polygon", "max_fence_vertices")


def test_a_vehicle_that_holds_less_than_its_firmware_says_no_space_plainly():
    rng = np.random.default_rng(6)
    with MockVehicle(system_id=1, capacity={0: 100}, uptime_s=600.0, seed=1) as mock:
        r = upload_fleet({"uuv1": make_mission(150, rng)}, fleet_of([mock]), **QUICK).vehicles[0]
    assert not r.ok and "MAV_MISSION_NO_SPACE" in r.reason and "the vehicle cannot hold 151 mission items, though " \
        "one running ArduPilot holds 655 (it booted 600 s ago)" in r.reason, r.reason
    assert "--boot-wait" not in r.reason


def test_a_fleet_file_may_say_a_vehicle_holds_more():
    rng = np.random.default_rng(7)
    with MockVehicle(system_id=1, capacity={0: 1000}, seed=1) as mock:
        mission = make_mission(800, rng)
        fleet = fleet_of([mock], max_mission_items=1000)
        r = upload_fleet({"uuv1": mission}, fleet, adaptive=True, heartbeat_timeout=3.0).vehicles[0]
        assert r.ok and r.verified and r.wire_items == 801, r.reason
        assert holds_plan(mock, mission)


# --- 6. a report that cannot be written ---------------------------------------------------------------
@pytest.mark.parametrize("where", ["folder", "under_a_file", "named_pipe"])
def test_an_unwritable_report_is_refused_before_any_vehicle_is_touched(tmp_path, capsys, where):
    rng = np.random.default_rng(8)
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {"uuv1": make_mission(10, rng)})
    blocker = tmp_path / "blocker"
    if where == "folder":
        blocker.mkdir()
        report = blocker
    elif where == "named_pipe":  # like /dev/full: a rename would replace the special file itself
        os.mkfifo(blocker)
        report = blocker
    else:
        blocker.write_text("a file\n")
        report = blocker / "report.json"
    with MockFleet(n=1, seed=3) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, ["uuv1"])
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--report", str(report)])
        assert mocks.vehicles[0].stats["uploads_started"] == 0
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--report" in err and "Traceback" not in err, err
    if where == "named_pipe":
        assert stat.S_ISFIFO(os.stat(blocker).st_mode) and "named pipe" in err, err


def test_results_are_printed_before_the_report_is_written(tmp_path, capsys, monkeypatch):
    import dispatch.cli

    def disk_full(path, text):
        raise OSError(28, "No space left on device")

    rng = np.random.default_rng(9)
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {"uuv1": make_mission(10, rng)})
    monkeypatch.setattr(dispatch.cli, "write_text_atomic", disk_full)
    with MockFleet(n=1, seed=3) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, ["uuv1"])
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--report", str(tmp_path / "r.json")])
    out, err = capsys.readouterr()
    assert rc == 2 and "uuv1 (system id 1) ok" in out and "all 1 vehicles verified" in out
    assert err.count("\n") == 1 and "No space left on device" in err and "Traceback" not in err


# --- 7. fleet names that are not names --------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../../x", "a/b", "a\\u0000b", "..", ".", ".hidden", "con", "a\\nb", "", "x" * 65])
def test_a_fleet_name_that_is_not_a_safe_file_name_is_refused_when_the_fleet_is_read(tmp_path, capsys, name):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(f'[vehicles."{name}"]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n')
    with pytest.raises(FleetFileError) as info:
        load_fleet(fleet)
    message = str(info.value)
    assert f'{fleet}: vehicles."' in message or f"{fleet}: vehicles.con:" in message or \
        f"{fleet}: vehicles.{'x' * 65}:" in message, message
    assert "\n" not in message and "\0" not in message
    out = tmp_path / "dl"
    assert main(["download", "--fleet", str(fleet), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and not out.exists()


def test_a_fleet_built_in_python_is_held_to_the_same_rule():
    with pytest.raises(FleetFileError, match="not a safe name"):
        Fleet((VehicleLink("../x", "udpout:127.0.0.1:9", 1),))


# --- 8. signing -------------------------------------------------------------------------------------------
KEY = bytes(range(32))


@pytest.mark.parametrize("vehicle_key, fleet_key, expected", [
    (KEY, bytes(32), "arrived with a bad signature: the vehicle signs with another key"),
    (None, KEY, "arrived unsigned, and the fleet file gives it a signing_key"),
    (KEY, None, "the vehicle signs its frames (MAVLink 2 signing) and the fleet file gives it no signing_key"),
], ids=["another-key", "vehicle-unsigned", "no-key-given"])
def test_a_signing_mismatch_is_named(vehicle_key, fleet_key, expected):
    rng = np.random.default_rng(10)
    with MockVehicle(system_id=4, signing_key=vehicle_key, seed=1) as mock:
        link = VehicleLink("uuv1", mock.connection, 4, signing_key=fleet_key)
        r = upload_fleet({"uuv1": make_mission(10, rng)}, Fleet((link,)), adaptive=True, timeout=0.2, retries=2,
                         heartbeat_timeout=1.5).vehicles[0]
        assert mock.mission_items(0)[1:] == []  # nothing reached it
        _, failures = download_fleet(Fleet((link,)), timeout=0.2, retries=1, heartbeat_timeout=1.0)
    assert not r.ok and expected in r.reason, r.reason
    assert expected in failures["uuv1"], failures

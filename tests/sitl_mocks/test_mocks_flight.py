"""Mock vehicles in flight: arming as each firmware wants it, flight events on a schedule, what they
record, position noise, and a PX4 mission replaced while it runs."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from mock_gcs import Gcs, waypoints

from sitl_mocks import MockVehicle
from sitl_mocks.cli import main as mocks_main
from sitl_mocks.recorder import read_record
from sitl_mocks.schedule import FlightEvent

SYS = 1
HOME = (-35.36, 149.16, 0.0)
# 12 waypoints 1e-3 deg apart (about 111 m), each 1.5 m/s leg 74 s: at 100x, 0.74 s a leg
LEG_S = 111.3 / 1.5


def with_home(items):
    home = {**items[0], "seq": 0, "frame": 0, "z": 0.0, "current": 0}
    return [home] + [dict(it, seq=it["seq"] + 1) for it in items]


def mission(n=12, flavour="ardupilot"):
    items = waypoints(n, spacing_deg=1e-3, lat0=HOME[0], lon0=HOME[1])
    return with_home(items) if flavour == "ardupilot" else items


def gather(gcs: Gcs, kind: str, seconds: float) -> list:
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        msg = gcs.recv(kind, timeout=max(0.0, end - time.monotonic()))
        if msg is not None:
            out.append(msg)
    return out


def started(vehicle: MockVehicle, gcs: Gcs, items, *, arm=True):
    """Upload, arm, first item, MISSION_START: asked again (20 times at most) while the vehicle is
    armed but has no position yet, as ArduSub after boot."""
    assert gcs.upload(items, SYS)[0].type == 0
    if arm:
        assert gcs.command(SYS, 400, 1).result == 0
    first = 1 if vehicle.flavour.has_home else 0
    assert gcs.command(SYS, 224, first).result == 0
    for _ in range(20):
        ack = gcs.command(SYS, 300, 0, 0)
        if ack.result == 0 or not arm:
            return ack
        time.sleep(0.05)
    return ack


def texts(gcs: Gcs) -> list[str]:
    return [m.text for m in gcs.received if m.get_type() == "STATUSTEXT"]


def test_ardupilot_starts_only_when_armed(tmp_path):
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=100.0,
                     position_after_s=0.0) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        ack = started(v, g, mission(), arm=False)
        assert ack.result == 4  # MAV_RESULT_FAILED, as ArduSub without arming, and without a word
        gather(g, None, 0.3)
        assert not any("Arm" in t for t in texts(g))
        assert g.command(SYS, 300, 1, 5).result == 2  # DENIED: ArduPilot takes no item range
        assert g.command(SYS, 400, 1).result == 0
        assert g.command(SYS, 300, 0, 0).result == 0
        assert v.wait_for(lambda veh: len(veh.reached) >= 2, timeout=5.0)
        hb = g.recv("HEARTBEAT", timeout=1.5)
        assert hb.base_mode & 128 and hb.custom_mode == 3  # armed, AUTO


def test_px4_switches_to_mission_mode_disarmed_but_moves_only_armed():
    with MockVehicle(system_id=SYS, flavour="px4", home=HOME, arming_required=True, time_scale=100.0) as v, \
            Gcs(v.port) as g:
        g.wait_heartbeat()
        assert started(v, g, mission(flavour="px4"), arm=False).result == 0
        time.sleep(0.8)
        assert v.reached == [] and v.position[:2] == pytest.approx(HOME[:2])
        assert g.command(SYS, 400, 1).result == 0
        assert v.wait_for(lambda veh: len(veh.reached) >= 2, timeout=5.0)


def test_a_refused_arming_says_why():
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, prearm_failure="Leak detected") as v, \
            Gcs(v.port) as g:
        g.wait_heartbeat()
        assert g.command(SYS, 400, 1).result == 4
        gather(g, None, 0.3)
        assert "PreArm: Leak detected" in [m.text for m in g.received if m.get_type() == "STATUSTEXT"]
        assert not v.armed


def test_lose_stall_fail_and_return_on_schedule(tmp_path):
    events = [FlightEvent("lose", SYS, 2 * LEG_S), FlightEvent("return", SYS, 5 * LEG_S),
              FlightEvent("stall", SYS, 6.5 * LEG_S)]
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=250.0, schedule=events,
                     heartbeat_period_s=0.2, record_dir=tmp_path) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        assert started(v, g, mission()).result == 0
        assert v.wait_for(lambda veh: (veh.mission_clock or 0) > 2.3 * LEG_S, timeout=5.0)
        gather(g, None, 0.1)  # what it said before
        assert gather(g, "HEARTBEAT", 0.6) == []  # off the air
        held = v.position
        assert v.wait_for(lambda veh: (veh.mission_clock or 0) > 5.5 * LEG_S, timeout=6.0)
        assert gather(g, "HEARTBEAT", 0.5)  # back on the air ...
        assert v.position != held  # ... and moving on
        assert v.wait_for(lambda veh: (veh.mission_clock or 0) > 7 * LEG_S, timeout=5.0)
        stalled = v.position
        time.sleep(0.4)
        assert v.position == stalled and gather(g, "HEARTBEAT", 0.5)  # stalled: still, and talking
    record = read_record(tmp_path / f"vehicle-{SYS}.jsonl")
    what = [(r["what"], r["t"]) for r in record if r["kind"] == "event"]
    assert [w for w, _ in what] == ["armed", "started", "lost", "back", "stalled"]
    assert dict(what)["lost"] == pytest.approx(2 * LEG_S, abs=1e-6)  # at the scheduled mission time
    # no item was reached while it was lost (it did not move between 2 and 5 legs' time)
    times = [r["t"] for r in record if r["kind"] == "reached"]
    assert not any(2 * LEG_S < t < 5 * LEG_S for t in times)


def test_fail_reports_an_emergency_and_leaves_auto():
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=100.0, heartbeat_period_s=0.2,
                     schedule=[FlightEvent("fail", SYS, LEG_S)]) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        assert started(v, g, mission()).result == 0
        assert v.wait_for(lambda veh: (veh.mission_clock or 0) > 1.2 * LEG_S, timeout=5.0)
        hb = gather(g, "HEARTBEAT", 0.5)[-1]
        assert hb.system_status == 6 and hb.custom_mode == 9  # MAV_STATE_EMERGENCY, ArduSub SURFACE
        assert g.command(SYS, 300, 0, 0).result == 4  # no mission start in failsafe


def test_the_record_holds_where_each_item_was_reached(tmp_path):
    items = mission(6)
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=500.0, record_dir=tmp_path) as v, \
            Gcs(v.port) as g:
        g.wait_heartbeat()
        assert started(v, g, items).result == 0
        assert v.wait_for(lambda veh: veh.mission_state == 5, timeout=5.0)
    record = read_record(tmp_path / f"vehicle-{SYS}.jsonl")
    reached = [r for r in record if r["kind"] == "reached"]
    assert [r["seq"] for r in reached] == list(range(1, 7))
    for r in reached:
        sent = items[r["seq"]]
        assert round(r["lat"] * 1e7) == sent["x"] and round(r["lon"] * 1e7) == sent["y"]
        assert r["depth"] == pytest.approx(-sent["z"], abs=1e-6)
    assert [r["t"] for r in reached] == sorted(r["t"] for r in reached)
    mission_line = next(r for r in record if r["kind"] == "mission")
    assert [it[2:] for it in mission_line["items"][1:]] == [[it["x"], it["y"]] for it in items[1:]]
    track = [r for r in record if r["kind"] == "track"]
    assert len(track) >= 5 and all(-35.5 < r["lat"] < -35.2 for r in track)


def test_position_noise_is_on_the_reports_only(tmp_path):
    sigma = 20.0
    with MockVehicle(system_id=SYS, home=HOME, position_noise_m=sigma, seed=3) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        fixes = []
        for _ in range(40):
            assert g.command(SYS, 512, 33).result == 0  # REQUEST_MESSAGE GLOBAL_POSITION_INT
            msg = g.recv("GLOBAL_POSITION_INT", timeout=1.0)
            fixes.append((msg.lat / 1e7, msg.lon / 1e7))
        assert v.position[:2] == pytest.approx(HOME[:2])  # it has not moved
    north = [(lat - HOME[0]) * 111_319.49 for lat, _ in fixes]
    east = [(lon - HOME[1]) * 111_319.49 * math.cos(math.radians(HOME[0])) for _, lon in fixes]
    spread = float(np.sqrt(np.mean(np.square(north + east))))
    assert 0.6 * sigma < spread < 1.5 * sigma


def test_px4_goes_on_from_the_current_item_of_a_mission_sent_while_it_flies():
    with MockVehicle(system_id=SYS, flavour="px4", home=HOME, arming_required=True, time_scale=300.0) as v, \
            Gcs(v.port) as g:
        g.wait_heartbeat()
        first = mission(12, "px4")
        assert started(v, g, first).result == 0
        assert v.wait_for(lambda veh: len(veh.reached) >= 2, timeout=5.0)
        replacement = [dict(it, current=1 if it["seq"] == 8 else 0) for it in first]
        assert g.upload(replacement, SYS)[0].type == 0  # the same items but the current flag: a new CRC
        assert v.mission_state == 3  # still flying
        assert v.wait_for(lambda veh: 8 in veh.reached, timeout=5.0)
        after = v.reached[v.reached.index(8) - 1] if v.reached.index(8) else None
        assert after is None or after < 8  # it went to item 8 from where it was, not back to item 0
        assert v.reached.count(0) == 1


def _exit_code(argv) -> int:
    try:
        return mocks_main(argv)
    except SystemExit as exc:  # argparse's errors
        return int(exc.code)


def test_serve_takes_flight_options_and_refuses_bad_ones(tmp_path, capsys):
    assert mocks_main(["serve", "--vehicles", "2", "--base-port", "0", "--duration", "0.3", "--arming",
                       "--lose", "2@40h", "--stall", "1@90m", "--noise-m", "5", "--home", "19.5,114.5",
                       "--record", str(tmp_path / "rec")]) == 0
    assert (tmp_path / "rec" / "vehicle-1.jsonl").exists()
    capsys.readouterr()
    for bad, says in ((["--lose", "3@10"], "no vehicle has system id 3"), (["--lose", "2at10"], "SYSID@SECONDS"),
                      (["--home", "91,0"], "--home"), (["--time-scale", "nan"], "finite"),
                      (["--duration", "inf"], "finite"), (["--home", "nan,0"], "--home")):
        assert _exit_code(["serve", "--vehicles", "2", "--base-port", "0", "--duration", "0.1", *bad]) == 2
        err = capsys.readouterr().err
        assert says in err and err.count("\n") == 1, err

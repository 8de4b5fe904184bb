"""The ArduPilot flavour flies as the ArduSub SITL did: AUTO only with a position, MISSION_START only
armed and from the current item, the mission run through in place in AUTO while disarmed, SET_MODE
without an answer, the GCS-heartbeat failsafe, DO_CHANGE_SPEED refused, items reached when their
hold ends, and MISSION_CURRENT as ArduSub reports it."""

from __future__ import annotations

import time

import pytest
from mock_gcs import Gcs, waypoints

from sitl_mocks import MockVehicle

SYS = 2
HOME = (33.81, -118.39, 0.0)


def mission(n: int = 4, hold: float = 0.0, speed_first: bool = False) -> list[dict]:
    items = waypoints(n, spacing_deg=5e-4, lat0=HOME[0], lon0=HOME[1], frame=3)
    items = [dict(it, param1=hold) for it in items]
    if speed_first:  # DO_CHANGE_SPEED as the planner writes it, before the waypoints
        speed = dict(items[0], command=178, frame=2, param1=1.0, param2=3.0, param3=-1.0, x=0, y=0, z=0.0)
        items = [speed] + items
    home = {**items[0], "command": 16, "frame": 0, "x": 0, "y": 0, "z": 0.0, "param1": 0.0, "param2": 0.0,
            "param3": 0.0}
    return [dict(it, seq=i) for i, it in enumerate([home] + items)]


def texts(gcs: Gcs) -> list[str]:
    return [m.text for m in gcs.received if m.get_type() == "STATUSTEXT"]


def listen(gcs: Gcs, seconds: float, beat: bool = True) -> list:
    out, end, last = [], time.monotonic() + seconds, 0.0
    while time.monotonic() < end:
        if beat and time.monotonic() - last > 0.05:
            gcs.heartbeat()
            last = time.monotonic()
        msg = gcs.recv(None, timeout=0.02)
        if msg is not None:
            out.append(msg)
    return out


def test_auto_waits_for_a_position_and_says_so():
    # a position 100 simulated seconds after boot: 2 s here
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=50.0,
                     position_after_s=100.0) as v, Gcs(v.port) as g:
        t0 = time.monotonic()
        g.wait_heartbeat()
        assert g.upload(mission(), SYS)[0].type == 0
        assert g.command(SYS, 400, 1).result == 0
        assert g.command(SYS, 300, 0, 0).result == 4  # FAILED: armed, but no position yet
        assert g.command(SYS, 176, 1, 3).result == 4  # DO_SET_MODE AUTO likewise
        listen(g, 0.1)
        assert texts(g).count("Mode change failed: AUTO requires position") == 2
        time.sleep(max(0.0, 2.1 - (time.monotonic() - t0)))
        assert g.command(SYS, 300, 0, 0).result == 0
        assert v.wait_for(lambda veh: len(veh.reached) >= 1, timeout=3.0)


def test_set_mode_message_changes_the_mode_without_an_answer():
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=50.0,
                     position_after_s=0.0) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        assert g.upload(mission(), SYS)[0].type == 0
        g.send(g.mav.set_mode_encode(SYS, 1, 3))  # base mode CUSTOM, custom mode 3: AUTO
        got = listen(g, 1.2)
        assert not [m for m in got if m.get_type() == "COMMAND_ACK"]
        assert any(m.get_type() == "HEARTBEAT" and m.custom_mode == 3 for m in got)


def test_auto_while_disarmed_runs_the_mission_through_in_place():
    """ArduSub takes DO_SET_MODE AUTO disarmed and reports every item reached, never moving."""
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=200.0,
                     position_after_s=0.0) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        items = mission(4, hold=2.0)
        assert g.upload(items, SYS)[0].type == 0
        assert g.command(SYS, 176, 1, 3).result == 0  # accepted, disarmed
        got = listen(g, 1.0)
        reached = [m.seq for m in got if m.get_type() == "MISSION_ITEM_REACHED"]
        assert reached[:4] == [1, 2, 3, 4]
        assert not v.armed and v.position[:2] == pytest.approx(HOME[:2])
        assert g.command(SYS, 512, 33).result == 0  # REQUEST_MESSAGE GLOBAL_POSITION_INT: where it says it is
        fix = g.recv("GLOBAL_POSITION_INT", timeout=1.0)
        assert (fix.lat, fix.lon) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7))


def test_mission_current_skips_do_change_speed_and_items_count_as_reached_after_their_hold():
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=100.0, position_after_s=0.0,
                     cruise_speed_mps=1.0) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        items = mission(3, hold=20.0, speed_first=True)  # seq 1 DO_CHANGE_SPEED, 2..4 waypoints
        assert g.upload(items, SYS)[0].type == 0
        assert g.command(SYS, 400, 1).result == 0
        assert g.command(SYS, 224, 1).result == 0
        assert g.command(SYS, 300, 0, 0).result == 0
        got = listen(g, 0.4)
        currents = [m for m in got if m.get_type() == "MISSION_CURRENT" and m.mission_state == 3]
        assert currents and currents[0].seq == 2 and all(m.seq != 1 for m in currents)
        assert all(m.mission_mode == 0 for m in currents)
        assert "Bad alt frame" in texts(g)
        assert v.runner.speed == 1.0  # still the cruise speed (WPNAV_SPEED), not 3 m/s
        # the first waypoint is the start itself: reached only once its 20 s hold is over (0.2 s here)
        assert v.reached == [] or v.mission_clock >= 20.0
        assert v.wait_for(lambda veh: veh.mission_state == 5, timeout=10.0)
        final = [m for m in listen(g, 1.2) if m.get_type() == "MISSION_CURRENT"]
        assert (final[-1].seq, final[-1].mission_state) == (4, 5)  # complete: the last item stays current


def test_gcs_failsafe_disarms_after_five_seconds_of_its_time_without_our_heartbeat():
    # at 5 times real time the vehicle misses five of its seconds in one of ours
    with MockVehicle(system_id=SYS, home=HOME, arming_required=True, time_scale=5.0, position_after_s=0.0,
                     gcs_failsafe_s=5.0, sim_clock=True) as v, Gcs(v.port, sysid=255) as gcs, \
            Gcs(v.port, sysid=245) as watcher:
        gcs.wait_heartbeat()
        watcher.wait_heartbeat()
        assert gcs.upload(mission(6, hold=5.0), SYS)[0].type == 0
        assert gcs.command(SYS, 400, 1).result == 0
        assert gcs.command(SYS, 300, 0, 0).result == 0
        listen(gcs, 0.5)  # heartbeats twenty times a second: it stays armed
        assert v.armed
        got = listen(watcher, 1.6)  # ours stop (the watcher's do not count: it is not system 255)
        assert not v.armed
        assert "MYGCS: 255, heartbeat lost" in texts(watcher)
        assert any(m.get_type() == "HEARTBEAT" and m.system_status == 5 for m in got)  # CRITICAL
        assert gcs.command(SYS, 400, 1).result == 0  # armed again: the failsafe acts once per silence
        listen(watcher, 0.3)
        assert v.armed
        later = listen(gcs, 1.5)  # our heartbeats again
        assert "GCS Failsafe Cleared" in texts(gcs)
        assert [m.system_status for m in later if m.get_type() == "HEARTBEAT"][-1] == 4  # ACTIVE


def test_sim_clock_runs_at_the_time_scale():
    with MockVehicle(system_id=SYS, home=HOME, time_scale=10.0, sim_clock=True) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        stamps = []
        for _ in range(2):
            t = time.monotonic()
            assert g.command(SYS, 512, 33).result == 0
            stamps.append((t, g.recv("GLOBAL_POSITION_INT", timeout=1.0).time_boot_ms / 1000.0))
            time.sleep(1.0)
    rate = (stamps[1][1] - stamps[0][1]) / (stamps[1][0] - stamps[0][0])
    assert 5.0 < rate < 15.0  # ten vehicle seconds a second (loose: the answers' delays on a busy machine)

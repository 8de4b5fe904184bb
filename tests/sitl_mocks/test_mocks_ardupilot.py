"""ArduPilot flavour: the behaviour docs/firmware-notes.md §3 and §6 describe, checked on the wire."""

from __future__ import annotations

import time

import pytest
from mock_gcs import Gcs, waypoints
from stepped_loop import SteppedLoop, waiting

from sitl_mocks import Faults, MockFleet, MockVehicle

SYS = 3


def with_home(items: list[dict]) -> list[dict]:
    """ArduPilot numbering: a placeholder at seq 0, the mission from seq 1."""
    home = dict(items[0], seq=0, current=0, frame=0, command=16, x=0, y=0, z=0.0)
    return [home] + [dict(it, seq=it["seq"] + 1) for it in items]


@pytest.fixture
def vehicle():
    with MockVehicle(system_id=SYS, flavour="ardupilot", rerequest_s=0.2, upload_timeout_s=1.0) as v:
        yield v


def test_heartbeat_is_mavlink2_from_component_1_with_type_and_autopilot(vehicle, gcs):
    hb = gcs.recv("HEARTBEAT", timeout=2.0)
    assert hb.get_srcSystem() == SYS and hb.get_srcComponent() == 1
    assert bytes(hb.get_msgbuf())[0] == 0xFD
    assert (hb.type, hb.autopilot) == (12, 3)  # MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA


def test_heartbeats_come_at_one_hertz_of_the_vehicles_clock():
    loop = SteppedLoop()
    with MockVehicle(system_id=SYS, flavour="ardupilot", loop=loop) as v, Gcs(v.port) as g:
        g.heartbeat()
        loop.advance(0.5)
        assert len(waiting(g, "HEARTBEAT")) >= 1  # greeted when first heard, and the heartbeat of t = 0
        loop.advance(0.45)
        assert len(waiting(g, "HEARTBEAT")) == 0  # none between the ticks
        loop.advance(2.1)  # t = 0.95 .. 3.05: the ticks of t = 1, 2 and 3
        assert len(waiting(g, "HEARTBEAT")) == 3


def test_autopilot_version_on_request_has_capabilities_and_uid(vehicle, gcs):
    ack = gcs.command(SYS, 512, 148)  # MAV_CMD_REQUEST_MESSAGE(AUTOPILOT_VERSION)
    assert ack is not None and ack.result == 0
    av = gcs.recv("AUTOPILOT_VERSION", timeout=1.0)
    for bit in (4, 16384, 32768, 8192):  # MISSION_INT, MISSION_FENCE, MISSION_RALLY, MAVLINK2
        assert av.capabilities & bit
    assert av.uid == vehicle.uid and av.uid != 0


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_timesync_request_is_answered_at_once_echoing_ts1(flavour):
    loop = SteppedLoop()
    with MockVehicle(system_id=SYS, flavour=flavour, loop=loop) as v, Gcs(v.port) as g:
        g.heartbeat()
        loop.advance(1.5)
        assert waiting(g, "HEARTBEAT")
        g.send(g.mav.timesync_encode(0, 123456789))
        loop.run_due()  # no time passes on the vehicle's clock
        (answer,) = waiting(g, "TIMESYNC")  # answered at once
        assert answer.ts1 == 123456789 and answer.tc1 > 0  # our stamp back, the vehicle's clock in tc1
        g.send(g.mav.timesync_encode(5, 42))  # an answer (tc1 != 0) is not answered again
        loop.advance(1.0)
        assert waiting(g, "TIMESYNC") == []


def test_uids_differ_across_a_fleet_and_repeat_with_the_seed():
    with MockFleet(n=4, seed=5) as a, MockFleet(n=4, seed=5) as b, MockFleet(n=4, seed=6) as c:
        uids_a = [v.uid for v in a.vehicles]
        assert len(set(uids_a)) == 4
        assert uids_a == [v.uid for v in b.vehicles]
        assert uids_a != [v.uid for v in c.vehicles]


def test_every_command_gets_a_command_ack(vehicle, gcs):
    ack = gcs.command(SYS, 31337, 1.0)  # no such command
    assert ack is not None and ack.result == 3  # MAV_RESULT_UNSUPPORTED


def test_fresh_vehicle_holds_only_home(vehicle, gcs):
    items, _ = gcs.download(SYS)
    assert len(items) == 1
    assert items[0]["frame"] == 0 and items[0]["command"] == 16
    assert abs(items[0]["x"] / 1e7 - vehicle.home[0]) < 1e-7


def test_upload_300_items_asks_with_legacy_request_and_downloads_back(vehicle, gcs):
    sent = with_home(waypoints(300, frame=6))
    ack, requested = gcs.upload(sent, SYS)
    assert ack is not None and ack.type == 0
    assert requested == list(range(301))
    kinds = {m.get_type() for m in gcs.received if m.get_type().startswith("MISSION_REQUEST")}
    assert kinds == {"MISSION_REQUEST"}  # ArduPilot asks with id 40 even for ITEM_INT uploads
    got, _ = gcs.download(SYS)
    assert len(got) == 301
    for s, g in zip(sent[1:], got[1:]):
        assert g["frame"] == 3  # GLOBAL_RELATIVE_ALT_INT comes back as GLOBAL_RELATIVE_ALT
        assert (g["x"], g["y"], g["command"]) == (s["x"], s["y"], s["command"])
        assert abs(g["z"] - s["z"]) < 0.01 and abs(g["z"]) <= abs(s["z"]) + 1e-6
        assert g["autocontinue"] == 1


def test_seq0_is_replaced_by_home(vehicle, gcs):
    sent = with_home(waypoints(3))
    sent[0] = dict(sent[0], x=123456789, y=-987654321, z=42.0, frame=0)
    ack, _ = gcs.upload(sent, SYS)
    assert ack.type == 0
    got, _ = gcs.download(SYS)
    assert got[0]["frame"] == 0
    assert abs(got[0]["x"] / 1e7 - vehicle.home[0]) < 1e-7 and abs(got[0]["y"] / 1e7 - vehicle.home[1]) < 1e-7


def test_field_fidelity_matches_ardusub_sitl(vehicle, gcs):
    item = dict(waypoints(1)[0], param1=1.7, param2=3.0, param3=4.0, param4=90.0, z=-5.123, autocontinue=0)
    ack, _ = gcs.upload(with_home([item]), SYS)
    assert ack.type == 0
    got, _ = gcs.download(SYS)
    g = got[1]
    assert g["param1"] == 1.0  # hold time cut to a whole second
    assert (g["param2"], g["param3"], g["param4"]) == (0.0, 0.0, 0.0)
    assert abs(g["z"] - (-5.12)) < 1e-5  # whole centimetres
    assert g["autocontinue"] == 1


@pytest.mark.parametrize("frame,stored", [(5, 0), (6, 3), (11, 10), (0, 0), (3, 3), (10, 10), (2, 0)])
def test_frames_are_normalised(vehicle, gcs, frame, stored):
    ack, _ = gcs.upload(with_home([dict(waypoints(1)[0], frame=frame)]), SYS)
    assert ack.type == 0
    got, _ = gcs.download(SYS)
    assert got[1]["frame"] == stored


@pytest.mark.parametrize("change,result", [
    ({"frame": 1}, 2),  # LOCAL_NED -> UNSUPPORTED_FRAME
    ({"command": 31000}, 3),  # unknown command -> UNSUPPORTED
    ({"x": 910_000_000}, 10),  # latitude > 90 -> INVALID_PARAM5_X
    ({"y": -1_810_000_000}, 11),  # longitude < -180 -> INVALID_PARAM6_Y
    ({"z": float("nan")}, 12),  # altitude -> INVALID_PARAM7
])
def test_invalid_items_are_refused_with_the_right_result(vehicle, gcs, change, result):
    ack, requested = gcs.upload(with_home([dict(waypoints(1)[0], **change)]), SYS)
    assert ack is not None and ack.type == result
    assert requested == [0, 1]


def test_do_jump_to_home_is_an_error(vehicle, gcs):
    jump = {"seq": 1, "frame": 2, "command": 177, "current": 0, "autocontinue": 1, "param1": 0.0, "param2": 1.0,
            "param3": 0.0, "param4": 0.0, "x": 0, "y": 0, "z": 0.0, "mission_type": 0}
    ack, _ = gcs.upload([with_home(waypoints(1))[0], jump], SYS)
    assert ack.type == 1  # MAV_MISSION_ERROR


def test_no_space_above_655(vehicle, gcs):
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, 656, 0))
    ack = gcs.recv("MISSION_ACK", timeout=1.0)
    assert ack.type == 4  # NO_SPACE
    text = gcs.recv("STATUSTEXT", timeout=1.0)
    assert "655" in str(text.text)
    ack, requested = gcs.upload(with_home(waypoints(654)), SYS)
    assert ack.type == 0 and len(requested) == 655


def test_out_of_order_item_gets_invalid_sequence_and_the_upload_goes_on(vehicle, gcs):
    sent = with_home(waypoints(4))
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, len(sent), 0))
    req = gcs.recv("MISSION_REQUEST", timeout=1.0)
    assert req.seq == 0
    gcs.send(gcs.item_message(sent[2], SYS, 0))  # wrong one
    ack = gcs.recv("MISSION_ACK", timeout=1.0)
    assert ack.type == 13  # INVALID_SEQUENCE
    for seq in range(len(sent)):
        gcs.send(gcs.item_message(sent[seq], SYS, 0))
        msg = gcs.recv({"MISSION_REQUEST", "MISSION_ACK"}, timeout=1.0)
    assert msg.get_type() == "MISSION_ACK" and msg.type == 0
    assert len(vehicle.mission_items()) == len(sent)


def test_second_ground_station_is_denied_mid_transfer(vehicle, gcs):
    sent = with_home(waypoints(5))
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, len(sent), 0))
    assert gcs.recv("MISSION_REQUEST", timeout=1.0).seq == 0
    with Gcs(vehicle.port, sysid=200) as other:
        other.heartbeat()
        other.send(other.mav.mission_count_encode(SYS, 1, 2, 0))
        assert other.recv("MISSION_ACK", timeout=1.0).type == 14  # DENIED
        other.send(other.item_message(sent[0], SYS, 0))  # right seq, wrong sender
        assert other.recv("MISSION_ACK", timeout=1.0).type == 14
        other.send(other.mav.mission_request_list_encode(SYS, 1, 0))  # no download while receiving
        assert other.recv({"MISSION_ACK", "MISSION_COUNT"}, timeout=1.0).type == 14
    for seq in range(len(sent)):
        gcs.send(gcs.item_message(sent[seq], SYS, 0))
        msg = gcs.recv({"MISSION_REQUEST", "MISSION_ACK"}, timeout=1.0)
    assert msg.get_type() == "MISSION_ACK" and msg.type == 0
    assert [it["x"] for it in vehicle.mission_items()[1:]] == [it["x"] for it in sent[1:]]


def test_failed_upload_is_not_rolled_back(vehicle, gcs):
    old = with_home(waypoints(4, lat0=-35.0))
    assert gcs.upload(old, SYS)[0].type == 0
    new = with_home(waypoints(4, lat0=-36.0))
    new[3] = dict(new[3], frame=1)  # refused at seq 3
    ack, _ = gcs.upload(new, SYS)
    assert ack.type == 2
    got, _ = gcs.download(SYS)
    assert len(got) == 5  # the new count applied at MISSION_COUNT
    assert [g["x"] for g in got[1:3]] == [n["x"] for n in new[1:3]]  # new items 1-2
    assert [g["x"] for g in got[3:5]] == [o["x"] for o in old[3:5]]  # old items 3-4


def test_clear_all_leaves_count_zero(vehicle, gcs):
    assert gcs.upload(with_home(waypoints(3)), SYS)[0].type == 0
    gcs.send(gcs.mav.mission_clear_all_encode(SYS, 1, 0))
    assert gcs.recv("MISSION_ACK", timeout=1.0).type == 0
    items, _ = gcs.download(SYS)
    assert items == []


def test_vehicle_re_requests_on_timeout_then_cancels():
    """Every 0.2 s of silence the request is repeated; after 1 s without an item the upload is cancelled."""
    loop = SteppedLoop()
    with MockVehicle(system_id=SYS, flavour="ardupilot", rerequest_s=0.2, upload_timeout_s=1.0, loop=loop) as v, \
            Gcs(v.port) as g:
        g.heartbeat()
        loop.advance(0.5)
        g.send(g.mav.mission_count_encode(SYS, 1, 3, 0))
        loop.run_due()
        sent_at = loop.now
        seen = []  # (ms after the count, what came, its seq or result), polled every 10 ms of the vehicle's clock
        for _ in range(150):
            for msg in waiting(g, {"MISSION_REQUEST", "MISSION_ACK"}):
                kind = msg.get_type()
                seen.append((round(1000 * (loop.now - sent_at)), kind, msg.type if kind == "MISSION_ACK" else msg.seq))
            loop.advance(0.01)
        requests = [entry for entry in seen if entry[1] == "MISSION_REQUEST"]
        acks = [entry for entry in seen if entry[1] == "MISSION_ACK"]
        assert {seq for _, _, seq in requests} == {0}  # asked again for item 0, never moved on
        assert [ms for ms, _, _ in requests][:5] == [0, 200, 400, 600, 800]  # every 0.2 s
        assert [(ms, code) for ms, _, code in acks] == [(1000, 15)]  # OPERATION_CANCELLED after 1 s of silence
        assert seen[-1][1] == "MISSION_ACK" and len(requests) <= 6  # nothing after the cancel
        assert v.upload_log[-1]["result_name"] == "OPERATION_CANCELLED"


def test_legacy_float_items_are_accepted(vehicle, gcs):
    sent = with_home(waypoints(5))
    ack, _ = gcs.upload(sent, SYS, legacy_items=True)
    assert ack.type == 0
    got = vehicle.mission_items()
    for s, g in zip(sent[1:], got[1:]):
        assert abs(g["x"] - s["x"]) <= 40 and abs(g["y"] - s["y"]) <= 160  # float32 degrees: ~1e-5 deg


def test_fence_and_rally_transfer_with_their_mission_type(vehicle, gcs):
    poly = [(-35.36, 149.16), (-35.36, 149.17), (-35.37, 149.17), (-35.37, 149.16)]
    fence = [{"seq": i, "frame": 0, "command": 5001, "current": 0, "autocontinue": 1, "param1": 4.0,
              "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": int(lat * 1e7), "y": int(lon * 1e7), "z": 0.0,
              "mission_type": 1} for i, (lat, lon) in enumerate(poly)]
    rally = [{"seq": 0, "frame": 3, "command": 5100, "current": 0, "autocontinue": 1, "param1": 0.0,
              "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": -353650000, "y": 1491650000, "z": -2.6,
              "mission_type": 2}]
    ack, _ = gcs.upload(fence, SYS, mission_type=1)
    assert ack.type == 0 and ack.mission_type == 1
    ack, _ = gcs.upload(rally, SYS, mission_type=2)
    assert ack.type == 0 and ack.mission_type == 2
    got_fence, _ = gcs.download(SYS, mission_type=1)
    assert [(g["x"], g["y"], g["command"], g["param1"], g["mission_type"]) for g in got_fence] == \
        [(f["x"], f["y"], 5001, 4.0, 1) for f in fence]
    got_rally, _ = gcs.download(SYS, mission_type=2)
    assert got_rally[0]["z"] == -2.0  # RallyLocation keeps whole metres
    assert len(vehicle.mission_items(0)) == 1  # the mission was not touched


def test_build_without_fence_or_rally_answers_count_zero():
    with MockVehicle(system_id=SYS, supports_fence_rally=False) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        items, _ = g.download(SYS, mission_type=1)
        assert items == []
        g.send(g.mav.mission_count_encode(SYS, 1, 3, 2))
        assert g.recv("MISSION_ACK", timeout=1.0).type == 3  # UNSUPPORTED


def test_mavlink1_vehicle_speaks_v1_and_ignores_v2():
    with MockVehicle(system_id=SYS, mavlink_version=1) as v:
        with Gcs(v.port) as g2:
            g2.heartbeat()
            assert g2.recv("HEARTBEAT", timeout=0.6) is None  # it does not understand MAVLink 2
        with Gcs(v.port, mavlink1=True) as g1:
            hb = g1.wait_heartbeat()
            assert hb is not None and bytes(hb.get_msgbuf())[0] == 0xFE
            ack, _ = g1.upload(with_home(waypoints(3)), SYS)
            assert ack.type == 0
        assert v.stats["ignored_mavlink2"] >= 1


def test_set_current_and_start_run_the_mission(vehicle, gcs):
    mission = with_home(waypoints(6, spacing_deg=2e-5))
    assert gcs.upload(mission, SYS)[0].type == 0
    gcs.send(gcs.mav.mission_set_current_encode(SYS, 1, 3))
    cur = gcs.recv("MISSION_CURRENT", timeout=1.0)
    while cur is not None and cur.seq != 3:
        cur = gcs.recv("MISSION_CURRENT", timeout=1.0)
    assert cur is not None and cur.total == 6  # home excluded
    bad = gcs.command(SYS, 224, 99)
    assert bad.result == 4  # MAV_RESULT_FAILED: no item 99
    assert gcs.command(SYS, 224, 1, 1).result == 0
    vehicle.time_scale = 200.0
    assert gcs.command(SYS, 300, 0, 0).result == 0  # MAV_CMD_MISSION_START
    reached = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 8.0 and len(reached) < 6:
        msg = gcs.recv("MISSION_ITEM_REACHED", timeout=0.5)
        if msg is not None:
            reached.append(msg.seq)
    assert reached == [1, 2, 3, 4, 5, 6]
    pos = gcs.recv("GLOBAL_POSITION_INT", timeout=1.0)
    last = mission[-1]
    assert abs(pos.lat - last["x"]) < 20 and abs(pos.lon - last["y"]) < 20
    assert abs(pos.relative_alt / 1000.0 - last["z"]) < 0.05
    assert vehicle.wait_for(lambda v: v.mission_state == 5, timeout=2.0)  # MISSION_STATE_COMPLETE


def test_mission_start_without_mission_fails(vehicle, gcs):
    assert gcs.command(SYS, 300, 0, 0).result == 4


def test_refuse_fault_nacks_every_upload():
    with MockVehicle(system_id=SYS, faults=Faults(refuse=14)) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        for _ in range(2):
            ack, requested = g.upload(with_home(waypoints(3)), SYS, timeout=2.0)
            assert ack.type == 14 and requested == []
        assert v.stats["uploads_failed"] == 2


def test_boot_no_space_window_like_a_fresh_sitl():
    with MockVehicle(system_id=SYS, faults=Faults(boot_no_space_s=0.6)) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        ack, _ = g.upload(with_home(waypoints(2)), SYS, timeout=1.0)
        assert ack.type == 4
        time.sleep(0.7)
        ack, _ = g.upload(with_home(waypoints(2)), SYS, timeout=2.0)
        assert ack.type == 0


def test_time_boot_ms_restarts_after_reboot(vehicle, gcs):
    def next_boot_ms(timeout: float = 2.5):
        msg = gcs.recv("GLOBAL_POSITION_INT", timeout=timeout)
        return None if msg is None else msg.time_boot_ms

    before = next_boot_ms()
    while before is not None and before < 1200:  # let it be up for a while first
        before = next_boot_ms()
    vehicle.reboot(0.3)
    time.sleep(0.4)
    gcs.heartbeat()
    after = next_boot_ms()
    assert before is not None and after is not None
    assert after < before - 200  # the clock started again
    assert vehicle.stats["reboots"] == 1


def test_write_partial_list_replaces_a_range(vehicle, gcs):
    old = with_home(waypoints(6, lat0=-35.0))
    assert gcs.upload(old, SYS)[0].type == 0
    replacement = with_home(waypoints(6, lat0=-34.0))
    gcs.send(gcs.mav.mission_write_partial_list_encode(SYS, 1, 2, 3, 0))
    for _ in range(2):
        req = gcs.recv("MISSION_REQUEST", timeout=1.0)
        gcs.send(gcs.item_message(replacement[req.seq], SYS, 0))
    assert gcs.recv("MISSION_ACK", timeout=1.0).type == 0
    held = [it["x"] for it in vehicle.mission_items()]
    assert held[2:4] == [it["x"] for it in replacement[2:4]]
    assert held[4:] == [it["x"] for it in old[4:]] and held[1] == old[1]["x"]
    gcs.send(gcs.mav.mission_write_partial_list_encode(SYS, 1, 5, 99, 0))
    assert gcs.recv("MISSION_ACK", timeout=1.0).type == 1  # past the end: rejected


@pytest.mark.parametrize("change,result", [
    ({"param1": float("nan")}, 6),  # NaN hold time: INVALID_PARAM1 (sanity_check_params)
    ({"param2": float("inf")}, 7),
    ({"param4": float("nan")}, 0),  # NaN yaw is allowed on NAV_WAYPOINT
    ({"command": 178, "frame": 2, "param4": float("nan")}, 9),  # ... but not on DO_CHANGE_SPEED
])
def test_nan_and_inf_params(vehicle, gcs, change, result):
    ack, _ = gcs.upload(with_home([dict(waypoints(1)[0], **change)]), SYS)
    assert ack.type == result


def test_loiter_land_and_do_commands_keep_what_ardupilot_keeps(vehicle, gcs):
    base = waypoints(1)[0]
    items = with_home([
        dict(base, command=19, param1=30.9, param3=-25.0, param4=1.0),  # LOITER_TIME: ccw flag only
        dict(base, seq=1, command=21, param1=0.0, param4=0.0),  # NAV_LAND: yaw direction comes back +1
        dict(base, seq=2, command=205, frame=2, param1=-30.0, param2=5.0, param3=90.0, x=0, y=0, z=0.0),
        dict(base, seq=3, command=178, frame=2, param1=1.0, param2=1.25, param3=-1.0, x=0, y=0, z=0.0),
    ])
    assert gcs.upload(items, SYS)[0].type == 0
    got, _ = gcs.download(SYS)
    assert (got[1]["param1"], got[1]["param3"], got[1]["param4"]) == (30.0, -1.0, 1.0)
    assert got[2]["param4"] == 1.0
    assert (got[3]["frame"], got[3]["param1"], got[3]["param2"], got[3]["param3"]) == (0, -30.0, 5.0, 90.0)
    assert (got[4]["frame"], got[4]["param1"], got[4]["param2"], got[4]["param3"]) == (0, 1.0, 1.25, -1.0)


def fence_items(n: int, lat0: float) -> list[dict]:
    return [{"seq": i, "frame": 0, "command": 5001, "current": 0, "autocontinue": 1, "param1": float(n),
             "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": int((lat0 + 0.001 * (i % 2)) * 1e7),
             "y": int((149.16 + 0.001 * (i // 2)) * 1e7), "z": 0.0, "mission_type": 1} for i in range(n)]


def test_fence_upload_is_atomic_but_rally_is_not(vehicle, gcs):
    old = fence_items(4, -35.0)
    assert gcs.upload(old, SYS, mission_type=1)[0].type == 0
    new = fence_items(4, -36.0)
    new[2] = dict(new[2], frame=1)
    assert gcs.upload(new, SYS, mission_type=1)[0].type == 2
    assert [f["x"] for f in vehicle.mission_items(1)] == [f["x"] for f in old]  # untouched
    rally = [{"seq": i, "frame": 6, "command": 5100, "current": 0, "autocontinue": 1, "param1": 0.0, "param2": 0.0,
              "param3": 0.0, "param4": 0.0, "x": -353600000 + 1000 * i, "y": 1491600000, "z": 10.0,
              "mission_type": 2} for i in range(3)]
    assert gcs.upload(rally, SYS, mission_type=2)[0].type == 0
    bad = [dict(r, x=r["x"] + 5000) for r in rally]
    bad[2] = dict(bad[2], frame=0)  # ArduPilot rally points must be relative to home
    assert gcs.upload(bad, SYS, mission_type=2)[0].type == 2
    held = [r["x"] for r in vehicle.mission_items(2)]
    assert held == [bad[0]["x"], bad[1]["x"], rally[2]["x"]]  # written as they came


def test_fence_and_rally_limits_are_the_firmwares_storage():
    """ArduSub on a 16 KiB storage layout (the SITL of §7): 672 bytes of fence, refused at MISSION_COUNT above
    84 items (8 bytes each) and at the end when the polygons need more (2 + 8 per vertex each, after a
    4-byte header: one polygon of at most 83 vertices); a vertex count is a byte; 50 rally points."""
    with MockVehicle(system_id=SYS, flavour="ardupilot") as v, Gcs(v.port) as g:
        assert g.wait_heartbeat() is not None
        assert g.upload(fence_items(85, -35.0), SYS, mission_type=1)[0].type == 4  # NO_SPACE at the count
        assert g.upload(fence_items(83, -35.0), SYS, mission_type=1)[0].type == 0
        ack, requested = g.upload(fence_items(84, -36.0), SYS, mission_type=1)
        assert ack.type == 1 and len(requested) == 84  # ERROR once all came: 678 bytes do not fit
        assert len(v.mission_items(1)) == 83 and v.stats["acks_sent_ERROR"] == 1  # the old fence stays
        bad = [dict(f, param1=300.0) for f in fence_items(4, -35.0)]
        assert g.upload(bad, SYS, mission_type=1)[0].type == 6  # INVALID_PARAM1: the count is a byte
        rally = [{"seq": i, "frame": 6, "command": 5100, "current": 0, "autocontinue": 1, "param1": 0.0,
                  "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": -353600000 + 1000 * i, "y": 1491600000,
                  "z": 10.0, "mission_type": 2} for i in range(51)]
        assert g.upload(rally, SYS, mission_type=2)[0].type == 4
        assert g.upload(rally[:50], SYS, mission_type=2)[0].type == 0


# --- as the real ArduSub SITL answers (observed; ArduPilot's GCS_MAVLINK / MissionItemProtocol) ---------

def test_boot_refusal_says_only_0_items_are_supported():
    with MockVehicle(system_id=SYS, faults=Faults(boot_no_space_s=0.6)) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        g.send(g.mav.mission_count_encode(SYS, 1, 3, 0))
        assert g.recv("MISSION_ACK", timeout=1.0).type == 4  # NO_SPACE
        assert g.recv("STATUSTEXT", timeout=1.0).text == "Only 0 items are supported"


def test_a_request_beyond_the_count_is_invalid_sequence_after_the_count(vehicle, gcs):
    ack, _ = gcs.upload(with_home(waypoints(2)), SYS)
    assert ack.type == 0
    gcs.send(gcs.mav.mission_request_int_encode(SYS, 1, 7, 0))
    count = gcs.recv("MISSION_COUNT", timeout=1.0)
    assert count.count == 3
    assert gcs.recv("MISSION_ACK", timeout=1.0).type == 13  # INVALID_SEQUENCE
    gcs.send(gcs.mav.mission_request_encode(SYS, 1, 7, 0))  # legacy: the ack alone
    assert gcs.recv({"MISSION_COUNT", "MISSION_ACK"}, timeout=1.0).get_type() == "MISSION_ACK"


@pytest.mark.parametrize("strict", [False, True])
def test_an_item_after_the_upload_ended_is_an_error_when_asked_for(strict):
    with MockVehicle(system_id=SYS, stray_item_errors=strict) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        items = with_home(waypoints(2))
        ack, _ = g.upload(items, SYS)
        assert ack.type == 0
        g.send(g.item_message(items[-1], SYS, 0))  # the last item again: the upload is over
        late = g.recv("MISSION_ACK", timeout=0.5)
        assert (late.type if late is not None else None) == (1 if strict else None)  # MAV_MISSION_ERROR
        assert len(v.mission_items()) == 3


def test_fence_and_rally_come_back_with_autocontinue_0(vehicle, gcs):
    poly = [(-35.36, 149.16), (-35.36, 149.17), (-35.37, 149.17)]
    fence = [{"seq": i, "frame": 0, "command": 5001, "current": 0, "autocontinue": 1, "param1": 3.0,
              "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": int(lat * 1e7), "y": int(lon * 1e7), "z": 0.0,
              "mission_type": 1} for i, (lat, lon) in enumerate(poly)]
    rally = [{"seq": 0, "frame": 3, "command": 5100, "current": 0, "autocontinue": 1, "param1": 0.0,
              "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": -353650000, "y": 1491650000, "z": -2.0,
              "mission_type": 2}]
    assert gcs.upload(fence, SYS, mission_type=1)[0].type == 0
    assert gcs.upload(rally, SYS, mission_type=2)[0].type == 0
    assert [g["autocontinue"] for g in gcs.download(SYS, mission_type=1)[0]] == [0, 0, 0]
    assert [g["autocontinue"] for g in gcs.download(SYS, mission_type=2)[0]] == [0]

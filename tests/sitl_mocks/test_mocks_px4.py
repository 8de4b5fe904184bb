"""PX4 flavour: atomic uploads, silent drop of out-of-sequence items, CRC32 opaque ids."""

from __future__ import annotations

import struct

import pytest
from mock_gcs import ack_opaque_id, extension_u32, waypoints

from sitl_mocks import MockVehicle

SYS = 9


def crc32_no_inversion(data: bytes, crc: int = 0) -> int:
    """Bitwise CRC-32 (poly 0xEDB88320) without the pre/post inversion, like PX4's crc32part."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return crc


def px4_plan_crc(items: list[dict]) -> int:
    crc = 0
    for it in items:
        raw = struct.pack("<BHB4fiif", it["frame"], it["command"], it["autocontinue"], it["param1"], it["param2"],
                          it["param3"], it["param4"], it["x"], it["y"], it["z"])
        crc = crc32_no_inversion(raw, crc)
    return crc


@pytest.fixture
def vehicle():
    with MockVehicle(system_id=SYS, flavour="px4", mav_type=11) as v:
        yield v


def test_heartbeat_says_px4_and_the_mav_type(vehicle, gcs):
    hb = gcs.recv("HEARTBEAT", timeout=2.0)
    assert (hb.type, hb.autopilot) == (11, 12)


def test_upload_asks_with_request_int_from_seq0_and_reports_crc32(vehicle, gcs):
    sent = waypoints(250, frame=6)
    ack, requested = gcs.upload(sent, SYS)
    assert ack.type == 0 and requested == list(range(250))
    kinds = {m.get_type() for m in gcs.received if m.get_type().startswith("MISSION_REQUEST")}
    assert kinds == {"MISSION_REQUEST_INT"}
    expected = px4_plan_crc(sent)
    assert ack_opaque_id(ack) == expected != 0
    got, opaque = gcs.download(SYS)
    assert opaque == expected
    assert [(g["x"], g["y"], g["z"]) for g in got] == [(s["x"], s["y"], pytest.approx(s["z"])) for s in sent]
    assert {g["frame"] for g in got} == {6}
    cur = gcs.recv("MISSION_CURRENT", timeout=1.5)
    assert extension_u32(cur, 6, 18) == expected  # MISSION_CURRENT.mission_id


def test_frames_come_back_as_int_frames_and_yaw_wraps(vehicle, gcs):
    items = [dict(waypoints(1)[0], frame=0, param1=2.5, param2=1.5, param3=7.0, param4=-90.0),
             dict(waypoints(2)[1], seq=1, frame=3, current=0)]
    assert gcs.upload(items, SYS)[0].type == 0
    got, _ = gcs.download(SYS)
    assert [g["frame"] for g in got] == [5, 6]
    assert (got[0]["param1"], got[0]["param2"], got[0]["param3"]) == (2.5, 1.5, 0.0)
    assert got[0]["param4"] == pytest.approx(270.0, abs=1e-3)


def test_failed_upload_keeps_the_old_mission(vehicle, gcs):
    old = waypoints(5, lat0=-35.0)
    ack_old, _ = gcs.upload(old, SYS)
    new = waypoints(5, lat0=-36.0)
    new[3] = dict(new[3], frame=10)  # PX4 has no terrain frame in missions
    ack, _ = gcs.upload(new, SYS)
    assert ack.type == 2  # UNSUPPORTED_FRAME
    got, opaque = gcs.download(SYS)
    assert [g["x"] for g in got] == [o["x"] for o in old]
    assert opaque == ack_opaque_id(ack_old)


def test_out_of_sequence_item_is_ignored_silently(vehicle, gcs):
    sent = waypoints(3)
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, 3, 0))
    assert gcs.recv("MISSION_REQUEST_INT", timeout=1.0).seq == 0
    gcs.send(gcs.item_message(sent[2], SYS, 0))
    assert gcs.recv("MISSION_ACK", timeout=0.15) is None  # no ACK at all
    ack, _ = gcs.upload(sent, SYS)  # a second COUNT at seq 0 re-sends the request; the upload proceeds
    assert ack.type == 0
    assert vehicle.stats["out_of_sequence_ignored"] == 1


def test_second_count_after_seq0_is_busy_error(vehicle, gcs):
    sent = waypoints(4)
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, 4, 0))
    gcs.recv("MISSION_REQUEST_INT", timeout=1.0)
    gcs.send(gcs.item_message(sent[0], SYS, 0))
    assert gcs.recv("MISSION_REQUEST_INT", timeout=1.0).seq == 1
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, 4, 0))
    assert gcs.recv("MISSION_ACK", timeout=1.0).type == 1  # ERROR "busy"


def test_repeated_last_item_gets_the_ack_again(vehicle, gcs):
    sent = waypoints(3)
    ack, _ = gcs.upload(sent, SYS)
    gcs.send(gcs.item_message(sent[-1], SYS, 0))
    again = gcs.recv("MISSION_ACK", timeout=1.0)
    assert again.type == 0 and ack_opaque_id(again) == ack_opaque_id(ack)


@pytest.mark.parametrize("item,result", [
    ({"frame": 3, "command": 178}, 3),  # DO_CHANGE_SPEED with a position frame -> UNSUPPORTED
    ({"frame": 3, "command": 5001, "param1": 4.0}, 1),  # fence vertex inside a mission -> ERROR
    ({"frame": 3, "command": 115}, 3),  # CONDITION_YAW: PX4 does not know it
    ({"frame": 4}, 2),  # LOCAL_ENU -> UNSUPPORTED_FRAME
])
def test_px4_refuses_what_px4_refuses(vehicle, gcs, item, result):
    ack, _ = gcs.upload([dict(waypoints(1)[0], **item)], SYS)
    assert ack.type == result


def test_do_commands_in_mission_frame_are_kept(vehicle, gcs):
    speed = {"seq": 1, "frame": 2, "command": 178, "current": 0, "autocontinue": 1, "param1": 1.0, "param2": 2.25,
             "param3": -1.0, "param4": 0.0, "x": 0, "y": 0, "z": 0.0, "mission_type": 0}
    assert gcs.upload([waypoints(1)[0], speed], SYS)[0].type == 0
    got, _ = gcs.download(SYS)
    assert (got[1]["frame"], got[1]["param1"], got[1]["param2"], got[1]["param3"]) == (2, 1.0, 2.25, -1.0)


def test_fence_polygon_needs_three_vertices(vehicle, gcs):
    fence = [{"seq": i, "frame": 0, "command": 5001, "current": 0, "autocontinue": 1, "param1": 2.0,
              "param2": 0.0, "param3": 0.0, "param4": 0.0, "x": -353600000 + i * 1000, "y": 1491600000, "z": 0.0,
              "mission_type": 1} for i in range(2)]
    ack, _ = gcs.upload(fence, SYS, mission_type=1)
    assert ack.type == 1 and ack.mission_type == 1


def test_no_space_above_2000(vehicle, gcs):
    gcs.send(gcs.mav.mission_count_encode(SYS, 1, 2001, 0))
    assert gcs.recv("MISSION_ACK", timeout=1.0).type == 4


def test_count_zero_clears(vehicle, gcs):
    assert gcs.upload(waypoints(3), SYS)[0].type == 0
    ack, _ = gcs.upload([], SYS)
    assert ack.type == 0 and ack_opaque_id(ack) == 0
    assert gcs.download(SYS)[0] == []

"""Faults (seeded, reproducible), MAVLink 2 signing, and the JSON store."""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import time

import numpy as np
import pytest
from mock_gcs import Gcs, waypoints
from stepped_loop import SteppedLoop, waiting

from sitl_mocks import Faults, MockFleet, MockVehicle
from sitl_mocks.faults import DOWN, UP, FaultInjector

KEY = bytes(range(32))


def fake_packets(n: int) -> list[bytes]:
    return [bytes([0xFD, 4, 0, 0, i % 256, 1, 1, 76, 0, 0]) + struct.pack("<I", i) + b"\0\0" for i in range(n)]


def test_injector_is_reproducible_and_depends_on_the_key():
    f = Faults(loss_up=0.3, duplicate=0.1, jitter_s=0.01)
    packets = fake_packets(2000)
    a = [FaultInjector(f, b"k" * 16).plan(UP, p) for p in packets]
    b = [FaultInjector(f, b"k" * 16).plan(UP, p) for p in packets]
    c = [FaultInjector(f, b"j" * 16).plan(UP, p) for p in packets]
    assert a == b and a != c


def test_decisions_ignore_the_mavlink_sequence_byte():
    f = Faults(loss_down=0.5)
    p = fake_packets(1)[0]
    other_seq = p[:4] + bytes([200]) + p[5:]
    assert FaultInjector(f, b"k" * 16).plan(DOWN, p) == FaultInjector(f, b"k" * 16).plan(DOWN, other_seq)


def test_loss_rate_matches_the_probability():
    n, p = 20000, 0.2
    inj = FaultInjector(Faults(loss_up=p, loss_down=0.0), b"s" * 16)
    lost = sum(not inj.plan(UP, pkt) for pkt in fake_packets(n))
    sigma = math.sqrt(n * p * (1 - p))
    assert abs(lost - n * p) < 4 * sigma
    assert all(FaultInjector(Faults(loss_up=p), b"s" * 16).plan(DOWN, pkt) for pkt in fake_packets(200))


def test_faults_validate():
    with pytest.raises(ValueError):
        Faults(loss_up=1.5)
    with pytest.raises(ValueError):
        Faults(delay_s=-1)


def lossy_run(seed: int) -> tuple[list[int], int]:
    """Send 40 distinct commands once each through 30 % uplink loss; which ones got an ACK?"""
    with MockFleet(n=2, seed=seed, per_vehicle_faults={1: Faults(loss_up=0.3)}) as fleet:
        v = fleet.vehicles[1]
        with Gcs(v.port) as g:
            answered = set()
            for i in range(40):
                g.send(g.mav.command_long_encode(v.system_id, 1, 31000 + i, 0, 0, 0, 0, 0, 0, 0, 0))
                ack = g.recv("COMMAND_ACK", timeout=0.03)
                if ack is not None:
                    answered.add(ack.command - 31000)
            while (ack := g.recv("COMMAND_ACK", timeout=0.3)) is not None:  # late ones on a busy machine
                answered.add(ack.command - 31000)
            return sorted(answered), v.stats["dropped_in"]


def test_loss_on_the_network_is_reproducible_from_the_seed():
    a, dropped_a = lossy_run(7)
    b, dropped_b = lossy_run(7)
    c, _ = lossy_run(8)
    assert a == b and dropped_a == dropped_b == 40 - len(a)
    assert 0 < len(a) < 40
    assert a != c


def test_duplicate_and_delay():
    """0.15 s each way, every packet twice: on the vehicle's clock, an answer comes 0.3 s after the question."""
    loop = SteppedLoop()
    with MockVehicle(system_id=4, faults=Faults(duplicate=1.0, delay_s=0.15), loop=loop) as v, Gcs(v.port) as g:
        loop.advance(1.5)  # past the heartbeat of t = 1 s, which had nobody to go to
        g.heartbeat()
        loop.advance(0.29)
        assert waiting(g, "HEARTBEAT") == []  # still on its way in or out
        loop.advance(0.02)
        assert len(waiting(g, "HEARTBEAT")) >= 2  # the greeting, twice
        g.send(g.mav.command_long_encode(4, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0))
        loop.advance(0.29)
        assert waiting(g, "COMMAND_ACK") == []
        loop.advance(0.02)
        acks = waiting(g, "COMMAND_ACK")
        # the command arrived twice and each answer went out twice
        assert len(acks) == 4 and all(a.command == 31999 for a in acks)
        assert v.stats["duplicated_in"] >= 2 and v.stats["duplicated_out"] >= 4


def test_reorder_lets_later_packets_overtake():
    with MockVehicle(system_id=4, faults=Faults(reorder=0.4, reorder_hold_s=0.05), seed=2) as v, Gcs(v.port) as g:
        g.heartbeat()
        g.recv("HEARTBEAT", timeout=1.0)
        for i in range(30):
            g.send(g.mav.command_long_encode(4, 1, 31000 + i, 0, 0, 0, 0, 0, 0, 0, 0))
        order = []
        t0 = time.monotonic()
        while len(order) < 30 and time.monotonic() - t0 < 3.0:
            ack = g.recv("COMMAND_ACK", timeout=0.2)
            if ack is not None:
                order.append(ack.command - 31000)
        assert sorted(order) == list(range(30))  # nothing lost
        assert order != sorted(order)  # but not in the order sent


def test_upload_survives_loss_both_ways_px4():
    faults = Faults(loss_up=0.15, loss_down=0.15, jitter_s=0.005)
    with MockVehicle(system_id=4, flavour="px4", faults=faults, seed=3, rerequest_s=0.05) as v, Gcs(v.port) as g:
        assert g.wait_heartbeat(5.0) is not None
        sent = waypoints(50)
        ack = None
        for _ in range(5):
            ack, _ = g.upload(sent, 4, timeout=4.0)
            if ack is not None and ack.type == 0:
                break
            if ack is None and v.upload_log and v.upload_log[-1]["result"] == 0:
                break  # the vehicle accepted; only the final ACK was lost
        assert [it["x"] for it in v.mission_items()] == [s["x"] for s in sent]
        assert v.stats["dropped_in"] > 0 and v.stats["dropped_out"] > 0 and v.stats["rerequests"] > 0


def test_reboot_mid_upload_forgets_the_transfer():
    with MockVehicle(system_id=4, faults=Faults(reboot_after_items=10, reboot_downtime_s=0.5)) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        sent = [dict(waypoints(1)[0], seq=0, current=0)] + [dict(it, seq=it["seq"] + 1) for it in waypoints(40)]
        ack, requested = g.upload(sent, 4, timeout=0.8)
        assert ack is None and requested == list(range(10))
        assert v.stats["reboots"] == 1
        time.sleep(0.3)
        assert g.wait_heartbeat(2.0) is not None  # back up
        ack, _ = g.upload(sent, 4, timeout=5.0)  # fires once: the retry goes through
        assert ack.type == 0 and len(v.mission_items()) == 41


def test_reboot_keeps_the_old_px4_mission():
    old = waypoints(5, lat0=-30.0)
    with MockVehicle(system_id=4, flavour="px4") as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        assert g.upload(old, 4)[0].type == 0
        v.set_faults(Faults(reboot_after_items=3, reboot_downtime_s=0.2))
        ack, _ = g.upload(waypoints(20), 4, timeout=1.0)
        assert ack is None
        assert [it["x"] for it in v.mission_items()] == [o["x"] for o in old]


def test_silent_vehicle_sends_nothing():
    with MockVehicle(system_id=4, faults=Faults(silent=True)) as v, Gcs(v.port) as g:
        assert g.wait_heartbeat(0.8) is None
        assert v.stats["ignored_while_silent"] >= 1


def test_silent_after_items():
    with MockVehicle(system_id=4, faults=Faults(silent_after_items=5)) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        ack, requested = g.upload(waypoints(20), 4, timeout=1.0)
        assert ack is None and requested == list(range(5))


def verify_signature(buf: bytes, key: bytes) -> bool:
    return hashlib.sha256(key + buf[:-6]).digest()[:6] == buf[-6:]


def test_signed_vehicle_ignores_unsigned_and_wrongly_signed_and_signs_its_own():
    with MockVehicle(system_id=5, signing_key=KEY.hex()) as v:
        with Gcs(v.port) as plain:
            plain.heartbeat()
            # as SITL's UDP port, it sends to whoever sent it bytes: its (signed) heartbeat comes ...
            hb = plain.recv("HEARTBEAT", timeout=1.5)
            assert hb is not None and bytes(hb.get_msgbuf())[2] & 0x01
            plain.send(plain.mav.mission_request_list_encode(5, 1, 0))
            assert plain.recv("MISSION_COUNT", timeout=0.6) is None  # ... but nothing unsigned is obeyed
        with Gcs(v.port, key=bytes(32)) as wrong:
            wrong.heartbeat()
            assert wrong.recv(timeout=0.6) is None
        with Gcs(v.port, key=KEY) as right:
            hb = right.wait_heartbeat()
            assert hb is not None
            raw = bytes(hb.get_msgbuf())
            assert raw[2] & 0x01 and verify_signature(raw, KEY)
            ack, _ = right.upload([dict(waypoints(1)[0], seq=0, current=0)] + waypoints(3, seq0=1), 5)
            assert ack.type == 0
        stats = v.stats
        assert stats["unsigned_rejected"] >= 1 and stats["bad_signature"] >= 1


def test_signing_key_must_be_32_bytes():
    with pytest.raises(ValueError):
        MockVehicle(system_id=1, signing_key="abcd")


def test_store_json_holds_exactly_what_arrived(tmp_path):
    with MockVehicle(system_id=6, flavour="px4", store_dir=tmp_path) as v, Gcs(v.port) as g:
        g.wait_heartbeat()
        sent = waypoints(30)
        sent[4] = dict(sent[4], param1=float("nan"))
        assert g.upload(sent, 6)[0].type == 0
        path = tmp_path / "vehicle-6.json"
        data = json.loads(path.read_text())
        assert data["system_id"] == 6 and data["flavour"] == "px4"
        assert [(i["x"], i["y"]) for i in data["mission"]["items"]] == [(s["x"], s["y"]) for s in sent]
        assert data["mission"]["items"][4]["param1"] == "nan"
        assert data["uploads"][-1]["result_name"] == "ACCEPTED" and data["uploads"][-1]["count"] == 30
    assert sorted(os.listdir(tmp_path)) == ["vehicle-6.json"]  # no temporary files left


def test_seeded_fleet_rngs_are_independent_of_global_state():
    np.random.seed(0)
    with MockFleet(n=3, seed=11) as a:
        uids = [v.uid for v in a]
    np.random.seed(99)
    with MockFleet(n=3, seed=11) as b:
        assert uids == [v.uid for v in b]

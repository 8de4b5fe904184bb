"""Uploads to sitl_mocks vehicles: a full fleet, faults, refusals, identity problems, signing, both backends.

Every "it worked" is checked against the mock's own store (``holds_plan``),
not only against dispatch's read-back.
"""

from __future__ import annotations

import socket
import time
from collections import Counter

import numpy as np
import pytest

from dispatch import Fleet, VehicleLink, clear_fleet, upload_fleet
from dispatch_helpers import FENCE, MISSION, RALLY, fleet_of, holds_plan, make_mission, store_difference
from missionplan.mission import Autopilot
from sitl_mocks import Faults, MockFleet, MockVehicle

FAST = dict(adaptive=True, timeout=0.5, heartbeat_timeout=3.0)


def test_sixteen_vehicles_500_items_with_fence_and_rally():
    rng = np.random.default_rng(7)
    missions = {f"uuv{k + 1}": make_mission(500, rng, fence=k % 2 == 0, rally=2 if k % 4 == 0 else 0)
                for k in range(16)}
    with MockFleet(n=16, seed=3) as mocks:
        fleet = fleet_of(mocks.vehicles)
        report = upload_fleet(missions, fleet, **FAST)
        assert report.ok, [v.line() for v in report.failed()]
        for v, mock in zip(fleet.vehicles, mocks.vehicles):
            r = report.by_name()[v.name]
            m = missions[v.name]
            assert r.verified and (r.mission_items, r.wire_items) == (500, 501) and r.system_id == mock.system_id
            assert r.bytes_sent > 500 * 35 and r.bytes_received > 500 * 30 and r.seconds > 0
            assert holds_plan(mock, m)  # its own plan, not a neighbour's
            # rather than wait for its 1 Hz heartbeat, we asked for one; the adaptive timer probed the link
            assert mock.stats["command_512"] >= 1 and mock.stats["timesync_answered"] >= 1
            assert r.fence == ("verified" if m.fence_polygons else "cleared")
            assert r.rally == ("verified" if m.rally_points else "cleared")
            assert len(mock.mission_items(2)) == len(m.rally_points)
            assert (len(mock.mission_items(1)) > 0) == bool(m.fence_polygons)


def test_a_plan_without_fence_or_rally_clears_the_old_ones():
    """The plan is the vehicle's whole state (as in QGroundControl): an old fence from another area must go."""
    rng = np.random.default_rng(17)
    for flavour in ("ardupilot", "px4"):
        autopilot = Autopilot.PX4 if flavour == "px4" else Autopilot.ARDUPILOT
        with MockFleet(n=1, flavour=flavour, seed=2) as mocks:
            fleet = fleet_of(mocks.vehicles)
            old = make_mission(20, rng, fence=True, rally=3, autopilot=autopilot)
            assert upload_fleet({"uuv1": old}, fleet, **FAST).ok
            assert mocks.vehicles[0].mission_items(1) and len(mocks.vehicles[0].mission_items(2)) == 3
            new = make_mission(25, rng, autopilot=autopilot)
            r = upload_fleet({"uuv1": new}, fleet, **FAST).vehicles[0]
            assert r.ok and r.fence == "cleared" and r.rally == "cleared", r.line()
            assert mocks.vehicles[0].mission_items(1) == [] and mocks.vehicles[0].mission_items(2) == []
            assert holds_plan(mocks.vehicles[0], new)


def test_px4_fleet_has_no_home_item():
    rng = np.random.default_rng(8)
    missions = {f"uuv{k + 1}": make_mission(120, rng, autopilot=Autopilot.PX4, fence=True) for k in range(3)}
    with MockFleet(n=3, flavour="px4", seed=4) as mocks:
        report = upload_fleet(missions, fleet_of(mocks.vehicles), **FAST)
        assert report.ok, [v.line() for v in report.failed()]
        for name, mock in zip(missions, mocks.vehicles):
            r = report.by_name()[name]
            assert r.mission_items == r.wire_items == 120  # PX4: no home item
            assert holds_plan(mock, missions[name])


def test_200_seeded_fault_trials_never_report_a_wrong_vehicle_as_done():
    """10 % loss each way plus duplication and reordering (and a few reboots mid-upload), 100
    vehicles x 2 rounds, each plan with a mission, a fence (polygons and a circle) and rally points.

    Every vehicle of every round is judged from the mock's own store (``store_difference``, every
    stored field): a vehicle reported ok holds exactly that round's plan; a part reported
    verified (mission, fence, rally) is on the vehicle as planned; a vehicle that holds anything
    else is reported failed, with a reason."""
    n_vehicles, rounds = 100, 2
    rng = np.random.default_rng(2026)
    faults = {}
    for k in range(n_vehicles):
        faults[k] = Faults(loss_up=0.1, loss_down=0.1, duplicate=0.1, reorder=0.1,
                           reboot_after_items=int(rng.integers(3, 12)) if k % 10 == 9 else None,
                           reboot_downtime_s=0.3)
    judged = Counter()
    with MockFleet(n=n_vehicles, seed=11, per_vehicle_faults=faults) as mocks:
        fleet = fleet_of(mocks.vehicles)
        for _ in range(rounds):
            missions = {v.name: make_mission(15, rng, fence=True, rally=2) for v in fleet.vehicles}
            report = upload_fleet(missions, fleet, adaptive=True, timeout=0.3, retries=8, heartbeat_timeout=3.0)
            assert sorted(report.by_name()) == sorted(missions)  # a report for every vehicle
            for v, mock in zip(fleet.vehicles, mocks.vehicles):
                r = report.by_name()[v.name]
                diff = {t: store_difference(mock, missions[v.name], t) for t in (MISSION, FENCE, RALLY)}
                claims = {MISSION: r.verified, FENCE: r.fence == "verified", RALLY: r.rally == "verified"}
                for t, claimed in claims.items():
                    assert not claimed or diff[t] is None, (v.name, r.line(), diff[t])
                if r.ok:
                    assert all(claims.values()), r.line()
                else:
                    assert r.reason, r.line()  # a failed vehicle says why
                judged["ok" if r.ok else "failed"] += 1
                judged["holds its plan" if not any(diff.values()) else "holds something else"] += 1
        stats = [m.stats for m in mocks.vehicles]
    # the faults really happened (counted by the mocks), and the judge saw both outcomes of a transfer
    for key in ("dropped_in", "dropped_out", "duplicated_in", "duplicated_out", "delayed_in", "delayed_out",
                "reboots"):
        assert sum(st[key] for st in stats) > 0, key
    assert judged["ok"] > 0 and judged["holds its plan"] > 0, judged
    assert sum(st["uploads_accepted"] for st in stats) > 0


def test_reboot_silence_and_refusal_fail_only_their_vehicle():
    rng = np.random.default_rng(9)
    per = {1: Faults(reboot_after_items=40, reboot_downtime_s=0.5), 2: Faults(silent=True),
           3: Faults(refuse=14), 4: Faults(boot_no_space_s=60.0), 5: Faults(silent_after_items=10)}
    with MockFleet(n=7, seed=5, per_vehicle_faults=per) as mocks:
        fleet = fleet_of(mocks.vehicles)
        missions = {v.name: make_mission(100, rng) for v in fleet.vehicles}
        report = upload_fleet(missions, fleet, adaptive=True, timeout=0.3, heartbeat_timeout=2.0)
        by = report.by_name()
        assert by["uuv1"].ok and by["uuv7"].ok
        assert holds_plan(mocks.vehicles[0], missions["uuv1"]) and holds_plan(mocks.vehicles[6], missions["uuv7"])
        assert not by["uuv2"].ok and "timeout at item" in by["uuv2"].reason
        assert not by["uuv3"].ok and "no heartbeat from system 3" in by["uuv3"].reason
        assert not by["uuv4"].ok and "MAV_MISSION_DENIED" in by["uuv4"].reason
        # NO_SPACE right after boot: said so, with the option that rides it out
        assert not by["uuv5"].ok and "NO_SPACE" in by["uuv5"].reason and "after the vehicle booted" in \
            by["uuv5"].reason and "--boot-wait" in by["uuv5"].reason
        assert not by["uuv6"].ok and "timeout at item" in by["uuv6"].reason
        assert not report.ok and len(report.failed()) == 5


def test_a_reboot_seen_in_the_vehicle_clock_is_named():
    """A slow link, so the vehicle's telemetry clock is seen before it restarts at item 300."""
    rng = np.random.default_rng(19)
    faults = Faults(delay_s=0.002, reboot_after_items=300, reboot_downtime_s=0.5)
    with MockFleet(n=1, seed=5, faults=faults) as mocks:
        report = upload_fleet({"uuv1": make_mission(400, rng)}, fleet_of(mocks.vehicles), **FAST)
        r = report.vehicles[0]
        assert not r.ok and "rebooted during the transfer" in r.reason and "timeout at item 300" in r.reason


def test_boot_wait_rides_out_no_space_after_boot():
    rng = np.random.default_rng(20)
    with MockFleet(n=1, seed=1, faults=Faults(boot_no_space_s=1.5)) as mocks:
        m = make_mission(30, rng)
        report = upload_fleet({"uuv1": m}, fleet_of(mocks.vehicles), boot_wait=6.0, **FAST)
        assert report.ok, report.vehicles[0].line()
        assert holds_plan(mocks.vehicles[0], m)


def test_wrong_firmware_is_refused_before_upload():
    rng = np.random.default_rng(2)
    with MockFleet(n=1, flavour="px4", seed=1) as mocks:
        report = upload_fleet({"uuv1": make_mission(20, rng, autopilot=Autopilot.ARDUPILOT)},
                              fleet_of(mocks.vehicles), **FAST)
        r = report.vehicles[0]
        assert not r.ok and "wrong firmware" in r.reason and "PX4" in r.reason
        assert mocks.vehicles[0].mission_items(0) == []  # nothing was sent


def test_vehicle_without_fence_support_is_reported_not_failed():
    rng = np.random.default_rng(3)
    with MockFleet(n=1, seed=1, supports_fence_rally=False) as mocks:
        m = make_mission(30, rng, fence=True, rally=2)
        report = upload_fleet({"uuv1": m}, fleet_of(mocks.vehicles), **FAST)
        r = report.vehicles[0]
        assert r.ok and r.verified and r.fence == "unsupported" and r.rally == "unsupported"
        assert any("fence not supported" in n for n in r.notes)
        assert holds_plan(mocks.vehicles[0], m.__class__(items=m.items, home=m.home))
        bare = upload_fleet({"uuv1": make_mission(10, rng)}, fleet_of(mocks.vehicles), **FAST).vehicles[0]
        assert bare.ok and bare.fence == "none" and bare.rally == "none" and not bare.notes, bare.line()


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_vehicles_sharing_one_listening_port_are_told_apart_by_sysid():
    rng = np.random.default_rng(4)
    port = _free_port()
    mocks = [MockVehicle(system_id=s, gcs_address=("127.0.0.1", port), seed=s) for s in (11, 12, 13)]
    for m in mocks:
        m.start()
    try:
        fleet = Fleet(tuple(VehicleLink(f"uuv{s}", f"udpin:127.0.0.1:{port}", s) for s in (11, 12, 13)))
        missions = {v.name: make_mission(150, rng) for v in fleet.vehicles}
        report = upload_fleet(missions, fleet, **FAST)
        assert report.ok, [v.line() for v in report.failed()]
        for v, m in zip(fleet.vehicles, mocks):
            assert holds_plan(m, missions[v.name])
    finally:
        for m in mocks:
            m.stop()


def test_two_vehicles_with_one_sysid_on_a_link_fail_as_a_clash():
    rng = np.random.default_rng(5)
    port = _free_port()
    mocks = [MockVehicle(system_id=21, gcs_address=("127.0.0.1", port), seed=s) for s in (1, 2)]
    for m in mocks:
        m.start()
    try:
        fleet = Fleet((VehicleLink("uuv1", f"udpin:127.0.0.1:{port}", 21),))
        report = upload_fleet({"uuv1": make_mission(150, rng)}, fleet, **FAST)
        r = report.vehicles[0]
        assert not r.ok and "system id clash" in r.reason
    finally:
        for m in mocks:
            m.stop()


def test_same_sysid_on_two_links_is_a_warning():
    rng = np.random.default_rng(6)
    with MockFleet(n=1, seed=1, system_id_base=30) as a, MockFleet(n=1, seed=2, system_id_base=30) as b:
        fleet = Fleet((VehicleLink("uuv1", a.vehicles[0].connection, 30),
                       VehicleLink("uuv2", b.vehicles[0].connection, 30)))
        missions = {"uuv1": make_mission(20, rng), "uuv2": make_mission(20, rng)}
        report = upload_fleet(missions, fleet, **FAST)
        assert report.ok
        assert any("system id 30 answers on 2 links" in w for w in report.warnings)
        assert holds_plan(a.vehicles[0], missions["uuv1"]) and holds_plan(b.vehicles[0], missions["uuv2"])


def test_signing():
    rng = np.random.default_rng(7)
    key = bytes(range(32))
    with MockFleet(n=2, seed=1, signing_key=key) as mocks:
        m = make_mission(40, rng)
        good = upload_fleet({"uuv1": m}, fleet_of(mocks.vehicles[:1], signing_key=key), **FAST)
        assert good.ok and holds_plan(mocks.vehicles[0], m)
        wrong = upload_fleet({"uuv2": m}, fleet_of(mocks.vehicles[1:], ["uuv2"], signing_key=bytes(32)),
                             adaptive=True, timeout=0.2, retries=2, heartbeat_timeout=0.8)
        assert not wrong.ok and "no heartbeat" in wrong.vehicles[0].reason  # its signatures do not check out
        unsigned = upload_fleet({"uuv2": m}, fleet_of(mocks.vehicles[1:], ["uuv2"]), adaptive=True, timeout=0.2,
                                retries=2, heartbeat_timeout=0.8)
        assert not unsigned.ok and "signs its frames" in unsigned.vehicles[0].reason  # it ignores unsigned us
        assert mocks.vehicles[1].mission_items(0)[1:] == []


def test_start_sets_the_mission_running():
    rng = np.random.default_rng(8)
    with MockFleet(n=2, seed=1) as mocks:
        missions = {"uuv1": make_mission(20, rng), "uuv2": make_mission(20, rng)}
        report = upload_fleet(missions, fleet_of(mocks.vehicles), start=True, **FAST)
        assert report.ok and all(v.started for v in report.vehicles), [v.line() for v in report.vehicles]
        for mock in mocks.vehicles:
            assert mock.wait_for(lambda v: v.mission_state == 3, timeout=3.0)  # MISSION_STATE_ACTIVE
        # ArduPilot refuses MISSION_CLEAR_ALL while running; clear falls back to an empty upload
        assert clear_fleet(fleet_of(mocks.vehicles), heartbeat_timeout=3.0) == {"uuv1": "", "uuv2": ""}
        assert all(len(m.mission_items(0)) <= 1 for m in mocks.vehicles)  # at most home


def test_lossy_fixed_timeout_defaults_still_verify():
    """QGroundControl's 1.5 s / 5 retries, no adaptive timer, on a link losing 5 % each way."""
    rng = np.random.default_rng(9)
    with MockFleet(n=2, seed=5, faults=Faults(loss_up=0.05, loss_down=0.05)) as mocks:
        missions = {"uuv1": make_mission(12, rng), "uuv2": make_mission(12, rng)}
        report = upload_fleet(missions, fleet_of(mocks.vehicles))
        assert report.ok, [v.line() for v in report.failed()]
        assert all(holds_plan(m, missions[n]) for n, m in zip(missions, mocks.vehicles))


def test_mavsdk_backend_against_mocks():
    pytest.importorskip("mavsdk")
    rng = np.random.default_rng(10)
    with MockFleet(n=3, seed=2) as mocks:
        missions = {f"uuv{k + 1}": make_mission(120, rng, fence=k == 0) for k in range(3)}
        report = upload_fleet(missions, fleet_of(mocks.vehicles), backend="mavsdk", timeout=0.5,
                              heartbeat_timeout=3.0)
        assert report.ok, [v.line() for v in report.failed()]
        assert report.backend == "mavsdk"
        for name, mock in zip(missions, mocks.vehicles):
            assert holds_plan(mock, missions[name])
            assert report.by_name()[name].bytes_sent > 120 * 35


def test_mavsdk_backend_signs_through_the_bridge():
    """MAVSDK cannot sign; the hub signs its frames. The mock checks every signature with the key."""
    pytest.importorskip("mavsdk")
    rng = np.random.default_rng(12)
    key = bytes(range(1, 33))
    with MockFleet(n=2, seed=3, signing_key=key) as mocks:
        m = make_mission(60, rng, fence=True)
        good = upload_fleet({"uuv1": m}, fleet_of(mocks.vehicles[:1], signing_key=key), backend="mavsdk",
                            timeout=1.0, heartbeat_timeout=3.0)  # no loss: a long timeout costs nothing
        stats = mocks.vehicles[0].stats
        assert good.ok, (good.vehicles[0].line(), dict(stats))
        assert holds_plan(mocks.vehicles[0], m) and mocks.vehicles[0].mission_items(1)
        assert stats["bad_signature"] == 0 and stats["unsigned_rejected"] == 0 and stats["msgs_in"] > 120, \
            dict(stats)
        wrong = upload_fleet({"uuv2": m}, fleet_of(mocks.vehicles[1:], ["uuv2"], signing_key=bytes(32)),
                             backend="mavsdk", timeout=0.2, retries=2, heartbeat_timeout=0.8)
        assert not wrong.ok and mocks.vehicles[1].mission_items(0)[1:] == []
        assert mocks.vehicles[1].stats["bad_signature"] > 0


def test_mavsdk_backend_counts_what_mavsdk_sent_again_and_clears_old_fences():
    pytest.importorskip("mavsdk")
    rng = np.random.default_rng(13)
    # MAVSDK gives up after a few of its timeouts; the mock re-requests a lost item well before that
    with MockFleet(n=1, seed=4, faults=Faults(loss_up=0.05, loss_down=0.05), rerequest_s=0.15) as mocks:
        fleet = fleet_of(mocks.vehicles)
        first = upload_fleet({"uuv1": make_mission(60, rng, fence=True, rally=2)}, fleet, backend="mavsdk",
                             timeout=0.4, heartbeat_timeout=3.0)
        r = first.vehicles[0]
        assert r.ok, r.line()
        # 5 % loss each way over ~130 exchanges: MAVSDK must have sent some items or requests again
        stats = mocks.vehicles[0].stats
        assert r.retries > 0 and stats["dropped_in"] + stats["dropped_out"] > 0
        second = upload_fleet({"uuv1": make_mission(30, rng)}, fleet, backend="mavsdk", timeout=0.4,
                              heartbeat_timeout=3.0).vehicles[0]
        assert second.ok and second.fence == "cleared" and second.rally == "cleared", second.line()
        assert mocks.vehicles[0].mission_items(1) == [] and mocks.vehicles[0].mission_items(2) == []


def test_mavsdk_backend_refuses_the_adaptive_timer():
    pytest.importorskip("mavsdk")
    from dispatch.fleet import FleetFileError

    fleet = Fleet((VehicleLink("uuv1", "udpout:127.0.0.1:9", 1),))
    with pytest.raises(FleetFileError, match="--adaptive"):
        upload_fleet({"uuv1": make_mission(3, np.random.default_rng(1))}, fleet, backend="mavsdk", adaptive=True)


def test_tcp_link(tmp_path):
    """``tcp:`` through a relay in front of a mock vehicle (the mocks speak UDP)."""
    import selectors
    import threading

    rng = np.random.default_rng(21)
    with MockFleet(n=1, seed=3) as mocks:
        mock = mocks.vehicles[0]
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        port = server.getsockname()[1]
        stop = threading.Event()

        def relay():
            conn, _ = server.accept()
            udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            udp.connect(("127.0.0.1", mock.port))
            sel = selectors.DefaultSelector()
            sel.register(conn, selectors.EVENT_READ, "tcp")
            sel.register(udp, selectors.EVENT_READ, "udp")
            parser = __import__("pymavlink.dialects.v20.common", fromlist=["MAVLink"]).MAVLink(None)
            while not stop.is_set():
                for key, _ in sel.select(0.05):
                    if key.data == "udp":
                        conn.sendall(udp.recv(65535))
                    else:
                        try:
                            data = conn.recv(65535)
                        except ConnectionResetError:  # the uploader closed with our answer unread
                            data = b""
                        if not data:
                            return
                        for msg in parser.parse_buffer(data) or []:  # one datagram per frame
                            udp.send(bytes(msg.get_msgbuf()))
            conn.close()
            udp.close()

        t = threading.Thread(target=relay, daemon=True)
        t.start()
        try:
            m = make_mission(60, rng)
            fleet = Fleet((VehicleLink("uuv1", f"tcp:127.0.0.1:{port}", mock.system_id),))
            report = upload_fleet({"uuv1": m}, fleet, **FAST)
            assert report.ok, report.vehicles[0].line()
            assert holds_plan(mock, m)
        finally:
            stop.set()
            t.join(timeout=3)
            server.close()


def test_adaptive_timeout_learns_a_slow_link():
    """A 60 ms round trip: a fixed 35 ms timeout resends nearly every item, the adaptive one settles."""
    rng = np.random.default_rng(22)
    with MockFleet(n=2, seed=1, faults=Faults(delay_s=0.03)) as mocks:
        missions = {"uuv1": make_mission(8, rng), "uuv2": make_mission(8, rng)}
        fixed = upload_fleet({"uuv1": missions["uuv1"]}, fleet_of(mocks.vehicles[:1]), timeout=0.035, retries=5,
                             heartbeat_timeout=3.0)
        adaptive = upload_fleet({"uuv2": missions["uuv2"]}, fleet_of(mocks.vehicles[1:], ["uuv2"]), adaptive=True,
                                heartbeat_timeout=3.0)
        assert fixed.ok and adaptive.ok
        assert holds_plan(mocks.vehicles[0], missions["uuv1"]) and holds_plan(mocks.vehicles[1], missions["uuv2"])
        assert fixed.vehicles[0].retries >= 8 and adaptive.vehicles[0].retries <= 2, (
            fixed.vehicles[0].retries, adaptive.vehicles[0].retries)


class RequestCountingRelay:
    """A UDP relay between the ground station and one mock that keeps count of the item requests
    in flight: requested on their way up, not yet answered on their way down.  Counted from the
    order in which the datagrams reach the relay's one socket, so a loaded machine changes nothing."""

    def __init__(self, vehicle_port: int):
        import threading

        from pymavlink.dialects.v20 import common as mavlink2

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.gcs = None
        self.up, self.down = mavlink2.MAVLink(None), mavlink2.MAVLink(None)
        self.outstanding: set[int] = set()
        self.most_in_flight = 0
        self.requests = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            up = addr != self.vehicle
            for msg in (self.up if up else self.down).parse_buffer(data) or []:
                kind = msg.get_type()
                if up and kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    self.requests += 1
                    self.outstanding.add(msg.seq)
                    self.most_in_flight = max(self.most_in_flight, len(self.outstanding))
                elif not up and kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                    self.outstanding.discard(msg.seq)
            if up:
                self.gcs = addr
                self.sock.sendto(data, self.vehicle)
            elif self.gcs is not None:
                self.sock.sendto(data, self.gcs)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(3)
        self.sock.close()


def test_read_back_keeps_requests_in_flight_on_ardupilot_only():
    """ArduPilot answers item requests in any order, so the read-back keeps five in flight (on a
    50 ms round trip, 20 items take about 0.2 s instead of 1 s); PX4 aborts a download on an
    out-of-order request, so it gets one at a time (and must not complain).  Counted between the two."""
    from dispatch import download_fleet

    rng = np.random.default_rng(21)
    in_flight = {}
    for flavour in ("ardupilot", "px4"):
        autopilot = Autopilot.PX4 if flavour == "px4" else Autopilot.ARDUPILOT
        with MockFleet(n=1, flavour=flavour, seed=6) as mocks:
            mock = mocks.vehicles[0]
            m = make_mission(20, rng, autopilot=autopilot)
            assert upload_fleet({"uuv1": m}, fleet_of(mocks.vehicles), **FAST).ok
            mock.set_faults(Faults(delay_s=0.025))
            relay = RequestCountingRelay(mock.port)
            try:
                through = Fleet((VehicleLink("uuv1", f"udpout:127.0.0.1:{relay.port}", mock.system_id),))
                got, failures = download_fleet(through, adaptive=True, heartbeat_timeout=3.0)
            finally:
                relay.close()
            assert not failures and [i.x for i in got["uuv1"].items] == pytest.approx([i.x for i in m.items])
            assert relay.requests >= len(mock.mission_items())  # every item was asked for through the relay
            assert mock.stats["acks_sent_ERROR"] == 0
            in_flight[flavour] = relay.most_in_flight
    assert in_flight == {"ardupilot": 5, "px4": 1}


def test_read_back_outlives_errors_for_items_sent_after_the_upload_ended():
    """ArduPilot answers an item that comes after its upload ended (every one is duplicated here)
    with MISSION_ACK ERROR; those answers reach the read-back that follows, which must not take them
    for its own."""
    rng = np.random.default_rng(5)
    mission = make_mission(12, rng, fence=True, rally=1)
    with MockVehicle(system_id=1, stray_item_errors=True, faults=Faults(duplicate=1.0), seed=3) as mock:
        report = upload_fleet({"uuv1": mission}, Fleet((VehicleLink("uuv1", mock.connection, 1),)), timeout=0.5)
        r = report.vehicles[0]
        assert r.ok and (r.mission, r.fence, r.rally) == ("verified", "verified", "verified"), r.line()
        assert mock.stats["items_without_transfer"] > 0  # there were such answers
        assert holds_plan(mock, mission)


def test_read_back_ignores_a_vehicle_with_the_same_sysid_sending_to_our_port():
    """benchmarks/upload_lossy.py, adaptive row: "item 58 differs", the vehicle holding the right plan.  The
    item was the previous row's plan for that system id, from the previous row's mocks: a udpout
    socket was given a port that a closed ground station had used, and a vehicle of the same system
    id, still sending there, was taken for ours (its heartbeat even became where we sent).  Here the
    stranger is told our port outright: on udpout only the address we send to is the vehicle."""
    from dispatch.jobs import run_jobs
    from dispatch.protocol import MissionClient
    from dispatch.transport import Hub

    rng = np.random.default_rng(41)
    with MockVehicle(system_id=7, seed=1) as ours:
        link = VehicleLink("uuv7", ours.connection, 7)
        mission = make_mission(120, rng)
        assert upload_fleet({"uuv7": mission}, Fleet((link,)), **FAST).ok
        hub = Hub()  # polled here, by this thread only
        try:
            ch = hub.channel(link)
            port = ch.link.sock.getsockname()[1]
            with MockVehicle(system_id=7, seed=2, gcs_address=("127.0.0.1", port)) as stranger:
                other = make_mission(120, rng)  # same count: only the items tell the plans apart
                assert upload_fleet({"uuv7": other}, Fleet((VehicleLink("uuv7", stranger.connection, 7),)),
                                    **FAST).ok
                assert stranger.mission_items(0)[5]["x"] != ours.mission_items(0)[5]["x"]
                # both send heartbeats to our port at 1 Hz: hear two of each
                end = time.monotonic() + 2.2
                while time.monotonic() < end:
                    hub.poll(0.05)
                assert ch.link.address_of(7) == ("127.0.0.1", ours.port)
                assert set(ch.heartbeat().addresses) == {("127.0.0.1", ours.port)}
                assert ch.link.strangers.get(("127.0.0.1", stranger.port), 0) >= 2
                downloads_before = stranger.stats["downloads_started"]
                client = MissionClient(ch, timeout=0.5, retries=5, adaptive=True)
                got, = run_jobs(hub, [(ch, client.download(0, window=4))])
                assert stranger.stats["downloads_started"] == downloads_before  # never asked
                held = ours.mission_items(0)
                assert [(w.seq, w.command, w.x, w.y) for w in got] == \
                    [(i["seq"], i["command"], i["x"], i["y"]) for i in held]
        finally:
            hub.close()


def test_datagrams_from_other_addresses_are_counted_in_the_result_line():
    """On udpout only the vehicle's address is the vehicle: what else reaches our port is ignored,
    and the result line says how much (sent here from a socket of the test's own, counted here)."""
    rng = np.random.default_rng(43)
    sprayed = []
    with MockVehicle(system_id=3, seed=3) as mock, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as spray:
        spray.bind(("127.0.0.1", 0))

        def progress(_name, phase, done, _total):
            if phase == "mission upload" and done == 1 and not sprayed:
                ours, = mock._link.peers  # the ground station's port, as the vehicle heard it
                for k in range(12):
                    spray.sendto(b"not from the vehicle %d" % k, ours)
                    sprayed.append(k)

        report = upload_fleet({"uuv3": make_mission(60, rng)}, Fleet((VehicleLink("uuv3", mock.connection, 3),)),
                              progress=progress, **FAST)
    r = report.vehicles[0]
    assert r.ok and len(sprayed) == 12, r.line()
    assert r.strangers == 12 and r.line().endswith("; 12 datagrams from other addresses ignored")
    assert report.to_dict()["vehicles"][0]["strangers"] == 12
    # none: nothing said
    with MockVehicle(system_id=4, seed=4) as mock:
        quiet = upload_fleet({"uuv4": make_mission(20, rng)}, Fleet((VehicleLink("uuv4", mock.connection, 4),)),
                             **FAST).vehicles[0]
    assert quiet.ok and quiet.strangers == 0 and "other addresses" not in quiet.line()

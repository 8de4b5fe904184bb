"""Both backends against a third-party vehicle: MAVSDK's own MissionRawServer.

What the server received is read through its incoming-mission callback, so the
check does not rely on dispatch's own read-back.
"""

from __future__ import annotations

import threading

import pytest

from dispatch import Fleet, VehicleLink, upload_fleet
from missionplan.mission import Autopilot, Mission, MissionItem

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402


@pytest.fixture
def mavsdk_vehicle(udp_port):
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_manual(7, 1, True))
    sdk.add_any_connection(f"udpin://127.0.0.1:{udp_port}")
    server = MissionRawServer(sdk.server_component())
    received = []
    done = threading.Event()

    def incoming(result, plan, _):
        received.append(plan.mission_items)
        done.set()

    server.subscribe_incoming_mission(incoming)
    yield udp_port, received, done
    sdk.destroy()


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_upload_to_mavsdk_server(mavsdk_vehicle, backend):
    port, received, done = mavsdk_vehicle
    n = 240
    items = tuple(MissionItem(command=16, frame=3, param1=float(i % 7), x=20.0 + i * 1.3e-4,
                              y=115.0 - i * 0.7e-4, z=-(5.0 + i % 40)) for i in range(n))
    mission = Mission(items=items, home=(20.0, 115.0, 0.0), autopilot=Autopilot.GENERIC)
    fleet = Fleet((VehicleLink("sub", f"udpout:127.0.0.1:{port}", 7),))
    report = upload_fleet({"sub": mission}, fleet, timeout=0.5, backend=backend, heartbeat_timeout=5)
    v = report.by_name()["sub"]
    assert report.ok, v.reason
    assert v.verified and v.mission_items == v.wire_items == n and v.bytes_sent > n * 30 and v.bytes_received > n * 30
    assert done.wait(3.0)
    # The server calls back for every upload; the empty fence and rally uploads (which clear
    # old ones) come after the mission.
    got = [plan for plan in received if plan][-1]
    assert len(got) == n
    for i, (item, w) in enumerate(zip(items, got)):
        assert w.seq == i and w.command == 16 and w.mission_type == 0
        assert w.x == round(item.x * 1e7) and w.y == round(item.y * 1e7)  # MISSION_ITEM_INT degE7, rounded
        assert abs(w.z - item.z) < 1e-5 and w.param1 == item.param1
    assert [w.current for w in got[:2]] == [1, 0]


def test_no_heartbeat_fails_clearly(udp_port):
    mission = Mission(items=(MissionItem(16, 3, x=1.0, y=2.0, z=-1.0),), autopilot=Autopilot.GENERIC)
    fleet = Fleet((VehicleLink("ghost", f"udpout:127.0.0.1:{udp_port}", 9),))
    report = upload_fleet({"ghost": mission}, fleet, heartbeat_timeout=0.5)
    v = report.vehicles[0]
    assert not report.ok and not v.ok and not v.verified
    assert "no heartbeat from system 9" in v.reason

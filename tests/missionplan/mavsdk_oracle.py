"""MAVSDK's mission importers as an independent oracle for .plan and WPL files (shared by the tests).

MAVSDK 4.x imports a file only through a connected system (docs/firmware-notes.md §7), so
:class:`HeartbeatVehicle` is a pymavlink heartbeat sender on a loopback port the OS picks.
Its heartbeat's autopilot field decides whether MAVSDK prepends plannedHomePosition as item 0
(ArduPilot) or not (PX4).  The session fixture ``mavsdk_importers`` (conftest.py) holds one
importer of each flavour.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw import MissionRaw  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from missionplan.mission import MavFrame, Mission  # noqa: E402

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12


class HeartbeatVehicle:
    """A vehicle that only says HEARTBEAT (compid 1) on 127.0.0.1, on a port the OS picks."""

    def __init__(self, sysid: int, autopilot: int):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=sysid, source_component=1)
        self.port = self.conn.port.getsockname()[1]
        self.autopilot = autopilot
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        # udpin learns the ground station's address from its first packet; until then sends go nowhere.
        while not self._stop.is_set():
            self.conn.recv_match(blocking=True, timeout=0.1)
            self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_SUBMARINE, self.autopilot, 0, 0, 4)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()


def make_importer(sysid: int, autopilot: int):
    """(vehicle, mavsdk instance, MissionRaw plugin) for a heartbeat vehicle of ``autopilot``."""
    vehicle = HeartbeatVehicle(sysid, autopilot)
    gcs = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    gcs.add_any_connection(f"udpout://127.0.0.1:{vehicle.port}")
    system = gcs.first_autopilot(10.0)
    if system is None:
        gcs.destroy()
        vehicle.close()
        pytest.fail("MAVSDK did not see the heartbeat vehicle within 10 s")
    return vehicle, gcs, MissionRaw(system)


def importer_pair():
    """Yields {"px4": MissionRaw, "ardupilot": MissionRaw}, then tears both down (a fixture body)."""
    made = [make_importer(41, MAV_AUTOPILOT_PX4), make_importer(42, MAV_AUTOPILOT_ARDUPILOTMEGA)]
    try:
        yield {"px4": made[0][2], "ardupilot": made[1][2]}
    finally:
        for vehicle, gcs, plugin in made:
            del plugin
            gcs.destroy()
            vehicle.close()


def f32(value: float) -> float:
    return float(np.float32(value))


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def wire_xy(value: float, frame: int) -> int:
    if frame == MavFrame.MISSION:
        return int(value)
    return int(round(value * 1e7))


def assert_item(theirs, command, frame, autocontinue, params, *, positions: bool = True) -> None:
    assert (theirs.command, theirs.frame, theirs.autocontinue) == (command, frame, int(autocontinue))
    for ours, got in zip(params[:4], (theirs.param1, theirs.param2, theirs.param3, theirs.param4)):
        assert same(f32(ours), got), (params, theirs)
    if positions:
        assert (theirs.x, theirs.y) == (wire_xy(params[4], frame), wire_xy(params[5], frame))
        assert same(f32(params[6]), theirs.z)


def assert_mission_items(imported, mission: Mission, *, with_home: bool, positions: bool = True) -> None:
    items = list(imported.mission_items)
    if with_home:
        home = items.pop(0)
        lat, lon, alt = mission.home
        assert home.command == 16 and (home.x, home.y) == (round(lat * 1e7), round(lon * 1e7))
        assert home.z == f32(alt)
    assert len(items) == len(mission.items)
    for theirs, item in zip(items, mission.items):
        assert_item(theirs, item.command, item.frame, item.autocontinue, item.params, positions=positions)


def assert_fence_and_rally(imported, mission: Mission) -> None:
    expected = []
    for poly in mission.fence_polygons:
        cmd = 5001 if poly.inclusion else 5002
        expected += [(cmd, len(poly.vertices), round(lat * 1e7), round(lon * 1e7)) for lat, lon in poly.vertices]
    for circle in mission.fence_circles:
        expected.append((5003 if circle.inclusion else 5004, f32(circle.radius_m),
                         round(circle.center[0] * 1e7), round(circle.center[1] * 1e7)))
    got = [(i.command, i.param1, i.x, i.y) for i in imported.geofence_items]
    assert got == expected
    assert all(i.mission_type == 1 for i in imported.geofence_items)
    rally = [(i.command, i.x, i.y, i.z, i.mission_type) for i in imported.rally_items]
    assert rally == [(5100, round(lat * 1e7), round(lon * 1e7), f32(alt), 2) for lat, lon, alt in mission.rally_points]

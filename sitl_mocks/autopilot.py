"""The vehicle apart from mission transfers: its modes (armed, AUTO), the mission it flies (a
:class:`~sitl_mocks.motion.MissionRunner`), and what it says about them: HEARTBEAT, AUTOPILOT_VERSION,
HOME_POSITION, GLOBAL_POSITION_INT, MISSION_CURRENT and MISSION_ITEM_REACHED, on request and at 1 Hz / 10 Hz.
"""

from __future__ import annotations

import struct

from .flavours import FENCE, MISSION, RALLY
from .mission_server import MissionServer
from .motion import ACTIVE, COMPLETE

CAP_MISSION_FLOAT, CAP_MISSION_INT, CAP_COMMAND_INT = 1, 4, 8
CAP_MAVLINK2, CAP_MISSION_FENCE, CAP_MISSION_RALLY = 8192, 16384, 32768


class Autopilot:
    def __init__(self, missions: MissionServer, *, mav_type: int, uid: int, uid2: list[int],
                 time_scale: float) -> None:
        self.missions = missions
        self.link, self.runner = missions.link, missions.runner  # the flown mission is the one the server holds
        self.flavour, self.home = missions.flavour, missions.home
        self.mav_type, self.uid, self.uid2 = mav_type, uid, uid2
        self.time_scale = time_scale
        self.armed = False
        self.auto = False
        self.reached: list[int] = []
        self._last_sim = 0.0

    def start(self) -> None:
        self._last_sim = self.link.boot

    def restart(self) -> None:
        """After a reboot: disarmed, not in AUTO, the mission back at its start."""
        self.armed = self.auto = False
        self.runner.reset()

    # -- messages ------------------------------------------------------------------------------------
    def heartbeat(self):
        base_mode = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base_mode |= 128
        if self.auto:
            base_mode |= 4
        custom = self.flavour.custom_mode(armed=self.armed, auto=self.auto)
        status = 4 if self.armed else 3  # MAV_STATE_ACTIVE / STANDBY
        return self.link.mav.heartbeat_encode(self.mav_type, self.flavour.autopilot, base_mode, custom, status, 3)

    def autopilot_version(self):
        caps = CAP_MISSION_FLOAT | CAP_MISSION_INT | CAP_COMMAND_INT
        if self.link.mavlink_version == 2:
            caps |= CAP_MAVLINK2
            if self.missions.supports_fence_rally:
                caps |= CAP_MISSION_FENCE | CAP_MISSION_RALLY
        return self.link.mav.autopilot_version_encode(caps, self.flavour.flight_sw_version, 0, 0, 0, [0] * 8,
                                                      [0] * 8, [0] * 8, 0x1209, 0x5740, self.uid, self.uid2)

    def home_position(self):
        lat, lon, alt = self.home
        return self.link.mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                  int(round(alt * 1000)), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                                  0.0, 0.0, 0.0)

    def global_position(self):
        r = self.runner
        vn, ve, vd = r.vel_ned
        return self.link.mav.global_position_int_encode(
            self._time_boot_ms(), int(round(r.lat * 1e7)), int(round(r.lon * 1e7)),
            int(round((self.home[2] + r.rel_alt) * 1000)), int(round(r.rel_alt * 1000)),
            int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)), int(round(r.heading_deg * 100)) % 36000)

    def send_mission_current(self) -> None:
        seq = self.runner.current
        total = self.missions.mission_total()
        state = self.missions.mission_state()
        mode = 1 if self.auto else 0
        msg = self.link.mav.mission_current_encode(seq, total, state, mode)
        opaque = self.missions.opaque
        payload = struct.pack("<HHBBIII", seq, total, state, mode, opaque[MISSION], opaque[FENCE], opaque[RALLY])
        self.link.broadcast(msg, payload)

    def _time_boot_ms(self) -> int:
        return int(max(0.0, self.link.since_boot()) * 1000) & 0xFFFFFFFF

    # -- periodic work -------------------------------------------------------------------------------
    def heartbeat_tick(self) -> None:
        now = self.link.now()
        self.link.forget_quiet_peers(now)
        if not self.link.destinations():
            return
        self.link.stats["heartbeats_sent"] += 1
        self.link.broadcast(self.heartbeat())
        self.send_mission_current()
        if self.runner.state != ACTIVE:
            self.link.broadcast(self.global_position())
        self.missions.tick(now)

    def sim_tick(self) -> None:
        now = self.link.now()
        dt = (now - self._last_sim) * self.time_scale
        self._last_sim = now
        if self.runner.state != ACTIVE:
            return
        before = self.runner.current
        events = self.runner.step(self.missions.plans[MISSION], dt)
        for kind, seq in events:
            if kind == "reached":
                self.reached.append(seq)
                self.link.broadcast(self.link.mav.mission_item_reached_encode(seq))
        if self.runner.current != before or self.runner.state != ACTIVE:
            self.send_mission_current()
        if self.runner.state == COMPLETE:
            self.link.statustext(6, "Mission complete")
        self.link.broadcast(self.global_position())

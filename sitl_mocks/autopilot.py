"""The vehicle apart from mission transfers: its modes (armed, AUTO), the mission it flies (a
:class:`~sitl_mocks.motion.MissionRunner`), what happens to it on its flight schedule
(:mod:`sitl_mocks.schedule`), and what it says: HEARTBEAT, SYS_STATUS, AUTOPILOT_VERSION, HOME_POSITION,
GLOBAL_POSITION_INT, SYSTEM_TIME, MISSION_CURRENT and MISSION_ITEM_REACHED, on request and at 1 Hz / 10 Hz.

The GCS-heartbeat failsafe (``gcs_failsafe_s``, simulated seconds, as ArduSub's FS_GCS_TIMEOUT):
once it has heard a ground station with system id ``gcs_system_id`` (MAV_GCS_SYSID, 255), a
silence that long says "MYGCS: 255, heartbeat lost" (again every 30 s), reports system status
CRITICAL until the heartbeat is back, and disarms an armed vehicle, once per silence (an arming
during the silence is undone at once).  A process held up between two steps counts at most
``GCS_STEP_CAP_S`` of the silence, as a starved SITL's clock stops.  ``sim_clock``: time_boot_ms runs at the time scale, as a
SITL's at ``--speedup`` does.
"""

from __future__ import annotations

import math
import struct
import time

import numpy as np

from .flavours import FENCE, MISSION, RALLY
from .mission_server import MissionServer
from .motion import ACTIVE, COMPLETE, EARTH_M_PER_DEG
from .recorder import Recorder
from .schedule import FlightEvent

CAP_MISSION_FLOAT, CAP_MISSION_INT, CAP_COMMAND_INT = 1, 4, 8
CAP_MAVLINK2, CAP_MISSION_FENCE, CAP_MISSION_RALLY = 8192, 16384, 32768
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY = 3, 4, 5, 6
GCS_WARNING_S = 30.0  # ArduSub repeats "heartbeat lost" this often (simulated seconds)
# A process held up for longer than this between two simulation steps counts only this much of
# the silence: a SITL that gets no CPU stops its simulated clock too (and so its failsafe timer).
GCS_STEP_CAP_S = 0.2


class Autopilot:
    def __init__(self, missions: MissionServer, *, mav_type: int, uid: int, uid2: list[int],
                 time_scale: float, arming_required: bool = False, schedule: list[FlightEvent] = (),
                 position_noise_m: float = 0.0, rng: np.random.Generator | None = None,
                 recorder: Recorder | None = None, prearm_failure: str | None = None,
                 battery_range_m: float | None = None, position_after_s: float = 0.0,
                 gcs_failsafe_s: float | None = None, gcs_system_id: int = 255, sim_clock: bool = False) -> None:
        self.missions = missions
        self.link, self.runner = missions.link, missions.runner  # the flown mission is the one the server holds
        self.flavour, self.home = missions.flavour, missions.home
        self.mav_type, self.uid, self.uid2 = mav_type, uid, uid2
        self.time_scale = time_scale
        self.armed = False
        self.auto = False
        self.reached: list[int] = []
        self.arming_required = arming_required
        self.prearm_failure = prearm_failure
        self.battery_range_m = battery_range_m
        self.position_noise_m = float(position_noise_m)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.recorder = recorder
        self._schedule = list(schedule)
        self.mission_clock: float | None = None  # simulated seconds since the mission first started
        self.frozen = False  # lost, stalled or failed: it does not move
        self.failed = False
        self._last_sim = 0.0
        self._uploads_seen = 0
        self.position_after_s = float(position_after_s)
        self.gcs_failsafe_s = gcs_failsafe_s
        self.gcs_system_id = int(gcs_system_id)
        self.sim_clock = sim_clock
        self._gcs_heard: float | None = None  # link time of the ground station's last heartbeat
        self._gcs_silent_sim = 0.0  # simulated seconds of its silence so far
        self._gcs_checked = 0.0
        self._gcs_lost = False
        self._gcs_acted = False  # the failsafe disarmed it during this silence
        self._gcs_warned = -math.inf  # simulated time of the last "heartbeat lost"

    def start(self) -> None:
        self._last_sim = self.link.boot

    def restart(self) -> None:
        """After a reboot: disarmed, not in AUTO, the mission back at its start."""
        self.armed = self.auto = False
        self.runner.reset()

    @property
    def may_move(self) -> bool:
        return not self.frozen and (self.armed or not self.arming_required)

    @property
    def runs_in_place(self) -> bool:
        """In AUTO, disarmed: ArduSub runs the mission through without moving."""
        return (not self.frozen and self.auto and self.arming_required and not self.armed
                and self.flavour.runs_mission_disarmed)

    @property
    def has_position(self) -> bool:
        """Whether its navigation has a position yet (AUTO needs one)."""
        return self.link.since_boot() * self.time_scale >= self.position_after_s

    def start_mission(self, first: int | None = None, last: int | None = None) -> bool:
        """Into AUTO with the mission from ``first`` (or where it was); False if it holds none."""
        items = self.missions.plans[MISSION]
        if not self.runner.start(items, first, last):
            return False
        self.auto = True
        self._after_steps(self.runner.run_commands(items))
        return True

    # -- the ground station's heartbeat --------------------------------------------------------------
    def gcs_heartbeat(self, msg) -> None:
        if msg.get_srcSystem() != self.gcs_system_id:
            return
        self._gcs_heard = self.link.now()
        self._gcs_silent_sim = 0.0
        if self._gcs_lost:
            self._gcs_lost = self._gcs_acted = False
            self.link.statustext(6, "GCS Failsafe Cleared")

    def _check_gcs(self, now: float) -> None:
        if self.gcs_failsafe_s is None or self._gcs_heard is None:
            return  # never heard a ground station: nothing to miss
        step = min(now - max(self._gcs_checked, self._gcs_heard), GCS_STEP_CAP_S)
        self._gcs_checked = now
        self._gcs_silent_sim += max(0.0, step) * self.time_scale
        if self._gcs_silent_sim < self.gcs_failsafe_s:
            return
        self._gcs_lost = True
        sim_now = self.link.since_boot() * self.time_scale
        if sim_now - self._gcs_warned >= GCS_WARNING_S:
            self._gcs_warned = sim_now
            self.link.statustext(4, f"MYGCS: {self.gcs_system_id}, heartbeat lost")
        if self.armed and not self._gcs_acted:
            self._gcs_acted = True
            self.disarm()

    def disarm(self) -> None:
        """Disarmed (by command or failsafe); ArduSub in AUTO starts its mission over, in place."""
        if self.armed:
            self.note("disarmed")
            self.link.statustext(6, "Disarming motors")
        self.armed = False
        if self.auto and self.flavour.runs_mission_disarmed and self.arming_required:
            self.runner.reset()
            self.start_mission()

    def note(self, what: str) -> None:
        """An event for the record (armed, started, lost, ...)."""
        if self.recorder is not None:
            self.recorder.write("event", self.mission_clock or 0.0, what=what)

    # -- messages ------------------------------------------------------------------------------------
    def heartbeat(self):
        base_mode = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base_mode |= 128
        if self.auto:
            base_mode |= 4
        custom = self.flavour.failsafe_mode if self.failed else self.flavour.custom_mode(armed=self.armed, auto=self.auto)
        status = (MAV_STATE_EMERGENCY if self.failed else MAV_STATE_CRITICAL if self._gcs_lost
                  else MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY)
        return self.link.mav.heartbeat_encode(self.mav_type, self.flavour.autopilot, base_mode, custom, status, 3)

    def sys_status(self):
        remaining = -1
        if self.battery_range_m:
            remaining = max(0, min(100, int(round(100.0 * (1.0 - self.runner.odometer_m / self.battery_range_m)))))
        return self.link.mav.sys_status_encode(0, 0, 0, 0, 16000 if remaining >= 0 else 0, -1, remaining,
                                               0, 0, 0, 0, 0, 0)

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
        lat, lon = r.lat, r.lon
        if self.position_noise_m > 0:  # what its navigation reports, not where it is
            dn, de = self._rng.normal(0.0, self.position_noise_m, 2)
            lat += dn / EARTH_M_PER_DEG
            lon += de / (EARTH_M_PER_DEG * (math.cos(math.radians(lat)) or 1e-9))
        return self.link.mav.global_position_int_encode(
            self._time_boot_ms(), int(round(lat * 1e7)), int(round(lon * 1e7)),
            int(round((self.home[2] + r.rel_alt) * 1000)), int(round(r.rel_alt * 1000)),
            int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)), int(round(r.heading_deg * 100)) % 36000)

    def send_mission_current(self) -> None:
        seq = self.runner.current
        total = self.missions.mission_total()
        state = self.missions.mission_state()
        if state == COMPLETE and self.flavour.has_home:
            seq = max(0, min(seq, len(self.missions.plans[MISSION]) - 1))  # ArduPilot: the last item stays current
        mode = 1 if self.auto and self.flavour.mission_mode_reported else 0
        msg = self.link.mav.mission_current_encode(seq, total, state, mode)
        opaque = self.missions.opaque
        payload = struct.pack("<HHBBIII", seq, total, state, mode, opaque[MISSION], opaque[FENCE], opaque[RALLY])
        self.link.broadcast(msg, payload)

    def system_time(self):
        return self.link.mav.system_time_encode(int(time.time() * 1e6), self._time_boot_ms())

    def _time_boot_ms(self) -> int:
        scale = self.time_scale if self.sim_clock else 1.0
        return int(max(0.0, self.link.since_boot()) * scale * 1000) & 0xFFFFFFFF

    # -- periodic work -------------------------------------------------------------------------------
    def heartbeat_tick(self) -> None:
        now = self.link.now()
        self.link.forget_quiet_peers(now)
        if not self.link.destinations():
            return
        self.link.stats["heartbeats_sent"] += 1
        self.link.broadcast(self.heartbeat())
        self.link.broadcast(self.sys_status())
        self.send_mission_current()
        if self.runner.state != ACTIVE or not self.may_move:
            self.link.broadcast(self.global_position())
        self.missions.tick(now)

    def sim_tick(self) -> None:
        now = self.link.now()
        dt = (now - self._last_sim) * self.time_scale
        self._last_sim = now
        self._record_new_missions()
        self._check_gcs(now)
        if self.mission_clock is None:
            if self.runner.state != ACTIVE or not (self.may_move or self.runs_in_place):
                return
            self.mission_clock = 0.0
            self.note("started")
        before = (self.runner.current, self.runner.state)
        while True:  # fly up to each scheduled event, then let it happen
            due = self._schedule[0] if self._schedule else None
            piece = dt if due is None else min(dt, max(0.0, due.at_s - self.mission_clock))
            self._fly(piece)
            dt -= piece
            if due is not None and self.mission_clock >= due.at_s - 1e-9:
                self._schedule.pop(0)
                self.happen(due.kind)
                continue
            if dt <= 1e-12:
                break
        if (self.runner.current, self.runner.state) != before:
            self.send_mission_current()
            if self.runner.state == COMPLETE:
                self.link.statustext(6, "Mission complete")
        if self.runner.state == ACTIVE and self.may_move:
            self.link.broadcast(self.global_position())
        if self.recorder is not None:
            r = self.runner
            self.recorder.position("track", self.mission_clock, r.lat, r.lon, r.rel_alt)
            self.recorder.flush()

    def _fly(self, seconds: float) -> None:
        t0 = self.mission_clock
        self.mission_clock += seconds
        if seconds <= 0 or self.runner.state != ACTIVE or not (self.may_move or self.runs_in_place):
            return
        self._after_steps(self.runner.step(self.missions.plans[MISSION], seconds, in_place=not self.may_move), t0)

    def _after_steps(self, events: list[tuple], t0: float | None = None) -> None:
        """Says what the runner's steps did: items reached, texts."""
        for event in events:
            if event[0] == "text":
                self.link.statustext(4, event[1])
            if event[0] != "reached":
                continue
            _, seq, (lat, lon, rel_alt), into = event
            self.reached.append(seq)
            self.link.broadcast(self.link.mav.mission_item_reached_encode(seq))
            if self.recorder is not None:
                self.recorder.position("reached", (t0 if t0 is not None else self.mission_clock or 0.0) + into,
                                       lat, lon, rel_alt, seq=seq, armed=self.armed)

    def happen(self, kind: str) -> None:
        """A flight event (sitl_mocks.schedule) happens now."""
        if kind == "lose":
            self.note("lost")
            self.link.off_air = True
            self.frozen = True
        elif kind == "stall":
            self.note("stalled")
            self.frozen = True
        elif kind == "fail":
            self.note("failed")
            self.link.statustext(2, "Failsafe: vehicle stopped")
            self.failed = self.frozen = True
            self.auto = False
            self.runner.pause()
            self.link.broadcast(self.heartbeat())
        elif kind == "return":
            self.link.off_air = False
            self.frozen = self.failed
            self.note("back")

    def _record_new_missions(self) -> None:
        log = self.missions.upload_log
        if self.recorder is None or len(log) == self._uploads_seen:
            return
        fresh = log[self._uploads_seen:]
        self._uploads_seen = len(log)
        if any(e["mission_type"] == MISSION and e["result"] == 0 for e in fresh):
            items = self.missions.plans[MISSION]
            self.recorder.write("mission", self.mission_clock or 0.0, count=len(items),
                                items=[[it["seq"], it["command"], it["x"], it["y"]] for it in items])

"""COMMAND_LONG / COMMAND_INT, MISSION_SET_CURRENT and TIMESYNC: what a ground station asks the vehicle to do.

Capabilities and other messages on request, mission start / current item / pause, mode, arming, reboot;
each command is answered with a COMMAND_ACK, anything unknown with MAV_RESULT_UNSUPPORTED.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from .autopilot import Autopilot
from .flavours import MISSION
from .link import Address
from .mission_server import MissionServer, source
from .motion import ACTIVE

MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED = 0, 2, 3, 4


class CommandServer:
    def __init__(self, autopilot: Autopilot, missions: MissionServer, reboot: Callable[[float], None]) -> None:
        self.autopilot = autopilot
        self.missions = missions
        self.link = autopilot.link
        self.runner = autopilot.runner
        self._reboot = reboot

    def handlers(self) -> dict[str, Callable[[Any, Address], None]]:
        return {"MISSION_SET_CURRENT": self._on_set_current, "COMMAND_LONG": self._on_command,
                "COMMAND_INT": self._on_command, "TIMESYNC": self._on_timesync, "SET_MODE": self._on_set_mode,
                "HEARTBEAT": lambda msg, addr: self.autopilot.gcs_heartbeat(msg)}

    def _on_set_mode(self, msg, addr: Address) -> None:
        """The SET_MODE message: the mode changes as with DO_SET_MODE, and no COMMAND_ACK comes (ArduSub)."""
        self._set_mode(int(msg.custom_mode), 0)

    def _refuses_auto(self) -> bool:
        """ArduSub: no AUTO before its navigation has a position (says so)."""
        ap = self.autopilot
        if ap.failed:
            self.link.statustext(3, "In failsafe: mode change refused")
            return True
        if ap.arming_required and not ap.has_position:
            self.link.statustext(4, "Mode change failed: AUTO requires position")
            return True
        return False

    def _set_mode(self, custom: int, sub: int) -> int:
        ap = self.autopilot
        if not ap.flavour.wants_auto(custom, sub):
            self.runner.pause()
            ap.auto = False
            return MAV_RESULT_ACCEPTED
        if self._refuses_auto():
            return MAV_RESULT_FAILED
        if self.runner.state == ACTIVE:
            ap.auto = True
            return MAV_RESULT_ACCEPTED
        return MAV_RESULT_ACCEPTED if ap.start_mission() else MAV_RESULT_FAILED

    def _on_timesync(self, msg, addr: Address) -> None:
        """A request (tc1 = 0) is answered at once with our clock in tc1 and theirs echoed in ts1,
        as ArduPilot and PX4 do; the ground station gets a round trip from it."""
        if int(msg.tc1) == 0:
            self.link.stats["timesync_answered"] += 1
            self.link.reply(addr, self.link.mav.timesync_encode(max(1, int(self.link.since_boot() * 1e9)), int(msg.ts1)))

    def _valid_current(self, seq: int) -> bool:
        first = 1 if self.missions.flavour.has_home else 0
        return first <= seq < len(self.missions.plans[MISSION])

    def _on_set_current(self, msg, addr: Address) -> None:
        seq = int(msg.seq)
        if self.missions.flavour.has_home and seq == 0:
            seq = 1
        if self._valid_current(seq):
            self.runner.set_current(seq)
            self.autopilot.send_mission_current()
        else:
            self.link.statustext(3, "WPM: WP CURR CMD: Not in list")

    def _on_command(self, msg, addr: Address) -> None:
        src = source(msg)
        command = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        ap = self.autopilot
        self.link.stats["commands"] += 1
        after = None
        result = MAV_RESULT_UNSUPPORTED
        if command == 520:  # REQUEST_AUTOPILOT_CAPABILITIES
            result, after = MAV_RESULT_ACCEPTED, ap.autopilot_version()
        elif command == 512:  # REQUEST_MESSAGE
            wanted = int(p[0])
            messages = {148: ap.autopilot_version, 242: ap.home_position, 0: ap.heartbeat, 33: ap.global_position,
                        2: ap.system_time}
            if wanted in messages:
                result, after = MAV_RESULT_ACCEPTED, messages[wanted]()
            elif wanted == 42:
                result, after = MAV_RESULT_ACCEPTED, "mission_current"
        elif command == 511:  # SET_MESSAGE_INTERVAL: accepted, streams stay as they are
            result = MAV_RESULT_ACCEPTED
        elif command == 224:  # DO_SET_MISSION_CURRENT: p1 seq (-1 keep), p2 reset
            seq = int(p[0]) if math.isfinite(p[0]) else -1
            reset = int(p[1]) == 1 if math.isfinite(p[1]) else False
            if seq == -1:
                seq = self.runner.current
            if self._valid_current(seq):
                self.runner.set_current(seq, reset)
                result, after = MAV_RESULT_ACCEPTED, "mission_current"
            else:
                self.link.statustext(3, f"Mission item {seq} out of range")
                result = MAV_RESULT_FAILED
        elif command == 300:  # MISSION_START: p1 first item, p2 last item
            first = int(p[0]) if math.isfinite(p[0]) and p[0] > 0 else None
            last = int(p[1]) if math.isfinite(p[1]) and p[1] > 0 else None
            if ap.flavour.start_denies_range and (p[0] != 0 or p[1] != 0):
                result = MAV_RESULT_DENIED  # ArduPilot starts only "from the current item"
            elif ap.failed:
                self.link.statustext(3, "In failsafe: mission not started")
                result = MAV_RESULT_FAILED
            elif ap.arming_required and ap.flavour.start_needs_arming and not ap.armed:
                if ap.flavour.says_why_start_refused:
                    self.link.statustext(3, "Arm the vehicle before starting the mission")  # the mock's wording
                result = MAV_RESULT_FAILED  # ArduSub says nothing
            elif self._refuses_auto():
                result = MAV_RESULT_FAILED
            elif ap.start_mission(first, last):
                result, after = MAV_RESULT_ACCEPTED, "mission_current"
            else:
                self.link.statustext(3, "No mission to start")
                result = MAV_RESULT_FAILED
        elif command == 176:  # DO_SET_MODE
            custom, sub = int(p[1]) if math.isfinite(p[1]) else 0, int(p[2]) if math.isfinite(p[2]) else 0
            result = self._set_mode(custom, sub)
        elif command == 193:  # DO_PAUSE_CONTINUE
            if int(p[0]) == 0:
                self.runner.pause()
            else:
                self.runner.resume(self.missions.plans[MISSION])
            result = MAV_RESULT_ACCEPTED
        elif command == 400:  # COMPONENT_ARM_DISARM
            arm = int(p[0]) == 1 if math.isfinite(p[0]) else False
            if arm and ap.prearm_failure:
                self.link.statustext(3, ap.flavour.prearm_prefix + ap.prearm_failure)
                result = MAV_RESULT_FAILED
            elif arm:
                if not ap.armed:
                    ap.note("armed")
                ap.armed = True
                result = MAV_RESULT_ACCEPTED
            else:
                ap.disarm()
                result = MAV_RESULT_ACCEPTED
        elif command == 246:  # PREFLIGHT_REBOOT_SHUTDOWN
            if int(p[0]) == 1:
                result, after = MAV_RESULT_ACCEPTED, "reboot"
        self.link.stats[f"command_{command}"] += 1
        self.link.reply(addr, self.link.mav.command_ack_encode(command, result, 0, 0, src[0], src[1]))
        if after == "mission_current":
            ap.send_mission_current()
        elif after == "reboot":
            self._reboot(1.0)
        elif after is not None:
            self.link.reply(addr, after)

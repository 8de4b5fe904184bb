"""What each vehicle says while it runs, and when that means it is lost.

:class:`VehicleTelemetry` is fed every message of its vehicle by the hub (the channel's
``observer``): HEARTBEAT (armed, mode, system status), MISSION_CURRENT, MISSION_ITEM_REACHED,
GLOBAL_POSITION_INT, SYS_STATUS / BATTERY_STATUS (battery left) and STATUSTEXT.  :func:`loss_reason`
applies the thresholds of :class:`~dispatch.live.settings.OperationSettings`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from .settings import MAV_STATES, OperationSettings

MAV_TYPE_GCS = 6
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_AUTO_ENABLED = 4
MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4 = 3, 12
# ArduPilot's AUTO custom mode by MAV_TYPE: ArduSub and Copter 3, Rover (boats) and Plane 10
ARDUPILOT_AUTO = {12: 3, 2: 3, 10: 10, 11: 10, 1: 10}
PX4_AUTO, PX4_MISSION = 4, 4
MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE = 2, 3, 5
_STATE_NAMES = {v: k for k, v in MAV_STATES.items()}
EARTH_M_PER_DEG = 111_319.49


def auto_mode(autopilot: int, mav_type: int) -> tuple[int, int]:
    """(base_mode, custom_mode) for DO_SET_MODE into the mission mode."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return 1, PX4_AUTO  # custom main mode 4 (AUTO), sub mode 4 (MISSION) in param3
    return 1, ARDUPILOT_AUTO.get(mav_type, 3)


def in_mission_mode(autopilot: int, mav_type: int, base_mode: int, custom_mode: int) -> bool:
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return custom_mode == ARDUPILOT_AUTO.get(mav_type, 3)
    if autopilot == MAV_AUTOPILOT_PX4:
        return (custom_mode >> 16) & 0xFF == PX4_AUTO and (custom_mode >> 24) & 0xFF == PX4_MISSION
    return bool(base_mode & MAV_MODE_FLAG_AUTO_ENABLED)


def ground_distance_m(a, b) -> float:
    """Metres between two (lat, lon) (flat-earth: telemetry-sized distances)."""
    dn = (b[0] - a[0]) * EARTH_M_PER_DEG
    de = (b[1] - a[1]) * EARTH_M_PER_DEG * math.cos(math.radians(0.5 * (a[0] + b[0])))
    return math.hypot(dn, de)


@dataclass(frozen=True, slots=True)
class Fix:
    t: float  # monotonic
    lat: float
    lon: float
    depth_m: float


class VehicleTelemetry:
    """The latest of everything one vehicle said (mutable; only the engine's thread touches it)."""

    def __init__(self, name: str, component_id: int = 1):
        self.name = name
        self.component_id = component_id
        self.last_heard: float | None = None
        self.heartbeat_at: float | None = None  # when its autopilot's last HEARTBEAT came
        self.autopilot: int | None = None
        self.mav_type = 0
        self.base_mode = 0
        self.custom_mode = 0
        self.system_status: int | None = None
        self.status_since: float | None = None  # since when its heartbeat says that system_status
        self.fix: Fix | None = None
        self.track: deque[Fix] = deque(maxlen=64)  # for the speed over ground
        self.current_seq: int | None = None
        self.mission_state: int | None = None
        self.current_at: float | None = None
        self.battery_percent: int | None = None
        self.statustext: deque[tuple[float, int, str]] = deque(maxlen=32)
        self.listener = None  # engine: on_reached(name, seq, now), on_current(name, seq, state, now)

    # --- from the hub ---------------------------------------------------------------------------
    def observe(self, msg, mtype: str, now: float) -> None:
        if mtype == "BAD_DATA":
            return
        self.last_heard = now
        if mtype == "HEARTBEAT":
            if msg.type == MAV_TYPE_GCS or (self.component_id and msg.get_srcComponent() != self.component_id):
                return
            self.autopilot, self.mav_type = msg.autopilot, msg.type
            if msg.system_status != self.system_status:
                self.status_since = now
            self.base_mode, self.custom_mode, self.system_status = msg.base_mode, msg.custom_mode, msg.system_status
            self.heartbeat_at = now
        elif mtype == "GLOBAL_POSITION_INT":
            self.fix = Fix(now, msg.lat / 1e7, msg.lon / 1e7, -msg.relative_alt / 1000.0)
            self.track.append(self.fix)
        elif mtype == "MISSION_CURRENT":
            self.current_seq, self.current_at = msg.seq, now
            self.mission_state = getattr(msg, "mission_state", None)
            if self.listener is not None:
                self.listener.on_current(self.name, msg.seq, self.mission_state, now)
        elif mtype == "MISSION_ITEM_REACHED":
            if self.listener is not None:
                self.listener.on_reached(self.name, msg.seq, now)
        elif mtype == "SYS_STATUS":
            if msg.battery_remaining >= 0:
                self.battery_percent = int(msg.battery_remaining)
        elif mtype == "BATTERY_STATUS":
            if msg.battery_remaining >= 0:
                self.battery_percent = int(msg.battery_remaining)
        elif mtype == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
            self.statustext.append((now, int(msg.severity), text.rstrip("\x00")))

    # --- reading --------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def in_mission_mode(self) -> bool:
        if self.autopilot is None:
            return False
        return in_mission_mode(self.autopilot, self.mav_type, self.base_mode, self.custom_mode)

    @property
    def failure_state(self) -> str | None:
        return _STATE_NAMES.get(self.system_status) if self.system_status is not None else None

    def texts_since(self, t: float) -> list[str]:
        return [text for when, _, text in self.statustext if when >= t]

    def speed_mps(self, window_s: float = 5.0) -> float | None:
        """Speed over ground (wall-clock metres per second) over the last ``window_s`` of fixes."""
        if len(self.track) < 2:
            return None
        last = self.track[-1]
        first = next((f for f in self.track if last.t - f.t <= window_s), None)
        if first is None or last.t - first.t <= 0:
            return None
        return ground_distance_m((first.lat, first.lon), (last.lat, last.lon)) / (last.t - first.t)


class ProgressWatch:
    """When a running vehicle last made progress: reached an item, or came closer to its next one."""

    def __init__(self, now: float, step_m: float):
        self.step_m = step_m
        self.since = now
        self.target = None
        self.best = math.inf

    def reached(self, now: float) -> None:
        self.since, self.best = now, math.inf

    def reset(self, now: float) -> None:
        self.since, self.best, self.target = now, math.inf, None

    def approach(self, now: float, target, distance_m: float) -> None:
        if target != self.target:
            self.target, self.best, self.since = target, distance_m, now
        elif distance_m <= self.best - self.step_m:
            self.best, self.since = distance_m, now

    def idle_for(self, now: float) -> float:
        return now - self.since


def loss_reason(tel: VehicleTelemetry, settings: OperationSettings, now: float, *, running: bool,
                progress: ProgressWatch, out_of_mode_since: float | None, heard_at: float,
                started: bool = True) -> str | None:
    """Why this vehicle counts as lost now, or None.  ``heard_at``: when it was last heard (or,
    never heard yet, when we started listening).  A failure state counts once the vehicle is
    ``started`` and has reported it for ``mode_s``: ArduSub reports CRITICAL while it boots and
    while any failsafe is on, our heartbeat missed for a moment included."""
    if now - heard_at > settings.silence_s:
        quiet = "never heard" if tel.last_heard is None else f"silent for {now - heard_at:.1f} s"
        return f"{quiet} (silence_s {settings.silence_s:g})"
    state = tel.failure_state
    if started and tel.system_status in settings.failure_codes:
        lasted = now - (tel.status_since if tel.status_since is not None else now)
        if lasted >= settings.mode_s:
            return f"reports system status {state} ({lasted:.1f} s, mode_s {settings.mode_s:g})"
    if not running:
        return None
    if out_of_mode_since is not None and now - out_of_mode_since > settings.mode_s:
        what = "disarmed" if not tel.armed else f"out of its mission mode (custom mode {tel.custom_mode})"
        return f"{what} for {now - out_of_mode_since:.1f} s (mode_s {settings.mode_s:g})"
    idle = progress.idle_for(now)
    if tel.mission_state == MISSION_STATE_ACTIVE and idle > settings.stall_s:
        return (f"no progress for {idle:.1f} s: no item reached and not {settings.stall_distance_m:g} m closer to "
                f"the next (stall_s {settings.stall_s:g})")
    return None

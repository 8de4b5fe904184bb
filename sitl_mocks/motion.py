"""Flying (diving) the mission a mock vehicle holds, at its cruise speed, in scaled time.

Kinematics only: the vehicle heads straight for each item's position at the
cruise speed (DO_CHANGE_SPEED changes it), holds for NAV_WAYPOINT param1 or
NAV_LOITER_TIME seconds, follows DO_JUMP with its repeat count and waits on
CONDITION_DELAY / NAV_DELAY.  Good enough for a ground station to watch
MISSION_CURRENT, MISSION_ITEM_REACHED and GLOBAL_POSITION_INT move.

As ArduSub does it (``ardusub=True``): commands without a position run at once when the mission
reaches them, so MISSION_CURRENT only ever shows navigation items; DO_CHANGE_SPEED is refused
("Bad alt frame": ArduSub runs only items whose altitude is relative to home, and this one is
stored without) and the speed stays the cruise speed (WPNAV_SPEED); an item counts as reached
when its hold ends.  ``step(..., in_place=True)`` runs the mission through without moving, as
ArduSub does in AUTO while disarmed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

EARTH_M_PER_DEG = 111_319.49

# MISSION_STATE
UNKNOWN, NO_MISSION, NOT_STARTED, ACTIVE, PAUSED, COMPLETE = 0, 1, 2, 3, 4, 5

_NAV_WITH_POSITION = frozenset({16, 17, 18, 19, 21, 22, 82})
_ACCEPT_RADIUS_M = 0.5


@dataclass
class MissionRunner:
    home: tuple[float, float, float]  # lat, lon, alt AMSL
    cruise_speed_mps: float
    first_seq: int  # 1 on ArduPilot (seq 0 is home), 0 on PX4
    surface_frames_relative: bool = True
    ardusub: bool = False  # see the module's docstring
    lat: float = field(init=False)
    lon: float = field(init=False)
    rel_alt: float = field(init=False, default=0.0)
    state: int = field(init=False, default=NOT_STARTED)
    current: int = field(init=False)
    speed: float = field(init=False)
    vel_ned: tuple[float, float, float] = field(init=False, default=(0.0, 0.0, 0.0))
    heading_deg: float = field(init=False, default=0.0)
    last_seq: int | None = field(init=False, default=None)
    odometer_m: float = field(init=False, default=0.0)  # distance travelled since boot
    _hold_left: float | None = field(init=False, default=None)
    _jumps_left: dict[int, int] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.lat, self.lon = self.home[0], self.home[1]
        self.current = self.first_seq
        self.speed = self.cruise_speed_mps

    # -- control -----------------------------------------------------------------------------------
    def start(self, items: list[dict], first: int | None = None, last: int | None = None) -> bool:
        if len(items) <= self.first_seq:
            return False
        if first is not None and first >= self.first_seq and first < len(items):
            self.current = first
        elif self.current >= len(items) or self.state == COMPLETE:
            self.current = self.first_seq
        self.last_seq = last
        self.state = ACTIVE
        self._hold_left = None
        return True

    def run_commands(self, items: list[dict]) -> list[tuple]:
        """ArduSub: the commands without a position from the current item on run now (events as step's)."""
        events: list[tuple] = []
        guard = 0
        while self.ardusub and self.state == ACTIVE and self.current < len(items) and guard < 1000:
            guard += 1
            command = items[self.current]["command"]
            if command in _NAV_WITH_POSITION or command in (20, 112, 93):
                break
            self._do_command(items, events)
        return events

    def pause(self) -> None:
        if self.state == ACTIVE:
            self.state = PAUSED
            self.vel_ned = (0.0, 0.0, 0.0)

    def resume(self, items: list[dict]) -> bool:
        if self.state in (PAUSED, NOT_STARTED, COMPLETE):
            return self.start(items)
        return self.state == ACTIVE

    def set_current(self, seq: int, reset: bool = False) -> None:
        self.current = seq
        self._hold_left = None
        if reset:
            self._jumps_left.clear()
            if self.state == COMPLETE:
                self.state = PAUSED
        elif self.state == COMPLETE:
            self.state = PAUSED

    def reset(self) -> None:
        self.state = NOT_STARTED
        self.current = self.first_seq
        self._hold_left = None
        self._jumps_left.clear()
        self.vel_ned = (0.0, 0.0, 0.0)

    # -- simulation --------------------------------------------------------------------------------
    def _target(self, item: dict) -> tuple[float, float, float]:
        lat = item["x"] / 1e7 if item["x"] else self.lat  # ArduSub: 0 means "here"
        lon = item["y"] / 1e7 if item["y"] else self.lon
        z = float(item["z"])
        if item["frame"] in (0, 5):  # absolute altitude
            rel = z - self.home[2]
        else:
            rel = z
        if item["command"] in (21,):  # NAV_LAND on a submarine: surface
            rel = 0.0
        return lat, lon, rel

    def step(self, items: list[dict], dt: float, in_place: bool = False) -> list[tuple]:
        """Advance ``dt`` simulated seconds; returns events ("current", seq),
        ("reached", seq, (lat, lon, rel_alt), seconds into the step) and ("text", statustext).
        ``in_place``: every position counts as reached where the vehicle is (it does not move)."""
        events: list[tuple] = []
        if self.state != ACTIVE:
            return events
        budget = dt
        guard = 0
        while budget > 1e-9 and self.state == ACTIVE:
            guard += 1
            if guard > 10_000:  # a DO_JUMP loop with no movement: stop here until the next step
                break
            if self.current >= len(items) or (self.last_seq is not None and self.current > self.last_seq):
                self.state = COMPLETE
                self.vel_ned = (0.0, 0.0, 0.0)
                break
            item = items[self.current]
            command = item["command"]
            if command in _NAV_WITH_POSITION or command == 20:
                if self._hold_left is None:
                    target = (self.home[0], self.home[1], 0.0) if command == 20 else self._target(item)
                    budget = budget if in_place else self._move_towards(target, budget)
                    if budget <= 1e-9:
                        break
                    hold = float(item["param1"]) if command in (16, 19, 82) else 0.0
                    if command == 17 or not self.ardusub:  # a loiter forever is reached once, on arrival
                        events.append(("reached", item["seq"], (self.lat, self.lon, self.rel_alt), dt - budget))
                    if command == 17:
                        self.vel_ned = (0.0, 0.0, 0.0)
                        self._hold_left = math.inf
                        break
                    self._hold_left = max(0.0, hold)
                budget = self._wait(budget)
                if self._hold_left > 1e-9:
                    break
                if self.ardusub:  # ArduSub reports an item reached when its hold ends
                    events.append(("reached", item["seq"], (self.lat, self.lon, self.rel_alt), dt - budget))
                self._advance(events)
                events.extend(self.run_commands(items))
            elif command in (112, 93):  # CONDITION_DELAY, NAV_DELAY
                if self._hold_left is None:
                    self._hold_left = max(0.0, float(item["param1"]))
                budget = self._wait(budget)
                if self._hold_left > 1e-9:
                    break
                self._advance(events)
            else:
                self._do_command(items, events)
        return events

    def _wait(self, budget: float) -> float:
        """Spends what it can of ``budget`` seconds on the hold (or delay) left; returns the budget left."""
        spend = min(self._hold_left, budget)
        self._hold_left -= spend
        return budget - spend

    def _do_command(self, items: list[dict], events: list[tuple]) -> None:
        """The current item, one without a position or a wait: DO_JUMP, DO_CHANGE_SPEED, others."""
        item = items[self.current]
        command = item["command"]
        if command == 177:  # DO_JUMP: param1 target seq, param2 repeats (-1 forever)
            seq = item["seq"]
            left = self._jumps_left.get(seq, int(item["param2"]))
            target = int(item["param1"])
            if left != 0 and 0 <= target < len(items):
                if left > 0:
                    self._jumps_left[seq] = left - 1
                self.current = target
                self._hold_left = None
                events.append(("current", self.current))
                return
        elif command == 178 and self.ardusub:  # DO_CHANGE_SPEED: refused, stored without a relative altitude
            events.append(("text", "Bad alt frame"))
        elif command == 178 and float(item["param2"]) > 0:
            self.speed = float(item["param2"])
        self._advance(events)

    def _advance(self, events: list[tuple[str, int]]) -> None:
        self.current += 1
        self._hold_left = None
        events.append(("current", self.current))

    def _move_towards(self, target: tuple[float, float, float], budget: float) -> float:
        """Move for up to ``budget`` seconds; returns the time left once the target is reached (0 if not)."""
        coslat = math.cos(math.radians(self.lat)) or 1e-9
        dn = (target[0] - self.lat) * EARTH_M_PER_DEG
        de = (target[1] - self.lon) * EARTH_M_PER_DEG * coslat
        du = target[2] - self.rel_alt
        dist = math.sqrt(dn * dn + de * de + du * du)
        speed = max(self.speed, 1e-3)
        if dist <= _ACCEPT_RADIUS_M:
            self.lat, self.lon, self.rel_alt = target
            self.odometer_m += dist
            return budget
        needed = dist / speed
        if needed <= budget:
            self.lat, self.lon, self.rel_alt = target
            self.vel_ned = (0.0, 0.0, 0.0)
            self.odometer_m += dist
            return budget - needed
        frac = budget * speed / dist
        self.odometer_m += budget * speed
        self.lat += dn * frac / EARTH_M_PER_DEG
        self.lon += de * frac / (EARTH_M_PER_DEG * coslat)
        self.rel_alt += du * frac
        self.vel_ned = (dn / dist * speed, de / dist * speed, -du / dist * speed)
        self.heading_deg = math.degrees(math.atan2(de, dn)) % 360.0
        return 0.0

"""What happens to a vehicle during its mission, on a schedule: it goes silent, stalls, fails or comes back.

Times are *mission time*: simulated seconds since the vehicle's mission first started (so a test at
time scale 10 000 can lose a vehicle 40 hours into its mission after 14.4 wall seconds).

- ``lose``: the vehicle goes off the air and stops where it is (hears and says nothing);
- ``stall``: it stops moving but keeps talking (its mission stays ACTIVE, its position fixed);
- ``fail``: it stops, reports MAV_STATE_EMERGENCY in its heartbeat and leaves the mission mode,
  as a vehicle in failsafe does;
- ``return``: a lost or stalled vehicle comes back: on the air again, moving on with its mission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

KINDS = ("lose", "stall", "fail", "return")
_UNITS = {"s": 1.0, "m": 60.0, "h": 3600.0}


@dataclass(frozen=True, slots=True)
class FlightEvent:
    kind: str
    system_id: int
    at_s: float  # mission time, simulated seconds

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown flight event {self.kind!r} (known: {', '.join(KINDS)})")
        sid = self.system_id
        if isinstance(sid, bool) or not isinstance(sid, int) or not 1 <= sid <= 255:
            raise ValueError(f"a flight event needs a system id 1..255, got {self.system_id!r}")
        if not (isinstance(self.at_s, (int, float)) and math.isfinite(self.at_s) and self.at_s >= 0):
            raise ValueError(f"a flight event's time must be >= 0 seconds, got {self.at_s!r}")

    @staticmethod
    def parse(kind: str, text: str) -> "FlightEvent":
        """``SYSID@TIME``: TIME in seconds of mission time, or with a unit: ``2@3600``, ``2@90m``, ``2@40h``."""
        system_id, sep, when = text.partition("@")
        if not sep or not system_id.strip().isdigit():
            raise ValueError(f"expected SYSID@SECONDS (for instance 2@3600 or 2@40h), got {text!r}")
        try:
            at = parse_seconds(when)
        except ValueError:
            raise ValueError(f"expected SYSID@SECONDS (for instance 2@3600 or 2@40h), got {text!r}") from None
        return FlightEvent(kind, int(system_id), at)


def parse_seconds(text: str) -> float:
    """A time in seconds, bare or with a unit: ``3600``, ``30s``, ``90m``, ``40h`` (ValueError if not a number).

    Not checked for sign or finiteness: each caller says what it accepts."""
    when = text.strip().lower()
    scale = _UNITS.get(when[-1:], None)
    return float(when[:-1] if scale is not None else when) * (scale or 1.0)


def schedule_for(events, system_id: int) -> list[FlightEvent]:
    """This vehicle's events, in time order (a stable sort: two at one time keep their order)."""
    return sorted((e for e in events if e.system_id == system_id), key=lambda e: e.at_s)

"""When ``dispatch run`` gives a vehicle up: the ``[operations]`` table of the fleet file.

```toml
[operations]
silence_s = 30            # nothing heard from a vehicle for this long: lost
stall_s = 600             # running, yet no item reached and no closer to its next one for this long: lost
stall_distance_m = 10     # "closer" means by at least this much
mode_s = 10               # out of its mission mode (or disarmed) this long after starting: lost
failure_states = ["CRITICAL", "EMERGENCY", "FLIGHT_TERMINATION"]  # heartbeat system_status for mode_s: lost
replan = true             # re-plan the remaining search when a vehicle is lost or comes back
```

The defaults suit a UUV fleet on a radio or tethered link that sends a heartbeat every second:
30 s of silence is thirty heartbeats missed; 600 s without progress is five times the examples'
two-minute dwell at a detection point (``stall_s`` must be longer than any hold in the mission, or
a vehicle holding at a point would count as stalled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from ..fleet import FleetFileError, check_keys, read_fleet_toml

# MAV_STATE names the heartbeat's system_status may take
MAV_STATES = {"UNINIT": 0, "BOOT": 1, "CALIBRATING": 2, "STANDBY": 3, "ACTIVE": 4, "CRITICAL": 5,
              "EMERGENCY": 6, "POWEROFF": 7, "FLIGHT_TERMINATION": 8}


@dataclass(frozen=True, slots=True)
class OperationSettings:
    silence_s: float = 30.0
    stall_s: float = 600.0
    stall_distance_m: float = 10.0
    mode_s: float = 10.0
    failure_states: tuple[str, ...] = ("CRITICAL", "EMERGENCY", "FLIGHT_TERMINATION")
    replan: bool = True

    def __post_init__(self) -> None:
        for name in ("silence_s", "stall_s", "stall_distance_m", "mode_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise FleetFileError(f"must be a number > 0, got {value!r}", key=f"operations.{name}")
            object.__setattr__(self, name, float(value))
        states = tuple(self.failure_states)
        for s in states:
            if s not in MAV_STATES:
                raise FleetFileError(f"{s!r} is not a MAV_STATE name (one of {', '.join(MAV_STATES)})",
                                     key="operations.failure_states")
        object.__setattr__(self, "failure_states", states)
        if not isinstance(self.replan, bool):
            raise FleetFileError(f"must be true or false, got {self.replan!r}", key="operations.replan")

    @property
    def failure_codes(self) -> frozenset[int]:
        return frozenset(MAV_STATES[s] for s in self.failure_states)


def settings_from_dict(table: object, *, file: object = None) -> OperationSettings:
    if not isinstance(table, dict):
        raise FleetFileError("must be a table", file=file, key="operations")
    known = {f.name for f in fields(OperationSettings)}
    check_keys(table, known, file=file, prefix="operations.")
    kw = dict(table)
    if "failure_states" in kw and (not isinstance(kw["failure_states"], list)
                                   or not all(isinstance(s, str) for s in kw["failure_states"])):
        raise FleetFileError("must be a list of MAV_STATE names", file=file, key="operations.failure_states")
    try:
        return OperationSettings(**kw)
    except FleetFileError as exc:
        raise FleetFileError(exc.problem, file=file, key=exc.key) from None


def load_operation_settings(fleet_path: str | Path) -> OperationSettings:
    """The fleet file's ``[operations]`` table (defaults when it has none)."""
    return settings_from_dict(read_fleet_toml(fleet_path).get("operations", {}), file=fleet_path)

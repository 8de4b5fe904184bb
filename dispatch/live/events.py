"""What happens during a live operation, as frozen events: the JSONL log, the Python iterator and
the state (:mod:`dispatch.live.ledger`) are all made of these.

Every event has ``t`` (Unix time, seconds) and is one line of the log: ``{"event": KIND, "t": ...,
field: value, ...}``.  The ledger is rebuilt from the events alone, which is how ``--resume`` works.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from typing import ClassVar

from missionplan.errors import UserInputError
from missionplan.mission import MissionItem


@dataclass(frozen=True)
class FleetEvent:
    t: float
    kind: ClassVar[str] = "event"

    def to_dict(self) -> dict:
        out = {"event": self.kind}
        for f in fields(self):
            out[f.name] = _jsonable(getattr(self, f.name))
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False)


def _jsonable(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    return value


@dataclass(frozen=True)
class RunStarted(FleetEvent):
    kind: ClassVar[str] = "run_started"
    plan_dir: str = ""
    scenario: str = ""
    vehicles: tuple[str, ...] = ()
    points: int = 0
    resumed: bool = False


@dataclass(frozen=True)
class UploadStarted(FleetEvent):
    """A mission on its way to a vehicle: version 1 is the plan's, later ones come from re-plans."""

    kind: ClassVar[str] = "upload_started"
    vehicle: str = ""
    version: int = 0
    items: tuple = ()  # mission items (see item_row), without ArduPilot's home
    item_points: tuple = ()  # item index -> detection point or None
    first_new: int = 0  # index of the first item that differs from what it held
    current_item: int = 0
    replan: int | None = None


@dataclass(frozen=True)
class UploadFinished(FleetEvent):
    kind: ClassVar[str] = "upload_finished"
    vehicle: str = ""
    version: int = 0
    ok: bool = False
    reason: str = ""
    retries: int = 0
    seconds: float = 0.0


@dataclass(frozen=True)
class StartResult(FleetEvent):
    """What arming and starting the mission gave (``--arm``)."""

    kind: ClassVar[str] = "start"
    vehicle: str = ""
    ok: bool = False
    reason: str = ""


@dataclass(frozen=True)
class ItemReached(FleetEvent):
    kind: ClassVar[str] = "reached"
    vehicle: str = ""
    version: int = 0
    seq: int = 0  # as the vehicle numbers it (ArduPilot: home is 0)
    point: int | None = None  # the detection point searched, if the item is one
    lat: float | None = None
    lon: float | None = None
    inferred: bool = False  # not reported: the vehicle's current item moved past it


@dataclass(frozen=True)
class StatusChanged(FleetEvent):
    """waiting, running, complete, lost, back, idle."""

    kind: ClassVar[str] = "status"
    vehicle: str = ""
    status: str = ""
    reason: str = ""
    lat: float | None = None
    lon: float | None = None


@dataclass(frozen=True)
class ReplanStarted(FleetEvent):
    kind: ClassVar[str] = "replan_started"
    replan: int = 0
    reason: str = ""
    survivors: tuple[str, ...] = ()  # the stand-ins among them too
    remaining: int = 0
    stand_ins: tuple[str, ...] = ()  # vehicles idle in the plan, asked to take a share


@dataclass(frozen=True)
class ReplanFinished(FleetEvent):
    kind: ClassVar[str] = "replan_finished"
    replan: int = 0
    ok: bool = False
    reason: str = ""
    seconds: float = 0.0
    routes: tuple = ()  # ((vehicle, (point, ...)), ...)
    remaining_h: tuple = ()  # ((vehicle, hours), ...)
    unassigned: tuple[int, ...] = ()
    uncovered_nmi2: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def longest_h(self) -> float:
        return max((h for _, h in self.remaining_h), default=0.0)


@dataclass(frozen=True)
class MissionSwitched(FleetEvent):
    """A verified new mission is the one the vehicle flies, from ``next_seq`` on."""

    kind: ClassVar[str] = "switched"
    vehicle: str = ""
    version: int = 0
    next_seq: int = 0
    set_current: bool = False


@dataclass(frozen=True)
class SearchComplete(FleetEvent):
    kind: ClassVar[str] = "search_complete"
    points: int = 0
    water_fraction: float = 1.0


@dataclass(frozen=True)
class RunEnded(FleetEvent):
    kind: ClassVar[str] = "run_ended"
    reason: str = ""
    complete: bool = False


EVENTS = {cls.kind: cls for cls in (RunStarted, UploadStarted, UploadFinished, StartResult, ItemReached,
                                    StatusChanged, ReplanStarted, ReplanFinished, MissionSwitched, SearchComplete,
                                    RunEnded)}


def event_from_dict(data: dict) -> FleetEvent:
    """The event a log line holds (UserInputError for anything else)."""
    if not isinstance(data, dict) or data.get("event") not in EVENTS:
        raise UserInputError(f"not an event: {str(data)[:80]}")
    cls = EVENTS[data["event"]]
    kw = {}
    for f in fields(cls):
        if f.name in data:
            kw[f.name] = _tuples(data[f.name])
    if "t" not in kw:
        raise UserInputError("an event needs its time t")
    return cls(**kw)


def _tuples(value):
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


# --- mission items in the log ------------------------------------------------------------------
def item_row(item: MissionItem) -> tuple:
    return (int(item.command), int(item.frame), item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, bool(item.autocontinue))


def item_from_row(row) -> MissionItem:
    def num(v):
        return math.nan if v is None else float(v)

    command, frame, p1, p2, p3, p4, x, y, z, autocontinue = row
    return MissionItem(command=int(command), frame=int(frame), param1=num(p1), param2=num(p2), param3=num(p3),
                       param4=num(p4), x=num(x), y=num(y), z=num(z), autocontinue=bool(autocontinue))

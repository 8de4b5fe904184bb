"""The state of a live operation, built from its events alone (so a log can rebuild it).

Which mission versions each vehicle was sent and holds, which detection points are searched and
by whom, each vehicle's status, the items it reached and how far it has travelled.  The engine
(:mod:`dispatch.live.engine`) never changes this state but through :meth:`Ledger.apply`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from missionplan.mission import Autopilot, Mission
from missionplan.searchplan import SearchPlan

from .events import (FleetEvent, ItemReached, MissionSwitched, ReplanFinished, ReplanStarted, RunStarted,
                     StartResult, StatusChanged, UploadFinished, UploadStarted, item_from_row)

# A vehicle's status: pending (not uploaded yet), waiting (holds its mission, not started), running,
# complete (its mission is done), lost (silent, stalled, failed or out of its mission mode), back
# (heard again after being lost, not yet re-planned), idle (the plan left it without points: it
# stands by until a re-plan calls it in as a stand-in for a lost vehicle).
STATUSES = ("pending", "waiting", "running", "complete", "lost", "back", "idle")
SEARCHING = frozenset({"waiting", "running", "complete"})


@dataclass(frozen=True, eq=False)
class MissionVersion:
    """One mission a vehicle was sent: its items and which detection point each one searches."""

    vehicle: str
    number: int
    mission: Mission
    item_points: tuple[int | None, ...]
    first_new: int = 0
    replan: int | None = None
    state: str = "uploading"  # uploading | verified | failed

    @property
    def offset(self) -> int:
        """Wire seq of item 0: ArduPilot keeps home at seq 0."""
        return 1 if int(self.mission.autopilot) == Autopilot.ARDUPILOT else 0

    def index_of(self, seq: int) -> int:
        return int(seq) - self.offset

    def point_at(self, index: int) -> int | None:
        return self.item_points[index] if 0 <= index < len(self.item_points) else None

    @cached_property
    def latlon(self) -> list[tuple[float, float] | None]:
        """Per item, (lat, lon) when it has a position."""
        return [(it.x, it.y) if it.has_position and (it.x or it.y) else None for it in self.mission.items]


@dataclass
class VehicleBook:
    """What the events say about one vehicle (mutable, owned by the ledger)."""

    name: str
    status: str = "pending"
    reason: str = ""
    held: int | None = None  # the version it holds, verified
    uncertain: bool = False  # an upload to it failed part-way: what it holds is not known
    started: bool = False
    cursor: int = 0  # index (in its held version) of the next item it will do
    last_position: tuple[float, float] | None = None  # lat, lon where it last reached an item
    odometer_nmi: float = 0.0  # between the items it reached
    reached: int = 0
    lost_at: tuple[float, float, float] | None = None  # t, lat, lon
    path: list = field(default_factory=list)  # (lat, lon) of every item it reached, in order
    versions: dict[int, MissionVersion] = field(default_factory=dict)


class Ledger:
    def __init__(self, search: SearchPlan, missions: dict[str, Mission], standby: dict[str, Mission] | None = None):
        """``missions``: the plan's, by vehicle; ``standby``: the vehicles it leaves idle, each with
        the empty mission it starts from (:func:`missionplan.replan.stand_in_shell`)."""
        self.search = search
        self.base = dict(missions) | dict(standby or {})
        self.standby = frozenset(standby or ())
        self.books = {name: VehicleBook(name) for name in missions}
        self.books.update((name, VehicleBook(name, status="idle")) for name in standby or {})
        self.searched: dict[int, str] = {}  # point -> vehicle
        self.searched_at: dict[int, float] = {}
        self.replans: list[dict] = []
        self.t_start: float | None = None
        self.t_last: float | None = None

    # --- applying events -------------------------------------------------------------------------
    def apply(self, e: FleetEvent) -> None:
        self.t_last = e.t
        book = self.books.get(getattr(e, "vehicle", None) or "")
        if isinstance(e, RunStarted):
            if self.t_start is None:
                self.t_start = e.t
        elif isinstance(e, UploadStarted) and book is not None:
            mission = replace(self.base[e.vehicle], items=tuple(item_from_row(r) for r in e.items),
                              current_item=e.current_item)
            book.versions[e.version] = MissionVersion(e.vehicle, e.version, mission, tuple(e.item_points),
                                                      e.first_new, e.replan)
        elif isinstance(e, UploadFinished) and book is not None:
            v = book.versions.get(e.version)
            if v is not None:
                book.versions[e.version] = replace(v, state="verified" if e.ok else "failed")
            if e.ok:
                book.held, book.uncertain = e.version, False
                if book.status in ("pending", "idle"):
                    book.status = "waiting"
            else:
                book.uncertain = True
        elif isinstance(e, StartResult) and book is not None:
            book.started = book.started or e.ok
        elif isinstance(e, ItemReached) and book is not None:
            v = book.versions.get(e.version)
            index = v.index_of(e.seq) if v is not None else -1
            if v is not None and e.version == book.held:
                book.cursor = max(book.cursor, index + 1)
            book.reached += 1
            if e.lat is not None and e.lon is not None:
                if book.last_position is not None:
                    book.odometer_nmi += self.distance_nmi(book.last_position, (e.lat, e.lon))
                book.last_position = (e.lat, e.lon)
                book.path.append((e.lat, e.lon))
            if e.point is not None and e.point not in self.searched:
                self.searched[e.point] = e.vehicle
                self.searched_at[e.point] = e.t
        elif isinstance(e, StatusChanged) and book is not None:
            book.status, book.reason = e.status, e.reason
            if e.status == "lost":
                book.lost_at = (e.t, e.lat, e.lon)
            if e.status in ("running", "complete"):
                book.started = True
        elif isinstance(e, MissionSwitched) and book is not None:
            v = book.versions.get(e.version)
            if v is not None:
                book.held = e.version
                index = v.index_of(e.next_seq)
                book.cursor = index if e.set_current else max(book.cursor, index)
        elif isinstance(e, ReplanStarted):
            self.replans.append({"replan": e.replan, "t": e.t, "reason": e.reason, "survivors": list(e.survivors),
                                 "stand_ins": list(e.stand_ins), "remaining": e.remaining, "finished": None})
        elif isinstance(e, ReplanFinished):
            for r in self.replans:
                if r["replan"] == e.replan:
                    r["finished"] = e

    # --- reading ----------------------------------------------------------------------------------
    def held(self, name: str) -> MissionVersion | None:
        book = self.books[name]
        return book.versions.get(book.held) if book.held is not None else None

    def latest(self, name: str) -> MissionVersion | None:
        versions = self.books[name].versions
        return versions[max(versions)] if versions else None

    def next_version(self, name: str) -> int:
        versions = self.books[name].versions
        return max(versions) + 1 if versions else 1

    def called_in(self, name: str) -> int | None:
        """The re-plan that called a vehicle idle in the plan in as a stand-in (None: not called in,
        or not idle in the plan)."""
        versions = self.books[name].versions
        if name not in self.standby or not versions:
            return None
        return versions[min(versions)].replan

    def future_points(self, name: str, from_index: int | None = None) -> list[int]:
        """The unsearched detection points of the mission it holds, from ``from_index`` on (its cursor)."""
        v = self.held(name)
        if v is None:
            return []
        start = self.books[name].cursor if from_index is None else from_index
        return [p for p in v.item_points[max(0, start):] if p is not None and p not in self.searched]

    def assigned(self, name: str) -> list[int]:
        """Every detection point of the mission it holds (searched or not)."""
        v = self.held(name)
        return [p for p in v.item_points if p is not None] if v is not None else []

    def unsearched(self) -> list[int]:
        return [p for p in range(self.search.n_points) if p not in self.searched]

    def owners(self, names=None) -> dict[int, str]:
        """Unsearched point -> the vehicle (among ``names``) whose mission still has it ahead."""
        out = {}
        for name in (names if names is not None else self.books):
            for p in self.future_points(name):
                out.setdefault(p, name)
        return out

    def orphaned(self) -> list[int]:
        """Unsearched points that no searching vehicle has ahead of it: a re-plan must place them."""
        owned = self.owners([n for n, b in self.books.items() if b.status in SEARCHING])
        return [p for p in self.unsearched() if p not in owned]

    def distance_nmi(self, a_latlon, b_latlon) -> float:
        frame = self.search.frame
        xy = frame.lonlat_to_xy_array(np.array([[a_latlon[1], a_latlon[0]], [b_latlon[1], b_latlon[0]]]))
        return float(math.dist(xy[0], xy[1]))

    @property
    def complete(self) -> bool:
        return len(self.searched) == self.search.n_points

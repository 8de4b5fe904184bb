"""A live operation: upload, start, follow the fleet, and re-plan the search when a vehicle is lost.

:class:`FleetOperation` runs on one thread: the hub's sockets, every vehicle's jobs (uploads,
starts, mission switches: :mod:`dispatch.jobs`) and the telemetry all go through :meth:`poll`;
only the re-planning policy runs on a worker thread, so the fleet is watched (and our heartbeat
sent) while it thinks.  Everything that matters becomes a :class:`~dispatch.live.events.FleetEvent`,
applied to the :class:`~dispatch.live.ledger.Ledger`, written to the log and handed to the caller.

How a running vehicle gets a new mission (see :func:`missionplan.replan.continuation`): the items
up to the one it is heading for stay as they are, the new route follows, the upload is verified
by read-back (:func:`dispatch.runner._upload_one`, as ``dispatch upload`` does), and then, unless
the vehicle is still on its way to that item, DO_SET_MISSION_CURRENT sends it to the first new
item it has not searched (and MISSION_START again if its mission had ended).  While an upload
runs, each MISSION_ITEM_REACHED is read against what the vehicle holds at that moment: on
ArduPilot, items are replaced in place as it asks for them; on PX4, the whole mission at the end.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import math
import signal
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from missionplan.mission import Mission, MissionType, wire_items
from missionplan.replan import (PlannedRoute, ReplanRequest, ReplanResult, Survivor, check_policy_result,
                                continuation, kept_prefix, may_search, replan_remaining, stand_in_shell)
from missionplan.searchplan import SearchPlan, load_search_plan

from ..backend_pymavlink import PymavlinkSession
from ..compare import mission_difference
from ..convert import mission_from_wire
from ..fleet import Fleet, FleetFileError, fleet_from_dict, read_fleet_toml
from ..jobs import JobFailed, JobPool
from ..report import VehicleReport
from ..runner import _upload_one, fleet_for_plan, read_plan_dir
from .commands import download_job, start_job, switch_job
from .events import (FleetEvent, ItemReached, MissionSwitched, ReplanFinished, ReplanStarted, RunEnded, RunStarted,
                     SearchComplete, StartResult, StatusChanged, UploadFinished, UploadStarted, item_row)
from .ledger import SEARCHING, Ledger, MissionVersion
from .log import RunLog, RunLogError, read_log
from .settings import OperationSettings, settings_from_dict
from .telemetry import (MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE, MISSION_STATE_NOT_STARTED, ProgressWatch,
                        VehicleTelemetry, ground_distance_m, loss_reason)

Policy = Callable[[ReplanRequest], ReplanResult]
MAX_PRUNES = 3  # re-plans in a row to take out points searched while the last one was being sent
AWAIT_CURRENT_S = 3.0  # after DO_SET_MISSION_CURRENT, how long MISSION_CURRENT may still show the old item
METERS_PER_NMI = 1852.0
STANDS_BY = "idle in the plan: stands by to take over a lost vehicle's points"
UNREACHABLE = "unreachable"  # how an idle vehicle's reason begins while it cannot be called in


@dataclass(frozen=True)
class VehicleState:
    """One vehicle at a moment, as the live view shows it."""

    name: str
    status: str
    reason: str
    version: int | None
    items_reached: int
    items_total: int
    points_searched: int
    points_ahead: int
    left_nmi: float
    left_h: float
    eta_s: float | None  # wall seconds until its mission ends, from its pace
    heard_s: float | None  # seconds since anything was heard from it
    lat: float | None
    lon: float | None
    depth_m: float | None
    battery_percent: int | None
    stand_in: int | None = None  # idle in the plan, called in by this re-plan


@dataclass(frozen=True)
class FleetState:
    t: float
    elapsed_s: float
    points: int
    searched: int
    vehicles: tuple[VehicleState, ...]
    replans: int
    replanning: bool

    @property
    def fraction(self) -> float:
        return self.searched / self.points if self.points else 1.0


class _Craft:
    """One vehicle at run time (mutable, the engine's own)."""

    def __init__(self, link, vehicle, settings: OperationSettings, now: float):
        self.link = link
        self.name = link.name
        self.vehicle = vehicle
        self.tel = VehicleTelemetry(link.name, link.component_id)
        vehicle.channel.observer = self.tel.observe
        self.progress = ProgressWatch(now, settings.stall_distance_m)
        self.job: str | None = None
        self.uploading: MissionVersion | None = None
        self.accepted = 0  # wire items of ``uploading`` the vehicle has stored
        self.out_of_mode_since: float | None = None
        self.await_current: int | None = None
        self.await_until = 0.0
        self.switched_at = 0.0  # until then, a MISSION_STATE COMPLETE is not taken as every item reached
        self.loss_kind: str | None = None
        self.lost_mono = 0.0
        self.last_reached: tuple[int, int] | None = None
        self.queue: list = []  # jobs waiting for the one it runs
        self.last_fix_seen = None
        self.start_asked = False  # this run has armed and started it, or tried
        self.calling_in: int | None = None  # idle in the plan: the re-plan whose mission is on its way to it
        self.ready = False  # idle in the plan: heard lately, so a re-plan may call it in


class _Replan:
    def __init__(self, number: int, request: ReplanRequest, committed: dict, future):
        self.number = number
        self.request = request
        self.committed = committed  # vehicle -> the item index it was heading for
        self.future = future
        self.pending: set[str] = set()  # vehicles whose new mission is still being sent
        self.started = time.perf_counter()


class FleetOperation:
    """Upload, start and follow a fleet; re-plan when a vehicle is lost or comes back.

    ``plan_dir``: a ``missionplan plan`` output folder (with ``items.json``); ``fleet``: a Fleet or
    a fleet file.  ``policy(ReplanRequest) -> ReplanResult`` decides each re-plan (default:
    :func:`missionplan.replan.replan_remaining`).  ``arm``: arm and start every vehicle (else wait
    for them to be started by hand).  ``log``: the JSONL run log; ``resume``: a log to carry on
    from (the vehicles already hold their missions; nothing is uploaded again unless a re-plan
    needs it).  ``boot_wait``: how long a just-booted vehicle may stay not ready, retried: NO_SPACE
    at upload, a MISSION_START refused while armed (ArduSub before it has a position).
    ``max_seconds``: stop following after this long.  ``stand_ins``: the vehicles the plan leaves
    idle are followed too (nothing is uploaded to them at the start), and a re-plan after a loss
    may call those that are heard in to take a share, from where they are (False: they are left
    out, as ``dispatch upload`` leaves them).

        op = FleetOperation("out/plan", "fleet.toml", arm=True, log="run.jsonl")
        for event in op:          # or: async for event in op.events(); or: report = op.run()
            print(event.to_json())
        op.report().write("report.json")
    """

    def __init__(self, plan_dir: str | Path, fleet: Fleet | str | Path, *, settings: OperationSettings | None = None,
                 policy: Policy | None = None, arm: bool = False, log: str | Path | None = None,
                 resume: str | Path | None = None, timeout: float = 1.5, retries: int = 5, adaptive: bool = False,
                 heartbeat_timeout: float = 5.0, boot_wait: float = 0.0, max_seconds: float | None = None,
                 seed: int = 0, view=None, clock: Callable[[], float] = time.time,
                 plan_label: str | Path | None = None, stand_ins: bool = True):
        self.plan_dir = Path(plan_dir)
        # the plan folder as the log and the report name it (the demo runs in a folder renamed at its end)
        self.plan_label = str(plan_label if plan_label is not None else plan_dir)
        self.search: SearchPlan = load_search_plan(self.plan_dir)
        # a vehicle the plan leaves idle (no points) has no mission: nothing is uploaded to it at the
        # start; it stands by to be called in when a vehicle is lost (or, without stand-ins, is left out)
        self.missions: dict[str, Mission]
        self.missions, self.idle = read_plan_dir(self.plan_dir)
        unknown = sorted((set(self.missions) | set(self.idle)) ^ {v.name for v in self.search.vehicles})
        if unknown:
            raise RunLogError(f"items.json and the mission files disagree about vehicle {unknown[0]}",
                              file=self.plan_dir)
        fleet_toml = None  # the fleet file, read once for its vehicles and its [operations]
        if not isinstance(fleet, Fleet):
            fleet_toml = read_fleet_toml(fleet)
            fleet = fleet_from_dict(fleet_toml, source=fleet)
        self.fleet, self.notes = fleet_for_plan(fleet, self.missions, self.idle, plan_source=self.plan_dir,
                                                keep_idle=stand_ins)
        # the stand-ins, each with the empty mission it starts from (its class's fence, when a
        # vehicle of its class has a mission)
        self.standby: dict[str, Mission] = {}
        for name in self.idle if stand_ins else ():
            if name in self.fleet.by_name():
                cls = self.search.vehicle(name).vehicle_class.name
                sibling = next((m for n, m in self.missions.items()
                                if self.search.vehicle(n).vehicle_class.name == cls), None)
                self.standby[name] = stand_in_shell(self.search, name, sibling)
        if settings is None:
            if fleet_toml is None:
                fleet_toml = read_fleet_toml(self.fleet.source) if self.fleet.source else {}
            settings = settings_from_dict(fleet_toml.get("operations", {}), file=self.fleet.source)
        if timeout <= 0:
            raise FleetFileError("must be positive", key="--timeout")
        self.settings = settings
        self.policy = policy or replan_remaining
        self.arm = arm
        self.opts = dict(timeout=timeout, retries=retries, adaptive=adaptive)
        self.heartbeat_timeout = heartbeat_timeout
        self.boot_wait = boot_wait
        self.max_seconds = max_seconds
        self.seed = seed
        self.view = view
        self.clock = clock
        self.ledger = Ledger(self.search, self.missions, self.standby)
        self._history = read_log(resume) if resume is not None else None
        if self._history is not None:
            first = self._history[0]
            if set(first.vehicles) != set(self.missions):
                raise RunLogError(f"the log is of a run of {', '.join(first.vehicles)}, not of this plan's "
                                  f"vehicles ({', '.join(self.missions)})", file=resume)
        self._log_path = log if log is not None else resume
        self._log: RunLog | None = None
        self._out: list[FleetEvent] = []
        self._session = None
        self._pool: JobPool | None = None
        self._crafts: dict[str, _Craft] = {}
        self._executor = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="replan")
        self._replan: _Replan | None = None
        self._replan_reason: str | None = None
        self._replans = 0
        self._prunes = 0
        self._unassignable: set[int] = set()
        self._t0 = 0.0
        self._stop_reason: str | None = None
        self.ended: RunEnded | None = None

    # --- public ---------------------------------------------------------------------------------
    def __enter__(self) -> "FleetOperation":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __iter__(self) -> Iterator[FleetEvent]:
        """Every event until the run ends (opens and closes the operation)."""
        self.open()
        try:
            while self.ended is None:
                yield from self.poll(0.05)
            yield from self._drain()
        finally:
            self.close()

    async def events(self):
        """The same as iterating, for asyncio code: the turns run in a worker thread."""
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(None, self.open)
        try:
            while self.ended is None:
                for event in await loop.run_in_executor(None, self.poll, 0.05):
                    yield event
            for event in self._drain():
                yield event
        finally:
            await loop.run_in_executor(None, self.close)

    def run(self, on_event: Callable[[FleetEvent], None] | None = None):
        """Follows the fleet until the run ends; returns the :class:`~dispatch.live.report.OperationReport`.
        Ctrl-C stops following (the vehicles go on with what they hold)."""
        by_user = "stopped by the user; the vehicles go on with the missions they hold"
        # In the main thread Ctrl-C only asks for the stop: a KeyboardInterrupt can land anywhere, also
        # in a finaliser that swallows it (the press then lost), and a half-done turn is worse than a late one.
        # A second press raises as usual: the way out should closing the links ever hang.
        presses = []

        def on_sigint(signum, frame):
            presses.append(signum)
            if len(presses) > 1:
                signal.default_int_handler(signum, frame)  # Python's own: raises KeyboardInterrupt
            self.stop(by_user)

        previous = None
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous = signal.signal(signal.SIGINT, on_sigint)
        def turn(timeout):
            for e in self.poll(timeout):
                if on_event is not None:
                    on_event(e)

        try:
            self.open()
            try:
                while self.ended is None:
                    try:  # without the handler (another thread, the caller's own): Ctrl-C wherever it lands in a turn
                        turn(0.05)
                    except KeyboardInterrupt:
                        self.stop(by_user)
                        turn(0.0)
                return self.report()
            finally:
                self.close()
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)

    def stop(self, reason: str = "stopped") -> None:
        """Ends the run at the next turn (safe from any thread)."""
        self._stop_reason = reason

    def open(self) -> None:
        if self._session is not None:
            return
        now = time.monotonic()
        self._t0 = now
        self._session = PymavlinkSession(self.fleet, **self.opts)
        self._session.__enter__()
        self._pool = JobPool(self._session.hub)
        for link in self.fleet.vehicles:
            craft = _Craft(link, self._session.vehicle(link), self.settings, now)
            craft.tel.listener = self
            self._crafts[link.name] = craft
        if self._log_path is not None:
            self._log = RunLog(self._log_path)
        resumed = self._history is not None
        for e in self._history or ():
            self.ledger.apply(e)
        self._emit(RunStarted(self.clock(), self.plan_label, self.search.name, tuple(self.missions),
                              self.search.n_points, resumed))
        for name in self.missions:
            if name not in self._crafts and self.ledger.books[name].status != "lost":
                self._emit(StatusChanged(self.clock(), name, "lost", "not in the fleet file"))
        for name in self.standby:
            if not resumed:
                self._emit(StatusChanged(self.clock(), name, "idle", STANDS_BY))
        for craft in self._crafts.values():
            if resumed and self.ledger.latest(craft.name) is not None:
                self._sync(craft)
            elif craft.name in self.standby:
                continue  # nothing to upload until a re-plan calls it in
            else:
                sv = self.search.vehicle(craft.name)
                self._upload(craft, self.missions[craft.name], sv.item_points, 0, None)

    def close(self) -> None:
        if self._session is None:
            return
        if self.ended is None:
            self._end(self._stop_reason or "closed", complete=self.ledger.complete)
        self._executor.shutdown(wait=False, cancel_futures=True)
        self._session.__exit__(None, None, None)
        if self._log is not None:
            self._log.close()
        if self.view is not None:
            self.view.close(self.state())

    def poll(self, timeout: float = 0.05) -> list[FleetEvent]:
        """One turn: read the links for up to ``timeout`` s, run the jobs, judge the vehicles,
        drive the re-plan; returns the events of this turn."""
        if self.ended is not None:
            return self._drain()
        self._pool.step(timeout)
        now = time.monotonic()
        for craft in self._crafts.values():
            self._judge(craft, now)
        self._drive_replan(now)
        self._check_end(now)
        if self.view is not None:  # the state costs a walk of every mission: only when the view will draw it
            force = any(isinstance(e, (StatusChanged, ReplanFinished)) for e in self._out)
            if force or self.view.due():
                self.view.update(self.state(), force=force)
        return self._drain()

    # --- events ---------------------------------------------------------------------------------
    def _emit(self, event: FleetEvent) -> None:
        self.ledger.apply(event)
        if self._log is not None:
            self._log.write(event)
        self._out.append(event)

    def _drain(self) -> list[FleetEvent]:
        out, self._out = self._out, []
        return out

    # --- uploads, starts, switches ------------------------------------------------------------------
    def _job(self, craft: _Craft, name: str, make, done) -> None:
        """Runs the job ``make()`` on the vehicle's channel, now or after the one it runs (one at a
        time); ``done(result)`` when it ends."""
        if craft.job is not None:
            craft.queue.append((name, make, done))
            return
        craft.job = name

        def finished(result) -> None:
            craft.job = None
            done(result)
            if craft.job is None and craft.queue:
                self._job(craft, *craft.queue.pop(0))

        self._pool.add(craft.vehicle.channel, make(), finished)

    def _upload(self, craft: _Craft, mission: Mission, item_points, first_new: int, replan: int | None) -> None:
        number = self.ledger.next_version(craft.name)
        self._emit(UploadStarted(self.clock(), craft.name, number, tuple(item_row(i) for i in mission.items),
                                 tuple(item_points), first_new, mission.current_item, replan))
        craft.uploading = self.ledger.books[craft.name].versions[number]
        craft.accepted = 0

        def progress(_name: str, phase: str, done: int, total: int) -> None:
            if phase == "mission upload":
                # ArduPilot keeps each item as it comes (it has them all below the one it asks for);
                # PX4 swaps in the whole mission with its final ACK
                if craft.uploading is not None and (craft.uploading.offset == 1 or done == total):
                    craft.accepted = done

        self._job(craft, "upload", lambda: _upload_one(craft.vehicle, craft.link, mission, verify=True, start=False,
                                                       heartbeat_timeout=self.heartbeat_timeout, progress=progress,
                                                       boot_wait=self.boot_wait),
                  lambda result: self._uploaded(craft, number, replan, result))

    def _uploaded(self, craft: _Craft, number: int, replan: int | None, result) -> None:
        craft.uploading = None
        ok = isinstance(result, VehicleReport) and result.ok
        reason = result.reason if isinstance(result, VehicleReport) else f"internal error: {result}"
        self._emit(UploadFinished(self.clock(), craft.name, number, ok, reason,
                                  result.retries if isinstance(result, VehicleReport) else 0,
                                  round(result.seconds, 3) if isinstance(result, VehicleReport) else 0.0))
        run = self._replan if self._replan is not None and self._replan.number == replan else None
        if not ok:
            if run is not None:
                run.pending.discard(craft.name)
            self._lose(craft, f"upload failed: {reason}", "silence" if self._quiet(craft) else "refused")
            return
        version = self.ledger.books[craft.name].versions[number]
        if craft.calling_in is not None:
            # a stand-in holds its first mission: it starts it from the beginning, as a planned vehicle does
            called, craft.calling_in = craft.calling_in, None
            points = sum(1 for p in version.item_points if p is not None)
            self._emit(StatusChanged(self.clock(), craft.name, "waiting",
                                     f"called in as a stand-in by re-plan {called}: {len(version.mission.items)} "
                                     f"items, {points} points"))
            self._switched(craft, version, run, version.offset, False)
            if self.arm:
                self._start(craft)
            return
        if self.arm and not self.ledger.books[craft.name].started:
            # never started (its first start had not come yet, or it came back before it was started):
            # it starts its new mission from the beginning
            if replan is not None:
                self._switched(craft, version, run, version.offset, False)
            self._start(craft)
            return
        if replan is not None:
            self._switch(craft, version, run)

    def _quiet(self, craft: _Craft) -> bool:
        tel = craft.tel
        return tel.last_heard is None or time.monotonic() - tel.last_heard > 1.0

    def _start(self, craft: _Craft) -> None:
        craft.start_asked = True
        version = self.ledger.held(craft.name)
        first = version.offset
        last = version.offset + len(version.mission.items) - 1

        def done(result) -> None:
            ok, reason = result if isinstance(result, tuple) else (False, f"internal error: {result}")
            self._emit(StartResult(self.clock(), craft.name, ok, reason))
            if not ok:
                self._lose(craft, f"not started: {reason}", "refused")

        def waiting(reason: str) -> None:
            self._emit(StatusChanged(self.clock(), craft.name, self.ledger.books[craft.name].status, reason))

        self._job(craft, "start", lambda: start_job(craft.vehicle, craft.tel, first, last, self.boot_wait, waiting),
                  done)

    def _switch(self, craft: _Craft, version: MissionVersion, run: _Replan | None) -> None:
        """The new mission is verified on the vehicle: make it fly on from the right item."""
        tel = craft.tel
        book = self.ledger.books[craft.name]
        committed = version.first_new - 1
        index = version.index_of(tel.current_seq) if tel.current_seq is not None else book.cursor
        searched = self.ledger.searched
        target = next((j for j in range(version.first_new, len(version.item_points))
                       if version.item_points[j] is not None and version.item_points[j] not in searched), None)
        if target is None or (tel.mission_state == MISSION_STATE_ACTIVE and index <= committed):
            # on its way to the item it was heading for (it goes on into the new ones by itself), or
            # nothing new to search: leave it as it is
            self._switched(craft, version, run, version.offset + max(index, 0), False)
            return
        restart = tel.mission_state != MISSION_STATE_ACTIVE and book.started
        self._send_to(craft, version, version.offset + target, restart, run)

    def _send_to(self, craft: _Craft, version: MissionVersion, seq: int, restart: bool, run: _Replan | None) -> None:
        """DO_SET_MISSION_CURRENT ``seq`` (and MISSION_START if ``restart``)."""
        last = version.offset + len(version.mission.items) - 1

        def done(result) -> None:
            ok, reason = result if isinstance(result, tuple) else (False, f"internal error: {result}")
            if ok:
                craft.await_current = seq
                craft.await_until = craft.switched_at = time.monotonic() + AWAIT_CURRENT_S
                self._switched(craft, version, run, seq, True)
            else:
                if run is not None:
                    run.pending.discard(craft.name)
                self._lose(craft, f"could not go on with its new mission: {reason}",
                           "silence" if self._quiet(craft) else "refused")

        self._job(craft, "switch", lambda: switch_job(craft.vehicle, craft.tel, seq, last, restart), done)

    def _switched(self, craft: _Craft, version: MissionVersion, run: _Replan | None, seq: int, commanded: bool):
        self._emit(MissionSwitched(self.clock(), craft.name, version.number, seq, commanded))
        craft.progress.reset(time.monotonic())
        book = self.ledger.books[craft.name]
        if book.status in ("complete", "back") and self.ledger.future_points(craft.name):
            self._emit(StatusChanged(self.clock(), craft.name, "running" if book.started else "waiting",
                                     "new points to search"))
        elif book.status == "back":
            self._emit(StatusChanged(self.clock(), craft.name, "complete" if book.started else "waiting",
                                     "nothing left for it to search"))
        if run is not None:
            run.pending.discard(craft.name)

    def _sync(self, craft: _Craft) -> None:
        """Reads back what a vehicle holds (after a restart of ours, or when it comes back)."""

        def done(result) -> None:
            if isinstance(result, JobFailed):
                reason = str(result.error.reason if hasattr(result.error, "reason") else result.error)
                if self.ledger.books[craft.name].status != "lost":
                    self._lose(craft, f"no answer: {reason}", "silence")
                return
            self._adopt(craft, result)

        self._job(craft, "sync", lambda: download_job(craft.vehicle, self.heartbeat_timeout), done)

    def _adopt(self, craft: _Craft, wire) -> None:
        """Which of its versions the vehicle holds, by comparing what it holds with each."""
        book = self.ledger.books[craft.name]
        held = None
        for number in sorted(book.versions, reverse=True):
            v = book.versions[number]
            if mission_difference(wire_items(v.mission, MissionType.MISSION), wire, autopilot=v.mission.autopilot) is None:
                held = v
                break
        if held is None:  # not one we sent: read its items, match them to detection points by position
            base = self.ledger.base[craft.name]
            got = mission_from_wire(wire, [], [], autopilot=base.autopilot, vehicle_type=base.vehicle_type)
            if not got.items and craft.name in self.standby:  # a stand-in whose first upload failed
                self._emit(StatusChanged(self.clock(), craft.name, "idle",
                                         f"heard again, holds no mission; {STANDS_BY}"))
                return
            mission = replace(base, items=got.items)
            number = self.ledger.next_version(craft.name)
            self._emit(UploadStarted(self.clock(), craft.name, number, tuple(item_row(i) for i in mission.items),
                                     self._points_by_position(mission), 0, 0, None))
            self._emit(UploadFinished(self.clock(), craft.name, number, True, "read back from the vehicle"))
        elif book.held != held.number:
            self._emit(UploadFinished(self.clock(), craft.name, held.number, True, "found on the vehicle"))
        if book.status == "lost":
            self._emit(StatusChanged(self.clock(), craft.name, "back", "its mission read back"))
        if book.status == "back":
            self._want_replan(f"{craft.name} is back")
        elif book.status == "pending":
            self._emit(StatusChanged(self.clock(), craft.name, "waiting", "holds its mission"))

    def _points_by_position(self, mission: Mission) -> tuple:
        wire = {(int(round(lat * 1e7)), int(round(lon * 1e7))): i
                for i, (lon, lat) in enumerate(self.search.lonlat)}
        return tuple(wire.get((int(round(it.x * 1e7)), int(round(it.y * 1e7)))) if it.has_position else None
                     for it in mission.items)

    # --- telemetry ------------------------------------------------------------------------------
    def _version_for(self, craft: _Craft, seq: int) -> MissionVersion | None:
        """The version whose item ``seq`` the vehicle holds right now."""
        up = craft.uploading
        if up is not None and seq < craft.accepted:
            return up
        return self.ledger.held(craft.name)

    @staticmethod
    def _disarmed(craft: _Craft) -> bool:
        """A disarmed vehicle does not move, yet ArduSub in AUTO runs its mission through in place,
        reporting each item reached: nothing it reports then is searched."""
        return craft.tel.heartbeat_at is not None and not craft.tel.armed

    def on_reached(self, name: str, seq: int, now: float) -> None:
        craft = self._crafts[name]
        if craft.job == "sync":
            return  # which mission it holds is being read back; its MISSION_CURRENT tells the rest after
        if self._disarmed(craft):
            return
        version = self._version_for(craft, seq)
        if version is None:
            return
        index = version.index_of(seq)
        if not 0 <= index < len(version.mission.items) or craft.last_reached == (version.number, seq):
            return
        craft.last_reached = (version.number, seq)
        if version is self.ledger.held(name):
            self._passed(craft, version, index, now)
        latlon = version.latlon[index]
        self._emit(ItemReached(self.clock(), name, version.number, seq, version.point_at(index),
                               latlon[0] if latlon else None, latlon[1] if latlon else None))
        craft.progress.reached(now)

    def on_current(self, name: str, seq: int, state: int | None, now: float) -> None:
        craft = self._crafts[name]
        if craft.await_current is not None:
            if seq != craft.await_current and now < craft.await_until:
                return
            craft.await_current = None
        version = self.ledger.held(name)
        if version is None or state is None or state < MISSION_STATE_ACTIVE:
            return
        if state == MISSION_STATE_COMPLETE and now > craft.switched_at:
            end = len(version.mission.items)
        else:
            end = min(version.index_of(seq), len(version.mission.items) - 1)
        self._passed(craft, version, end, now)

    def _passed(self, craft: _Craft, version: MissionVersion, end: int, now: float) -> None:
        """Items before ``end`` that it went past without our hearing MISSION_ITEM_REACHED (a lost
        message, or a ground station that was down): reached, as its missions run item by item.
        Not while a new mission is on its way or it is being sent to another item, nor from a vehicle
        that is lost or reports a failure state: its share is someone else's, and it is not flying
        its mission (a failsafe or an upload may still move its MISSION_CURRENT)."""
        book = self.ledger.books[craft.name]
        if (craft.uploading is not None or craft.job in ("switch", "sync") or craft.await_current is not None
                or self._disarmed(craft) or book.status == "lost"
                or craft.tel.system_status in self.settings.failure_codes):
            return
        for j in range(max(0, book.cursor), min(end, len(version.mission.items))):
            latlon = version.latlon[j]
            self._emit(ItemReached(self.clock(), craft.name, version.number, version.offset + j, version.point_at(j),
                                   latlon[0] if latlon else None, latlon[1] if latlon else None, inferred=True))
            craft.progress.reached(now)

    def _judge(self, craft: _Craft, now: float) -> None:
        book = self.ledger.books[craft.name]
        tel = craft.tel
        if book.status == "idle":
            self._watch_standby(craft, now)
            return
        if book.status == "lost":
            if self._came_back(craft) and craft.job is None:
                self._emit(StatusChanged(self.clock(), craft.name, "back", "heard again"))
                self._sync(craft)
            return
        if book.status not in SEARCHING:
            return
        running = book.status == "running"
        in_mode = tel.armed and tel.in_mission_mode
        craft.out_of_mode_since = None if (in_mode or not running) else (craft.out_of_mode_since or now)
        self._watch_progress(craft, now)
        reason = loss_reason(tel, self.settings, now, running=running and craft.job is None, progress=craft.progress,
                             out_of_mode_since=craft.out_of_mode_since, heard_at=tel.last_heard or self._t0,
                             started=running)
        if reason is not None:
            if "silence_s" in reason:
                kind = "silence"
            elif "system status" in reason:
                kind = "failure"
            elif "mode_s" in reason:
                kind = "mode"
            else:
                kind = "stall"
            self._lose(craft, reason, kind)
            return
        if book.status == "waiting" and tel.mission_state == MISSION_STATE_ACTIVE and in_mode:
            self._emit(StatusChanged(self.clock(), craft.name, "running", "mission under way"))
            craft.progress.reset(now)
        elif (self.arm and book.status == "waiting" and not book.started and not craft.start_asked
              and craft.job is None and not craft.queue and book.held is not None
              and (self._disarmed(craft) or tel.mission_state == MISSION_STATE_NOT_STARTED)):
            # resumed after a run that stopped between this vehicle's upload and its start (a
            # stand-in just called in, say); one started by hand meanwhile goes on as it is
            self._start(craft)
        elif (book.status == "waiting" and book.started and craft.job is None and craft.uploading is None
              and book.reached and self._finished(craft)):
            # a short mission (a stand-in's, one point away) may end before a turn saw it under way
            self._emit(StatusChanged(self.clock(), craft.name, "complete", "its mission is done"))
        elif book.status == "running" and craft.job is None and craft.uploading is None:
            self._skip_searched(craft)
            if self._finished(craft):
                self._emit(StatusChanged(self.clock(), craft.name, "complete", "its mission is done"))
            elif tel.mission_state == MISSION_STATE_COMPLETE and self._replan is None and craft.await_current is None:
                self._want_replan(f"{craft.name}'s mission ended with points of it not searched")

    def _skip_searched(self, craft: _Craft) -> None:
        """A vehicle on its way to a point another vehicle has just searched is sent on to its next
        unsearched point, when the straight leg there keeps clear of the obstacles (else a re-plan
        routes it)."""
        tel, version = craft.tel, self.ledger.held(craft.name)
        if (version is None or tel.current_seq is None or tel.mission_state != MISSION_STATE_ACTIVE
                or craft.await_current is not None or tel.fix is None):
            return
        index = version.index_of(tel.current_seq)
        point = version.point_at(index)
        if point is None or self.ledger.searched.get(point, craft.name) == craft.name:
            return
        if self.ledger.books[craft.name].cursor > index:
            return  # it reached it first (it holds there)
        searched = self.ledger.searched
        nxt = next((j for j in range(index + 1, len(version.item_points))
                    if version.item_points[j] is not None and version.item_points[j] not in searched), None)
        if nxt is None:
            return
        frame = self.search.frame
        a = frame.lonlat_to_xy_array(np.array([[tel.fix.lon, tel.fix.lat]]))[0]
        b = self.search.points[version.item_points[nxt]]
        if not self.search.leg_clear(a, b):
            self._want_replan(f"{craft.name} is on its way to point {point}, already searched")
            return
        self._send_to(craft, version, version.offset + nxt, False, None)

    def _finished(self, craft: _Craft) -> bool:
        version = self.ledger.held(craft.name)
        if version is None or self.ledger.future_points(craft.name):
            return False
        tel = craft.tel
        if tel.mission_state == MISSION_STATE_COMPLETE:
            return True
        last_point = max((j for j, p in enumerate(version.item_points) if p is not None), default=-1)
        return self.ledger.books[craft.name].cursor > last_point

    def _watch_progress(self, craft: _Craft, now: float) -> None:
        fix = craft.tel.fix
        if fix is None or fix is craft.last_fix_seen:
            return
        craft.last_fix_seen = fix
        version = self.ledger.held(craft.name)
        if version is None or craft.tel.current_seq is None:
            return
        index = version.index_of(craft.tel.current_seq)
        latlon = version.latlon[index] if 0 <= index < len(version.latlon) else None
        if latlon is not None:
            craft.progress.approach(now, (version.number, index), ground_distance_m((fix.lat, fix.lon), latlon))

    def _ready(self, craft: _Craft, now: float) -> str | None:
        """None if an idle vehicle may be called in (its link is open and it was heard within
        ``silence_s``), else why not ("" while it may still be heard for the first time)."""
        if craft.vehicle.link_error:
            return f"{UNREACHABLE}: {craft.vehicle.link_error}"
        heard = craft.tel.last_heard
        if heard is not None and now - heard <= self.settings.silence_s:
            return None
        if heard is None and now - self._t0 <= self.settings.silence_s:
            return ""
        return f"{UNREACHABLE}: not heard for {self.settings.silence_s:g} s (silence_s); it cannot stand in"

    def _watch_standby(self, craft: _Craft, now: float) -> None:
        """An idle vehicle's reachability, reported when it changes (never an error for the run).
        One heard after a re-plan passed it by (points left that no vehicle has ahead, or may
        search) brings on another."""
        why = self._ready(craft, now)
        reason = self.ledger.books[craft.name].reason
        if why and not reason.startswith(UNREACHABLE):
            self._emit(StatusChanged(self.clock(), craft.name, "idle", why))
        elif why is None and reason.startswith(UNREACHABLE):
            self._emit(StatusChanged(self.clock(), craft.name, "idle", f"heard again; {STANDS_BY}"))
        if why is None and not craft.ready and self._replans and self.ledger.orphaned():
            self._unassignable = set()  # it may search what no vehicle could
            self._want_replan(f"{craft.name}, idle in the plan, is heard: it may stand in")
        craft.ready = why is None

    def _came_back(self, craft: _Craft) -> bool:
        tel = craft.tel
        if craft.loss_kind in (None, "refused") or tel.last_heard is None or tel.last_heard <= craft.lost_mono:
            return False
        if time.monotonic() - tel.last_heard > self.settings.silence_s:
            return False
        if craft.loss_kind == "failure":
            return tel.system_status not in self.settings.failure_codes
        if craft.loss_kind == "mode":
            return tel.armed and tel.in_mission_mode
        if craft.loss_kind == "stall":
            return craft.progress.since > craft.lost_mono
        return True

    def _lose(self, craft: _Craft, reason: str, kind: str) -> None:
        book = self.ledger.books[craft.name]
        if book.status == "lost":
            return
        if craft.job is not None or craft.queue:
            self._pool.cancel(craft.vehicle.channel)
            if craft.uploading is not None:
                self._emit(UploadFinished(self.clock(), craft.name, craft.uploading.number, False,
                                          "cancelled: the vehicle is lost"))
            craft.job, craft.uploading, craft.queue = None, None, []
        if self._replan is not None:
            self._replan.pending.discard(craft.name)
        craft.calling_in = None
        craft.loss_kind, craft.lost_mono = kind, time.monotonic()
        fix = craft.tel.fix
        self._emit(StatusChanged(self.clock(), craft.name, "lost", reason, fix.lat if fix else None,
                                 fix.lon if fix else None))
        self._want_replan(f"{craft.name} lost ({reason})")

    # --- re-planning ----------------------------------------------------------------------------
    def _want_replan(self, reason: str) -> None:
        if not self.settings.replan:
            return
        self._prunes = 0 if not reason.startswith("points searched") else self._prunes
        self._replan_reason = reason if self._replan_reason is None else self._replan_reason

    def _survivors(self) -> list[_Craft]:
        out = []
        for craft in self._crafts.values():
            book = self.ledger.books[craft.name]
            if (book.status in SEARCHING or book.status == "back") and book.held is not None and craft.job != "sync":
                out.append(craft)
        return out

    def _standings(self, crafts) -> dict[str, tuple[int, Survivor, int | None]]:
        """:meth:`_standing` of each, a point two of them are on their way to left to the nearer one."""
        out = {c.name: self._standing(c) for c in crafts}
        claims: dict[int, list[str]] = {}
        for name, (_, survivor, point) in out.items():
            if point is not None:
                claims.setdefault(point, []).append(name)
        for point, names in claims.items():
            names.sort(key=lambda n: (out[n][1].lead_nmi, n))
            for name in names[1:]:
                out[name] = self._standing(self._crafts[name], drop=True)
        return out

    def _standing(self, craft: _Craft, drop: bool = False) -> tuple[int, Survivor, int | None]:
        """Where a survivor stands for a re-plan: the index of the last item of its mission it keeps,
        the survivor as the policy sees it, and the point that item searches (if it is yet to).
        ``drop``: another vehicle nearer to it takes the point it is on its way to."""
        version = self.ledger.held(craft.name)
        book = self.ledger.books[craft.name]
        tel = craft.tel
        heading = book.cursor
        if tel.current_seq is not None and craft.await_current is None and tel.mission_state == MISSION_STATE_ACTIVE:
            heading = version.index_of(tel.current_seq)  # the item it is heading for (or holding at)
        heading = max(0, min(heading, len(version.mission.items) - 1))
        keep = kept_prefix(version.mission, heading) - 1
        cls = self.search.vehicle(craft.name).vehicle_class
        frame = self.search.frame
        here = self._here(craft)
        point = version.point_at(keep)
        reached = book.cursor > keep
        item = version.mission.items[keep]
        if point is not None and not reached and (drop or point in self.ledger.searched) and keep > 0:
            # another vehicle searched the point it is on its way to: it turns from where it is
            keep, item, point = keep - 1, None, None
        if item is not None and item.has_position and (item.x or item.y):
            start = tuple(float(c) for c in frame.lonlat_to_xy_array(np.array([[item.y, item.x]]))[0])
            lead = math.dist(here, start) if (here is not None and not reached) else 0.0
            if point is not None and not reached and point not in self.ledger.searched:
                lead += cls.dwell_s / 3600.0 * cls.speed_kn
            else:
                point = None
        else:
            start = here if here is not None else self.search.vehicle(craft.name).start
            lead, point = 0.0, None
        travelled = book.odometer_nmi
        if here is not None and book.last_position is not None:
            last = frame.lonlat_to_xy_array(np.array([[book.last_position[1], book.last_position[0]]]))[0]
            travelled += math.dist(here, last)
        return keep, Survivor(craft.name, cls.name, start, lead, self._endurance_left(craft, travelled, lead)), point

    def _here(self, craft: _Craft) -> tuple[float, float] | None:
        """Its last position fix in the plan's local frame (nmi), if it sent one."""
        fix = craft.tel.fix
        if fix is None:
            return None
        return tuple(float(c) for c in self.search.frame.lonlat_to_xy_array(np.array([[fix.lon, fix.lat]]))[0])

    def _endurance_left(self, craft: _Craft, travelled: float, lead: float) -> float:
        """The class's endurance less what it travelled and must still travel, and no more than its battery says."""
        cls = self.search.vehicle(craft.name).vehicle_class
        endurance = cls.endurance_nmi - travelled - lead
        if craft.tel.battery_percent is not None and math.isfinite(cls.endurance_nmi):
            endurance = min(endurance, craft.tel.battery_percent / 100.0 * cls.endurance_nmi - lead)
        return max(0.0, endurance)

    def _stand_ins(self, survivors: list[Survivor], now: float) -> list[Survivor]:
        """The idle vehicles a re-plan may call in: heard lately, free, and of a class that may
        search points no searching vehicle has ahead (the lost ones'), by the rule the re-plan
        applies to survivors (:func:`missionplan.replan.may_search`); each from where it is."""
        orphans = self.ledger.orphaned()
        if not orphans:
            return []
        out = []
        for craft in self._crafts.values():
            if (self.ledger.books[craft.name].status != "idle" or craft.job is not None or craft.queue
                    or self._ready(craft, now) is not None):
                continue
            here = self._here(craft)
            start = here if here is not None else self.search.vehicle(craft.name).start
            out.append(Survivor(craft.name, self.search.vehicle(craft.name).vehicle_class.name, start, 0.0,
                                self._endurance_left(craft, 0.0, 0.0)))
        may = may_search(self.search, list(survivors) + out, orphans)
        wanted = {self.search.value_class[p] for p in orphans}
        return [s for s in out if may[s.name] & wanted]

    def _drive_replan(self, now: float) -> None:
        run = self._replan
        if run is not None:
            if run.future is not None and run.future.done():
                self._replan_ready(run)
            if self._replan is run and run.future is None and not run.pending:
                self._replan = None
                self._check_revisits()
            return
        if self._replan_reason is None:
            if not self._busy_uploading():
                orphans = set(self.ledger.orphaned()) - self._unassignable
                if orphans and self.settings.replan and self._survivors():
                    self._replan_reason = f"{len(orphans)} points have no vehicle"
            if self._replan_reason is None:
                return
        if self._busy_uploading() or any(c.job == "sync" for c in self._crafts.values()):
            return
        survivors = self._survivors()
        standings = self._standings(survivors)
        stand_ins = self._stand_ins([s for _, s, _ in standings.values()], now) if self.standby else []
        if not survivors and not stand_ins:
            self._replan_reason = None
            return
        committed, taken, people = {}, set(), []
        for name, (keep, survivor, point) in standings.items():
            committed[name] = keep
            people.append(survivor)
            if point is not None:
                taken.add(point)
        for s in stand_ins:
            committed[s.name] = -1  # it holds nothing
            people.append(s)
        remaining = tuple(p for p in self.ledger.unsearched() if p not in taken)
        reason, self._replan_reason = self._replan_reason, None
        if not remaining and not any(self.ledger.future_points(c.name, committed[c.name] + 1) for c in survivors):
            return
        self._replans += 1
        request = ReplanRequest(self.search, tuple(people), remaining, self.ledger.owners([c.name for c in survivors]),
                                reason, self.seed + self._replans)
        self._emit(ReplanStarted(self.clock(), self._replans, reason, tuple(p.name for p in people), len(remaining),
                                 tuple(s.name for s in stand_ins)))
        self._replan = _Replan(self._replans, request, committed, self._executor.submit(self.policy, request))

    def _busy_uploading(self) -> bool:
        return any(c.job in ("upload", "start") or c.queue for c in self._crafts.values())

    def _replan_ready(self, run: _Replan) -> None:
        future, run.future = run.future, None
        try:
            result = future.result()
            check_policy_result(run.request, result)
        except Exception as exc:  # noqa: BLE001 - a policy's failure is reported, the fleet goes on
            self._emit(ReplanFinished(self.clock(), run.number, False, f"{type(exc).__name__}: {exc}",
                                      round(time.perf_counter() - run.started, 3)))
            # not asked again for the same points until a vehicle is lost or comes back
            self._unassignable = set(run.request.remaining)
            return
        unassigned = tuple(sorted(result.unassigned))
        routed = {p for r in result.routes for p in r.points}
        # what the policy placed nowhere is not asked of it again until something changes
        self._unassignable = set(run.request.remaining) - routed
        uncovered = 0.0
        if unassigned:
            others = [p for p in range(self.search.n_points) if p not in self._unassignable]
            uncovered = float(self.search.water_only_in(unassigned, others).area)
        self._emit(ReplanFinished(self.clock(), run.number, True, "", round(result.seconds, 3),
                                  tuple((r.vehicle, tuple(r.points)) for r in result.routes),
                                  tuple((r.vehicle, round(r.time_h, 4)) for r in result.routes), unassigned,
                                  round(uncovered, 3), tuple(result.notes)))
        self._send_routes(run, result)

    def _send_routes(self, run: _Replan, result: ReplanResult) -> None:
        survivors = {s.name: s for s in run.request.survivors}
        going = []
        for r in result.routes:
            book = self.ledger.books.get(r.vehicle)
            if book is not None and book.status == "idle":
                continue  # a stand-in: called in below, if it has points
            if r.vehicle not in self._crafts or book is None or not (book.status in SEARCHING or book.status == "back"):
                self._want_replan(f"{r.vehicle} is no longer searching")
                continue
            going.append(self._crafts[r.vehicle])
        fresh = self._standings(going)
        taken = {point: name for name, (_, _, point) in fresh.items() if point is not None}
        for r in result.routes:
            if self.ledger.books[r.vehicle].status == "idle":
                self._call_in(run, r, survivors[r.vehicle], taken)
                continue
            if r.vehicle not in fresh:
                continue
            craft = self._crafts[r.vehicle]
            held = self.ledger.held(r.vehicle)
            committed, now_standing, _ = fresh[r.vehicle]
            # what happened while the policy thought: points searched since, points a vehicle is now
            # on its way to (itself included), and the vehicle itself further along
            points = tuple(p for p in r.points if p not in self.ledger.searched and p not in taken)
            route = r
            if points != tuple(r.points) or committed != run.committed[r.vehicle]:
                start = now_standing.start
                route = PlannedRoute(r.vehicle, points)
            else:
                start = survivors[r.vehicle].start
            mission, item_points = continuation(self.search, r.vehicle, held.mission, held.item_points, committed,
                                                route, start)
            keep = kept_prefix(held.mission, committed)
            if self.ledger.books[r.vehicle].cursor > keep - 1:  # it has reached the committed item already
                mission = replace(mission, current_item=min(keep, len(mission.items) - 1))
            if tuple(item_points) == tuple(held.item_points) and mission_difference(
                    wire_items(mission, MissionType.MISSION), wire_items(held.mission, MissionType.MISSION),
                    autopilot=held.mission.autopilot) is None:
                # what it holds already: it goes on with it (a vehicle back, or done, is searching again)
                book = self.ledger.books[r.vehicle]
                if book.status in ("back", "complete"):
                    self._switched(craft, held, None, held.offset + book.cursor, False)
                continue
            run.pending.add(r.vehicle)
            self._upload(craft, mission, item_points, keep, run.number)

    def _call_in(self, run: _Replan, r: PlannedRoute, survivor: Survivor, taken: dict) -> None:
        """Sends a stand-in its share (if it has one and is still heard): its first mission, from
        where it was when the re-plan began (it has not moved since: it holds nothing)."""
        points = tuple(p for p in r.points if p not in self.ledger.searched and p not in taken)
        if not points:
            return
        craft = self._crafts[r.vehicle]
        if self._ready(craft, time.monotonic()) is not None:
            self._want_replan(f"{r.vehicle}, called in as a stand-in, is no longer heard")
            return
        route = r if points == tuple(r.points) else PlannedRoute(r.vehicle, points)
        mission, item_points = continuation(self.search, r.vehicle, self.standby[r.vehicle], (), 0, route,
                                            survivor.start)
        craft.calling_in = run.number
        run.pending.add(r.vehicle)
        self._upload(craft, mission, item_points, 0, run.number)

    def _check_revisits(self) -> None:
        """After a re-plan: a point searched while it was being sent may still lie ahead of a vehicle."""
        searched = self.ledger.searched
        ahead: dict[int, str] = {}
        trouble = []
        for craft in self._survivors():
            version = self.ledger.held(craft.name)
            cursor = self.ledger.books[craft.name].cursor
            for p in version.item_points[cursor:]:
                if p is None:
                    continue
                if p in searched or p in ahead:
                    trouble.append(p)
                ahead[p] = craft.name
        if trouble and self._prunes < MAX_PRUNES:
            self._prunes += 1
            self._want_replan(f"points searched while the last re-plan was sent are still ahead ({len(trouble)})")

    # --- the end --------------------------------------------------------------------------------
    def _check_end(self, now: float) -> None:
        if self._stop_reason is not None:
            self._end(self._stop_reason, complete=self.ledger.complete)
            return
        if self.ledger.complete:
            self._emit(SearchComplete(self.clock(), self.search.n_points,
                                      round(self.search.covered_fraction(self.ledger.searched), 6)))
            self._end("every detection point is searched", complete=True)
            return
        if self.max_seconds is not None and now - self._t0 > self.max_seconds:
            self._end(f"time limit of {self.max_seconds:g} s", complete=False)
            return
        if self._replan is not None or self._replan_reason is not None or any(c.job for c in self._crafts.values()):
            return
        books = self.ledger.books
        active = [n for n, b in books.items() if b.status in ("pending", "waiting", "running", "back")]
        if active:
            return
        left = len(self.ledger.unsearched())
        if not any(b.status == "complete" for b in books.values()):
            self._end(f"no vehicle is left searching; {left} detection points are not searched", complete=False)
        elif set(self.ledger.unsearched()) <= self._unassignable or not self.settings.replan:
            self._end(f"{left} detection points are left that no vehicle may search", complete=False)

    def _end(self, reason: str, complete: bool) -> None:
        if self.ended is not None:
            return
        event = RunEnded(self.clock(), reason, complete)
        self._emit(event)
        self.ended = event

    # --- reading ----------------------------------------------------------------------------------
    def state(self) -> FleetState:
        now = time.monotonic()
        vehicles = []
        for name, book in self.ledger.books.items():
            craft = self._crafts.get(name)
            version = self.ledger.held(name)
            left_nmi, left_h, eta = self._left(name, craft)
            tel = craft.tel if craft else None
            fix = tel.fix if tel else None
            vehicles.append(VehicleState(
                name, book.status, book.reason, book.held, book.reached, len(version.mission.items) if version else 0,
                sum(1 for v in self.ledger.searched.values() if v == name), len(self.ledger.future_points(name)),
                left_nmi, left_h, eta, (now - tel.last_heard) if tel and tel.last_heard else None,
                fix.lat if fix else None, fix.lon if fix else None, fix.depth_m if fix else None,
                tel.battery_percent if tel else None, self.ledger.called_in(name)))
        return FleetState(self.clock(), now - self._t0 if self._t0 else 0.0, self.search.n_points,
                          len(self.ledger.searched), tuple(vehicles), self._replans, self._replan is not None)

    def _left(self, name: str, craft: _Craft | None) -> tuple[float, float, float | None]:
        """Distance and mission time left on the mission it holds, and the wall time at its pace."""
        version = self.ledger.held(name)
        book = self.ledger.books[name]
        if version is None or book.status == "lost":
            return 0.0, 0.0, None
        cls = self.search.vehicle(name).vehicle_class
        pts = [ll for ll in version.latlon[book.cursor:] if ll is not None]
        fix = craft.tel.fix if craft else None
        if fix is not None:
            pts = [(fix.lat, fix.lon)] + pts
        metres = sum(ground_distance_m(a, b) for a, b in zip(pts[:-1], pts[1:]))
        holds = len(self.ledger.future_points(name)) * cls.dwell_s
        left_nmi = metres / METERS_PER_NMI
        left_h = left_nmi / cls.speed_kn + holds / 3600.0
        eta = None
        speed = craft.tel.speed_mps() if craft else None
        if speed and speed > 0 and left_h > 0:
            pace = speed / (cls.speed_kn * METERS_PER_NMI / 3600.0)  # mission seconds per wall second
            eta = left_h * 3600.0 / pace
        return left_nmi, left_h, eta

    def strangers(self) -> dict[str, int]:
        """Per vehicle, the datagrams its ``udpout:`` link ignored (from addresses other than the vehicle's)."""
        return {name: craft.vehicle.strangers for name, craft in self._crafts.items()}

    def report(self):
        """The :class:`~dispatch.live.report.OperationReport` of the run so far."""
        from .report import build_report

        return build_report(self)

    def write_report(self, path: str | Path) -> Path:
        """The report as JSON at ``path`` and its maps beside it (``.png``, ``.html``)."""
        return self.report().write(path, self.search, self.ledger.books)

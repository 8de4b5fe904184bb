"""Fleet operations: every vehicle at once, each with its own verdict.

Each vehicle's work is a job (a generator, see :mod:`dispatch.jobs`); the
pymavlink backend runs all of them on one selector loop, the mavsdk backend
one thread each.  For ``upload_fleet`` the job is: wait for the heartbeat,
check firmware and system id, upload the mission, read it back and compare,
then the geofence and rally points, then (optionally) start the mission.  A
vehicle's failure never stops the others.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Mapping

from missionplan.atomic import atomic_output_dir, check_replaceable_dir, safe_child
from missionplan.mission import Autopilot, Mission, MissionType, wire_items

from .capacity import VehicleCapacity, firmware_capacity, misfit
from .compare import mission_difference
from .convert import mission_from_wire
from .jobs import JobFailed
from .fleet import CAPACITY_KEYS, Fleet, FleetFileError, check_fleet_matches_plan, load_fleet
from .protocol import TransferError, mission_type_name
from .report import FleetReport, PingReport, PingResult, VehicleReport

ProgressFn = Callable[[str, str, int, int], None]  # (vehicle, phase, done, total)
BACKENDS = ("pymavlink", "mavsdk")
CLASH_LISTEN_S = 1.2  # a heartbeat period (1 s) and some
READ_BACK_ATTEMPTS = 3  # downloads answered MISSION_ACK ERROR (see _read_back)
STALE_ANSWERS_S = 0.3  # then this long for the vehicle's other answers to resent items
MAV_MISSION_ERROR = 1
BOOT_RETRY_S = 1.0  # between uploads to a vehicle whose storage is not ready (NO_SPACE after boot)
JUST_BOOTED_S = 60.0  # a NO_SPACE this soon after boot is storage not yet ready (SITL: several seconds)


def _autopilot_name(code: int | None) -> str:
    from pymavlink.dialects.v20 import common as mavlink2

    entry = mavlink2.enums["MAV_AUTOPILOT"].get(code)
    return f"{entry.name} ({code})" if entry is not None else str(code)


def open_session(fleet: Fleet, backend: str, *, timeout: float, retries: int, adaptive: bool,
                 deadline: float | None = None):
    if backend == "pymavlink":
        from .backend_pymavlink import PymavlinkSession

        return PymavlinkSession(fleet, timeout=timeout, retries=retries, adaptive=adaptive, deadline=deadline)
    if backend == "mavsdk":
        from .backend_mavsdk import MavsdkSession

        return MavsdkSession(fleet, timeout=timeout, retries=retries, adaptive=adaptive, deadline=deadline)
    raise FleetFileError(f"unknown backend {backend!r} (use {' or '.join(BACKENDS)})", key="--backend")


def _as_fleet(fleet: Fleet | str | Path) -> Fleet:
    return fleet if isinstance(fleet, Fleet) else load_fleet(fleet)


# --- plan folders ---------------------------------------------------------------------------------
def load_plan_dir(plan_dir: str | Path) -> dict[str, Mission]:
    """The missions of a ``missionplan plan -o OUT`` folder, by vehicle name (from summary.json).
    A vehicle the plan leaves idle (no points assigned) has no mission and is not in it: see
    :func:`read_plan_dir`."""
    return read_plan_dir(plan_dir)[0]


def read_plan_dir(plan_dir: str | Path) -> tuple[dict[str, Mission], tuple[str, ...]]:
    """(missions by vehicle name, the vehicles the plan leaves idle at their start) of a plan
    folder, from one read of its summary.json (``"idle": true``: no mission; uploading or running
    the plan skips them, see :func:`fleet_for_plan`)."""
    from missionplan.files import read_mission

    files, idle = _plan_files(plan_dir)
    return {name: read_mission(path) for name, path in files.items()}, idle


def fleet_for_plan(fleet: Fleet, missions, idle: tuple[str, ...], *, plan_source: object = None,
                   keep_idle: bool = False) -> tuple[Fleet, tuple[str, ...]]:
    """Checks ``fleet`` against every vehicle of the plan (idle ones included); returns it without
    the idle vehicles (with them if ``keep_idle``: ``dispatch run``'s stand-ins), and a note for
    each idle one (an idle vehicle is not an error)."""
    check_fleet_matches_plan(fleet, list(missions) + list(idle), plan_source=plan_source)
    then = ("nothing is uploaded to it at the start; it stands by to take over a lost vehicle's points"
            if keep_idle else "nothing to upload, it stays at its start")
    notes = tuple(f"{link.name} is idle in the plan (no points assigned): {then}"
                  for link in fleet.vehicles if link.name in idle)
    return (fleet if keep_idle else fleet.without(idle)), notes


def _plan_files(plan_dir: str | Path) -> tuple[dict[str, Path], tuple[str, ...]]:
    """(mission file by vehicle name, idle vehicles) of a plan folder."""
    from missionplan.errors import MissionFileError

    plan_dir = Path(plan_dir)
    if not plan_dir.is_dir():
        raise MissionFileError("plan folder not found", file=plan_dir)
    summary_path = plan_dir / "summary.json"
    files: dict[str, Path] = {}
    idle: list[str] = []
    if summary_path.exists():
        try:
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise MissionFileError(f"cannot read: {exc}", file=summary_path) from None
        vehicles = summary.get("vehicles") if isinstance(summary, dict) else None
        if not isinstance(vehicles, list):
            raise MissionFileError("no 'vehicles' list", file=summary_path, key="vehicles")
        for i, v in enumerate(vehicles):
            try:
                name = v["name"]
                rel = (v.get("files") or {}).get("plan") or (v.get("files") or {}).get("waypoints")
            except (TypeError, KeyError, AttributeError):
                raise MissionFileError("needs name and files.plan", file=summary_path,
                                       key=f"vehicles[{i}]") from None
            if v.get("idle") is True:
                idle.append(str(name))
                continue
            if not rel:
                raise MissionFileError("names no plan or waypoints file", file=summary_path,
                                       key=f"vehicles[{i}].files")
            files[str(name)] = plan_dir / rel
    else:
        files = {p.stem: p for p in sorted(plan_dir.glob("*.plan"))}
        if not files:
            raise MissionFileError("no summary.json and no .plan files", file=plan_dir)
    return files, tuple(idle)


# --- upload ---------------------------------------------------------------------------------------
class _Acc:
    """Mutable bookkeeping for one vehicle while its thread runs; frozen into a VehicleReport at the end."""

    def __init__(self, name: str, system_id: int, mission: Mission):
        self.name, self.system_id = name, system_id
        self.mission_items = len(mission.items)
        self.wire_items = len(mission.items) + (1 if mission.has_home_item else 0)
        self.mission = "not sent"
        self.fence_items = self.rally_items = 0
        self.fence = self.rally = "none"
        self.started = False
        self.autopilot = self.vehicle_type = None
        self.notes: list[str] = []

    def report(self, vehicle, ok: bool, reason: str, seconds: float) -> VehicleReport:
        return VehicleReport(
            name=self.name, system_id=self.system_id, ok=ok, reason=reason, mission_items=self.mission_items,
            wire_items=self.wire_items, retries=vehicle.retries if vehicle else 0,
            bytes_sent=vehicle.bytes_sent if vehicle else 0,
            bytes_received=vehicle.bytes_received if vehicle else 0, seconds=seconds, mission=self.mission,
            fence_items=self.fence_items, rally_items=self.rally_items, fence=self.fence, rally=self.rally,
            started=self.started, autopilot=self.autopilot, vehicle_type=self.vehicle_type,
            notes=tuple(self.notes), strangers=vehicle.strangers if vehicle else 0)


class _Failed(Exception):
    pass


def _read_back(vehicle, mission_type: int, progress, expected: int | None = None):
    """Job: the download of what the vehicle holds.  ArduPilot answers an item that arrives after
    its upload has ended (our resend of the last item, when its final MISSION_ACK was late) with
    MISSION_ACK ERROR; arriving during the read-back that follows, that answer is not the read-back's
    own, so a download answered ERROR is tried again (``READ_BACK_ATTEMPTS`` in all)."""
    for attempt in range(READ_BACK_ATTEMPTS):
        try:
            return (yield from vehicle.download(mission_type, progress, expected=expected))
        except TransferError as exc:
            if exc.result != MAV_MISSION_ERROR or attempt == READ_BACK_ATTEMPTS - 1:
                raise
        # let the other stale answers come (and go) before asking again
        end = time.monotonic() + STALE_ANSWERS_S
        while time.monotonic() < end:
            yield end - time.monotonic()


def _upload_extra(vehicle, acc: _Acc, mission: Mission, items, mission_type: int, verify: bool, progress,
                  capacity: VehicleCapacity | None = None) -> str:
    """Fence or rally: returns its status; a vehicle without support is reported, not failed.

    With nothing of this type in the plan, an empty upload clears what the vehicle holds ("cleared");
    a vehicle without the type then has nothing to clear ("none")."""
    label = mission_type_name(mission_type)
    try:
        yield from vehicle.upload(items, mission_type, progress)
    except TransferError as exc:
        if not items:
            if exc.kind == "unsupported":
                return "none"
            raise _Failed(f"could not clear the vehicle's old {label}: {exc.reason}") from None
        # UNSUPPORTED, or ACCEPTED without asking for a single item: a vehicle without this mission type.
        if exc.kind == "unsupported" or (exc.kind == "partial" and exc.at_item == 0):
            acc.notes.append(f"{label} not supported by the vehicle ({exc.reason}); not uploaded")
            return "unsupported"
        if exc.kind == "no_space":
            raise _Failed((yield from _no_space_reason(vehicle, exc, capacity, len(items), mission_type, 0.0))) \
                from None
        # A lost final ACK after every item went out (ArduPilot does not ACK a repeated last
        # item): as for the mission, only the read-back can tell.
        if not (exc.kind == "timeout" and exc.at_item == len(items) and verify):
            raise _Failed(exc.reason) from None
        acc.notes.append(f"no {label} MISSION_ACK after the last item; judged by read-back")
    if not verify:
        return "uploaded" if items else "cleared"
    try:
        got = yield from _read_back(vehicle, mission_type, progress, expected=len(items) if items else None)
    except TransferError as exc:
        if exc.kind == "mismatch":
            if exc.at_item == 0:  # the count it holds
                acc.notes.append(f"{label} not supported by the vehicle (it reports 0 {label} items after the "
                                 "upload)")
                return "unsupported"
            raise _Failed(f"{label} verification failed: {exc.reason}") from None
        if exc.kind == "unsupported":
            if items:
                acc.notes.append(f"{label} not supported by the vehicle ({exc.reason})")
            return "unsupported" if items else "none"
        raise _Failed(f"{label} verify: {exc.reason}") from None
    if not items:
        if got:
            raise _Failed(f"the vehicle still holds {len(got)} {label} items after clearing them")
        return "cleared"
    if not got and items:
        acc.notes.append(f"{label} not supported by the vehicle (it reports 0 {label} items after the upload)")
        return "unsupported"
    diff = mission_difference(items, got, autopilot=mission.autopilot, mission_type=mission_type)
    if diff is not None:
        raise _Failed(f"{label} verification failed: {diff}")
    return "verified"


def _capacity_of(link, autopilot: int, vehicle_type: int) -> VehicleCapacity | None:
    base = firmware_capacity(autopilot, vehicle_type)
    if base is None:
        return None
    return base.with_overrides(**{key: getattr(link, key) for key in CAPACITY_KEYS})


def _no_space_reason(vehicle, exc: TransferError, capacity: VehicleCapacity | None, count: int, mission_type: int,
                     boot_wait: float):
    """Job: why a vehicle answered NO_SPACE to a plan that fits its firmware, in words: its storage is not
    ready yet (right after boot, as ArduPilot SITL for several seconds), or it holds less than usual."""
    uptime = yield from vehicle.uptime(min(2.0, max(0.3, 2 * vehicle.timer_value)))
    label = mission_type_name(mission_type)
    if uptime is not None and uptime < JUST_BOOTED_S:
        tail = (f"still refused after waiting --boot-wait {boot_wait:g} s" if boot_wait > 0 else
                "upload again with --boot-wait 10 to keep retrying for 10 s")
        return (f"{exc.reason} {uptime:.0f} s after the vehicle booted: its {label} storage is not ready yet "
                f"(ArduPilot refuses uploads for several seconds after start-up); {tail}")
    usual = (f", though one running {capacity.name} holds {capacity.limit(mission_type)}" if capacity else "")
    when = f"it booted {uptime:.0f} s ago" if uptime is not None else "its time since boot is unknown"
    return f"{exc.reason}: the vehicle cannot hold {count} {label} items{usual} ({when}); its {label} was not replaced"


def _upload_with_boot_wait(vehicle, items, progress, boot_wait: float, capacity: VehicleCapacity | None):
    """Job: the mission upload, retried while a just-booted vehicle answers NO_SPACE, for up to ``boot_wait`` s."""
    give_up = time.monotonic() + boot_wait
    while True:
        try:
            return (yield from vehicle.upload(items, MissionType.MISSION, progress))
        except TransferError as exc:
            if exc.kind != "no_space":
                raise
            if time.monotonic() + BOOT_RETRY_S > give_up:
                exc.reason = yield from _no_space_reason(vehicle, exc, capacity, len(items), MissionType.MISSION,
                                                         boot_wait)
                raise
        if progress is not None:
            progress("vehicle storage not ready (NO_SPACE), waiting", 0, 1)
        end = time.monotonic() + BOOT_RETRY_S
        while time.monotonic() < end:
            yield end - time.monotonic()


def _with_signing_problem(vehicle, reason: str) -> str:
    """A vehicle that seems silent or deaf because of MAVLink 2 signing: say so."""
    problem = vehicle.signing_problem()
    return f"{reason}: {problem}" if problem else reason


def _upload_one(vehicle, link, mission: Mission, *, verify: bool, start: bool, heartbeat_timeout: float,
                progress: ProgressFn | None, boot_wait: float = 0.0):
    """The whole upload of one vehicle, as a job (see dispatch.jobs); returns its VehicleReport."""
    t0 = time.perf_counter()
    acc = _Acc(link.name, link.system_id, mission)
    reboots_before = None

    def prog(phase: str, done: int, total: int) -> None:
        if progress is not None:
            progress(link.name, phase, done, total)

    try:
        if vehicle.link_error:
            raise _Failed(vehicle.link_error)
        prog("waiting for heartbeat", 0, 1)
        hb = yield from vehicle.wait_heartbeat(heartbeat_timeout)
        if hb is None:
            others = vehicle.heard_systems()
            heard = f" (heard system ids {', '.join(map(str, others))} instead)" if others else ""
            raise _Failed(f"no heartbeat from system {link.system_id} on {link.connection} within "
                          f"{heartbeat_timeout:g} s{heard}")
        heard_at = time.monotonic()
        acc.autopilot, acc.vehicle_type = hb.autopilot, hb.vehicle_type
        if int(mission.autopilot) != Autopilot.GENERIC and hb.autopilot != int(mission.autopilot):
            raise _Failed(f"wrong firmware: the vehicle's heartbeat says autopilot {_autopilot_name(hb.autopilot)}, "
                          f"the plan is for {_autopilot_name(int(mission.autopilot))} (firmwareType)")
        clash = vehicle.clash()
        if clash:
            raise _Failed(clash)
        items = wire_items(mission, MissionType.MISSION)
        capacity = _capacity_of(link, hb.autopilot, hb.vehicle_type)
        problem = misfit(mission, capacity, len(items)) if capacity is not None else None
        if problem:
            raise _Failed(f"the plan does not fit the vehicle: {problem[0]}; nothing was sent")
        reboots_before = vehicle.reboots()
        vehicle.expect_readback(verify)
        acc.mission = "failed"  # until the upload (and the read-back) say otherwise
        ack_missing = False
        try:
            yield from _upload_with_boot_wait(vehicle, items, prog, boot_wait, capacity)
        except TransferError as exc:
            # A lost final ACK after every item went out: only the read-back can tell.
            if exc.kind == "timeout" and exc.at_item == len(items) and verify:
                ack_missing = True
                acc.notes.append("no MISSION_ACK after the last item; judged by read-back")
            else:
                raise _Failed(exc.reason) from None
        if verify:
            try:
                got = yield from _read_back(vehicle, MissionType.MISSION, prog, expected=len(items))
            except TransferError as exc:
                if exc.kind == "mismatch":
                    raise _Failed(f"mission verification failed: {exc.reason}") from None
                raise _Failed(f"mission verify: {exc.reason}") from None
            diff = mission_difference(items, got, autopilot=mission.autopilot)
            if diff is not None:
                raise _Failed(f"mission verification failed: {diff}")
            acc.mission = "verified"
        elif ack_missing:
            raise _Failed("mission upload: no MISSION_ACK after the last item")
        else:
            acc.mission = "uploaded"
        # Like QGroundControl, the plan is the vehicle's whole state: a plan without a fence (or
        # rally points) clears the vehicle's old one, which could belong to another area.
        fence, rally = wire_items(mission, MissionType.FENCE), wire_items(mission, MissionType.RALLY)
        acc.fence_items, acc.rally_items = len(fence), len(rally)
        acc.fence = yield from _upload_extra(vehicle, acc, mission, fence, MissionType.FENCE, verify, prog, capacity)
        acc.rally = yield from _upload_extra(vehicle, acc, mission, rally, MissionType.RALLY, verify, prog, capacity)
        if start:
            first = 1 if mission.has_home_item else 0
            try:
                yield from vehicle.set_current(first)
                if hb.autopilot == Autopilot.ARDUPILOT:
                    yield from vehicle.start(0, 0)  # "from the current item": ArduPilot denies an item range
                else:
                    yield from vehicle.start(first, max(first, len(items) - 1))
            except TransferError as exc:
                raise _Failed(f"start: {exc.reason}") from None
            acc.started = True
        # On a listening link a second vehicle with this id shows within a heartbeat period of the first.
        clash = yield from vehicle.wait_clash(max(0.0, heard_at + CLASH_LISTEN_S - time.monotonic()))
        if clash:
            raise _Failed(clash)
        prog("done", 1, 1)
        return acc.report(vehicle, True, "", time.perf_counter() - t0)
    except _Failed as exc:
        reason = _with_signing_problem(vehicle, str(exc))
        if reboots_before is not None and "timeout" in reason:
            # A vehicle that restarts mid-transfer just goes quiet; its clock tells, once it is back.
            if (yield from vehicle.wait_reboot(reboots_before, 2.5)):
                reason = f"the vehicle rebooted during the transfer (its time since boot went back): {reason}"
        if not reason.startswith("system id clash"):
            # Two vehicles answering as one id make transfers fail in odd ways: name the cause.
            clash = yield from vehicle.wait_clash(1.2)
            if clash:
                reason = f"{clash} ({reason})"
        prog("failed", 1, 1)
        return acc.report(vehicle, False, reason, time.perf_counter() - t0)
    except Exception as exc:  # a bug or an OS error for one vehicle must not take the fleet down
        prog("failed", 1, 1)
        return acc.report(vehicle, False, f"internal error: {type(exc).__name__}: {exc}", time.perf_counter() - t0)


def _cross_link_warnings(fleet: Fleet, session) -> list[str]:
    """The same system id answering on two links used by this fleet: legal for us, confusing for QGC."""
    systems = getattr(session, "systems_by_link", lambda: {})()
    by_sysid: dict[int, list[str]] = {}
    for conn, seen in systems.items():
        for sysid in seen:
            by_sysid.setdefault(sysid, []).append(conn)
    out = []
    for sysid, conns in sorted(by_sysid.items()):
        if len(conns) > 1:
            out.append(f"system id {sysid} answers on {len(conns)} links ({', '.join(conns)}): other ground "
                       "stations will merge these vehicles; give each vehicle its own system id")
    return out


def upload_fleet(missions: Mapping[str, Mission] | str | Path, fleet: Fleet | str | Path, *,
                 timeout: float = 1.5, retries: int = 5, adaptive: bool = False, verify: bool = True,
                 start: bool = False, backend: str = "pymavlink", progress: ProgressFn | None = None,
                 only: list[str] | None = None, heartbeat_timeout: float = 5.0,
                 boot_wait: float = 0.0, deadline: float | None = None) -> FleetReport:
    """Upload every vehicle's mission (and fence and rally points) concurrently; verify each by read-back.

    ``missions`` is ``{vehicle name: Mission}`` or a plan output folder.  ``progress`` is
    called as ``progress(vehicle, phase, done, total)``.  ``boot_wait``: keep retrying for
    that long while a vehicle answers NO_SPACE (a just-started ArduPilot SITL does for
    several seconds); 0 reports it at once.  Vehicles of the
    plan without a fleet entry are listed in ``FleetReport.skipped`` and make the report not
    ``ok``, unless ``only`` names the vehicles to upload; fleet vehicles the plan does not have
    raise :class:`~dispatch.fleet.FleetFileError`.

    Every transfer (each upload, each read-back) has an overall budget of ``timeout`` x
    (``retries`` + 1 + 3 x (items + 1)) seconds (:func:`dispatch.protocol.transfer_budget`), or
    ``deadline`` seconds when given, so that a vehicle that keeps a transfer going cannot keep it
    going for ever.  A plan larger than its firmware holds (:mod:`dispatch.capacity`, or the
    fleet file's ``max_mission_items`` and the like) raises :class:`~missionplan.errors.MissionFileError` before any
    vehicle is touched.
    """
    fleet = _as_fleet(fleet).only(only)
    source = None
    idle: tuple[str, ...] = ()
    if not isinstance(missions, Mapping):
        source = missions
        missions, idle = read_plan_dir(missions)
    fleet, notes = fleet_for_plan(fleet, missions, idle, plan_source=source)
    if timeout <= 0:
        raise FleetFileError("must be positive", key="--timeout")
    if retries < 0:
        raise FleetFileError("must be 0 or more", key="--retries")
    if deadline is not None and not deadline > 0:
        raise FleetFileError("must be positive", key="--deadline")
    check_plans_fit(missions, fleet, plan_source=source)
    skipped = tuple(n for n in missions if n not in fleet.by_name()) if not only else ()
    t0 = time.perf_counter()
    with open_session(fleet, backend, timeout=timeout, retries=retries, adaptive=adaptive,
                      deadline=deadline) as session:
        vehicles = [session.vehicle(link) for link in fleet.vehicles]
        jobs = [(v, _upload_one(v, link, missions[link.name], verify=verify, start=start,
                                heartbeat_timeout=heartbeat_timeout, progress=progress, boot_wait=boot_wait))
                for v, link in zip(vehicles, fleet.vehicles)]
        results = session.run(jobs)
        reports = tuple(r if isinstance(r, VehicleReport) else
                        _Acc(link.name, link.system_id, missions[link.name]).report(None, False, f"internal error: {r}",
                                                                                     0.0)
                        for r, link in zip(results, fleet.vehicles))
        warnings = _cross_link_warnings(fleet, session)
    return FleetReport(reports, time.perf_counter() - t0, backend, tuple(warnings), skipped, notes)


def check_plans_fit(missions: Mapping[str, Mission], fleet: Fleet, *, plan_source: object = None) -> None:
    """Every fleet vehicle's plan fits its firmware (as the plan names it): else one line, nothing sent."""
    from missionplan.errors import MissionFileError

    for link in fleet.vehicles:
        mission = missions[link.name]
        capacity = _capacity_of(link, int(mission.autopilot), int(mission.vehicle_type))
        if capacity is None:
            continue  # a generic plan: checked against the vehicle's heartbeat instead
        problem = misfit(mission, capacity, len(wire_items(mission, MissionType.MISSION)))
        if problem:
            reason, key = problem
            raise MissionFileError(f"{reason}; nothing was sent to any vehicle (for a vehicle that holds more, "
                                   f"give it {key} in {fleet.source or 'the fleet'})",
                                   file=plan_source, key=f"vehicle {link.name}")


# --- download, clear, ping ------------------------------------------------------------------------
def _download_one(vehicle, link, heartbeat_timeout: float, progress):
    """Job: ``(name, Mission | None, failure reason, notes)``."""
    if vehicle.link_error:
        return link.name, None, vehicle.link_error, []
    hb = yield from vehicle.wait_heartbeat(heartbeat_timeout)
    if hb is None:
        return link.name, None, _with_signing_problem(
            vehicle, f"no heartbeat from system {link.system_id} on {link.connection}"), []
    notes = []

    def prog(phase, done, total):
        if progress is not None:
            progress(link.name, phase.replace("verify", "download"), done, total)

    try:
        items = yield from vehicle.download(MissionType.MISSION, prog)
    except TransferError as exc:
        return link.name, None, _with_signing_problem(vehicle, exc.reason), []
    extra = {}
    for mt in (MissionType.FENCE, MissionType.RALLY):
        try:
            extra[mt] = yield from vehicle.download(mt, prog)
        except TransferError as exc:
            extra[mt] = []
            notes.append(f"{mission_type_name(mt)}: {exc.reason}")
    mission = mission_from_wire(items, extra[MissionType.FENCE], extra[MissionType.RALLY],
                                autopilot=hb.autopilot, vehicle_type=hb.vehicle_type)
    return link.name, mission, "", notes


def _run_each(session, fleet: Fleet, job_for) -> list:
    vehicles = [session.vehicle(link) for link in fleet.vehicles]
    results = session.run([(v, job_for(v, link)) for v, link in zip(vehicles, fleet.vehicles)])
    return results


def download_fleet(fleet: Fleet | str | Path, output_dir: str | Path | None = None, *, timeout: float = 1.5,
                   retries: int = 5, adaptive: bool = False, backend: str = "pymavlink", only=None,
                   heartbeat_timeout: float = 5.0, progress: ProgressFn | None = None,
                   deadline: float | None = None):
    """Each vehicle's current mission, fence and rally points as a Mission.

    Returns ``(missions, failures)``: ``{name: Mission}`` and ``{name: reason}``.  With
    ``output_dir``, writes ``NAME.plan`` and ``NAME.waypoints`` for every vehicle that
    answered (the folder is replaced atomically).
    """
    fleet = _as_fleet(fleet).only(only)

    def is_download_file(rel: str) -> bool:
        return "/" not in rel and rel.endswith((".plan", ".waypoints"))

    if output_dir is not None:  # before any vehicle is asked: a bad folder is the user's to fix first
        check_replaceable_dir(output_dir, what="a download", allowed=is_download_file)
    with open_session(fleet, backend, timeout=timeout, retries=retries, adaptive=adaptive,
                      deadline=deadline) as session:
        results = _run_each(session, fleet, lambda v, l: _download_one(v, l, heartbeat_timeout, progress))
    missions, failures = {}, {}
    for link, r in zip(fleet.vehicles, results):
        if isinstance(r, JobFailed):
            failures[link.name] = f"internal error: {r}"
        elif r[1] is None:
            failures[link.name] = r[2]
        else:
            missions[link.name] = r[1]
    if output_dir is not None and missions:
        from missionplan.files import write_plan, write_wpl

        check_replaceable_dir(output_dir, what="a download", allowed=is_download_file)  # again: it may have changed

        with atomic_output_dir(output_dir) as tmp:
            for name, mission in missions.items():
                write_plan(mission, safe_child(tmp, f"{name}.plan"))
                write_wpl(mission, safe_child(tmp, f"{name}.waypoints"))
    return missions, failures


def _clear_one(vehicle, link, heartbeat_timeout: float):
    if vehicle.link_error:
        return vehicle.link_error
    if (yield from vehicle.wait_heartbeat(heartbeat_timeout)) is None:
        return _with_signing_problem(vehicle, f"no heartbeat from system {link.system_id} on {link.connection}")
    try:
        yield from vehicle.clear(MissionType.MISSION)
    except TransferError as exc:
        return _with_signing_problem(vehicle, exc.reason)
    for mt in (MissionType.FENCE, MissionType.RALLY):
        try:
            yield from vehicle.clear(mt)
        except TransferError as exc:
            if exc.kind not in ("unsupported", "timeout"):
                return exc.reason
    return ""


def clear_fleet(fleet: Fleet | str | Path, *, timeout: float = 1.5, retries: int = 5, backend: str = "pymavlink",
                only=None, heartbeat_timeout: float = 5.0, deadline: float | None = None) -> dict[str, str]:
    """MISSION_CLEAR_ALL for mission, fence and rally on every vehicle; ``{name: ""}`` or why it failed."""
    fleet = _as_fleet(fleet).only(only)
    with open_session(fleet, backend, timeout=timeout, retries=retries, adaptive=False,
                      deadline=deadline) as session:
        results = _run_each(session, fleet, lambda v, l: _clear_one(v, l, heartbeat_timeout))
    return {link.name: (f"internal error: {r}" if isinstance(r, JobFailed) else r)
            for link, r in zip(fleet.vehicles, results)}


def _ping_one(vehicle, link, wait: float):
    if vehicle.link_error:
        return PingResult(link.name, link.system_id, False, reason=vehicle.link_error)
    t0 = time.monotonic()
    hb = yield from vehicle.wait_heartbeat(wait)
    if hb is None:
        others = vehicle.heard_systems()
        return PingResult(link.name, link.system_id, False, reason=_with_signing_problem(vehicle, (
            f"nothing from system {link.system_id} on {link.connection} in {wait:g} s"
            + (f" (heard system ids {', '.join(map(str, others))})" if others else ""))))
    # Listen a little longer: a second sender with the same id shows up within a heartbeat period.
    end = max(t0 + wait, time.monotonic() + 1.2)
    while time.monotonic() < end:
        yield end - time.monotonic()
    return PingResult(link.name, link.system_id, True, hb.autopilot, hb.vehicle_type, hb.component_id,
                      vehicle.clash() or "")


def ping_fleet(fleet: Fleet | str | Path, *, wait: float = 3.0, only=None) -> PingReport:
    """Which fleet vehicles send a heartbeat within ``wait`` seconds, and what they say they are."""
    from .backend_pymavlink import PymavlinkSession

    fleet = _as_fleet(fleet).only(only)
    with PymavlinkSession(fleet) as session:
        results = _run_each(session, fleet, lambda v, l: _ping_one(v, l, wait))
        final = tuple(r if isinstance(r, PingResult) else PingResult(l.name, l.system_id, False, reason=str(r))
                      for r, l in zip(results, fleet.vehicles))
        named = {(str(l.endpoint), l.system_id) for l in fleet.vehicles}
        others = tuple(f"system {s} on {conn}" for conn, seen in session.systems_by_link().items()
                       for s in seen if (conn, s) not in named)
        warnings = tuple(_cross_link_warnings(fleet, session)) + tuple(
            r.reason for r in final if r.answered and r.reason)
    return PingReport(final, warnings, others)


def _stderr_progress(quiet: bool) -> ProgressFn | None:
    """Per-vehicle progress lines on stderr, at most one per vehicle every half second."""
    if quiet:
        return None
    last: dict[str, tuple[float, str]] = {}
    lock = threading.Lock()

    def show(name: str, phase: str, done: int, total: int) -> None:
        now = time.monotonic()
        with lock:
            t, p = last.get(name, (-1e9, ""))
            if phase == p and now - t < 0.5 and done < total:
                return
            last[name] = (now, phase)
            tail = f" {done}/{total}" if total > 1 else ""
            print(f"{name}: {phase}{tail}", file=sys.stderr, flush=True)

    return show

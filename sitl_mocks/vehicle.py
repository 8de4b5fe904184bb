"""One mock vehicle: a MAVLink autopilot on a UDP port of 127.0.0.1, put together from small parts.

It answers whoever spoke to it (``udpout:127.0.0.1:PORT``), and with ``gcs_address`` also sends there from the
start, as SITL's ``--out``.  Parts: :mod:`.link` (socket, faults, MAVLink, signing, peers); :mod:`.ardupilot_server`
or :mod:`.px4_server` on :mod:`.mission_server` (missions, fences, rally points); :mod:`.autopilot` (modes, the
mission flown, telemetry); :mod:`.commands`; :mod:`.persistence` (JSON).  All protocol work runs in the thread of
an :class:`~sitl_mocks.loop.EventLoop` (shared by a fleet); the public methods are safe from any thread.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from . import flavours as fl
from .ardupilot_server import ArduPilotMissionServer
from .autopilot import Autopilot
from .commands import CommandServer
from .faults import Faults
from .flavours import FENCE, MISSION, RALLY
from .link import Link, parse_signing_key
from .loop import EventLoop, Timer
from .mission_server import MissionServer
from .motion import MissionRunner
from .persistence import snapshot, write_snapshot
from .px4_server import PX4MissionServer
from .recorder import Recorder
from .schedule import KINDS, FlightEvent, schedule_for
from .stats import Stats

__all__ = ["DEFAULT_HOME", "MockVehicle", "Stats"]

# ArduPilot SITL's default location (CMAC, Canberra), on the water surface for a submarine.
DEFAULT_HOME = (-35.3632621, 149.1652374, 0.0)


def _mission_server_class(flavour: fl.Flavour) -> type[MissionServer]:
    return PX4MissionServer if flavour.name == "px4" else ArduPilotMissionServer


def _non_negative_or_none(value, name: str):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a number of seconds >= 0, got {value!r}")
    return float(value)


# Names spelled one way across the project (the fleet file's system_id): the short forms are refused.
RENAMED = {"sysid": "system_id", "compid": "component_id", "sysid_base": "system_id_base"}


def refuse_renamed(where: str, kwargs: dict) -> None:
    """A TypeError for unexpected keyword arguments that names the right spelling of a renamed one."""
    if kwargs:
        name = next(iter(kwargs))
        right = RENAMED.get(name)
        raise TypeError(f"{where}() got an unexpected keyword argument {name!r}"
                        + (f": it is spelled {right}=" if right else ""))


class MockVehicle:
    """A mock autopilot. Use as a context manager, or call :meth:`start` and :meth:`stop`."""

    def __init__(
        self,
        system_id: int = 1,
        port: int = 0,
        flavour: str = "ardupilot",
        mav_type: int = 12,
        faults: Faults | None = None,
        seed: int = 0,
        store_dir: str | os.PathLike | None = None,
        signing_key: bytes | str | None = None,
        *,
        host: str = "127.0.0.1",
        gcs_address: tuple[str, int] | None = None,
        mavlink_version: int = 2,
        home: tuple[float, float, float] = DEFAULT_HOME,
        cruise_speed_mps: float = 1.5,
        time_scale: float = 1.0,
        supports_fence_rally: bool = True,
        capacity: dict[int, int] | None = None,
        rerequest_s: float | None = None,
        upload_timeout_s: float | None = None,
        uid: int | None = None,
        uptime_s: float = 0.0,
        rng: np.random.Generator | None = None,
        loop: EventLoop | None = None,
        arming_required: bool = False,
        schedule: Iterable[FlightEvent] = (),
        position_noise_m: float = 0.0,
        record_dir: str | os.PathLike | None = None,
        prearm_failure: str | None = None,
        battery_range_m: float | None = None,
        heartbeat_period_s: float = 1.0,
        stray_item_errors: bool = False,
        position_after_s: float | None = None,
        gcs_failsafe_s: float | None = None,
        gcs_system_id: int = 255,
        sim_clock: bool = False,
        **renamed: Any,
    ) -> None:
        """Flight options (see :mod:`sitl_mocks.autopilot`): ``arming_required`` makes the vehicle move
        only when armed and refuse a start as its firmware does (ArduSub: MISSION_START needs arming);
        ``schedule``: :class:`~sitl_mocks.schedule.FlightEvent` s (this vehicle's system id only);
        ``position_noise_m``: the standard deviation of the noise on GLOBAL_POSITION_INT, in metres
        each way; ``record_dir``: write what it flies (:mod:`sitl_mocks.recorder`);
        ``prearm_failure``: arming is refused with this reason; ``battery_range_m``: SYS_STATUS reports
        the battery left as the share of this distance not yet travelled (else -1, unknown);
        ``heartbeat_period_s``: HEARTBEAT, SYS_STATUS and MISSION_CURRENT go out this often (1 s, as
        ArduPilot's and PX4's heartbeat).  ``stray_item_errors``: the ArduPilot flavour answers a
        mission item that comes when no upload runs (a resent last item after the final MISSION_ACK,
        an item after a reboot) with MISSION_ACK ERROR, as ArduPilot does.  Off by default, so that
        other tests see only the answers they are about; tests/dispatch/test_dispatch_mocks.py turns
        it on to prove that dispatch tells such a stale answer from its own transfer's.

        As the ArduSub SITL (ArduPilot flavour, with ``arming_required``): AUTO (MISSION_START,
        DO_SET_MODE) is refused until ``position_after_s`` simulated seconds after boot (default:
        the flavour's, 45 s; 0 without arming); ``gcs_failsafe_s``: the GCS-heartbeat failsafe in
        simulated seconds (ArduSub: 5; default off, since at thousands of times real time no ground
        station keeps up), for the heartbeat of system ``gcs_system_id``; ``sim_clock``: time_boot_ms
        runs at the time scale (see :mod:`sitl_mocks.autopilot`).  A submarine on the ArduPilot
        flavour runs its mission as ArduSub does (see :mod:`sitl_mocks.motion`)."""
        refuse_renamed("MockVehicle", renamed)
        if not 1 <= int(system_id) <= 255:
            raise ValueError(f"system_id must be 1..255, got {system_id!r}")
        if mavlink_version not in (1, 2):
            raise ValueError(f"mavlink_version must be 1 or 2, got {mavlink_version!r}")
        self.flavour = fl.flavour_named(flavour) if isinstance(flavour, str) else flavour
        self.system_id = int(system_id)
        self.component_id = 1
        self.mav_type = int(mav_type)
        self.mavlink_version = mavlink_version
        self.home = (float(home[0]), float(home[1]), float(home[2]))
        time_scale = float(time_scale)
        capacity = dict(self.flavour.capacity) | dict(capacity or {})
        rerequest_s = float(rerequest_s if rerequest_s is not None else self.flavour.rerequest_s)
        upload_timeout_s = float(upload_timeout_s if upload_timeout_s is not None else self.flavour.upload_timeout_s)
        self.signing_key = parse_signing_key(signing_key)
        if self.signing_key is not None and mavlink_version == 1:
            raise ValueError("MAVLink 1 cannot be signed: use mavlink_version=2 with a signing key")

        rng = rng if rng is not None else np.random.default_rng(seed)
        fault_key = rng.bytes(16)
        self.uid = int(uid) if uid is not None else int(rng.integers(1, 2**63))
        self.uid2 = list(rng.bytes(18))

        self._lock = threading.RLock()
        self._stats = Stats()
        self._link = Link(sysid=self.system_id, compid=self.component_id, mavlink_version=mavlink_version,
                          signing_key=self.signing_key, faults=faults or Faults(), fault_key=fault_key, host=host,
                          port=port, gcs_address=gcs_address, stats=self._stats, lock=self._lock, loop=loop)
        self._link.uptime_at_start_s = float(uptime_s)  # up a while already: its boot clock says so
        self.host = host
        self.port = self._link.port
        self.gcs_address = gcs_address
        self.store_path = Path(store_dir) / f"vehicle-{self.system_id}.json" if store_dir is not None else None

        self._loop = loop
        self._own_loop = loop is None
        self.runner = MissionRunner(self.home, cruise_speed_mps, 1 if self.flavour.has_home else 0,
                                    ardusub=self.flavour.name == "ardupilot" and self.mav_type == 12)
        self._missions = _mission_server_class(self.flavour)(
            self._link, self.runner, self.flavour, home=self.home, capacity=capacity, rerequest_s=rerequest_s,
            upload_timeout_s=upload_timeout_s, supports_fence_rally=supports_fence_rally,
            on_item_received=self._on_item_received, persist=self._persist, stray_item_errors=stray_item_errors)
        if not (math.isfinite(position_noise_m) and position_noise_m >= 0):
            raise ValueError(f"position_noise_m must be >= 0, got {position_noise_m!r}")
        if not (math.isfinite(heartbeat_period_s) and heartbeat_period_s > 0):
            raise ValueError(f"heartbeat_period_s must be > 0, got {heartbeat_period_s!r}")
        self._heartbeat_period_s = float(heartbeat_period_s)
        self._recorder = Recorder(record_dir, self.system_id) if record_dir is not None else None
        self._autopilot = Autopilot(self._missions, mav_type=self.mav_type, uid=self.uid, uid2=self.uid2,
                                    time_scale=time_scale, arming_required=arming_required,
                                    schedule=schedule_for(schedule, self.system_id), position_noise_m=position_noise_m,
                                    rng=np.random.default_rng(rng.integers(2**63)), recorder=self._recorder,
                                    prearm_failure=prearm_failure, battery_range_m=battery_range_m,
                                    position_after_s=self._position_after(position_after_s, arming_required),
                                    gcs_failsafe_s=_non_negative_or_none(gcs_failsafe_s, "gcs_failsafe_s"),
                                    gcs_system_id=gcs_system_id, sim_clock=sim_clock)
        self._commands = CommandServer(self._autopilot, self._missions, self._reboot)
        self._handlers = self._missions.handlers() | self._commands.handlers()
        self._rebooted = False
        self._timers: list[Timer] = []
        self._started = False

    def _position_after(self, value: float | None, arming_required: bool) -> float:
        if value is None:
            return self.flavour.position_after_s if arming_required else 0.0
        return _non_negative_or_none(value, "position_after_s")

    # ------------------------------------------------------------------------------------------------
    # public API
    @property
    def connection(self) -> str:
        """What a ground station passes to pymavlink / MAVProxy to reach this vehicle."""
        return f"udpout:{self.host}:{self.port}"

    @property
    def mavsdk_connection(self) -> str:
        return f"udpout://{self.host}:{self.port}"

    @property
    def stats(self) -> Stats:
        with self._lock:
            return Stats(self._stats)

    @property
    def faults(self) -> Faults:
        return self._link.faults

    def set_faults(self, faults: Faults) -> None:
        """Change the faults while running (the seeded key stays the same)."""
        with self._lock:
            self._link.set_faults(faults)

    # settings the mission server and the autopilot keep, readable here (time_scale also settable)
    capacity = property(lambda self: self._missions.capacity)
    rerequest_s = property(lambda self: self._missions.rerequest_s)
    upload_timeout_s = property(lambda self: self._missions.upload_timeout_s)
    supports_fence_rally = property(lambda self: self._missions.supports_fence_rally)

    @property
    def time_scale(self) -> float:
        return self._autopilot.time_scale

    @time_scale.setter
    def time_scale(self, value: float) -> None:
        self._autopilot.time_scale = float(value)

    def mission_items(self, mission_type: int = MISSION) -> list[dict]:
        """What the vehicle holds, as a MISSION_ITEM_INT download would give it (ArduPilot: home at seq 0)."""
        if mission_type not in (MISSION, FENCE, RALLY):
            raise ValueError(f"mission_type must be 0 (mission), 1 (fence) or 2 (rally), got {mission_type!r}")
        with self._lock:
            return self._missions.mission_items(mission_type)

    def opaque_id(self, mission_type: int = MISSION) -> int:
        with self._lock:
            return self._missions.opaque[mission_type]

    @property
    def upload_log(self) -> list[dict]:
        """One entry per finished upload attempt: mission_type, count, result, result_name, partner, ..."""
        with self._lock:
            return [dict(entry) for entry in self._missions.upload_log]

    @property
    def reached(self) -> list[int]:
        with self._lock:
            return list(self._autopilot.reached)

    @property
    def mission_state(self) -> int:
        with self._lock:
            return self._missions.mission_state()

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._autopilot.armed

    @property
    def mission_clock(self) -> float | None:
        """Simulated seconds since its mission first started (None before)."""
        with self._lock:
            return self._autopilot.mission_clock

    @property
    def position(self) -> tuple[float, float, float]:
        """(lat, lon, altitude relative to home in metres; negative is depth)."""
        with self._lock:
            return (self.runner.lat, self.runner.lon, self.runner.rel_alt)

    def wait_for(self, predicate, timeout: float = 10.0, poll: float = 0.01) -> bool:
        """Poll ``predicate(vehicle)`` until it is true or ``timeout`` passes."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(poll)
        return bool(predicate(self))

    def snapshot(self) -> dict:
        with self._lock:
            return snapshot(self)

    def write_json(self, path: str | os.PathLike | None = None) -> Path:
        target = Path(path) if path is not None else self.store_path
        if target is None:
            raise ValueError("no path given and the vehicle has no store_dir")
        write_snapshot(target, self.snapshot())
        return target

    def start(self) -> "MockVehicle":
        if self._started:
            return self
        if self._loop is None:
            self._loop = EventLoop(name=f"mock-vehicle-{self.system_id}")
        if not self._loop.running:
            self._loop.start()
        self._started = True
        self._loop.run_in_loop(self._attach)
        return self

    def stop(self) -> None:
        if self._link.closed:
            return
        if self._started and self._loop is not None and self._loop.running:
            self._loop.run_in_loop(self._detach)
        else:
            self._detach()
        if self._own_loop and self._loop is not None:
            self._loop.stop()

    close = stop

    def flight_event(self, kind: str) -> None:
        """Make a flight event happen now: "lose", "stall", "fail" or "return" (see :mod:`sitl_mocks.schedule`)."""
        if kind not in KINDS:
            raise ValueError(f"unknown flight event {kind!r} (known: {', '.join(KINDS)})")
        self._loop.run_in_loop(self._locked, self._autopilot.happen, kind)  # type: ignore[union-attr]

    def reboot(self, downtime_s: float = 1.0) -> None:
        """Reboot now: transfers are forgotten, the vehicle is silent for ``downtime_s``."""
        self._loop.run_in_loop(self._locked, self._reboot, downtime_s)  # type: ignore[union-attr]

    def __enter__(self) -> "MockVehicle":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __getattr__(self, name: str):  # only called for names that do not exist
        if name in RENAMED:
            raise AttributeError(f"MockVehicle has no {name}: it is spelled {RENAMED[name]}")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __repr__(self) -> str:
        return f"MockVehicle(system_id={self.system_id}, port={self.port}, flavour={self.flavour.name!r})"

    # ------------------------------------------------------------------------------------------------
    # lifecycle and wiring (loop thread)
    def _locked(self, fn, *args):
        with self._lock:
            return fn(*args)

    def _attach(self) -> None:
        assert self._loop is not None
        self._link.attach(self._loop, on_message=self._handle, on_new_peer=self._greet)
        self._autopilot.start()
        self._schedule_periodic(self._heartbeat_period_s, self._autopilot.heartbeat_tick, first=0.0)
        self._schedule_periodic(0.1, self._autopilot.sim_tick, first=0.1)

    def _detach(self) -> None:
        with self._lock:
            if self._link.closed:
                return
            for timer in self._timers:
                timer.cancel()
            self._missions.cancel_timers()
            self._link.close()
            if self._recorder is not None:
                self._recorder.close()
            if self.store_path is not None:
                self.write_json()

    def _schedule_periodic(self, period: float, fn, first: float) -> None:
        assert self._loop is not None

        def tick() -> None:
            if self._link.closed:
                return
            with self._lock:
                fn()
            self._timers.append(self._loop.call_later(period, tick))  # type: ignore[union-attr]
            if len(self._timers) > 64:
                self._timers = [t for t in self._timers if not t.cancelled][-8:]

        self._timers.append(self._loop.call_later(first, tick))

    def _greet(self, addr) -> None:
        self._link.reply(addr, self._autopilot.heartbeat())

    def _targets_me(self, msg) -> bool:
        target = getattr(msg, "target_system", None)
        if target is None:
            return True
        if target not in (0, self.system_id):
            return False
        if self.flavour.checks_target_component:
            return getattr(msg, "target_component", 0) in (0, self.component_id, 190)
        return True

    def _handle(self, msg, addr) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is None or not self._targets_me(msg):
            return
        handler(msg, addr)

    def _persist(self) -> None:
        if self.store_path is not None:
            self.write_json()

    def _on_item_received(self, received: int) -> None:
        """Vehicle faults that strike in the middle of an upload."""
        faults = self._link.faults
        if faults.reboot_after_items is not None and not self._rebooted and received >= faults.reboot_after_items:
            self._reboot(faults.reboot_downtime_s)
        elif faults.silent_after_items is not None and received >= faults.silent_after_items:
            self._link.silenced = True
            self._stats["went_silent"] += 1

    def _reboot(self, downtime_s: float) -> None:
        self._missions.forget_transfers()
        self._rebooted = True
        self._stats["reboots"] += 1
        self._link.restart(downtime_s)
        self._autopilot.restart()
        self._persist()

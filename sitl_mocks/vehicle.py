"""One mock vehicle: a MAVLink autopilot on a UDP port of 127.0.0.1.

The vehicle listens on its own port and answers whoever spoke to it (a ground
station reaches it with ``udpout:127.0.0.1:PORT``); with ``gcs_address`` it also
sends to that address from the start, as SITL's ``--out`` does.  It speaks the
vehicle side of the mission protocol for missions, fences and rally points in
the manner of an ArduPilot or a PX4 autopilot (see :mod:`sitl_mocks.flavours`),
answers commands, signs and checks signatures, and misbehaves on demand
(:class:`sitl_mocks.faults.Faults`).

All protocol work happens in the thread of an :class:`~sitl_mocks.loop.EventLoop`
(shared by a whole fleet); the public methods are safe to call from any thread.
"""

from __future__ import annotations

import json
import math
import os
import socket
import struct
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from . import flavours as fl
from .faults import DOWN, UP, FaultInjector, Faults
from .flavours import ACCEPTED, DENIED, ERROR, FENCE, INVALID_SEQUENCE, MISSION, NO_SPACE, RALLY, UNSUPPORTED
from .loop import EventLoop, Timer
from .motion import ACTIVE, COMPLETE, NO_MISSION, NOT_STARTED, MissionRunner

# ArduPilot SITL's default location (CMAC, Canberra), on the water surface for a submarine.
DEFAULT_HOME = (-35.3632621, 149.1652374, 0.0)

MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED = 0, 2, 3, 4
CAP_MISSION_FLOAT, CAP_MISSION_INT, CAP_COMMAND_INT = 1, 4, 8
CAP_MAVLINK2, CAP_MISSION_FENCE, CAP_MISSION_RALLY = 8192, 16384, 32768
_SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink signing timestamps count 10 us from here
_UINT16_MAX = 65535
# heartbeat custom_mode: ArduSub MANUAL 19 / AUTO 3; PX4 main mode in bits 16-23, sub mode in 24-31
_AP_AUTO, _AP_MANUAL = 3, 19
_PX4_MANUAL = 1 << 16
_PX4_AUTO_MISSION = (4 << 16) | (4 << 24)
_PX4_AUTO_LOITER = (4 << 16) | (3 << 24)


class Stats(dict):
    """Counters; missing keys read as 0, keys also read as attributes (``v.stats.uploads_accepted``).

    Link: ``datagrams_in``, ``msgs_in``, ``msgs_out``, ``dropped_in`` / ``dropped_out`` (loss faults),
    ``duplicated_in`` / ``duplicated_out``, ``delayed_in`` / ``delayed_out``, ``ignored_while_silent``,
    ``suppressed_while_silent``, ``unsigned_rejected``, ``bad_signature``, ``ignored_mavlink2`` (a
    MAVLink 1 vehicle), ``bad_data``, ``send_errors``, ``heartbeats_sent``.
    Upload: ``uploads_started``, ``uploads_accepted``, ``uploads_failed``, ``items_received``,
    ``legacy_items``, ``requests_sent``, ``rerequests``, ``invalid_sequence``, ``denied``,
    ``out_of_sequence_ignored`` (PX4), ``items_without_transfer``, ``acks_sent_<RESULT>``.
    Download: ``downloads_started``, ``items_sent``, ``acks_received``, ``downloads_acked``.
    Other: ``clears``, ``commands``, ``command_<id>``, ``reboots``, ``went_silent``.
    """

    def __missing__(self, key: str) -> int:
        return 0

    def __getattr__(self, key: str) -> int:
        if key.startswith("_"):
            raise AttributeError(key)
        return self[key]


@dataclass
class _Upload:
    mission_type: int
    partner: tuple[int, int]
    addr: tuple[str, int]
    count: int
    started: float
    next_seq: int = 0
    last_seq: int | None = None  # MISSION_WRITE_PARTIAL_LIST: the last seq to take (else count - 1)
    received: int = 0
    buffer: list[dict] = field(default_factory=list)  # PX4: the new plan, swapped in when complete
    crc: int = 0
    current_seq: int = -1
    last_recv: float = 0.0
    last_request: float = 0.0
    timer: Timer | None = None


@dataclass
class _Px4Download:
    mission_type: int
    partner: tuple[int, int]
    count: int
    next_seq: int = 0
    last_recv: float = 0.0


def _atomic_write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _json_number(value: float) -> float | str:
    return value if math.isfinite(value) else str(value)  # JSON has no NaN


class MockVehicle:
    """A mock autopilot. Use as a context manager, or call :meth:`start` and :meth:`stop`."""

    def __init__(
        self,
        sysid: int = 1,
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
        rng: np.random.Generator | None = None,
        loop: EventLoop | None = None,
    ) -> None:
        if not 1 <= int(sysid) <= 255:
            raise ValueError(f"sysid must be 1..255, got {sysid!r}")
        if mavlink_version not in (1, 2):
            raise ValueError(f"mavlink_version must be 1 or 2, got {mavlink_version!r}")
        self.flavour = fl.flavour_named(flavour) if isinstance(flavour, str) else flavour
        self.sysid = int(sysid)
        self.compid = 1
        self.mav_type = int(mav_type)
        self.mavlink_version = mavlink_version
        self.home = (float(home[0]), float(home[1]), float(home[2]))
        self.time_scale = float(time_scale)
        self.supports_fence_rally = supports_fence_rally
        self.capacity = dict(self.flavour.capacity) | dict(capacity or {})
        self.rerequest_s = float(rerequest_s if rerequest_s is not None else self.flavour.rerequest_s)
        self.upload_timeout_s = float(upload_timeout_s if upload_timeout_s is not None else self.flavour.upload_timeout_s)
        self.signing_key = self._parse_key(signing_key)
        if self.signing_key is not None and mavlink_version == 1:
            raise ValueError("MAVLink 1 cannot be signed: use mavlink_version=2 with a signing key")

        rng = rng if rng is not None else np.random.default_rng(seed)
        fault_key = rng.bytes(16)
        self.uid = int(uid) if uid is not None else int(rng.integers(1, 2**63))
        self.uid2 = list(rng.bytes(18))
        self._faults = faults or Faults()
        self._injector = FaultInjector(self._faults, fault_key)

        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self._sock.bind((host, int(port)))
        except OSError:
            self._sock.close()
            raise
        self._sock.setblocking(False)
        self.host = host
        self.port = self._sock.getsockname()[1]
        self.gcs_address = gcs_address
        self.store_path = Path(store_dir) / f"vehicle-{self.sysid}.json" if store_dir is not None else None

        self._loop = loop
        self._own_loop = loop is None
        self._lock = threading.RLock()
        self._stats = Stats()
        self._plans: dict[int, list[dict]] = {MISSION: [], FENCE: [], RALLY: []}
        self._opaque: dict[int, int] = {MISSION: 0, FENCE: 0, RALLY: 0}
        if self.flavour.has_home:
            self._plans[MISSION] = [self._home_item()]
        self._uploads: dict[int, _Upload] = {}
        self._px4_download: _Px4Download | None = None
        self._px4_int_mode = True
        self._px4_last_type = MISSION
        self._px4_transfer_seq = 0
        self._px4_transfer_crc = 0
        self._peers: dict[tuple[str, int], float] = {}
        self._parsers: dict[tuple[str, int], Any] = {}
        self._mav = mavlink2.MAVLink(None, self.sysid, self.compid)
        if self.signing_key is not None:
            self._mav.signing.secret_key = self.signing_key
            self._mav.signing.sign_outgoing = True
            self._mav.signing.link_id = 0
        self._boot = time.monotonic()
        self._down_until = 0.0
        self._rebooted = False
        self._silenced = False
        self._armed = False
        self._auto = False
        self._timers: list[Timer] = []
        self._started = False
        self._closed = False
        self._upload_log: list[dict] = []
        self._reached: list[int] = []
        self.runner = MissionRunner(self.home, cruise_speed_mps, 1 if self.flavour.has_home else 0)
        self._last_sim = 0.0
        self._last_mission_current: tuple | None = None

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
        return self._faults

    def set_faults(self, faults: Faults) -> None:
        """Change the faults while running (the seeded key stays the same)."""
        with self._lock:
            self._faults = faults
            self._injector.faults = faults
            if not (faults.silent_after_items is not None):
                self._silenced = False

    def mission_items(self, mission_type: int = MISSION) -> list[dict]:
        """What the vehicle holds, as a MISSION_ITEM_INT download would give it (ArduPilot: home at seq 0)."""
        if mission_type not in (MISSION, FENCE, RALLY):
            raise ValueError(f"mission_type must be 0 (mission), 1 (fence) or 2 (rally), got {mission_type!r}")
        with self._lock:
            items = [dict(item) for item in self._plans[mission_type]]
            for item in items:
                item["current"] = self._current_flag(item["seq"])
            return items

    def opaque_id(self, mission_type: int = MISSION) -> int:
        with self._lock:
            return self._opaque[mission_type]

    @property
    def upload_log(self) -> list[dict]:
        """One entry per finished upload attempt: mission_type, count, result, result_name, partner, ..."""
        with self._lock:
            return [dict(entry) for entry in self._upload_log]

    @property
    def reached(self) -> list[int]:
        with self._lock:
            return list(self._reached)

    @property
    def mission_state(self) -> int:
        with self._lock:
            return self._mission_state()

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
            def plan(mission_type: int) -> dict:
                items = []
                for item in self.mission_items(mission_type):
                    items.append({k: (_json_number(v) if isinstance(v, float) else v) for k, v in item.items()})
                return {"count": len(items), "opaque_id": self._opaque[mission_type], "items": items}

            return {
                "sysid": self.sysid,
                "compid": self.compid,
                "flavour": self.flavour.name,
                "autopilot": self.flavour.autopilot,
                "mav_type": self.mav_type,
                "port": self.port,
                "uid": self.uid,
                "home": list(self.home),
                "mission": plan(MISSION),
                "fence": plan(FENCE),
                "rally": plan(RALLY),
                "uploads": self.upload_log,
                "stats": dict(self._stats),
            }

    def write_json(self, path: str | os.PathLike | None = None) -> Path:
        target = Path(path) if path is not None else self.store_path
        if target is None:
            raise ValueError("no path given and the vehicle has no store_dir")
        _atomic_write_text(target, json.dumps(self.snapshot(), indent=1) + "\n")
        return target

    def start(self) -> "MockVehicle":
        if self._started:
            return self
        if self._loop is None:
            self._loop = EventLoop(name=f"mock-vehicle-{self.sysid}")
        if not self._loop.running:
            self._loop.start()
        self._started = True
        self._loop.run_in_loop(self._attach)
        return self

    def stop(self) -> None:
        if self._closed:
            return
        if self._started and self._loop is not None and self._loop.running:
            self._loop.run_in_loop(self._detach)
        else:
            self._detach()
        if self._own_loop and self._loop is not None:
            self._loop.stop()

    close = stop

    def reboot(self, downtime_s: float = 1.0) -> None:
        """Reboot now: transfers are forgotten, the vehicle is silent for ``downtime_s``."""
        self._loop.run_in_loop(self._locked, self._reboot, downtime_s)  # type: ignore[union-attr]

    def __enter__(self) -> "MockVehicle":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __repr__(self) -> str:
        return f"MockVehicle(sysid={self.sysid}, port={self.port}, flavour={self.flavour.name!r})"

    # ------------------------------------------------------------------------------------------------
    # lifecycle (loop thread)
    @staticmethod
    def _parse_key(key: bytes | str | None) -> bytes | None:
        if key is None:
            return None
        if isinstance(key, str):
            try:
                key = bytes.fromhex(key)
            except ValueError:
                raise ValueError("signing key must be 32 bytes or 64 hex digits") from None
        if len(key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
        return bytes(key)

    def _locked(self, fn, *args):
        with self._lock:
            return fn(*args)

    def _attach(self) -> None:
        assert self._loop is not None
        self._boot = self._loop.time()
        self._last_sim = self._boot
        self._loop.add_reader(self._sock, self._on_readable)
        self._schedule_periodic(1.0, self._heartbeat_tick, first=0.0)
        self._schedule_periodic(0.1, self._sim_tick, first=0.1)

    def _detach(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for timer in self._timers:
                timer.cancel()
            for upload in self._uploads.values():
                if upload.timer is not None:
                    upload.timer.cancel()
            if self._loop is not None:
                self._loop.remove_reader(self._sock)
            self._sock.close()
            if self.store_path is not None:
                self.write_json()

    def _schedule_periodic(self, period: float, fn, first: float) -> None:
        assert self._loop is not None

        def tick() -> None:
            if self._closed:
                return
            with self._lock:
                fn()
            self._timers.append(self._loop.call_later(period, tick))  # type: ignore[union-attr]
            if len(self._timers) > 64:
                self._timers = [t for t in self._timers if not t.cancelled][-8:]

        self._timers.append(self._loop.call_later(first, tick))

    def _now(self) -> float:
        return self._loop.time() if self._loop is not None else time.monotonic()

    def _is_silent(self) -> bool:
        return self._faults.silent or self._silenced or self._now() < self._down_until

    def _time_boot_ms(self) -> int:
        return int(max(0.0, self._now() - self._boot) * 1000) & 0xFFFFFFFF

    # ------------------------------------------------------------------------------------------------
    # link layer
    def _on_readable(self) -> None:
        for _ in range(512):
            try:
                data, addr = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable from a ground station that went away
            with self._lock:
                self._stats["datagrams_in"] += 1
                if self._is_silent():
                    self._stats["ignored_while_silent"] += 1
                    continue
                copies = self._injector.plan(UP, data)
                if not copies:
                    self._stats["dropped_in"] += 1
                    continue
                if len(copies) > 1:
                    self._stats["duplicated_in"] += 1
                for delay in copies:
                    if delay > 0:
                        self._stats["delayed_in"] += 1
                        self._loop.call_later(delay, self._deliver_later, data, addr)  # type: ignore[union-attr]
                    else:
                        self._deliver(data, addr)

    def _deliver_later(self, data: bytes, addr: tuple[str, int]) -> None:
        if self._closed:
            return
        with self._lock:
            if not self._is_silent():
                self._deliver(data, addr)

    def _parser_for(self, addr: tuple[str, int]):
        parser = self._parsers.get(addr)
        if parser is None:
            parser = mavlink2.MAVLink(None, self.sysid, self.compid)
            parser.robust_parsing = True
            if self.signing_key is not None:
                parser.signing.secret_key = self.signing_key
                parser.signing.timestamp = self._signing_now()
            if len(self._parsers) > 64:
                self._parsers.clear()
            self._parsers[addr] = parser
        return parser

    def _deliver(self, data: bytes, addr: tuple[str, int]) -> None:
        if self.mavlink_version == 1 and data[:1] == b"\xfd":
            self._stats["ignored_mavlink2"] += 1  # a MAVLink-1-only vehicle does not understand these
            return
        try:
            messages = self._parser_for(addr).parse_buffer(data) or []
        except Exception:
            self._stats["bad_data"] += 1
            return
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                reason = getattr(msg, "reason", "")
                if "signature" in reason:
                    raw = bytes(msg.data)
                    signed = len(raw) > 2 and raw[0] == 0xFD and raw[2] & 0x01
                    self._stats["bad_signature" if signed else "unsigned_rejected"] += 1
                else:
                    self._stats["bad_data"] += 1
                continue
            self._stats["msgs_in"] += 1
            is_new_peer = addr not in self._peers
            self._peers[addr] = self._now()
            if is_new_peer:  # say hello at once rather than at the next 1 Hz tick
                self._send_to([addr], self._heartbeat())
            try:
                self._handle(msg, addr)
            except Exception:
                self._stats["handler_errors"] += 1
                raise

    def _signing_now(self) -> int:
        return int((time.time() - _SIGNING_EPOCH) * 100_000)

    def _pack(self, msg, payload: bytes | None = None) -> bytes:
        if self.signing_key is not None:
            self._mav.signing.timestamp = max(self._mav.signing.timestamp + 1, self._signing_now())
        if self.mavlink_version == 1:
            buf = msg.pack(self._mav, force_mavlink1=True)
        elif payload is not None:
            # pymavlink 2.4.50 predates opaque_id / mission_id: pack the extension fields ourselves
            buf = msg._pack(self._mav, msg.crc_extra, payload)
        else:
            buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return buf

    def _send_to(self, addrs, msg, payload: bytes | None = None) -> None:
        if self._closed:
            return
        if self._is_silent():
            self._stats["suppressed_while_silent"] += 1
            return
        buf = self._pack(msg, payload)
        for addr in addrs:
            self._stats["msgs_out"] += 1
            copies = self._injector.plan(DOWN, buf)
            if not copies:
                self._stats["dropped_out"] += 1
                continue
            if len(copies) > 1:
                self._stats["duplicated_out"] += 1
            for delay in copies:
                if delay > 0:
                    self._stats["delayed_out"] += 1
                    self._loop.call_later(delay, self._sendto_later, buf, addr)  # type: ignore[union-attr]
                else:
                    self._sendto(buf, addr)

    def _sendto_later(self, buf: bytes, addr: tuple[str, int]) -> None:
        with self._lock:
            if not self._closed and not self._is_silent():
                self._sendto(buf, addr)

    def _sendto(self, buf: bytes, addr: tuple[str, int]) -> None:
        try:
            self._sock.sendto(buf, addr)
        except OSError:
            self._stats["send_errors"] += 1

    def _destinations(self) -> list[tuple[str, int]]:
        addrs = list(self._peers)
        if self.gcs_address is not None and tuple(self.gcs_address) not in self._peers:
            addrs.append(tuple(self.gcs_address))  # type: ignore[arg-type]
        return addrs

    def _reply(self, addr, msg, payload: bytes | None = None) -> None:
        self._send_to([addr], msg, payload)

    def _broadcast(self, msg, payload: bytes | None = None) -> None:
        addrs = self._destinations()
        if addrs:
            self._send_to(addrs, msg, payload)

    # ------------------------------------------------------------------------------------------------
    # messages out
    def _send_ack(self, addr, target: tuple[int, int], result: int, mission_type: int, opaque_id: int = 0) -> None:
        msg = self._mav.mission_ack_encode(target[0], target[1], result, mission_type)
        payload = struct.pack("<BBBBI", target[0], target[1], result, mission_type, opaque_id)
        self._stats[f"acks_sent_{fl.RESULT_NAMES.get(result, result)}"] += 1
        self._reply(addr, msg, payload)

    def _send_count(self, addr, target: tuple[int, int], count: int, mission_type: int, opaque_id: int) -> None:
        msg = self._mav.mission_count_encode(target[0], target[1], count, mission_type)
        payload = struct.pack("<HBBBI", count, target[0], target[1], mission_type, opaque_id)
        self._reply(addr, msg, payload)

    def _send_request(self, upload: _Upload) -> None:
        target = upload.partner
        if self.flavour.name == "px4" and self._px4_int_mode:
            msg = self._mav.mission_request_int_encode(target[0], target[1], upload.next_seq, upload.mission_type)
        else:  # ArduPilot asks with the legacy MISSION_REQUEST (observed, §7)
            msg = self._mav.mission_request_encode(target[0], target[1], upload.next_seq, upload.mission_type)
        upload.last_request = self._now()
        self._stats["requests_sent"] += 1
        self._reply(upload.addr, msg)

    def _statustext(self, severity: int, text: str) -> None:
        self._broadcast(self._mav.statustext_encode(severity, text.encode()[:50]))

    def _send_item(self, addr, target: tuple[int, int], item: dict, *, legacy: bool) -> None:
        current = self._current_flag(item["seq"])
        if legacy:
            frame = {fl.F_GLOBAL_INT: fl.F_GLOBAL, fl.F_REL_INT: fl.F_REL, fl.F_TERRAIN_INT: fl.F_TERRAIN}.get(
                item["frame"], item["frame"])
            if frame == fl.F_MISSION:
                x, y = float(item["x"]), float(item["y"])
            else:
                x, y = fl.f32(item["x"] * 1e-7), fl.f32(item["y"] * 1e-7)
            msg = self._mav.mission_item_encode(target[0], target[1], item["seq"], frame, item["command"], current,
                                                item["autocontinue"], item["param1"], item["param2"],
                                                item["param3"], item["param4"], x, y, item["z"], item["mission_type"])
        else:
            msg = self._mav.mission_item_int_encode(target[0], target[1], item["seq"], item["frame"],
                                                    item["command"], current, item["autocontinue"], item["param1"],
                                                    item["param2"], item["param3"], item["param4"], item["x"],
                                                    item["y"], item["z"], item["mission_type"])
        self._stats["items_sent"] += 1
        self._reply(addr, msg)

    def _current_flag(self, seq: int) -> int:
        if self.flavour.name == "px4":
            return 1 if seq == self.runner.current else 0
        return 0  # ArduPilot sends current = 0 on download

    def _mission_total(self) -> int:
        count = len(self._plans[MISSION])
        if self.flavour.has_home:
            count -= 1  # MISSION_CURRENT.total excludes home
        return count if count > 0 else _UINT16_MAX

    def _mission_state(self) -> int:
        if self._mission_total() == _UINT16_MAX:
            return NO_MISSION
        return self.runner.state

    def _send_mission_current(self) -> None:
        seq = self.runner.current
        total = self._mission_total()
        state = self._mission_state()
        mode = 1 if self._auto else 0
        msg = self._mav.mission_current_encode(seq, total, state, mode)
        payload = struct.pack("<HHBBIII", seq, total, state, mode, self._opaque[MISSION], self._opaque[FENCE],
                              self._opaque[RALLY])
        self._broadcast(msg, payload)

    def _heartbeat(self):
        base_mode = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self._armed:
            base_mode |= 128
        if self._auto:
            base_mode |= 4
        if self.flavour.name == "px4":
            custom = _PX4_AUTO_MISSION if self._auto else (_PX4_AUTO_LOITER if self._armed else _PX4_MANUAL)
        else:
            custom = _AP_AUTO if self._auto else _AP_MANUAL
        status = 4 if self._armed else 3  # MAV_STATE_ACTIVE / STANDBY
        return self._mav.heartbeat_encode(self.mav_type, self.flavour.autopilot, base_mode, custom, status, 3)

    def _autopilot_version(self):
        caps = CAP_MISSION_FLOAT | CAP_MISSION_INT | CAP_COMMAND_INT
        if self.mavlink_version == 2:
            caps |= CAP_MAVLINK2
            if self.supports_fence_rally:
                caps |= CAP_MISSION_FENCE | CAP_MISSION_RALLY
        version = (4 << 24) | (5 << 16) | (7 << 8) | 255 if self.flavour.name == "ardupilot" else (1 << 24) | (15 << 16) | 255
        return self._mav.autopilot_version_encode(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x1209, 0x5740,
                                                  self.uid, self.uid2)

    def _home_position(self):
        lat, lon, alt = self.home
        return self._mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
                                              0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)

    def _global_position(self):
        r = self.runner
        vn, ve, vd = r.vel_ned
        return self._mav.global_position_int_encode(
            self._time_boot_ms(), int(round(r.lat * 1e7)), int(round(r.lon * 1e7)),
            int(round((self.home[2] + r.rel_alt) * 1000)), int(round(r.rel_alt * 1000)),
            int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)), int(round(r.heading_deg * 100)) % 36000)

    def _home_item(self) -> dict:
        lat, lon, alt = self.home
        return fl.make_item(0, fl.F_GLOBAL, 16, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)),
                            z=fl.ap_alt_cm(alt))

    # ------------------------------------------------------------------------------------------------
    # periodic work
    def _heartbeat_tick(self) -> None:
        now = self._now()
        for addr, last in list(self._peers.items()):
            if now - last > 30.0:  # forget ground stations gone quiet
                del self._peers[addr]
                self._parsers.pop(addr, None)
        if not self._destinations():
            return
        self._stats["heartbeats_sent"] += 1
        self._broadcast(self._heartbeat())
        self._send_mission_current()
        if self.runner.state != ACTIVE:
            self._broadcast(self._global_position())
        self._expire_px4_download(now)

    def _sim_tick(self) -> None:
        now = self._now()
        dt = (now - self._last_sim) * self.time_scale
        self._last_sim = now
        if self.runner.state != ACTIVE:
            return
        before = self.runner.current
        events = self.runner.step(self._plans[MISSION], dt)
        for kind, seq in events:
            if kind == "reached":
                self._reached.append(seq)
                self._broadcast(self._mav.mission_item_reached_encode(seq))
        if self.runner.current != before or self.runner.state != ACTIVE:
            self._send_mission_current()
        if self.runner.state == COMPLETE:
            self._statustext(6, "Mission complete")
        self._broadcast(self._global_position())

    # ------------------------------------------------------------------------------------------------
    # dispatch
    def _targets_me(self, msg) -> bool:
        target = getattr(msg, "target_system", None)
        if target is None:
            return True
        if target not in (0, self.sysid):
            return False
        if self.flavour.name == "px4":  # CHECK_SYSID_COMPID_MISSION
            return getattr(msg, "target_component", 0) in (0, self.compid, 190)
        return True  # ArduPilot takes any target component (§7)

    def _handle(self, msg, addr) -> None:
        kind = msg.get_type()
        handler = self._HANDLERS.get(kind)
        if handler is None or not self._targets_me(msg):
            return
        handler(self, msg, addr)

    @staticmethod
    def _src(msg) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    @staticmethod
    def _mission_type_of(msg) -> int:
        return int(getattr(msg, "mission_type", 0) or 0)

    def _type_supported(self, mission_type: int, addr, src) -> bool:
        """ArduPilot: no fence/rally over MAVLink 1, none at all on a build without them."""
        if mission_type == MISSION:
            return True
        if mission_type not in (FENCE, RALLY) or not self.supports_fence_rally:
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return False
        if self.mavlink_version == 1:
            self._statustext(4, "Need mavlink2 for item transfer")
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return False
        return True

    def _log_upload(self, upload: _Upload | None, mission_type: int, count: int, result: int, src) -> None:
        now = self._now()
        self._upload_log.append({
            "mission_type": mission_type, "count": count, "result": result,
            "result_name": fl.RESULT_NAMES.get(result, str(result)), "partner": list(src),
            "items_received": upload.received if upload else 0,
            "duration_s": round(now - upload.started, 4) if upload else 0.0,
            "t_s": round(now - self._boot, 4),
        })
        key = "uploads_accepted" if result == ACCEPTED else "uploads_failed"
        self._stats[key] += 1

    def _persist(self) -> None:
        if self.store_path is not None:
            self.write_json()

    # -- upload --------------------------------------------------------------------------------------
    def _refused_at_count(self, addr, src, mission_type: int) -> bool:
        if self._faults.refuse is not None:
            self._send_ack(addr, src, int(self._faults.refuse), mission_type)
            self._log_upload(None, mission_type, 0, int(self._faults.refuse), src)
            return True
        if self._now() - self._boot < self._faults.boot_no_space_s:
            self._send_ack(addr, src, NO_SPACE, mission_type)  # storage not ready yet, as SITL after boot
            self._log_upload(None, mission_type, 0, NO_SPACE, src)
            return True
        return False

    def _on_mission_count(self, msg, addr) -> None:
        mission_type = self._mission_type_of(msg)
        src = self._src(msg)
        count = int(msg.count)
        if self.flavour.name == "px4":
            return self._px4_count(msg, addr, src, mission_type, count)
        if not self._type_supported(mission_type, addr, src):
            return
        running = self._uploads.get(mission_type)
        if running is not None:
            if running.partner != src:
                self._stats["denied"] += 1
                self._send_ack(addr, src, DENIED, mission_type)
                return
            self._drop_upload(mission_type)  # the same ground station starts over
        self._stats["uploads_started"] += 1
        if self._refused_at_count(addr, src, mission_type):
            return
        if count > self.capacity[mission_type]:
            self._send_ack(addr, src, NO_SPACE, mission_type)
            self._statustext(4, f"Only {self.capacity[mission_type]} items are supported")
            self._log_upload(None, mission_type, count, NO_SPACE, src)
            return
        # mission and rally points are not atomic: the stored plan is cut to the new count straight away
        # (§7); the fence is collected apart and written when complete (MissionItemProtocol_Fence)
        if mission_type != FENCE:
            del self._plans[mission_type][count:]
        upload = _Upload(mission_type, src, addr, count, started=self._now(), last_recv=self._now())
        if count == 0:
            self._finish_upload(upload)
            return
        self._uploads[mission_type] = upload
        self._send_request(upload)
        self._arm_upload_timer(upload)

    def _on_write_partial_list(self, msg, addr) -> None:
        """ArduPilot replaces items start..end of the plan it holds (MAVProxy ``wp update``); PX4 ignores it."""
        if self.flavour.name == "px4":
            return
        mission_type = self._mission_type_of(msg)
        src = self._src(msg)
        if not self._type_supported(mission_type, addr, src):
            return
        if mission_type in self._uploads:
            self._send_ack(addr, src, DENIED, mission_type)
            return
        count = len(self._plans[mission_type])
        start, end = int(msg.start_index), int(msg.end_index)
        if start < 0 or start > count or end > count or end < start:
            self._statustext(4, "Flight plan update rejected")
            self._send_ack(addr, src, ERROR, mission_type)
            return
        upload = _Upload(mission_type, src, addr, count, started=self._now(), next_seq=start, last_seq=end,
                         last_recv=self._now())
        if mission_type == FENCE:
            upload.buffer = [dict(item) for item in self._plans[FENCE]]
        self._uploads[mission_type] = upload
        self._send_request(upload)
        self._arm_upload_timer(upload)

    def _px4_count(self, msg, addr, src, mission_type: int, count: int) -> None:
        running = next(iter(self._uploads.values()), None)
        if running is not None:
            running.last_recv = self._now()
            if running.next_seq == 0:
                self._send_request(running)  # "looks like our MISSION_REQUEST was lost"
            else:
                self._statustext(2, "WPM: REJ. CMD: Busy")
                self._send_ack(addr, src, ERROR, mission_type)
            return
        if self._px4_download is not None:
            self._statustext(2, "WPM: IGN MISSION_COUNT: Busy")
            self._send_ack(addr, src, ERROR, mission_type)
            return
        self._stats["uploads_started"] += 1
        self._px4_last_type = mission_type
        if mission_type not in (MISSION, FENCE, RALLY) or (mission_type != MISSION and not self.supports_fence_rally):
            self._send_ack(addr, src, fl.INVALID if mission_type not in (MISSION, FENCE, RALLY) else UNSUPPORTED,
                           mission_type)
            return
        if self._refused_at_count(addr, src, mission_type):
            return
        if count > self.capacity[mission_type]:
            self._send_ack(addr, src, NO_SPACE, mission_type)
            self._log_upload(None, mission_type, count, NO_SPACE, src)
            return
        upload = _Upload(mission_type, src, addr, count, started=self._now(), last_recv=self._now())
        if count == 0:
            self._plans[mission_type] = []
            self._opaque[mission_type] = 0
            if mission_type == MISSION:
                self.runner.reset()
            self._log_upload(upload, mission_type, 0, ACCEPTED, src)
            self._persist()
            self._send_ack(addr, src, ACCEPTED, mission_type, 0)
            return
        self._px4_transfer_seq = 0
        self._uploads[mission_type] = upload
        self._send_request(upload)
        self._arm_upload_timer(upload)

    def _on_mission_item(self, msg, addr, legacy: bool) -> None:
        if self.flavour.name == "px4":
            self._px4_int_mode = not legacy
        mission_type = self._mission_type_of(msg)
        src = self._src(msg)
        if self.flavour.name == "px4":
            return self._px4_item(msg, addr, src, mission_type, legacy)
        upload = self._uploads.get(mission_type)
        if upload is None:
            self._stats["items_without_transfer"] += 1
            return
        if msg.seq != upload.next_seq:
            self._stats["invalid_sequence"] += 1
            self._send_ack(addr, src, INVALID_SEQUENCE, mission_type)
            return
        if src != upload.partner:
            self._stats["denied"] += 1
            self._send_ack(addr, src, DENIED, mission_type)
            return
        if legacy:
            self._stats["legacy_items"] += 1
        item = fl.item_from_message(msg, legacy=legacy, flavour=self.flavour)
        result, stored = self.flavour.store(item, mission_type)
        if result == ACCEPTED and item["command"] == fl.DO_JUMP and mission_type == MISSION:
            target = int(stored["param1"])  # type: ignore[index]
            if target == 0 or (target >= len(self._plans[MISSION]) and target >= upload.count):
                result = ERROR  # DO_JUMP to home or past the end
        if result != ACCEPTED:
            self._send_ack(addr, src, result, mission_type)
            self._drop_upload(mission_type)
            self._log_upload(upload, mission_type, upload.count, result, src)
            self._persist()
            return
        assert stored is not None
        stored["mission_type"] = mission_type
        if mission_type == MISSION and item["seq"] == 0:
            stored = self._home_item()  # seq 0 is home, whatever was sent
        plan = upload.buffer if mission_type == FENCE else self._plans[mission_type]
        if item["seq"] < len(plan):
            plan[item["seq"]] = stored
        else:
            plan.append(stored)
        self._item_accepted(upload)
        if upload.mission_type not in self._uploads:
            return  # a fault ended the transfer
        last = upload.last_seq if upload.last_seq is not None else upload.count - 1
        if upload.next_seq > last:
            self._statustext(6, "Flight plan received")
            self._finish_upload(upload)
        else:
            self._send_request(upload)
            self._arm_upload_timer(upload)

    def _item_accepted(self, upload: _Upload) -> None:
        upload.next_seq += 1
        upload.received += 1
        upload.last_recv = self._now()
        self._stats["items_received"] += 1
        faults = self._faults
        if faults.reboot_after_items is not None and not self._rebooted and upload.received >= faults.reboot_after_items:
            self._reboot(faults.reboot_downtime_s)
        elif faults.silent_after_items is not None and upload.received >= faults.silent_after_items:
            self._silenced = True
            self._stats["went_silent"] += 1

    def _finish_upload(self, upload: _Upload) -> None:
        mission_type = upload.mission_type
        self._uploads.pop(mission_type, None)
        if upload.timer is not None:
            upload.timer.cancel()
        opaque = 0
        if self.flavour.name == "px4":
            opaque = upload.crc
            if upload.crc != self._opaque[mission_type]:
                self._plans[mission_type] = upload.buffer  # atomic swap, only if the plan changed
                self._opaque[mission_type] = upload.crc
                if mission_type == MISSION:
                    self.runner.reset()
                    self.runner.current = max(0, upload.current_seq)
            self._px4_transfer_crc = upload.crc
        elif mission_type == FENCE:
            self._plans[FENCE] = upload.buffer
        elif mission_type == MISSION and self.runner.state in (COMPLETE, NOT_STARTED):
            self.runner.reset()
        # stored and written before the ACK goes out, so whoever sees the ACK sees the file
        self._log_upload(upload, mission_type, upload.count, ACCEPTED, upload.partner)
        self._persist()
        self._send_ack(upload.addr, upload.partner, ACCEPTED, mission_type, opaque)

    def _drop_upload(self, mission_type: int) -> None:
        upload = self._uploads.pop(mission_type, None)
        if upload is not None and upload.timer is not None:
            upload.timer.cancel()

    def _arm_upload_timer(self, upload: _Upload) -> None:
        if upload.timer is not None:
            upload.timer.cancel()
        now = self._now()
        due = min(upload.last_request + self.rerequest_s, upload.last_recv + self.upload_timeout_s)
        upload.timer = self._loop.call_later(max(0.0, due - now), self._upload_tick, upload)  # type: ignore[union-attr]

    def _upload_tick(self, upload: _Upload) -> None:
        with self._lock:
            if self._closed or self._uploads.get(upload.mission_type) is not upload:
                return
            now = self._now()
            if now - upload.last_recv >= self.upload_timeout_s:
                self._drop_upload(upload.mission_type)
                if self.flavour.name == "px4":
                    self._statustext(2, "Operation timeout")
                else:
                    self._statustext(4, "Mission upload timeout")
                    self._send_ack(upload.addr, upload.partner, fl.OPERATION_CANCELLED, upload.mission_type)
                self._log_upload(upload, upload.mission_type, upload.count, fl.OPERATION_CANCELLED, upload.partner)
                self._persist()
                return
            if now - upload.last_request >= self.rerequest_s - 1e-6:
                self._stats["rerequests"] += 1
                self._send_request(upload)
            self._arm_upload_timer(upload)

    def _px4_item(self, msg, addr, src, mission_type: int, legacy: bool) -> None:
        upload = next(iter(self._uploads.values()), None)
        expected_type = upload.mission_type if upload is not None else self._px4_last_type
        if mission_type != expected_type:
            self._send_ack(addr, src, ERROR, mission_type)
            return
        if upload is None:
            if self._px4_download is None and self._px4_transfer_seq == msg.seq + 1:
                # the ground station missed our final ACK and sent the last item again
                self._send_ack(addr, src, ACCEPTED, mission_type, self._px4_transfer_crc)
            else:
                self._statustext(2, "IGN MISSION_ITEM: No transfer")
                self._send_ack(addr, src, ERROR, mission_type)
            return
        upload.last_recv = self._now()
        if msg.seq != upload.next_seq:
            self._stats["out_of_sequence_ignored"] += 1  # PX4 drops it silently and waits
            return
        if legacy:
            self._stats["legacy_items"] += 1
        item = fl.item_from_message(msg, legacy=legacy, flavour=self.flavour)
        result, stored = self.flavour.store(item, mission_type, int_mode=not legacy)  # type: ignore[call-arg]
        if result != ACCEPTED:
            self._statustext(2, "IGN MISSION_ITEM: Invalid item")
            self._send_ack(addr, src, result, mission_type)
            self._drop_upload(mission_type)
            self._log_upload(upload, mission_type, upload.count, result, src)
            return
        assert stored is not None
        upload.crc = fl.px4_crc32_update(upload.crc, msg, int_mode=not legacy)
        if item["current"]:
            upload.current_seq = item["seq"]
        stored["current"] = 0
        upload.buffer.append(stored)
        self._px4_transfer_seq = msg.seq + 1
        self._item_accepted(upload)
        if upload.mission_type not in self._uploads:
            return
        if upload.next_seq >= upload.count:
            self._finish_upload(upload)
        else:
            self._send_request(upload)
            self._arm_upload_timer(upload)

    def _reboot(self, downtime_s: float) -> None:
        for mission_type in list(self._uploads):
            upload = self._uploads[mission_type]
            self._log_upload(upload, mission_type, upload.count, fl.OPERATION_CANCELLED, upload.partner)
            self._drop_upload(mission_type)
        self._px4_download = None
        self._rebooted = True
        self._stats["reboots"] += 1
        now = self._now()
        self._down_until = now + downtime_s
        self._boot = self._down_until
        self._armed = self._auto = False
        self.runner.reset()
        self._mav.seq = 0
        self._persist()

    # -- download ------------------------------------------------------------------------------------
    def _on_request_list(self, msg, addr) -> None:
        mission_type = self._mission_type_of(msg)
        src = self._src(msg)
        self._stats["downloads_started"] += 1
        if self.flavour.name == "px4":
            return self._px4_request_list(addr, src, mission_type)
        if mission_type in (FENCE, RALLY) and not self.supports_fence_rally:
            self._send_count(addr, src, 0, mission_type, 0)  # observed on ArduSub: count 0, not an error
            return
        if not self._type_supported(mission_type, addr, src):
            return
        if mission_type in self._uploads:
            self._send_ack(addr, src, DENIED, mission_type)
            return
        self._send_count(addr, src, len(self._plans[mission_type]), mission_type, self._opaque[mission_type])

    def _on_request_item(self, msg, addr, legacy: bool) -> None:
        mission_type = self._mission_type_of(msg)
        src = self._src(msg)
        if self.flavour.name == "px4":
            return self._px4_request_item(msg, addr, src, mission_type, legacy)
        if mission_type not in self._plans:
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return
        if mission_type in (FENCE, RALLY) and not self.supports_fence_rally:
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return
        if not legacy and mission_type in self._uploads:
            self._send_ack(addr, src, DENIED, mission_type)
            return
        plan = self._plans[mission_type]
        seq = int(msg.seq)
        if mission_type == MISSION and seq == 0:
            self._send_item(addr, src, self._home_item(), legacy=legacy)  # home can always be read
            return
        if seq >= len(plan):
            self._send_count(addr, src, len(plan), mission_type, self._opaque[mission_type])
            self._send_ack(addr, src, ERROR, mission_type)
            return
        self._send_item(addr, src, plan[seq], legacy=legacy)

    def _expire_px4_download(self, now: float) -> None:
        d = self._px4_download
        if d is not None and now - d.last_recv > self.upload_timeout_s:
            self._px4_download = None  # "Operation timeout"

    def _px4_request_list(self, addr, src, mission_type: int) -> None:
        now = self._now()
        self._expire_px4_download(now)
        d = self._px4_download
        if d is not None and d.next_seq >= d.count:
            self._px4_download = d = None  # all sent, final ACK missing: start again
        if self._uploads or (d is not None and d.mission_type != mission_type):
            self._statustext(6, "Mission download request ignored, already active")
            return
        if mission_type not in (MISSION, FENCE, RALLY):
            return
        count = len(self._plans[mission_type])
        self._px4_last_type = mission_type
        self._px4_download = _Px4Download(mission_type, src, count, 0, now)
        self._send_count(addr, src, count, mission_type, self._opaque[mission_type])

    def _px4_request_item(self, msg, addr, src, mission_type: int, legacy: bool) -> None:
        self._px4_int_mode = not legacy
        d = self._px4_download
        if d is None:
            if self._uploads:
                self._statustext(2, "WPM: REJ. CMD: Busy")
            return  # PX4 silently ignores requests with no transfer
        if src != d.partner:
            self._statustext(2, "WPM: REJ. CMD: partner id mismatch")
            return
        if mission_type != d.mission_type:
            return
        d.last_recv = self._now()
        seq = int(msg.seq)
        if seq == d.next_seq and seq < d.count:
            d.next_seq += 1
        elif seq != d.next_seq - 1:
            self._px4_download = None
            self._send_ack(addr, src, ERROR, mission_type)
            self._statustext(2, "WPM: REJ. CMD: Req. WP was unexpected")
            return
        plan = self._plans[mission_type]
        if seq < len(plan):
            self._send_item(addr, src, plan[seq], legacy=legacy)
        else:
            self._px4_download = None
            self._send_ack(addr, src, ERROR, mission_type)

    def _on_mission_ack(self, msg, addr) -> None:
        self._stats["acks_received"] += 1
        if self.flavour.name != "px4":
            if msg.type == ACCEPTED:
                self._stats["downloads_acked"] += 1
            return
        src = self._src(msg)
        mission_type = self._mission_type_of(msg)
        d = self._px4_download
        if d is not None and src == d.partner and mission_type == d.mission_type:
            if msg.type == ACCEPTED:
                self._stats["downloads_acked"] += 1
            self._px4_download = None
            return
        upload = self._uploads.get(mission_type)
        if upload is not None and src == upload.partner:
            if msg.type == fl.OPERATION_CANCELLED:
                self._drop_upload(mission_type)
                self._log_upload(upload, mission_type, upload.count, fl.OPERATION_CANCELLED, src)
            elif msg.type == UNSUPPORTED:  # the ground station wants the other item message
                self._px4_int_mode = not self._px4_int_mode
                self._send_request(upload)

    def _on_clear_all(self, msg, addr) -> None:
        mission_type = self._mission_type_of(msg)
        src = self._src(msg)
        types = [MISSION, FENCE, RALLY] if mission_type == fl.ALL_TYPES else [mission_type]
        if any(t not in (MISSION, FENCE, RALLY) for t in types):
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return
        if self.flavour.name == "px4":
            if self._uploads or self._px4_download is not None:
                self._statustext(2, "WPM: IGN CLEAR CMD: Busy")
                return
        else:
            for t in types:
                upload = self._uploads.get(t)
                if upload is not None:
                    if upload.partner != src:
                        self._stats["denied"] += 1
                        self._send_ack(addr, src, DENIED, mission_type)
                        self._send_ack(addr, src, ERROR, mission_type)
                        return
                    self._drop_upload(t)
            if MISSION in types and self.runner.state == ACTIVE:
                self._send_ack(addr, src, ERROR, mission_type)  # AP_Mission will not clear a running mission
                return
        for t in types:
            self._plans[t] = []
            self._opaque[t] = 0
        if MISSION in types:
            self.runner.reset()
        self._stats["clears"] += 1
        self._persist()
        self._send_ack(addr, src, ACCEPTED, mission_type)

    # -- current item, commands ------------------------------------------------------------------------
    def _valid_current(self, seq: int) -> bool:
        first = 1 if self.flavour.has_home else 0
        return first <= seq < len(self._plans[MISSION])

    def _on_set_current(self, msg, addr) -> None:
        seq = int(msg.seq)
        if self.flavour.has_home and seq == 0:
            seq = 1
        if self._valid_current(seq):
            self.runner.set_current(seq)
            self._send_mission_current()
        else:
            self._statustext(3, "WPM: WP CURR CMD: Not in list")

    def _on_command(self, msg, addr, is_int: bool) -> None:
        src = self._src(msg)
        command = int(msg.command)
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        self._stats["commands"] += 1
        after = None
        result = MAV_RESULT_UNSUPPORTED
        if command == 520:  # REQUEST_AUTOPILOT_CAPABILITIES
            result, after = MAV_RESULT_ACCEPTED, self._autopilot_version()
        elif command == 512:  # REQUEST_MESSAGE
            wanted = int(p[0])
            messages = {148: self._autopilot_version, 242: self._home_position, 0: self._heartbeat,
                        33: self._global_position}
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
                self._statustext(3, f"Mission item {seq} out of range")
                result = MAV_RESULT_FAILED
        elif command == 300:  # MISSION_START: p1 first item, p2 last item
            first = int(p[0]) if math.isfinite(p[0]) and p[0] > 0 else None
            last = int(p[1]) if math.isfinite(p[1]) and p[1] > 0 else None
            if self.runner.start(self._plans[MISSION], first, last):
                self._auto = True
                result, after = MAV_RESULT_ACCEPTED, "mission_current"
            else:
                self._statustext(3, "No mission to start")
                result = MAV_RESULT_FAILED
        elif command == 176:  # DO_SET_MODE
            custom, sub = int(p[1]) if math.isfinite(p[1]) else 0, int(p[2]) if math.isfinite(p[2]) else 0
            wants_auto = (custom == _AP_AUTO) if self.flavour.name == "ardupilot" else (custom == 4 and sub == 4)
            if wants_auto:
                if self.runner.resume(self._plans[MISSION]):
                    self._auto = True
                    result = MAV_RESULT_ACCEPTED
                else:
                    result = MAV_RESULT_FAILED
            else:
                self.runner.pause()
                self._auto = False
                result = MAV_RESULT_ACCEPTED
        elif command == 193:  # DO_PAUSE_CONTINUE
            if int(p[0]) == 0:
                self.runner.pause()
            else:
                self.runner.resume(self._plans[MISSION])
            result = MAV_RESULT_ACCEPTED
        elif command == 400:  # COMPONENT_ARM_DISARM
            self._armed = int(p[0]) == 1
            result = MAV_RESULT_ACCEPTED
        elif command == 246:  # PREFLIGHT_REBOOT_SHUTDOWN
            if int(p[0]) == 1:
                result, after = MAV_RESULT_ACCEPTED, "reboot"
        self._stats[f"command_{command}"] += 1
        self._reply(addr, self._mav.command_ack_encode(command, result, 0, 0, src[0], src[1]))
        if after == "mission_current":
            self._send_mission_current()
        elif after == "reboot":
            self._reboot(1.0)
        elif after is not None:
            self._reply(addr, after)

    _HANDLERS = {
        "MISSION_COUNT": _on_mission_count,
        "MISSION_ITEM_INT": lambda self, msg, addr: self._on_mission_item(msg, addr, legacy=False),
        "MISSION_ITEM": lambda self, msg, addr: self._on_mission_item(msg, addr, legacy=True),
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": lambda self, msg, addr: self._on_request_item(msg, addr, legacy=False),
        "MISSION_REQUEST": lambda self, msg, addr: self._on_request_item(msg, addr, legacy=True),
        "MISSION_ACK": _on_mission_ack,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_WRITE_PARTIAL_LIST": _on_write_partial_list,
        "MISSION_SET_CURRENT": _on_set_current,
        "COMMAND_LONG": lambda self, msg, addr: self._on_command(msg, addr, is_int=False),
        "COMMAND_INT": lambda self, msg, addr: self._on_command(msg, addr, is_int=True),
    }

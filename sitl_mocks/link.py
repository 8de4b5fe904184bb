"""How one mock vehicle talks: its UDP socket, the injected link faults, MAVLink parse and pack, signing,
the ground stations it has heard (peers), and whether it is on the air at all (silent, rebooting).

Knows nothing of missions: each parsed message goes to the ``on_message`` callback given to :meth:`Link.attach`.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from .faults import DOWN, UP, FaultInjector, Faults
from .loop import EventLoop, Timer
from .stats import Stats

_SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink signing timestamps count 10 us from here
_PEER_TIMEOUT_S = 30.0
_MAX_PARSERS = 64

Address = tuple[str, int]


def parse_signing_key(key: bytes | str | None) -> bytes | None:
    """32 bytes, or 64 hex digits; None for an unsigned vehicle."""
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


def _signing_now() -> int:
    return int((time.time() - _SIGNING_EPOCH) * 100_000)


class Link:
    """The vehicle's radio. ``mav`` encodes messages; :meth:`reply` and :meth:`broadcast` send them."""

    def __init__(self, *, sysid: int, compid: int, mavlink_version: int, signing_key: bytes | None, faults: Faults,
                 fault_key: bytes, host: str, port: int, gcs_address: Address | None, stats: Stats,
                 lock: threading.RLock, loop: EventLoop | None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self.sock.bind((host, int(port)))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.host = host
        self.port = self.sock.getsockname()[1]
        self.gcs_address = gcs_address
        self.sysid, self.compid = sysid, compid
        self.mavlink_version = mavlink_version
        self.signing_key = signing_key
        self.faults = faults
        self.injector = FaultInjector(faults, fault_key)
        self.stats = stats
        self.lock = lock
        self.loop = loop  # a vehicle with its own loop gets it at attach
        self.boot = time.monotonic()
        self.uptime_at_start_s = 0.0  # a vehicle that was already up when the mock started
        self.down_until = 0.0  # rebooting until then
        self.silenced = False  # Faults.silent_after_items struck
        self.off_air = False  # lost on its flight schedule (sitl_mocks.schedule)
        self.closed = False
        self.peers: dict[Address, float] = {}  # ground station -> when it was last heard
        self._parsers: dict[Address, Any] = {}
        self.mav = mavlink2.MAVLink(None, sysid, compid)
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
        self._on_message: Callable[[Any, Address], None] = lambda msg, addr: None
        self._on_new_peer: Callable[[Address], None] = lambda addr: None

    # -- clock and state -----------------------------------------------------------------------------
    def now(self) -> float:
        return self.loop.time() if self.loop is not None else time.monotonic()

    def since_boot(self) -> float:
        return self.now() - self.boot

    def is_silent(self) -> bool:
        return self.faults.silent or self.silenced or self.off_air or self.now() < self.down_until

    def set_faults(self, faults: Faults) -> None:
        self.faults = faults
        self.injector.faults = faults
        if faults.silent_after_items is None:
            self.silenced = False

    def restart(self, downtime_s: float) -> None:
        """Off the air for ``downtime_s``; the boot clock and the sequence numbers start again after it."""
        self.down_until = self.now() + downtime_s
        self.boot = self.down_until
        self.mav.seq = 0

    def call_later(self, delay: float, callback: Callable[..., Any], *args: Any) -> Timer:
        return self.loop.call_later(delay, callback, *args)  # type: ignore[union-attr]

    def attach(self, loop: EventLoop, on_message: Callable[[Any, Address], None],
               on_new_peer: Callable[[Address], None]) -> None:
        """Start listening (loop thread): each message goes to ``on_message``, a new peer first to ``on_new_peer``."""
        self.loop = loop
        self.boot = loop.time() - self.uptime_at_start_s
        self._on_message = on_message
        self._on_new_peer = on_new_peer
        loop.add_reader(self.sock, self._on_readable)

    def close(self) -> None:
        self.closed = True
        if self.loop is not None:
            self.loop.remove_reader(self.sock)
        self.sock.close()

    # -- in ------------------------------------------------------------------------------------------
    def _on_readable(self) -> None:
        for _ in range(512):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable from a ground station that went away
            with self.lock:
                self.stats["datagrams_in"] += 1
                if self.is_silent():
                    self.stats["ignored_while_silent"] += 1
                    continue
                self._through_faults(UP, data, addr, self._deliver, self._deliver_later)

    def _through_faults(self, direction: bytes, data: bytes, addr: Address, now_fn, later_fn) -> None:
        """Loss, duplication and delay faults on one packet: each copy goes to ``now_fn``, or after its delay
        to ``later_fn``."""
        side = "in" if direction == UP else "out"
        copies = self.injector.plan(direction, data)
        if not copies:
            self.stats[f"dropped_{side}"] += 1
            return
        if len(copies) > 1:
            self.stats[f"duplicated_{side}"] += 1
        for delay in copies:
            if delay > 0:
                self.stats[f"delayed_{side}"] += 1
                self.call_later(delay, later_fn, data, addr)
            else:
                now_fn(data, addr)

    def _deliver_later(self, data: bytes, addr: Address) -> None:
        if self.closed:
            return
        with self.lock:
            if not self.is_silent():
                self._deliver(data, addr)

    def _parser_for(self, addr: Address):
        parser = self._parsers.get(addr)
        if parser is None:
            parser = mavlink2.MAVLink(None, self.sysid, self.compid)
            parser.robust_parsing = True
            if self.signing_key is not None:
                parser.signing.secret_key = self.signing_key
                parser.signing.timestamp = _signing_now()
            if len(self._parsers) > _MAX_PARSERS:
                self._parsers.clear()
            self._parsers[addr] = parser
        return parser

    def _deliver(self, data: bytes, addr: Address) -> None:
        if self.mavlink_version == 1 and data[:1] == b"\xfd":
            self.stats["ignored_mavlink2"] += 1  # a MAVLink-1-only vehicle does not understand these
            return
        try:
            messages = self._parser_for(addr).parse_buffer(data) or []
        except Exception:
            self.stats["bad_data"] += 1
            return
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                reason = getattr(msg, "reason", "")
                if "signature" in reason:
                    raw = bytes(msg.data)
                    signed = len(raw) > 2 and raw[0] == 0xFD and raw[2] & 0x01
                    self.stats["bad_signature" if signed else "unsigned_rejected"] += 1
                    # SITL's UDP port answers whoever sent it bytes, understood or not: the ground station
                    # still hears the vehicle's (signed) heartbeats, and can tell why it is ignored
                    is_new_peer = addr not in self.peers
                    self.peers[addr] = self.now()
                    if is_new_peer:
                        self._on_new_peer(addr)
                else:
                    self.stats["bad_data"] += 1
                continue
            self.stats["msgs_in"] += 1
            is_new_peer = addr not in self.peers
            self.peers[addr] = self.now()
            if is_new_peer:  # say hello at once rather than at the next 1 Hz tick
                self._on_new_peer(addr)
            try:
                self._on_message(msg, addr)
            except Exception:
                self.stats["handler_errors"] += 1
                raise

    def forget_quiet_peers(self, now: float) -> None:
        for addr, last in list(self.peers.items()):
            if now - last > _PEER_TIMEOUT_S:
                del self.peers[addr]
                self._parsers.pop(addr, None)

    # -- out -----------------------------------------------------------------------------------------
    def _pack(self, msg, payload: bytes | None = None) -> bytes:
        if self.signing_key is not None:
            self.mav.signing.timestamp = max(self.mav.signing.timestamp + 1, _signing_now())
        if self.mavlink_version == 1:
            buf = msg.pack(self.mav, force_mavlink1=True)
        elif payload is not None:
            # pymavlink 2.4.50 predates opaque_id / mission_id: pack the extension fields ourselves
            buf = msg._pack(self.mav, msg.crc_extra, payload)
        else:
            buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def _send_to(self, addrs, msg, payload: bytes | None = None) -> None:
        if self.closed:
            return
        if self.is_silent():
            self.stats["suppressed_while_silent"] += 1
            return
        buf = self._pack(msg, payload)
        for addr in addrs:
            self.stats["msgs_out"] += 1
            self._through_faults(DOWN, buf, addr, self._sendto, self._sendto_later)

    def _sendto_later(self, buf: bytes, addr: Address) -> None:
        with self.lock:
            if not self.closed and not self.is_silent():
                self._sendto(buf, addr)

    def _sendto(self, buf: bytes, addr: Address) -> None:
        try:
            self.sock.sendto(buf, addr)
        except OSError:
            self.stats["send_errors"] += 1

    def destinations(self) -> list[Address]:
        """The peers, and the configured ground station (SITL's ``--out``) even before it speaks."""
        addrs = list(self.peers)
        if self.gcs_address is not None and tuple(self.gcs_address) not in self.peers:
            addrs.append(tuple(self.gcs_address))  # type: ignore[arg-type]
        return addrs

    def reply(self, addr: Address, msg, payload: bytes | None = None) -> None:
        """Send to one ground station; ``payload``: the message's packed payload with extension fields."""
        self._send_to([addr], msg, payload)

    def broadcast(self, msg, payload: bytes | None = None) -> None:
        addrs = self.destinations()
        if addrs:
            self._send_to(addrs, msg, payload)

    def statustext(self, severity: int, text: str) -> None:
        self.broadcast(self.mav.statustext_encode(severity, text.encode()[:50]))

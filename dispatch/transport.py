"""MAVLink links for many vehicles at once: one selector loop, one channel per vehicle.

A :class:`Hub` opens one socket per distinct connection string (so several
vehicles may share one ``udpin`` port), parses what arrives (the fast path in
:mod:`dispatch.codec`, else pymavlink's MAVLink 2 parser), and routes each
message by its source system id to the :class:`Channel` of the vehicle that
has that id on that link: straight into the vehicle's job when the loop runs
the jobs (:func:`dispatch.jobs.run_jobs`), else into a queue for a vehicle
thread.  The hub sends the ground-station HEARTBEAT once a second on every
link, so a vehicle behind ``udpout`` learns where we are; once a second of the
*vehicle's* clock when that runs faster (a SITL at ``--speedup 10`` judges its
GCS-heartbeat failsafe, 5 s on ArduSub, in simulated time).

pymavlink's ``mavutil`` connections are not used because a ``udpin``
connection replies to whoever spoke last; here each system id's address is
remembered and every message goes to its own vehicle.
"""

from __future__ import annotations

import queue
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink2

from .codec import decode_datagram, encode_unsigned, signed_frame, split_frames, unsigned_frame
from .fleet import GCS_COMPONENT_ID, Endpoint, VehicleLink, parse_connection

# What a vehicle's job needs to see; everything else (telemetry) is dropped at the hub.
# Telemetry carrying time_boot_ms: when it goes back, the vehicle has rebooted.
BOOT_CLOCK_TYPES = frozenset({"SYSTEM_TIME", "GLOBAL_POSITION_INT", "ATTITUDE", "LOCAL_POSITION_NED"})
ROUTED_TYPES = frozenset({
    "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT",
    "MISSION_ITEM", "MISSION_CURRENT", "COMMAND_ACK", "STATUSTEXT", "TIMESYNC",
})
MAV_TYPE_GCS = 6
MAV_CMD_REQUEST_MESSAGE = 512  # param1 = the message id: 0, HEARTBEAT


def signing_clock() -> int:
    """MAVLink 2 signing time: 10 µs units since 2015-01-01; it must never go backwards."""
    return int((time.time() - 1420070400) * 100_000)
CLASH_WINDOW_S = 3.0
REBOOT_THRESHOLD_S = 1.0  # two addresses heard within this window for one sysid = two vehicles
CLOCK_RATE_WINDOW_S = 2.0  # the vehicle's clock rate is measured over this much of ours
FAST_HEARTBEAT_S = 5.0  # for this long after a vehicle is first heard, until its clock rate is known
MAX_CLOCK_RATE = 50.0  # a faster clock (or a hostile one) does not make us send more than 50 heartbeats a second
# A SITL's clock speeds up and slows down with the machine's load, and our own thread can be held
# up for a moment: heartbeats go twice as often as the vehicle's clock asks for, and a measured
# rate lower than the last one is followed only slowly (by this factor a window).
HEARTBEAT_MARGIN = 2.0
CLOCK_RATE_DECAY = 0.8


@dataclass
class SeenSystem:
    """What the hub knows about one system id on one link, from its heartbeats."""

    sysid: int
    compid: int
    autopilot: int
    vehicle_type: int
    last_heard: float
    address: object = None
    addresses: dict = field(default_factory=dict)  # address -> last heartbeat time
    booted_at: float | None = None  # our clock when the vehicle booted, from its telemetry's time_boot_ms
    reboots: int = 0  # times that moved later: the vehicle restarted
    clock_rate: float = 1.0  # the vehicle's seconds per second of ours (a SITL's --speedup)
    _clock_ref: tuple[float, float] | None = None
    first_heard: float = 0.0
    _clock_measured: bool = False

    def __post_init__(self) -> None:
        self.first_heard = self.last_heard

    def note_boot_clock(self, booted_at: float) -> None:
        # A delayed or reordered message makes the estimate a little later; a restart makes it
        # later by the vehicle's whole uptime.  Keep the earliest estimate until that happens.
        if self.booted_at is None or booted_at < self.booted_at:
            self.booted_at = booted_at
        elif booted_at > self.booted_at + REBOOT_THRESHOLD_S:
            self.reboots += 1
            self.booted_at = booted_at

    def note_clock(self, now: float, boot_s: float) -> None:
        """Measures how fast the vehicle's clock runs against ours, over ``CLOCK_RATE_WINDOW_S``."""
        ref = self._clock_ref
        if ref is None or boot_s < ref[1]:  # the first sample, or a restart
            self._clock_ref = (now, boot_s)
            return
        # a first estimate after a quarter of the window: a vehicle at ten times real time judges
        # our silence before the window is over
        window = CLOCK_RATE_WINDOW_S if self._clock_measured else 0.25 * CLOCK_RATE_WINDOW_S
        if now - ref[0] >= window:
            measured = min(MAX_CLOCK_RATE, max(1.0, (boot_s - ref[1]) / (now - ref[0])))
            self.clock_rate = max(measured, self.clock_rate * CLOCK_RATE_DECAY) if self._clock_measured else measured
            self._clock_ref = (now, boot_s)
            self._clock_measured = True

    def clash_addresses(self, now: float) -> list:
        return [a for a, t in self.addresses.items() if now - t <= CLASH_WINDOW_S]


def _is_signed(msg) -> bool:
    buf = getattr(msg, "_msgbuf", None)
    return bool(buf) and len(buf) > 2 and buf[0] == 0xFD and bool(buf[2] & 0x01)


class _Peer:
    """One remote end of a link: its parser (and, for TCP, its socket)."""

    def __init__(self, address, sock: socket.socket | None, signing_key: bytes | None):
        self.address = address
        self.sock = sock
        self.parser = mavlink2.MAVLink(None, 0, 0)
        self.parser.robust_parsing = True
        if signing_key is not None:
            self.parser.signing.secret_key = signing_key
            self.parser.signing.sign_outgoing = False


class Link:
    """One connection string: its socket(s), its peers and the systems heard on it."""

    def __init__(self, hub: "Hub", endpoint: Endpoint, signing_key: bytes | None):
        self.hub = hub
        self.endpoint = endpoint
        self.signing_key = signing_key
        # Held from stamping a signed frame until it is sent: a receiver refuses a frame whose
        # signing timestamp is older than one it has already seen from us.
        self.lock = threading.RLock()
        self.packer = mavlink2.MAVLink(None, hub.gcs_sysid, hub.gcs_compid)
        if signing_key is not None:
            self.packer.signing.secret_key = signing_key
            self.packer.signing.sign_outgoing = True
            self.packer.signing.link_id = hub.next_link_id()
            self.packer.signing.timestamp = signing_clock()
        self.peers: dict[object, _Peer] = {}
        self.seen: dict[int, SeenSystem] = {}
        self.refused: dict[int, list[int]] = {}  # sysid -> [unsigned frames, badly signed frames] refused
        self.signed_senders: set[int] = set()  # on a link without a key: systems whose frames are signed
        # udpout: datagrams from any address but the vehicle's, ignored (address -> count); see feed
        self.strangers: dict[object, int] = {}
        self.stranger_datagrams = 0  # all of them (``strangers`` keeps the first 16 addresses only)
        self.channels: dict[int, "Channel"] = {}
        self.sock: socket.socket | None = None
        self.listener: socket.socket | None = None
        self.error: str | None = None
        self._open()

    def _open(self) -> None:
        ep = self.endpoint
        try:
            if ep.scheme == "udpout":
                self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self.sock.bind(("0.0.0.0" if ep.host not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
                addr = (socket.gethostbyname(ep.host), ep.port)
                self.peers[addr] = _Peer(addr, None, self.signing_key)
                self.sock.setblocking(False)
                self.hub.selector.register(self.sock, selectors.EVENT_READ, (self, "udp"))
            elif ep.scheme == "udpin":
                self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind((ep.host, ep.port))
                self.sock.setblocking(False)
                self.hub.selector.register(self.sock, selectors.EVENT_READ, (self, "udp"))
            elif ep.scheme == "tcp":
                s = socket.create_connection((ep.host, ep.port), timeout=3.0)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.setblocking(False)
                addr = s.getpeername()
                self.peers[addr] = _Peer(addr, s, self.signing_key)
                self.hub.selector.register(s, selectors.EVENT_READ, (self, "tcp"))
            elif ep.scheme == "tcpin":
                self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.listener.bind((ep.host, ep.port))
                self.listener.listen(16)
                self.listener.setblocking(False)
                self.hub.selector.register(self.listener, selectors.EVENT_READ, (self, "accept"))
        except OSError as exc:
            self.error = f"cannot open {ep}: {exc.strerror or exc}"

    # --- sending -----------------------------------------------------------------------------
    def pack(self, msg) -> bytes:
        with self.lock:
            if self.signing_key is None and encode_unsigned is not None:
                buf = encode_unsigned(msg, self.packer.seq, self.packer.srcSystem, self.packer.srcComponent)
            else:
                buf = msg.pack(self.packer)
            self.packer.seq = (self.packer.seq + 1) % 256
        return buf

    def sign_raw(self, data: bytes) -> bytes | None:
        """Frames packed elsewhere (MAVSDK), signed with this link's key, link id and clock; None if
        any cannot be (not MAVLink 2, or a message this dialect does not know)."""
        frames = split_frames(data)
        if frames is None:
            return None
        out = []
        with self.lock:
            signing = self.packer.signing
            for frame in frames:
                # as pymavlink does: use the timestamp, then step it (a receiver refuses a repeated one)
                stamp = max(signing.timestamp, signing_clock())
                signed = signed_frame(frame, self.signing_key, signing.link_id, stamp)
                if signed is None:
                    return None
                signing.timestamp = stamp + 1
                out.append(signed)
        return b"".join(out)

    def send_to(self, address, buf: bytes) -> bool:
        peer = self.peers.get(address)
        try:
            if peer is not None and peer.sock is not None:
                with self.lock:
                    peer.sock.sendall(buf)
            elif self.sock is not None and address is not None:
                self.sock.sendto(buf, address)
            else:
                return False
        except OSError:
            return False
        return True

    def broadcast(self, buf: bytes) -> None:
        for address in list(self.peers):
            self.send_to(address, buf)

    def address_of(self, sysid: int):
        seen = self.seen.get(sysid)
        if seen is not None and seen.address is not None:
            return seen.address
        if self.endpoint.scheme in ("udpout", "tcp") and self.peers:
            return next(iter(self.peers))
        return None

    # --- receiving (hub loop) -----------------------------------------------------------------
    def feed(self, address, data: bytes, sock: socket.socket | None = None) -> None:
        peer = self.peers.get(address)
        if peer is None and self.endpoint.scheme == "udpout":
            # On udpout the vehicle is the address we send to.  Anything else reaching our port is
            # not it: typically a vehicle still sending to a closed ground station's ephemeral port
            # that this socket was given again (another vehicle with the same system id, holding
            # another plan).  Heard as ours it became the address we sent to, and a read-back
            # took its items for the vehicle's (benchmarks/upload_lossy.py: "item 58 differs").
            self.stranger_datagrams += 1
            if address in self.strangers or len(self.strangers) < 16:  # bounded, whoever sprays us
                self.strangers[address] = self.strangers.get(address, 0) + 1
            return
        if peer is None:
            peer = self.peers[address] = _Peer(address, sock, self.signing_key)
        msgs = decode_datagram(data) if sock is None and self.signing_key is None else None
        if msgs is None:
            try:
                msgs = peer.parser.parse_buffer(data)
            except Exception:  # a corrupt frame must not kill the hub loop
                msgs = None
        if not msgs:
            return
        now = time.monotonic()
        for msg in msgs:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                self._note_refused(msg)
                continue
            sysid = msg.get_srcSystem()
            if self.signing_key is None and sysid not in self.signed_senders and _is_signed(msg):
                self.signed_senders.add(sysid)
            if mtype == "HEARTBEAT" and msg.type != MAV_TYPE_GCS:
                self._note_heartbeat(msg, address, now)
            elif mtype in BOOT_CLOCK_TYPES and sysid in self.seen:
                self.seen[sysid].note_boot_clock(now - msg.time_boot_ms / 1000.0)
                self.seen[sysid].note_clock(now, msg.time_boot_ms / 1000.0)
            elif sysid in self.seen and self.seen[sysid].address is None:
                self.seen[sysid].address = address
            channel = self.channels.get(sysid)
            if channel is not None:
                channel.deliver(msg, mtype, address, now)

    def _note_refused(self, bad) -> None:
        """A frame our parser refused: if for its signature, count it by sender (to say why a vehicle
        seems silent: it signs with another key, or not at all)."""
        if "signature" not in str(getattr(bad, "reason", "")):
            return
        raw = bytes(getattr(bad, "data", b""))
        if len(raw) < 10 or raw[0] != 0xFD:
            return
        counts = self.refused.setdefault(raw[5], [0, 0])  # sysid -> [unsigned, bad signature]
        counts[1 if raw[2] & 0x01 else 0] += 1

    def _note_heartbeat(self, msg, address, now: float) -> None:
        sysid = msg.get_srcSystem()
        seen = self.seen.get(sysid)
        if seen is None:
            seen = self.seen[sysid] = SeenSystem(sysid, msg.get_srcComponent(), msg.autopilot, msg.type, now)
        # Only the autopilot component's heartbeat says what the vehicle is.
        channel = self.channels.get(sysid)
        wanted_comp = channel.vehicle.component_id if channel is not None else 1
        if msg.get_srcComponent() == wanted_comp or wanted_comp == 0:
            seen.compid = msg.get_srcComponent()
            seen.autopilot = msg.autopilot
            seen.vehicle_type = msg.type
            seen.address = address
            seen.addresses[address] = now
        seen.last_heard = now

    def close(self) -> None:
        for s in [self.sock, self.listener] + [p.sock for p in self.peers.values()]:
            if s is None:
                continue
            try:
                self.hub.selector.unregister(s)
            except (KeyError, ValueError):
                pass
            s.close()


class Channel:
    """One vehicle's view of its link: a queue of its messages and a way to send to it."""

    def __init__(self, link: Link, vehicle: VehicleLink):
        self.link = link
        self.vehicle = vehicle
        self.queue: queue.Queue = queue.Queue()
        self.bytes_sent = 0
        self.bytes_received = 0
        self.messages_sent = 0
        self.messages_received = 0
        self.statustext: list[str] = []
        # Set by the mavsdk backend: every message from this vehicle, as unsigned bytes, goes to
        # MAVSDK; with ``tap`` set it is routed as usual too (for the few exchanges we make ourselves).
        self.raw_sink = None
        self.tap = False
        self._last_poke = 0.0
        # Set by dispatch.jobs.run_jobs: messages go straight to the vehicle's job, not the queue.
        self.job = None
        # Set by dispatch.live: called with every message from this vehicle, telemetry included,
        # as ``observer(msg, mtype, now)`` (on the loop's thread, before the job sees it).
        self.observer = None
        self._heartbeat_request = mavlink2.MAVLink_command_long_message(
            vehicle.system_id, vehicle.component_id, MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)

    def deliver(self, msg, mtype: str, address, now: float) -> None:
        buf = msg.get_msgbuf()
        self.bytes_received += len(buf)
        self.messages_received += 1
        if self.observer is not None:
            self.observer(msg, mtype, now)
        if self.raw_sink is not None:
            # MAVSDK cannot check signatures: it gets the frame as the vehicle would have sent it unsigned.
            raw = unsigned_frame(bytes(buf)) if getattr(msg, "_signed", False) else bytes(buf)
            if raw is not None:
                self.raw_sink(raw)
            if not self.tap:
                return
        if mtype not in ROUTED_TYPES:
            return
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.link.hub.gcs_sysid):
            return  # meant for another ground station on a shared link
        if mtype == "STATUSTEXT":
            self.statustext.append(msg.text)
            del self.statustext[:-20]
        if self.job is not None:
            self.job.push(msg)
        else:
            self.queue.put((now, msg))

    def send(self, msg) -> bool:
        address = self.link.address_of(self.vehicle.system_id)
        with self.link.lock:
            buf = self.link.pack(msg)
            ok = self.link.send_to(address, buf)
        return self._sent(ok, buf)

    def send_raw(self, buf: bytes) -> bool:
        """Frames packed elsewhere (MAVSDK); on a signed link they are signed here first."""
        address = self.link.address_of(self.vehicle.system_id)
        with self.link.lock:
            if self.link.signing_key is not None:
                buf = self.link.sign_raw(buf)
                if buf is None:
                    return False  # not MAVLink 2, or a message this dialect cannot sign
            ok = self.link.send_to(address, buf)
        return self._sent(ok, buf)

    def _sent(self, ok: bool, buf: bytes) -> bool:
        if ok:
            self.bytes_sent += len(buf)
            self.messages_sent += 1
        return ok

    def recv(self, timeout: float):
        """The next routed message, or None after ``timeout`` seconds."""
        try:
            return self.queue.get(timeout=max(0.0, timeout))[1]
        except queue.Empty:
            return None

    def drain(self) -> None:
        while True:
            try:
                self.queue.get_nowait()
            except queue.Empty:
                return

    def heartbeat(self) -> SeenSystem | None:
        return self.link.seen.get(self.vehicle.system_id)

    def wait_heartbeat(self, timeout: float):
        """A job (see dispatch.jobs): the vehicle's SeenSystem once it sent a heartbeat, or None."""
        deadline = time.monotonic() + timeout
        while True:
            seen = self.heartbeat()
            if seen is not None and seen.addresses:
                return seen
            now = time.monotonic()
            if now >= deadline:
                return None
            # Ours may be what was lost (a udpout vehicle only answers once it has heard us).  And
            # rather than wait up to a second for the vehicle's next 1 Hz heartbeat, ask for one
            # (MAV_CMD_REQUEST_MESSAGE, which ArduPilot and PX4 answer at once).
            if now - self._last_poke >= 0.25:
                self._last_poke = now
                self.link.hub.poke_heartbeat(self.link, force=True)
                if self.link.address_of(self.vehicle.system_id) is not None:
                    self.send(self._heartbeat_request)
            yield min(0.02, deadline - now)  # heartbeats are not routed to jobs: poll

    def other_systems(self) -> list[int]:
        return sorted(s for s in self.link.seen if s != self.vehicle.system_id)


class Hub:
    """Owns every link and the loop that reads them all (run by :meth:`poll`, or a thread after
    :meth:`start`).  Use as a context manager."""

    def __init__(self, gcs_sysid: int = 255, gcs_compid: int = GCS_COMPONENT_ID, heartbeat_interval: float = 1.0):
        self.gcs_sysid = gcs_sysid
        self.gcs_compid = gcs_compid
        self.heartbeat_interval = heartbeat_interval
        self.selector = selectors.DefaultSelector()
        self.links: dict[Endpoint, Link] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._link_ids = 0
        self._last_beat: dict[Endpoint, float] = {}
        self._heartbeat_msg = mavlink2.MAVLink_heartbeat_message(MAV_TYPE_GCS, 8, 0, 0, 4, 3)  # autopilot INVALID, ACTIVE

    def next_link_id(self) -> int:
        self._link_ids = (self._link_ids + 1) % 256
        return self._link_ids

    def channel(self, vehicle: VehicleLink) -> Channel:
        endpoint = parse_connection(vehicle.connection)
        with self._lock:
            link = self.links.get(endpoint)
            if link is None:
                link = self.links[endpoint] = Link(self, endpoint, vehicle.signing_key)
            ch = link.channels.get(vehicle.system_id)
            if ch is None:
                ch = link.channels[vehicle.system_id] = Channel(link, vehicle)
        self.poke_heartbeat(link)
        return ch

    def heartbeat_period(self, link: Link) -> float:
        """``heartbeat_interval`` of the fastest vehicle clock heard on the link, with a margin of
        two (a vehicle that runs ten times faster than real time hears from us twenty times a second)."""
        now = time.monotonic()
        if any(not seen._clock_measured and now - seen.first_heard < FAST_HEARTBEAT_S for seen in link.seen.values()):
            # until a vehicle's clock is measured, ten times as often: a SITL at --speedup 10
            # judges half a second of our silence as five of its seconds
            return self.heartbeat_interval / 10.0
        rate = max((seen.clock_rate for seen in link.seen.values()), default=1.0)
        if rate <= 1.0:
            return self.heartbeat_interval  # a real-time vehicle: once a second, as every ground station
        return max(self.heartbeat_interval / (HEARTBEAT_MARGIN * rate), 1.0 / MAX_CLOCK_RATE)

    def poke_heartbeat(self, link: Link, *, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last_beat.get(link.endpoint, -1e9) >= self.heartbeat_period(link):
            self._last_beat[link.endpoint] = now
            if link.error is None:
                with link.lock:
                    link.broadcast(link.pack(self._heartbeat_msg))

    def __enter__(self) -> "Hub":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="dispatch-hub", daemon=True)
            self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for link in self.links.values():
            link.close()
        self.selector.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.poll(0.05)

    def poll(self, timeout: float) -> None:
        """One turn of the loop: read what arrives within ``timeout``, route it, send due heartbeats."""
        try:
            events = self.selector.select(timeout=timeout) if self.selector.get_map() else []
        except (OSError, ValueError):
            events = []
        if not events and timeout > 0 and not self.selector.get_map():
            time.sleep(timeout)
        for key, _ in events:
            link, kind = key.data
            try:
                self._read(key.fileobj, link, kind)
            except OSError:
                pass
        for link in list(self.links.values()):
            self.poke_heartbeat(link)

    def _read(self, sock: socket.socket, link: Link, kind: str) -> None:
        if kind == "udp":
            for _ in range(64):  # drain what is there, bounded so other sockets get their turn
                try:
                    data, addr = sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    return
                except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                    continue
                link.feed(addr, data)
        elif kind == "tcp":
            try:
                data = sock.recv(65535)
            except (BlockingIOError, InterruptedError):
                return
            if not data:
                self.selector.unregister(sock)
                return
            link.feed(sock.getpeername(), data, sock)
        elif kind == "accept":
            conn, addr = sock.accept()
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            link.peers[addr] = _Peer(addr, conn, link.signing_key)
            self.selector.register(conn, selectors.EVENT_READ, (link, "tcp"))

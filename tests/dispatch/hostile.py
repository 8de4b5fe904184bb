"""Small vehicles written to misbehave, for the tests of issue 13 (written here with pymavlink alone, so
they share no code with dispatch or sitl_mocks).

A :class:`HostileVehicle` listens on 127.0.0.1 (the uploader reaches it with ``udpout:``), sends an
ArduPilot ArduSub heartbeat, and speaks the vehicle side of the mission protocol as ArduPilot does (home at
seq 0, items asked for with MISSION_REQUEST, a download denied while an upload is being received), except
where one of its ``behaviour`` hooks says otherwise.  Everything it receives and sends is counted, so a test
asserts on events, not on time.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import Counter

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

ACCEPTED, ERROR, DENIED, OPERATION_CANCELLED = 0, 1, 14, 15


class Behaviour:
    """An honest ArduPilot vehicle; subclasses change what they need."""

    rerequest_s = 0.05  # how soon the vehicle asks again for an item that did not come
    upload_timeout_s = 8.0  # ArduPilot gives up an upload after 8 s without an item
    request_delay_s = 0.0  # a slow vehicle: it asks for the next item this long after taking one ...
    takes_unrequested = True  # ... and (when False) ignores an item sent before it asked for it

    def next_request(self, vehicle: "HostileVehicle", received_seq: int, count: int) -> int | None:
        """The seq to ask for once item ``received_seq`` was taken; None: the upload is complete."""
        return received_seq + 1 if received_seq + 1 < count else None

    def takes(self, vehicle: "HostileVehicle", seq: int, copy: int) -> bool:
        """Whether the ``copy``-th arrival (1, 2, ...) of the expected item ``seq`` gets through."""
        return True

    def sends_final_ack(self, vehicle: "HostileVehicle") -> bool:
        return True

    def read_back(self, vehicle: "HostileVehicle", item: dict) -> dict:
        """The item as the vehicle answers a download with it (the honest answer: what it stored)."""
        return item


class HostileVehicle:
    def __init__(self, behaviour: Behaviour | None = None, *, system_id: int = 1, home=(20.0, 115.0, 0.0)):
        self.behaviour = behaviour or Behaviour()
        self.system_id = system_id
        self.home = home
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.port = self.sock.getsockname()[1]
        self.connection = f"udpout:127.0.0.1:{self.port}"
        self.mav = mavlink2.MAVLink(None, system_id, 1)
        self.parser = mavlink2.MAVLink(None, 0, 0)
        self.parser.robust_parsing = True
        self.peer = None
        self.stored: list[dict] = [self._home_item()]
        self.receiving: dict | None = None  # count, expected seq, copies, last activity, partner
        self.counts: Counter = Counter()  # events: received_<TYPE>, sent_<TYPE>, denied, ...
        self.requests: Counter = Counter()  # seq -> MISSION_REQUESTs sent for it
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True, name="hostile-vehicle")

    def __enter__(self) -> "HostileVehicle":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=3)
        self.sock.close()

    def holds(self) -> list[dict]:
        with self._lock:
            return [dict(i) for i in self.stored]

    # -- wire ----------------------------------------------------------------------------------------
    def _home_item(self) -> dict:
        lat, lon, alt = self.home
        return dict(seq=0, frame=0, command=16, params=(0.0, 0.0, 0.0, 0.0), x=int(round(lat * 1e7)),
                    y=int(round(lon * 1e7)), z=float(alt))

    def send(self, msg) -> None:
        if self.peer is None:
            return
        self.counts[f"sent_{msg.get_type()}"] += 1
        self.sock.sendto(msg.pack(self.mav), self.peer)

    def _ack(self, result: int, mission_type: int = 0) -> None:
        self.send(mavlink2.MAVLink_mission_ack_message(255, 190, result, mission_type))

    def _request(self, seq: int) -> None:
        self.requests[seq] += 1
        self.send(mavlink2.MAVLink_mission_request_message(255, 190, seq, 0))
        self.receiving["asked_at"] = time.monotonic()
        self.receiving["requested"] = True

    # -- loop ----------------------------------------------------------------------------------------
    def _run(self) -> None:
        last_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.peer is not None and now - last_beat >= 0.5:
                last_beat = now
                self.send(mavlink2.MAVLink_heartbeat_message(12, 3, 1, 19, 3, 3))
            try:
                data, addr = self.sock.recvfrom(65535)
            except (socket.timeout, BlockingIOError):
                data = None
            except OSError:
                return
            with self._lock:
                if data:
                    first = self.peer is None
                    self.peer = addr
                    if first:
                        last_beat = 0.0
                    for msg in self.parser.parse_buffer(data) or []:
                        self._on(msg)
                self._tick(time.monotonic())

    def _tick(self, now: float) -> None:
        r = self.receiving
        if r is None:
            return
        if now - r["last"] >= self.behaviour.upload_timeout_s:
            self.receiving = None
            self._ack(OPERATION_CANCELLED)
        elif now - r["asked_at"] >= self.behaviour.rerequest_s:
            self._request(r["expect"])

    def _on(self, msg) -> None:
        mtype = msg.get_type()
        self.counts[f"received_{mtype}"] += 1
        if getattr(msg, "mission_type", 0) != 0:
            if mtype in ("MISSION_COUNT", "MISSION_REQUEST_LIST"):
                self._ack(3, msg.mission_type)  # UNSUPPORTED: this vehicle keeps no fence or rally points
            return
        if mtype == "COMMAND_LONG" and msg.command == 512 and int(msg.param1) == 0:
            self.send(mavlink2.MAVLink_heartbeat_message(12, 3, 1, 19, 3, 3))
        elif mtype == "TIMESYNC" and msg.tc1 == 0:
            self.send(mavlink2.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))
        elif mtype == "MISSION_COUNT":
            self.receiving = dict(count=msg.count, expect=0, copies=Counter(), last=time.monotonic(),
                                  asked_at=0.0, requested=False, items=[self._home_item()])
            if msg.count == 0:
                self.receiving = None
                self.stored = [self._home_item()]
                self._ack(ACCEPTED)
            else:
                self._request(0)
        elif mtype == "MISSION_ITEM_INT":
            self._on_item(msg)
        elif mtype == "MISSION_REQUEST_LIST":
            if self.receiving is not None:
                self.counts["denied"] += 1
                self._ack(DENIED)
                return
            self.send(mavlink2.MAVLink_mission_count_message(255, 190, len(self.stored), 0))
        elif mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if self.receiving is not None:
                self._ack(DENIED)
                return
            if msg.seq < len(self.stored):
                i = self.behaviour.read_back(self, dict(self.stored[msg.seq]))
                self.send(mavlink2.MAVLink_mission_item_int_message(
                    255, 190, i["seq"], i["frame"], i["command"], 0, 1, *i["params"], i["x"], i["y"], i["z"], 0))

    def _on_item(self, msg) -> None:
        r = self.receiving
        if r is None:
            self.counts["item_without_transfer"] += 1
            return
        if msg.seq != r["expect"]:
            self._ack(13)  # INVALID_SEQUENCE
            return
        if not r["requested"] and not self.behaviour.takes_unrequested:
            self.counts["unrequested_ignored"] += 1
            return
        r["copies"][msg.seq] += 1
        if not self.behaviour.takes(self, msg.seq, r["copies"][msg.seq]):
            self.counts["item_ignored"] += 1
            return
        r["last"] = time.monotonic()
        frame = {5: 0, 6: 3, 11: 10}.get(msg.frame, msg.frame)
        cm = int(np.float32(msg.z) * np.float32(100.0))  # int32 centimetres, computed in float32
        stored = dict(seq=msg.seq, frame=frame, command=msg.command,
                      params=(float(int(msg.param1)), 0.0, 0.0, 0.0), x=msg.x, y=msg.y,
                      z=float(np.float32(cm) / np.float32(100.0)))
        if msg.command == 178:  # DO_CHANGE_SPEED: speed type, speed, throttle; no location
            stored.update(frame=0, x=0, y=0, z=0.0,
                          params=(float(int(msg.param1)), msg.param2, msg.param3, 0.0))
        if msg.seq > 0:
            r["items"].append(stored)
        nxt = self.behaviour.next_request(self, msg.seq, r["count"])
        if nxt is None:
            self.stored = r["items"]
            self.receiving = None
            self.counts["uploads_completed"] += 1
            if self.behaviour.sends_final_ack(self):
                self._ack(ACCEPTED)
            return
        r["expect"] = nxt
        if nxt == 0:
            r["items"] = [self._home_item()]
        if self.behaviour.request_delay_s > 0:  # asked for by _tick, that much later
            r["requested"] = False
            r["asked_at"] = time.monotonic() + self.behaviour.request_delay_s - self.behaviour.rerequest_s
            return
        self._request(nxt)

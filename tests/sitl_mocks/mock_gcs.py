"""A small ground station for the tests: raw UDP socket + pymavlink's MAVLink 2 codec.

Written against the MAVLink spec, not against sitl_mocks, so that it checks the mocks.
"""

from __future__ import annotations

import socket
import struct
import time

from pymavlink.dialects.v20 import common as mavlink2

SIGNING_EPOCH = 1420070400


def extension_u32(msg, offset: int, full_length: int) -> int:
    """Read a uint32 extension field pymavlink 2.4.50 does not know (opaque_id, mission_id)."""
    buf = bytes(msg.get_msgbuf())
    if buf[0] != 0xFD:
        return 0
    payload = buf[10 : 10 + buf[1]].ljust(full_length, b"\0")
    return struct.unpack_from("<I", payload, offset)[0]


def ack_opaque_id(msg) -> int:
    return extension_u32(msg, 4, 8)  # MISSION_ACK: ts, tc, type, mission_type | opaque_id


def count_opaque_id(msg) -> int:
    return extension_u32(msg, 5, 9)  # MISSION_COUNT: count(u16), ts, tc | mission_type, opaque_id


class Gcs:
    def __init__(self, port: int, sysid: int = 245, compid: int = 190, key: bytes | None = None,
                 host: str = "127.0.0.1", mavlink1: bool = False) -> None:
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.sock.settimeout(0.05)
        self.mav = mavlink2.MAVLink(None, sysid, compid)
        self.mav.robust_parsing = True
        self.mavlink1 = mavlink1
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = int((time.time() - SIGNING_EPOCH) * 100_000)
        self.received: list = []
        self.bad: list = []
        self.sent = 0

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> "Gcs":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def send(self, msg) -> None:
        buf = msg.pack(self.mav, force_mavlink1=self.mavlink1)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(buf, self.addr)
        self.sent += 1

    def heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 4, 3))  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID

    def recv(self, types=None, timeout: float = 1.0, sysid: int | None = None):
        """Next message of one of ``types`` (all types when None), or None on timeout."""
        if isinstance(types, str):
            types = {types}
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                data, _ = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    self.bad.append(msg)
                    continue
                self.received.append(msg)
                if sysid is not None and msg.get_srcSystem() != sysid:
                    continue
                if types is None or msg.get_type() in types:
                    return msg
        return None

    def wait_heartbeat(self, timeout: float = 3.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.heartbeat()
            msg = self.recv("HEARTBEAT", timeout=0.3)
            if msg is not None:
                return msg
        return None

    # -- mission protocol, ground-station side ---------------------------------------------------------
    def upload(self, items: list[dict], target: int, mission_type: int = 0, timeout: float = 10.0,
               legacy_items: bool = False):
        """Upload; returns (MISSION_ACK message or None, list of requested seqs in order)."""
        count_msg = self.mav.mission_count_encode(target, 1, len(items), mission_type)
        self.send(count_msg)
        requested: list[int] = []
        deadline = time.monotonic() + timeout
        last_count = time.monotonic()
        while time.monotonic() < deadline:
            msg = self.recv({"MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"}, timeout=0.1, sysid=target)
            if msg is None:
                if not requested and time.monotonic() - last_count > 0.5:
                    self.send(count_msg)  # like QGC: resend the count until the first request
                    last_count = time.monotonic()
                elif requested and requested[-1] == len(items) - 1:
                    # the final ACK may be lost: send the last item again (PX4 ACKs it again)
                    self.send(self.item_message(items[-1], target, mission_type, legacy=legacy_items))
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.mission_type != mission_type:
                    continue
                if msg.type == 13 and requested:  # INVALID_SEQUENCE: ignored like QGC does
                    continue
                return msg, requested
            if msg.mission_type != mission_type:
                continue
            requested.append(msg.seq)
            item = items[msg.seq]
            self.send(self.item_message(item, target, mission_type, legacy=legacy_items))
        return None, requested

    def item_message(self, item: dict, target: int, mission_type: int, legacy: bool = False):
        if legacy:
            scale = 1.0 if item["frame"] == 2 else 1e-7
            return self.mav.mission_item_encode(
                target, 1, item["seq"], item["frame"], item["command"], item.get("current", 0),
                item.get("autocontinue", 1), item["param1"], item["param2"], item["param3"], item["param4"],
                item["x"] * scale, item["y"] * scale, item["z"], mission_type)
        return self.mav.mission_item_int_encode(
            target, 1, item["seq"], item["frame"], item["command"], item.get("current", 0),
            item.get("autocontinue", 1), item["param1"], item["param2"], item["param3"], item["param4"],
            item["x"], item["y"], item["z"], mission_type)

    def download(self, target: int, mission_type: int = 0, timeout: float = 10.0, send_final_ack: bool = True):
        """Download; returns (list of item dicts, opaque_id from MISSION_COUNT) or (None, None)."""
        deadline = time.monotonic() + timeout
        count = None
        opaque = None
        while count is None and time.monotonic() < deadline:
            self.send(self.mav.mission_request_list_encode(target, 1, mission_type))
            msg = self.recv({"MISSION_COUNT", "MISSION_ACK"}, timeout=0.5, sysid=target)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                return None, msg.type
            count, opaque = msg.count, count_opaque_id(msg)
        if count is None:
            return None, None
        items: list[dict] = []
        while len(items) < count and time.monotonic() < deadline:
            seq = len(items)
            self.send(self.mav.mission_request_int_encode(target, 1, seq, mission_type))
            msg = self.recv({"MISSION_ITEM_INT", "MISSION_ACK"}, timeout=0.3, sysid=target)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                return None, msg.type
            if msg.seq != seq:
                continue
            items.append({k: getattr(msg, k) for k in (
                "seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
                "x", "y", "z", "mission_type")})
        if len(items) < count:
            return None, None
        if send_final_ack:
            self.send(self.mav.mission_ack_encode(target, 1, 0, mission_type))
        return items, opaque

    def command(self, target: int, command: int, *params: float, timeout: float = 2.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(target, 1, command, 0, *p))
        msg = self.recv("COMMAND_ACK", timeout=timeout, sysid=target)
        while msg is not None and msg.command != command:
            msg = self.recv("COMMAND_ACK", timeout=timeout, sysid=target)
        return msg


def waypoints(n: int, seq0: int = 0, frame: int = 6, lat0: float = -35.36, lon0: float = 149.16,
              spacing_deg: float = 1e-4, depth: float = -5.0) -> list[dict]:
    """n NAV_WAYPOINTs on a lawnmower pattern, as MISSION_ITEM_INT dicts numbered from seq0."""
    items = []
    for i in range(n):
        row, col = divmod(i, 20)
        col = col if row % 2 == 0 else 19 - col
        items.append({
            "seq": seq0 + i, "frame": frame, "command": 16, "current": 1 if i == 0 else 0, "autocontinue": 1,
            "param1": 0.0, "param2": 0.0, "param3": 0.0, "param4": 0.0,
            "x": int(round((lat0 + row * spacing_deg) * 1e7)), "y": int(round((lon0 + col * spacing_deg) * 1e7)),
            "z": depth - (i % 7) * 0.5, "mission_type": 0,
        })
    return items

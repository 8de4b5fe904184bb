"""A fast path for the few MAVLink 2 messages a mission transfer is made of.

pymavlink's parser walks every frame byte-state by byte-state (about 30 µs a
message); a 16-vehicle, 500-item upload and read-back receives 16 000 of them
on one thread.  For an unsigned MAVLink 2 datagram that holds only the message
types below, :func:`decode_datagram` checks each frame's CRC (with the
message's CRC_EXTRA, via pymavlink's own fastcrc binding) and unpacks it into
the same pymavlink message class, in a few microseconds.  Anything else
(signed frames, MAVLink 1, other messages, a bad CRC, a partial frame) returns
None and the caller hands the datagram to pymavlink's parser unchanged.
:func:`encode_unsigned` is the same for sending (signed frames go through pymavlink).
:func:`signed_frame` and :func:`unsigned_frame` add or take off the signature of a frame
another library packed (MAVSDK, which cannot sign, behind the mavsdk backend's bridge).
"""

from __future__ import annotations

import hashlib

from pymavlink.dialects.v20 import common as mavlink2

try:
    from fastcrc.crc16 import mcrf4xx
except ImportError:  # pragma: no cover - pymavlink falls back the same way
    mcrf4xx = None

FAST_MESSAGE_IDS = (
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
    mavlink2.MAVLINK_MSG_ID_MISSION_REQUEST,
    mavlink2.MAVLINK_MSG_ID_MISSION_COUNT,
    mavlink2.MAVLINK_MSG_ID_MISSION_ACK,
    mavlink2.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
    mavlink2.MAVLINK_MSG_ID_MISSION_ITEM_INT,
)


def _prepare(msgid: int):
    cls = mavlink2.mavlink_map[msgid]
    assert sum(cls.lengths) == len(cls.lengths), "fast path handles messages without arrays only"
    return cls, cls.unpacker, cls.unpacker.size, tuple(cls.orders), bytes((cls.crc_extra,))


_PREPARED = {msgid: _prepare(msgid) for msgid in FAST_MESSAGE_IDS}
_HEADER = mavlink2.MAVLink_header


def decode_datagram(data: bytes):
    """The messages in ``data``, or None when pymavlink must parse it."""
    if mcrf4xx is None:
        return None
    out = []
    i, n = 0, len(data)
    while i < n:
        if n - i < 12 or data[i] != 0xFD or data[i + 2] != 0:  # not MAVLink 2, or signed
            return None
        plen = data[i + 1]
        end = i + 12 + plen
        if end > n:
            return None
        msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
        prepared = _PREPARED.get(msgid)
        if prepared is None:
            return None
        cls, unpacker, size, orders, crc_extra = prepared
        crc = mcrf4xx(crc_extra, mcrf4xx(data[i + 1:end - 2], 0xFFFF))
        if crc != data[end - 2] | (data[end - 1] << 8):
            return None
        payload = data[i + 10:end - 2]
        if plen < size:  # MAVLink 2 drops trailing zero bytes
            payload = payload + bytes(size - plen)
        values = unpacker.unpack(payload[:size])
        msg = cls(*[values[o] for o in orders])
        msg._signed = False
        msg._msgbuf = bytearray(data[i:end])
        msg._payload = payload
        msg._crc = crc
        msg._header = _HEADER(msgid, 0, data[i + 3], plen, data[i + 4], data[i + 5], data[i + 6])
        out.append(msg)
        i = end
    return out


def encode_unsigned(msg, seq: int, sysid: int, compid: int) -> bytes:
    """``msg`` as an unsigned MAVLink 2 frame, byte for byte what ``msg.pack()`` gives, in a third of the time.

    For messages without array fields (every message a mission transfer sends).
    """
    cls = type(msg)
    payload = cls.unpacker.pack(*[getattr(msg, name) for name in cls.ordered_fieldnames])
    payload = payload.rstrip(b"\0") or payload[:1]  # MAVLink 2 drops trailing zeros, keeps one byte
    msgid = cls.id
    header = bytes((0xFD, len(payload), 0, 0, seq & 0xFF, sysid, compid,
                    msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16))
    return _with_crc(header, payload, cls.crc_extra)


# --- MAVLink 2 signing of whole frames (for bytes that another library packed) ---------------------
SIGNATURE_LEN = 13  # link id, 48-bit timestamp, 48-bit signature
_SIGNED_FLAG = 0x01


def _crc_extra(msgid: int) -> int | None:
    cls = mavlink2.mavlink_map.get(msgid)
    return None if cls is None else cls.crc_extra


def split_frames(data: bytes) -> list[bytes] | None:
    """The MAVLink 2 frames ``data`` is made of (signed or not), or None if it is anything else."""
    frames, i, n = [], 0, len(data)
    while i < n:
        if n - i < 12 or data[i] != 0xFD:
            return None
        end = i + 12 + data[i + 1] + (SIGNATURE_LEN if data[i + 2] & _SIGNED_FLAG else 0)
        if end > n:
            return None
        frames.append(bytes(data[i:end]))
        i = end
    return frames


def _with_crc(header: bytes, payload: bytes, crc_extra: int) -> bytes:
    crc = mcrf4xx(bytes((crc_extra,)), mcrf4xx(header[1:] + payload, 0xFFFF))
    return header + payload + crc.to_bytes(2, "little")


def signed_frame(frame: bytes, key: bytes, link_id: int, timestamp: int) -> bytes | None:
    """An unsigned MAVLink 2 ``frame`` signed (MAVLink 2 signing: SHA-256 over key and frame, first 6 bytes).

    None for a message this dialect does not know (its CRC cannot be recomputed)."""
    msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    crc_extra = _crc_extra(msgid)
    if crc_extra is None or frame[2] & _SIGNED_FLAG:
        return None
    header = bytearray(frame[:10])
    header[2] |= _SIGNED_FLAG  # the flag is under the CRC, so the CRC changes
    body = _with_crc(bytes(header), frame[10:-2], crc_extra) + bytes((link_id,)) + timestamp.to_bytes(6, "little")
    return body + hashlib.sha256(key + body).digest()[:6]


def unsigned_frame(frame: bytes) -> bytes | None:
    """A signed MAVLink 2 ``frame`` (already checked) with its signature taken off, for a peer without the key."""
    msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    crc_extra = _crc_extra(msgid)
    if crc_extra is None or not frame[2] & _SIGNED_FLAG:
        return None
    header = bytearray(frame[:10])
    header[2] &= ~_SIGNED_FLAG & 0xFF
    return _with_crc(bytes(header), frame[10:-2 - SIGNATURE_LEN], crc_extra)

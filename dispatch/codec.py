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
"""

from __future__ import annotations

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
    crc = mcrf4xx(bytes((cls.crc_extra,)), mcrf4xx(header[1:] + payload, 0xFFFF))
    return header + payload + crc.to_bytes(2, "little")

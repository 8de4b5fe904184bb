"""The fast decoder gives exactly what pymavlink's parser gives, and refuses what it cannot check."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from dispatch.codec import decode_datagram, encode_unsigned, signed_frame, split_frames, unsigned_frame

u8, u16 = st.integers(0, 255), st.integers(0, 65535)
i32 = st.integers(-2**31, 2**31 - 1)
f = st.floats(-1e6, 1e6, allow_nan=False, width=32)

messages = st.one_of(
    st.builds(mavlink2.MAVLink_mission_item_int_message, u8, u8, u16, u8, u16, st.integers(0, 1),
              st.integers(0, 1), f, f, f, f, i32, i32, f, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_mission_request_message, u8, u8, u16, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_mission_request_int_message, u8, u8, u16, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_mission_ack_message, u8, u8, u8, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_mission_count_message, u8, u8, u16, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_heartbeat_message, u8, u8, u8, st.integers(0, 2**32 - 1), u8, u8),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(messages, min_size=1, max_size=3), st.integers(1, 254), st.integers(0, 255))
def test_same_as_pymavlink(msgs, sysid, compid):
    packer = mavlink2.MAVLink(None, sysid, compid)
    data = b"".join(m.pack(packer) for m in msgs)
    fast = decode_datagram(data)
    ref = mavlink2.MAVLink(None, 0, 0).parse_buffer(data)
    assert fast is not None and len(fast) == len(ref) == len(msgs)
    for a, b in zip(fast, ref):
        assert a.get_type() == b.get_type()
        assert a.to_dict() == b.to_dict()
        assert (a.get_srcSystem(), a.get_srcComponent(), a.get_seq()) == (b.get_srcSystem(), b.get_srcComponent(),
                                                                          b.get_seq())
        assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())


def test_refuses_what_it_cannot_check():
    packer = mavlink2.MAVLink(None, 1, 1)
    good = mavlink2.MAVLink_mission_request_message(255, 190, 3, 0).pack(packer)
    assert decode_datagram(good) is not None
    corrupt = bytearray(good)
    corrupt[11] ^= 0x40
    assert decode_datagram(bytes(corrupt)) is None  # bad CRC: left to pymavlink (BAD_DATA)
    assert decode_datagram(good[:-3]) is None  # cut short
    other = mavlink2.MAVLink_statustext_message(6, b"hello").pack(packer)
    assert decode_datagram(other) is None  # not a hot message type
    signer = mavlink2.MAVLink(None, 1, 1)
    signer.signing.secret_key = bytes(32)
    signer.signing.sign_outgoing = True
    signer.signing.timestamp = 1
    assert decode_datagram(mavlink2.MAVLink_mission_request_message(255, 190, 3, 0).pack(signer)) is None
    v1 = mavlink2.MAVLink_mission_request_message(255, 190, 3, 0).pack(packer, force_mavlink1=True)
    assert decode_datagram(v1) is None


sent = st.one_of(
    messages,
    st.builds(mavlink2.MAVLink_command_long_message, u8, u8, u16, u8, f, f, f, f, f, f, f),
    st.builds(mavlink2.MAVLink_mission_clear_all_message, u8, u8, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_mission_request_list_message, u8, u8, st.integers(0, 2)),
    st.builds(mavlink2.MAVLink_mission_set_current_message, u8, u8, u16),
)


@settings(max_examples=300, deadline=None)
@given(sent, st.integers(0, 255), st.integers(1, 255), st.integers(0, 255))
def test_encoder_matches_pymavlink_byte_for_byte(msg, seq, sysid, compid):
    packer = mavlink2.MAVLink(None, sysid, compid)
    packer.seq = seq
    assert encode_unsigned(msg, seq, sysid, compid) == msg.pack(packer)


@settings(max_examples=200, deadline=None)
@given(sent, st.integers(1, 255), st.integers(0, 255), st.integers(0, 255), st.integers(1, 2**40),
       st.binary(min_size=32, max_size=32))
def test_signing_a_frame_is_what_pymavlink_signs(msg, sysid, compid, link_id, stamp, key):
    """Signing bytes packed elsewhere gives pymavlink's own signed frame, and unsigning gives the original."""
    plain = mavlink2.MAVLink(None, sysid, compid)
    frame = bytes(msg.pack(plain))
    signer = mavlink2.MAVLink(None, sysid, compid)
    signer.signing.secret_key, signer.signing.sign_outgoing = key, True
    signer.signing.link_id, signer.signing.timestamp = link_id, stamp
    reference = bytes(msg.pack(signer))
    assert signed_frame(frame, key, link_id, stamp) == reference
    assert unsigned_frame(reference) == frame
    checker = mavlink2.MAVLink(None, 0, 0)
    checker.signing.secret_key = key
    (got,) = checker.parse_buffer(signed_frame(frame, key, link_id, stamp))
    assert got.get_type() == msg.get_type() and got._signed
    assert split_frames(frame + reference + frame) == [frame, reference, frame]
    assert split_frames(frame[:-1]) is None and split_frames(b"\xfe" + frame[1:]) is None

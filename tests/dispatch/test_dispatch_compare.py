"""Read-back comparison: what real vehicles change is tolerated, anything else is caught."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dispatch.compare import mission_difference
from missionplan.mission import Autopilot, Mission, MissionItem, wire_items


def f32(v):
    return struct.unpack("<f", struct.pack("<f", v))[0]


items_st = st.lists(st.builds(
    MissionItem,
    command=st.just(16),
    frame=st.sampled_from([3, 6, 10, 11]),
    param1=st.floats(0, 600, allow_nan=False),
    x=st.floats(-80, 80, allow_nan=False),
    y=st.floats(-179, 179, allow_nan=False),
    z=st.floats(-300, 0, allow_nan=False),
), min_size=1, max_size=40)


def as_ardupilot_stores(w):
    """ArduSub SITL's observed read-back (reference §7), written independently of dispatch.compare: the
    item arrives as float32; the hold time is kept in a uint16, the altitude in int32 centimetres
    computed in float32 and sent back /100."""
    frame = {5: 0, 6: 3, 11: 10}.get(w.frame, w.frame)
    cm = math.trunc(float(np.float32(w.z) * np.float32(100.0)))
    return replace(w, frame=frame, param1=float(math.trunc(f32(w.param1))), param2=0.0, param3=0.0, param4=0.0,
                   z=float(np.float32(cm) / np.float32(100.0)), autocontinue=1, current=0)


@settings(max_examples=60, deadline=None)
@given(items_st, st.data())
def test_ardupilot_readback_matches_and_any_corruption_is_caught(items, data):
    mission = Mission(items=tuple(items), home=(10.0, 20.0, 0.0), autopilot=Autopilot.ARDUPILOT)
    sent = wire_items(mission)
    back = [as_ardupilot_stores(w) for w in sent]
    back[0] = replace(back[0], x=123, y=456, z=17.5, frame=0)  # the vehicle's own home
    assert mission_difference(sent, back, autopilot=Autopilot.ARDUPILOT) is None

    k = data.draw(st.integers(1, len(sent) - 1)) if len(sent) > 1 else None
    if k is None:
        return
    field = data.draw(st.sampled_from(["x", "y", "command", "z", "drop", "param1"]))
    bad = list(back)
    if field == "drop":
        bad.pop()
    elif field == "x":
        bad[k] = replace(bad[k], x=bad[k].x + 1)
    elif field == "y":
        bad[k] = replace(bad[k], y=bad[k].y - 7)
    elif field == "command":
        bad[k] = replace(bad[k], command=17)
    elif field == "z":
        bad[k] = replace(bad[k], z=bad[k].z - 0.5)
    else:
        bad[k] = replace(bad[k], param1=bad[k].param1 + 2)
    assert mission_difference(sent, bad, autopilot=Autopilot.ARDUPILOT) is not None


@settings(max_examples=40, deadline=None)
@given(items_st)
def test_px4_readback_is_strict(items):
    mission = Mission(items=tuple(items), autopilot=Autopilot.PX4)
    sent = wire_items(mission)
    back = [replace(w, param1=f32(w.param1), z=f32(w.z)) for w in sent]  # float32 on the wire
    assert mission_difference(sent, back, autopilot=Autopilot.PX4) is None
    # what ArduPilot may do is a real difference on PX4
    cut = [replace(w, z=f32(math.trunc(w.z * 100) / 100) - 0.02) for w in back]
    assert mission_difference(sent, cut, autopilot=Autopilot.PX4) is not None


def test_old_items_after_a_failed_upload_are_a_mismatch():
    """§7: a failed ArduPilot upload keeps the new count but old items past the failure."""
    old = Mission(items=tuple(MissionItem(16, 3, x=1.0 + i, y=2.0, z=-5) for i in range(6)), home=(0, 0, 0))
    new = Mission(items=tuple(MissionItem(16, 3, x=1.5 + i, y=2.0, z=-5) for i in range(6)), home=(0, 0, 0))
    sent = wire_items(new)
    mixed = wire_items(new)[:3] + wire_items(old)[3:]
    diff = mission_difference(sent, mixed, autopilot=Autopilot.ARDUPILOT)
    assert diff is not None and "item 3" in diff


def _one(command, frame, *, params=(0.0, 0.0, 0.0, 0.0), x=20.0, y=115.0, z=-10.0, autopilot=Autopilot.ARDUPILOT):
    item = MissionItem(command=command, frame=frame, param1=params[0], param2=params[1], param3=params[2],
                       param4=params[3], x=x, y=y, z=z)
    return wire_items(Mission(items=(item,), home=(20.0, 115.0, 0.0), autopilot=autopilot))


def test_a_hold_time_read_back_as_0_or_1_is_not_60():
    """Issue 13 item 2: the old comparison took 0 ("not stored") or 1 (a "flag") for any parameter."""
    sent = _one(16, 3, params=(60.0, 0.0, 0.0, 0.0))
    for lie in (0.0, 1.0, 59.0, 61.0):
        back = [replace(w, frame={6: 3}.get(w.frame, w.frame), autocontinue=1) for w in sent]
        back[1] = replace(back[1], param1=lie)
        diff = mission_difference(sent, back, autopilot=Autopilot.ARDUPILOT)
        assert diff is not None and "param1: sent 60" in diff and "keeps 60" in diff, (lie, diff)
    honest = [replace(w, autocontinue=1) for w in sent]
    assert mission_difference(sent, honest, autopilot=Autopilot.ARDUPILOT) is None


def test_a_speed_read_back_as_1_is_not_2_06():
    sent = _one(178, 2, params=(1.0, 2.06, -1.0, 0.0), x=0.0, y=0.0, z=0.0)
    back = list(sent)
    back[1] = replace(sent[1], frame=0, param2=1.0)  # ArduPilot: no location -> frame 0
    diff = mission_difference(sent, back, autopilot=Autopilot.ARDUPILOT)
    assert diff is not None and "param2: sent 2.06, vehicle has 1" in diff
    back[1] = replace(sent[1], frame=0, param2=f32(2.06))
    assert mission_difference(sent, back, autopilot=Autopilot.ARDUPILOT) is None
    # the speed type is kept in a uint8 (1.7 -> 1), the unused param4 comes back 0 and nothing else
    sent = _one(178, 2, params=(1.7, 2.06, -1.0, 5.0), x=0.0, y=0.0, z=0.0)
    back[1] = replace(sent[1], frame=0, param1=1.0, param2=f32(2.06), param4=0.0)
    assert mission_difference(sent, back, autopilot=Autopilot.ARDUPILOT) is None
    back[1] = replace(back[1], param4=5.0)
    assert mission_difference(sent, back, autopilot=Autopilot.ARDUPILOT) is not None


def test_ardupilot_returns_unused_params_as_0_and_altitude_in_whole_centimetres():
    sent = _one(16, 6, params=(12.7, 3.0, 4.0, float("nan")), z=-5.123)
    stored = replace(sent[1], frame=3, param1=12.0, param2=0.0, param3=0.0, param4=0.0, z=f32(-5.12))
    assert mission_difference(sent, [sent[0], stored], autopilot=Autopilot.ARDUPILOT) is None
    for bad in (replace(stored, param2=3.0), replace(stored, z=f32(-5.13)), replace(stored, z=f32(-5.123)),
                replace(stored, frame=0), replace(stored, param1=13.0)):
        assert mission_difference(sent, [sent[0], bad], autopilot=Autopilot.ARDUPILOT) is not None, bad


def test_px4_keeps_only_its_fields_and_wraps_the_yaw():
    sent = _one(16, 3, params=(5.0, 2.5, 7.0, -90.0), autopilot=Autopilot.PX4)
    stored = replace(sent[0], frame=6, param3=0.0, param4=270.0)
    assert mission_difference(sent, [stored], autopilot=Autopilot.PX4) is None
    for bad in (replace(stored, param3=7.0), replace(stored, param4=-90.5), replace(stored, param1=0.0),
                replace(stored, param2=0.0)):
        assert mission_difference(sent, [bad], autopilot=Autopilot.PX4) is not None, bad

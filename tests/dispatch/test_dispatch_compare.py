"""Read-back comparison: what real vehicles change is tolerated, anything else is caught."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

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
    """ArduSub SITL's observed read-back (reference §7), written independently of dispatch.compare."""
    frame = {5: 0, 6: 3, 11: 10}.get(w.frame, w.frame)
    return replace(w, frame=frame, param1=float(int(w.param1)), param2=0.0, param3=0.0, param4=0.0,
                   z=f32(math.trunc(w.z * 100) / 100), autocontinue=1, current=0)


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

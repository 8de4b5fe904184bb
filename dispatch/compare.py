"""Does what a vehicle holds equal what was uploaded, within what the wire and the firmware keep?

Normalised (../shared/reference/mavlink-missions.md §7, observed on ArduSub SITL):
- frames 5/6/11 (the _INT variants) come back as 0/3/10, on every firmware;
- ArduPilot replaces seq 0 with its own home, keeps params in small integer
  fields (truncated, 0 when not stored, +1/-1 for a direction), keeps altitude in whole
  centimetres, reports autocontinue as 1 and items sent in MAV_FRAME_MISSION
  (no position) in frame 0;
- PX4 returns params it does not store as 0 and the yaw (param4) wrapped to
  [0, 360);
- params and z travel as float32; x/y as int32 (degE7, exact).
Anything else (a different count, command, position, or a parameter a vehicle
does store) is a mismatch: that is how an interrupted or mixed-up upload shows.
"""

from __future__ import annotations

import math
import struct

from missionplan.mission import Autopilot, MissionType, WireItem

FRAME_FAMILY = {5: 0, 6: 3, 11: 10}
ARDUPILOT_Z_TOLERANCE_M = 0.0101  # whole centimetres, plus float32 slack


def f32(value: float) -> float:
    if not math.isfinite(value):
        return value
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _same_float(sent: float, got: float) -> bool:
    if math.isnan(sent) or math.isnan(got):
        return math.isnan(sent) and math.isnan(got)
    return f32(sent) == f32(got) or abs(sent - got) <= 1e-6 * max(1.0, abs(sent))


def _same_angle(sent: float, got: float) -> bool:
    if not (math.isfinite(sent) and math.isfinite(got)):
        return False
    d = (sent - got) % 360.0
    return min(d, 360.0 - d) <= 1e-3


def _ardupilot_param(index: int, sent: float, got: float) -> bool:
    """ArduPilot keeps each command's params in small integer fields, or not at all (AP_Mission's
    Mission_Command): a param may come back truncated, as 0, or as a direction (+1/-1) or flag (0/1)."""
    if _same_float(sent, got):
        return True
    if got == 0.0:
        return True  # not stored for this command (also: ArduPilot stores no NaN)
    if not math.isfinite(sent):
        return False
    if got == float(math.trunc(sent)):
        return True
    return got == (1.0 if sent >= 0 else -1.0) or got == (1.0 if sent > 0 else 0.0)


def _px4_param(index: int, sent: float, got: float) -> bool:
    """PX4 keeps a mission_item_s: unused params come back 0, yaw (param4) wrapped to [0, 360)."""
    if _same_float(sent, got) or got == 0.0:
        return True
    return index == 4 and _same_angle(sent, got)


def item_difference(sent: WireItem, got: WireItem, *, ardupilot: bool, px4: bool = False) -> str | None:
    """None when ``got`` is ``sent`` as the vehicle would store it, else what differs."""
    sent_frame, got_frame = FRAME_FAMILY.get(sent.frame, sent.frame), FRAME_FAMILY.get(got.frame, got.frame)
    if ardupilot and sent_frame == 2 and got_frame == 0:
        pass  # ArduPilot reports items without a position (MAV_FRAME_MISSION) in frame 0
    elif sent_frame != got_frame:
        return f"frame: sent {sent.frame}, vehicle has {got.frame}"
    if sent.command != got.command:
        return f"command: sent {sent.command}, vehicle has {got.command}"
    if sent.x != got.x or sent.y != got.y:
        return f"position: sent ({sent.x}, {sent.y}), vehicle has ({got.x}, {got.y}) degE7"
    if ardupilot:
        if not (abs(sent.z - got.z) <= ARDUPILOT_Z_TOLERANCE_M or (math.isnan(sent.z) and got.z == 0.0)):
            return f"z: sent {sent.z:g}, vehicle has {got.z:g}"
    elif not _same_float(sent.z, got.z):
        return f"z: sent {sent.z:g}, vehicle has {got.z:g}"
    for i, (a, b) in enumerate(((sent.param1, got.param1), (sent.param2, got.param2),
                                (sent.param3, got.param3), (sent.param4, got.param4)), start=1):
        ok = _ardupilot_param(i, a, b) if ardupilot else _px4_param(i, a, b) if px4 else _same_float(a, b)
        if not ok:
            return f"param{i}: sent {a:g}, vehicle has {b:g}"
    if not ardupilot and bool(sent.autocontinue) != bool(got.autocontinue):
        return f"autocontinue: sent {sent.autocontinue}, vehicle has {got.autocontinue}"
    return None


def mission_difference(sent: list[WireItem], got: list[WireItem], *, autopilot: int,
                       mission_type: int = MissionType.MISSION) -> str | None:
    """None when the vehicle holds ``sent``; else the first difference, in words."""
    if len(sent) != len(got):
        return f"vehicle holds {len(got)} items, the plan has {len(sent)}"
    ardupilot = int(autopilot) == Autopilot.ARDUPILOT
    px4 = int(autopilot) == Autopilot.PX4
    for s, g in zip(sent, got):
        if g.seq != s.seq:
            return f"item {s.seq}: vehicle returned seq {g.seq}"
        if ardupilot and int(mission_type) == MissionType.MISSION and s.seq == 0:
            continue  # ArduPilot's home: the vehicle writes its own
        diff = item_difference(s, g, ardupilot=ardupilot, px4=px4)
        if diff is not None:
            return f"item {s.seq} differs ({diff})"
    return None

"""Does what a vehicle holds equal what was uploaded, exactly as its firmware keeps it?

Every field of every item is compared with the value the firmware gives back
for what was sent, computed here from how it stores each command, and with
nothing looser.  The rules (ArduPilot AP_Mission ``mavlink_int_to_mission_cmd``
/ ``mission_cmd_to_mavlink_int``, MissionItemProtocol_Fence and _Rally; PX4
``parse_mavlink_mission_item`` / ``format_mavlink_mission_item``; what a real
ArduSub SITL returned):

- every value travels as float32 (params, z) or int32 (x, y);
- ArduPilot keeps each command's params in typed fields or not at all: a
  param it does not keep comes back 0, a param kept in an integer field comes
  back cut to that integer (NAV_WAYPOINT's hold time to whole seconds, 60
  stays 60 and 0.5 becomes 0), a direction comes back as -1/+1; the altitude
  comes back cut to whole centimetres (computed in float32, as the firmware
  does); a command with a location comes back in frame 0, 3 or 10 (the
  ``_INT`` frames 5, 6, 11 and MAV_FRAME_MISSION fold into them); a command
  without one comes back in frame 0 with x, y and z 0; autocontinue comes back
  1; seq 0 is the vehicle's own home;
- PX4 keeps a ``mission_item_s``: for items with a position only the params of
  its command's fields (the rest 0), the yaw (param4) as radians wrapped to
  [0, 2 pi) in float32; items in MAV_FRAME_MISSION keep all params.

Where two firmware versions store a command differently (ArduPilot's
LOITER_TURNS radius above 255 m, PX4's rally frame), both answers are
accepted; where C leaves a conversion undefined (a value outside an integer
field's range) both machine behaviours (saturate, wrap) are.  Anything else (a
count, a command, a position, a parameter off by one) is a mismatch: that is
how an interrupted, mixed-up or lying vehicle shows.
"""

from __future__ import annotations

import math

import numpy as np

from missionplan.mission import Autopilot, MissionType, WireItem

FRAME_FAMILY = {5: 0, 6: 3, 11: 10}
F_GLOBAL, F_MISSION, F_REL = 0, 2, 3
FLT_EPSILON = float(np.finfo(np.float32).eps)
PX4_YAW_TOLERANCE_DEG = 2e-4  # a few float32 steps at 360 degrees: the wrap's own rounding


def f32(value: float) -> float:
    """``value`` as a float32 holds it (what goes over the wire)."""
    with np.errstate(over="ignore"):
        return float(np.float32(value))


def _int_field(value: float, lo: int, hi: int) -> tuple[float, ...]:
    """A C cast of a float to an integer field: truncated toward zero.  Outside the field's range C
    leaves it undefined: the machines saturate or wrap, and either is what the vehicle holds."""
    if not math.isfinite(value):
        return (0.0,)
    t = math.trunc(value)
    if lo <= t <= hi:
        return (float(t),)
    span = hi - lo + 1
    return (float(max(lo, min(hi, t))), float((t - lo) % span + lo))


def _u8(v):
    return _int_field(v, 0, 255)


def _u16(v):
    return _int_field(v, 0, 65535)


def _i8(v):
    return _int_field(v, -128, 127)


def _i16(v):
    return _int_field(v, -32768, 32767)


def _float(v):
    return (v,)


def _magnitude_u16_signed(v):
    """Loiter radius: |v| in a uint16, the sign kept as a counter-clockwise flag."""
    if not math.isfinite(v):
        return (0.0,)
    return tuple(-m if v < 0 else m for m in _u16(abs(v)))


def _direction(v):
    return (-1.0 if v < 0 else 1.0,)


def _positive_flag(v):
    return (1.0 if v > 0 else 0.0,)


def _land_yaw_direction(v):
    """NAV_LAND param4: the yaw direction, -1 when is_negative() (below -FLT_EPSILON), else 1."""
    return (-1.0 if (math.isfinite(v) and v <= -FLT_EPSILON) else 1.0,)


def _loiter_turns(v):
    return _u8(min(255.0, v)) if math.isfinite(v) else (0.0,)


def _loiter_turns_radius(v):
    """LOITER_TURNS radius: a byte; above 255 m newer firmware keeps it /10 (and x10 on download),
    older firmware keeps the low byte of the uint16."""
    if not math.isfinite(v):
        return (0.0,)
    mag = abs(v)
    if mag <= 255:
        options = _u8(mag)
    else:
        options = (float(math.trunc(min(255.0, f32(mag * 0.1)))) * 10, float(math.trunc(mag) & 0xFF))
    return tuple(-m if v < 0 else m for m in options)


_ZERO = None  # a param the firmware does not keep: it comes back 0

# ArduPilot (non-Plane builds: ArduSub, Rover, Copter): how each command's params are kept, and whether it
# carries a location.  Commands AP_Mission does not know are refused at upload (UNSUPPORTED).
_AP_COMMANDS = {
    16: ((_u16, _ZERO, _ZERO, _ZERO), True),  # NAV_WAYPOINT: hold time in p1 (uint16)
    17: ((_ZERO, _ZERO, _magnitude_u16_signed, _ZERO), True),  # NAV_LOITER_UNLIM
    18: ((_loiter_turns, _ZERO, _loiter_turns_radius, _positive_flag), True),  # NAV_LOITER_TURNS
    19: ((_u16, _ZERO, _direction, _positive_flag), True),  # NAV_LOITER_TIME
    20: ((_ZERO, _ZERO, _ZERO, _ZERO), False),  # NAV_RETURN_TO_LAUNCH
    21: ((_u16, _ZERO, _ZERO, _land_yaw_direction), True),  # NAV_LAND (ArduSub: surface)
    22: ((_u16, _ZERO, _ZERO, _ZERO), True),  # NAV_TAKEOFF
    30: ((_u16, _ZERO, _ZERO, _ZERO), True),  # NAV_CONTINUE_AND_CHANGE_ALT
    31: ((_ZERO, _magnitude_u16_signed, _ZERO, _positive_flag), True),  # NAV_LOITER_TO_ALT
    82: ((_u16, _ZERO, _ZERO, _ZERO), True),  # NAV_SPLINE_WAYPOINT
    92: ((_u16, _ZERO, _ZERO, _ZERO), True),  # NAV_GUIDED_ENABLE
    93: ((_float, _i8, _i8, _i8), False),  # NAV_DELAY
    112: ((_float, _ZERO, _ZERO, _ZERO), False),  # CONDITION_DELAY
    114: ((_float, _ZERO, _ZERO, _ZERO), False),  # CONDITION_DISTANCE
    115: ((_float, _float, _i8, _u8), False),  # CONDITION_YAW
    177: ((_u16, _i16, _ZERO, _ZERO), False),  # DO_JUMP: target, repeat count
    178: ((_u8, _float, _float, _ZERO), False),  # DO_CHANGE_SPEED: speed type, speed, throttle
    179: ((_u16, _ZERO, _ZERO, _ZERO), True),  # DO_SET_HOME
    181: ((_u8, _u8, _ZERO, _ZERO), False),  # DO_SET_RELAY
    182: ((_u8, _i16, _float, _ZERO), False),  # DO_REPEAT_RELAY
    183: ((_u8, _u16, _ZERO, _ZERO), False),  # DO_SET_SERVO
    184: ((_u8, _u16, _i16, _float), False),  # DO_REPEAT_SERVO
    189: ((_ZERO, _ZERO, _ZERO, _ZERO), True),  # DO_LAND_START
    191: ((_ZERO, _ZERO, _ZERO, _ZERO), True),  # DO_GO_AROUND
    201: ((_u16, _ZERO, _ZERO, _ZERO), True),  # DO_SET_ROI
    205: ((_float, _float, _float, _ZERO), False),  # DO_MOUNT_CONTROL
    207: ((_u16, _ZERO, _ZERO, _ZERO), False),  # DO_FENCE_ENABLE
    211: ((_u8, _u8, _ZERO, _ZERO), False),  # DO_GRIPPER
    222: ((_u16, _float, _float, _float), False),  # DO_GUIDED_LIMITS
    42600: ((_u8, _u8, _float, _float), False),  # DO_WINCH
}
_AP_FENCE_PARAM1 = {5001: _u8, 5002: _u8, 5003: _float, 5004: _float, 5000: _ZERO}


def _yaw(v):
    return ("yaw",)  # marker: compared by _px4_yaw_matches


def _vertex_count(v):
    return _u16(f32(f32(v) + 0.5)) if math.isfinite(v) else (0.0,)


# PX4, items with a position: the params of each command's mission_item_s fields.
_PX4_GLOBAL = {
    16: (_float, _float, _ZERO, _yaw),  # time_inside, acceptance_radius, -, yaw
    17: (_ZERO, _ZERO, _float, _yaw),  # loiter_radius, yaw
    19: (_float, _positive_flag, _float, _positive_flag),  # time_inside, force_heading, radius, exit xtrack
    21: (_ZERO, _u16, _ZERO, _yaw),  # land_precision, yaw
    22: (_ZERO, _ZERO, _ZERO, _yaw),
    31: (_positive_flag, _float, _ZERO, _positive_flag),  # force_heading, radius, exit xtrack
    84: (_ZERO, _ZERO, _ZERO, _yaw),
    85: (_ZERO, _ZERO, _ZERO, _yaw),
    5000: (_ZERO, _ZERO, _ZERO, _ZERO),
    5001: (_vertex_count, _ZERO, _ZERO, _ZERO),
    5002: (_vertex_count, _ZERO, _ZERO, _ZERO),
    5003: (_float, _ZERO, _ZERO, _ZERO),
    5004: (_float, _ZERO, _ZERO, _ZERO),
    5100: (_ZERO, _ZERO, _ZERO, _ZERO),
}
_PX4_DO_JUMP = (_i16, _u16, _float, _float)  # do_jump_mission_index, do_jump_repeat_count


def _px4_yaw_matches(sent: float, got: float) -> bool:
    """PX4 keeps wrap_2pi(radians(param4)) in a float32 and sends degrees() of it back."""
    if math.isnan(sent) or math.isnan(got):
        return math.isnan(sent) and math.isnan(got)
    if not math.isfinite(sent):
        return False
    rad = f32(f32(sent) * f32(math.pi / 180.0))
    two_pi = f32(2.0 * math.pi)
    wrapped = math.fmod(rad, two_pi)
    if wrapped < 0:
        wrapped += two_pi
    expected = f32(f32(wrapped) * f32(180.0 / math.pi))
    d = abs(expected - got)
    return d <= PX4_YAW_TOLERANCE_DEG or abs(d - 360.0) <= PX4_YAW_TOLERANCE_DEG


def _ap_altitude_cm(z: float) -> list[float]:
    """ArduPilot: int32 centimetres = float32(z) * 100 in float32, truncated; sent back /100 (or *0.01)."""
    with np.errstate(over="ignore", invalid="ignore"):
        cm_f = np.float32(z) * np.float32(100.0)
    if not np.isfinite(cm_f):
        return []
    cm = math.trunc(float(cm_f))
    return [f32(np.float32(cm) / np.float32(100.0)), f32(np.float32(cm) * np.float32(0.01))]


def _same(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return f32(a) == f32(b)


def _params_difference(sent: WireItem, got: WireItem, kinds) -> str | None:
    sent_p = (sent.param1, sent.param2, sent.param3, sent.param4)
    got_p = (got.param1, got.param2, got.param3, got.param4)
    for i, (kind, a, b) in enumerate(zip(kinds, sent_p, got_p), start=1):
        if kind is _yaw:
            if not _px4_yaw_matches(a, b):
                return f"param{i}: sent {a:g}, vehicle has {b:g} (PX4 keeps the yaw wrapped to [0, 360))"
            continue
        expected = (0.0,) if kind is _ZERO else kind(f32(a))
        if not any(_same(e, b) for e in expected):
            shown = " or ".join(f"{e:g}" for e in expected)
            return f"param{i}: sent {a:g}, vehicle has {b:g} (the firmware keeps {shown})"
    return None


def _position_difference(sent: WireItem, got: WireItem) -> str | None:
    if sent.x != got.x or sent.y != got.y:
        return f"position: sent ({sent.x}, {sent.y}), vehicle has ({got.x}, {got.y}) degE7"
    return None


def _frame_difference(expected: tuple[int, ...], sent: WireItem, got: WireItem) -> str | None:
    if FRAME_FAMILY.get(got.frame, got.frame) not in expected:
        return f"frame: sent {sent.frame}, vehicle has {got.frame}"
    return None


def _ardupilot_difference(sent: WireItem, got: WireItem, mission_type: int) -> str | None:
    if mission_type == MissionType.FENCE:
        checks = [_frame_difference((F_GLOBAL,), sent, got), _position_difference(sent, got)]
        if got.z != 0.0:
            checks.append(f"z: sent {sent.z:g}, vehicle has {got.z:g} (the firmware keeps 0 for a fence point)")
        kinds = (_AP_FENCE_PARAM1.get(sent.command, _float), _ZERO, _ZERO, _ZERO)
        checks.append(_params_difference(sent, got, kinds))
        return next((c for c in checks if c), None)
    if mission_type == MissionType.RALLY:
        checks = [_frame_difference((F_REL,), sent, got), _position_difference(sent, got)]
        if not any(_same(e, got.z) for e in _i16(f32(sent.z))):
            checks.append(f"z: sent {sent.z:g}, vehicle has {got.z:g} (the firmware keeps whole metres)")
        checks.append(_params_difference(sent, got, (_ZERO,) * 4))
        return next((c for c in checks if c), None)
    rule = _AP_COMMANDS.get(sent.command)
    if rule is None:  # ArduPilot refuses commands it does not know, so nothing here can match
        return f"command {sent.command} is not one ArduPilot keeps"
    kinds, has_location = rule
    if has_location:
        frame = FRAME_FAMILY.get(sent.frame, sent.frame)
        checks = [_frame_difference((F_GLOBAL if frame == F_MISSION else frame,), sent, got),
                  _position_difference(sent, got)]
        if not any(e == f32(got.z) for e in _ap_altitude_cm(sent.z)):
            checks.append(f"z: sent {sent.z:g}, vehicle has {got.z:g} (the firmware keeps whole centimetres)")
    else:
        checks = [_frame_difference((F_GLOBAL,), sent, got)]
        if got.x or got.y or got.z:
            checks.append(f"position: vehicle has ({got.x}, {got.y}, {got.z:g}) for a command without one, "
                          "where the firmware keeps 0")
    checks.append(_params_difference(sent, got, kinds))
    if got.autocontinue != 1:
        checks.append(f"autocontinue: vehicle has {got.autocontinue}, the firmware always returns 1")
    return next((c for c in checks if c), None)


def _px4_difference(sent: WireItem, got: WireItem, mission_type: int) -> str | None:
    frame = FRAME_FAMILY.get(sent.frame, sent.frame)
    if frame == F_MISSION and mission_type == MissionType.MISSION:
        kinds = _PX4_DO_JUMP if sent.command == 177 else (_float,) * 4
        expected_frames: tuple[int, ...] = (F_MISSION,)
    else:
        kinds = _PX4_GLOBAL.get(sent.command, (_float,) * 4)
        expected_frames = (frame,)
        if mission_type == MissionType.FENCE:
            expected_frames = (F_GLOBAL,)  # a fence point comes back without the relative flag
        elif mission_type == MissionType.RALLY:
            expected_frames = (frame, F_GLOBAL)  # versions differ on keeping the relative flag
    checks = [_frame_difference(expected_frames, sent, got), _position_difference(sent, got)]
    if not _same(sent.z, got.z):
        checks.append(f"z: sent {sent.z:g}, vehicle has {got.z:g}")
    checks.append(_params_difference(sent, got, kinds))
    if bool(sent.autocontinue) != bool(got.autocontinue) and mission_type == MissionType.MISSION:
        checks.append(f"autocontinue: sent {sent.autocontinue}, vehicle has {got.autocontinue}")
    return next((c for c in checks if c), None)


def _exact_difference(sent: WireItem, got: WireItem) -> str | None:
    checks = [_frame_difference((FRAME_FAMILY.get(sent.frame, sent.frame),), sent, got),
              _position_difference(sent, got),
              None if _same(sent.z, got.z) else f"z: sent {sent.z:g}, vehicle has {got.z:g}",
              _params_difference(sent, got, (_float,) * 4),
              None if bool(sent.autocontinue) == bool(got.autocontinue) else
              f"autocontinue: sent {sent.autocontinue}, vehicle has {got.autocontinue}"]
    return next((c for c in checks if c), None)


def item_difference(sent: WireItem, got: WireItem, *, autopilot: int,
                    mission_type: int = MissionType.MISSION) -> str | None:
    """None when ``got`` is ``sent`` as the vehicle's firmware keeps it, else what differs."""
    if sent.command != got.command:
        return f"command: sent {sent.command}, vehicle has {got.command}"
    if int(autopilot) == Autopilot.ARDUPILOT:
        return _ardupilot_difference(sent, got, int(mission_type))
    if int(autopilot) == Autopilot.PX4:
        return _px4_difference(sent, got, int(mission_type))
    return _exact_difference(sent, got)


def mission_difference(sent: list[WireItem], got: list[WireItem], *, autopilot: int,
                       mission_type: int = MissionType.MISSION) -> str | None:
    """None when the vehicle holds ``sent``; else the first difference, in words."""
    if len(sent) != len(got):
        return f"vehicle holds {len(got)} items, the plan has {len(sent)}"
    ardupilot = int(autopilot) == Autopilot.ARDUPILOT
    for s, g in zip(sent, got):
        if g.seq != s.seq:
            return f"item {s.seq}: vehicle returned seq {g.seq}"
        if ardupilot and int(mission_type) == MissionType.MISSION and s.seq == 0:
            continue  # ArduPilot's home: the vehicle writes its own
        diff = item_difference(s, g, autopilot=autopilot, mission_type=mission_type)
        if diff is not None:
            return f"item {s.seq} differs ({diff})"
    return None

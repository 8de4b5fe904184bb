"""How an ArduPilot or a PX4 vehicle checks and stores a mission item.

Each flavour turns a received MISSION_ITEM_INT (as a dict) into what it keeps,
in the form a MISSION_ITEM_INT download gives back, or refuses it with a
MAV_MISSION_RESULT.  The rules follow the vehicles' own code (ArduPilot
AP_Mission / MissionItemProtocol_*, PX4 mavlink_mission.cpp) and what a real
ArduSub SITL did (docs/firmware-notes.md §3, §6):

ArduPilot keeps a Mission_Command, so each command keeps only the params it has
room for (NAV_WAYPOINT: param1 cut to a whole second, params 2-4 lost), the
altitude in whole centimetres, frames 5/6/11 as 0/3/10 and autocontinue 1.
PX4 keeps a mission_item_s: global items come back with frame GLOBAL_INT or
GLOBAL_RELATIVE_ALT_INT, the yaw wrapped to [0, 360), and items with no position
only in MAV_FRAME_MISSION.

A flavour also says how the autopilot names itself: heartbeat modes, version, which modes mean AUTO.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np

MISSION, FENCE, RALLY, ALL_TYPES = 0, 1, 2, 255
MISSION_TYPE_NAMES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}

# MAV_MISSION_RESULT
ACCEPTED, ERROR, UNSUPPORTED_FRAME, UNSUPPORTED, NO_SPACE, INVALID = 0, 1, 2, 3, 4, 5
INVALID_PARAM1, INVALID_PARAM5_X, INVALID_PARAM6_Y, INVALID_PARAM7 = 6, 10, 11, 12
INVALID_SEQUENCE, DENIED, OPERATION_CANCELLED = 13, 14, 15
RESULT_NAMES = {
    0: "ACCEPTED", 1: "ERROR", 2: "UNSUPPORTED_FRAME", 3: "UNSUPPORTED", 4: "NO_SPACE", 5: "INVALID",
    6: "INVALID_PARAM1", 7: "INVALID_PARAM2", 8: "INVALID_PARAM3", 9: "INVALID_PARAM4",
    10: "INVALID_PARAM5_X", 11: "INVALID_PARAM6_Y", 12: "INVALID_PARAM7", 13: "INVALID_SEQUENCE",
    14: "DENIED", 15: "OPERATION_CANCELLED",
}

# MAV_FRAME
F_GLOBAL, F_LOCAL_NED, F_MISSION, F_REL, F_GLOBAL_INT, F_REL_INT, F_TERRAIN, F_TERRAIN_INT = 0, 1, 2, 3, 5, 6, 10, 11
GLOBAL_FRAMES = frozenset({F_GLOBAL, F_REL, F_GLOBAL_INT, F_REL_INT, F_TERRAIN, F_TERRAIN_INT})

FENCE_COMMANDS = frozenset({5000, 5001, 5002, 5003, 5004})
RALLY_COMMAND = 5100
DO_JUMP = 177

ITEM_KEYS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
             "x", "y", "z", "mission_type")

_F32 = np.float32


def f32(value: float) -> float:
    """The value as a float32 holds it (what goes over the wire)."""
    return float(_F32(value))


def _trunc(value: float, lo: int, hi: int) -> int:
    """A C cast of a float to a small integer type: truncate toward zero (NaN -> 0), then clamp."""
    if not math.isfinite(value):
        return 0
    return max(lo, min(hi, int(value)))


_KINDS = {
    "f": lambda v: f32(v),
    "u8": lambda v: float(_trunc(v, 0, 255)),
    "i8": lambda v: float(_trunc(v, -128, 127)),
    "u16": lambda v: float(_trunc(v, 0, 65535)),
    "i16": lambda v: float(_trunc(v, -32768, 32767)),
    "u32": lambda v: float(_trunc(v, 0, 2**32 - 1)),
    # loiter radius: magnitude in a uint16 plus a counter-clockwise flag for the sign
    "radius": lambda v: math.copysign(_trunc(abs(v), 0, 65535), v) if math.isfinite(v) else 0.0,
    "radius8": lambda v: math.copysign(_trunc(abs(v), 0, 255), v) if math.isfinite(v) else 0.0,
    "bool": lambda v: 1.0 if v > 0 else 0.0,
    "yaw": lambda v: _px4_yaw(v),
    "vcount": lambda v: float(_trunc(f32(v) + 0.5, 0, 65535)),
    # ArduPilot loiter details: direction kept as -1/+1, LOITER_TURNS in the two bytes of p1
    "ccw": lambda v: -1.0 if v < 0 else 1.0,
    "ccw_nan1": lambda v: -1.0 if (math.isfinite(v) and v < 0) else 1.0,
    "turns": lambda v: float(_trunc(v, 0, 255)),
    "turns_radius": lambda v: _ap_turns_radius(v),
}


def _ap_turns_radius(radius: float) -> float:
    """Radii up to 255 m in a byte; larger ones stored /10 with a flag and multiplied back."""
    if not math.isfinite(radius):
        return 0.0
    magnitude = abs(radius)
    stored = float(_trunc(magnitude, 0, 255)) if magnitude <= 255 else float(_trunc(magnitude * 0.1, 0, 255)) * 10
    return -stored if radius < 0 else stored


def _px4_yaw(deg: float) -> float:
    """PX4 stores yaw as wrap_2pi(radians(param4)) in float32 and sends degrees() back."""
    if not math.isfinite(deg):
        return float("nan") if math.isnan(deg) else 0.0
    rad = _F32(deg) * _F32(math.pi / 180.0)
    two_pi = _F32(2.0 * math.pi)
    rad = _F32(math.fmod(float(rad), float(two_pi)))
    if rad < 0:
        rad = _F32(rad + two_pi)
    return float(rad * _F32(180.0 / math.pi))


def _apply_kinds(item: dict, kinds: tuple) -> tuple[float, float, float, float]:
    out = []
    for i, kind in enumerate(kinds):
        raw = float(item[f"param{i + 1}"])
        out.append(0.0 if kind is None else _KINDS[kind](raw))
    return tuple(out)  # type: ignore[return-value]


def make_item(seq: int, frame: int, command: int, *, current: int = 0, autocontinue: int = 1,
              params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0), x: int = 0, y: int = 0,
              z: float = 0.0, mission_type: int = MISSION) -> dict:
    return {"seq": int(seq), "frame": int(frame), "command": int(command), "current": int(current),
            "autocontinue": int(autocontinue), "param1": params[0], "param2": params[1], "param3": params[2],
            "param4": params[3], "x": int(x), "y": int(y), "z": float(z), "mission_type": int(mission_type)}


def item_from_message(msg, *, legacy: bool, flavour: "Flavour") -> dict:
    """The MISSION_ITEM_INT view of a received MISSION_ITEM_INT or legacy float MISSION_ITEM."""
    frame = int(msg.frame)
    x, y = msg.x, msg.y
    if legacy:
        x, y = flavour.legacy_xy_to_int(frame, float(x), float(y))
    return {"seq": int(msg.seq), "frame": frame, "command": int(msg.command), "current": int(msg.current),
            "autocontinue": int(msg.autocontinue), "param1": float(msg.param1), "param2": float(msg.param2),
            "param3": float(msg.param3), "param4": float(msg.param4), "x": int(x), "y": int(y),
            "z": float(msg.z), "mission_type": int(getattr(msg, "mission_type", 0) or 0)}


def _check_position(item: dict) -> int:
    if abs(item["x"]) > 900_000_000:
        return INVALID_PARAM5_X
    if abs(item["y"]) > 1_800_000_000:
        return INVALID_PARAM6_Y
    z = item["z"]
    if not math.isfinite(z) or abs(z) >= 83_000.0:  # ArduPilot LOCATION_ALT_MAX_M
        return INVALID_PARAM7
    return ACCEPTED


@dataclass(frozen=True)
class Flavour:
    name: str
    autopilot: int  # MAV_AUTOPILOT in the heartbeat
    capacity: dict[int, int] = field(default_factory=dict)
    rerequest_s: float = 1.0
    upload_timeout_s: float = 8.0
    has_home: bool = False
    flight_sw_version: int = 0  # AUTOPILOT_VERSION
    checks_target_component: bool = False  # PX4's CHECK_SYSID_COMPID_MISSION; ArduPilot takes any (firmware-notes §6)
    # Arming and modes (with MockVehicle(arming_required=True)): ArduSub takes MISSION_START only when
    # armed, PX4 switches to its mission mode at once and sets off once armed.
    start_needs_arming: bool = False
    prearm_prefix: str = "PreArm: "  # how a refused arming is explained in STATUSTEXT
    failsafe_mode: int = 0  # the heartbeat's custom_mode once the vehicle is in failsafe
    # As the ArduSub SITL does it (with arming required): AUTO is refused until its navigation has a
    # position, this many simulated seconds after boot ("Mode change failed: AUTO requires
    # position"; about 45 s at sea level); MISSION_START is denied an item range and refused,
    # without a word, while disarmed; in AUTO while disarmed the mission runs through in place.
    position_after_s: float = 0.0
    start_denies_range: bool = False
    says_why_start_refused: bool = True
    runs_mission_disarmed: bool = False
    mission_mode_reported: bool = True  # MISSION_CURRENT.mission_mode (ArduSub sends 0)

    def custom_mode(self, *, armed: bool, auto: bool) -> int:
        """The heartbeat's custom_mode."""
        raise NotImplementedError

    def wants_auto(self, custom_mode: int, sub_mode: int) -> bool:
        """Whether DO_SET_MODE with these params asks for the mission (AUTO) mode."""
        raise NotImplementedError

    def legacy_xy_to_int(self, frame: int, x: float, y: float) -> tuple[int, int]:
        raise NotImplementedError

    def store(self, item: dict, mission_type: int) -> tuple[int, dict | None]:
        raise NotImplementedError


# ArduPilot: (param kinds as a download gives them back, carries a location) per command AP_Mission
# knows (mavlink_int_to_mission_cmd / mission_cmd_to_mavlink_int); any other command is UNSUPPORTED.
_AP_MISSION = {
    16: (("u16", None, None, None), True),  # NAV_WAYPOINT: p1 hold time, whole seconds; params 2-4 lost
    17: ((None, None, "radius", None), True),  # NAV_LOITER_UNLIM: radius as uint16 + ccw flag
    18: (("turns", None, "turns_radius", "bool"), True),  # NAV_LOITER_TURNS: turns, radius byte, xtrack
    19: (("u16", None, "ccw", "bool"), True),  # NAV_LOITER_TIME: time, direction only, xtrack
    20: ((None, None, None, None), False),  # NAV_RETURN_TO_LAUNCH
    21: (("u16", None, None, "ccw_nan1"), True),  # NAV_LAND (ArduSub: surface): abort alt, yaw direction
    22: (("u16", None, None, None), True),  # NAV_TAKEOFF: minimum pitch
    30: (("u16", None, None, None), True),  # NAV_CONTINUE_AND_CHANGE_ALT
    31: ((None, "radius", None, "bool"), True),  # NAV_LOITER_TO_ALT
    82: (("u16", None, None, None), True),  # NAV_SPLINE_WAYPOINT
    92: (("u16", None, None, None), True),  # NAV_GUIDED_ENABLE
    93: (("f", "i8", "i8", "i8"), False),  # NAV_DELAY
    112: (("f", None, None, None), False),  # CONDITION_DELAY
    114: (("f", None, None, None), False),  # CONDITION_DISTANCE
    115: (("f", "f", "i8", "u8"), False),  # CONDITION_YAW
    177: (("u16", "i16", None, None), False),  # DO_JUMP
    178: (("u8", "f", "f", None), False),  # DO_CHANGE_SPEED
    179: (("u16", None, None, None), True),  # DO_SET_HOME
    181: (("u8", "u8", None, None), False),  # DO_SET_RELAY
    182: (("u8", "i16", "f", None), False),  # DO_REPEAT_RELAY
    183: (("u8", "u16", None, None), False),  # DO_SET_SERVO
    184: (("u8", "u16", "i16", "f"), False),  # DO_REPEAT_SERVO
    189: ((None, None, None, None), True),  # DO_LAND_START
    191: ((None, None, None, None), True),  # DO_GO_AROUND
    193: (("u16", None, None, None), False),  # DO_PAUSE_CONTINUE
    195: ((None, None, None, None), True),  # DO_SET_ROI_LOCATION
    197: ((None, None, None, None), False),  # DO_SET_ROI_NONE
    201: (("u16", None, None, None), True),  # DO_SET_ROI
    205: (("f", "f", "f", None), False),  # DO_MOUNT_CONTROL: pitch, roll, yaw
    206: (("f", None, "u8", None), False),  # DO_SET_CAM_TRIGG_DIST: distance, trigger now
    207: (("u16", None, None, None), False),  # DO_FENCE_ENABLE
    211: (("u8", "u8", None, None), False),  # DO_GRIPPER
    222: (("u16", "f", "f", "f"), False),  # DO_GUIDED_LIMITS
    42600: (("u8", "u8", "f", "f"), False),  # DO_WINCH
}
_AP_NAN_ALLOWED = {16: (4,), 17: (4,), 21: (4,), 22: (4,), 84: (4,), 85: (3, 4)}
_AP_ALT_FRAME = {F_GLOBAL: F_GLOBAL, F_MISSION: F_GLOBAL, F_GLOBAL_INT: F_GLOBAL, F_REL: F_REL, F_REL_INT: F_REL,
                 F_TERRAIN: F_TERRAIN, F_TERRAIN_INT: F_TERRAIN}


def ap_fence_bytes(items: list[dict]) -> int:
    """Bytes an ArduPilot fence takes in storage: a 4-byte header, each polygon 2 bytes (type, count) and
    8 per vertex, each circle 13 (type, lat, lon, radius), a return point 9."""
    total, k = 4, 0
    while k < len(items):
        command = items[k]["command"]
        if command in (5001, 5002):
            count = max(1, int(items[k]["param1"]))
            total += 2 + 8 * count
            k += count
            continue
        total += 13 if command in (5003, 5004) else 9
        k += 1
    return total


def ap_alt_cm(z: float) -> float:
    """ArduPilot keeps altitude as int32 centimetres computed in float32: -5.123 -> -5.12."""
    cm = int(_F32(z) * _F32(100.0))
    return float(_F32(cm) * _F32(0.01))


# heartbeat custom_mode: ArduSub MANUAL 19 / AUTO 3; PX4 main mode in bits 16-23, sub mode in 24-31
_AP_AUTO, _AP_MANUAL = 3, 19
_PX4_MANUAL = 1 << 16
_PX4_AUTO_MISSION = (4 << 16) | (4 << 24)
_PX4_AUTO_LOITER = (4 << 16) | (3 << 24)


class ArduPilotFlavour(Flavour):
    def custom_mode(self, *, armed: bool, auto: bool) -> int:
        return _AP_AUTO if auto else _AP_MANUAL

    def wants_auto(self, custom_mode: int, sub_mode: int) -> bool:
        return custom_mode == _AP_AUTO

    def legacy_xy_to_int(self, frame: int, x: float, y: float) -> tuple[int, int]:
        # AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT scales x/y in float32 for every command it
        # keeps (those with other meanings in x/y are not in this mock's table), whatever the frame
        if not (math.isfinite(x) and math.isfinite(y)):
            return 2**31 - 1, 2**31 - 1  # refused later as out of range
        return int(_F32(x) * _F32(1e7)), int(_F32(y) * _F32(1e7))

    def store(self, item: dict, mission_type: int) -> tuple[int, dict | None]:
        command = item["command"]
        if mission_type == MISSION:
            # AP_Mission::sanity_check_params runs before anything else: NaN only where allowed, never inf
            nan_ok = _AP_NAN_ALLOWED.get(command, ())
            for i in range(1, 5):
                value = item[f"param{i}"]
                if math.isinf(value) or (math.isnan(value) and i not in nan_ok):
                    return INVALID_PARAM1 + i - 1, None
            rule = _AP_MISSION.get(command)
            if rule is None:
                return UNSUPPORTED, None
            kinds, has_location = rule
            params = _apply_kinds(item, kinds)
            if not has_location:
                return ACCEPTED, make_item(item["seq"], F_GLOBAL, command, params=params)
            if item["frame"] not in _AP_ALT_FRAME:
                return UNSUPPORTED_FRAME, None
            bad = _check_position(item)
            if bad != ACCEPTED:
                return bad, None
            return ACCEPTED, make_item(item["seq"], _AP_ALT_FRAME[item["frame"]], command, params=params,
                                       x=item["x"], y=item["y"], z=ap_alt_cm(item["z"]))
        if mission_type == FENCE:
            # AC_PolyFence keeps lat/lng and a vertex count or radius; downloads have frame 0 and z 0
            if command not in FENCE_COMMANDS:
                return UNSUPPORTED, None
            if item["frame"] not in GLOBAL_FRAMES:
                return UNSUPPORTED_FRAME, None
            bad = _check_position(item)
            if bad != ACCEPTED:
                return bad, None
            p1 = 0.0
            if command in (5001, 5002):
                if not 0 <= item["param1"] <= 255:  # the vertex count is kept in a byte
                    return INVALID_PARAM1, None
                p1 = _KINDS["u8"](item["param1"])
            elif command in (5003, 5004):
                p1 = f32(item["param1"])
            # AC_PolyFence keeps no autocontinue: downloads say 0 (observed)
            return ACCEPTED, make_item(item["seq"], F_GLOBAL, command, autocontinue=0, params=(p1, 0.0, 0.0, 0.0),
                                       x=item["x"], y=item["y"], z=0.0, mission_type=FENCE)
        if mission_type == RALLY:
            # RallyLocation: lat, lng and an int16 altitude in metres above home
            if command != RALLY_COMMAND:
                return UNSUPPORTED, None
            if item["frame"] not in (F_REL, F_REL_INT):
                return UNSUPPORTED_FRAME, None
            bad = _check_position(item)
            if bad != ACCEPTED:
                return bad, None
            if not -32768 <= item["z"] <= 32767:
                return INVALID_PARAM7, None
            alt_m = float(_trunc(item["z"], -32768, 32767))
            return ACCEPTED, make_item(item["seq"], F_REL, command, autocontinue=0, x=item["x"], y=item["y"],
                                       z=alt_m, mission_type=RALLY)
        return UNSUPPORTED, None


# PX4, items with a position (parse_mavlink_mission_item, global branch): param kinds on download.
_PX4_GLOBAL = {
    16: ("f", "f", None, "yaw"),  # time_inside, acceptance_radius, -, yaw
    17: (None, None, "f", "yaw"),
    19: ("f", "bool", "f", "bool"),
    21: (None, "f", None, "yaw"),
    22: (None, None, None, "yaw"),
    31: ("bool", "f", None, "bool"),
    84: (None, None, None, "yaw"),
    85: (None, None, None, "yaw"),
    195: (None, None, None, None),
    4501: (None, None, None, None),
    5000: (None, None, None, None),
    5001: ("vcount", None, None, None),
    5002: ("vcount", None, None, None),
    5003: ("f", None, None, None),
    5004: ("f", None, None, None),
    5100: (None, None, None, None),
}
_PX4_ROI = (80, 201)
# PX4, items in MAV_FRAME_MISSION: params kept as they came.
_PX4_NO_POSITION = frozenset({
    177, 42600, 211, 178, 179, 189, 2003, 203, 204, 205, 1000, 531, 1001, 2000, 2001, 2500, 2501, 200, 206, 260,
    214, 530, 3000, 93, 20, 400, 197, 112, 114, 187,
})


class PX4Flavour(Flavour):
    def custom_mode(self, *, armed: bool, auto: bool) -> int:
        return _PX4_AUTO_MISSION if auto else (_PX4_AUTO_LOITER if armed else _PX4_MANUAL)

    def wants_auto(self, custom_mode: int, sub_mode: int) -> bool:
        return custom_mode == 4 and sub_mode == 4

    def legacy_xy_to_int(self, frame: int, x: float, y: float) -> tuple[int, int]:
        # float mode: lat = (double)x, sent back as round(lat * 1e7)
        if frame == F_MISSION:
            return int(round(x)), int(round(y))
        return int(round(float(_F32(x)) * 1e7)), int(round(float(_F32(y)) * 1e7))

    def store(self, item: dict, mission_type: int, *, int_mode: bool = True) -> tuple[int, dict | None]:
        frame, command = item["frame"], item["command"]
        global_frames = {F_GLOBAL, F_REL} | ({F_GLOBAL_INT, F_REL_INT} if int_mode else set())
        if frame in global_frames:
            if command in _PX4_ROI:
                roi_mode = _trunc(item["param1"], -(2**31), 2**31)
                if roi_mode not in (0, 3):  # MAV_ROI_NONE, MAV_ROI_LOCATION
                    return INVALID_PARAM1, None
                kinds: tuple = (None, None, None, None)
            else:
                kinds = _PX4_GLOBAL.get(command)  # type: ignore[assignment]
                if kinds is None:
                    return UNSUPPORTED, None
            # PX4 itself does not range-check positions here; the mock does, like ArduPilot
            bad = _check_position(item)
            if bad != ACCEPTED:
                return bad, None
            # fence points come back from PX4's dataman without the relative flag: always GLOBAL_INT
            relative = frame in (F_REL, F_REL_INT) and mission_type != FENCE
            stored = make_item(item["seq"], F_REL_INT if relative else F_GLOBAL_INT, command,
                               current=item["current"], autocontinue=1 if item["autocontinue"] else 0,
                               params=_apply_kinds(item, kinds), x=item["x"], y=item["y"], z=f32(item["z"]),
                               mission_type=mission_type)
        elif frame == F_MISSION:
            if command in _PX4_ROI:
                if _trunc(item["param1"], -(2**31), 2**31) not in (0, 1, 2):
                    return INVALID_PARAM1, None
            elif command not in _PX4_NO_POSITION:
                return UNSUPPORTED, None
            params = tuple(f32(item[f"param{i}"]) for i in range(1, 5))
            if command == DO_JUMP:  # do_jump_mission_index / repeat count are uint16
                params = (_KINDS["u16"](params[0]), _KINDS["u16"](params[1]), params[2], params[3])
            stored = make_item(item["seq"], F_MISSION, command, current=item["current"],
                               autocontinue=1 if item["autocontinue"] else 0, params=params,  # type: ignore[arg-type]
                               x=item["x"], y=item["y"], z=f32(item["z"]), mission_type=mission_type)
        else:
            return UNSUPPORTED_FRAME, None
        if mission_type == MISSION and (command in FENCE_COMMANDS or command == RALLY_COMMAND):
            return ERROR, None  # "hardening against wrong client implementations"
        if mission_type == FENCE and command in (5001, 5002) and stored["param1"] < 3:
            return ERROR, None  # "Fence: too few vertices"
        return ACCEPTED, stored


def px4_crc32_update(crc: int, msg, *, int_mode: bool) -> int:
    """PX4's opaque_id: crc32part (no pre/post inversion) over frame, command, autocontinue,
    param1-4, x, y, z of each item as received (x/y as their raw 4 bytes)."""
    xy = struct.pack("<ii", int(msg.x), int(msg.y)) if int_mode else struct.pack("<ff", msg.x, msg.y)
    raw = (struct.pack("<BHB4f", int(msg.frame), int(msg.command), int(msg.autocontinue), msg.param1, msg.param2,
                       msg.param3, msg.param4) + xy + struct.pack("<f", msg.z))
    return crc32part(raw, crc)


def crc32part(data: bytes, crc: int) -> int:
    import zlib

    # zlib.crc32 inverts on entry and exit; crc32part does neither
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


# ArduPilot's limits come from its storage areas (StorageManager, the 16 KiB layout of Pixhawk boards and
# SITL, ArduSub/Rover): 9842 bytes of mission at 15 an item after a 4-byte header (655, home included, as
# the ArduSub SITL refused the 656th), 750 bytes of rally points at 15 each (50), 672 bytes of fence: a
# MISSION_COUNT above one item per 8 bytes is refused (84), and the fence must then fit the bytes
# (AC_PolyFence_loader: see ``ap_fence_bytes``).  PX4 (NuttX): 2000 items, 63 fence items, 7 rally points.
ARDUPILOT = ArduPilotFlavour(
    name="ardupilot", autopilot=3, capacity={MISSION: 655, FENCE: 84, RALLY: 50}, rerequest_s=1.0,
    upload_timeout_s=8.0, has_home=True, flight_sw_version=(4 << 24) | (5 << 16) | (7 << 8) | 255,
    start_needs_arming=True, prearm_prefix="PreArm: ", failsafe_mode=9,  # ArduSub SURFACE
    position_after_s=45.0, start_denies_range=True, says_why_start_refused=False, runs_mission_disarmed=True,
    mission_mode_reported=False,
)
PX4 = PX4Flavour(
    name="px4", autopilot=12, capacity={MISSION: 2000, FENCE: 63, RALLY: 7}, rerequest_s=0.25,
    upload_timeout_s=5.0, has_home=False, flight_sw_version=(1 << 24) | (15 << 16) | 255,
    checks_target_component=True, start_needs_arming=False, prearm_prefix="Preflight Fail: ",
    failsafe_mode=(4 << 16) | (5 << 24),  # AUTO.RTL
)
FLAVOURS = {"ardupilot": ARDUPILOT, "px4": PX4}


def flavour_named(name: str) -> Flavour:
    try:
        return FLAVOURS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown flavour {name!r}: expected one of {sorted(FLAVOURS)}") from None

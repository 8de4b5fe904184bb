"""Missions to upload, and an independent judge of what a mock vehicle holds.

``plan_difference`` reads the mock's own store (``MockVehicle.mission_items``, what a
MISSION_ITEM_INT download would give back) and compares every field a vehicle stores with what
the firmware would have made of the plan.  The expectation is computed here, from the
:class:`Mission` alone, with the firmware's conversions written out below from the autopilots'
sources (ArduPilot ``AP_Mission::mavlink_int_to_mission_cmd`` / ``mission_cmd_to_mavlink_int``,
PX4 ``MavlinkMissionManager::parse_mavlink_mission_item`` / ``format_mavlink_mission_item``) and
docs/firmware-notes.md §4 and §6.  It uses nothing from ``dispatch`` (whose read-back comparison
it checks) nor from ``sitl_mocks.flavours`` (whose storage it checks), and nothing from
``missionplan.mission`` but the data types: the wire numbering (home at seq 0, DO_JUMP targets)
is worked out here too.

Compared: seq, frame, command, param1-4, x, y, z, autocontinue and mission_type of every item of
the mission, the fence (vertices, inclusion/exclusion commands, vertex counts, circle radii) and
the rally points, plus the home at ArduPilot's seq 0.  Not compared: ``current``, which is the
vehicle's state, not part of the plan.  A command without a rule here is an error of the test,
never a pass.
"""

from __future__ import annotations

import math

import numpy as np

from dispatch import Fleet, VehicleLink
from missionplan.mission import Autopilot, FenceCircle, FencePolygon, Mission, MissionItem

FIELDS = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z", "autocontinue",
          "mission_type")
MISSION, FENCE, RALLY = 0, 1, 2
NAV_WAYPOINT, DO_JUMP = 16, 177
POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION, RALLY_POINT = 5001, 5002, 5003, 5004, 5100


def make_mission(n_items: int, rng: np.random.Generator, *, autopilot: int = Autopilot.ARDUPILOT,
                 fence: bool = False, rally: int = 0, origin=(20.0, 115.0)) -> Mission:
    """A lawnmower-like survey: a speed change, NAV_WAYPOINTs at depth, a timed loiter at the end.

    The values are chosen to show the firmware's conversions: holds of fractional seconds and
    an acceptance radius (ArduPilot keeps whole seconds and no radius; PX4 keeps both), depths
    in millimetres (ArduPilot keeps centimetres).  ``fence``: an inclusion polygon, an exclusion
    polygon and an exclusion circle; ``rally``: that many rally points."""
    lat0 = origin[0] + rng.uniform(-0.5, 0.5)
    lon0 = origin[1] + rng.uniform(-0.5, 0.5)
    items = [MissionItem(command=178, frame=2, param1=1.0, param2=float(rng.uniform(1.0, 2.5)), param3=-1.0)]
    for i in range(n_items - 2):
        row, col = divmod(i, 20)
        items.append(MissionItem(command=16, frame=3, param1=float(np.round(rng.uniform(0.0, 4.0), 1)),
                                 param2=float(rng.integers(1, 5)),
                                 x=lat0 + row * 1e-3 + rng.uniform(-1e-5, 1e-5),
                                 y=lon0 + (col if row % 2 == 0 else 19 - col) * 1.2e-3,
                                 z=-float(np.round(rng.uniform(5.0, 60.0), 3))))
    items.append(MissionItem(command=19, frame=3, param1=30.0, x=lat0, y=lon0, z=-5.0))
    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()
    if fence:
        polygons = (FencePolygon(True, ((lat0 - 0.01, lon0 - 0.01), (lat0 - 0.01, lon0 + 0.05),
                                        (lat0 + 0.05, lon0 + 0.05), (lat0 + 0.05, lon0 - 0.01))),
                    FencePolygon(False, ((lat0 + 0.02, lon0 + 0.02), (lat0 + 0.025, lon0 + 0.03),
                                         (lat0 + 0.02, lon0 + 0.03))))
        circles = (FenceCircle(False, (lat0 + 0.04, lon0 + 0.005), float(np.round(rng.uniform(50.0, 300.0), 2))),)
    rally_points = tuple((lat0 + 0.001 * k, lon0 - 0.001 * k, float(k)) for k in range(rally))
    return Mission(items=tuple(items), home=(lat0, lon0, 0.0), autopilot=autopilot, fence_polygons=polygons,
                   fence_circles=circles, rally_points=rally_points)


def fleet_of(mock_vehicles, names=None, **kw) -> Fleet:
    names = names or [f"uuv{k + 1}" for k in range(len(mock_vehicles))]
    return Fleet(tuple(VehicleLink(n, v.connection, v.system_id, **kw) for n, v in zip(names, mock_vehicles)))


# --------------------------------------------------------------------------------- the wire

def f32(value: float) -> float:
    """What a float32 field of MAVLink holds."""
    return float(np.float32(value))


def degE7(degrees: float) -> int:
    """MISSION_ITEM_INT's x/y for a global frame."""
    return int(round(degrees * 1e7))


def c_int(value: float, lo: int, hi: int) -> int:
    """A C cast of a float to an integer field: toward zero, clamped (the values here are in range)."""
    return max(lo, min(hi, int(value))) if math.isfinite(value) else 0


def item(seq, frame, command, params=(0.0, 0.0, 0.0, 0.0), x=0, y=0, z=0.0, autocontinue=1, mission_type=MISSION):
    return {"seq": seq, "frame": frame, "command": command, "param1": params[0], "param2": params[1],
            "param3": params[2], "param4": params[3], "x": x, "y": y, "z": z, "autocontinue": autocontinue,
            "mission_type": mission_type}


def wire_numbering(mission: Mission) -> list[tuple[int, MissionItem, float]]:
    """(seq, item, param1 as sent) for each mission item: ArduPilot's first item is seq 1 (home is
    seq 0), PX4's is seq 0; a DO_JUMP's item number (from 1) becomes the target's seq."""
    offset = 1 if int(mission.autopilot) == Autopilot.ARDUPILOT else 0
    out = []
    for k, it in enumerate(mission.items):
        p1 = float(it.param1)
        if int(it.command) == DO_JUMP:
            p1 = float(int(p1) - 1 + offset)
        out.append((k + offset, it, p1))
    return out


# --------------------------------------------------------------------------------- ArduPilot

def ap_altitude(z: float) -> float:
    """Location.alt is int32 centimetres: (float)z * 100.0f cast to int, read back as alt * 0.01f."""
    cm = int(np.float32(z) * np.float32(100.0))
    return float(np.float32(cm) * np.float32(0.01))


def ap_direction(value: float) -> float:
    return -1.0 if value < 0 else 1.0


def ap_turns_radius(radius: float) -> float:
    """LOITER_TURNS keeps the radius in one byte: metres up to 255, tens of metres above (with a flag)."""
    size = abs(radius)
    kept = c_int(size, 0, 255) if size <= 255 else c_int(min(255.0, size * 0.1), 0, 255) * 10
    return -float(kept) if radius < 0 else float(kept)


# command: (param1..4 as a download gives them back, from the sent params; carries a location)
AP_PARAMS = {
    16: (lambda p: (float(c_int(p[0], 0, 65535)), 0.0, 0.0, 0.0), True),  # p1 = hold, uint16 seconds
    17: (lambda p: (0.0, 0.0, math.copysign(c_int(abs(p[2]), 0, 65535), p[2]), 0.0), True),  # radius, ccw sign
    18: (lambda p: (float(c_int(p[0], 0, 255)), 0.0, ap_turns_radius(p[2]), 1.0 if p[3] > 0 else 0.0),
         True),  # turns and radius in one byte each, xtrack flag
    19: (lambda p: (float(c_int(p[0], 0, 65535)), 0.0, ap_direction(p[2]), 1.0 if p[3] > 0 else 0.0), True),
    20: (lambda p: (0.0, 0.0, 0.0, 0.0), False),
    21: (lambda p: (float(c_int(p[0], 0, 65535)), 0.0, 0.0,
                    -1.0 if (math.isfinite(p[3]) and p[3] < 0) else 1.0), True),  # abort alt, yaw direction
    177: (lambda p: (float(c_int(p[0], 0, 65535)), float(c_int(p[1], -32768, 32767)), 0.0, 0.0), False),
    178: (lambda p: (float(c_int(p[0], 0, 255)), f32(p[1]), f32(p[2]), 0.0), False),  # type, m/s, throttle %
}
AP_FRAME = {0: 0, 2: 0, 3: 3, 5: 0, 6: 3, 10: 10, 11: 10}  # the frame a location comes back in


def ardupilot_expectation(mission: Mission, home: tuple[float, float, float]) -> dict[int, list[dict]]:
    # seq 0: the vehicle's own home, whatever was sent there
    mission_items = [item(0, 0, NAV_WAYPOINT, x=degE7(home[0]), y=degE7(home[1]), z=ap_altitude(home[2]))]
    for seq, it, p1 in wire_numbering(mission):
        command = int(it.command)
        if command not in AP_PARAMS:
            raise AssertionError(f"the judge has no ArduPilot rule for command {command}")
        convert, has_location = AP_PARAMS[command]
        params = convert((f32(p1), f32(it.param2), f32(it.param3), f32(it.param4)))
        if has_location:
            mission_items.append(item(seq, AP_FRAME[int(it.frame)], command, params, degE7(it.x), degE7(it.y),
                                      ap_altitude(it.z)))
        else:
            mission_items.append(item(seq, 0, command, params))  # no location: frame 0, no position
    fence = []
    for poly in mission.fence_polygons:  # AC_PolyFence: vertices, their count in param1 (a byte)
        command = POLYGON_INCLUSION if poly.inclusion else POLYGON_EXCLUSION
        fence += [item(0, 0, command, (float(c_int(len(poly.vertices), 0, 255)), 0.0, 0.0, 0.0), degE7(lat),
                       degE7(lon), 0.0, autocontinue=0, mission_type=FENCE) for lat, lon in poly.vertices]
    for circle in mission.fence_circles:
        command = CIRCLE_INCLUSION if circle.inclusion else CIRCLE_EXCLUSION
        fence.append(item(0, 0, command, (f32(circle.radius_m), 0.0, 0.0, 0.0), degE7(circle.center[0]),
                          degE7(circle.center[1]), 0.0, autocontinue=0, mission_type=FENCE))
    # RallyLocation: lat, lng, altitude above home in whole metres (int16).  Neither it nor the
    # fence keeps autocontinue: a download gives 0 (as the ArduSub SITL did)
    rally = [item(0, 3, RALLY_POINT, x=degE7(lat), y=degE7(lon), z=float(c_int(f32(alt), -32768, 32767)),
                  autocontinue=0, mission_type=RALLY) for lat, lon, alt in mission.rally_points]
    return {MISSION: mission_items, FENCE: _numbered(fence), RALLY: _numbered(rally)}


# --------------------------------------------------------------------------------- PX4

def px4_yaw(deg: float) -> float:
    """mission_item_s.yaw = wrap_2pi(radians(param4)) in float32, sent back as degrees(yaw)."""
    if not math.isfinite(deg):
        return float("nan")
    rad = np.float32(np.float32(deg) * np.float32(math.pi / 180.0))
    two_pi = np.float32(2.0 * math.pi)
    rad = np.float32(math.fmod(float(rad), float(two_pi)))
    if rad < 0:
        rad = np.float32(rad + two_pi)
    return float(np.float32(rad * np.float32(180.0 / math.pi)))


# positional commands: params as a download gives them back
PX4_POSITIONAL = {
    16: lambda p: (p[0], p[1], 0.0, px4_yaw(p[3])),  # time inside, acceptance radius, -, yaw
    17: lambda p: (0.0, 0.0, p[2], px4_yaw(p[3])),
    19: lambda p: (p[0], 1.0 if p[1] > 0 else 0.0, p[2], 1.0 if p[3] > 0 else 0.0),
    21: lambda p: (0.0, p[1], 0.0, px4_yaw(p[3])),
}
PX4_NO_POSITION = {20, 177, 178}  # kept in MAV_FRAME_MISSION with their params as sent


def px4_expectation(mission: Mission) -> dict[int, list[dict]]:
    mission_items = []
    for seq, it, p1 in wire_numbering(mission):
        command, frame = int(it.command), int(it.frame)
        params = (f32(p1), f32(it.param2), f32(it.param3), f32(it.param4))
        auto = 1 if it.autocontinue else 0
        if frame == 2:
            if command not in PX4_NO_POSITION:
                raise AssertionError(f"the judge has no PX4 rule for command {command} in frame 2")
            if command == DO_JUMP:  # do_jump_mission_index and the repeat count are integers
                params = (float(c_int(params[0], 0, 65535)), float(c_int(params[1], 0, 65535)), params[2], params[3])
            mission_items.append(item(seq, 2, command, params, int(round(it.x)), int(round(it.y)), f32(it.z), auto))
        else:
            if command not in PX4_POSITIONAL or frame not in (0, 3, 5, 6):
                raise AssertionError(f"the judge has no PX4 rule for command {command} in frame {frame}")
            relative = frame in (3, 6)
            mission_items.append(item(seq, 6 if relative else 5, command, PX4_POSITIONAL[command](params),
                                      degE7(it.x), degE7(it.y), f32(it.z), auto))
    fence = []
    for poly in mission.fence_polygons:  # vertex_count = (uint16_t)(param1 + 0.5f); fence points come back GLOBAL_INT
        command = POLYGON_INCLUSION if poly.inclusion else POLYGON_EXCLUSION
        fence += [item(0, 5, command, (float(int(np.float32(len(poly.vertices)) + np.float32(0.5))), 0.0, 0.0, 0.0),
                       degE7(lat), degE7(lon), 0.0, mission_type=FENCE) for lat, lon in poly.vertices]
    for circle in mission.fence_circles:
        command = CIRCLE_INCLUSION if circle.inclusion else CIRCLE_EXCLUSION
        fence.append(item(0, 5, command, (f32(circle.radius_m), 0.0, 0.0, 0.0), degE7(circle.center[0]),
                          degE7(circle.center[1]), 0.0, mission_type=FENCE))
    rally = [item(0, 6, RALLY_POINT, x=degE7(lat), y=degE7(lon), z=f32(alt), mission_type=RALLY)
             for lat, lon, alt in mission.rally_points]
    return {MISSION: mission_items, FENCE: _numbered(fence), RALLY: _numbered(rally)}


def _numbered(items: list[dict]) -> list[dict]:
    return [dict(it, seq=k) for k, it in enumerate(items)]


# --------------------------------------------------------------------------------- the judge

def expected_store(vehicle, mission: Mission) -> dict[int, list[dict]]:
    """What ``vehicle`` (a MockVehicle) must hold, per mission type, once ``mission`` is on it."""
    flavour = vehicle.flavour.name
    wanted = {int(Autopilot.ARDUPILOT): "ardupilot", int(Autopilot.PX4): "px4"}[int(mission.autopilot)]
    if flavour != wanted:
        raise AssertionError(f"a {wanted} mission judged on a {flavour} vehicle")
    return ardupilot_expectation(mission, vehicle.home) if flavour == "ardupilot" else px4_expectation(mission)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def store_difference(vehicle, mission: Mission, mission_type: int) -> str | None:
    """None when the vehicle's store of ``mission_type`` is the plan's, else the first difference."""
    want = expected_store(vehicle, mission)[mission_type]
    got = vehicle.mission_items(mission_type)
    name = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}[mission_type]
    if len(got) != len(want):
        return f"{name}: vehicle holds {len(got)} items, the plan makes {len(want)}"
    for w, g in zip(want, got):
        for key in FIELDS:
            if not _same(w[key], g[key]):
                return f"{name} item {w['seq']}: {key} is {g[key]!r}, the plan makes {w[key]!r}"
    return None


def plan_difference(vehicle, mission: Mission) -> str | None:
    """None when the vehicle holds exactly ``mission`` (mission, fence and rally points; a plan
    without a fence means an empty fence) as its firmware keeps it; else the first difference."""
    for mission_type in (MISSION, FENCE, RALLY):
        diff = store_difference(vehicle, mission, mission_type)
        if diff is not None:
            return diff
    return None


def holds_plan(vehicle, mission: Mission) -> bool:
    return plan_difference(vehicle, mission) is None

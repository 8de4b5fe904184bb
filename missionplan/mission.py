"""Mission objects shared by the planner, the file readers and writers, and dispatch.

A :class:`Mission` is what one vehicle should hold: its mission items (without
the ArduPilot home item), its planned home, and the geofence and rally points
that go with it.  :func:`wire_items` turns it into the numbered
MISSION_ITEM_INT payloads a vehicle of its firmware expects, one list per
mission type.

Conventions (docs/firmware-notes.md §1, §4):
- ArduPilot keeps home at seq 0, so a mission's first item goes out as seq 1
  and seq 0 is a NAV_WAYPOINT at the planned home.
- PX4 numbers the first real item seq 0 and has no home item.
- A DO_JUMP item's param1 in a :class:`Mission` is the target's *item number*
  counted from 1 (the ``doJumpId`` convention of .plan files); on the wire it
  becomes the target's seq.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from .errors import UserInputError


class MavCmd(IntEnum):
    """MAV_CMD values used here (names as in MAVLink's common.xml without the prefix)."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    CONDITION_YAW = 115
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_SET_MISSION_CURRENT = 224
    MISSION_START = 300
    NAV_FENCE_RETURN_POINT = 5000
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


class MavFrame(IntEnum):
    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


class Autopilot(IntEnum):
    """MAV_AUTOPILOT values (the .plan ``firmwareType``)."""

    GENERIC = 0
    ARDUPILOT = 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
    PX4 = 12


class MavType(IntEnum):
    """MAV_TYPE values for the vehicles this toolkit plans for."""

    GENERIC = 0
    FIXED_WING = 1
    QUADROTOR = 2
    GROUND_ROVER = 10
    SURFACE_BOAT = 11
    SUBMARINE = 12


class MissionType(IntEnum):
    MISSION = 0
    FENCE = 1
    RALLY = 2


# Frames whose x/y are not coordinates: sent unscaled (MAVLink and QGC convention).
NON_GLOBAL_FRAMES = frozenset({MavFrame.MISSION})

# Commands whose x, y, z say where the vehicle goes (common.xml): NAV_WAYPOINT, the loiters, LAND,
# TAKEOFF, LOITER_TO_ALT, SPLINE_WAYPOINT, VTOL_TAKEOFF/LAND, PAYLOAD_PLACE.  MISSION_ITEM_INT has
# no NaN for x/y (a NaN would go out as 0, a real place), so the readers refuse one there.
POSITION_COMMANDS = frozenset({16, 17, 18, 19, 21, 22, 31, 82, 84, 85, 94})

# MISSION_COUNT.count and every seq are uint16: a vehicle can be sent at most this many items of
# each mission type (seq 0 .. 65534).  On ArduPilot the home item takes one of them.
MAX_WIRE_ITEMS = 65535


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item as in a .plan SimpleItem or a WPL line: float degrees, metres."""

    command: int
    frame: int = MavFrame.GLOBAL_RELATIVE_ALT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0  # latitude in degrees (param5)
    y: float = 0.0  # longitude in degrees (param6)
    z: float = 0.0  # altitude in metres in the item's frame (param7); negative = depth
    autocontinue: bool = True

    @property
    def params(self) -> tuple[float, float, float, float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z)

    @property
    def has_position(self) -> bool:
        return int(self.frame) not in NON_GLOBAL_FRAMES and int(self.command) < 100

    def unset_position(self) -> str | None:
        """What is not a number in a positional command's position ("latitude nan"), or None."""
        if int(self.command) not in POSITION_COMMANDS or int(self.frame) in NON_GLOBAL_FRAMES:
            return None
        return unset_coordinate(self.x, self.y, self.z)


def unset_coordinate(lat: float, lon: float, alt: float) -> str | None:
    """The first of a position's coordinates that is not a number ("latitude nan", "altitude inf"), or None."""
    for name, value in (("latitude", lat), ("longitude", lon), ("altitude", alt)):
        if not math.isfinite(value):
            return f"{name} {value!r}"
    return None


def _points(points) -> tuple[tuple[float, ...], ...]:
    """Points as a tuple of tuples (from lists or arrays too): a frozen mission stays unchangeable."""
    return tuple(tuple(float(c) for c in p) for p in points)


@dataclass(frozen=True, slots=True)
class FencePolygon:
    inclusion: bool
    vertices: tuple[tuple[float, float], ...]  # (lat, lon) degrees, not closed

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", _points(self.vertices))


@dataclass(frozen=True, slots=True)
class FenceCircle:
    inclusion: bool
    center: tuple[float, float]  # (lat, lon)
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", tuple(float(c) for c in self.center))


@dataclass(frozen=True, slots=True)
class Mission:
    """What one vehicle should hold."""

    items: tuple[MissionItem, ...]
    home: tuple[float, float, float] | None = None  # (lat, lon, alt AMSL m): .plan plannedHomePosition
    autopilot: int = Autopilot.ARDUPILOT
    vehicle_type: int = MavType.SUBMARINE
    cruise_speed_mps: float | None = None
    hover_speed_mps: float | None = None
    fence_polygons: tuple[FencePolygon, ...] = ()
    fence_circles: tuple[FenceCircle, ...] = ()
    rally_points: tuple[tuple[float, float, float], ...] = ()  # (lat, lon, alt rel. home)
    # The item sent with current = 1 (an index of ``items``): where PX4 goes on from when the
    # mission replaces one it is flying.  Plans start at item 0; a re-plan keeps the item the
    # vehicle is heading for.
    current_item: int = 0

    def __post_init__(self) -> None:
        # Lists from a caller become tuples: frozen through and through, and hashable by value.
        object.__setattr__(self, "items", tuple(self.items))
        if self.home is not None:
            object.__setattr__(self, "home", tuple(float(c) for c in self.home))
        object.__setattr__(self, "fence_polygons", tuple(self.fence_polygons))
        object.__setattr__(self, "fence_circles", tuple(self.fence_circles))
        object.__setattr__(self, "rally_points", _points(self.rally_points))

    @property
    def has_home_item(self) -> bool:
        """ArduPilot vehicles keep home at seq 0; PX4 and generic ones do not."""
        return int(self.autopilot) == Autopilot.ARDUPILOT

    def too_many_for_mavlink(self) -> str | None:
        """Why this mission cannot be sent over MAVLink (more than 65535 items of a type), or None."""
        home = 1 if self.has_home_item else 0
        counts = (("mission items", len(self.items), max_mission_items(self.autopilot)),
                  ("fence items", sum(len(p.vertices) for p in self.fence_polygons) + len(self.fence_circles),
                   MAX_WIRE_ITEMS),
                  ("rally points", len(self.rally_points), MAX_WIRE_ITEMS))
        for what, n, most in counts:
            if n > most:
                after = " (ArduPilot's home takes seq 0)" if home and what == "mission items" else ""
                return f"{n} {what}; MAVLink numbers them with 16 bits, so at most {most}{after}"
        return None


def command_name(command: int, *, unknown: str = "command") -> str:
    """NAV_WAYPOINT for 16; "command N" (``unknown`` N) for one not named here."""
    try:
        return MavCmd(int(command)).name
    except ValueError:
        return f"{unknown} {int(command)}"


def max_mission_items(autopilot: int) -> int:
    """The most mission items (home not counted) MAVLink can send a vehicle of this autopilot."""
    return MAX_WIRE_ITEMS - (1 if int(autopilot) == Autopilot.ARDUPILOT else 0)


@dataclass(frozen=True, slots=True)
class WireItem:
    """A MISSION_ITEM_INT payload: x/y are int degE7 for global frames."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MissionType.MISSION


def degrees_to_wire(value: float, frame: int) -> int:
    """A latitude/longitude in degrees as MISSION_ITEM_INT's int32 (round(deg * 1e7))."""
    if not math.isfinite(value):
        return 0
    if int(frame) in NON_GLOBAL_FRAMES:
        return int(round(value))
    return int(round(value * 1e7))


def wire_to_degrees(value: int, frame: int) -> float:
    if int(frame) in NON_GLOBAL_FRAMES:
        return float(value)
    return value / 1e7


def _to_wire(seq: int, item: MissionItem, mission_type: int, current: int = 0) -> WireItem:
    return WireItem(
        seq=seq,
        frame=int(item.frame),
        command=int(item.command),
        current=current,
        autocontinue=1 if item.autocontinue else 0,
        param1=float(item.param1),
        param2=float(item.param2),
        param3=float(item.param3),
        param4=float(item.param4),
        x=degrees_to_wire(item.x, item.frame),
        y=degrees_to_wire(item.y, item.frame),
        z=float(item.z) if math.isfinite(item.z) else 0.0,
        mission_type=int(mission_type),
    )


def home_item(mission: Mission) -> MissionItem:
    """The seq-0 placeholder an ArduPilot vehicle expects (it replaces it with its own home)."""
    lat, lon, alt = mission.home if mission.home is not None else (0.0, 0.0, 0.0)
    return MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL, x=lat, y=lon, z=alt)


def wire_items(mission: Mission, mission_type: int = MissionType.MISSION) -> list[WireItem]:
    """The numbered items to upload for one mission type, following the firmware's conventions."""
    mission_type = int(mission_type)
    if mission_type == MissionType.MISSION:
        offset = 1 if mission.has_home_item else 0
        out: list[WireItem] = []
        if offset:
            out.append(_to_wire(0, home_item(mission), mission_type))
        for i, item in enumerate(mission.items):
            if int(item.command) == MavCmd.DO_JUMP:
                # param1 is the 1-based item number; on the wire it is the target's seq.
                target_seq = int(item.param1) - 1 + offset
                item = _replace_param1(item, float(target_seq))
            out.append(_to_wire(i + offset, item, mission_type, current=1 if i == mission.current_item else 0))
        return out
    if mission_type == MissionType.FENCE:
        return fence_wire_items(mission)
    if mission_type == MissionType.RALLY:
        return [
            _to_wire(i, MissionItem(command=MavCmd.NAV_RALLY_POINT, frame=MavFrame.GLOBAL_RELATIVE_ALT,
                                    x=lat, y=lon, z=alt), MissionType.RALLY)
            for i, (lat, lon, alt) in enumerate(mission.rally_points)
        ]
    raise UserInputError(f"unknown mission type {mission_type} (0 mission, 1 fence, 2 rally)", key="mission_type")


def fence_items(mission: Mission) -> list[MissionItem]:
    """Geofence as mission items: one vertex item per polygon vertex (param1 = vertex count)."""
    out: list[MissionItem] = []
    for poly in mission.fence_polygons:
        cmd = MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.inclusion else MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        for lat, lon in poly.vertices:
            out.append(MissionItem(command=cmd, frame=MavFrame.GLOBAL, param1=float(len(poly.vertices)), x=lat, y=lon))
    for circle in mission.fence_circles:
        cmd = MavCmd.NAV_FENCE_CIRCLE_INCLUSION if circle.inclusion else MavCmd.NAV_FENCE_CIRCLE_EXCLUSION
        out.append(MissionItem(command=cmd, frame=MavFrame.GLOBAL, param1=float(circle.radius_m),
                               x=circle.center[0], y=circle.center[1]))
    return out


def fence_wire_items(mission: Mission) -> list[WireItem]:
    return [_to_wire(i, item, MissionType.FENCE) for i, item in enumerate(fence_items(mission))]


def _replace_param1(item: MissionItem, value: float) -> MissionItem:
    from dataclasses import replace

    return replace(item, param1=value)

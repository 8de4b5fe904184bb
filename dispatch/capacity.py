"""What a vehicle's firmware can hold, checked before the vehicle is touched.

A vehicle refuses an upload too large for it, but only once it has begun: an
ArduPilot vehicle that refuses a fence has already replaced its mission.  So
the plan is held against these figures first, and a plan that does not fit is
never sent.

ArduPilot keeps missions, fences and rally points in fixed areas of its
storage (StorageManager).  With the 16 KiB layout of Pixhawk-class boards and
of SITL (the ArduSub SITL of the project's notes took 655 mission items and
refused more with NO_SPACE), Sub, Rover and Plane get 9842 bytes of mission
(15 bytes an item after a 4-byte header: 655 items, home included), 672 bytes
of fence and 750 of rally points (15 bytes each: 50); Copter gets 9758, 560
and 690 (650 items, 46 rally points).  The fence protocol (AC_PolyFence_loader)
refuses a MISSION_COUNT above one item per 8 bytes (84 and 70), then writes
the fence as a 4-byte header, 2 bytes plus 8 per vertex for each polygon, 13
bytes for each circle and 9 for a return point, which must fit in the area:
one polygon holds at most 83 vertices in 672 bytes, and a polygon never more
than 255 (its count is a byte).

PX4 (mavlink_mission.cpp MAX_COUNT on NuttX boards): 2000 mission items, 63
fence items and 7 rally points (the first slot of each dataman area holds its
count).

A board with more storage (an SD card, 32 KiB of flash) holds more: the fleet
file says so per vehicle (``capacity = {mission = 1312, fence = 168,
rally = 100}``); for ArduPilot the fence area is then 8 bytes per fence item.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from missionplan.mission import Autopilot, Mission, MissionType

ARDUPILOT_POLYGON_MAX_VERTICES = 255
_AP_FENCE_HEADER, _AP_POLYGON_HEADER, _AP_VERTEX, _AP_CIRCLE = 4, 2, 8, 13
_COPTER_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35, 43})  # MAV_TYPE of ArduCopter's frames


@dataclass(frozen=True, slots=True)
class Capacity:
    """The most a vehicle holds of each mission type; ``fence_bytes`` is ArduPilot's fence area (None: no
    byte budget, only the item count)."""

    firmware: str
    mission: int
    fence: int
    rally: int
    fence_bytes: int | None = None

    def limit(self, mission_type: int) -> int:
        return {MissionType.MISSION: self.mission, MissionType.FENCE: self.fence,
                MissionType.RALLY: self.rally}[int(mission_type)]

    def with_overrides(self, overrides: dict[str, int]) -> "Capacity":
        """The fleet file's ``capacity`` table: larger (or smaller) storage than the firmware's usual."""
        if not overrides:
            return self
        out = replace(self, **{k: int(v) for k, v in overrides.items()})
        if self.fence_bytes is not None and "fence" in overrides:
            out = replace(out, fence_bytes=8 * int(overrides["fence"]))
        return replace(out, firmware=f"{self.firmware}, as the fleet file says")


def firmware_capacity(autopilot: int, vehicle_type: int) -> Capacity | None:
    """What a vehicle with this heartbeat (or plan firmwareType / vehicleType) holds; None when unknown."""
    if int(autopilot) == Autopilot.ARDUPILOT:
        if int(vehicle_type) in _COPTER_TYPES:
            return Capacity("ArduCopter", mission=650, fence=70, rally=46, fence_bytes=560)
        return Capacity("ArduPilot", mission=655, fence=84, rally=50, fence_bytes=672)
    if int(autopilot) == Autopilot.PX4:
        return Capacity("PX4", mission=2000, fence=63, rally=7)
    return None


def ardupilot_fence_bytes(mission: Mission) -> int:
    """Bytes of ArduPilot fence storage the mission's fence takes (AC_PolyFence_loader's layout)."""
    return (_AP_FENCE_HEADER + sum(_AP_POLYGON_HEADER + _AP_VERTEX * len(p.vertices) for p in mission.fence_polygons)
            + _AP_CIRCLE * len(mission.fence_circles))


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def fence_item_count(mission: Mission) -> int:
    return sum(len(p.vertices) for p in mission.fence_polygons) + len(mission.fence_circles)


def misfit(mission: Mission, capacity: Capacity, mission_items: int) -> str | None:
    """Why ``mission`` (``mission_items`` on the wire, ArduPilot's home included) does not fit, or None."""
    fw = capacity.firmware
    if mission_items > capacity.mission:
        home = mission_items - len(mission.items)
        counted = (f"{len(mission.items)} items ({mission_items} on the wire with the home at seq 0)" if home
                   else f"{mission_items} items")
        return f"the mission has {counted}, more than the {capacity.mission} a vehicle running {fw} holds"
    fence = fence_item_count(mission)
    if fence > capacity.fence:
        return (f"the geofence has {fence} items ({_count(len(mission.fence_polygons), 'polygon')}, "
                f"{_count(len(mission.fence_circles), 'circle')}), more than the {capacity.fence} a vehicle "
                f"running {fw} takes")
    if capacity.fence_bytes is not None:
        for k, polygon in enumerate(mission.fence_polygons, start=1):
            if len(polygon.vertices) > ARDUPILOT_POLYGON_MAX_VERTICES:
                return (f"geofence polygon {k} has {len(polygon.vertices)} vertices; ArduPilot keeps at most "
                        f"{ARDUPILOT_POLYGON_MAX_VERTICES} in one polygon")
        used = ardupilot_fence_bytes(mission)
        if fence and used > capacity.fence_bytes:
            return (f"the geofence needs {used} bytes of fence storage ({fence} items), more than the "
                    f"{capacity.fence_bytes} bytes of a vehicle running {fw} (one polygon of at most "
                    f"{(capacity.fence_bytes - _AP_FENCE_HEADER - _AP_POLYGON_HEADER) // _AP_VERTEX} vertices)")
    if len(mission.rally_points) > capacity.rally:
        return (f"the plan has {len(mission.rally_points)} rally points, more than the {capacity.rally} "
                f"a vehicle running {fw} holds")
    return None

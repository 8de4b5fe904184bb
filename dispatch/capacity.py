"""What the uploader holds a plan against before it touches a vehicle.

A vehicle refuses an upload too large for it, but only once it has begun: an ArduPilot vehicle
that refuses a fence has already replaced its mission.  So each plan is held first against what
the vehicle's firmware stores, and a plan that does not fit is never sent.

The figures for missions and geofences are :mod:`missionplan.capacity`'s (the planner fits its
plans into the same ones).  Added here, for the uploader:

- rally points: ArduPilot keeps them in its StorageRally areas, 150 + 300 + 300 = 750 bytes on the
  16 KiB storage layout of SITL and Pixhawk-class boards, 15 bytes a point (AP_Rally's
  ``get_rally_max``): 50; PX4 has 8 dataman slots, the first holding their count: 7;
- ArduCopter, whose storage layout is smaller (StorageManager's copter table): 9758 bytes of
  mission (650 items, home included), 560 of fence (70 items) and 690 of rally points (46);
- the vehicle's own heartbeat says which firmware and frame it is (the plan's firmwareType and
  vehicleType are used before it is heard from);
- a fleet entry's ``max_mission_items``, ``max_fence_vertices`` and ``max_rally_points`` (the first two
  as a scenario's vehicle class spells them) for a vehicle with more storage (an SD card, 32 KiB of
  flash); for ArduPilot the fence area is then 8 bytes a fence item, as the firmware's
  ``max_items()`` reckons.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from missionplan.capacity import FIRMWARE_CAPACITY, Capacity as FirmwareCapacity
from missionplan.mission import Autopilot, Mission, MissionType

_COPTER_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35, 43})  # MAV_TYPE of ArduCopter's frames
_ARDUCOPTER = replace(FIRMWARE_CAPACITY["ardupilot"], mission_items=650, fence_items=70, fence_bytes=560,
                      source="ArduCopter")


@dataclass(frozen=True, slots=True)
class VehicleCapacity:
    """The firmware's mission and fence figures, and the rally points it keeps."""

    firmware: FirmwareCapacity
    rally_points: int

    @property
    def name(self) -> str:
        return self.firmware.source

    def limit(self, mission_type: int) -> int:
        return {MissionType.MISSION: self.firmware.mission_items, MissionType.FENCE: self.firmware.fence_items,
                MissionType.RALLY: self.rally_points}[int(mission_type)]

    def with_overrides(self, *, max_mission_items: int | None = None, max_fence_vertices: int | None = None,
                       max_rally_points: int | None = None) -> "VehicleCapacity":
        """A fleet entry's own figures: more (or less) storage than the firmware's usual."""
        if max_mission_items is None and max_fence_vertices is None and max_rally_points is None:
            return self
        fw = self.firmware
        if max_mission_items is not None:
            fw = replace(fw, mission_items=int(max_mission_items))
        if max_fence_vertices is not None:
            fence = int(max_fence_vertices)
            fw = replace(fw, fence_items=fence, fence_bytes=None if fw.fence_bytes is None else 8 * fence)
        fw = replace(fw, source=f"{fw.source} (as the fleet file says)")
        return VehicleCapacity(fw, self.rally_points if max_rally_points is None else int(max_rally_points))


def firmware_capacity(autopilot: int, vehicle_type: int) -> VehicleCapacity | None:
    """What a vehicle with this heartbeat (or plan firmwareType / vehicleType) holds; None when unknown."""
    if int(autopilot) == Autopilot.ARDUPILOT:
        if int(vehicle_type) in _COPTER_TYPES:
            return VehicleCapacity(_ARDUCOPTER, rally_points=46)
        return VehicleCapacity(FIRMWARE_CAPACITY["ardupilot"], rally_points=50)
    if int(autopilot) == Autopilot.PX4:
        return VehicleCapacity(FIRMWARE_CAPACITY["px4"], rally_points=7)
    return None


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def misfit(mission: Mission, capacity: VehicleCapacity, wire_items: int) -> tuple[str, str] | None:
    """Why ``mission`` (``wire_items`` MISSION_ITEM_INTs, ArduPilot's home included) does not fit, and the
    fleet key that would give the vehicle more room; None when it fits."""
    fw, name = capacity.firmware, capacity.name
    if wire_items > fw.mission_items:
        home = wire_items - len(mission.items)
        counted = (f"{len(mission.items)} items ({wire_items} on the wire with the home at seq 0)" if home
                   else f"{wire_items} items")
        return (f"the mission has {counted}, more than the {fw.mission_items} a vehicle running {name} holds",
                "max_mission_items")
    sizes = [len(p.vertices) for p in mission.fence_polygons]
    circles = len(mission.fence_circles)
    items, used = fw.fence_use(sizes, circles)
    if items > fw.fence_items:
        return (f"the geofence has {items} items ({_count(len(sizes), 'polygon')}, {_count(circles, 'circle')}), "
                f"more than the {fw.fence_items} a vehicle running {name} takes", "max_fence_vertices")
    for k, n in enumerate(sizes, start=1):
        if n > fw.polygon_vertices:
            return (f"geofence polygon {k} has {n} vertices; {name} keeps at most {fw.polygon_vertices} in one "
                    "polygon", "max_fence_vertices")
    if items and used is not None and used > fw.fence_bytes:
        return (f"the geofence needs {used} bytes of fence storage ({items} items), more than the "
                f"{fw.fence_bytes} bytes of a vehicle running {name}", "max_fence_vertices")
    if len(mission.rally_points) > capacity.rally_points:
        return (f"the plan has {len(mission.rally_points)} rally points, more than the {capacity.rally_points} "
                f"a vehicle running {name} holds", "max_rally_points")
    return None

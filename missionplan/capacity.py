"""What a vehicle's firmware can hold: mission items and geofence items.

The planner fits every plan into these before it writes a file (see :mod:`missionplan.fence`
for the geofence and :func:`check_mission_fits` for the mission), so that an upload never meets
NO_SPACE after the vehicle has already dropped its old mission.  A vehicle class can state its
own figures (``max_mission_items``, ``max_fence_vertices``) for a vehicle that holds more or
less (an ArduPilot board with its fence on the SD card, say).

ArduPilot (libraries/AP_Mission, libraries/AC_Fence/AC_PolyFence_loader.cpp,
libraries/StorageManager/StorageManager.cpp):

- mission: 655 items, home included: what a real ArduSub SITL reported ("Only 655 items are
  supported"); AP_Mission stores 15 bytes a command, (9842 - 4) / 15 = 655.
- fence: the StorageFence areas, 160 + 256 + 256 = 672 bytes on boards with 16 KiB or more of
  storage (SITL too).  fence_storage_space_required(): a 4-byte header, per polygon 1 byte of
  type, 1 of vertex count and 8 a vertex, per circle 1 + 12, then a 1-byte end marker.  A fence
  MISSION_COUNT above max_items() = 672 / 8 = 84 is refused with NO_SPACE, and a polygon's vertex
  count is one byte (255 at most).

PX4 (src/modules/dataman/dataman.h, src/modules/mavlink/mavlink_mission.h):

- mission: 2000 items (DM_KEY_WAYPOINTS_OFFBOARD_*_MAX = NUM_MISSIONS_SUPPORTED on NuttX boards).
- fence: 63 items: DM_KEY_FENCE_POINTS_MAX = 64 dataman slots, the first holding the fence's
  statistics (MAX_COUNT[FENCE] = DM_KEY_FENCE_POINTS_MAX - 1).  One slot a vertex or circle.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .errors import ScenarioError
from .mission import Mission

ARDUPILOT_FENCE_STORAGE_BYTES = 672
ARDUPILOT_FENCE_HEADER_BYTES = 4 + 1  # format header, and the end-of-storage marker after the items
ARDUPILOT_POLYGON_BYTES = 2  # type and vertex count, then 8 bytes a vertex
ARDUPILOT_VERTEX_BYTES = 8
ARDUPILOT_CIRCLE_BYTES = 13


@dataclass(frozen=True, slots=True)
class Capacity:
    """What one vehicle holds.  ``fence_items == 0``: the plan gives it no geofence."""

    firmware: str
    mission_items: int  # the largest MISSION_COUNT it accepts for the mission (ArduPilot: home included)
    fence_items: int  # the largest fence MISSION_COUNT: vertices plus circles
    fence_bytes: int | None  # ArduPilot's fence storage; None where only the item count matters (PX4)
    polygon_vertices: int  # vertices one fence polygon may have
    source: str  # where the figures come from, for messages

    def mission_count(self, mission: Mission) -> int:
        """The MISSION_COUNT the mission goes out with (ArduPilot adds its home at seq 0)."""
        return len(mission.items) + (1 if mission.has_home_item else 0)

    def fence_use(self, polygon_sizes, circles: int) -> tuple[int, int | None]:
        """(items, bytes) a fence of polygons with these vertex counts and ``circles`` circles takes."""
        sizes = list(polygon_sizes)
        items = sum(sizes) + circles
        if self.fence_bytes is None:
            return items, None
        size = (ARDUPILOT_FENCE_HEADER_BYTES + sum(ARDUPILOT_POLYGON_BYTES + ARDUPILOT_VERTEX_BYTES * n for n in sizes)
                + ARDUPILOT_CIRCLE_BYTES * circles)
        return items, size

    def fence_fits(self, polygon_sizes, circles: int) -> bool:
        sizes = list(polygon_sizes)
        items, size = self.fence_use(sizes, circles)
        return (items <= self.fence_items and all(n <= self.polygon_vertices for n in sizes)
                and (size is None or size <= self.fence_bytes))

    def describe_fence(self) -> str:
        limit = f"{self.fence_items} fence items"
        if self.fence_bytes is not None:
            limit += f" in {self.fence_bytes} bytes"
        return f"{self.source} holds {limit}"


FIRMWARE_CAPACITY = {
    "ardupilot": Capacity("ardupilot", mission_items=655, fence_items=ARDUPILOT_FENCE_STORAGE_BYTES // 8,
                          fence_bytes=ARDUPILOT_FENCE_STORAGE_BYTES, polygon_vertices=255, source="ArduPilot"),
    "px4": Capacity("px4", mission_items=2000, fence_items=63, fence_bytes=None, polygon_vertices=63, source="PX4"),
}


def capacity_of(vehicle_class) -> Capacity:
    """The firmware's figures, with the class's own ``max_mission_items`` / ``max_fence_vertices``."""
    cap = FIRMWARE_CAPACITY[vehicle_class.firmware]
    key = f"vehicle_classes.{vehicle_class.name}"
    mission = getattr(vehicle_class, "max_mission_items", None)
    fence = getattr(vehicle_class, "max_fence_vertices", None)
    if mission is not None:
        cap = replace(cap, mission_items=int(mission), source=f"{cap.source} ({key}.max_mission_items)")
    if fence is not None:
        fence = int(fence)
        # ArduPilot's max_items() is its storage / 8 bytes, so a vehicle that takes N items has 8 N bytes
        cap = replace(cap, fence_items=fence, fence_bytes=None if cap.fence_bytes is None else 8 * fence,
                      polygon_vertices=min(cap.polygon_vertices if cap.firmware == "ardupilot" else fence, 65535),
                      source=f"{cap.source} ({key}.max_fence_vertices)")
    return cap


def check_mission_fits(scenario, vehicle, mission: Mission) -> None:
    """Refuses a mission that the vehicle could not hold, naming the vehicle, the count and the limit."""
    cls = vehicle.vehicle_class
    cap = capacity_of(cls)
    count = cap.mission_count(mission)
    if count > cap.mission_items:
        home = " (home included)" if mission.has_home_item else ""
        raise ScenarioError(
            f"{vehicle.name}'s mission has {count} items{home}, but {cap.source} holds {cap.mission_items}: "
            f"give class {cls.name} more vehicles or a larger detection radius "
            f"(or set max_mission_items if this vehicle holds more)",
            file=scenario.source, key=f"vehicle_classes.{cls.name}")


def mission_overhead(vehicle_class) -> int:
    """Mission items every mission has besides its detection points: home (ArduPilot counts it),
    DO_CHANGE_SPEED and the start (detours and the end item come on top)."""
    return (1 if vehicle_class.firmware == "ardupilot" else 0) + 2

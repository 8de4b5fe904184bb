"""Build a scenario entirely in Python (no TOML): ArduSub submarines and PX4 surface boats, each
vehicle with its own start, closed routes that end with return-to-launch.

    python examples/fleet_in_python.py [OUT]     (default: out/gulf)

MISSIONPLAN_QUICK=1 runs the GA for 60 generations instead of 1500 (the tests use it).
"""

import os
import sys
from pathlib import Path

from missionplan import GeoPoint, Obstacle, PlannerParams, Scenario, SeaArea, ValueMap, VehicleClass, plan

area = SeaArea.from_vertices([(0, 0), (40, 0), (48, 22), (30, 36), (0, 30)])  # local nmi, x east, y north
rocks = Obstacle.from_vertices("rocks", [(18, 12), (26, 11), (24, 19)])
# Search value in [0, 1]: the high-value water (the submarines') is around the two hotspots.
values = ValueMap.gaussian_hotspots(area.polygon.bounds, 1.0, [((10, 22), 6.0, 1.0), ((38, 8), 5.0, 0.8)],
                                    background=0.1)
subs = VehicleClass("sub", 2, 3.0, speed_kn=3.0, depth_m=25.0, dwell_s=60, firmware="ardupilot",
                    vehicle_type="submarine", serves="high", names=("sub1", "sub2"))
boats = VehicleClass("boat", 2, 5.0, speed_kn=8.0, dwell_s=20, firmware="px4", vehicle_type="surface_boat",
                     serves="low", endurance_nmi=300.0, names=("boat1", "boat2"))
generations = 60 if os.environ.get("MISSIONPLAN_QUICK") == "1" else 1500
scenario = Scenario(
    name="gulf", origin=GeoPoint(42.3, 4.3), area=area, obstacles=(rocks,), value_map=values,
    vehicle_classes=(subs, boats), seed=3,
    starts={"sub1": (1, 1), "sub2": (2, 1), "boat1": (1, 29), "boat2": (2, 29)},
    return_to_start=True, end_action="return", planner=PlannerParams(generations=generations, population=60, elite=5),
)
print(scenario.summary())
result = plan(scenario)
for v in result.vehicles:
    m = v.mission
    print(f"{v.name}: {v.detection_points} points, {v.path_nmi:.1f} nmi, {v.mission_time_h:.2f} h; "
          f"{len(m.items)} mission items for autopilot {m.autopilot.name}, z {m.items[1].z:g} m, "
          f"ends with {m.items[-1].command.name}")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out") / scenario.name
result.write(out)
print(f"wrote {out}")

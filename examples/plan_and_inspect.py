"""Plan a scenario from its TOML file, inspect each vehicle's route and time, write the files.

    python examples/plan_and_inspect.py [SCENARIO.toml] [OUT]     (defaults: examples/irregular.toml, out/<name>)

Does what `missionplan plan SCENARIO -o OUT` does, through the Python API.
MISSIONPLAN_QUICK=1 runs the GA for 60 generations instead of the scenario's (the tests use it).
"""

import os
import sys
from dataclasses import replace
from pathlib import Path

import missionplan

scenario_file = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name("irregular.toml")
scenario = missionplan.load_scenario(scenario_file)
if os.environ.get("MISSIONPLAN_QUICK") == "1":
    scenario = replace(scenario, planner=replace(scenario.planner, generations=60, population=30, elite=5))

result = missionplan.plan(scenario, quiet=False)  # progress on stderr
print(f"{scenario.name}: {len(result.layout.points)} detection points; {result.layout.coverage}")
for v in result.vehicles:
    cls = v.vehicle.vehicle_class
    detours = v.route.kinds.count("detour")
    print(f"{v.name:<6} {cls.name:<5} r={cls.detection_radius_nmi:g} nmi  {v.detection_points:3d} points  "
          f"{v.path_nmi:6.1f} nmi ({detours} detour vertices)  {v.mission_time_h:6.2f} h  "
          f"{len(v.mission.items)} mission items  {'ok' if v.feasible else 'EXCEEDS ENDURANCE'}")
    # route.order indexes the layout's points (local nmi); the scenario's frame converts them to WGS84.
    lon, lat = scenario.frame.xy_to_lonlat_array(result.layout.points[v.route.order[0]])[0]
    print(f"       first detection point {lat:.5f}, {lon:.5f}")
print(f"longest mission {result.longest_mission_time_h:.2f} h, longest path {result.longest_path_nmi:.1f} nmi, "
      f"total {result.total_path_nmi:.1f} nmi")

out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("out") / scenario.name
result.write(out)  # atomically: <vehicle>.plan/.waypoints, plan.geojson, summary.json, plan.png, convergence.png
print(f"wrote {out}")

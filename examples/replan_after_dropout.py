"""Re-plan after one vehicle drops out: the same area and layout rules, a smaller fleet.

    python examples/replan_after_dropout.py [OUT]     (default: out/rectangular-without-<vehicle>)

Scenario.with_fleet takes new vehicle classes; dataclasses.replace changes a class's count and names.
MISSIONPLAN_QUICK=1 runs the GA for 60 generations instead of the scenario's (the tests use it).
"""

import os
import sys
from dataclasses import replace
from pathlib import Path

import missionplan

scenario = missionplan.load_scenario(Path(__file__).with_name("rectangular.toml"))
if os.environ.get("MISSIONPLAN_QUICK") == "1":
    scenario = replace(scenario, planner=replace(scenario.planner, generations=60, population=30, elite=5))
before = missionplan.plan(scenario)

# The vehicle with the longest mission drops out; its class keeps the others, with their names.
lost = max(before.vehicles, key=lambda v: v.mission_time_h).vehicle
cls = lost.vehicle_class
keep = tuple(n for n in cls.vehicle_names() if n != lost.name)
if not keep:
    sys.exit(f"{lost.name} is the only vehicle of class {cls.name}: no one is left to search its water")
classes = [replace(c, count=len(keep), names=keep) if c is cls else c for c in scenario.vehicle_classes]
after = missionplan.plan(scenario.with_fleet(classes))

print(f"{lost.name} ({cls.name}) drops out of {scenario.name}")
for label, result in (("before", before), ("after", after)):
    times = ", ".join(f"{v.name} {v.mission_time_h:.1f} h" for v in result.vehicles)
    print(f"{label:<6} {len(result.vehicles)} vehicles, longest mission {result.longest_mission_time_h:.1f} h: {times}")
points = sum(v.detection_points for v in after.vehicles if v.vehicle.vehicle_class.name == cls.name)
print(f"{', '.join(keep)} now visit{'s' if len(keep) == 1 else ''} the {points} points of class {cls.name}")

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out") / f"{scenario.name}-without-{lost.name}"
after.write(out, plots=False)
print(f"wrote {out}")

"""Read exported mission files back, inspect them and convert them.

    python examples/read_exported_files.py [PLAN_FOLDER]

PLAN_FOLDER: an output of `missionplan plan`; without it, examples/rectangular.toml is planned into a
temporary folder first (MISSIONPLAN_QUICK=1: 60 GA generations).  Per vehicle: .plan and .waypoints
read back hold the same items; their geodesic length; the items its firmware receives (ArduPilot:
home at seq 0; PX4: none); a GeoJSON copy for GIS tools, in PLAN_FOLDER-geojson.
"""

import json
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

import missionplan
from missionplan.mission import MavCmd, wire_items


def table(mission):  # command, frame, params 1-7, autocontinue per item; NaN (yaw "unchanged") != NaN in ==
    return np.array([(i.command, i.frame, *i.params, i.autocontinue) for i in mission.items], dtype=float)


if len(sys.argv) > 1:
    folder = Path(sys.argv[1])
else:
    scenario = missionplan.load_scenario(Path(__file__).with_name("rectangular.toml"))
    if os.environ.get("MISSIONPLAN_QUICK") == "1":
        scenario = replace(scenario, planner=replace(scenario.planner, generations=60, population=30, elite=5))
    tmp = tempfile.TemporaryDirectory()  # removed when the script ends
    folder = missionplan.plan(scenario).write(Path(tmp.name) / scenario.name, plots=False)

summary = json.loads((folder / "summary.json").read_text())
geojson_folder = folder.with_name(folder.name + "-geojson")  # not inside: a plan folder holds only plan output
for v in summary["vehicles"]:
    plan = missionplan.read_mission(folder / v["files"]["plan"])  # firmware, fence, rally, speeds
    wpl = missionplan.read_mission(folder / v["files"]["waypoints"])  # items and home only
    same = np.array_equal(table(plan), table(wpl), equal_nan=True) and plan.home == wpl.home
    assert same, f"{v['name']}: .plan and .waypoints differ"
    length = missionplan.exported_path_nmi(plan)  # from home through every positioned item, on WGS84 geodesics
    wire = wire_items(plan)
    print(f"{v['name']}: {len(plan.items)} items, {len(plan.fence_polygons)} fence polygons, "
          f"{length:.1f} nmi of waypoints (summary: {v['path_nmi']:.1f}); on the wire {len(wire)} items, "
          f"seq 0 is {MavCmd(wire[0].command).name}")
    missionplan.write_mission(plan, geojson_folder / f"{v['name']}.geojson")  # one way: GeoJSON is not read back
print(f"read {len(summary['vehicles'])} vehicles' files in {folder}; GeoJSON copies in {geojson_folder}")

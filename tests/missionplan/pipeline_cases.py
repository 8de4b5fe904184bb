"""Scenarios the pipeline tests plan once per session (see conftest.py ``planned``).

``irregular``: examples/irregular.toml (four ArduSub submarines, two classes, three
obstacles, one common start, open routes ending in ``hold``).
``mixed``: built in Python, no TOML: a circular area with an islet, three ArduSub
submarines for the high-value water and three PX4 surface boats for the low-value water,
one start per vehicle, closed routes ending in ``return`` (RTL).
Both with fewer GA generations than Table 2: the properties checked do not depend on them.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from missionplan import GeoPoint, Obstacle, PlannerParams, Scenario, SeaArea, ValueMap, VehicleClass, load_scenario

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
QUICK = dict(generations=80, population=30, elite=5)


def quick(scenario: Scenario, **planner) -> Scenario:
    return replace(scenario, planner=replace(scenario.planner, **{**QUICK, **planner}))


def irregular() -> Scenario:
    return quick(load_scenario(EXAMPLES / "irregular.toml"))


def mixed_fleet() -> Scenario:
    area = SeaArea.from_circle((0.0, 0.0), 30.0)
    islet = Obstacle.from_vertices("islet", [(-4.0, -3.0), (5.0, -4.0), (6.0, 4.0), (-2.0, 5.0)])
    value_map = ValueMap.gaussian_hotspots(area.polygon.bounds, 1.0, [((-12.0, 10.0), 9.0, 1.0),
                                                                      ((14.0, -12.0), 8.0, 0.8)], background=0.1)
    subs = VehicleClass("sub", 3, 4.0, speed_kn=3.5, depth_m=20.0, dwell_s=30.5, firmware="ardupilot",
                        vehicle_type="submarine", serves="high", names=("sub1", "sub2", "sub3"))
    boats = VehicleClass("boat", 3, 6.0, speed_kn=6.0, altitude_m=0.0, dwell_s=10.0, firmware="px4",
                         vehicle_type="surface_boat", serves="low", endurance_nmi=400.0,
                         names=("boat1", "boat2", "boat3"))
    starts = {"sub1": (-2.0, -28.0), "sub2": (0.0, -28.5), "sub3": (2.0, -28.0),
              "boat1": (-3.0, 27.5), "boat2": (0.0, 28.0), "boat3": (3.0, 27.5)}
    return Scenario(name="mixed", origin=GeoPoint(-36.0, 152.5), area=area, obstacles=(islet,),
                    value_map=value_map, vehicle_classes=(subs, boats), starts=starts,
                    return_to_start=True, end_action="return", planner=PlannerParams(**QUICK), seed=7)


CASES = {"irregular": irregular, "mixed": mixed_fleet}

"""The judge behind the fault trials (dispatch_helpers.store_difference) is itself checked: it
accepts what a mock holds after a clean upload, of test missions and of the planner's own
missions on both firmwares, and it notices a change to any stored field of any item."""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dispatch import upload_fleet
from dispatch_helpers import FENCE, FIELDS, MISSION, RALLY, fleet_of, make_mission, plan_difference, store_difference
from missionplan import load_scenario
from missionplan.mission import Autopilot
from missionplan.missions import build_mission
from sitl_mocks import MockFleet

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
FAST = dict(adaptive=True, timeout=0.5, heartbeat_timeout=3.0)


class Frozen:
    """A snapshot of a mock's store that the judge can read like the mock, with one field changed."""

    def __init__(self, vehicle, store=None):
        self.flavour, self.home = vehicle.flavour, vehicle.home
        self.store = store if store is not None else {t: vehicle.mission_items(t) for t in (MISSION, FENCE, RALLY)}

    def mission_items(self, mission_type):
        return copy.deepcopy(self.store[mission_type])


def changed(value):
    if isinstance(value, float):
        return 0.5 if math.isnan(value) else (value + 0.01 if abs(value) < 1e4 else value * (1 + 1e-6))
    return value + 1


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_judge_notices_any_changed_field(flavour):
    autopilot = Autopilot.PX4 if flavour == "px4" else Autopilot.ARDUPILOT
    mission = make_mission(12, np.random.default_rng(5), autopilot=autopilot, fence=True, rally=2)
    with MockFleet(n=1, flavour=flavour, seed=3) as mocks:
        assert upload_fleet({"uuv1": mission}, fleet_of(mocks.vehicles), **FAST).ok
        snapshot = Frozen(mocks.vehicles[0])
    assert plan_difference(snapshot, mission) is None
    checked = 0
    for mission_type, items in snapshot.store.items():
        assert items, mission_type  # mission, fence and rally all hold something to change
        for k in range(len(items)):
            for key in FIELDS:
                store = copy.deepcopy(snapshot.store)
                store[mission_type][k][key] = changed(store[mission_type][k][key])
                diff = store_difference(Frozen(snapshot, store), mission, mission_type)
                assert diff is not None and key in diff, (mission_type, k, key, diff)
                checked += 1
        # one item too many or too few
        for store_items in (items[:-1], items + items[-1:]):
            diff = store_difference(Frozen(snapshot, {**snapshot.store, mission_type: store_items}), mission,
                                    mission_type)
            assert diff is not None and "items" in diff
    assert checked == len(FIELDS) * sum(len(v) for v in snapshot.store.values())


def test_the_judge_names_a_plan_judged_on_the_wrong_firmware():
    mission = make_mission(5, np.random.default_rng(1), autopilot=Autopilot.PX4)
    with MockFleet(n=1, flavour="ardupilot", seed=1) as mocks:
        with pytest.raises(AssertionError, match="px4 mission judged on a ardupilot vehicle"):
            plan_difference(mocks.vehicles[0], mission)


def planner_missions(firmware: str):
    """Missions as missionplan builds them (DO_CHANGE_SPEED, dwell holds, NaN yaw, fences of polygons
    or a circle, a rally point, each end action) on a short route from each vehicle's start."""
    out = {}
    for example, end in (("irregular", "surface"), ("irregular", "hold"), ("circular", "return")):
        scenario = load_scenario(EXAMPLES / f"{example}.toml")
        if firmware == "px4":
            classes = [replace(c, firmware="px4", vehicle_type="surface_boat", depth_m=0.0, altitude_m=0.0)
                       for c in scenario.vehicle_classes]
            scenario = scenario.with_fleet(classes)
        scenario = replace(scenario, end_action=end, return_to_start=end == "return")
        for vehicle in scenario.vehicles[:2]:
            x, y = vehicle.start
            path = [(x, y), (x + 2.0, y), (x + 2.0, y + 2.0), (x, y + 2.0)]
            out[f"{example[:3]}-{end}-{vehicle.name}"] = build_mission(
                scenario, vehicle, path, ["start", "detection", "detour", "detection"])
    return out


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_the_planners_missions_are_held_as_the_judge_expects(flavour):
    missions = planner_missions(flavour)
    commands = {int(i.command) for m in missions.values() for i in m.items}
    assert {16, 178} <= commands and (20 in commands) and (21 in commands or 17 in commands)
    assert any(m.fence_circles for m in missions.values()) and any(m.fence_polygons for m in missions.values())
    with MockFleet(n=len(missions), flavour=flavour, seed=2) as mocks:
        fleet = fleet_of(mocks.vehicles, list(missions))
        report = upload_fleet(missions, fleet, **FAST)
        assert report.ok, [v.line() for v in report.failed()]
        for name, mock in zip(missions, mocks.vehicles):
            assert plan_difference(mock, missions[name]) is None, (name, plan_difference(mock, missions[name]))

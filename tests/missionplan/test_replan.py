"""items.json and re-planning the rest of a search (missionplan.searchplan, missionplan.replan)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from missionplan import UserInputError
from missionplan.errors import MissionFileError, ScenarioError
from missionplan.files import read_mission
from missionplan.mission import MavCmd, MissionType, wire_items
from missionplan.replan import (REPLAN_PARAMS, PlannedRoute, ReplanRequest, Survivor, continuation, kept_prefix,
                                replan_remaining, route_path, share_out)
from missionplan.routing import RouteVehicle, RoutingProblem, leg_is_clear, solve_routes
from missionplan.scenario import PlannerParams, VehicleClass
from missionplan.searchplan import load_search_plan

QUICK = replace(REPLAN_PARAMS, generations=60, population=30, elite=5)


def test_items_json_maps_each_item_to_the_point_at_its_position(planned):
    for name, (scenario, result, folder) in planned.items():
        sp = load_search_plan(folder)
        points = np.asarray(result.layout.points)
        assert sorted(p for v in sp.vehicles for p in v.points) == list(range(len(points)))
        for v in sp.vehicles:
            mission = read_mission(folder / f"{v.name}.plan")  # the file, read back on its own
            assert len(v.item_points) == len(mission.items)
            dwell = scenario.vehicle(v.name).vehicle_class.dwell_s
            for item, p in zip(mission.items, v.item_points):
                if p is None:
                    assert not (item.command == MavCmd.NAV_WAYPOINT and item.param1 > 0)  # only points hold
                    continue
                lat, lon = scenario.frame.to_latlon(*points[p])
                assert item.command == MavCmd.NAV_WAYPOINT and item.param1 >= dwell
                assert abs(item.x - float(lat)) < 1e-7 and abs(item.y - float(lon)) < 1e-7


def _halfway(sp, lost: str):
    """Each vehicle has searched the first half of its points; ``lost`` is gone."""
    searched, survivors = set(), []
    for v in sp.vehicles:
        pts = v.points
        k = len(pts) // 2
        searched |= set(pts[:k])
        if v.name != lost:
            survivors.append(Survivor(v.name, v.vehicle_class.name, tuple(sp.points[pts[k - 1]]), 1.5, 1000.0))
    return searched, survivors


def test_a_lost_vehicles_points_go_to_its_class_and_every_point_once(planned):
    scenario, result, folder = planned["irregular"]
    sp = load_search_plan(folder)
    searched, survivors = _halfway(sp, "uuv1")
    remaining = tuple(p for p in range(sp.n_points) if p not in searched)
    res = replan_remaining(ReplanRequest(sp, tuple(survivors), remaining), QUICK)
    routed = [p for r in res.routes for p in r.points]
    assert sorted(routed) == sorted(remaining) and not res.unassigned
    serves = {c.name: c.serves for c in scenario.vehicle_classes}
    for r in res.routes:
        cls = sp.vehicle(r.vehicle).vehicle_class.name
        assert all(sp.value_class[p] == serves[cls] for p in r.points)
    lost_left = set(sp.vehicle("uuv1").points) - searched
    assert lost_left <= set(res.route("uuv2").points)
    obstacles = [o.polygon for o in scenario.obstacles]
    for r, s in zip(res.routes, survivors):
        path = np.asarray(r.path_xy)
        assert tuple(path[0]) == pytest.approx(s.start)
        legs = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
        assert r.length_nmi == pytest.approx(legs + s.lead_nmi, rel=1e-9)
        cls = sp.vehicle(r.vehicle).vehicle_class
        assert r.time_h == pytest.approx(r.length_nmi / cls.speed_kn + len(r.points) * cls.dwell_s / 3600, rel=1e-9)
        assert all(leg_is_clear(a, b, obstacles) for a, b in zip(path[:-1], path[1:]))


def test_stand_ins_take_water_left_without_its_class(planned):
    scenario, result, folder = planned["irregular"]
    sp = load_search_plan(folder)
    searched, survivors = _halfway(sp, "uuv1")
    wide = [s for s in survivors if s.vehicle_class == "wide"]  # uuv2 is gone too
    remaining = tuple(p for p in range(sp.n_points) if p not in searched)
    high = {p for p in remaining if sp.value_class[p] == "high"}
    shares, unassigned = share_out(sp, wide, remaining)
    assert set(unassigned) == high  # no stand-ins in the plain scenario
    water = sp.water_only_in(unassigned, [p for p in range(sp.n_points) if p not in high])
    assert water.area > 0 and water.within(sp.water.buffer(1e-6))
    classes = tuple(replace(c, stands_in_for=("fine",)) if c.name == "wide" else c for c in sp.classes)
    stood = replace(sp, classes=classes)
    res = replan_remaining(ReplanRequest(stood, tuple(wide), remaining), QUICK)
    assert not res.unassigned and sorted(p for r in res.routes for p in r.points) == sorted(remaining)


def test_a_vehicle_with_a_long_lead_gets_less_to_do(planned):
    _, _, folder = planned["irregular"]
    sp = load_search_plan(folder)
    low = tuple(p for p in range(sp.n_points) if sp.value_class[p] == "low")
    start = tuple(sp.points[low[0]])
    near = Survivor("uuv3", "wide", start, 0.0)
    far = Survivor("uuv4", "wide", start, 150.0)  # 37 h at 4 kn before it can begin
    res = replan_remaining(ReplanRequest(sp, (near, far), low), QUICK)
    assert len(res.route("uuv4").points) < len(res.route("uuv3").points)
    assert res.route("uuv4").time_h >= 150.0 / 4.0


def test_continuation_keeps_the_items_up_to_the_one_it_heads_for(planned):
    scenario, result, folder = planned["irregular"]
    sp = load_search_plan(folder)
    held = result.vehicle("uuv3").mission
    held_points = sp.vehicle("uuv3").item_points
    route = PlannedRoute("uuv3", tuple(sp.vehicle("uuv4").points[:5]))
    start = tuple(result.layout.points[held_points[6]])
    new, points = continuation(sp, "uuv3", held, held_points, 6, route, start)
    assert kept_prefix(held, 6) == 7 and new.current_item == 6
    sent, kept = wire_items(new, MissionType.MISSION), wire_items(held, MissionType.MISSION)
    assert [(w.command, w.x, w.y, w.z, w.param1) for w in sent[:8]] == [(w.command, w.x, w.y, w.z, w.param1)
                                                                         for w in kept[:8]]
    assert points[:7] == held_points[:7]
    tail = [(it, p) for it, p in zip(new.items[7:], points[7:]) if p is not None]
    assert [p for _, p in tail] == list(route.points)
    for it, p in tail:
        lat, lon = scenario.frame.to_latlon(*result.layout.points[p])
        assert abs(it.x - float(lat)) < 1e-9 and abs(it.y - float(lon)) < 1e-9
    assert (new.fence_polygons, new.rally_points, new.home) == (held.fence_polygons, held.rally_points, held.home)


def test_continuation_goes_on_before_the_end_action(planned):
    scenario, result, folder = planned["mixed"]  # closed routes ending in RTL
    sp = load_search_plan(folder)
    held = result.vehicle("boat1").mission
    assert held.items[-1].command == MavCmd.NAV_RETURN_TO_LAUNCH
    last = len(held.items) - 1
    extra = PlannedRoute("boat1", tuple(sp.vehicle("boat2").points[:3]))
    new, points = continuation(sp, "boat1", held, sp.vehicle("boat1").item_points, last, extra,
                               start=tuple(result.layout.points[sp.vehicle("boat1").points[-1]]))
    keep = kept_prefix(held, last)
    assert held.items[keep - 1].command == MavCmd.NAV_WAYPOINT  # the RTL is not kept ...
    assert new.items[-1].command == MavCmd.NAV_RETURN_TO_LAUNCH  # ... it ends the new mission
    assert [p for p in points[keep:] if p is not None] == list(extra.points)
    nothing, _ = continuation(sp, "boat1", held, sp.vehicle("boat1").item_points, last, PlannedRoute("boat1", ()))
    assert nothing.items[-1].command == MavCmd.NAV_RETURN_TO_LAUNCH and len(nothing.items) == keep + 1


def test_the_router_counts_a_lead_and_refuses_it_on_closed_routes():
    pts = np.array([[float(x), float(y)] for x in range(0, 20, 4) for y in range(0, 20, 4)])
    vehicles = (RouteVehicle("a", (0.0, 0.0)), RouteVehicle("b", (0.0, 0.0), lead_nmi=40.0))
    params = PlannerParams(generations=60, population=30, elite=5, decomposition="joint")
    res = solve_routes(RoutingProblem(pts, vehicles, objective="distance"), params, seed=1)
    a, b = res.route("a"), res.route("b")
    assert len(b.order) < len(a.order)
    assert b.cost == pytest.approx(b.length_nmi + 40.0) and b.time_h == pytest.approx((b.length_nmi + 40.0) / 4.0)
    with pytest.raises(UserInputError, match="open routes"):
        RoutingProblem(pts, vehicles, closed=True)
    with pytest.raises(UserInputError, match="lead_nmi"):
        RouteVehicle("c", (0.0, 0.0), lead_nmi=-1.0)


def test_stands_in_for_is_checked(planned):
    scenario = planned["irregular"][0]
    fine, wide = scenario.vehicle_classes
    with pytest.raises(ScenarioError, match="not another vehicle class") as exc:
        scenario.with_fleet([fine, replace(wide, stands_in_for=("coarse",))])
    assert exc.value.key == "vehicle_classes.wide.stands_in_for"
    with pytest.raises(ScenarioError, match="cannot stand in for wide"):
        scenario.with_fleet([replace(fine, stands_in_for=("wide",)), wide])
    with pytest.raises(ScenarioError, match="not one string"):
        VehicleClass("x", 1, 5.0, stands_in_for="wide")
    assert scenario.with_fleet([fine, replace(wide, stands_in_for=("fine",))]).vehicle_classes[1].stands_in_for == (
        "fine",)


def test_a_damaged_items_json_is_one_clear_error(planned, tmp_path):
    _, _, folder = planned["irregular"]
    data = json.loads((folder / "items.json").read_text())
    data["vehicles"][1]["item_points"][3] = 10_000
    (tmp_path / "items.json").write_text(json.dumps(data))
    with pytest.raises(MissionFileError) as exc:
        load_search_plan(tmp_path)
    assert exc.value.key == "vehicles[1].item_points[3]" and "items.json" in str(exc.value)
    (tmp_path / "items.json").write_text("{")
    with pytest.raises(MissionFileError, match="not valid JSON"):
        load_search_plan(tmp_path)
    sp = load_search_plan(folder)
    assert math.isfinite(sp.covered_fraction(range(sp.n_points))) and sp.covered_fraction(range(sp.n_points)) > 0.999


def test_a_route_without_a_path_gets_the_path_the_router_flies(planned):
    """A policy's route that brings only its points is flown as the router would fly it: the
    router's own path and kinds (detours around the islands included), from the same start."""
    scenario, result, folder = planned["irregular"]
    sp = load_search_plan(folder)
    searched, survivors = _halfway(sp, "uuv1")
    remaining = tuple(p for p in range(sp.n_points) if p not in searched)
    res = replan_remaining(ReplanRequest(sp, tuple(survivors), remaining), QUICK)
    detours = 0
    for r in res.routes:
        path, kinds = route_path(sp, replace(r, path_xy=None, kinds=None), r.path_xy[0])
        assert kinds == r.kinds and np.array_equal(path, np.asarray(r.path_xy))
        assert [k for k in kinds if k == "detection"] == ["detection"] * len(r.points)
        detours += kinds.count("detour")
    assert detours > 0  # the case is worth something only if some leg goes round an island


def test_a_vehicle_holding_nothing_gets_the_mission_a_plan_would_give_it(planned):
    """A stand-in (idle in the plan) holds no items: its first mission is the one build_mission
    writes for a vehicle of its class starting where it is, with a planned sibling's fence."""
    from missionplan.missions import build_mission
    from missionplan.replan import first_mission, stand_in_shell

    scenario, result, folder = planned["irregular"]
    sp = load_search_plan(folder)
    sibling = result.vehicle("uuv4").mission
    shell = stand_in_shell(sp, "uuv3", sibling)
    assert shell.items == () and kept_prefix(shell, 0) == 0
    assert (shell.fence_polygons, shell.fence_circles) == (sibling.fence_polygons, sibling.fence_circles)
    here = tuple(float(c) for c in result.layout.points[sp.vehicle("uuv4").points[3]] + (0.4, -0.3))
    route = PlannedRoute("uuv3", tuple(sp.vehicle("uuv4").points[4:9]))
    mission, points = continuation(sp, "uuv3", shell, (), 0, route, here)
    path, kinds = route_path(sp, route, here)
    vehicle = replace(scenario.vehicle("uuv3"), start=tuple(path[0]))
    expected = build_mission(scenario, vehicle, path, kinds, fence=(sibling.fence_polygons, sibling.fence_circles))

    def rows(m):
        return [(int(it.command), int(it.frame), it.param1, it.param2, it.param3, it.x, it.y, it.z) for it in m.items]

    assert rows(mission) == rows(expected) and mission.current_item == 0
    assert (mission.home, mission.rally_points, mission.autopilot) == (expected.home, expected.rally_points,
                                                                       expected.autopilot)
    assert math.dist(path[0], here) < 1e-9  # it sets out from where it is (in open water here)
    # the item -> point map: the route's points, in order, at their items' positions
    assert [p for p in points if p is not None] == list(route.points) and len(points) == len(mission.items)
    for it, p in zip(mission.items, points):
        if p is not None:
            lat, lon = scenario.frame.to_latlon(*result.layout.points[p])
            assert abs(it.x - float(lat)) < 1e-9 and abs(it.y - float(lon)) < 1e-9
    # without a sibling of its class: the sea area and the obstacles as they are
    bare = stand_in_shell(sp, "uuv3")
    assert len(bare.fence_polygons) == 1 + len(sp.obstacles) and bare.fence_polygons[0].inclusion

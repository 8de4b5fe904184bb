"""One hundred vehicles in one plan (three classes, ArduPilot and PX4, one start each, endurance),
uploaded concurrently by `dispatch upload` to a hundred mock vehicles served in this process on
127.0.0.1, every one judged by what it holds (examples/fleet100.toml is the same at full size)."""

from __future__ import annotations

import contextlib
import json
import math

from dispatch.cli import main
from missionplan import GeoPoint, PlannerParams, Scenario, SeaArea, ValueMap, VehicleClass, plan
from missionplan.files import read_plan
from sitl_mocks import MockVehicle
from sitl_mocks.loop import EventLoop

from dispatch_helpers import plan_difference

N_AP, N_PX4, N_WIDE = 30, 20, 50
SIDE = 40.0  # nmi


def hundred_vehicle_scenario() -> Scenario:
    area = SeaArea.from_vertices([(0.0, 0.0), (0.0, SIDE), (SIDE, SIDE), (SIDE, 0.0)])
    value_map = ValueMap.gaussian_hotspots(area.polygon.bounds, 1.0, [((10.0, 30.0), 8.0, 1.0),
                                                                      ((30.0, 10.0), 7.0, 0.9)], background=0.1)
    names = [f"v{k + 1:03d}" for k in range(N_AP + N_PX4 + N_WIDE)]
    ap = VehicleClass("fine_ap", N_AP, 1.5, speed_kn=4.0, depth_m=30.0, dwell_s=30.0, firmware="ardupilot",
                      serves="high", endurance_nmi=300.0, names=tuple(names[:N_AP]))
    px4 = VehicleClass("fine_px4", N_PX4, 1.5, speed_kn=3.5, depth_m=30.0, dwell_s=30.0, firmware="px4",
                       serves="high", endurance_nmi=250.0, names=tuple(names[N_AP:N_AP + N_PX4]))
    wide = VehicleClass("wide", N_WIDE, 2.0, speed_kn=5.0, depth_m=50.0, dwell_s=30.0, firmware="ardupilot",
                        serves="low", endurance_nmi=400.0, names=tuple(names[N_AP + N_PX4:]))
    fine = N_AP + N_PX4
    # the fine vehicles start along the north edge, the wide ones along the west edge
    starts = {n: (0.5 + k * (SIDE - 1) / (fine - 1), SIDE - 0.5) for k, n in enumerate(names[:fine])}
    starts.update({n: (0.5, 0.5 + k * (SIDE - 1) / (N_WIDE - 1)) for k, n in enumerate(names[fine:])})
    return Scenario(name="hundred", origin=GeoPoint(19.5, 114.5), area=area, obstacles=(), value_map=value_map,
                    vehicle_classes=(ap, px4, wide), starts=starts, planner=PlannerParams(generations=40, population=20,
                                                                                         elite=2), seed=3)


def test_a_hundred_vehicles_are_planned_and_uploaded_concurrently_in_one_process(tmp_path, capsys):
    scenario = hundred_vehicle_scenario()
    result = plan(scenario)
    out = result.write(tmp_path / "plan", plots=False)
    assert len(result.vehicles) == 100
    # every vehicle from its own start, the firmware of its class, within its endurance
    for vp in result.vehicles:
        mission = read_plan(out / f"{vp.name}.plan")
        start = scenario.frame.to_latlon(*scenario.starts[vp.name])
        assert math.isclose(mission.home[0], start[0], abs_tol=1e-7) and math.isclose(mission.home[1], start[1],
                                                                                       abs_tol=1e-7)
        assert mission.autopilot == (12 if vp.vehicle.vehicle_class.firmware == "px4" else 3)
        assert vp.path_nmi <= vp.vehicle.vehicle_class.endurance_nmi
    loop = EventLoop(name="hundred-mocks")
    loop.start()
    with contextlib.ExitStack() as stack:
        stack.callback(loop.stop)
        mocks, lines = {}, ["[gcs]", "system_id = 255", ""]
        for k, vp in enumerate(result.vehicles):
            cls = vp.vehicle.vehicle_class
            lat, lon = vp.mission.home[:2]
            mock = stack.enter_context(MockVehicle(system_id=k + 1, port=0, flavour=cls.firmware, seed=k, loop=loop,
                                                   home=(lat, lon, 0.0)))
            mocks[vp.name] = mock
            lines += [f"[vehicles.{vp.name}]", f'connection = "{mock.connection}"', f"system_id = {k + 1}", ""]
        fleet = tmp_path / "fleet.toml"
        fleet.write_text("\n".join(lines))
        report = tmp_path / "report.json"
        # bounded: every transfer has its own overall budget (a few seconds at these sizes)
        status = main(["upload", str(out), "--fleet", str(fleet), "--report", str(report)])
        printed = capsys.readouterr().out
        assert status == 0, printed[-2000:]
        assert "all 100 vehicles verified" in printed
        # what each mock holds, judged from the plan's own files
        for vp in result.vehicles:
            assert plan_difference(mocks[vp.name], read_plan(out / f"{vp.name}.plan")) is None, vp.name
    rows = json.loads(report.read_text())["vehicles"]
    assert len(rows) == 100 and all(r["verified"] for r in rows)

"""Flying mock fleets for the live-operation tests, and judging what they flew without dispatch.

The judge reads only what the mocks recorded (``--record``: the positions where each vehicle reached
an item, the missions it accepted) and the scenario: coverage is a 0.25-nmi grid over the open water,
each sample within the detection radius of the class of a vehicle that reached an item near it.
"""

from __future__ import annotations

import contextlib
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import shapely

from dispatch import Fleet, VehicleLink
from dispatch.live import OperationSettings
from missionplan import plan
from missionplan.replan import REPLAN_PARAMS, replan_remaining
from missionplan.scenario import scenario_from_dict
from missionplan.units import knots_to_mps
from sitl_mocks import MockVehicle
from sitl_mocks.loop import EventLoop
from sitl_mocks.recorder import read_record

# 37 detection points: two 4-nmi "fine" vehicles on the high-value water, two 6-nmi "wide" ones on
# the rest (who may stand in for "fine"); missions of 15-25 h at 4 kn.
SMALL = """
name = "small"
seed = 1
[origin]
lat = 19.5
lon = 114.5
[area]
polygon = [[0.0, 0.0], [0.0, 40.0], [50.0, 40.0], [50.0, 0.0]]
[[obstacles]]
name = "rock"
polygon = [[20, 15], [30, 15], [25, 25]]
[value_map]
cell_size = 1.0
[value_map.generator]
kind = "gaussian"
background = 0.1
[[value_map.generator.hotspots]]
center = [12.0, 30.0]
sigma = 8.0
weight = 1.0
[subregions]
nx = 2
ny = 2
[[vehicle_classes]]
name = "fine"
count = 2
names = ["uuv1", "uuv2"]
detection_radius_nmi = 4.0
speed_kn = 4.0
depth_m = 30.0
endurance_nmi = 1500.0
dwell_s = 120.0
firmware = "FIRMWARE"
serves = "high"
[[vehicle_classes]]
name = "wide"
count = 2
names = ["uuv3", "uuv4"]
detection_radius_nmi = 6.0
speed_kn = 4.0
depth_m = 50.0
endurance_nmi = 1500.0
dwell_s = 120.0
firmware = "FIRMWARE"
serves = "low"
stands_in_for = ["fine"]
[start]
position = [1.0, 1.0]
[planner]
generations = 60
population = 30
elite = 5
"""
RADIUS = {1: 4.0, 2: 4.0, 3: 6.0, 4: 6.0}  # by system id (uuvN is system id N)
SCALE = 80_000.0  # simulated seconds per wall second: a 25-hour mission in 1.1 s
HEARTBEAT_S = 0.25  # the mocks' heartbeat period: a vehicle silent for 1 s has missed four
FAST = OperationSettings(silence_s=1.0, stall_s=1.0, mode_s=0.8)
QUICK = replace(REPLAN_PARAMS, generations=60, population=30, elite=5)
LINK = dict(timeout=0.3, retries=4, adaptive=True, heartbeat_timeout=2.0)


def quick_policy(request):
    return replan_remaining(request, QUICK)


def small_scenario(firmware: str = "ardupilot"):
    return scenario_from_dict(tomllib.loads(SMALL.replace("FIRMWARE", firmware)), "small.toml")


def plan_small(folder: Path, firmware: str = "ardupilot") -> Path:
    out = folder / f"plan-{firmware}"
    plan(small_scenario(firmware)).write(out, plots=False)
    return out


@contextlib.contextmanager
def flying_fleet(plan_dir: Path, record_dir: Path, *, schedule=(), flavour: str = "ardupilot", scale: float = SCALE,
                 per_vehicle: dict | None = None):
    """Four mock vehicles at the plan's starts (arming as their firmware wants), recording what they fly."""
    from missionplan.searchplan import load_search_plan

    sp = load_search_plan(plan_dir)
    loop = EventLoop("live-test")
    loop.start()
    mocks = []
    try:
        for i, v in enumerate(sp.vehicles):
            lat, lon = sp.frame.to_latlon(*v.start)
            # the class's speed is the vehicle's own (ArduSub drives at WPNAV_SPEED, not DO_CHANGE_SPEED)
            opts = dict(system_id=i + 1, port=0, flavour=flavour, home=(float(lat), float(lon), 0.0), time_scale=scale,
                        loop=loop, arming_required=True, schedule=schedule, record_dir=record_dir, seed=i,
                        heartbeat_period_s=HEARTBEAT_S, cruise_speed_mps=knots_to_mps(v.vehicle_class.speed_kn))
            opts.update((per_vehicle or {}).get(i + 1, {}))
            mocks.append(MockVehicle(**opts).start())
        yield mocks, Fleet(tuple(VehicleLink(f"uuv{m.system_id}", m.connection, m.system_id) for m in mocks))
    finally:
        for m in mocks:
            m.stop()
        loop.stop()


@dataclass
class Flown:
    """What one vehicle's record says."""

    system_id: int
    reached: list = field(default_factory=list)  # (t, seq, (x, y)) in local nmi
    missions: list = field(default_factory=list)  # (t, [(seq, command, lat_e7, lon_e7), ...])
    events: list = field(default_factory=list)  # (t, what)


def read_flights(record_dir: Path, frame) -> dict[int, Flown]:
    out = {}
    for path in sorted(Path(record_dir).glob("vehicle-*.jsonl")):
        system_id = int(path.stem.split("-")[1])
        f = out[system_id] = Flown(system_id)
        for r in read_record(path):
            if r["kind"] == "reached":
                xy = frame.lonlat_to_xy_array(np.array([[r["lon"], r["lat"]]]))[0]
                f.reached.append((r["t"], r["seq"], (float(xy[0]), float(xy[1]))))
            elif r["kind"] == "mission":
                f.missions.append((r["t"], [tuple(it) for it in r["items"]]))
            elif r["kind"] == "event":
                f.events.append((r["t"], r["what"]))
    return out


def visits(points: np.ndarray, flights: dict[int, Flown], tol_nmi: float = 1e-3) -> dict[int, list[int]]:
    """Detection point -> the system ids that reached an item at it, in the order they did."""
    out: dict[int, list[tuple[float, int]]] = {}
    for f in flights.values():
        before = None
        for t, _, xy in f.reached:
            if before is not None and math.dist(before, xy) <= tol_nmi:
                continue  # two items at one place (a last waypoint and the loiter there): one visit
            before = xy
            d = np.hypot(points[:, 0] - xy[0], points[:, 1] - xy[1])
            j = int(np.argmin(d))
            if d[j] <= tol_nmi:
                out.setdefault(j, []).append((t, f.system_id))
    return {j: [s for _, s in sorted(v)] for j, v in out.items()}


def water_grid(water, step: float) -> np.ndarray:
    """Cell centres of a ``step`` grid over ``water``'s bounds that lie in the water, (n, 2)."""
    x0, y0, x1, y1 = water.bounds
    gx, gy = np.meshgrid(np.arange(x0 + step / 2, x1, step), np.arange(y0 + step / 2, y1, step))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    return grid[shapely.contains_xy(water, grid[:, 0], grid[:, 1])]


def water_covered(scenario, flights: dict[int, Flown], radius=RADIUS, step: float = 0.25) -> float:
    """Share of a grid over the open water within a vehicle's detection radius of a place where it reached an item."""
    grid = water_grid(scenario.water, step)
    covered = np.zeros(len(grid), dtype=bool)
    for f in flights.values():
        for _, _, xy in f.reached:
            covered |= np.hypot(grid[:, 0] - xy[0], grid[:, 1] - xy[1]) <= radius[f.system_id] + 1e-9
    return float(covered.mean())


def mission_points(points: np.ndarray, items, frame) -> set[int]:
    """The detection points among the positions of a recorded mission's items."""
    lonlat = frame.xy_to_lonlat_array(points)
    wire = {(int(round(lat * 1e7)), int(round(lon * 1e7))): j for j, (lon, lat) in enumerate(lonlat)}
    return {wire[(x, y)] for _, command, x, y in items if command == 16 and (x, y) in wire}

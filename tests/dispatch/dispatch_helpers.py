"""Missions to upload, and an independent check of what a mock vehicle holds.

``holds_plan`` reads the mock's own store (``MockVehicle.mission_items``) and
computes the expected wire values here (round(deg * 1e7), the firmware's seq
numbering), so it does not rely on dispatch's read-back or its comparison.
"""

from __future__ import annotations

import math

import numpy as np

from dispatch import Fleet, VehicleLink
from missionplan.mission import Autopilot, FencePolygon, Mission, MissionItem


def make_mission(n_items: int, rng: np.random.Generator, *, autopilot: int = Autopilot.ARDUPILOT,
                 fence: bool = False, rally: int = 0, origin=(20.0, 115.0)) -> Mission:
    """A lawnmower-like survey: NAV_WAYPOINTs at depth, a speed change, a timed loiter at the end."""
    lat0 = origin[0] + rng.uniform(-0.5, 0.5)
    lon0 = origin[1] + rng.uniform(-0.5, 0.5)
    items = [MissionItem(command=178, frame=2, param1=1.0, param2=float(rng.uniform(1.0, 2.5)), param3=-1.0)]
    for i in range(n_items - 2):
        row, col = divmod(i, 20)
        items.append(MissionItem(command=16, frame=3, param1=float(rng.integers(0, 4)),
                                 x=lat0 + row * 1e-3 + rng.uniform(-1e-5, 1e-5),
                                 y=lon0 + (col if row % 2 == 0 else 19 - col) * 1.2e-3,
                                 z=-float(np.round(rng.uniform(5.0, 60.0), 2))))
    items.append(MissionItem(command=19, frame=3, param1=30.0, x=lat0, y=lon0, z=-5.0))
    polygons = ()
    if fence:
        polygons = (FencePolygon(True, ((lat0 - 0.01, lon0 - 0.01), (lat0 - 0.01, lon0 + 0.05),
                                        (lat0 + 0.05, lon0 + 0.05), (lat0 + 0.05, lon0 - 0.01))),)
    rally_points = tuple((lat0 + 0.001 * k, lon0 - 0.001 * k, 0.0) for k in range(rally))
    return Mission(items=tuple(items), home=(lat0, lon0, 0.0), autopilot=autopilot, fence_polygons=polygons,
                   rally_points=rally_points)


def fleet_of(mock_vehicles, names=None, **kw) -> Fleet:
    names = names or [f"uuv{k + 1}" for k in range(len(mock_vehicles))]
    return Fleet(tuple(VehicleLink(n, v.connection, v.system_id, **kw) for n, v in zip(names, mock_vehicles)))


def holds_plan(vehicle, mission: Mission) -> bool:
    """True when the mock's store equals ``mission`` as its firmware keeps it."""
    got = vehicle.mission_items(0)
    offset = 1 if int(mission.autopilot) == Autopilot.ARDUPILOT else 0
    if len(got) != len(mission.items) + offset:
        return False
    for k, item in enumerate(mission.items):
        g = got[k + offset]
        if g["seq"] != k + offset or g["command"] != int(item.command):
            return False
        if int(item.frame) != 2:
            if g["x"] != round(item.x * 1e7) or g["y"] != round(item.y * 1e7):
                return False
        if int(item.frame) != 2 and not math.isclose(g["z"], item.z, abs_tol=0.011):
            return False
    fence = vehicle.mission_items(1)
    vertices = [v for p in mission.fence_polygons for v in p.vertices]
    if vertices and [(f["x"], f["y"]) for f in fence] != [(round(a * 1e7), round(b * 1e7)) for a, b in vertices]:
        return False
    return True

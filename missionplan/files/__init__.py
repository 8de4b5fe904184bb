"""Mission files: QGroundControl .plan, QGC WPL 110 (.waypoints / .txt) and GeoJSON (output only).

:func:`read_mission` and :func:`write_mission` pick the format from the file
extension.  Every reader raises :class:`~missionplan.errors.MissionFileError`
naming the file and the key or line; every writer writes atomically.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..errors import MissionFileError, UserInputError
from ..mission import Autopilot, MavCmd, MavType, Mission
from .geojson import feature, feature_collection, mission_geojson, write_geojson
from .plan import plan_json, plan_text, read_plan, write_plan
from .wpl import read_wpl, wpl_text, write_wpl

PLAN_SUFFIXES = (".plan",)
WPL_SUFFIXES = (".waypoints", ".txt")
GEOJSON_SUFFIXES = (".geojson",)


def _suffix(path: Path) -> str:
    return path.suffix.lower()


def read_mission(path: str | Path) -> Mission:
    """Reads a .plan or WPL (.waypoints / .txt) file, chosen by extension."""
    path = Path(path)
    suffix = _suffix(path)
    if suffix in PLAN_SUFFIXES:
        return read_plan(path)
    if suffix in WPL_SUFFIXES:
        return read_wpl(path)
    if suffix in GEOJSON_SUFFIXES:
        raise MissionFileError("GeoJSON is an output format only (it cannot hold a mission's params); "
                               "read the .plan or .waypoints file instead", file=path)
    raise MissionFileError(f"unknown mission file extension {path.suffix!r} (use .plan, .waypoints or .txt)",
                           file=path)


def write_mission(mission: Mission, path: str | Path) -> None:
    """Writes a .plan, WPL (.waypoints / .txt) or .geojson file, chosen by extension (atomically)."""
    path = Path(path)
    suffix = _suffix(path)
    if suffix in PLAN_SUFFIXES:
        write_plan(mission, path)
    elif suffix in WPL_SUFFIXES:
        write_wpl(mission, path)
    elif suffix in GEOJSON_SUFFIXES:
        write_geojson(mission, path)
    else:
        raise MissionFileError(
            f"unknown mission file extension {path.suffix!r} (use .plan, .waypoints, .txt or .geojson)", file=path)


def _kind(path: Path) -> str:
    suffix = _suffix(path)
    return "plan" if suffix in PLAN_SUFFIXES else "wpl" if suffix in WPL_SUFFIXES else "geojson"


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _speed_item(mission: Mission) -> tuple[int, float] | None:
    """(1-based item number, m/s) of the mission's first DO_CHANGE_SPEED, if any."""
    for n, item in enumerate(mission.items, start=1):
        if int(item.command) == MavCmd.DO_CHANGE_SPEED and item.param2 > 0:
            return n, float(item.param2)
    return None


def _wpl_cruise_speed(mission: Mission) -> float:
    """The cruise speed a conversion back from WPL would assume (see convert_mission)."""
    from .plan import QGC_DEFAULT_CRUISE_SPEED

    speed = _speed_item(mission)
    return speed[1] if speed is not None else QGC_DEFAULT_CRUISE_SPEED


def convert_mission(mission: Mission, source: str | Path, target: str | Path, *, firmware: int | None = None,
                    vehicle_type: int | None = None, cruise_speed_mps: float | None = None
                    ) -> tuple[Mission, list[str]]:
    """The mission to write to ``target``, and what the conversion assumed or left out, in words.

    A WPL file holds no firmware, vehicle type, speeds, geofence or rally points: read from
    one, the mission is ArduPilot's (the WPL convention), for a generic vehicle, with the
    speed of its first DO_CHANGE_SPEED (else QGroundControl's default).  ``firmware``,
    ``vehicle_type`` and ``cruise_speed_mps`` set them instead; a format that cannot hold
    one of them refuses it (UserInputError).
    """
    source, target = Path(source), Path(target)
    src, dst = _kind(source), _kind(target)
    given = {"--firmware": firmware, "--vehicle-type": vehicle_type, "--cruise-speed": cruise_speed_mps}
    holds = {"plan": set(given), "geojson": {"--firmware", "--vehicle-type"}, "wpl": set()}[dst]
    what = {"--firmware": "a firmware", "--vehicle-type": "a vehicle type", "--cruise-speed": "a cruise speed"}
    for option, value in given.items():
        if value is not None and option not in holds:
            raise UserInputError(f"a {target.suffix} file cannot hold {what[option]}; write a .plan"
                                 + (" or .geojson" if option != "--cruise-speed" else ""), key=option)
    notes: list[str] = []
    if src == "wpl" and dst != "wpl":
        assumed = []
        if firmware is None:
            assumed.append("firmwareType 3 (ArduPilot, the WPL convention; --firmware to choose)")
        if vehicle_type is None:
            assumed.append("vehicleType 0 (generic; --vehicle-type to choose)")
        if dst == "plan" and cruise_speed_mps is None:
            speed = _speed_item(mission)
            if speed is not None:
                cruise_speed_mps = speed[1]
                assumed.append(f"cruiseSpeed {speed[1]:g} m/s (from the DO_CHANGE_SPEED at item {speed[0]}; "
                               "--cruise-speed to choose)")
            else:
                from .plan import QGC_DEFAULT_CRUISE_SPEED

                assumed.append(f"cruiseSpeed {QGC_DEFAULT_CRUISE_SPEED:g} m/s (QGroundControl's default; "
                               "--cruise-speed to choose)")
        holds_nothing = "firmware, vehicle type, speeds, geofence or rally points"
        says = f"{target.name} says " + ", ".join(assumed) + "; it has" if assumed else f"{target.name} has"
        notes.append(f"{source.name} is a WPL file, which holds no {holds_nothing}: {says} no geofence and no "
                     "rally points")
    if dst == "wpl" and src != "wpl":
        lost = []
        fence = [_count(len(mission.fence_polygons), "polygon")] * bool(mission.fence_polygons) + \
                [_count(len(mission.fence_circles), "circle")] * bool(mission.fence_circles)
        if fence:
            lost.append(f"the geofence ({', '.join(fence)})")
        if mission.rally_points:
            lost.append(_count(len(mission.rally_points), "rally point"))
        if int(mission.autopilot) != Autopilot.ARDUPILOT:
            lost.append(f"firmwareType {int(mission.autopilot)} (a WPL file reads as ArduPilot's)")
        if int(mission.vehicle_type) != MavType.GENERIC:
            lost.append(f"vehicleType {int(mission.vehicle_type)}")
        if mission.cruise_speed_mps is not None and mission.cruise_speed_mps != _wpl_cruise_speed(mission):
            lost.append(f"cruiseSpeed {mission.cruise_speed_mps:g} m/s")
        if lost:
            listed = lost[0] if len(lost) == 1 else ", ".join(lost[:-1]) + f" and {lost[-1]}"
            notes.append(f"a WPL file cannot hold {listed} of {source.name}: {target.name} leaves "
                         f"{'it' if len(lost) == 1 else 'them'} out")
    changes = {}
    if firmware is not None:
        changes["autopilot"] = int(firmware)
    if vehicle_type is not None:
        changes["vehicle_type"] = int(vehicle_type)
    if cruise_speed_mps is not None:
        changes["cruise_speed_mps"] = changes["hover_speed_mps"] = float(cruise_speed_mps)
    return (replace(mission, **changes) if changes else mission), notes


__all__ = [
    "convert_mission",
    "feature", "feature_collection", "mission_geojson", "plan_json", "plan_text", "read_mission", "read_plan",
    "read_wpl", "wpl_text", "write_geojson", "write_mission", "write_plan", "write_wpl",
]

"""Mission files: QGroundControl .plan, QGC WPL 110 (.waypoints / .txt) and GeoJSON (output only).

:func:`read_mission` and :func:`write_mission` pick the format from the file
extension.  Every reader raises :class:`~missionplan.errors.MissionFileError`
naming the file and the key or line; every writer writes atomically.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import MissionFileError
from ..mission import Mission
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


__all__ = [
    "feature", "feature_collection", "mission_geojson", "plan_json", "plan_text", "read_mission", "read_plan",
    "read_wpl", "wpl_text", "write_geojson", "write_mission", "write_plan", "write_wpl",
]

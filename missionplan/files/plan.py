"""QGroundControl ``.plan`` files (JSON), written as QGC writes them and read as QGC reads them.

Format and rules: docs/firmware-notes.md §1.

Writing: keys sorted, 4-space indent, NaN as ``null``, integral numbers without
a fraction (QJsonDocument's output), home not among the items, ``doJumpId`` =
the item's 1-based number and a DO_JUMP's param1 = its target's doJumpId (the
Mission convention already), Altitude/AltitudeMode/AMSLAltAboveTerrain on every
item that carries an altitude.

Reading: the current format (SimpleItem with 7 params; survey and corridor
ComplexItems through their pre-generated ``TransectStyleComplexItem.Items``),
the legacy item form (``coordinate`` + 4 params, merged as QGC does), and
geoFence / rallyPoints version 1, which QGC silently loads as empty.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..atomic import write_text_atomic
from ..errors import MissionFileError, read_user_text
from ..mission import (FenceCircle, FencePolygon, MavCmd, MavFrame, MavType, Mission, MissionItem,
                       command_name, max_mission_items)

PLAN_FILE_VERSION = 1
MISSION_VERSION = 2
GEOFENCE_VERSION = 2
FENCE_POLYGON_VERSION = 1
FENCE_CIRCLE_VERSION = 1
RALLY_VERSION = 2
# QGC's defaults when a mission says nothing about speeds (MissionController).
QGC_DEFAULT_CRUISE_SPEED = 15.0
QGC_DEFAULT_HOVER_SPEED = 5.0
# The largest .plan read.  A vehicle takes at most 65535 items of each type (MAVLink's uint16
# count); written as QGC writes them, a mission item takes about 560 bytes, a fence vertex 130 and
# a rally point 120, so 65535 of each fill 52 MiB.  Anything larger is refused before it is read.
MAX_PLAN_FILE_BYTES = 64 * 2**20


class AltitudeMode:
    """QGroundControlQmlGlobal::AltMode, the .plan ``AltitudeMode`` values."""

    MIXED = 0
    RELATIVE = 1
    ABSOLUTE = 2
    CALC_ABOVE_TERRAIN = 3
    TERRAIN_FRAME = 4
    NONE = 5


_FRAME_ALTITUDE_MODE = {
    MavFrame.GLOBAL: AltitudeMode.ABSOLUTE,
    MavFrame.GLOBAL_INT: AltitudeMode.ABSOLUTE,
    MavFrame.GLOBAL_RELATIVE_ALT: AltitudeMode.RELATIVE,
    MavFrame.GLOBAL_RELATIVE_ALT_INT: AltitudeMode.RELATIVE,
    MavFrame.GLOBAL_TERRAIN_ALT: AltitudeMode.TERRAIN_FRAME,
    MavFrame.GLOBAL_TERRAIN_ALT_INT: AltitudeMode.TERRAIN_FRAME,
}


# --------------------------------------------------------------------------------------------- writing


def _num(value: float) -> float | int | None:
    """A double as QGC writes it: NaN -> null, integral values without a fraction."""
    value = float(value)
    if not math.isfinite(value):
        return None  # QGC writes NaN as null; infinities have no JSON form either
    if value.is_integer() and abs(value) < 2**53:
        return int(value)
    return value


def _specifies_altitude(item: MissionItem) -> bool:
    return item.has_position and int(item.command) != MavCmd.NAV_RETURN_TO_LAUNCH


def _simple_item(item: MissionItem, do_jump_id: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "autoContinue": bool(item.autocontinue),
        "command": int(item.command),
        "doJumpId": do_jump_id,
        "frame": int(item.frame),
        "params": [_num(p) for p in item.params],
        "type": "SimpleItem",
    }
    if _specifies_altitude(item):
        out["Altitude"] = _num(item.z)
        out["AltitudeMode"] = _FRAME_ALTITUDE_MODE.get(int(item.frame), AltitudeMode.RELATIVE)
        out["AMSLAltAboveTerrain"] = None
    return out


def _global_altitude_mode(items) -> int:
    modes = {_FRAME_ALTITUDE_MODE.get(int(i.frame), AltitudeMode.RELATIVE) for i in items if _specifies_altitude(i)}
    if not modes:
        return AltitudeMode.RELATIVE
    return modes.pop() if len(modes) == 1 else AltitudeMode.MIXED


def plan_json(mission: Mission) -> dict[str, Any]:
    """The .plan document for ``mission`` as a JSON-ready dict (NaN already turned into None)."""
    home = mission.home if mission.home is not None else fallback_home(mission)
    return {
        "fileType": "Plan",
        "geoFence": {
            "circles": [
                {"circle": {"center": [_num(c.center[0]), _num(c.center[1])], "radius": _num(c.radius_m)},
                 "inclusion": bool(c.inclusion), "version": FENCE_CIRCLE_VERSION}
                for c in mission.fence_circles
            ],
            "polygons": [
                {"inclusion": bool(p.inclusion), "polygon": [[_num(lat), _num(lon)] for lat, lon in p.vertices],
                 "version": FENCE_POLYGON_VERSION}
                for p in mission.fence_polygons
            ],
            "version": GEOFENCE_VERSION,
        },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": _num(mission.cruise_speed_mps if mission.cruise_speed_mps is not None
                                else QGC_DEFAULT_CRUISE_SPEED),
            "firmwareType": int(mission.autopilot),
            "globalPlanAltitudeMode": _global_altitude_mode(mission.items),
            "hoverSpeed": _num(mission.hover_speed_mps if mission.hover_speed_mps is not None
                               else QGC_DEFAULT_HOVER_SPEED),
            "items": [_simple_item(item, i + 1) for i, item in enumerate(mission.items)],
            "plannedHomePosition": [_num(v) if math.isfinite(v) else 0 for v in home],
            "vehicleType": int(mission.vehicle_type),
            "version": MISSION_VERSION,
        },
        "rallyPoints": {
            "points": [[_num(lat), _num(lon), _num(alt)] for lat, lon, alt in mission.rally_points],
            "version": RALLY_VERSION,
        },
        "version": PLAN_FILE_VERSION,
    }


def fallback_home(mission: Mission) -> tuple[float, float, float]:
    """plannedHomePosition is required: without a home, the first positioned item at altitude 0."""
    for item in mission.items:
        if item.has_position and math.isfinite(item.x) and math.isfinite(item.y):
            return (item.x, item.y, 0.0)
    return (0.0, 0.0, 0.0)


def plan_text(mission: Mission) -> str:
    return json.dumps(plan_json(mission), indent=4, sort_keys=True, allow_nan=False) + "\n"


def write_plan(mission: Mission, path: str | Path) -> None:
    """Writes ``mission`` as a QGroundControl .plan file (atomically)."""
    check_sendable(mission, path)
    write_text_atomic(path, plan_text(mission))


def check_sendable(mission: Mission, path: str | Path) -> None:
    """Refuses to write a mission no vehicle could be sent (more items than MAVLink numbers)."""
    too_many = mission.too_many_for_mavlink()
    if too_many:
        raise MissionFileError(f"cannot write {too_many}", file=path)


# --------------------------------------------------------------------------------------------- reading


class _Doc:
    """Typed access to the JSON tree with errors that name the file and the key."""

    def __init__(self, path: Path):
        self.path = path

    def err(self, key: str | None, problem: str) -> MissionFileError:
        return MissionFileError(problem, file=self.path, key=key)

    def member(self, parent: dict, name: str, key: str, default: Any = ...) -> Any:
        """``parent[name]``; ``default`` when it is absent, a "missing key" error if none is given."""
        if name in parent:
            return parent[name]
        if default is ...:
            raise self.err(key, "missing key")
        return default

    def obj(self, parent: dict, name: str, key: str, *, required: bool = True) -> dict | None:
        return self._typed(parent, name, key, dict, "an object", required)

    def array(self, parent: dict, name: str, key: str, *, required: bool = True) -> list | None:
        return self._typed(parent, name, key, list, "an array", required)

    def _typed(self, parent: dict, name: str, key: str, kind: type, what: str, required: bool):
        if name not in parent:
            return self.member(parent, name, key, ... if required else None)
        value = parent[name]
        if not isinstance(value, kind):
            raise self.err(key, f"expected {what}, got {_json_type(value)}")
        return value

    def number(self, value: Any, key: str, *, nullable: bool = False) -> float:
        if value is None and nullable:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.err(key, f"expected a number{' or null' if nullable else ''}, got {_json_type(value)}")
        return float(value)

    def integer(self, value: Any, key: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
            raise self.err(key, f"expected an integer, got {_json_type(value)} {value!r}"[:200])
        return int(value)

    def key_number(self, parent: dict, name: str, key: str, default: Any = ...) -> float:
        return self.number(parent[name], key) if name in parent else self.member(parent, name, key, default)

    def key_integer(self, parent: dict, name: str, key: str, default: Any = ...) -> int:
        return self.integer(parent[name], key) if name in parent else self.member(parent, name, key, default)

    def latlon(self, value: Any, key: str, size: int = 2) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != size:
            what = "[lat, lon]" if size == 2 else "[lat, lon, alt]"
            raise self.err(key, f"expected {what}, got {_json_type(value)} {_preview(value)}")
        out = tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(value))
        check_latlon(out[0], out[1], self, key)
        return out


def check_latlon(lat: float, lon: float, doc, key: str, *, allow_nan: bool = False) -> None:
    """A real coordinate; ``allow_nan`` lets NaN pass (an unused x/y of a command without a position)."""
    problem = latlon_problem(lat, lon, allow_nan=allow_nan)
    if problem:
        raise doc.err(key, problem)


def latlon_problem(lat: float, lon: float, *, allow_nan: bool = False) -> str | None:
    """What makes ``lat, lon`` no place on Earth (NaN passes with ``allow_nan``), or None."""
    if not allow_nan and (math.isnan(lat) or math.isnan(lon)):
        return f"{'latitude' if math.isnan(lat) else 'longitude'} is null or NaN: a position needs numbers"
    if math.isfinite(lat) and not -90.0 <= lat <= 90.0:
        return f"latitude {lat!r} is outside [-90, 90]"
    if math.isfinite(lon) and not -180.0 <= lon <= 180.0:
        return f"longitude {lon!r} is outside [-180, 180]"
    if math.isinf(lat) or math.isinf(lon):
        return "infinite coordinate"
    return None


def item_position_problem(item: MissionItem) -> str | None:
    """What is wrong with an item's position as a mission file gives it (.plan and .waypoints alike), or None."""
    unset = item.unset_position()
    if unset:
        return (f"{unset} in a positional command ({command_name(item.command)}): "
                "it needs a number (a NaN would go out as 0, a real place)")
    return latlon_problem(item.x, item.y, allow_nan=True) if item.has_position else None


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string", list: "an array",
            dict: "an object"}.get(type(value), type(value).__name__)


def _preview(value: Any, size: int = 60) -> str:
    """The start of ``value`` as JSON, for an error message (never fails on a deep value)."""
    try:
        return json.dumps(value)[:size]
    except (RecursionError, ValueError, TypeError):
        return _json_type(value)


def read_plan(path: str | Path) -> Mission:
    """Reads a QGroundControl .plan file.  Raises MissionFileError naming the file and key."""
    path = Path(path)
    text = read_text(path, MAX_PLAN_FILE_BYTES, "65535 items of each kind, the most MAVLink can send, take 52 MiB")

    def reject_constant(token: str):  # Python's json reads NaN and Infinity, which JSON does not have
        raise MissionFileError(f"not valid JSON: {token} is not valid JSON", file=path)

    try:
        data = json.loads(text, parse_constant=reject_constant)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"not valid JSON: {exc.msg} (column {exc.colno})", file=path,
                               key=f"line {exc.lineno}") from None
    except MissionFileError:
        raise
    except RecursionError:
        raise MissionFileError("not a plan: arrays or objects nested too deeply", file=path) from None
    except ValueError as exc:  # an integer too long for int()
        raise MissionFileError(f"not valid JSON: {exc}", file=path) from None
    doc = _Doc(path)
    if not isinstance(data, dict):
        raise doc.err(None, f"a .plan file holds a JSON object, got {_json_type(data)}")
    if data.get("fileType") != "Plan":
        raise doc.err("fileType", f"expected \"Plan\", got {_preview(data.get('fileType'), 40)}"
                      if "fileType" in data else "missing key (not a QGroundControl plan)")
    if not isinstance(data.get("groundStation"), str):
        raise doc.err("groundStation", "missing key" if "groundStation" not in data else "expected a string")
    version = doc.key_number(data, "version", "version")
    if version != PLAN_FILE_VERSION:
        raise doc.err("version", f"plan file version {_num(version)} is not supported (only {PLAN_FILE_VERSION})")

    m = doc.obj(data, "mission", "mission")
    mversion = doc.key_number(m, "version", "mission.version")
    if mversion != MISSION_VERSION:
        raise doc.err("mission.version", f"mission version {_num(mversion)} is not supported (only {MISSION_VERSION})")
    autopilot = doc.key_integer(m, "firmwareType", "mission.firmwareType")
    vehicle_type = doc.key_integer(m, "vehicleType", "mission.vehicleType", int(MavType.GENERIC))
    cruise = doc.key_number(m, "cruiseSpeed", "mission.cruiseSpeed", None)
    hover = doc.key_number(m, "hoverSpeed", "mission.hoverSpeed", None)
    if "plannedHomePosition" not in m:
        raise doc.err("mission.plannedHomePosition", "missing key")
    home = doc.latlon(m["plannedHomePosition"], "mission.plannedHomePosition", size=3)
    if not all(math.isfinite(v) for v in home):
        raise doc.err("mission.plannedHomePosition", "must hold three numbers (null is not allowed here)")

    items, jump_ids = _read_items(doc, doc.array(m, "items", "mission.items"), autopilot)
    items = _resolve_jumps(doc, items, jump_ids)

    fence = doc.obj(data, "geoFence", "geoFence")
    polygons, circles = _read_fence(doc, fence)
    rally = _read_rally(doc, doc.obj(data, "rallyPoints", "rallyPoints"))
    mission = Mission(
        items=tuple(items),
        home=(home[0], home[1], home[2]),
        autopilot=autopilot,
        vehicle_type=vehicle_type,
        cruise_speed_mps=cruise,
        hover_speed_mps=hover,
        fence_polygons=polygons,
        fence_circles=circles,
        rally_points=rally,
    )
    too_many = mission.too_many_for_mavlink()
    if too_many:
        raise doc.err(None, too_many)
    return mission


def read_text(path: Path, max_bytes: int, why: str) -> str:
    return read_user_text(path, MissionFileError, "mission file", max_bytes=max_bytes, why=why)


def _read_items(doc: _Doc, raw: list, autopilot: int) -> tuple[list[MissionItem], list[int | None]]:
    items: list[MissionItem] = []
    jump_ids: list[int | None] = []
    most = max_mission_items(autopilot)
    for i, entry in enumerate(raw):
        key = f"mission.items[{i}]"
        if max(len(items), len(raw) - i) > most:  # before the items are parsed; a survey may expand into more
            raise doc.err("mission.items", f"more than {most} mission items, the most MAVLink can send a vehicle"
                          + (" (ArduPilot's home takes seq 0)" if most < 65535 else ""))
        if not isinstance(entry, dict):
            raise doc.err(key, f"expected an object, got {_json_type(entry)}")
        kind = entry.get("type")
        if kind in ("SimpleItem", "missionItem"):
            item, jump_id = _read_simple(doc, entry, key)
            items.append(item)
            jump_ids.append(jump_id)
        elif kind == "ComplexItem":
            complex_type = entry.get("complexItemType")
            tsci = entry.get("TransectStyleComplexItem")
            if not isinstance(tsci, dict) or not isinstance(tsci.get("Items"), list):
                raise doc.err(key, f"complex item {_preview(complex_type)} has no pre-generated "
                                   "TransectStyleComplexItem.Items (only survey and corridor scans embed them)")
            for j, sub in enumerate(tsci["Items"]):
                sub_key = f"{key}.TransectStyleComplexItem.Items[{j}]"
                if not isinstance(sub, dict) or sub.get("type") != "SimpleItem":
                    raise doc.err(sub_key, "expected a SimpleItem")
                item, jump_id = _read_simple(doc, sub, sub_key)
                items.append(item)
                jump_ids.append(jump_id)
        elif "type" not in entry:
            raise doc.err(f"{key}.type", "missing key")
        else:
            raise doc.err(f"{key}.type", f"unknown item type {_preview(kind, 40)}")
    return items, jump_ids


def _read_simple(doc: _Doc, entry: dict, key: str) -> tuple[MissionItem, int | None]:
    command = doc.key_integer(entry, "command", f"{key}.command")
    frame = doc.key_integer(entry, "frame", f"{key}.frame")
    if not 0 <= command <= 65535:  # uint16 on the wire
        raise doc.err(f"{key}.command", f"command {command} is outside [0, 65535]")
    if not 0 <= frame <= 255:  # uint8 on the wire
        raise doc.err(f"{key}.frame", f"frame {frame} is outside [0, 255]")
    if "autoContinue" not in entry:
        raise doc.err(f"{key}.autoContinue", "missing key")
    if not isinstance(entry["autoContinue"], bool):
        raise doc.err(f"{key}.autoContinue", f"expected true or false, got {_json_type(entry['autoContinue'])}")
    params_raw = doc.array(entry, "params", f"{key}.params")
    if "coordinate" in entry:
        # Legacy item: coordinate [lat, lon, alt] + 4 params, merged as MissionItem::_convertJsonV2ToV3 does.
        coordinate = entry["coordinate"]
        if not isinstance(coordinate, list) or len(coordinate) != 3:
            raise doc.err(f"{key}.coordinate", "expected [lat, lon, alt]")
        if len(params_raw) != 4:
            raise doc.err(f"{key}.params", f"a legacy item (with coordinate) has 4 params, got {len(params_raw)}")
        params_raw = list(params_raw) + list(coordinate)
    elif len(params_raw) != 7:
        raise doc.err(f"{key}.params", f"expected 7 values, got {len(params_raw)}")
    params = [doc.number(p, f"{key}.params[{j}]", nullable=True) for j, p in enumerate(params_raw)]
    item = MissionItem(command=command, frame=frame, param1=params[0], param2=params[1], param3=params[2],
                       param4=params[3], x=params[4], y=params[5], z=params[6],
                       autocontinue=entry["autoContinue"])
    problem = item_position_problem(item)
    if problem:
        raise doc.err(f"{key}.params", problem)
    jump_id = doc.key_integer(entry, "doJumpId", f"{key}.doJumpId", None)
    return item, jump_id


def _resolve_jumps(doc: _Doc, items: list[MissionItem], jump_ids: list[int | None]) -> list[MissionItem]:
    """A DO_JUMP's param1 names its target's doJumpId; in a Mission it is the target's 1-based number."""
    if not any(int(i.command) == MavCmd.DO_JUMP for i in items):
        return items
    number_of = {}
    for n, jid in enumerate(jump_ids, start=1):
        if jid is not None:
            number_of.setdefault(jid, n)
    out = []
    for n, item in enumerate(items, start=1):
        if int(item.command) == MavCmd.DO_JUMP:
            target = item.param1
            if not (math.isfinite(target) and target.is_integer() and int(target) in number_of):
                raise doc.err(f"mission item {n} (DO_JUMP) params[0]", f"could not find doJumpId {_num(target)}")
            item = replace(item, param1=float(number_of[int(target)]))
        out.append(item)
    return out


def _read_fence(doc: _Doc, fence: dict) -> tuple[tuple[FencePolygon, ...], tuple[FenceCircle, ...]]:
    if "version" not in fence:
        return (), ()  # a V1 fence: QGC loads it as empty
    version = doc.number(fence["version"], "geoFence.version")
    if version == 1:
        return (), ()
    if version != GEOFENCE_VERSION:
        raise doc.err("geoFence.version", f"geofence version {_num(version)} is not supported (1 or 2)")
    polygons = []
    for i, p in enumerate(doc.array(fence, "polygons", "geoFence.polygons")):
        key = f"geoFence.polygons[{i}]"
        if not isinstance(p, dict):
            raise doc.err(key, f"expected an object, got {_json_type(p)}")
        pversion = doc.key_number(p, "version", f"{key}.version")
        if pversion != FENCE_POLYGON_VERSION:
            raise doc.err(f"{key}.version", f"fence polygon version {_num(pversion)} is not supported (only 1)")
        inclusion = _inclusion(doc, p, key)
        verts = doc.array(p, "polygon", f"{key}.polygon")
        if len(verts) < 3:
            raise doc.err(f"{key}.polygon", f"a fence polygon needs at least 3 vertices, got {len(verts)}")
        vertices = tuple(doc.latlon(v, f"{key}.polygon[{j}]") for j, v in enumerate(verts))
        polygons.append(FencePolygon(inclusion, vertices))  # type: ignore[arg-type]
    circles = []
    for i, c in enumerate(doc.array(fence, "circles", "geoFence.circles")):
        key = f"geoFence.circles[{i}]"
        if not isinstance(c, dict):
            raise doc.err(key, f"expected an object, got {_json_type(c)}")
        inclusion = _inclusion(doc, c, key)
        body = doc.obj(c, "circle", f"{key}.circle")
        if "center" not in body:
            raise doc.err(f"{key}.circle.center", "missing key")
        center = doc.latlon(body["center"], f"{key}.circle.center")
        radius = doc.key_number(body, "radius", f"{key}.circle.radius")
        if not radius > 0:
            raise doc.err(f"{key}.circle.radius", f"must be > 0, got {_num(radius)}")
        circles.append(FenceCircle(inclusion, (center[0], center[1]), radius))
    return tuple(polygons), tuple(circles)


def _inclusion(doc: _Doc, entry: dict, key: str) -> bool:
    """A fence polygon's or circle's ``inclusion``: true or false."""
    inclusion = entry.get("inclusion")
    if not isinstance(inclusion, bool):
        raise doc.err(f"{key}.inclusion", "missing key" if "inclusion" not in entry else "expected true or false")
    return inclusion


def _read_rally(doc: _Doc, rally: dict) -> tuple[tuple[float, float, float], ...]:
    if "version" not in rally:
        return ()
    version = doc.number(rally["version"], "rallyPoints.version")
    if version == 1:
        return ()  # QGC loads V1 rally points as empty
    if version != RALLY_VERSION:
        raise doc.err("rallyPoints.version", f"rally point version {_num(version)} is not supported (1 or 2)")
    points = []
    for i, p in enumerate(doc.array(rally, "points", "rallyPoints.points")):
        lat, lon, alt = doc.latlon(p, f"rallyPoints.points[{i}]", size=3)
        points.append((lat, lon, alt))
    return tuple(points)


__all__ = ["AltitudeMode", "plan_json", "plan_text", "read_plan", "write_plan"]

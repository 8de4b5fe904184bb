"""Back from the wire: what a vehicle returned, as a :class:`Mission` the file writers take."""

from __future__ import annotations

from missionplan.mission import (Autopilot, FenceCircle, FencePolygon, MavCmd, MavType, Mission, MissionItem,
                                 WireItem, wire_to_degrees)

_POLY = {int(MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION): True, int(MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION): False}
_CIRCLE = {int(MavCmd.NAV_FENCE_CIRCLE_INCLUSION): True, int(MavCmd.NAV_FENCE_CIRCLE_EXCLUSION): False}
_FRAME_FAMILY = {5: 0, 6: 3, 11: 10}  # store the non-INT frames, as QGC does on download


def _item(w: WireItem) -> MissionItem:
    return MissionItem(command=w.command, frame=_FRAME_FAMILY.get(w.frame, w.frame), param1=w.param1,
                       param2=w.param2, param3=w.param3, param4=w.param4, x=wire_to_degrees(w.x, w.frame),
                       y=wire_to_degrees(w.y, w.frame), z=w.z, autocontinue=bool(w.autocontinue))


def mission_from_wire(mission: list[WireItem], fence: list[WireItem], rally: list[WireItem], *,
                      autopilot: int, vehicle_type: int = MavType.SUBMARINE) -> Mission:
    """Undo :func:`missionplan.mission.wire_items`: ArduPilot's seq 0 becomes home, DO_JUMP targets item numbers."""
    offset = 1 if int(autopilot) == Autopilot.ARDUPILOT else 0
    home = None
    if offset and mission:
        h = mission[0]
        home = (wire_to_degrees(h.x, h.frame), wire_to_degrees(h.y, h.frame), float(h.z))
    items = []
    for w in mission[offset:]:
        item = _item(w)
        if w.command == MavCmd.DO_JUMP:
            from dataclasses import replace

            item = replace(item, param1=float(int(w.param1) - offset + 1))
        items.append(item)
    polygons, circles = [], []
    i = 0
    while i < len(fence):
        w = fence[i]
        if w.command in _POLY:
            n = max(1, int(w.param1))
            group = fence[i:i + n]
            polygons.append(FencePolygon(_POLY[w.command], tuple(
                (wire_to_degrees(v.x, v.frame), wire_to_degrees(v.y, v.frame)) for v in group)))
            i += len(group)
            continue
        if w.command in _CIRCLE:
            circles.append(FenceCircle(_CIRCLE[w.command], (wire_to_degrees(w.x, w.frame),
                                                            wire_to_degrees(w.y, w.frame)), float(w.param1)))
        i += 1
    rally_points = tuple((wire_to_degrees(w.x, w.frame), wire_to_degrees(w.y, w.frame), float(w.z)) for w in rally)
    return Mission(items=tuple(items), home=home, autopilot=int(autopilot), vehicle_type=int(vehicle_type),
                   fence_polygons=tuple(polygons), fence_circles=tuple(circles), rally_points=rally_points)

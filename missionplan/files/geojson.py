"""GeoJSON (RFC 7946) output: one mission as a FeatureCollection, plus helpers for the whole plan.

A mission's collection holds, each tagged with a ``kind`` property:
``route`` (LineString from home through every positioned item), ``home``,
``waypoint`` (one Point per positioned item, with its seq, command and
altitude), ``fence`` (Polygons; a fence circle becomes a 128-gon on the
geodesic circle, with its ``radius_m`` kept), and ``rally``.

Coordinates are [longitude, latitude] (RFC 7946 §3.1.1); polygon exterior
rings run counterclockwise, holes clockwise (§3.1.6).  GeoJSON is written,
never read: it has no room for the mission's params.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..atomic import write_text_atomic
from ..frame import WGS84_GEOD
from ..mission import MavCmd, Mission, command_name, fence_items

CIRCLE_VERTICES = 128


def _plain(value: Any) -> Any:
    """Numpy scalars and arrays -> Python values; NaN and infinities -> None."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _signed_area(ring: list) -> float:
    x = np.asarray([p[0] for p in ring], dtype=float)
    y = np.asarray([p[1] for p in ring], dtype=float)
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _ring(ring: list, ccw: bool) -> list:
    ring = [list(p) for p in ring]
    if ring and ring[0] != ring[-1]:
        ring.append(list(ring[0]))  # GeoJSON rings are closed
    if len(ring) >= 4 and (_signed_area(ring) > 0) != ccw:
        ring.reverse()
    return ring


def _orient(geometry: dict) -> dict:
    kind = geometry.get("type")
    if kind == "Polygon":
        rings = geometry["coordinates"]
        return {"type": kind, "coordinates": [_ring(r, i == 0) for i, r in enumerate(rings)]}
    if kind == "MultiPolygon":
        return {"type": kind, "coordinates": [[_ring(r, i == 0) for i, r in enumerate(poly)]
                                              for poly in geometry["coordinates"]]}
    if kind == "GeometryCollection":
        return {"type": kind, "geometries": [_orient(g) for g in geometry["geometries"]]}
    return geometry


def feature(geometry_lonlat: Any, **properties: Any) -> dict:
    """A GeoJSON Feature.

    ``geometry_lonlat`` is a GeoJSON geometry dict or anything with
    ``__geo_interface__`` (a shapely geometry), in longitude/latitude degrees.
    Polygon rings are closed and wound as RFC 7946 asks; numpy values and NaN
    in the properties become plain JSON (NaN -> null).
    """
    if hasattr(geometry_lonlat, "__geo_interface__"):
        geometry_lonlat = geometry_lonlat.__geo_interface__
    if not isinstance(geometry_lonlat, dict) or "type" not in geometry_lonlat:
        raise TypeError(f"expected a GeoJSON geometry or a shapely geometry, got {type(geometry_lonlat).__name__}")
    geometry = _plain(_orient(_plain(geometry_lonlat)))
    return {"type": "Feature", "geometry": geometry, "properties": _plain(properties)}


def feature_collection(features: Iterable[dict], **properties: Any) -> dict:
    out: dict[str, Any] = {"type": "FeatureCollection", "features": list(features)}
    if properties:
        out["properties"] = _plain(properties)  # foreign member, allowed by RFC 7946 §6.1
    return out


def write_feature_collection(collection: dict, path: str | Path) -> None:
    write_text_atomic(path, json.dumps(collection, indent=1, allow_nan=False) + "\n")


def fence_circle_ring(circle, vertices: int = CIRCLE_VERTICES) -> np.ndarray:
    """A fence circle as a (vertices, 2) ring of (lon, lat) on the WGS84 geodesic circle (not closed)."""
    lat, lon = circle.center
    az = np.linspace(0.0, 360.0, vertices, endpoint=False)
    lons, lats, _ = WGS84_GEOD.fwd(np.full_like(az, lon), np.full_like(az, lat), az,
                                   np.full_like(az, circle.radius_m))
    return np.column_stack([lons, lats])


def mission_features(mission: Mission, **properties: Any) -> list[dict]:
    """The features of one mission; ``properties`` (a vehicle name, say) go on every feature."""
    feats: list[dict] = []
    route: list[list[float]] = []
    if mission.home is not None:
        lat, lon, alt = mission.home
        route.append([lon, lat])
        feats.append(feature({"type": "Point", "coordinates": [lon, lat]}, kind="home", altitude_m=alt, **properties))
    for seq, item in enumerate(mission.items, start=1):
        if not (item.has_position and math.isfinite(item.x) and math.isfinite(item.y)):
            continue
        route.append([item.y, item.x])
        feats.append(feature({"type": "Point", "coordinates": [item.y, item.x]}, kind="waypoint", seq=seq,
                             command=int(item.command), command_name=command_name(item.command, unknown="MAV_CMD"),
                             frame=int(item.frame), altitude_m=item.z, hold_s=item.param1
                             if int(item.command) == MavCmd.NAV_WAYPOINT else None, **properties))
    if len(route) >= 2:
        feats.insert(0, feature({"type": "LineString", "coordinates": route}, kind="route", **properties))
    for poly in mission.fence_polygons:
        ring = [[lon, lat] for lat, lon in poly.vertices]
        feats.append(feature({"type": "Polygon", "coordinates": [ring]}, kind="fence",
                             inclusion=poly.inclusion, **properties))
    for circle in mission.fence_circles:
        lat, lon = circle.center
        ring = fence_circle_ring(circle).tolist()
        feats.append(feature({"type": "Polygon", "coordinates": [ring]}, kind="fence", inclusion=circle.inclusion,
                             radius_m=circle.radius_m, center=[lon, lat], **properties))
    for lat, lon, alt in mission.rally_points:
        feats.append(feature({"type": "Point", "coordinates": [lon, lat]}, kind="rally", altitude_m=alt,
                             **properties))
    return feats


def mission_geojson(mission: Mission, **properties: Any) -> dict:
    return feature_collection(
        mission_features(mission, **properties),
        firmware_type=int(mission.autopilot),
        vehicle_type=int(mission.vehicle_type),
        mission_items=len(mission.items),
        fence_items=len(fence_items(mission)),
    )


def write_geojson(mission: Mission, path: str | Path) -> None:
    """Writes one mission as a GeoJSON FeatureCollection (atomically)."""
    write_feature_collection(mission_geojson(mission), path)

"""Polygons from chart and GIS files, in WGS84 longitude/latitude.

Formats, by the file's extension:

* GeoJSON (``.geojson``, ``.json``): read with the standard library.  RFC 7946 coordinates
  are WGS84 longitude/latitude; a legacy ``crs`` member (``"urn:ogc:def:crs:EPSG::3857"``,
  ``"EPSG:32647"``) is honoured.
* KML (``.kml``), ESRI Shapefile (``.shp``, with its ``.dbf``/``.shx``/``.prj``) and
  GeoPackage (``.gpkg``): read with pyogrio (GDAL), the optional extra ``charts``.  The
  layer's CRS is honoured.
* QGroundControl ``.plan`` files: the geofence (:func:`read_plan_fence`).

A file may hold several layers (GeoPackage, KML folders): ``layer`` names one.  ``where``
keeps the features whose attributes match: ``{"kind": "island"}`` or ``{"kind": ["island",
"islet"]}`` (any of), every key must match.  Polygons and multipolygons are kept; a layer with
no polygon is refused (a coastline drawn as lines does not say which side is land).
Everything is reprojected to WGS84 with pyproj.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import shapely

from ..errors import ChartError
from ..geometry import polygon_parts

GEOJSON_SUFFIXES = (".geojson", ".json")
OGR_SUFFIXES = {".kml": "KML", ".shp": "ESRI Shapefile", ".gpkg": "GeoPackage"}
PLAN_SUFFIXES = (".plan",)
VECTOR_SUFFIXES = GEOJSON_SUFFIXES + tuple(OGR_SUFFIXES) + PLAN_SUFFIXES
# Bounds that keep a wrong file (a whole-world coastline, a raster renamed) from exhausting memory.
MAX_CHART_BYTES = 512 * 1024 * 1024
MAX_CHART_VERTICES = 5_000_000
MAX_CHART_FEATURES = 1_000_000
MAX_JSON_DEPTH = 64
WGS84 = "EPSG:4326"


@dataclass(frozen=True, eq=False)
class ChartLayer:
    """The polygons read from one chart file (lon/lat, WGS84) and what was read."""

    path: Path
    layer: str | None
    polygons: tuple  # shapely Polygons in (lon, lat)
    features: int  # features kept (after the filter) that hold polygons
    features_read: int  # features in the layer before the filter
    crs: str  # the source CRS, as the file states it
    names: tuple = ()  # per polygon: the feature's "name" attribute when it has one, else None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def vertices(self) -> int:
        return int(sum(len(shapely.get_coordinates(p)) for p in self.polygons))


def chart_kind(path: Path) -> str:
    """"geojson", "ogr" or "plan" by the file's extension; ChartError for anything else."""
    suffix = path.suffix.lower()
    if suffix in GEOJSON_SUFFIXES:
        return "geojson"
    if suffix in OGR_SUFFIXES:
        return "ogr"
    if suffix in PLAN_SUFFIXES:
        return "plan"
    raise ChartError(f"not a chart file this planner reads (by extension: {', '.join(VECTOR_SUFFIXES)})", file=path)


def _check_size(path: Path) -> None:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ChartError("file not found", file=path) from None
    except OSError as exc:
        raise ChartError(f"cannot read: {exc.strerror}", file=path) from None
    except ValueError as exc:  # a NUL in the path
        raise ChartError(f"cannot read: {exc}", file=path) from None
    if not path.is_file():
        raise ChartError("is not a file", file=path)
    if size > MAX_CHART_BYTES:
        raise ChartError(f"is {size / 2**20:.0f} MiB, more than {MAX_CHART_BYTES // 2**20} MiB: cut the chart "
                         "to the search area first", file=path)


def read_polygons(path, *, layer: str | None = None, where: Mapping[str, Any] | None = None) -> ChartLayer:
    """The polygons of one layer of a GeoJSON, KML, Shapefile or GeoPackage file, in WGS84."""
    path = Path(path)
    kind = chart_kind(path)
    if kind == "plan":
        raise ChartError("a .plan file holds a geofence, not a polygon layer: use read_plan_fence", file=path)
    _check_size(path)
    where = _check_where(where, path)
    if kind == "geojson":
        if layer is not None:
            raise ChartError("a GeoJSON file has one layer: leave out the layer name", file=path, key="layer")
        feats, crs = _geojson_features(path)
        lay = None
    else:
        feats, crs, lay = _ogr_features(path, layer)
    return _polygon_layer(path, lay, feats, crs, where)


def _check_where(where, path: Path) -> dict:
    if where is None:
        return {}
    if not isinstance(where, Mapping):
        raise ChartError("the filter must be a table of attribute = value", file=path, key="where")
    out = {}
    for k, v in where.items():
        values = v if isinstance(v, (list, tuple)) else [v]
        if not values or not all(isinstance(x, (str, int, float, bool)) for x in values):
            raise ChartError("expected a value or a list of values (strings or numbers)", file=path, key=f"where.{k}")
        out[str(k)] = list(values)
    return out


def _matches(props: Mapping[str, Any], where: dict) -> bool:
    for k, values in where.items():
        if k not in props:
            return False
        have = props[k]
        if not any(_same(have, want) for want in values):
            return False
    return True


def _same(have, want) -> bool:
    if isinstance(have, (bytes, np.bytes_)):
        have = have.decode("utf-8", "replace")
    if isinstance(want, bool) or isinstance(have, (bool, np.bool_)):
        return bool(have) == want if isinstance(have, (bool, np.bool_, int, np.integer)) else str(have) == str(want)
    if isinstance(want, (int, float)) and isinstance(have, (int, float, np.integer, np.floating)):
        return float(have) == float(want)
    return str(have) == str(want)


def _polygon_layer(path: Path, layer, feats: list, crs: str, where: dict) -> ChartLayer:
    """feats: [(properties, shapely geometry in the source CRS)]"""
    kept, names, notes = [], [], []
    matched = skipped = 0
    for i, (props, geom) in enumerate(feats):
        if not _matches(props, where):
            continue
        matched += 1
        if geom is None or geom.is_empty:
            continue
        parts = polygon_parts(geom)
        if not parts:
            skipped += 1
            continue
        for poly in parts:
            if not poly.is_valid:
                from shapely.validation import explain_validity

                label = f" ({props['name']})" if isinstance(props.get("name"), str) else ""
                raise ChartError(f"feature {i}{label} is not a valid polygon ({explain_validity(poly)})", file=path,
                                 key=f"layer {layer}" if layer else None)
            kept.append(poly)
            name = props.get("name", props.get("Name"))
            names.append(name if isinstance(name, str) and name else None)
    if skipped:
        notes.append(f"{skipped} feature(s) without polygons skipped")
    if where and not matched:
        raise ChartError(f"no feature matches the filter {_where_text(where)} (of {len(feats)} features)", file=path,
                         key="where")
    if not kept:
        raise ChartError("holds no polygons" + (" (only lines or points: coastlines must be closed polygons)"
                                                if skipped else ""), file=path, key=f"layer {layer}" if layer else None)
    polys = _to_wgs84(kept, crs, path)
    return ChartLayer(path, layer, tuple(polys), matched - skipped, len(feats), crs, tuple(names), tuple(notes))


def _where_text(where: dict) -> str:
    return ", ".join(f"{k} = {v[0]!r}" if len(v) == 1 else f"{k} in {v!r}" for k, v in where.items())


def _to_wgs84(polys: list, crs: str, path: Path) -> list:
    """Reprojects source-CRS polygons to (lon, lat)."""
    from pyproj import CRS, Transformer
    from pyproj.exceptions import CRSError

    try:
        src = CRS.from_user_input(crs)
    except CRSError as exc:
        raise ChartError(f"unknown coordinate reference system {crs!r} ({exc})", file=path) from None
    wgs = CRS.from_epsg(4326)
    if src == wgs or src.equals(wgs, ignore_axis_order=True):
        out = polys
    else:
        t = Transformer.from_crs(src, wgs, always_xy=True)
        out = [shapely.transform(p, lambda xy: np.column_stack(t.transform(xy[:, 0], xy[:, 1]))) for p in polys]
    xy = shapely.get_coordinates(out)
    if not np.all(np.isfinite(xy)):
        raise ChartError(f"coordinates do not project to WGS84 from {crs}", file=path)
    if len(xy) and (np.abs(xy[:, 1]).max() > 90 + 1e-9 or np.abs(xy[:, 0]).max() > 540):
        raise ChartError(f"coordinates are not longitude/latitude in {crs} (is the CRS right?)", file=path)
    return out


# ----------------------------------------------------------------------------------- GeoJSON


def _geojson_features(path: Path) -> tuple[list, str]:
    from ..errors import read_user_text

    text = read_user_text(path, ChartError, "GeoJSON file")
    def no_constant(token: str):  # Python's json reads NaN and Infinity, which JSON does not have
        raise ChartError(f"not valid JSON: {token} is not a JSON number", file=path)

    try:
        data = json.loads(text, parse_constant=no_constant)
    except ChartError:
        raise
    except (json.JSONDecodeError, ValueError) as exc:
        where = f"line {exc.lineno}" if isinstance(exc, json.JSONDecodeError) else None
        raise ChartError(f"not valid JSON: {getattr(exc, 'msg', exc)}", file=path, key=where) from None
    except RecursionError:
        raise ChartError("not valid JSON: nested too deeply", file=path) from None
    if not isinstance(data, dict) or "type" not in data:
        raise ChartError("not a GeoJSON object (no \"type\")", file=path)
    crs = _geojson_crs(data, path)
    kind = data["type"]
    if kind == "FeatureCollection":
        raw = data.get("features")
        if not isinstance(raw, list):
            raise ChartError("\"features\" must be an array", file=path, key="features")
        if len(raw) > MAX_CHART_FEATURES:
            raise ChartError(f"{len(raw)} features, more than {MAX_CHART_FEATURES}", file=path, key="features")
        entries = [(f, f"features[{i}]") for i, f in enumerate(raw)]
    elif kind == "Feature":
        entries = [(data, "")]
    else:
        entries = [({"type": "Feature", "properties": {}, "geometry": data}, "")]
    budget = [MAX_CHART_VERTICES]
    out = []
    for f, key in entries:
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise ChartError("expected a Feature", file=path, key=key or None)
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise ChartError("\"properties\" must be an object", file=path, key=f"{key}.properties".lstrip("."))
        geom = f.get("geometry")
        out.append((props, None if geom is None else _geojson_geometry(geom, path, f"{key}.geometry".lstrip("."),
                                                                       budget, 0)))
    return out, crs


def _geojson_crs(data: dict, path: Path) -> str:
    crs = data.get("crs")
    if crs is None:
        return WGS84
    try:
        name = crs["properties"]["name"]
        if not isinstance(name, str):
            raise TypeError
    except (KeyError, TypeError):
        raise ChartError("\"crs\" must be {\"type\": \"name\", \"properties\": {\"name\": ...}}", file=path,
                         key="crs") from None
    # OGC's CRS84 is lon/lat WGS84, the RFC 7946 default
    return WGS84 if name.upper().endswith("CRS84") else name


def _geojson_geometry(g: Any, path: Path, key: str, budget: list, depth: int):
    if depth > MAX_JSON_DEPTH:
        raise ChartError("geometry collections nested too deeply", file=path, key=key)
    if not isinstance(g, dict) or not isinstance(g.get("type"), str):
        raise ChartError("expected a geometry object with a \"type\"", file=path, key=key)
    kind = g["type"]
    if kind == "GeometryCollection":
        parts = g.get("geometries")
        if not isinstance(parts, list):
            raise ChartError("\"geometries\" must be an array", file=path, key=key)
        return shapely.GeometryCollection([_geojson_geometry(p, path, f"{key}.geometries[{i}]", budget, depth + 1)
                                           for i, p in enumerate(parts)])
    coords = g.get("coordinates")
    if kind == "Polygon":
        return _polygon(coords, path, f"{key}.coordinates", budget)
    if kind == "MultiPolygon":
        if not isinstance(coords, list):
            raise ChartError("expected an array of polygons", file=path, key=f"{key}.coordinates")
        return shapely.MultiPolygon([_polygon(c, path, f"{key}.coordinates[{i}]", budget) for i, c in enumerate(coords)])
    if kind in ("Point", "MultiPoint", "LineString", "MultiLineString"):
        return shapely.Point() if kind.endswith("Point") else shapely.LineString()  # not polygons: counted, skipped
    raise ChartError(f"unknown geometry type {kind!r}", file=path, key=f"{key}.type")


def _polygon(coords, path: Path, key: str, budget: list):
    if not isinstance(coords, list) or not coords:
        raise ChartError("a polygon is an array of rings", file=path, key=key)
    rings = []
    for i, ring in enumerate(coords):
        rk = f"{key}[{i}]"
        if not isinstance(ring, list) or len(ring) < 4:
            raise ChartError("a ring needs at least 4 positions (closed)", file=path, key=rk)
        budget[0] -= len(ring)
        if budget[0] < 0:
            raise ChartError(f"more than {MAX_CHART_VERTICES} vertices", file=path, key=rk)
        xy = []
        for j, p in enumerate(ring):
            if (not isinstance(p, list) or len(p) < 2 or not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                                                  for c in p[:2])):
                raise ChartError("a position is [lon, lat] (numbers)", file=path, key=f"{rk}[{j}]")
            x, y = float(p[0]), float(p[1])
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ChartError("a position holds a non-finite number", file=path, key=f"{rk}[{j}]")
            xy.append((x, y))
        if xy[0] != xy[-1]:
            raise ChartError("a ring must end where it starts", file=path, key=rk)
        rings.append(xy)
    return shapely.Polygon(rings[0], rings[1:])


# ---------------------------------------------------------------------- KML, Shapefile, GeoPackage


def _pyogrio(path: Path):
    try:
        import pyogrio
    except ImportError:
        raise ChartError(f"reading {OGR_SUFFIXES[path.suffix.lower()]} files needs pyogrio: "
                         "pip install 'uuv-missionplan[charts]' (GeoJSON needs nothing extra)", file=path) from None
    return pyogrio


def _ogr_features(path: Path, layer: str | None) -> tuple[list, str, str]:
    pyogrio = _pyogrio(path)
    from pyogrio.errors import DataSourceError, DataLayerError

    try:
        layers = pyogrio.list_layers(path)
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise ChartError(f"cannot open as {OGR_SUFFIXES[path.suffix.lower()]}: {_first_line(exc)}", file=path) from None
    names = [str(n) for n, _ in layers]
    if layer is None:
        polygon_layers = [str(n) for n, kind in layers if kind is None or "polygon" in str(kind).lower()]
        candidates = polygon_layers if len(polygon_layers) >= 1 else names
        if len(candidates) != 1:
            raise ChartError(f"holds {len(names)} layers ({', '.join(names)}): name one with layer = ...", file=path,
                             key="layer")
        layer = candidates[0]
    elif layer not in names:
        raise ChartError(f"has no layer {layer!r} (layers: {', '.join(names)})", file=path, key="layer")
    try:
        info = pyogrio.read_info(path, layer=layer)
        if int(info.get("features") or 0) > MAX_CHART_FEATURES:
            raise ChartError(f"layer {layer!r} has {info['features']} features, more than {MAX_CHART_FEATURES}",
                             file=path, key="layer")
        meta, _fids, geometry, field_data = pyogrio.raw.read(path, layer=layer)
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise ChartError(f"cannot read layer {layer!r}: {_first_line(exc)}", file=path, key="layer") from None
    crs = meta.get("crs") or WGS84  # KML is WGS84 by definition; GDAL says so, but a file may not
    fields = list(meta.get("fields", []))
    geoms = shapely.from_wkb(geometry)
    if int(shapely.get_num_coordinates(geoms).sum()) > MAX_CHART_VERTICES:
        raise ChartError(f"layer {layer!r} has more than {MAX_CHART_VERTICES} vertices: cut the chart to the "
                         "search area first", file=path, key="layer")
    feats = []
    for i, g in enumerate(geoms):
        props = {f: _plain(field_data[k][i]) for k, f in enumerate(fields)}
        feats.append((props, None if g is None else shapely.force_2d(g)))
    return feats, str(crs), layer


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


def _first_line(exc: Exception) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


# ------------------------------------------------------------------------------ QGroundControl .plan


@dataclass(frozen=True, eq=False)
class PlanFence:
    """A .plan geofence in (lon, lat): inclusion and exclusion polygons; circles as (lon, lat, radius m)."""

    path: Path
    inclusion: tuple
    exclusion: tuple
    inclusion_circles: tuple[tuple[float, float, float], ...]
    exclusion_circles: tuple[tuple[float, float, float], ...]


def read_plan_fence(path) -> PlanFence:
    """The geofence of a QGroundControl .plan file (read by :func:`missionplan.files.read_plan`)."""
    from ..errors import MissionFileError
    from ..files.plan import read_plan

    path = Path(path)
    _check_size(path)
    try:
        mission = read_plan(path)
    except MissionFileError as exc:
        raise ChartError(exc.problem, file=path, key=exc.key) from None
    inc, exc_ = [], []
    for i, poly in enumerate(mission.fence_polygons):
        p = shapely.Polygon([(lon, lat) for lat, lon in poly.vertices])
        if not p.is_valid:
            from shapely.validation import explain_validity

            raise ChartError(f"fence polygon {i} is not a valid polygon ({explain_validity(p)})", file=path,
                             key=f"geoFence.polygons[{i}]")
        (inc if poly.inclusion else exc_).append(shapely.normalize(p))
    circles_in = tuple((c.center[1], c.center[0], float(c.radius_m)) for c in mission.fence_circles if c.inclusion)
    circles_out = tuple((c.center[1], c.center[0], float(c.radius_m)) for c in mission.fence_circles if not c.inclusion)
    if not inc and not circles_in:
        raise ChartError("the geofence has no inclusion polygon or circle to make the sea area of", file=path,
                         key="geoFence")
    return PlanFence(path, tuple(inc), tuple(exc_), circles_in, circles_out)

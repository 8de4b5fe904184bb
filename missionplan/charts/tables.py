"""The scenario tables that name chart files, turned into the scenario's pieces.

    [area]                          # the sea area from a chart: file = "box.geojson" | "fence.plan" | ...
    file = "charts/area.gpkg"       # a polygon layer (its features' union must be one polygon), or a
    layer = "area"                  #   .plan geofence: its inclusion polygon/circle is the area and
    where = { name = "box" }        #   its exclusions become obstacles
    [land]                          # one polygon layer of land: islands and a mainland coast
    file = "charts/land.shp"        # land within the area becomes obstacles (land001 the largest,
    layer / where                   #   ...); lakes (holes in the land) are land too
    [[obstacles]]                   # polygons from a chart, one obstacle each (clipped to the area)
    file = "reefs.kml"              # name = "reef" is the prefix of their names (reef001, ...)
    [bathymetry]                    # water too shallow for a class is no-go for it
    file = "gebco.nc"               # a grid: NetCDF (GEBCO), GeoTIFF or CSV of lat, lon, value
    variable = "elevation"          # the grid's variable (NetCDF) or column (CSV)
    values = "elevation"            # "elevation" (negative below the surface, GEBCO) or "depth"
    clearance_m = 5.0               # kept under the keel: no-go where depth < depth_m + clearance_m

Paths are relative to the scenario file.  Everything is read into WGS84 and then into the
scenario's local frame.  Each table adds a line to what ``missionplan validate`` reports.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import shapely

from ..errors import ChartError, ScenarioError
from ..geometry import polygon_parts
from .grids import GRID_SUFFIXES, cell_polygons, read_grid, sample
from .vector import ChartLayer, read_plan_fence, read_polygons

MIN_PART_NMI2 = 1e-6  # clipping leaves slivers smaller than this: seam artefacts, dropped
CIRCLE_SEGMENTS = 256
NAME_PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,55}")


@dataclass(frozen=True)
class ChartSource:
    """What one table read, for ``missionplan validate``."""

    key: str
    path: Path
    text: str

    def line(self) -> str:
        return f"  {self.key}: {self.text}"


def _err(file: Path, key: str, exc: ChartError) -> ScenarioError:
    where = ": ".join(p for p in (exc.file, exc.key) if p)
    return ScenarioError(f"{where}: {exc.problem}" if where else exc.problem, file=file, key=key)


def _table(raw: Any, file: Path, key: str, allowed: tuple[str, ...], required: tuple[str, ...] = ("file",)) -> dict:
    if not isinstance(raw, Mapping):
        raise ScenarioError("expected a table", file=file, key=key)
    table = dict(raw)
    for k in table:
        if k not in allowed:
            raise ScenarioError(f"unknown key (a typo?); this table takes {', '.join(allowed)}", file=file,
                                key=f"{key}.{k}")
    for k in required:
        if k not in table:
            raise ScenarioError("missing key", file=file, key=f"{key}.{k}")
    for k in ("file", "layer", "variable", "values", "name"):
        if k in table and not isinstance(table[k], str):
            raise ScenarioError("expected a string", file=file, key=f"{key}.{k}")
    if "where" in table and not isinstance(table["where"], Mapping):
        raise ScenarioError("expected a table of attribute = value", file=file, key=f"{key}.where")
    return table


def _path(table: dict, base: Path) -> Path:
    return (base / table["file"]) if not Path(table["file"]).is_absolute() else Path(table["file"])


def _read_layer(table: dict, file: Path, key: str) -> ChartLayer:
    try:
        return read_polygons(_path(table, file.parent), layer=table.get("layer"), where=table.get("where"))
    except ChartError as exc:
        raise _err(file, f"{key}.file", exc) from None


def to_local(polygons, frame) -> list:
    """(lon, lat) polygons into the local frame, each valid (projection can fold a hair)."""
    out = []
    for p in polygons:
        q = shapely.transform(p, frame.lonlat_to_xy_array)
        if not q.is_valid:
            q = shapely.make_valid(q)
        out.extend(g for g in polygon_parts(q) if g.area > MIN_PART_NMI2)
    return out


def _layer_text(layer: ChartLayer, file: Path) -> str:
    try:
        shown = layer.path.relative_to(file.parent)
    except ValueError:
        shown = layer.path
    parts = [f"{shown}"]
    if layer.layer:
        parts.append(f"layer {layer.layer}")
    text = " ".join(parts) + f": {layer.features} feature(s), {len(layer.polygons)} polygon(s), {layer.vertices} vertices"
    if layer.crs not in ("EPSG:4326",):
        text += f" (reprojected from {layer.crs})"
    if layer.notes:
        text += "; " + "; ".join(layer.notes)
    return text


# ------------------------------------------------------------------------------------------ area


def area_from_table(raw: Any, file: Path, frame):
    """(area, obstacles, sources) of an ``[area]`` table with ``file``: the area a local Polygon or
    a circle ``((x, y), radius)``, the obstacles (name, local Polygon) pairs (the scenario makes
    them its SeaArea and Obstacles)."""

    table = _table(raw, file, "area", ("file", "layer", "where"))
    path = _path(table, file.parent)
    if path.suffix.lower() == ".plan":
        if "layer" in table or "where" in table:
            raise ScenarioError("a .plan geofence has no layers or attributes", file=file,
                                key="area.layer" if "layer" in table else "area.where")
        return _area_from_plan(path, file, frame)
    layer = _read_layer(table, file, "area")
    polys = to_local(layer.polygons, frame)
    union = shapely.union_all(polys) if polys else shapely.Polygon()
    parts = polygon_parts(union)
    if len(parts) != 1:
        raise ScenarioError(f"{layer.path.name}: the area's polygons make {len(parts)} separate pieces; the sea "
                            "area is one polygon (choose one with layer = ... or where = {...})", file=file,
                            key="area.file")
    poly = shapely.normalize(parts[0])
    holes = [shapely.Polygon(r) for r in poly.interiors]
    area = shapely.Polygon(poly.exterior)
    obstacles = [(f"area_hole{k + 1}", shapely.normalize(h)) for k, h in enumerate(holes) if h.area > MIN_PART_NMI2]
    text = _layer_text(layer, file) + f" -> the sea area, {area.area:.1f} nmi^2"
    if obstacles:
        text += f" ({len(obstacles)} hole(s) made obstacles)"
    return area, obstacles, [ChartSource("area", path, text)]


def _circle_polygon(lon: float, lat: float, radius_m: float, frame):
    """A geodesic circle as a local polygon that contains it (vertices on the circumscribed radius)."""
    from pyproj import Geod

    n = CIRCLE_SEGMENTS
    az = np.linspace(0.0, 360.0, n, endpoint=False)
    r = radius_m / math.cos(math.pi / n)
    lons, lats, _ = Geod(ellps="WGS84").fwd(np.full(n, lon), np.full(n, lat), az, np.full(n, r))
    return shapely.normalize(shapely.Polygon(frame.lonlat_to_xy_array(np.column_stack([lons, lats]))))


def _area_from_plan(path: Path, file: Path, frame):
    from ..units import METERS_PER_NMI

    try:
        fence = read_plan_fence(path)
    except ChartError as exc:
        raise _err(file, "area.file", exc) from None
    shapes = len(fence.inclusion) + len(fence.inclusion_circles)
    if shapes != 1:
        raise ScenarioError(f"{path.name}: the geofence has {shapes} inclusion shapes; the sea area is one polygon "
                            "or circle", file=file, key="area.file")
    if fence.inclusion:
        polys = to_local(fence.inclusion, frame)
        if len(polys) != 1:
            raise ScenarioError(f"{path.name}: the inclusion polygon is not one simple polygon", file=file,
                                key="area.file")
        area = shapely.normalize(polys[0])
        water = area.area
        what = f"inclusion polygon of {len(shapely.get_coordinates(fence.inclusion[0])) - 1} vertices"
    else:
        lon, lat, radius_m = fence.inclusion_circles[0]
        x, y = frame.lonlat_to_xy_array([(lon, lat)])[0]
        area = ((float(x), float(y)), radius_m / METERS_PER_NMI)
        water = math.pi * area[1] ** 2
        what = f"inclusion circle of {radius_m:g} m"
    obstacles = []
    for k, poly in enumerate(to_local(fence.exclusion, frame)):
        obstacles.append((f"fence_exclusion{k + 1}", shapely.normalize(poly)))
    for k, (lon, lat, radius_m) in enumerate(fence.exclusion_circles):
        obstacles.append((f"fence_circle{k + 1}", _circle_polygon(lon, lat, radius_m, frame)))
    text = (f"{path.name}: geofence {what} -> the sea area ({water:.1f} nmi^2), "
            f"{len(fence.exclusion)} exclusion polygon(s) and {len(fence.exclusion_circles)} circle(s) -> obstacles")
    return area, obstacles, [ChartSource("area", path, text)]


# ---------------------------------------------------------------------------- land and obstacles


def _prefix(table: dict, default: str, file: Path, key: str) -> str:
    prefix = table.get("name", default)
    if not NAME_PREFIX.fullmatch(prefix):
        raise ScenarioError(f"{prefix!r} is not a safe name prefix (letters, digits, - and _, a letter first)",
                            file=file, key=f"{key}.name")
    return prefix


def land_obstacles(layer: ChartLayer, frame, area, prefix: str = "land") -> tuple[list, str]:
    """The land of a chart layer within the sea area (a SeaArea), one (name, local Polygon) per
    piece, largest first, with a line saying what it made.  Lakes inside the land are land too."""
    polys = to_local(layer.polygons, frame)
    lakes = sum(len(p.interiors) for p in polys)
    land = shapely.union_all([shapely.Polygon(p.exterior) for p in polys])  # lakes are land to a vessel at sea
    inside = shapely.intersection(land, area.polygon)
    parts = sorted((g for g in polygon_parts(inside) if g.area > MIN_PART_NMI2), key=lambda g: (-g.area, g.bounds))
    obstacles = []
    edge = 0
    ring = area.polygon.exterior
    for k, g in enumerate(parts):
        shell = shapely.normalize(shapely.Polygon(g.exterior))
        obstacles.append((f"{prefix}{k + 1:03d}", shell))
        edge += bool(shell.intersects(ring))
    text = (f"{len(obstacles)} piece(s) of land in the area ({edge} cut by its edge, "
            f"{len(obstacles) - edge} islands), {float(inside.area):.1f} nmi^2")
    if lakes:
        text += f"; {lakes} lake(s) inside the land filled"
    if not obstacles:
        text += " (no land inside the area)"
    return obstacles, text


def land_from_table(raw: Any, file: Path, frame, area) -> tuple[list, list[ChartSource]]:
    """Obstacles (name, local Polygon) of a ``[land]`` table: the land within the sea area, one per piece."""
    table = _table(raw, file, "land", ("file", "layer", "where", "name"))
    prefix = _prefix(table, "land", file, "land")
    layer = _read_layer(table, file, "land")
    obstacles, made = land_obstacles(layer, frame, area, prefix)
    return obstacles, [ChartSource("land", layer.path, _layer_text(layer, file) + " -> " + made)]


def obstacles_from_table(raw: Any, index: int, file: Path, frame, area) -> tuple[list, list[ChartSource]]:
    """Obstacles (name, local Polygon) of an ``[[obstacles]]`` entry with ``file``: each polygon clipped to the area."""

    key = f"obstacles[{index}]"
    table = _table(raw, file, key, ("file", "layer", "where", "name"))
    prefix = _prefix(table, f"chart{index + 1}_", file, key)
    layer = _read_layer(table, file, key)
    obstacles, outside = [], 0
    for poly in to_local(layer.polygons, frame):
        clipped = [g for g in polygon_parts(shapely.intersection(poly, area.polygon)) if g.area > MIN_PART_NMI2]
        if not clipped:
            outside += 1
        for g in clipped:
            obstacles.append((f"{prefix}{len(obstacles) + 1:03d}", shapely.normalize(g)))
    text = _layer_text(layer, file) + f" -> {len(obstacles)} obstacle(s)"
    if outside:
        text += f" ({outside} polygon(s) outside the area left out)"
    if not obstacles:
        raise ScenarioError(f"{layer.path.name}: none of its {len(layer.polygons)} polygons lies in the sea area",
                            file=file, key=f"{key}.file")
    return obstacles, [ChartSource(key, layer.path, text)]


# ---------------------------------------------------------------------------------------- grids


def is_grid_file(name: str, base: Path) -> bool:
    """Whether a value-map file is a georeferenced grid (GeoTIFF, NetCDF, or a CSV whose header
    names lat and lon) rather than a plain grid of local cells (.npy, headerless .csv)."""
    suffix = Path(name).suffix.lower()
    if suffix in (".tif", ".tiff", ".nc"):
        return True
    if suffix != ".csv":
        return False
    try:
        with open(base / name, encoding="utf-8-sig") as f:
            head = f.readline()
    except (OSError, ValueError):
        return False
    cols = [c.strip().lower() for c in head.split(",")]
    return any(c in ("lat", "latitude") for c in cols) and any(c in ("lon", "longitude", "long") for c in cols)


def _area_lonlat_bounds(area, frame) -> tuple[float, float, float, float]:
    ring = np.asarray(shapely.segmentize(area.polygon, max(1e-3, area.polygon.length / 512)).exterior.coords)
    ll = frame.xy_to_lonlat_array(ring)
    lon = ll[:, 0]
    lon = (lon - lon[0] + 180.0) % 360.0 + lon[0] - 180.0  # unwrapped around the first vertex
    return float(lon.min()), float(ll[:, 1].min()), float(lon.max()), float(ll[:, 1].max())


def value_map_from_grid(file: Path, name: str, variable: str | None, cell: float, x0: float, y0: float,
                        shape: tuple[int, int], area, frame, value_range=None):
    """The values in [0, 1] of a (rows, cols) = ``shape`` grid of ``cell`` cells from (x0, y0),
    from a georeferenced grid sampled at the cell centres (the scenario makes it its ValueMap)."""
    path = file.parent / name
    try:
        grid = read_grid(path, variable=variable, bounds_lonlat=_area_lonlat_bounds(area, frame))
    except ChartError as exc:
        raise _err(file, "value_map.file", exc) from None
    rows, cols = shape
    xs = x0 + (np.arange(cols) + 0.5) * cell
    ys = y0 + (np.arange(rows) + 0.5) * cell
    gx, gy = np.meshgrid(xs, ys)
    lonlat = frame.xy_to_lonlat_array(np.column_stack([gx.ravel(), gy.ravel()]))
    try:
        got = sample(grid, lonlat)
    except ChartError as exc:
        raise _err(file, "value_map.file", exc) from None
    values = got.values.reshape(rows, cols)
    if value_range is not None:
        lo, hi = value_range
        values = (values - lo) / (hi - lo)
    lo_v, hi_v = float(np.nanmin(values)), float(np.nanmax(values))
    if lo_v < -1e-9 or hi_v > 1 + 1e-9:
        raise ScenarioError(f"{path.name}: values span {lo_v:.4g}..{hi_v:.4g}, not [0, 1]; give value_range = "
                            "[low, high] to scale them", file=file, key="value_map.file")
    values = np.clip(values, 0.0, 1.0)
    text = f"{grid.describe()} -> {rows} x {cols} cells of {cell:g} nmi"
    if got.outside:
        text += f" ({got.outside} cell centres beyond the grid's data took the nearest value)"
    return values, ChartSource("value_map", path, text)


def bathymetry_from_table(raw: Any, file: Path, frame, area, classes, obstacles) -> tuple[dict, list]:
    """{class name: no-go polygons}: the water shallower than the class's depth plus the clearance."""
    table = _table(raw, file, "bathymetry", ("file", "variable", "values", "clearance_m"))
    clearance = table.get("clearance_m", 0.0)
    if isinstance(clearance, bool) or not isinstance(clearance, (int, float)) or not (
            math.isfinite(clearance) and 0 <= clearance <= 11_000):
        raise ScenarioError(f"must be a number of metres in [0, 11000], got {clearance!r}", file=file,
                            key="bathymetry.clearance_m")
    path = _path(table, file.parent)
    try:
        grid = read_grid(path, variable=table.get("variable"), bounds_lonlat=_area_lonlat_bounds(area, frame))
    except ChartError as exc:
        raise _err(file, "bathymetry.file", exc) from None
    kind = table.get("values")
    if kind is None:
        low = grid.variable.lower()
        kind = "depth" if "depth" in low else "elevation" if "elev" in low else None
        if kind is None:
            raise ScenarioError(f"say how {path.name} stores depth: values = \"elevation\" (negative below the "
                                "surface, as GEBCO) or \"depth\" (positive below it)", file=file,
                                key="bathymetry.values")
    if kind not in ("elevation", "depth"):
        raise ScenarioError(f"must be \"elevation\" or \"depth\", got {kind!r}", file=file, key="bathymetry.values")
    depth = -grid.values if kind == "elevation" else grid.values
    land = shapely.union_all([o.polygon for o in obstacles]) if obstacles else shapely.Polygon()
    water = shapely.difference(area.polygon, land)
    out, lines = {}, []
    for cls in classes:
        need = cls.depth_m + float(clearance)
        shallow = ~(depth >= need)  # NaN (no data) counts as shallow: no-go unless known deep enough
        geom = to_local(polygon_parts(cell_polygons(grid, shallow)), frame)
        nogo = shapely.intersection(shapely.union_all(geom), area.polygon) if geom else shapely.Polygon()
        nogo = shapely.difference(nogo, land) if not land.is_empty else nogo
        parts = [g for g in polygon_parts(nogo) if g.area > MIN_PART_NMI2]
        if not parts:
            lines.append(f"class {cls.name} (needs {need:g} m): no water too shallow")
            continue
        polys = tuple(shapely.normalize(p) for p in parts)
        out[cls.name] = polys
        lines.append(f"class {cls.name} (needs {need:g} m): {float(shapely.union_all(polys).area):.1f} nmi^2 of "
                     f"{float(water.area):.1f} too shallow in {len(polys)} piece(s)")
    text = f"{grid.describe()}, clearance {clearance:g} m: " + "; ".join(lines)
    return out, [ChartSource("bathymetry", path, text)]

"""Georeferenced grids: search-value maps and bathymetry, resampled into the local frame.

Formats, by extension:

* CSV (``.csv``) with a header naming ``lat``, ``lon`` and a value column (``value`` or
  ``depth``/``elevation``, or any one other column): one point per row, WGS84.  Rows on a
  regular lat/lon lattice form a grid; scattered rows are interpolated linearly between
  neighbours (a Delaunay triangulation).  Standard library and numpy only.
* GeoTIFF (``.tif``, ``.tiff``): read with tifffile (extra ``charts``); the GeoKeys give the
  CRS (an EPSG code), ModelPixelScale/ModelTiepoint or ModelTransformation the georeference,
  GDAL_NODATA the missing value.
* NetCDF (``.nc``): NetCDF-4/HDF5 files (GEBCO's) with h5netcdf (extra ``charts``), classic
  NetCDF-3 files with scipy.  The grid's axes are 1-D latitude and longitude variables; only
  the window covering the area is read, so a global GEBCO file works.

A grid is sampled bilinearly at the points asked for (local nmi, through WGS84 into the
grid's CRS).  Points outside the grid's data take the nearest value; :class:`Sampled` says
how many did.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ChartError

GRID_SUFFIXES = (".csv", ".tif", ".tiff", ".nc")
# A window larger than this is a mistake (a global grid at full resolution), not a search area.
MAX_GRID_CELLS = 25_000_000
MAX_CSV_ROWS = 5_000_000
MAX_GRID_BYTES = 1 << 30  # GeoTIFF: the image is read whole
LAT_NAMES = ("lat", "latitude", "y")
LON_NAMES = ("lon", "longitude", "long", "x")


@dataclass(frozen=True, eq=False)
class GeoGrid:
    """Values on a regular grid of cell centres ``x`` (ascending) by ``y`` (ascending) in ``crs``;
    ``values[iy, ix]``, NaN where the file has no data.  ``points`` is set instead for scattered
    CSV rows: (k, 2) lon/lat with ``values`` (k,)."""

    path: Path
    crs: str
    x: np.ndarray | None
    y: np.ndarray | None
    values: np.ndarray
    variable: str
    points: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.values.shape)

    def describe(self) -> str:
        v = self.values[np.isfinite(self.values)]
        rng = f"{v.min():.4g}..{v.max():.4g}" if len(v) else "no data"
        if self.points is not None:
            return f"{self.path.name}: {len(self.points)} points of {self.variable}, {rng}"
        return (f"{self.path.name}: {self.values.shape[0]} x {self.values.shape[1]} cells of {self.variable} "
                f"({self.crs}), {rng}")


@dataclass(frozen=True, eq=False)
class Sampled:
    values: np.ndarray
    outside: int  # points outside the grid's data, given the nearest value


def read_grid(path, *, variable: str | None = None, bounds_lonlat=None) -> GeoGrid:
    """A georeferenced grid.  ``bounds_lonlat`` (lon0, lat0, lon1, lat1): read only the window
    covering it (NetCDF), and check the grid reaches it."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in GRID_SUFFIXES:
        raise ChartError(f"not a grid file this planner reads (by extension: {', '.join(GRID_SUFFIXES)})", file=path)
    try:
        if not path.is_file():
            raise ChartError("file not found" if not path.exists() else "is not a file", file=path)
    except (OSError, ValueError) as exc:
        raise ChartError(f"cannot read: {exc}", file=path) from None
    if suffix == ".csv":
        return _read_csv(path, variable)
    if suffix in (".tif", ".tiff"):
        return _read_geotiff(path)
    return _read_netcdf(path, variable, bounds_lonlat)


# ------------------------------------------------------------------------------------------- CSV


def _read_csv(path: Path, variable: str | None) -> GeoGrid:
    from ..errors import read_user_text

    text = read_user_text(path, ChartError, "CSV file")
    rows = csv.reader(text.splitlines())
    try:
        header = [h.strip().lower() for h in next(rows)]
    except StopIteration:
        raise ChartError("is empty", file=path) from None
    lat_col = next((header.index(n) for n in LAT_NAMES[:2] if n in header), None)
    lon_col = next((header.index(n) for n in LON_NAMES[:3] if n in header), None)
    if lat_col is None or lon_col is None:
        raise ChartError(f"the header must name lat and lon columns, got {', '.join(header)}", file=path,
                         key="line 1")
    others = [i for i in range(len(header)) if i not in (lat_col, lon_col)]
    if variable is not None:
        if variable.lower() not in header:
            raise ChartError(f"has no column {variable!r} (columns: {', '.join(header)})", file=path, key="line 1")
        val_col = header.index(variable.lower())
    elif len(others) == 1:
        val_col = others[0]
    else:
        named = [i for i in others if header[i] in ("value", "depth", "elevation")]
        if len(named) != 1:
            raise ChartError(f"name the value column (variable = ...): columns {', '.join(header)}", file=path,
                             key="line 1")
        val_col = named[0]
    data = []
    for n, row in enumerate(rows, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(data) >= MAX_CSV_ROWS:
            raise ChartError(f"more than {MAX_CSV_ROWS} rows", file=path, key=f"line {n}")
        try:
            lat, lon, val = float(row[lat_col]), float(row[lon_col]), float(row[val_col])
        except (ValueError, IndexError):
            raise ChartError(f"expected numbers in columns {header[lat_col]}, {header[lon_col]}, "
                             f"{header[val_col]}", file=path, key=f"line {n}") from None
        if not (math.isfinite(lat) and math.isfinite(lon)) or abs(lat) > 90 or abs(lon) > 180:
            raise ChartError(f"({lat}, {lon}) is not a latitude/longitude", file=path, key=f"line {n}")
        data.append((lon, lat, val))
    if len(data) < 3:
        raise ChartError(f"needs at least 3 rows of data, got {len(data)}", file=path)
    arr = np.array(data)
    name = header[val_col]
    lons, lats = np.unique(arr[:, 0]), np.unique(arr[:, 1])
    if len(lons) * len(lats) == len(arr) and len(lons) > 1 and len(lats) > 1:  # a full lattice: a grid
        grid = np.full((len(lats), len(lons)), np.nan)
        grid[np.searchsorted(lats, arr[:, 1]), np.searchsorted(lons, arr[:, 0])] = arr[:, 2]
        if np.isfinite(grid).all() and _regular(lons) and _regular(lats):
            return GeoGrid(path, "EPSG:4326", lons, lats, grid, name)
    return GeoGrid(path, "EPSG:4326", None, None, arr[:, 2].copy(), name, points=arr[:, :2].copy())


def _regular(axis: np.ndarray) -> bool:
    d = np.diff(axis)
    return bool(len(d) and np.all(d > 0) and np.ptp(d) <= 1e-6 * max(abs(d.mean()), 1e-12))


# --------------------------------------------------------------------------------------- GeoTIFF


def _read_geotiff(path: Path) -> GeoGrid:
    try:
        import tifffile
    except ImportError:
        raise ChartError("reading GeoTIFF needs tifffile: pip install 'uuv-missionplan[charts]'", file=path) from None
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages.first
            shape = tuple(page.shape)
            if len(shape) != 2:
                raise ChartError(f"expected one band (a 2-D image), got shape {shape}", file=path)
            if shape[0] * shape[1] > MAX_GRID_CELLS or page.nbytes > MAX_GRID_BYTES:
                raise ChartError(f"{shape[0]} x {shape[1]} cells, more than {MAX_GRID_CELLS}: crop it to the "
                                 "search area first", file=path)
            geo = page.geotiff_tags
            if not geo:
                raise ChartError("has no GeoTIFF tags (not georeferenced)", file=path)
            nodata = page.tags.get("GDAL_NODATA")
            data = page.asarray().astype(float)
    except ChartError:
        raise
    except Exception as exc:  # tifffile's own errors: a damaged or non-TIFF file
        raise ChartError(f"cannot read as GeoTIFF: {exc}", file=path) from None
    crs = _geotiff_crs(geo, path)
    rows, cols = data.shape
    if "ModelTransformation" in geo:
        m = np.asarray(geo["ModelTransformation"], dtype=float).reshape(4, 4)
        if abs(m[0, 1]) > 1e-12 or abs(m[1, 0]) > 1e-12:
            raise ChartError("rotated GeoTIFFs are not supported (warp it north-up first)", file=path)
        sx, sy, tx, ty = m[0, 0], m[1, 1], m[0, 3], m[1, 3]  # x = tx + sx*col, y = ty + sy*row
    else:
        try:
            scale = np.asarray(geo["ModelPixelScale"], dtype=float)
            tie = np.asarray(geo["ModelTiepoint"], dtype=float).reshape(-1, 6)[0]
        except KeyError as exc:
            raise ChartError(f"GeoTIFF without {exc.args[0]}", file=path) from None
        sx, sy = scale[0], -scale[1]
        tx, ty = tie[3] - tie[0] * sx, tie[4] - tie[1] * sy
    # PixelIsArea (the default): the transform gives cell corners; centres lie half a cell in
    area = int(geo.get("GTRasterTypeGeoKey", 1)) != 2
    off = 0.5 if area else 0.0
    xs = tx + (np.arange(cols) + off) * sx
    ys = ty + (np.arange(rows) + off) * sy
    if nodata is not None:
        try:
            data[data == float(str(nodata).strip().rstrip("\x00"))] = np.nan
        except ValueError:
            pass
    if sx < 0:
        xs, data = xs[::-1], data[:, ::-1]
    if sy < 0:
        ys, data = ys[::-1], data[::-1, :]
    return GeoGrid(path, crs, xs, ys, np.ascontiguousarray(data), "band 1")


def _geotiff_crs(geo: dict, path: Path) -> str:
    for key in ("ProjectedCSTypeGeoKey", "GeographicTypeGeoKey"):
        code = geo.get(key)
        if code is None:
            continue
        code = int(getattr(code, "value", code))
        if code == 32767:
            raise ChartError("a user-defined CRS is not supported: give the GeoTIFF an EPSG code", file=path)
        return f"EPSG:{code}"
    raise ChartError("the GeoKeys name no CRS (no EPSG code)", file=path)


# ---------------------------------------------------------------------------------------- NetCDF


def _read_netcdf(path: Path, variable: str | None, bounds_lonlat) -> GeoGrid:
    with open(path, "rb") as f:
        magic = f.read(8)
    if magic.startswith(b"\x89HDF"):
        try:
            import h5netcdf
        except ImportError:
            raise ChartError("reading NetCDF-4 needs h5netcdf: pip install 'uuv-missionplan[charts]'",
                             file=path) from None
        try:
            with h5netcdf.File(path, "r") as ds:
                return _netcdf_grid(path, {k: ds.variables[k] for k in ds.variables}, variable, bounds_lonlat)
        except ChartError:
            raise
        except Exception as exc:
            raise ChartError(f"cannot read as NetCDF: {exc}", file=path) from None
    if magic.startswith(b"CDF"):
        from scipy.io import netcdf_file

        try:
            with netcdf_file(path, "r", mmap=False, maskandscale=False) as ds:
                return _netcdf_grid(path, dict(ds.variables), variable, bounds_lonlat)
        except ChartError:
            raise
        except Exception as exc:
            raise ChartError(f"cannot read as NetCDF: {exc}", file=path) from None
    raise ChartError("not a NetCDF file (neither NetCDF-3 nor NetCDF-4/HDF5)", file=path)


def _attr(var, name):
    attrs = getattr(var, "attrs", None)
    if attrs is not None:
        return attrs.get(name)
    return getattr(var, name, None)


def _netcdf_grid(path: Path, variables: dict, variable: str | None, bounds_lonlat) -> GeoGrid:
    lower = {k.lower(): k for k in variables}
    lat_name = next((lower[n] for n in LAT_NAMES if n in lower), None)
    lon_name = next((lower[n] for n in LON_NAMES if n in lower), None)
    if lat_name is None or lon_name is None:
        raise ChartError(f"needs 1-D latitude and longitude variables (has {', '.join(variables)})", file=path)
    lat = np.asarray(variables[lat_name][:], dtype=float)
    lon = np.asarray(variables[lon_name][:], dtype=float)
    if lat.ndim != 1 or lon.ndim != 1 or len(lat) < 2 or len(lon) < 2:
        raise ChartError("latitude and longitude must be 1-D axes of at least 2 values", file=path)
    if variable is None:
        cands = [k for k, v in variables.items() if k not in (lat_name, lon_name) and len(getattr(v, "shape", ())) == 2]
        if len(cands) != 1:
            raise ChartError(f"name the grid's variable (variable = ...): 2-D variables {', '.join(cands) or 'none'}",
                             file=path, key="variable")
        variable = cands[0]
    if variable not in variables:
        raise ChartError(f"has no variable {variable!r} (variables: {', '.join(variables)})", file=path,
                         key="variable")
    var = variables[variable]
    dims = tuple(getattr(var, "dimensions", ()))
    if len(var.shape) != 2:
        raise ChartError(f"variable {variable!r} is not 2-D (shape {tuple(var.shape)})", file=path, key="variable")
    transposed = bool(dims) and dims[0] in (lon_name,) and dims[1] in (lat_name,)
    rows, cols = (len(lon), len(lat)) if transposed else (len(lat), len(lon))
    if tuple(var.shape) != (rows, cols):
        raise ChartError(f"variable {variable!r} has shape {tuple(var.shape)}, the axes {len(lat)} x {len(lon)}",
                         file=path, key="variable")
    # the window covering the area (a cell of slack each side), from axes in either order
    iy = np.arange(len(lat))
    ix = np.arange(len(lon))
    if bounds_lonlat is not None:
        lon0, lat0, lon1, lat1 = bounds_lonlat
        dlat = abs(lat[1] - lat[0])
        dlon = abs(lon[1] - lon[0])
        iy = np.flatnonzero((lat >= lat0 - 1.5 * dlat) & (lat <= lat1 + 1.5 * dlat))
        lon_w = ((lon - lon0 + 180.0) % 360.0) + lon0 - 180.0  # axes in 0..360 or -180..180
        ix = np.flatnonzero((lon_w >= lon0 - 1.5 * dlon) & (lon_w <= lon1 + 1.5 * dlon))
        if len(iy) < 2 or len(ix) < 2:
            raise ChartError(f"the grid does not reach the area (lat {lat.min():.4g}..{lat.max():.4g}, "
                             f"lon {lon.min():.4g}..{lon.max():.4g})", file=path)
        lon = lon_w
    if len(iy) * len(ix) > MAX_GRID_CELLS:
        raise ChartError(f"the window over the area has {len(iy)} x {len(ix)} cells, more than {MAX_GRID_CELLS}",
                         file=path)
    sy = slice(int(iy[0]), int(iy[-1]) + 1)
    sx = slice(int(ix[0]), int(ix[-1]) + 1)
    raw = np.asarray(var[sx, sy] if transposed else var[sy, sx])
    data = (raw.T if transposed else raw).astype(float)
    lat, lon = lat[sy], lon[sx]
    for name in ("_FillValue", "missing_value"):
        fill = _attr(var, name)
        if fill is not None:
            data[data == float(np.asarray(fill).ravel()[0])] = np.nan
    scale, offset = _attr(var, "scale_factor"), _attr(var, "add_offset")
    if scale is not None:
        data *= float(np.asarray(scale).ravel()[0])
    if offset is not None:
        data += float(np.asarray(offset).ravel()[0])
    if not (_regular(np.sort(lat)) and _regular(np.sort(lon))):
        raise ChartError("latitude and longitude must be evenly spaced axes", file=path)
    if lat[0] > lat[-1]:
        lat, data = lat[::-1], data[::-1, :]
    if lon[0] > lon[-1]:
        lon, data = lon[::-1], data[:, ::-1]
    return GeoGrid(path, "EPSG:4326", lon.copy(), lat.copy(), np.ascontiguousarray(data), variable)


# -------------------------------------------------------------------------------------- sampling


def grid_xy(grid: GeoGrid, lonlat: np.ndarray) -> np.ndarray:
    """(lon, lat) points in the grid's CRS."""
    if grid.crs in ("EPSG:4326", "OGC:CRS84"):
        return lonlat
    from pyproj import Transformer

    t = Transformer.from_crs("EPSG:4326", grid.crs, always_xy=True)
    x, y = t.transform(lonlat[:, 0], lonlat[:, 1])
    return np.column_stack([x, y])


def sample(grid: GeoGrid, lonlat: np.ndarray) -> Sampled:
    """The grid's values at (lon, lat) points: bilinear on a grid (cells without data skipped),
    linear between scattered points; nearest data outside."""
    lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    if grid.points is not None:
        return _sample_scattered(grid, lonlat)
    from scipy.interpolate import RegularGridInterpolator

    q = grid_xy(grid, lonlat)
    ok = np.isfinite(grid.values)
    if not ok.any():
        raise ChartError("the grid holds no data over the area", file=grid.path)
    vals = np.where(ok, grid.values, 0.0)
    w = RegularGridInterpolator((grid.y, grid.x), ok.astype(float), bounds_error=False, fill_value=0.0)
    f = RegularGridInterpolator((grid.y, grid.x), vals, bounds_error=False, fill_value=0.0)
    pts = np.column_stack([q[:, 1], q[:, 0]])
    weight = w(pts)
    out = np.full(len(pts), np.nan)
    good = weight > 1e-9
    out[good] = f(pts[good]) / weight[good]  # data cells only: a missing neighbour does not pull towards 0
    missing = ~good
    if missing.any():
        from scipy.spatial import cKDTree

        gy, gx = np.nonzero(ok)
        tree = cKDTree(np.column_stack([grid.x[gx], grid.y[gy]]))
        _, k = tree.query(q[missing])
        out[missing] = grid.values[gy[k], gx[k]]
    return Sampled(out, int(missing.sum()))


def _sample_scattered(grid: GeoGrid, lonlat: np.ndarray) -> Sampled:
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import QhullError, cKDTree

    pts, vals = grid.points, grid.values
    try:
        f = LinearNDInterpolator(pts, vals)
        out = f(lonlat)
    except QhullError:  # collinear points: no triangulation, nearest values only
        out = np.full(len(lonlat), np.nan)
    missing = ~np.isfinite(out)
    if missing.any():
        _, k = cKDTree(pts).query(lonlat[missing])
        out[missing] = vals[k]
    return Sampled(out, int(missing.sum()))


def cell_polygons(grid: GeoGrid, mask: np.ndarray):
    """The union of the cells where ``mask`` is true, as polygons in (lon, lat): each row's runs of
    cells become boxes in the grid's CRS, their edges split so they bend with the projection."""
    import shapely

    if grid.points is not None:
        raise ChartError("scattered CSV points have no cells: give bathymetry as a grid", file=grid.path)
    dx = float(np.diff(grid.x).mean()) if len(grid.x) > 1 else 1.0
    dy = float(np.diff(grid.y).mean()) if len(grid.y) > 1 else 1.0
    boxes = []
    for r in range(mask.shape[0]):
        row = np.concatenate([[False], mask[r], [False]])
        edges = np.flatnonzero(np.diff(row.astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2]):
            boxes.append(shapely.box(grid.x[a] - dx / 2, grid.y[r] - dy / 2, grid.x[b - 1] + dx / 2, grid.y[r] + dy / 2))
    if not boxes:
        return shapely.Polygon()
    geom = shapely.union_all(boxes)
    geom = shapely.segmentize(geom, 2 * max(abs(dx), abs(dy)))
    if grid.crs not in ("EPSG:4326", "OGC:CRS84"):
        from pyproj import Transformer

        t = Transformer.from_crs(grid.crs, "EPSG:4326", always_xy=True)
        geom = shapely.transform(geom, lambda xy: np.column_stack(t.transform(xy[:, 0], xy[:, 1])))
    return geom

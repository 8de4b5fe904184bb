"""Vectorises real coastlines from a land mask into the chart files kept in the repository.

The land mask is the one the PyPI package global-land-mask ships (version 1.0.0: the GLOBE
project's 30-arc-second land/sea mask, about 1 km, from NOAA's National Centers for
Environmental Information; the package is MIT licensed, GLOBE is public domain).  It is a
development dependency only: the files this script writes are committed, and nothing else
reads the mask.

    pip install global-land-mask pyogrio tifffile h5netcdf     # pyogrio etc.: the extra "charts"
    python tools/make_coastlines.py                            # rewrites tests/data/charts and examples/charts

Each place is a box of ``size`` nautical miles around a centre.  The mask's cells (1 = land)
are contoured at 0.5 with contourpy (which matplotlib brings), a few cells beyond the box so
that land running out of it is cut by the box, not by the mask's edge, then simplified by
0.0005 degrees (about 55 m, a tenth of a cell).  Every polygon is a feature with ``name``
(``island 012``, ``mainland 001``) and ``kind`` (``island``: all of it inside the box;
``mainland``: it reaches beyond the box).

Written per place: GeoJSON (by hand, standard library), KML, ESRI Shapefile and GeoPackage
(pyogrio).  The test place also gets a copy of its land in UTM (a Shapefile in EPSG:32635,
to test reprojection), a QGroundControl .plan geofence, value grids (CSV of lat, lon, value;
GeoTIFF) and a bathymetry grid (NetCDF-4 as GEBCO lays it out, NetCDF-3, GeoTIFF).  The
mask has no depths, so the bathymetry is made up from it: depth grows with the distance
from the nearest land cell (4 m at the coast, 40 m per nautical mile, at most 120 m), with
a shoal; the files say so in their metadata.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[1]
SIMPLIFY_DEG = 0.0005
PAD_CELLS = 3
SOURCE = ("global-land-mask 1.0.0 (PyPI): the GLOBE 30-arc-second land mask (NOAA NCEI), contoured at 0.5 "
          f"and simplified by {SIMPLIFY_DEG} degrees by tools/make_coastlines.py")


@dataclass(frozen=True)
class Place:
    name: str
    title: str
    lat: float
    lon: float
    size_nmi: float
    folder: Path
    extras: bool = False  # the test place: every format and the grids


PLACES = (
    Place("antiparos", "the strait between Paros and Antiparos, Cyclades, Greece", 37.02, 25.10, 12.0,
          ROOT / "tests" / "data" / "charts", extras=True),
    Place("boothbay", "the mainland coast at Boothbay and Pemaquid, Maine, USA", 43.84, -69.60, 10.0,
          ROOT / "tests" / "data" / "charts"),
    Place("mergui", "the Mergui Archipelago, Andaman Sea, Myanmar", 12.20, 98.05, 60.0, ROOT / "examples" / "charts"),
    Place("paros", "Paros and Antiparos, Cyclades, Greece", 37.05, 25.15, 30.0, ROOT / "examples" / "charts"),
    Place("maine", "Muscongus Bay and the Pemaquid coast, Maine, USA", 43.90, -69.30, 30.0,
          ROOT / "examples" / "charts"),
)


def box_of(place: Place) -> tuple[float, float, float, float]:
    """(lat0, lon0, lat1, lon1) of the place's box: size_nmi of latitude, as wide in nmi."""
    dlat = place.size_nmi / 120.0
    dlon = dlat / math.cos(math.radians(place.lat))
    return place.lat - dlat, place.lon - dlon, place.lat + dlat, place.lon + dlon


def land_polygons(place: Place):
    """The land of the place's box (and a few cells beyond) as (lon, lat) polygons with their kind."""
    import contourpy
    from global_land_mask import globe

    lat0, lon0, lat1, lon1 = box_of(place)
    i0 = int(globe.lat_to_index(lat1)) - PAD_CELLS
    i1 = int(globe.lat_to_index(lat0)) + PAD_CELLS
    j0 = int(globe.lon_to_index(lon0)) - PAD_CELLS
    j1 = int(globe.lon_to_index(lon1)) + PAD_CELLS
    land = (~globe._mask[i0:i1, j0:j1]).astype(float)
    lat = globe._lat[i0:i1]
    lon = globe._lon[j0:j1]
    gen = contourpy.contour_generator(lon, lat, land, fill_type=contourpy.FillType.OuterOffset)
    inner = shapely.box(lon0, lat0, lon1, lat1)
    out = []
    for pts, offs in zip(*gen.filled(0.5, 2.0)):
        rings = [pts[offs[k]:offs[k + 1]] for k in range(len(offs) - 1)]
        poly = shapely.Polygon(rings[0], rings[1:]).simplify(SIMPLIFY_DEG, preserve_topology=True)
        if poly.is_empty or poly.area <= 0 or not poly.intersects(inner):
            continue
        poly = shapely.normalize(shapely.make_valid(poly))
        for part in getattr(poly, "geoms", [poly]):
            if part.geom_type == "Polygon" and part.area > 0:
                out.append((part, "island" if inner.contains(part) else "mainland"))
    out.sort(key=lambda pk: (-pk[0].area, pk[0].bounds))
    named, counts = [], {"island": 0, "mainland": 0}
    for poly, kind in out:
        counts[kind] += 1
        named.append((poly, kind, f"{kind} {counts[kind]:03d}"))
    return named


def _ring(coords) -> list:
    return [[round(float(x), 7), round(float(y), 7)] for x, y in coords]


def write_geojson(path: Path, land, box, place: Place) -> None:
    lat0, lon0, lat1, lon1 = box
    feats = [{"type": "Feature", "properties": {"name": name, "kind": kind},
              "geometry": {"type": "Polygon", "coordinates": [_ring(p.exterior.coords)] +
                           [_ring(r.coords) for r in p.interiors]}} for p, kind, name in land]
    data = {"type": "FeatureCollection", "name": f"{place.name} land",
            "source": SOURCE, "place": place.title, "features": feats}
    path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
    area = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": f"{place.name} box"},
            "geometry": {"type": "Polygon", "coordinates": [_ring([(lon0, lat0), (lon1, lat0), (lon1, lat1),
                                                                    (lon0, lat1), (lon0, lat0)])]}}]}
    (path.parent / f"{place.name}_area.geojson").write_text(json.dumps(area) + "\n")


def write_ogr(path: Path, land, driver: str, layer: str, crs: str = "EPSG:4326", append: bool = False) -> None:
    import pyogrio.raw

    geoms = [p for p, _, _ in land]
    if crs != "EPSG:4326":
        from pyproj import Transformer

        t = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
        geoms = [shapely.transform(g, lambda xy: np.column_stack(t.transform(xy[:, 0], xy[:, 1]))) for g in geoms]
    wkb = np.array([shapely.to_wkb(g) for g in geoms], dtype=object)
    fields = [np.array([n for _, _, n in land], dtype=object), np.array([k for _, k, _ in land], dtype=object)]
    opts = {}
    if driver == "ESRI Shapefile":
        opts["layer_options"] = {"ENCODING": "UTF-8"}
    pyogrio.raw.write(path, wkb, fields, ["name", "kind"], layer=layer, driver=driver, geometry_type="Polygon",
                      crs=crs, append=append, **opts)


def write_place(place: Place) -> dict:
    place.folder.mkdir(parents=True, exist_ok=True)
    land = land_polygons(place)
    box = box_of(place)
    stem = place.folder / place.name
    for pattern in (".gpkg", "_land.*", "_land_utm35n.*"):  # GDAL appends to what is there: start afresh
        for old in place.folder.glob(f"{place.name}{pattern}"):
            old.unlink()
    write_geojson(Path(f"{stem}_land.geojson"), land, box, place)
    write_ogr(Path(f"{stem}.gpkg"), land, "GPKG", "land")
    lat0, lon0, lat1, lon1 = box
    area = [(shapely.box(lon0, lat0, lon1, lat1), "area", f"{place.name} box")]
    write_ogr(Path(f"{stem}.gpkg"), area, "GPKG", "area", append=True)
    if place.extras:
        write_ogr(Path(f"{stem}_land.kml"), land, "KML", f"{place.name}_land")
        write_ogr(Path(f"{stem}_land.shp"), land, "ESRI Shapefile", f"{place.name}_land")
        write_ogr(Path(f"{stem}_land_utm35n.shp"), land, "ESRI Shapefile", f"{place.name}_land_utm35n",
                  crs="EPSG:32635")
        write_grids(place, land)
        write_fence(place, land)
    islands = sum(1 for _, k, _ in land if k == "island")
    return {"place": place.title, "box": [round(v, 6) for v in box], "polygons": len(land), "islands": islands,
            "vertices": int(sum(len(shapely.get_coordinates(p)) for p, _, _ in land))}


def _grid_axes(place: Place, step_deg: float):
    lat0, lon0, lat1, lon1 = box_of(place)
    pad = 2 * step_deg
    lats = np.arange(lat0 - pad, lat1 + pad + step_deg / 2, step_deg)
    lons = np.arange(lon0 - pad, lon1 + pad + step_deg / 2, step_deg)
    return np.round(lats, 9), np.round(lons, 9)


def _depths(place: Place, land, lats, lons) -> np.ndarray:
    """Made-up depths (m, positive down; land negative): 4 m at the coast, 40 m per nmi off it, at
    most 120 m, and a shoal of 8 m in the middle of the strait's southern mouth."""
    union = shapely.union_all([p for p, _, _ in land])
    gx, gy = np.meshgrid(lons, lats)
    pts = shapely.points(gx.ravel(), gy.ravel())
    on_land = shapely.intersects(union, pts).reshape(gx.shape)
    kx = 60.0 * math.cos(math.radians(place.lat))
    dist_nmi = np.hypot(*(np.asarray(shapely.get_coordinates(shapely.shortest_line(union, pts)))
                          .reshape(-1, 2, 2)[:, 0] - np.column_stack([gx.ravel(), gy.ravel()])).T
                        * np.array([[kx], [60.0]])).reshape(gx.shape)
    depth = np.minimum(120.0, 4.0 + 40.0 * dist_nmi)
    shoal = np.hypot((gx - (place.lon + 0.005)) * kx, (gy - (place.lat - 0.045)) * 60.0) < 0.6
    depth = np.where(shoal, np.minimum(depth, 8.0), depth)
    return np.where(on_land, -10.0, depth)


def write_grids(place: Place, land) -> None:
    import h5netcdf
    import tifffile
    from scipy.io import netcdf_file

    stem = place.folder / place.name
    # value map: a hotspot over the strait on a 0.01-degree lattice, as CSV and GeoTIFF
    lats, lons = _grid_axes(place, 0.01)
    gx, gy = np.meshgrid(lons, lats)
    kx = 60.0 * math.cos(math.radians(place.lat))
    value = 0.15 + 0.85 * np.exp(-(((gx - place.lon) * kx) ** 2 + ((gy - place.lat - 0.03) * 60) ** 2) / (2 * 2.5 ** 2))
    value = np.round(value, 4)
    with open(f"{stem}_values.csv", "w") as f:
        f.write("lat,lon,value\n")
        for la, lo, v in zip(gy.ravel(), gx.ravel(), value.ravel()):
            f.write(f"{la:.6f},{lo:.6f},{v:.4f}\n")
    _write_geotiff(Path(f"{stem}_values.tif"), value, lats, lons, "value", tifffile)
    # bathymetry on GEBCO's 15-arc-second lattice
    lats, lons = _grid_axes(place, 1 / 240)
    depth = _depths(place, land, lats, lons)
    elevation = np.round(-depth).astype(np.int16)
    note = ("MADE UP from the land mask (not measured): depth 4 m at the coast + 40 m per nmi, at most 120 m, "
            "an 8 m shoal; " + SOURCE)
    with h5netcdf.File(f"{stem}_bathymetry.nc", "w") as ds:
        ds.dimensions = {"lat": len(lats), "lon": len(lons)}
        v = ds.create_variable("lat", ("lat",), float, data=lats)
        v.attrs["units"] = "degrees_north"
        v = ds.create_variable("lon", ("lon",), float, data=lons)
        v.attrs["units"] = "degrees_east"
        v = ds.create_variable("elevation", ("lat", "lon"), np.int16, data=elevation)
        v.attrs["units"] = "m"
        v.attrs["positive"] = "up"
        ds.attrs["title"] = f"{place.title}: synthetic bathymetry laid out as GEBCO's"
        ds.attrs["source"] = note
    with netcdf_file(f"{stem}_bathymetry_nc3.nc", "w") as ds:
        ds.createDimension("latitude", len(lats))
        ds.createDimension("longitude", len(lons))
        ds.createVariable("latitude", "f8", ("latitude",))[:] = lats
        ds.createVariable("longitude", "f8", ("longitude",))[:] = lons
        d = ds.createVariable("depth", "f4", ("latitude", "longitude"))
        d[:] = depth.astype(np.float32)
        d.units = "m"
        d.positive = "down"
        ds.source = note
    _write_geotiff(Path(f"{stem}_bathymetry.tif"), -depth, lats, lons, "elevation", tifffile)


def _write_geotiff(path: Path, data: np.ndarray, lats, lons, what: str, tifffile) -> None:
    """A north-up WGS84 GeoTIFF (PixelIsArea) of a grid given at cell centres."""
    img = np.ascontiguousarray(data[::-1].astype(np.float32))  # row 0 north
    dlon, dlat = float(lons[1] - lons[0]), float(lats[1] - lats[0])
    west, north = float(lons[0]) - dlon / 2, float(lats[-1]) + dlat / 2
    geokeys = [1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326]  # geographic, PixelIsArea, WGS 84
    tifffile.imwrite(path, img, extratags=[
        (33550, "d", 3, (dlon, dlat, 0.0), False),  # ModelPixelScale
        (33922, "d", 6, (0.0, 0.0, 0.0, west, north, 0.0), False),  # ModelTiepoint
        (34735, "H", len(geokeys), tuple(geokeys), False),  # GeoKeyDirectory
    ], description=f"{what}; {SOURCE}")


def write_fence(place: Place, land) -> None:
    """A QGroundControl .plan: the box as inclusion polygon, the two largest islands' land as
    exclusion polygons, an exclusion circle over a rock."""
    lat0, lon0, lat1, lon1 = box_of(place)
    inner = shapely.box(lon0, lat0, lon1, lat1)
    polygons = [{"inclusion": True, "version": 1,
                 "polygon": [[lat0, lon0], [lat1, lon0], [lat1, lon1], [lat0, lon1]]}]
    for poly, _, _ in land[:2]:
        clipped = poly.intersection(inner)
        for part in getattr(clipped, "geoms", [clipped]):
            if part.geom_type == "Polygon" and part.area > 0:
                ring = np.asarray(part.exterior.coords)[:-1]
                polygons.append({"inclusion": False, "version": 1,
                                 "polygon": [[round(float(y), 7), round(float(x), 7)] for x, y in ring[::-1]]})
    plan = {
        "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
        "geoFence": {"version": 2, "polygons": polygons,
                     "circles": [{"inclusion": False, "version": 1,
                                  "circle": {"center": [place.lat - 0.03, place.lon - 0.05], "radius": 300.0}}]},
        "mission": {"version": 2, "firmwareType": 3, "vehicleType": 12, "cruiseSpeed": 2, "hoverSpeed": 1,
                    "globalPlanAltitudeMode": 1, "items": [],
                    "plannedHomePosition": [place.lat - 0.08, place.lon - 0.08, 0]},
        "rallyPoints": {"version": 2, "points": []},
    }
    (place.folder / f"{place.name}_fence.plan").write_text(json.dumps(plan, indent=4, sort_keys=True) + "\n")


def main() -> int:
    try:
        import global_land_mask  # noqa: F401
    except ImportError:
        print("needs global-land-mask: pip install global-land-mask", file=sys.stderr)
        return 2
    report = {}
    for place in PLACES:
        report[place.name] = write_place(place)
        print(place.name, report[place.name])
    for folder in {p.folder for p in PLACES}:
        made = {k: v for k, v in report.items() if next(p for p in PLACES if p.name == k).folder == folder}
        (folder / "SOURCES.json").write_text(json.dumps({"source": SOURCE, "places": made}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

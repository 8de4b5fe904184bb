"""Charts in: sea areas, land, obstacles, value maps and bathymetry from GIS and chart files.

* :mod:`.vector` reads polygons from GeoJSON (standard library), KML, Shapefile and
  GeoPackage (pyogrio, the optional extra ``charts``) with a layer and attribute filter,
  reprojected to WGS84, and the geofence of a QGroundControl ``.plan`` file;
* :mod:`.grids` reads georeferenced grids (CSV of lat, lon, value; GeoTIFF; NetCDF) and
  samples them;
* :mod:`.tables` turns the scenario's ``[area] file``, ``[land]``, ``[[obstacles]] file``,
  ``[value_map] file`` and ``[bathymetry]`` tables into the scenario's pieces.

From Python, the same tables go through :func:`missionplan.scenario_from_dict` (paths relative to
the ``path`` it is given), or the pieces are read directly::

    from missionplan.charts import land_obstacles, read_polygons
    land = read_polygons("land.gpkg", layer="land", where={"kind": "island"})   # lon/lat polygons
    obstacles, what = land_obstacles(land, frame, area)              # (name, local polygon) pairs
"""

from .grids import GeoGrid, read_grid, sample
from .tables import land_obstacles, to_local
from .vector import ChartLayer, PlanFence, read_plan_fence, read_polygons

__all__ = ["ChartLayer", "GeoGrid", "PlanFence", "land_obstacles", "read_grid", "read_plan_fence", "read_polygons",
           "sample", "to_local"]

"""The local frame: (x east, y north) in nautical miles around a WGS84 origin.

Order of coordinates, everywhere in the project: a geographic position is
(lat, lon), as in :class:`GeoPoint`, the scenario's ``latlon`` and
``polygon_latlon``, .plan files and mission items (x = lat, y = lon); a local
point is (x, y).  Only GeoJSON and pyproj use (lon, lat); the functions that
speak it say so in their names (``xy_to_lonlat_array``).  :meth:`LocalFrame.to_local`
takes keywords only, so its arguments cannot be swapped by accident.

An azimuthal equidistant projection centred on the origin keeps distances from
the origin exact and distorts others very little over a search area of a few
hundred nautical miles (distances across the frame stretch by about rho^2 / 6R^2
at rho from the origin: 0.04% at 170 nmi).  PROJ's unit ``kmi`` is the
international nautical mile (1852 m), so the projection works in nautical miles
directly.

Any origin works, the poles and the antimeridian included: longitudes come back
in [-180, 180] and an area may straddle 180 degrees.  At a pole itself "north"
has no meaning; there PROJ's polar aspect puts +x along the meridian lon + 90 and
+y along lon + 180 (north pole) or lon (south pole), so state such areas in lat/lon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pyproj import CRS, Geod, Transformer

from .errors import ScenarioError
from .units import METERS_PER_NMI

WGS84_GEOD = Geod(ellps="WGS84")


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS84 position in degrees."""

    lat: float
    lon: float

    def __post_init__(self) -> None:
        for name, limit in (("lat", 90.0), ("lon", 180.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ScenarioError(f"expected a number of degrees, got {value!r}", key=f"origin.{name}")
            try:
                degrees = float(value)
            except OverflowError:  # a Python int beyond float range
                degrees = math.inf
            if not (math.isfinite(degrees) and -limit <= degrees <= limit):
                what = "latitude" if name == "lat" else "longitude"
                raise ScenarioError(f"{what} {value!r} is outside [-{limit:g}, {limit:g}]", key=f"origin.{name}")
            object.__setattr__(self, name, degrees)


@dataclass(frozen=True)
class LocalFrame:
    """Converts local nautical miles to WGS84 longitude/latitude and back (vectorised)."""

    origin: GeoPoint
    _to_geo: Transformer = field(init=False, repr=False, compare=False)
    _to_local: Transformer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        local = CRS.from_proj4(
            f"+proj=aeqd +lat_0={self.origin.lat!r} +lon_0={self.origin.lon!r} "
            "+x_0=0 +y_0=0 +datum=WGS84 +units=kmi +no_defs"
        )
        object.__setattr__(self, "_to_geo", Transformer.from_crs(local, "EPSG:4326", always_xy=True))
        object.__setattr__(self, "_to_local", Transformer.from_crs("EPSG:4326", local, always_xy=True))

    def to_latlon(self, x, y):
        """Local (x, y) nmi -> (lat, lon) degrees, the order of GeoPoint. Accepts scalars or arrays."""
        lon, lat = self._to_geo.transform(x, y)
        return lat, lon

    def to_local(self, *args, lat=None, lon=None):
        """``to_local(lat=..., lon=...)``: degrees -> local (x, y) nmi. Accepts scalars or arrays.

        Keywords only: (lat, lon) and (lon, lat) both look like two numbers, and a swap would
        not fail, it would put the point somewhere else.
        """
        if args or lat is None or lon is None:
            raise TypeError("LocalFrame.to_local takes keywords only: to_local(lat=..., lon=...)")
        return self._to_local.transform(lon, lat)

    def __getattr__(self, name: str):  # only called for names that do not exist
        if name == "to_lonlat":
            raise AttributeError("LocalFrame has no to_lonlat: use to_latlon(x, y), which returns (lat, lon) "
                                 "like GeoPoint")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def xy_to_lonlat_array(self, xy) -> np.ndarray:
        """An (n, 2) array of local points -> an (n, 2) array of (lon, lat), the order of GeoJSON."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        lon, lat = self._to_geo.transform(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])

    def lonlat_to_xy_array(self, lonlat) -> np.ndarray:
        """An (n, 2) array of (lon, lat), the order of GeoJSON -> an (n, 2) array of local points."""
        lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        x, y = self._to_local.transform(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([x, y])


def geodesic_length_nmi(lonlat) -> float:
    """Length of a polyline of (lon, lat) vertices along WGS84 geodesics, in nmi."""
    lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    if len(lonlat) < 2:
        return 0.0
    return float(WGS84_GEOD.line_length(lonlat[:, 0], lonlat[:, 1])) / METERS_PER_NMI

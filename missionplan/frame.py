"""The local frame: (x east, y north) in nautical miles around a WGS84 origin.

An azimuthal equidistant projection centred on the origin keeps distances from
the origin exact and distorts others very little over a search area of a few
hundred nautical miles.  PROJ's unit ``kmi`` is the international nautical mile
(1852 m), so the projection works in nautical miles directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyproj import CRS, Geod, Transformer

from .errors import ScenarioError

WGS84_GEOD = Geod(ellps="WGS84")


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS84 position in degrees."""

    lat: float
    lon: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lat) and -90.0 <= self.lat <= 90.0):
            raise ScenarioError(f"latitude {self.lat!r} is outside [-90, 90]", key="lat")
        if not (np.isfinite(self.lon) and -180.0 <= self.lon <= 180.0):
            raise ScenarioError(f"longitude {self.lon!r} is outside [-180, 180]", key="lon")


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

    def to_lonlat(self, x, y):
        """Local (x, y) nmi -> (lon, lat) degrees. Accepts scalars or arrays."""
        return self._to_geo.transform(x, y)

    def to_local(self, lon, lat):
        """(lon, lat) degrees -> local (x, y) nmi. Accepts scalars or arrays."""
        return self._to_local.transform(lon, lat)

    def xy_to_lonlat_array(self, xy) -> np.ndarray:
        """An (n, 2) array of local points -> an (n, 2) array of (lon, lat)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        lon, lat = self.to_lonlat(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])

    def lonlat_to_xy_array(self, lonlat) -> np.ndarray:
        lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        x, y = self.to_local(lonlat[:, 0], lonlat[:, 1])
        return np.column_stack([x, y])


def geodesic_length_nmi(lonlat) -> float:
    """Length of a polyline of (lon, lat) vertices along WGS84 geodesics, in nmi."""
    lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    if len(lonlat) < 2:
        return 0.0
    return float(WGS84_GEOD.line_length(lonlat[:, 0], lonlat[:, 1])) / 1852.0

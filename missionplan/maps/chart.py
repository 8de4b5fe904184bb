"""Chart coordinates, graticule, scale bar and the look shared by the PNG and HTML maps.

A chart is north up in nautical miles: x = (lon - lon_c) * kx, y = (lat - lat_c) * ky, with
kx and ky the WGS84 lengths of a degree of longitude and of latitude at the chart's central
latitude (an equidistant cylindrical chart true to scale at its centre, where meridians
and parallels are straight lines, so the graticule is a square grid).  Near a pole, or
when the area spans too many degrees of longitude for such a chart, the chart falls back to
the planner's own local frame (x east, y north of the origin, in nmi) without a graticule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from ..errors import UserInputError
from ..units import METERS_PER_NMI

WGS84_A = 6378137.0
WGS84_E2 = 0.0066943799901413165  # first eccentricity squared
MAX_GEOGRAPHIC_LAT = 80.0  # a lat/lon chart beyond this latitude is too distorted
MAX_GEOGRAPHIC_LON_SPAN = 60.0

# Graticule steps in arc minutes, and scale-bar lengths in nmi, from fine to coarse.
GRATICULE_STEPS_MIN = (0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1, 2, 5, 10, 15, 20, 30,
                       60, 120, 300, 600, 900, 1200, 1800, 2700)
SCALE_LENGTHS_NMI = (0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000)

# One colour per vehicle, strong enough to read over the light value-class shading; more
# vehicles than colours repeat them with another dash pattern.
ROUTE_COLOURS = ("#4363d8", "#e6194b", "#3cb44b", "#f58231", "#911eb4", "#469990", "#f032e6", "#800000",
                 "#000075", "#808000", "#00a5c8", "#c9a400", "#9a6324", "#ff6f91", "#5b5b5b", "#00c47a")
DASHES = ("solid", "dashed", "dashdot", "dotted")
CLASS_COLOURS = {"high": "#c8502a", "low": "#2f6fae", "all": "#2e8b57"}  # points and disc outlines
REGION_FILL = {"high": "#fbe3cf", "low": "#dceaf7"}
CLASS_LABELS = {"high": "high-value water", "low": "low-value water", "all": "water"}
LAND_FILL, LAND_EDGE = "#cdbb8f", "#6f5f3c"
SEA_FILL = "#ffffff"
FENCE_COLOURS = {True: "#1a9850", False: "#d73027"}  # inclusion, exclusion
# Zones: water too shallow for a class (its own no-go), and water no vehicle can search (left out)
ZONE_STYLE = {"no_go": ("#8c6d31", "#8c6d31"), "left_out": ("#e7298a", "#b3005c")}  # (fill, edge)


def route_style(index: int) -> tuple[str, str]:
    """(colour, matplotlib dash name) of the index-th vehicle."""
    n = len(ROUTE_COLOURS)
    return ROUTE_COLOURS[index % n], DASHES[(index // n) % len(DASHES)]


def degree_scales(lat_deg):
    """(nmi per degree of longitude, nmi per degree of latitude) on WGS84 at ``lat_deg`` (scalar or array)."""
    phi = np.radians(np.asarray(lat_deg, dtype=float))
    w = 1.0 - WGS84_E2 * np.sin(phi) ** 2
    n = WGS84_A / np.sqrt(w)  # prime vertical radius
    m = WGS84_A * (1.0 - WGS84_E2) / w ** 1.5  # meridional radius
    per_rad = math.pi / 180.0 / METERS_PER_NMI
    kx, ky = n * np.cos(phi) * per_rad, m * per_rad
    if np.ndim(kx) == 0:
        return float(kx), float(ky)
    return kx, ky


def unwrap_lon(lon, centre: float):
    """Longitudes within 180 degrees of ``centre`` (an area across the antimeridian stays whole)."""
    return centre + (np.asarray(lon, dtype=float) - centre + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class Chart:
    """Chart coordinates of one map (see the module doc)."""

    geographic: bool
    lat_c: float
    lon_c: float
    kx: float  # nmi per degree of longitude at lat_c
    ky: float  # nmi per degree of latitude at lat_c
    origin: tuple[float, float]  # (lat, lon) of the planner's frame, for the local fallback

    def xy(self, lonlat) -> np.ndarray:
        """(n, 2) (lon, lat) -> (n, 2) chart nmi."""
        ll = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        if not self.geographic:
            return self._frame().lonlat_to_xy_array(ll)
        x = (unwrap_lon(ll[:, 0], self.lon_c) - self.lon_c) * self.kx
        y = (ll[:, 1] - self.lat_c) * self.ky
        return np.column_stack([x, y])

    def lon_of(self, x):
        return self.lon_c + np.asarray(x, dtype=float) / self.kx

    def lat_of(self, y):
        return self.lat_c + np.asarray(y, dtype=float) / self.ky

    def disc_semi_axes(self, lonlat, radius_nmi) -> tuple[np.ndarray, np.ndarray]:
        """Chart semi-axes (x, y) of discs of ``radius_nmi`` around (lon, lat) points (ellipses off lat_c)."""
        r = np.asarray(radius_nmi, dtype=float)
        if not self.geographic:
            return r, r
        kx, ky = degree_scales(np.asarray(lonlat, dtype=float).reshape(-1, 2)[:, 1])
        return r * self.kx / kx, r * self.ky / ky

    def geometry(self, geom):
        """A shapely geometry in (lon, lat) -> the same in chart nmi."""
        return shapely.transform(geom, self.xy)

    def _frame(self):
        from ..frame import GeoPoint, LocalFrame

        return LocalFrame(GeoPoint(*self.origin))


def chart_for(scene) -> Chart:
    """The chart of a scene: centred on its sea area."""
    lat0, lon0 = scene.origin
    ring = np.asarray(scene.area.exterior.coords)
    lons = unwrap_lon(ring[:, 0], lon0)
    lats = ring[:, 1]
    lat_c = 0.5 * (float(lats.min()) + float(lats.max()))
    lon_c = 0.5 * (float(lons.min()) + float(lons.max()))
    geographic = (float(np.abs(lats).max()) <= MAX_GEOGRAPHIC_LAT
                  and float(lons.max() - lons.min()) <= MAX_GEOGRAPHIC_LON_SPAN)
    kx, ky = degree_scales(lat_c)
    return Chart(geographic, lat_c, lon_c, kx, ky, (lat0, lon0))


def graticule_step(span_deg: float, max_lines: int) -> float:
    """The finest step (arc minutes) that draws at most ``max_lines`` lines over ``span_deg``."""
    for step in GRATICULE_STEPS_MIN:
        if span_deg * 60.0 / step <= max_lines:
            return float(step)
    return float(GRATICULE_STEPS_MIN[-1])


def graticule_ticks(lo_deg: float, hi_deg: float, step_min: float) -> np.ndarray:
    """Multiples of ``step_min`` arc minutes within [lo_deg, hi_deg], in degrees."""
    k0 = math.ceil(lo_deg * 60.0 / step_min - 1e-9)
    k1 = math.floor(hi_deg * 60.0 / step_min + 1e-9)
    return np.arange(k0, k1 + 1) * step_min / 60.0


def _minute_decimals(step_min: float) -> int:
    for d in range(4):
        if abs(step_min * 10 ** d - round(step_min * 10 ** d)) < 1e-9:
            return d
    return 4


def dm_label(deg: float, axis: str, step_min: float = 1.0) -> str:
    """A latitude (axis "lat") or longitude ("lon") as degrees and minutes: 19°30′N, 114°05.5′E.

    Minutes get as many decimals as ``step_min`` needs; whole degrees drop the minutes
    when the step is a whole degree or more.
    """
    if axis == "lon":
        deg = (float(deg) + 180.0) % 360.0 - 180.0
        if abs(deg + 180.0) < 1e-12:
            deg = 180.0
        hemi = "E" if deg > 0 else "W" if deg < 0 else ""
        if abs(deg) == 180.0:
            hemi = ""
    else:
        hemi = "N" if deg > 0 else "S" if deg < 0 else ""
    dec = _minute_decimals(step_min)
    total = round(abs(float(deg)) * 60.0, dec)
    d = int(total // 60)
    m = round(total - 60 * d, dec)
    if m >= 60:
        d, m = d + 1, 0.0
    if total == 0:
        hemi = ""
    if m == 0 and step_min >= 60:
        return f"{d}°{hemi}"
    width = 2 + (dec + 1 if dec else 0)
    return f"{d}°{m:0{width}.{dec}f}′{hemi}"


def parse_dm(label: str) -> float:
    """The inverse of :func:`dm_label` (degrees, west and south negative)."""
    import re

    m = re.fullmatch(r"(\d+)°(?:(\d+(?:\.\d+)?)′)?([NSEW]?)", label.strip())
    if m is None:
        raise UserInputError(f"not a degree-minute label: {label!r}", key="label")
    value = int(m[1]) + (float(m[2]) if m[2] else 0.0) / 60.0
    return -value if m[3] in ("S", "W") else value


def scale_length(width_nmi: float, share: float = 0.25) -> float:
    """The longest round scale-bar length (nmi) up to ``share`` of ``width_nmi``."""
    best = SCALE_LENGTHS_NMI[0]
    for length in SCALE_LENGTHS_NMI:
        if length <= share * width_nmi:
            best = length
    return float(best)


def fmt_nmi(length: float) -> str:
    return f"{length:g} nmi"

"""How far a length measured in a scenario's local frame may exceed the geodesic length, computed
with pyproj alone (not with missionplan.frame), for the tests that compare the two."""

from __future__ import annotations

import numpy as np
from pyproj import Geod

GEOD = Geod(ellps="WGS84")

# The least radius of curvature on WGS84 (the meridian's, at the equator): a bound on the earth's curvature.
R_MIN_M = 6335439.0


def local_stretch_bound(lonlat: np.ndarray, origin) -> float:
    """How much longer a path measured in the local frame (azimuthal equidistant around ``origin``)
    may be than the geodesic path through the same vertices, as a share of the geodesic length.

    The frame keeps distances from the origin and stretches those across by c / sin(c), c the
    distance from the origin over the earth's radius; along a straight local segment the distance
    from the origin is largest at an end, so each segment is stretched at most by its far end's
    factor.  The factor is taken for the least radius of curvature, so the bound is safe on the
    ellipsoid.  (A centimetre per point allows for the files' lat/lon decimals, 1e-8 degrees or finer.)"""
    _, _, from_origin = GEOD.inv(np.full(len(lonlat), origin.lon), np.full(len(lonlat), origin.lat),
                                 lonlat[:, 0], lonlat[:, 1])
    c = np.maximum(from_origin[:-1], from_origin[1:]) / R_MIN_M
    stretch = np.where(c > 0, c / np.sin(np.maximum(c, 1e-12)), 1.0) - 1.0
    _, _, legs = GEOD.inv(lonlat[:-1, 0], lonlat[:-1, 1], lonlat[1:, 0], lonlat[1:, 1])
    return float((stretch * legs).sum() + 0.01 * len(lonlat)) / float(legs.sum())

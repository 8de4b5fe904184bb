"""The local frame against pyproj.Geod's geodesics (never against the frame itself)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from pyproj import Geod

from missionplan.errors import ScenarioError
from missionplan.frame import GeoPoint, LocalFrame
from missionplan.scenario import scenario_from_dict

GEOD = Geod(ellps="WGS84")
NMI = 1852.0
MM_IN_NMI = 1e-3 / NMI

# The examples' origins, the equator, high latitudes, both poles and both sides of the antimeridian.
ORIGINS = [(19.5, 114.5), (20.0, 115.0), (0.0, 0.0), (-33.9, 18.4), (60.0, -150.0), (78.2, 15.6),
           (89.9, 45.0), (90.0, 0.0), (-90.0, 0.0), (-12.0, 180.0), (52.0, -180.0), (-40.0, 179.95)]


def box(half: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.linspace(-half, half, n), np.linspace(-half, half, n))
    return x.ravel(), y.ravel()


@pytest.mark.parametrize("lat,lon", ORIGINS)
def test_round_trip_under_a_millimetre_over_200_nmi(lat, lon):
    frame = LocalFrame(GeoPoint(lat, lon))
    x, y = box(100.0, 201)  # 200 x 200 nmi around the origin, every nautical mile
    lat_, lon_ = frame.to_latlon(x, y)
    assert np.all(np.abs(lat_) <= 90) and np.all(np.abs(lon_) <= 180)
    x2, y2 = frame.to_local(lat=lat_, lon=lon_)
    assert np.max(np.hypot(x2 - x, y2 - y)) < MM_IN_NMI
    # The other way round, measured on the ellipsoid: lon/lat -> local -> lon/lat.
    lat3, lon3 = frame.to_latlon(x2, y2)
    _, _, d = GEOD.inv(lon_, lat_, lon3, lat3)
    assert np.max(d) < 1e-3


@pytest.mark.parametrize("lat,lon", ORIGINS)
def test_distances_from_origin_and_directions_match_geodesics(lat, lon):
    """Points a known geodesic distance and azimuth away (Geod.fwd) land at (d sin az, d cos az).

    This pins 1 nmi = 1852 m exactly and x east, y north (away from the poles).
    """
    frame = LocalFrame(GeoPoint(lat, lon))
    rng = np.random.default_rng(3)
    az = rng.uniform(-180, 180, 500)
    dist_nmi = rng.uniform(0, 150, 500)
    lon2, lat2, _ = GEOD.fwd(np.full(500, lon), np.full(500, lat), az, dist_nmi * NMI)
    x, y = frame.to_local(lat=lat2, lon=lon2)
    assert np.max(np.abs(np.hypot(x, y) - dist_nmi)) < MM_IN_NMI
    if abs(lat) < 89:  # at a pole "north" has no direction
        expect_x = dist_nmi * np.sin(np.radians(az))
        expect_y = dist_nmi * np.cos(np.radians(az))
        assert np.max(np.hypot(x - expect_x, y - expect_y)) < MM_IN_NMI


@pytest.mark.parametrize("lat,lon", ORIGINS)
@pytest.mark.parametrize("layout", ["corner", "centred"])
def test_distances_across_a_120_nmi_area_within_0_1_percent(lat, lon, layout):
    frame = LocalFrame(GeoPoint(lat, lon))
    rng = np.random.default_rng(11)
    lo, hi = (0.0, 120.0) if layout == "corner" else (-60.0, 60.0)  # origin at a corner, like the examples
    a = rng.uniform(lo, hi, size=(2000, 2))
    b = rng.uniform(lo, hi, size=(2000, 2))
    planar = np.hypot(*(a - b).T)
    keep = planar > 1.0
    lat_a, lon_a = frame.to_latlon(a[:, 0], a[:, 1])
    lat_b, lon_b = frame.to_latlon(b[:, 0], b[:, 1])
    _, _, geodesic_m = GEOD.inv(lon_a, lat_a, lon_b, lat_b)
    rel = np.abs(planar[keep] - geodesic_m[keep] / NMI) / (geodesic_m[keep] / NMI)
    assert rel.max() < 1e-3


def test_polygon_area_across_the_antimeridian_matches_geod(tmp_path):
    """A sea area given in lat/lon that straddles 180 degrees: its area agrees with Geod's."""
    ring = [(-16.0, 179.0), (-16.0, -179.5), (-17.5, -179.2), (-18.0, 179.4), (-17.0, 178.8)]  # (lat, lon)
    doc = {
        "origin": {"lat": -17.0, "lon": 179.8},
        "area": {"polygon_latlon": [list(p) for p in ring]},
        "vehicle_classes": [{"name": "uuv", "count": 1, "detection_radius_nmi": 5.0}],
        "start": {"latlon": [-17.0, 179.8]},
    }
    scenario = scenario_from_dict(doc, tmp_path / "fiji.toml")
    geod_area_m2, _ = GEOD.polygon_area_perimeter([p[1] for p in ring], [p[0] for p in ring])
    expected_nmi2 = abs(geod_area_m2) / NMI**2
    # Straight edges in the plane vs geodesic edges: a few parts in 10^4 over ~100 nmi.
    assert scenario.area.polygon.area == pytest.approx(expected_nmi2, rel=2e-3)
    assert 5_000 < expected_nmi2 < 20_000  # a small area, not one wrapped round the globe


def test_area_over_the_north_pole():
    frame = LocalFrame(GeoPoint(90.0, 0.0))
    x, y = box(60.0, 5)
    lat, lon = frame.to_latlon(x, y)
    assert np.all(lat > 88.5)  # 85 nmi (the corners) from the pole is 1.4 degrees of latitude
    _, _, d = GEOD.inv(np.zeros_like(lon), np.full_like(lat, 90.0), lon, lat)
    assert np.allclose(d / NMI, np.hypot(x, y), atol=MM_IN_NMI)


def test_vectorised_shapes_and_scalars():
    frame = LocalFrame(GeoPoint(19.5, 114.5))
    x = np.linspace(0, 120, 300).reshape(20, 15)
    lat, lon = frame.to_latlon(x, x.T.reshape(20, 15))
    assert lon.shape == (20, 15) and lat.shape == (20, 15)
    lat0, lon0 = frame.to_latlon(0.0, 0.0)
    assert float(lon0) == pytest.approx(114.5, abs=1e-12) and float(lat0) == pytest.approx(19.5, abs=1e-12)
    pts = np.random.default_rng(0).uniform(0, 120, size=(400, 2))
    lonlat = frame.xy_to_lonlat_array(pts)
    assert lonlat.shape == (400, 2)
    np.testing.assert_allclose(frame.lonlat_to_xy_array(lonlat), pts, atol=MM_IN_NMI)


@pytest.mark.parametrize("lat,lon", [(90.5, 0.0), (-91.0, 0.0), (0.0, 180.5), (0.0, -181.0), (float("nan"), 0.0),
                                     (0.0, float("inf")), ("19.5", 114.5), (None, 0.0), (True, 0.0), (10**400, 0.0)])
def test_bad_origins_are_refused(lat, lon):
    with pytest.raises(ScenarioError, match="origin"):
        GeoPoint(lat, lon)


def test_frame_pickles_and_compares_by_origin():
    frame = LocalFrame(GeoPoint(19.5, 114.5))
    again = pickle.loads(pickle.dumps(frame))
    assert again == frame and again != LocalFrame(GeoPoint(19.5, 114.6))
    np.testing.assert_allclose(again.to_latlon(50.0, 50.0), frame.to_latlon(50.0, 50.0), rtol=0, atol=1e-12)


def test_geographic_order_is_lat_lon_and_cannot_be_swapped_silently():
    """GeoPoint(lat, lon), to_latlon -> (lat, lon), to_local(lat=, lon=): one order, and the old
    positional (lon, lat) call fails naming the right form."""
    frame = LocalFrame(GeoPoint(19.5, 114.5))
    lon2, lat2, _ = GEOD.fwd(114.5, 19.5, 90.0, 10 * NMI)  # 10 nmi due east (x = 10, y = 0)
    x, y = frame.to_local(lat=lat2, lon=lon2)
    assert (float(x), float(y)) == pytest.approx((10.0, 0.0), abs=1e-6)
    lat, lon = frame.to_latlon(10.0, 0.0)
    assert (float(lat), float(lon)) == pytest.approx((lat2, lon2), abs=1e-9)
    with pytest.raises(TypeError, match=r"to_local\(lat=\.\.\., lon=\.\.\.\)"):
        frame.to_local(lon2, lat2)
    with pytest.raises(AttributeError, match="use to_latlon"):
        frame.to_lonlat(10.0, 0.0)

"""One spelling of each thing: coordinate order and vehicle type names.

Geographic positions are (lat, lon) everywhere (GeoPoint, TOML ``latlon``/``polygon_latlon``,
SeaArea.from_latlon, Obstacle.from_latlon, LocalFrame.to_latlon); local points are (x, y).
A swapped pair is refused with a message saying so, never silently moved.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from pyproj import Geod

from missionplan import GeoPoint, Obstacle, ScenarioError, SeaArea, scenario_from_dict
from missionplan.frame import LocalFrame

GEOD = Geod(ellps="WGS84")
ORIGIN = GeoPoint(19.5, 114.5)
# (lat, lon): a quadrilateral about 60 x 55 nmi north-east of the origin, and an islet inside it
AREA_LATLON = [(19.55, 114.55), (20.45, 114.55), (20.45, 115.45), (19.55, 115.45)]
ISLET_LATLON = [(19.9, 114.9), (20.1, 114.9), (20.0, 115.1)]


def toml_scenario(**area):
    doc = {"origin": {"lat": ORIGIN.lat, "lon": ORIGIN.lon},
           "area": area,
           "obstacles": [{"name": "islet", "polygon_latlon": [list(p) for p in ISLET_LATLON]}],
           "vehicle_classes": [{"name": "uuv", "count": 1, "detection_radius_nmi": 5.0}],
           "start": {"latlon": [19.6, 114.6]}}
    return scenario_from_dict(doc, "conventions.toml")


def test_latlon_constructors_give_what_the_toml_gives():
    from_file = toml_scenario(polygon_latlon=[list(p) for p in AREA_LATLON])
    area = SeaArea.from_latlon(ORIGIN, AREA_LATLON)
    islet = Obstacle.from_latlon("islet", LocalFrame(ORIGIN), ISLET_LATLON)
    assert area == from_file.area and islet == from_file.obstacles[0]
    # and in the right place: each (lat, lon) became the vertex at its geodesic distance and azimuth
    coords = shapely.get_coordinates(area.polygon)
    for lat, lon in AREA_LATLON:
        az, _, d = GEOD.inv(ORIGIN.lon, ORIGIN.lat, lon, lat)
        want = np.array([np.sin(np.radians(az)), np.cos(np.radians(az))]) * d / 1852.0
        assert np.min(np.hypot(*(coords - want).T)) < 1e-6


def test_swapped_pairs_are_refused_naming_the_order():
    swapped = [(lon, lat) for lat, lon in AREA_LATLON]  # every "latitude" > 90: a longitude
    with pytest.raises(ScenarioError, match=r"latitude 114.55 is outside \[-90, 90\] \(lat and lon swapped\? "
                                            r"give \[lat, lon\] pairs\)"):
        SeaArea.from_latlon(ORIGIN, swapped)
    with pytest.raises(ScenarioError, match=r"area.polygon_latlon\[0\]\[0\]: latitude 114.55 .* swapped"):
        toml_scenario(polygon_latlon=[list(p) for p in swapped])
    # Near the equator and the prime meridian a swap stays within [-90, 90]: the distance tells.
    near = GeoPoint(10.0, 40.0)
    with pytest.raises(ScenarioError, match="would lie near it with lat and lon swapped"):
        Obstacle.from_latlon("x", near, [(40.0, 10.0), (40.2, 10.0), (40.1, 10.2)])
    Obstacle.from_latlon("x", near, [(10.0, 40.0), (10.0, 40.2), (10.2, 40.1)])  # the right way round


def test_a_local_polygon_given_as_latlon_is_refused():
    """polygon_latlon with local nmi in it (a common slip) is out of range or far away: refused."""
    with pytest.raises(ScenarioError, match=r"polygon_latlon\[1\]\[0\]: latitude 120.0 is outside"):
        toml_scenario(polygon_latlon=[[0.0, 0.0], [120.0, 0.0], [120.0, 120.0]])

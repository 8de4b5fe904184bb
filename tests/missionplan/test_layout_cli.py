"""``missionplan layout``: the GeoJSON read back and checked against the scenario, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from pyproj import Geod

from missionplan import load_scenario
from missionplan.cli import main

ROOT = Path(__file__).resolve().parents[2]
CIRCLE = ROOT / "examples" / "paper" / "circular-r5.toml"
IRREGULAR = ROOT / "examples" / "irregular.toml"


@pytest.fixture(scope="module")
def irregular_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("layout") / "out"
    rc = main(["layout", str(IRREGULAR), "-o", str(out), "--quiet"])
    return rc, out


def test_writes_geojson_and_png(irregular_run, capsys):
    rc, out = irregular_run
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["layout.geojson", "layout.html", "layout.png"]
    assert (out / "layout.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads((out / "layout.geojson").read_text())
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("area") == 1
    assert kinds.count("obstacle") == 3
    assert {f["properties"]["value_class"] for f in doc["features"] if f["properties"]["kind"] == "region"} == {
        "high", "low"}
    assert doc["properties"]["coverage_verified"] is True


def test_detection_points_cover_the_water_in_wgs84(irregular_run):
    """Coverage re-checked on the ellipsoid from the file alone: random water points, geodesic distances."""
    _, out = irregular_run
    doc = json.loads((out / "layout.geojson").read_text())
    feats = doc["features"]
    det = [f for f in feats if f["properties"]["kind"] == "detection"]
    assert len(det) == doc["properties"]["points"] > 100
    lonlat = np.array([f["geometry"]["coordinates"] for f in det])
    classes = np.array([f["properties"]["class"] for f in det])
    radius = np.array([f["properties"]["radius_nmi"] for f in det])
    assert set(radius[classes == "high"]) == {5.0} and set(radius[classes == "low"]) == {7.0}
    geod = Geod(ellps="WGS84")
    rng = np.random.default_rng(5)
    for vc in ("high", "low"):
        region = shapely.geometry.shape(next(f["geometry"] for f in feats if f["properties"].get("value_class") == vc))
        x0, y0, x1, y1 = region.bounds
        probe = rng.uniform((x0, y0), (x1, y1), size=(3000, 2))
        probe = probe[shapely.contains_xy(region, probe[:, 0], probe[:, 1])][:600]
        pts = lonlat[classes == vc]
        r = radius[classes == vc][0]
        for lon, lat in probe:
            _, _, dist = geod.inv(np.full(len(pts), lon), np.full(len(pts), lat), pts[:, 0], pts[:, 1])
            # the local frame distorts distances by far less than 0.5 % over 120 nmi
            assert dist.min() / 1852.0 <= r * 1.005
    # Every detection point lies in open water: inside the area, outside every obstacle.
    area = shapely.geometry.shape(next(f["geometry"] for f in feats if f["properties"]["kind"] == "area"))
    obstacles = [shapely.geometry.shape(f["geometry"]) for f in feats if f["properties"]["kind"] == "obstacle"]
    assert np.all(shapely.contains_xy(area, lonlat[:, 0], lonlat[:, 1]))
    for obs in obstacles:
        assert not np.any(shapely.contains_xy(obs, lonlat[:, 0], lonlat[:, 1]))


def test_prints_points_per_class_and_coverage(tmp_path, capsys):
    rc = main(["layout", str(CIRCLE), "-o", str(tmp_path / "c"), "--method", "paper", "--seed", "4"])
    assert rc == 0
    text = capsys.readouterr().out
    doc = json.loads((tmp_path / "c" / "layout.geojson").read_text())
    n = doc["properties"]["points"]
    assert f"all   {n:>5} points" in text
    assert "coverage 100.00%" in text and "verified complete" in text
    assert doc["properties"]["method"] == "paper" and doc["properties"]["seed"] == 4


def test_bad_spacing_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    rc = main(["layout", str(CIRCLE), "-o", str(out), "--spacing", "1.5", "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "spacing" in err and "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_missing_scenario_exits_2(tmp_path, capsys):
    rc = main(["layout", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "o")])
    assert rc == 2
    assert "file not found" in capsys.readouterr().err


def test_failed_run_keeps_the_previous_output(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["layout", str(CIRCLE), "-o", str(out), "--quiet"]) == 0
    before = (out / "layout.geojson").read_bytes()
    assert main(["layout", str(CIRCLE), "-o", str(out), "--spacing", "0", "--quiet"]) == 2
    assert (out / "layout.geojson").read_bytes() == before


def test_local_points_round_trip(irregular_run):
    _, out = irregular_run
    sc = load_scenario(IRREGULAR)
    doc = json.loads((out / "layout.geojson").read_text())
    det = [f for f in doc["features"] if f["properties"]["kind"] == "detection"]
    lonlat = np.array([f["geometry"]["coordinates"] for f in det])
    xy = sc.frame.lonlat_to_xy_array(lonlat)
    stated = np.array([[f["properties"]["x_nmi"], f["properties"]["y_nmi"]] for f in det])
    assert np.allclose(xy, stated, atol=1e-3)


def test_refuses_to_replace_a_folder_that_is_not_a_layout_output(tmp_path, capsys):
    """-o on a folder of the user's own files would delete them: refused, the files untouched."""
    out = tmp_path / "work"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    assert main(["layout", str(CIRCLE), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "thesis.tex" in err
    assert [p.name for p in out.iterdir()] == ["thesis.tex"] and (out / "thesis.tex").read_text() == "mine"
    # an earlier layout output is replaced as before
    assert main(["layout", str(CIRCLE), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    assert main(["layout", str(CIRCLE), "-o", str(tmp_path / "o"), "--quiet", "--seed", "2"]) == 0

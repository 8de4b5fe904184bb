"""``missionplan validate`` on every example file: exit 0 and a summary whose figures are right.

The figures are recomputed here from the raw TOML with shapely (area, obstacles, open water),
not taken from the loader.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import shapely
from shapely.geometry import Polygon

from missionplan.cli import main

ROOT = Path(__file__).resolve().parents[2]
# Scenario files only: examples/ also holds other TOML (a dispatch fleet file has no [area]).
EXAMPLES = sorted(p for p in (ROOT / "examples").rglob("*.toml") if "area" in tomllib.loads(p.read_text()))


def test_the_examples_are_there():
    names = {p.relative_to(ROOT / "examples").as_posix() for p in EXAMPLES}
    assert {"circular.toml", "rectangular.toml", "irregular.toml", "paper/circular-r5.toml",
            "paper/rectangular-r5.toml", "paper/irregular-r5.toml"} <= names


def _chart_twin(folder: Path, table: dict, what: str) -> Path:
    """The GeoJSON that tools/make_coastlines.py wrote beside a chart (same polygons as its GeoPackage)."""
    path = folder / table["file"]
    if path.suffix == ".geojson":
        return path
    return path.with_name(f"{path.stem}_{what}.geojson")


def _geojson_polygons(path: Path, proj) -> list:
    import json

    out = []
    for f in json.loads(path.read_text())["features"]:
        shell, *holes = ([proj(x, y) for x, y in ring] for ring in f["geometry"]["coordinates"])
        out.append(shapely.Polygon(shell, holes))
    return out


def _expected_chart_water(doc: dict, folder: Path) -> tuple[float, float, int]:
    """(area, open water, land pieces) of a scenario whose area or land comes from chart files: the
    GeoJSON twins parsed with json, projected with PROJ's aeqd here, land clipped to the area."""
    from pyproj import Transformer

    o = doc["origin"]
    t = Transformer.from_crs("EPSG:4326", f"+proj=aeqd +lat_0={o['lat']!r} +lon_0={o['lon']!r} +datum=WGS84 "
                             "+units=kmi +no_defs", always_xy=True)

    def proj(lon, lat):
        return t.transform(lon, lat)

    if "polygon_latlon" in doc["area"]:
        area = shapely.Polygon([proj(lon, lat) for lat, lon in doc["area"]["polygon_latlon"]])
    else:
        area = _geojson_polygons(_chart_twin(folder, doc["area"], "area"), proj)[0]
    land = shapely.union_all([shapely.Polygon(p.exterior) for p in
                              _geojson_polygons(_chart_twin(folder, doc["land"], "land"), proj)])
    inside = [g for g in getattr(land.intersection(area), "geoms", [land.intersection(area)])
              if g.geom_type == "Polygon" and g.area > 1e-6]
    return area.area, area.difference(land).area, len(inside)


def _expected_water(doc: dict, folder: Path | None = None) -> tuple[float, float, int]:
    """(area, open water, obstacle count) straight from the TOML, assuming local polygons or a circle."""
    area = doc["area"]
    if "land" in doc:
        return _expected_chart_water(doc, folder)
    if "circle" in area:
        area_nmi2 = math.pi * area["circle"]["radius"] ** 2
        return area_nmi2, area_nmi2, 0
    poly = Polygon(area["polygon"])
    obstacles = [Polygon(o["polygon"]) for o in doc.get("obstacles", [])]
    water = poly.difference(shapely.union_all(obstacles)) if obstacles else poly
    return poly.area, water.area, len(obstacles)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.relative_to(ROOT / "examples").as_posix() for p in EXAMPLES])
def test_every_example_validates(path, capsys):
    rc = main(["validate", str(path)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert err == ""
    doc = tomllib.loads(path.read_text())
    area, water, n_obstacles = _expected_water(doc, path.parent)

    m = re.search(r"area ([\d.]+) nmi\^2 \((circle|polygon)\), (?:(\d+) obstacle\(s\) covering ([\d.]+) nmi\^2|no obstacles), "
                  r"open water ([\d.]+) nmi\^2", out)
    assert m, out
    # A circle is a 256-gon around it: its area is larger by about pi^2 / (3 n^2).
    rel = 1e-4 if "circle" in doc["area"] or "land" in doc else 1e-9
    assert float(m[1]) == pytest.approx(area, rel=rel, abs=0.06)
    assert float(m[5]) == pytest.approx(water, rel=rel, abs=0.06)
    assert int(m[3] or 0) == n_obstacles
    if n_obstacles:
        assert float(m[4]) == pytest.approx(area - water, abs=0.1)

    classes = doc["vehicle_classes"]
    for c in classes:
        names = c.get("names") or [f"{c['name']}{i + 1}" for i in range(c["count"])]
        line = next(ln for ln in out.splitlines() if ln.strip().startswith(f"class {c['name']}:"))
        assert f"{c['count']} x r={c['detection_radius_nmi']:g} nmi" in line
        assert f"serves {c['serves']}" in line
        assert line.endswith(", ".join(names))

    if [c["serves"] for c in classes] == ["all"]:
        # One class serves all water: no talk of high- or low-value water.
        assert "high-value" not in out and "low-value" not in out
        assert f"class {classes[0]['name']} serves all {float(m[5]):.1f} nmi^2 of open water" in out
    else:
        h = re.search(r"high-value ([\d.]+) nmi\^2 in (\d+) \(class (\w+)\)", out)
        lo = re.search(r"low-value ([\d.]+) nmi\^2 in (\d+) \(class (\w+)\)", out)
        assert h and lo, out
        assert float(h[1]) + float(lo[1]) == pytest.approx(water, rel=rel, abs=0.15)
        nx, ny = doc["subregions"]["nx"], doc["subregions"]["ny"]
        assert int(h[2]) + int(lo[2]) <= nx * ny
        by_class = {c["serves"]: c["name"] for c in classes}
        assert (h[3], lo[3]) == (by_class["high"], by_class["low"])
    start = doc["start"]
    if "position" in start:
        x, y = start["position"]
        assert f"start: all at ({x:g}, {y:g}) nmi" in out


def test_validate_as_a_process():
    path = ROOT / "examples" / "irregular.toml"
    proc = subprocess.run([sys.executable, "-m", "missionplan", "validate", str(path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("scenario irregular: origin 19.500000, 114.500000")
    assert proc.stderr == ""


def test_validate_missing_file(tmp_path, capsys):
    rc = main(["validate", str(tmp_path / "nope.toml")])
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "nope.toml" in err and "not found" in err

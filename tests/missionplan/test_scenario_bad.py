"""Every mistake a user can make in a scenario file: one line on stderr, exit status 2.

Each case writes a real bad file into tmp_path (an edit of data/irregular.toml or
data/circular.toml, frozen copies of the examples) and runs ``missionplan validate`` on it.  The line must name the file
and the key, hold no traceback, and nothing may be written.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from missionplan.cli import main

DATA = Path(__file__).resolve().parent / "data"
IRREGULAR = (DATA / "irregular.toml").read_text()
CIRCULAR = (DATA / "circular.toml").read_text()


def edit(text: str, old: str, new: str, count: int = 1) -> str:
    """Replaces ``old`` (which must be there, so that the case tests what it says)."""
    assert old in text, old
    return text.replace(old, new, count)


def irregular(old: str, new: str, count: int = 1) -> str:
    return edit(IRREGULAR, old, new, count)


def circular(old: str, new: str) -> str:
    return edit(CIRCULAR, old, new)


FIRST_CLASS = 'name = "fine"'
START = "position = [1.0, 1.0]"
VALUE_MAP = IRREGULAR[IRREGULAR.index("[value_map]"):IRREGULAR.index("[subregions]")]

# (case id, scenario text, key the message must name, words the message must hold)
CASES = [
    # unknown keys (typos)
    ("typo-top", irregular("seed = 1", "sead = 1"), "sead", "unknown key"),
    ("typo-class", irregular("speed_kn = 4.0", "sped_kn = 4.0"), "vehicle_classes.fine.sped_kn",
     "unknown key (did you mean speed_kn? allowed: altitude_m, count, depth_m, detection_radius_nmi, dwell_s, "
     "endurance_nmi, firmware, max_fence_vertices, max_mission_items, name, names, serves, speed_kn, stands_in_for, "
     "vehicle_type)"),
    ("typo-origin", irregular("lon = 114.5", "lon = 114.5\nlong = 114.5"), "origin.long", "unknown key"),
    ("typo-planner", irregular("population = 120", "populaton = 120"), "planner.populaton",
     "unknown key (did you mean population? allowed: coverage_grid_nmi, crossover_probability, decomposition, "),
    ("typo-gibberish", irregular("seed = 1", "seed = 1\nzzz = 1"), "zzz", "unknown key (allowed: area, bathymetry, "
     "land, name, obstacles, origin, planner, seed, start, subregions, value_map, vehicle_classes)"),
    # a misspelled required key is missing, and the message names the near miss
    ("typo-required", irregular("detection_radius_nmi = 5.0", "detection_radius_nm = 5.0"), "vehicle_classes.fine",
     "missing key detection_radius_nmi (found detection_radius_nm: a typo?)"),
    ("typo-required-top", irregular("[origin]", "[orgin]"), "", "missing key origin (found orgin: a typo?)"),
    ("typo-required-lat", irregular("lat = 19.5", "latt = 19.5"), "origin", "missing key lat (found latt: a typo?)"),
    ("typo-area-shape", irregular("polygon = [[0.0, 0.0], [0.0, 120.0]", "polygn = [[0.0, 0.0], [0.0, 120.0]"),
     "area", "give exactly one of polygon, polygon_latlon or circle (found polygn: a typo?)"),
    ("typo-start-vehicle",
     irregular(START, "vehicles = { uuv1 = [1.0, 1.0], uuv2 = [1.0, 2.0], uvv3 = [1.0, 2.0], uuv4 = [2.0, 1.0] }"),
     "start.vehicles", "no start is given for vehicle 'uuv3' (found uvv3: a typo?)"),
    ("typo-start", irregular("return = false", "retrun = false"), "start.retrun", "unknown key"),
    ("typo-hotspot", irregular("sigma = 15.0", "sigma = 15.0\nsigam = 1.0"),
     "value_map.generator.hotspots[0].sigam", "unknown key"),
    ("typo-newline-key", irregular("seed = 1", 'seed = 1\n"se\\ned" = 2'), r"se\ned", "unknown key"),  # one line
    # missing keys
    ("missing-lat", irregular("lat = 19.5\n", ""), "origin", "missing key lat"),
    ("missing-origin", irregular("[origin]\nlat = 19.5\nlon = 114.5\n", ""), "", "missing key origin"),
    ("missing-radius", irregular("detection_radius_nmi = 5.0\n", ""), "vehicle_classes.fine",
     "missing key detection_radius_nmi"),
    ("missing-classes", IRREGULAR[: IRREGULAR.index("# Two vehicles")] + IRREGULAR[IRREGULAR.index("[start]"):],
     "", "missing key vehicle_classes"),
    ("missing-area-shape", irregular("polygon = [[0.0, 0.0], [0.0, 120.0]", "polygn = [[0.0, 0.0], [0.0, 120.0]"),
     "area", "exactly one of"),
    ("missing-cell-size", irregular(VALUE_MAP, "[value_map]\nuniform = 0.5\n\n"), "value_map", "missing key cell_size"),
    ("missing-sigma", irregular("sigma = 15.0\n", ""), "value_map.generator.hotspots[0]", "missing key sigma"),
    # wrong types
    ("type-count", irregular("count = 2", 'count = "two"'), "vehicle_classes.fine.count", "integer"),
    ("type-count-float", irregular("count = 2", "count = 2.5"), "vehicle_classes.fine.count", "integer"),
    ("type-lat", irregular("lat = 19.5", 'lat = "19.5"'), "origin.lat", "number"),
    ("type-bool", irregular("speed_kn = 4.0", "speed_kn = true"), "vehicle_classes.fine.speed_kn", "boolean"),
    ("type-polygon", irregular("polygon = [[0.0, 0.0], [0.0, 120.0], [120.0, 120.0], [120.0, 0.0]]", "polygon = 5"),
     "area.polygon", "array"),
    ("type-vertex", irregular("[[0.0, 0.0], [0.0, 120.0]", "[[0.0, 0.0, 1.0], [0.0, 120.0]"),
     "area.polygon[0]", "pair"),
    ("type-origin", irregular("[origin]\nlat = 19.5\nlon = 114.5\n", "origin = [19.5, 114.5]\n"), "origin", "table"),
    ("type-classes", edit(IRREGULAR[: IRREGULAR.index("# Two vehicles")] + IRREGULAR[IRREGULAR.index("[start]"):],
                          "seed = 1\n", 'seed = 1\nvehicle_classes = "fine"\n'),
     "vehicle_classes", "array"),
    ("type-names", irregular('names = ["uuv1", "uuv2"]', 'names = ["uuv1", 2]'), "vehicle_classes.fine.names[1]",
     "string"),
    ("type-return", irregular("return = false", 'return = "no"'), "start.return", "true or false"),
    ("type-date", irregular("seed = 1", "seed = 1979-05-27"), "seed", "integer"),
    # NaN and infinity (TOML has the literals)
    ("nan-speed", irregular("speed_kn = 4.0", "speed_kn = nan"), "vehicle_classes.fine.speed_kn", "finite"),
    ("inf-radius", irregular("detection_radius_nmi = 5.0", "detection_radius_nmi = inf"),
     "vehicle_classes.fine.detection_radius_nmi", "finite"),
    ("nan-vertex", irregular("[[0.0, 0.0], [0.0, 120.0]", "[[0.0, nan], [0.0, 120.0]"), "area.polygon[0][1]",
     "finite"),
    ("neg-inf-sigma", irregular("sigma = 15.0", "sigma = -inf"), "value_map.generator.hotspots[0].sigma", "finite"),
    ("nan-lat", irregular("lat = 19.5", "lat = nan"), "origin.lat", "finite"),
    ("inf-endurance", irregular("endurance_nmi = 1500.0", "endurance_nmi = +inf"),
     "vehicle_classes.fine.endurance_nmi", "finite"),
    ("huge-int", irregular("detection_radius_nmi = 5.0", "detection_radius_nmi = " + "9" * 400),
     "vehicle_classes.fine.detection_radius_nmi", "too large"),
    # polygons: self-intersecting, degenerate, too few vertices, far away
    ("bowtie-area", irregular("[[0.0, 0.0], [0.0, 120.0], [120.0, 120.0], [120.0, 0.0]]",
                              "[[0.0, 0.0], [120.0, 120.0], [0.0, 120.0], [120.0, 0.0]]"),
     "area.polygon", "Self-intersection"),
    ("bowtie-obstacle", irregular("[[40, 25], [20, 60], [60, 60]]", "[[40, 25], [60, 60], [20, 60], [60, 25]]"),
     "obstacles[0].polygon", "Self-intersection"),
    ("collinear-area", irregular("[[0.0, 0.0], [0.0, 120.0], [120.0, 120.0], [120.0, 0.0]]",
                                 "[[0.0, 0.0], [60.0, 60.0], [120.0, 120.0]]"),
     "area.polygon", "polygon"),
    ("two-vertices", irregular("[[40, 25], [20, 60], [60, 60]]", "[[40, 25], [20, 60]]"), "obstacles[0].polygon",
     "at least 3"),
    ("closed-two-vertices", irregular("[[40, 25], [20, 60], [60, 60]]", "[[40, 25], [20, 60], [40, 25]]"),
     "obstacles[0].polygon", "at least 3"),
    ("far-area", irregular("[[0.0, 0.0], [0.0, 120.0], [120.0, 120.0], [120.0, 0.0]]",
                           "[[1000.0, 0.0], [1000.0, 120.0], [1120.0, 120.0], [1120.0, 0.0]]"),
     "area.polygon", "from the origin"),
    ("far-latlon", irregular("polygon = [[0.0, 0.0], [0.0, 120.0], [120.0, 120.0], [120.0, 0.0]]",
                             "polygon_latlon = [[-19.5, -65.5], [-18.0, -65.5], [-18.0, -64.0]]"),
     "area.polygon_latlon", "from the origin"),
    # obstacles outside the area, or covering all of it
    ("obstacle-outside", irregular("[[40, 25], [20, 60], [60, 60]]", "[[140, 25], [120.5, 60], [160, 60]]"),
     "obstacles[0]", "outside the sea area"),
    ("obstacle-covers-all", irregular("[[40, 25], [20, 60], [60, 60]]", "[[-1, -1], [-1, 121], [121, 121], [121, -1]]"),
     "obstacles", "no open water"),
    ("obstacle-circle", irregular('name = "island_west"\npolygon = [[40, 25], [20, 60], [60, 60]]',
                                  'name = "island_west"\ncircle = { center = [40.0, 40.0], radius = 5.0 }'),
     "obstacles[0].circle", "polygons"),
    # radius <= 0, count < 1
    ("zero-circle", circular("radius = 30.0", "radius = 0.0"), "area.circle.radius", "> 0"),
    ("tiny-circle", circular("radius = 30.0", "radius = 1e-200"), "area", "degenerate"),
    ("negative-circle", circular("radius = 30.0", "radius = -30"), "area.circle.radius", "> 0"),
    ("zero-detection", irregular("detection_radius_nmi = 5.0", "detection_radius_nmi = 0"),
     "vehicle_classes.fine.detection_radius_nmi", "> 0"),
    ("zero-sigma", irregular("sigma = 15.0", "sigma = 0.0"), "value_map.generator.hotspots[0].sigma", "> 0"),
    ("zero-count", irregular("count = 2", "count = 0"), "vehicle_classes.fine.count", "count"),
    ("negative-count", irregular("count = 2", "count = -3"), "vehicle_classes.fine.count", "count"),
    ("huge-count", irregular("count = 2", "count = 100000000000"), "vehicle_classes.fine.count", "count"),
    ("zero-speed", irregular("speed_kn = 4.0", "speed_kn = 0"), "vehicle_classes.fine.speed_kn", "> 0"),
    ("negative-endurance", irregular("endurance_nmi = 1500.0", "endurance_nmi = -1"),
     "vehicle_classes.fine.endurance_nmi", "> 0"),
    ("negative-dwell", irregular("dwell_s = 120.0", "dwell_s = -1"), "vehicle_classes.fine.dwell_s", "[0,"),
    ("negative-depth", irregular("depth_m = 30.0", "depth_m = -30.0"), "vehicle_classes.fine.depth_m", "[0,"),
    ("zero-cell", irregular("cell_size = 1.0", "cell_size = 0"), "value_map.cell_size", "> 0"),
    ("zero-nx", irregular("nx = 4", "nx = 0"), "subregions.nx", "[1, 1000]"),
    ("names-count", irregular('names = ["uuv1", "uuv2"]', 'names = ["uuv1"]'), "vehicle_classes.fine.names", "count"),
    # latitude / longitude out of range
    ("lat-91", irregular("lat = 19.5", "lat = 91.0"), "origin.lat", "[-90, 90]"),
    ("lat-minus-90.5", irregular("lat = 19.5", "lat = -90.5"), "origin.lat", "[-90, 90]"),
    ("lon-181", irregular("lon = 114.5", "lon = 181"), "origin.lon", "[-180, 180]"),
    ("latlon-vertex", irregular("polygon = [[0.0, 0.0], [0.0, 120.0], [120.0, 120.0], [120.0, 0.0]]",
                                "polygon_latlon = [[19.5, 114.5], [95.0, 114.5], [20.5, 115.5]]"),
     "area.polygon_latlon[1][0]", "[-90, 90]"),
    ("latlon-start", irregular(START, "latlon = [19.5, 200.0]"), "start.latlon[1]", "[-180, 180]"),
    # value map: wrong shape, values outside [0, 1]
    ("values-too-small", irregular(VALUE_MAP, "[value_map]\ncell_size = 1.0\nvalues = [[0.5, 0.5], [0.5, 0.5]]\n\n"),
     "value_map", "spans"),
    ("values-ragged", irregular(VALUE_MAP, "[value_map]\ncell_size = 60.0\nvalues = [[0.5, 0.5], [0.5]]\n\n"),
     "value_map.values[1]", "row 0 has 2"),
    ("values-above-1", irregular(VALUE_MAP, "[value_map]\ncell_size = 60.0\nvalues = [[0.5, 0.5], [0.5, 1.5]]\n\n"),
     "value_map.values", "[0, 1]"),
    ("values-negative", irregular(VALUE_MAP, "[value_map]\ncell_size = 60.0\nvalues = [[0.5, -0.1], [0.5, 1]]\n\n"),
     "value_map.values", "[0, 1]"),
    ("values-nan", irregular(VALUE_MAP, "[value_map]\ncell_size = 60.0\nvalues = [[0.5, nan], [0.5, 1]]\n\n"),
     "value_map.values[0][1]", "finite"),
    ("values-empty", irregular(VALUE_MAP, "[value_map]\ncell_size = 60.0\nvalues = [[]]\n\n"),
     "value_map.values", "non-empty"),
    ("uniform-above-1", irregular(VALUE_MAP, "[value_map]\ncell_size = 1.0\nuniform = 2.0\n\n"),
     "value_map.uniform", "[0, 1]"),
    ("grid-too-fine", irregular("cell_size = 1.0", "cell_size = 0.001"), "value_map.cell_size", "cells"),
    ("origin-beyond-area", irregular("cell_size = 1.0", "cell_size = 1.0\norigin = [10.0, 0.0]"), "value_map",
     "spans"),
    ("two-value-sources", irregular("cell_size = 1.0", "cell_size = 1.0\nuniform = 0.5"), "value_map",
     "exactly one of"),
    ("negative-noise", irregular("background = 0.1", "background = 0.1\nnoise = -0.5"),
     "value_map.generator.noise", ">= 0"),
    ("negative-generator-seed", irregular("background = 0.1", "background = 0.1\nseed = -4"),
     "value_map.generator.seed", ">= 0"),
    ("unknown-generator", irregular('kind = "gaussian"', 'kind = "perlin"'), "value_map.generator.kind", "perlin"),
    # starts inside an obstacle or outside the area
    ("start-in-obstacle", irregular(START, "position = [40.0, 50.0]"), "start.position", "island_west"),
    ("start-outside", irregular(START, "position = [-5.0, 0.0]"), "start.position", "outside the sea area"),
    ("start-latlon-outside", irregular(START, "latlon = [19.0, 114.5]"), "start.latlon", "outside the sea area"),
    ("start-vehicle-in-obstacle",
     irregular(START, "vehicles = { uuv1 = [1.0, 1.0], uuv2 = [40.0, 50.0], uuv3 = [1.0, 2.0], uuv4 = [2.0, 1.0] }"),
     "start.vehicles.uuv2", "island_west"),
    ("start-vehicle-unknown",
     irregular(START, "vehicles = { uuv1 = [1.0, 1.0], uuv2 = [1.0, 2.0], uuv3 = [1.0, 2.0], uuv4 = [2.0, 1.0],"
                      " uuv9 = [3.0, 3.0] }"),
     "start.vehicles.uuv9", "no vehicle"),
    ("start-vehicle-missing", irregular(START, "vehicles = { uuv1 = [1.0, 1.0], uuv2 = [1.0, 2.0] }"),
     "start.vehicles", "uuv3"),
    ("start-two-kinds", irregular(START, START + "\nlatlon = [19.5, 114.5]"), "start", "exactly one of"),
    ("end-action", irregular('end_action = "hold"', 'end_action = "sink"'), "start.end_action", "sink"),
    # missing value-map file
    ("missing-npy", irregular(VALUE_MAP, '[value_map]\ncell_size = 1.0\nfile = "nope.npy"\n\n'), "value_map.file",
     "does not exist"),
    ("nul-in-file-name", irregular(VALUE_MAP, '[value_map]\ncell_size = 1.0\nfile = "v\\u0000.npy"\n\n'),
     "value_map.file", r"v\x00.npy' does not exist"),  # shown escaped: no raw NUL on the terminal
    ("wrong-suffix", irregular(VALUE_MAP, '[value_map]\ncell_size = 1.0\nfile = "values.json"\n\n'),
     "value_map.file", ".npy or .csv"),
    # TOML syntax errors (the key is the line)
    ("syntax-no-value", irregular("seed = 1", "seed = "), "line 5", "TOML syntax error"),
    ("syntax-unclosed", irregular('name = "irregular"', 'name = "irregular'), "line 4", "TOML syntax error"),
    ("syntax-duplicate", irregular("seed = 1", "seed = 1\nseed = 2"), "line 6", "TOML syntax error"),
    ("syntax-table-twice", irregular("[subregions]", "[origin]\n[subregions]"), "line 51", "declare"),
    # names that could not safely be file names
    ("name-slash", irregular('names = ["uuv1", "uuv2"]', 'names = ["uuv1", "../uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-space", irregular('names = ["uuv1", "uuv2"]', 'names = ["uuv 1", "uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-newline", irregular('names = ["uuv1", "uuv2"]', 'names = ["uuv1\\n", "uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-dash-first", irregular('names = ["uuv1", "uuv2"]', 'names = ["-rf", "uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-empty", irregular('names = ["uuv1", "uuv2"]', 'names = ["", "uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-unicode", irregular('names = ["uuv1", "uuv2"]', 'names = ["uüv1", "uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-too-long", irregular('names = ["uuv1", "uuv2"]', f'names = ["{"u" * 65}", "uuv2"]'),
     "vehicle_classes.fine.names", "safe name"),
    ("name-reserved", irregular('names = ["uuv1", "uuv2"]', 'names = ["CON", "uuv2"]'),
     "vehicle_classes.fine.names", "reserved"),
    ("class-name", irregular(FIRST_CLASS, 'name = "fine/x"'), "vehicle_classes[0].name", "safe name"),
    ("scenario-name", irregular('name = "irregular"', 'name = "../../etc/passwd"'), "name", "safe name"),
    ("obstacle-name", irregular('name = "island_west"', 'name = "island west"'), "obstacles[0].name", "safe name"),
    ("name-case-clash", irregular('names = ["uuv3", "uuv4"]', 'names = ["UUV1", "uuv4"]'),
     "vehicle_classes.wide", "ignore case"),
    ("name-duplicate", irregular('names = ["uuv3", "uuv4"]', 'names = ["uuv1", "uuv4"]'),
     "vehicle_classes.wide", "two vehicles"),
    ("class-duplicate", irregular('name = "wide"', 'name = "fine"'), "vehicle_classes", "share a name"),
    # fleet and planner choices
    ("firmware", irregular('firmware = "ardupilot"', 'firmware = "inav"'), "vehicle_classes.fine.firmware", "inav"),
    ("vehicle-type", irregular('vehicle_type = "submarine"', 'vehicle_type = "blimp"'),
     "vehicle_classes.fine.vehicle_type", "blimp"),
    ("serves", irregular('serves = "high"', 'serves = "medium"'), "vehicle_classes.fine.serves", "medium"),
    ("serves-unserved", irregular('serves = "low"', 'serves = "high"'), "vehicle_classes", "low-value"),
    ("depth-and-altitude", irregular("depth_m = 30.0", "depth_m = 30.0\naltitude_m = 5.0"), "vehicle_classes.fine",
     "not both"),
    ("elite", irregular("elite = 15", "elite = 120"), "planner.elite", "population"),
    ("population-huge", irregular("population = 120", "population = 1200000000"), "planner.population",
     "[1, 100000]"),
    ("crossover", irregular("penalty_alpha = 5.0", "penalty_alpha = 5.0\ncrossover_probability = 1.5"),
     "planner.crossover_probability", "[0, 1]"),
    ("layout", irregular("penalty_alpha = 5.0", 'penalty_alpha = 5.0\nlayout = "hexagonal"'), "planner.layout",
     "hexagonal"),
    ("negative-seed", irregular("seed = 1", "seed = -1"), "seed", ">= 0"),
]


def run_validate(path: Path, capsys) -> tuple[int, str, str]:
    rc = main(["validate", str(path)])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def assert_one_clean_line(rc: int, out: str, err: str, path: Path, key: str, words: str) -> None:
    assert rc == 2, (rc, err)
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert str(path) in err, err
    if key:
        assert f": {key}: " in err, err
    else:  # a key of the top level: the file, then the problem
        assert err.startswith(f"missionplan: error: {path}: {words}"), err
    assert words in err, err


@pytest.mark.parametrize("text,key,words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_scenario(text, key, words, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    before = sorted(tmp_path.rglob("*"))
    rc, out, err = run_validate(path, capsys)
    assert_one_clean_line(rc, out, err, path, key, words)
    assert sorted(tmp_path.rglob("*")) == before  # nothing written


def test_case_ids_are_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))


def _value_file_scenario(tmp_path: Path, name: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(irregular(VALUE_MAP, f'[value_map]\ncell_size = 30.0\nfile = "{name}"\n\n'), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    "name,make,words",
    [
        ("wrong-shape.npy", lambda p: np.save(p, np.full((2, 2), 0.5)), "spans"),
        ("three-d.npy", lambda p: np.save(p, np.full((4, 4, 2), 0.5)), "2-D"),
        ("above-one.npy", lambda p: np.save(p, np.full((4, 4), 1.25)), "[0, 1]"),
        ("nan.npy", lambda p: np.save(p, np.array([[0.5, np.nan]] * 4 + [[0.5, 0.5]] * 0).repeat(2, axis=1)),
         "NaN"),
        ("strings.npy", lambda p: np.save(p, np.full((4, 4), "x")), "real numbers"),
        ("pickled.npy", lambda p: np.save(p, np.array([[{}]], dtype=object), allow_pickle=True), "cannot read"),
        ("not-npy.npy", lambda p: p.write_text("hello"), "cannot read"),
        ("negative.csv", lambda p: p.write_text("\n".join(["0.5,0.5,0.5,-0.5"] * 4)), "[0, 1]"),
        ("text.csv", lambda p: p.write_text("0.5,abc\n0.5,0.5\n"), "cannot read"),
        ("ragged.csv", lambda p: p.write_text("0.5,0.5\n0.5\n"), "cannot read"),
        ("empty.csv", lambda p: p.write_text(""), "empty"),
        ("folder.npy", lambda p: p.mkdir(), "does not exist"),
    ],
)
def test_bad_value_map_file(name, make, words, tmp_path, capsys):
    make(tmp_path / name)
    path = _value_file_scenario(tmp_path, name)
    before = sorted(tmp_path.rglob("*"))
    rc, out, err = run_validate(path, capsys)
    assert_one_clean_line(rc, out, err, path, "value_map.file" if "spans" not in words else "value_map", words)
    assert sorted(tmp_path.rglob("*")) == before


def test_good_value_map_files_load(tmp_path, capsys):
    """The same grid from .npy, .csv and inline values gives the same map (so the bad cases are not vacuous)."""
    grid = np.random.default_rng(7).uniform(0, 1, size=(4, 4)).round(3)
    np.save(tmp_path / "v.npy", grid)
    (tmp_path / "v.csv").write_text("\n".join(",".join(f"{v:.3f}" for v in row) for row in grid))
    from missionplan.scenario import load_scenario

    maps = [load_scenario(_value_file_scenario(tmp_path, n)).value_map for n in ("v.npy", "v.csv")]
    inline = tmp_path / "inline.toml"
    rows = ", ".join("[" + ", ".join(f"{v:.3f}" for v in row) + "]" for row in grid)
    inline.write_text(irregular(VALUE_MAP, f"[value_map]\ncell_size = 30.0\nvalues = [{rows}]\n\n"))
    maps.append(load_scenario(inline).value_map)
    for vm in maps:
        np.testing.assert_array_equal(vm.values, grid)
        assert vm.cell_size == 30.0 and (vm.x0, vm.y0) == (0.0, 0.0)


@pytest.mark.parametrize("kind", ["missing", "directory", "not-utf8", "nested"])
def test_bad_scenario_file_itself(kind, tmp_path, capsys):
    path = tmp_path / "scenario.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "not-utf8":
        path.write_bytes(b'name = "caf\xe9"\n')
    elif kind == "nested":
        path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    rc, out, err = run_validate(path, capsys)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(path) in err


@pytest.mark.parametrize("case", ["nan-vertex", "syntax-no-value"])
def test_bad_scenario_subprocess(case, tmp_path):
    """The real command: exit status 2, one line, no traceback."""
    _, text, key, words = next(c for c in CASES if c[0] == case)
    path = tmp_path / f"{case}.toml"
    path.write_text(text, encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "missionplan", "validate", str(path)], capture_output=True,
                          text=True, timeout=60)
    assert_one_clean_line(proc.returncode, proc.stdout, proc.stderr, path, key, words)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]

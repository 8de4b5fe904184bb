"""Fuzzing the scenario loader: no input may give anything but a Scenario or a ScenarioError.

Three sources of input: random TOML documents built from the loader's own key names, random
edits of the parsed example files (delete, replace, add a key, point the value map at a random
.npy/.csv file), and random edits of the example files' text.  Every ScenarioError must be one
line that names the file; every Scenario must summarise (that is what ``validate`` prints).

``MISSIONPLAN_FUZZ_EXAMPLES=5000 pytest tests/missionplan/test_scenario_fuzz.py`` runs a longer campaign.
"""

from __future__ import annotations

import copy
import datetime as dt
import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from missionplan.errors import ScenarioError
from missionplan.scenario import Scenario, load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml")) + sorted((ROOT / "examples" / "paper").glob("*.toml"))
EXAMPLE_DATA = {p.name: tomllib.loads(p.read_text()) for p in EXAMPLES}
EXAMPLE_TEXT = {p.name: p.read_text() for p in EXAMPLES}

N = int(os.environ.get("MISSIONPLAN_FUZZ_EXAMPLES", "0")) or None
FUZZ = settings(
    max_examples=N or 60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much],
)

# Every key the loader knows, so random documents get past the first checks now and then.
KEYS = [
    "name", "seed", "origin", "lat", "lon", "area", "polygon", "polygon_latlon", "circle", "center", "radius",
    "obstacles", "value_map", "cell_size", "values", "file", "generator", "uniform", "kind", "gaussian",
    "background", "noise", "hotspots", "sigma", "weight", "subregions", "nx", "ny", "vehicle_classes", "count",
    "names", "detection_radius_nmi", "speed_kn", "depth_m", "altitude_m", "endurance_nmi", "dwell_s", "firmware",
    "vehicle_type", "serves", "start", "position", "latlon", "vehicles", "return", "end_action", "planner",
    "layout", "routing", "decomposition", "objective", "population", "generations", "elite", "penalty_alpha",
    "crossover_probability", "mutation_probability", "time_limit_s", "min_coverage", "layout_spacing",
    "safety_margin_nmi", "coverage_grid_nmi", "local_search", "uuv1", "uuv2", "uuv3", "uuv4",
]
WORDS = ["high", "low", "all", "ardupilot", "px4", "submarine", "surface_boat", "hold", "return", "surface",
         "gaussian", "default", "paper", "kmeans", "uuv1", "a b", "../x", "CON", "x\n", "-rf", "", "é"]

# ------------------------------------------------------------------ a small TOML writer (inline form)


def toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (dt.datetime, dt.date, dt.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_string(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dump_toml(doc: dict) -> str:
    return "".join(f"{toml_string(k)} = {toml_value(v)}\n" for k, v in doc.items())


# ------------------------------------------------------------------ strategies

numbers = st.one_of(
    st.integers(-(10**20), 10**20),
    st.integers(-5, 300),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.sampled_from([0, 0.0, -0.0, 1, -1, 1e-300, 5e-324, 1e308, 10**400, 0.5, 90.0, 180.0, 600.0, 601.0]),
)
scalars = st.one_of(
    numbers,
    st.booleans(),
    st.sampled_from(WORDS),
    st.text(st.characters(exclude_categories=("Cs",)), max_size=8),
    st.dates(),
    st.times(),
)
keys = st.one_of(st.sampled_from(KEYS), st.text(st.characters(exclude_categories=("Cs",)), max_size=6))
toml_values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(keys, inner, max_size=5)),
    max_leaves=25,
)
pairs = st.lists(st.floats(-700, 700), min_size=2, max_size=2)
polygons = st.lists(pairs, min_size=0, max_size=7)


def fail_unless_clean(exc: ScenarioError, path: Path) -> None:
    message = str(exc)
    assert "\n" not in message, message
    assert str(path) in message, message


def check_accepted(scenario: Scenario) -> None:
    """What the loader promises of every scenario it accepts, and the stages after it rely on."""
    assert isinstance(scenario, Scenario)
    water = scenario.water
    assert water.is_valid and water.area > 0
    # everything within 600 nmi of the origin
    for poly in (scenario.area.polygon, *(o.polygon for o in scenario.obstacles)):
        xy = np.asarray(poly.exterior.coords)
        assert np.isfinite(xy).all() and np.hypot(xy[:, 0], xy[:, 1]).max() <= 600.0 * (1 + 1e-9) + 1e-6
    values = scenario.value_map.values
    assert values.size and np.isfinite(values).all() and values.min() >= 0.0 and values.max() <= 1.0
    classes = scenario.vehicle_classes
    assert {c.serves for c in classes} == {"high", "low"} or [c.serves for c in classes] == ["all"]
    names = [v.name for v in scenario.vehicles]
    assert len(names) == len(set(names)) == sum(c.count for c in classes)
    for v in scenario.vehicles:
        start = shapely.Point(v.start)
        assert scenario.area.polygon.covers(start) and not any(o.polygon.contains(start) for o in scenario.obstacles)
    # ``validate`` prints the summary: it names the scenario and every vehicle
    text = scenario.summary()
    assert text.startswith(f"scenario {scenario.name}: origin ") and all(n in text for n in names)


def check_file(path: Path) -> None:
    """The property: an accepted Scenario (check_accepted), or a one-line ScenarioError naming the file."""
    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        fail_unless_clean(exc, path)
        return
    check_accepted(scenario)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


# ------------------------------------------------------------------ random documents


@FUZZ
@given(doc=st.dictionaries(keys, toml_values, max_size=8))
def test_random_documents(doc, fuzz_dir):
    path = fuzz_dir / "random.toml"
    path.write_text(dump_toml(doc), encoding="utf-8")
    assert tomllib.loads(path.read_text(encoding="utf-8")) == doc or any(
        isinstance(v, float) and math.isnan(v) for v in _leaves(doc)
    )
    check_file(path)


def _leaves(v):
    if isinstance(v, dict):
        for x in v.values():
            yield from _leaves(x)
    elif isinstance(v, list):
        for x in v:
            yield from _leaves(x)
    else:
        yield v


# ------------------------------------------------------------------ mutations of the examples


def _paths(v, prefix=()):
    """Every path into a nested document (dict keys and list indices)."""
    yield prefix
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _paths(x, prefix + (k,))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _paths(x, prefix + (i,))


def _apply(doc, path, op, value):
    if not path:
        return
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if op == "delete":
        del parent[last]
    elif op == "replace":
        parent[last] = value
    elif op == "add" and isinstance(parent[last], dict):
        parent[last][value[0]] = value[1]
    elif op == "add" and isinstance(parent[last], list):
        parent[last].append(value[1])
    elif op == "duplicate" and isinstance(parent, list):
        parent.append(copy.deepcopy(parent[last]))


mutation = st.tuples(
    st.integers(0, 10**6),
    st.sampled_from(["delete", "replace", "replace", "add", "duplicate"]),
    st.one_of(
        st.tuples(keys, toml_values),
        toml_values,
        polygons,
        st.sampled_from([[0.0, 0.0], [60.0, 60.0], [[0, 0], [1, 1], [0, 1], [1, 0]], [[0, 0], [0, 0], [0, 0]]]),
    ),
)


def _mutate(doc: dict, mutations) -> dict:
    doc = copy.deepcopy(doc)
    for index, op, value in mutations:
        paths = list(_paths(doc))[1:]
        if not paths:
            break
        path = paths[index % len(paths)]
        if op == "add" and not isinstance(value, tuple):
            value = ("extra", value)
        if op != "add" and isinstance(value, tuple):
            value = value[1]
        _apply(doc, path, op, copy.deepcopy(value))  # a copy: hypothesis may hand the same object twice
    return doc


@FUZZ
@given(example=st.sampled_from(sorted(EXAMPLE_DATA)), mutations=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_examples(example, mutations, fuzz_dir):
    doc = _mutate(EXAMPLE_DATA[example], mutations)
    path = fuzz_dir / example
    path.write_text(dump_toml(doc), encoding="utf-8")
    check_file(path)
    # The same document from Python behaves the same way: the same scenario, or the same error.
    outcomes = []
    for build in (lambda: load_scenario(path), lambda: scenario_from_dict(doc, path)):
        try:
            outcomes.append(build())
        except ScenarioError as exc:
            outcomes.append(exc)
    from_file, from_dict = outcomes
    if isinstance(from_file, ScenarioError):
        assert isinstance(from_dict, ScenarioError) and str(from_dict) == str(from_file)
    else:
        assert from_dict == from_file


value_files = st.one_of(
    st.tuples(st.just(".npy"), st.sampled_from(["f8", "f4", "i4", "u1", "?", "c16", "U3", "O"]),
              st.lists(st.integers(0, 130), min_size=0, max_size=3), st.floats(allow_nan=True)),
    st.tuples(st.just(".csv"), st.text(st.sampled_from("0123456789.,-e\n nan"), max_size=60), st.none(), st.none()),
    st.tuples(st.sampled_from([".txt", ""]), st.just("0.5"), st.none(), st.none()),
)


@FUZZ
@given(example=st.sampled_from(sorted(EXAMPLE_DATA)), spec=value_files,
       cell=st.sampled_from([1.0, 0.5, 2.0, 1e-3, -1.0]),
       origin=st.one_of(st.none(), pairs))
def test_value_map_files(example, spec, cell, origin, fuzz_dir):
    suffix, content, shape, fill = spec
    name = f"values{suffix}"
    target = fuzz_dir / name
    if suffix == ".npy":
        if content == "O":
            arr = np.empty(tuple(shape), dtype=object)
        elif content == "U3":
            arr = np.full(tuple(shape), "abc")
        else:
            with np.errstate(invalid="ignore", over="ignore"):
                arr = np.full(tuple(shape), fill).astype(content) if shape else np.asarray(fill).astype(content)
        np.save(target, arr, allow_pickle=True)
    else:
        target.write_text(content)
    doc = dict(EXAMPLE_DATA[example])
    doc["value_map"] = {"cell_size": cell, "file": name}
    if origin is not None:
        doc["value_map"]["origin"] = origin
    path = fuzz_dir / f"vf-{example}"
    path.write_text(dump_toml(doc), encoding="utf-8")
    check_file(path)


# ------------------------------------------------------------------ text edits of the examples

text_edit = st.tuples(
    st.integers(0, 10**6),
    st.sampled_from(["delete_line", "duplicate_line", "replace_number", "insert_char", "truncate", "nest"]),
    st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e999", "0", "-1", "1" * 5000, "1e-320", "[", "{", '"', "="]),
              st.text(st.characters(exclude_categories=("Cs",)), max_size=3)),
)


def _edit(text: str, edits) -> str:
    import re

    for index, op, arg in edits:
        lines = text.split("\n")
        i = index % max(1, len(lines))
        if op == "delete_line":
            del lines[i]
        elif op == "duplicate_line":
            lines.insert(i, lines[i])
        elif op == "replace_number":
            numbers_at = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?", text)]
            if numbers_at:
                a, b = numbers_at[index % len(numbers_at)]
                text = text[:a] + arg + text[b:]
                continue
        elif op == "insert_char":
            j = index % max(1, len(text))
            text = text[:j] + arg + text[j:]
            continue
        elif op == "truncate":
            text = text[: index % max(1, len(text))]
            continue
        elif op == "nest":
            lines.insert(i, "deep = " + "[" * 2000 + "]" * 2000)
        text = "\n".join(lines)
    return text


@FUZZ
@given(example=st.sampled_from(sorted(EXAMPLE_TEXT)), edits=st.lists(text_edit, min_size=1, max_size=3))
def test_edited_example_text(example, edits, fuzz_dir):
    path = fuzz_dir / f"edited-{example}"
    path.write_text(_edit(EXAMPLE_TEXT[example], edits), encoding="utf-8")
    check_file(path)


@pytest.mark.parametrize("raw", [b"\xff\xfe not utf-8", b"name = 'a'\x00", b"", b"\xef\xbb\xbfname = 'bom'"])
def test_raw_bytes(raw, tmp_path):
    path = tmp_path / "raw.toml"
    path.write_bytes(raw)
    check_file(path)


# ------------------------------------------------------------------ the Python API

anything = st.one_of(toml_values, st.none(), st.tuples(numbers, numbers), st.just(np.nan), st.just(np.int64(3)),
                     st.just(np.float32(2.5)), st.just(["px4"]))


@FUZZ
@given(args=st.lists(anything, min_size=3, max_size=3), kwargs=st.dictionaries(
    st.sampled_from(["speed_kn", "depth_m", "altitude_m", "endurance_nmi", "dwell_s", "firmware", "vehicle_type",
                     "serves", "names"]), anything, max_size=4))
def test_python_vehicle_class(args, kwargs):
    from missionplan.scenario import VehicleClass

    try:
        vc = VehicleClass(*args, **kwargs)
    except ScenarioError as exc:
        assert "\n" not in str(exc)
        return
    # accepted: every field is what the rest of the planner may rely on
    assert isinstance(vc.count, int) and 1 <= vc.count <= 254
    for value in (vc.detection_radius_nmi, vc.speed_kn):
        assert isinstance(value, float) and math.isfinite(value) and value > 0
    assert 0 <= vc.depth_m <= 11_000 and abs(vc.altitude_m) <= 10_000 and not (vc.depth_m and vc.altitude_m)
    assert vc.endurance_nmi > 0 and 0 <= vc.dwell_s <= 86_400
    assert vc.firmware in ("ardupilot", "px4") and vc.serves in ("high", "low", "all")
    assert len(vc.vehicle_names()) == vc.count == len(set(vc.vehicle_names()))


@FUZZ
@given(kind=st.sampled_from(["planner", "value_map", "polygon", "circle", "origin", "hotspots"]),
       a=anything, b=anything, c=anything)
def test_python_building_blocks(kind, a, b, c):
    from missionplan.frame import GeoPoint
    from missionplan.scenario import Circle, PlannerParams, SeaArea, ValueMap

    try:
        if kind == "planner":
            built = PlannerParams(**{"population": a, "elite": b, "layout_spacing": c})
        elif kind == "value_map":
            built = ValueMap(a, b, c, 0.0)
        elif kind == "polygon":
            built = SeaArea.from_vertices(a)
        elif kind == "circle":
            built = Circle(a, b)
        elif kind == "origin":
            built = GeoPoint(a, b)
        else:
            built = ValueMap.gaussian_hotspots((0.0, 0.0, 10.0, 10.0), 1.0, [(a, b, c)])
    except ScenarioError as exc:
        assert "\n" not in str(exc)
        return
    # accepted: what the stages after it rely on
    if kind == "planner":
        assert isinstance(built.population, int) and isinstance(built.elite, int) and 0 <= built.elite < built.population
        assert math.isfinite(built.layout_spacing) and built.layout_spacing > 0
    elif kind in ("value_map", "hotspots"):
        assert built.values.ndim == 2 and built.values.size and np.isfinite(built.values).all()
        assert built.values.min() >= 0.0 and built.values.max() <= 1.0 and built.cell_size > 0
    elif kind == "polygon":
        assert built.polygon.is_valid and built.polygon.area > 0
    elif kind == "circle":
        assert all(math.isfinite(v) for v in (*built.center, built.radius)) and built.radius > 0
    else:
        assert -90.0 <= built.lat <= 90.0 and -180.0 <= built.lon <= 180.0


@FUZZ
@given(name=st.one_of(st.text(max_size=70), st.text(st.sampled_from("aZ09-_./\\:~ \n\x00"), max_size=8),
                      st.sampled_from(["..", ".", "CON", "nul", "com1", "a" * 64, "a" * 65, "x\n", "-x", "_x"])))
def test_accepted_names_stay_inside_the_output_folder(name, fuzz_dir):
    """Any name check_name accepts is a plain file name: joined to a folder it never leaves it."""
    from missionplan.scenario import check_name

    try:
        check_name(name, "names")
    except ScenarioError as exc:
        assert "\n" not in str(exc)
        return
    assert name.isascii() and name == name.strip() and name[0].isalnum()
    for suffix in ("", ".plan", ".waypoints"):
        child = (fuzz_dir / f"{name}{suffix}").resolve()
        assert child.parent == fuzz_dir.resolve() and child.name == f"{name}{suffix}"
        assert child.name.lower().split(".")[0] not in {"con", "prn", "aux", "nul"}

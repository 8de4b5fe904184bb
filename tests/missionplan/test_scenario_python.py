"""A scenario built in Python equals the one loaded from its file; defaults are the paper's Table 2."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from missionplan import (
    GeoPoint,
    Obstacle,
    PlannerParams,
    Scenario,
    ScenarioError,
    SeaArea,
    ValueMap,
    VehicleClass,
    load_scenario,
    scenario_from_dict,
)

ROOT = Path(__file__).resolve().parents[2]
# The paper's figures, the tests' own copy (missionplan ships another, checked against this one in test_bench)
REFERENCE = json.loads((ROOT / "tests" / "data" / "paper" / "reference.json").read_text())
IRREGULAR = ROOT / "examples" / "irregular.toml"


def build_irregular_in_python() -> Scenario:
    """examples/irregular.toml written out by hand with the Python API (no file, no dict)."""
    area = SeaArea.from_vertices([(0, 0), (0, 120), (120, 120), (120, 0)])
    obstacles = (
        Obstacle.from_vertices("island_west", [(40, 25), (20, 60), (60, 60)]),
        Obstacle.from_vertices("island_east", [(80, 50), (80, 100), (120, 70)]),
        Obstacle.from_vertices("reef_south", [(70, 0), (80, 20), (90, 20), (80, 0)]),
    )
    value_map = ValueMap.gaussian_hotspots(
        area.polygon.bounds, 1.0,
        [((30.0, 90.0), 15.0, 1.0), ((95.0, 25.0), 14.0, 0.9), ((60.0, 40.0), 8.0, 0.6)],
        background=0.1,
    )
    common = dict(speed_kn=4.0, endurance_nmi=1500.0, dwell_s=120.0, firmware="ardupilot", vehicle_type="submarine")
    fleet = (
        VehicleClass("fine", 2, 5.0, depth_m=30.0, serves="high", names=("uuv1", "uuv2"), **common),
        VehicleClass("wide", 2, 7.0, depth_m=50.0, serves="low", names=("uuv3", "uuv4"), **common),
    )
    return Scenario(
        name="irregular",
        origin=GeoPoint(19.5, 114.5),
        area=area,
        obstacles=obstacles,
        value_map=value_map,
        vehicle_classes=fleet,
        starts=(1.0, 1.0),
        subregions=(4, 4),
        return_to_start=False,
        end_action="hold",
        planner=PlannerParams(population=120, generations=3000, elite=15, penalty_alpha=5.0),
        seed=1,
    )


def test_python_build_equals_the_irregular_file():
    loaded = load_scenario(IRREGULAR)
    built = build_irregular_in_python()
    assert loaded.source == IRREGULAR and built.source is None
    assert dataclasses.replace(loaded, source=None) == built
    # Equality is not vacuous: the value maps, the fleet and the geometry really are compared.
    assert built.value_map.shape == (120, 120)
    assert dataclasses.replace(built, seed=2) != built
    other_map = ValueMap(built.value_map.values * 0.5, 1.0, 0.0, 0.0)
    assert dataclasses.replace(built, value_map=other_map) != built
    assert [v.name for v in built.vehicles] == ["uuv1", "uuv2", "uuv3", "uuv4"]
    assert built.water.area == pytest.approx(120 * 120 - 0.5 * 40 * 35 - 0.5 * 50 * 40 - 200)


def test_dict_build_equals_the_file():
    data = tomllib.loads(IRREGULAR.read_text())
    assert scenario_from_dict(data, IRREGULAR) == load_scenario(IRREGULAR)


def test_planner_defaults_are_table_2():
    t2 = REFERENCE["table2_parameters"]
    p = PlannerParams()
    assert p.poisson_grid_factor == t2["poisson_grid_factor"]
    assert p.voronoi_fill_max_iterations == t2["voronoi_fill_max_iterations"]
    assert p.crossover_probability == t2["crossover_probability"]
    assert p.mutation_probability == t2["mutation_probability"]
    # The defaults are the irregular-area column; the examples give the other columns.
    assert (p.population, p.generations, p.elite, p.penalty_alpha) == (
        t2["population"]["irregular"], t2["generations"]["irregular"], t2["elite"]["irregular"],
        t2["penalty_factor_alpha"]["irregular"])


@pytest.mark.parametrize("area", ["circular", "rectangular", "irregular"])
def test_examples_follow_table_2(area):
    t2 = REFERENCE["table2_parameters"]
    s = load_scenario(ROOT / "examples" / f"{area}.toml")
    assert (s.planner.population, s.planner.generations, s.planner.elite, s.planner.penalty_alpha) == (
        t2["population"][area], t2["generations"][area], t2["elite"][area], t2["penalty_factor_alpha"][area])
    radius = {c.serves: c.detection_radius_nmi for c in s.vehicle_classes}
    assert radius == {"high": t2["radius_high_value"], "low": t2["radius_low_value"]}
    assert len(s.vehicles) == t2["vehicles"]
    geometry = REFERENCE["scenarios"][area]
    if "circle" in geometry["area"]:
        assert s.area.circle.radius == geometry["area"]["circle"]["radius"]
    else:
        assert s.area.polygon.equals(SeaArea.from_vertices(geometry["area"]["polygon"]).polygon)
        assert len(s.obstacles) == len(geometry["obstacles"])


def test_python_objects_validate_themselves():
    with pytest.raises(ScenarioError, match="count"):
        VehicleClass("fine", 0, 5.0)
    with pytest.raises(ScenarioError, match="detection_radius_nmi"):
        VehicleClass("fine", 1, float("nan"))
    with pytest.raises(ScenarioError, match="safe name"):
        VehicleClass("fine", 2, 5.0, names=("uuv1", "uuv1\n"))
    with pytest.raises(ScenarioError, match="firmware"):
        VehicleClass("fine", 1, 5.0, firmware=["px4"])
    with pytest.raises(ScenarioError, match=r"\[0, 1\]"):
        ValueMap(np.full((3, 3), 1.5), 1.0, 0.0, 0.0)
    with pytest.raises(ScenarioError, match="2-D"):
        ValueMap(np.zeros((0, 3)), 1.0, 0.0, 0.0)
    with pytest.raises(ScenarioError, match="Self-intersection"):
        SeaArea.from_vertices([(0, 0), (10, 10), (0, 10), (10, 0)])
    with pytest.raises(ScenarioError, match="radius"):
        SeaArea.from_circle((0, 0), -1)
    built = build_irregular_in_python()
    with pytest.raises(ScenarioError, match="island_west"):
        dataclasses.replace(built, starts=(40.0, 50.0))
    with pytest.raises(ScenarioError, match="spans"):
        dataclasses.replace(built, value_map=ValueMap(np.ones((10, 10)), 1.0, 0.0, 0.0))
    with pytest.raises(ScenarioError, match="ignore case"):
        dataclasses.replace(built, vehicle_classes=(
            dataclasses.replace(built.vehicle_classes[0], names=("UUV3", "uuv2")), built.vehicle_classes[1]))


def test_scenario_is_frozen_and_does_not_share_the_callers_starts():
    built = build_irregular_in_python()
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.seed = 3  # type: ignore[misc]
    with pytest.raises(ValueError):
        built.value_map.values[0, 0] = 0.0
    starts = {"uuv1": (1.0, 1.0), "uuv2": (2.0, 1.0), "uuv3": (1.0, 2.0), "uuv4": (2.0, 2.0)}
    s = dataclasses.replace(built, starts=starts)
    starts["uuv1"] = (40.0, 50.0)  # inside an obstacle: must not reach the validated scenario
    assert s.vehicle("uuv1").start == (1.0, 1.0) and s.starts["uuv1"] == (1.0, 1.0)


def test_fleet_change_keeps_the_rest():
    built = build_irregular_in_python()
    fine, wide = built.vehicle_classes
    smaller = built.with_fleet([dataclasses.replace(fine, count=1, names=("uuv1",)), wide])
    assert [v.name for v in smaller.vehicles] == ["uuv1", "uuv3", "uuv4"]
    assert smaller.area == built.area and smaller.value_map == built.value_map


def test_seeded_generator_noise_is_reproducible():
    bounds = (0.0, 0.0, 50.0, 40.0)
    spots = [((10.0, 10.0), 5.0, 1.0)]
    a = ValueMap.gaussian_hotspots(bounds, 0.5, spots, background=0.2, noise=0.1, seed=7)
    b = ValueMap.gaussian_hotspots(bounds, 0.5, spots, background=0.2, noise=0.1, seed=7)
    c = ValueMap.gaussian_hotspots(bounds, 0.5, spots, background=0.2, noise=0.1, seed=8)
    assert a == b and a != c
    assert a.shape == (80, 100)
    # Away from the hotspot the value is the background plus noise in [-0.1, 0.1].
    far = a.values[60:, 60:]
    assert far.min() >= 0.1 - 1e-12 and far.max() <= 0.3 + 1e-12 and far.std() > 0.03
    # At the hotspot's centre cell the bump adds its weight (clipped to 1).
    gx, gy = a.cell_centres()
    i = np.unravel_index(np.argmin((gx - 10.0) ** 2 + (gy - 10.0) ** 2), gx.shape)
    d2 = (gx[i] - 10.0) ** 2 + (gy[i] - 10.0) ** 2
    expected = 0.2 + math.exp(-d2 / 50.0)
    assert a.values[i] == pytest.approx(min(1.0, expected), abs=0.1 + 1e-12)

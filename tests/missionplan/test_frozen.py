"""The pipeline's hand-off types are frozen through and through, and hash.

A frozen dataclass only forbids assigning its fields; a dict, list or writable array inside
one can still change, and makes hash() fail.  These tests walk everything a real plan holds.
"""

from __future__ import annotations

import dataclasses
import pickle
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from pipeline_cases import mixed_fleet

from missionplan import Mission, MissionItem, load_scenario
from missionplan.frozen import FrozenMap
from missionplan.mission import FenceCircle, FencePolygon

IRREGULAR = (Path(__file__).resolve().parent / "data" / "irregular.toml").read_text()


def mutable_parts(obj, path="obj", seen=None) -> list[str]:
    """Paths of every list, dict, set or writable array reachable through dataclass fields and containers."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return []
    seen.add(id(obj))
    found = []
    if isinstance(obj, (list, dict, set, bytearray)):
        found.append(f"{path}: {type(obj).__name__}")
    if isinstance(obj, np.ndarray):
        if obj.flags.writeable:
            found.append(f"{path}: writable array")
        return found
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            found += mutable_parts(getattr(obj, f.name), f"{path}.{f.name}", seen)
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            found += mutable_parts(v, f"{path}[{k!r}]", seen)
    elif isinstance(obj, (list, tuple, set)):
        for i, v in enumerate(obj):
            found += mutable_parts(v, f"{path}[{i}]", seen)
    return found


def dataclass_instances(obj, seen=None):
    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, np.ndarray):
        return
    seen.add(id(obj))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        yield obj
        for f in dataclasses.fields(obj):
            yield from dataclass_instances(getattr(obj, f.name), seen)
    elif isinstance(obj, Mapping):
        for v in obj.values():
            yield from dataclass_instances(v, seen)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            yield from dataclass_instances(v, seen)


def test_scenario_starts_cannot_change_after_validation():
    starts = {"sub1": [-2.0, -28.0], "sub2": (0.0, -28.5), "sub3": (2.0, -28.0),
              "boat1": (-3.0, 27.5), "boat2": (0.0, 28.0), "boat3": (3.0, 27.5)}
    scenario = dataclasses.replace(mixed_fleet(), starts=starts)
    with pytest.raises(TypeError):
        scenario.starts["sub1"] = (5.0, 5.0)  # type: ignore[index]
    starts["sub1"] = (9.0, 9.0)  # the caller's dict is the caller's: the scenario keeps its own copy
    assert scenario.starts["sub1"] == (-2.0, -28.0) == scenario.vehicle("sub1").start
    assert mutable_parts(scenario) == []


def test_equal_scenarios_hash_alike(tmp_path):
    """Two loads of one file are equal and hash alike; a different start makes them differ."""
    assert "position = [1.0, 1.0]" in IRREGULAR
    text = IRREGULAR.replace("position = [1.0, 1.0]",
                             "vehicles = { uuv1 = [1.0, 1.0], uuv2 = [1.0, 2.0], uuv3 = [2.0, 1.0], uuv4 = [2.0, 2.0] }")
    path = tmp_path / "per-vehicle.toml"
    path.write_text(text)
    a, b = load_scenario(path), load_scenario(path)
    assert a == b and hash(a) == hash(b)
    assert isinstance(a.starts, FrozenMap) and dict(a.starts)["uuv3"] == (2.0, 1.0)
    moved = dataclasses.replace(a, starts={**a.starts, "uuv3": (3.0, 1.0)})
    assert moved != a
    assert {a, b, moved} == {a, moved}  # usable as set members and dict keys
    common = tmp_path / "common.toml"
    common.write_text(IRREGULAR)
    assert hash(load_scenario(common)) == hash(load_scenario(common))
    assert pickle.loads(pickle.dumps(a)) == a  # the bench sends scenarios to worker processes


def test_a_whole_plan_is_frozen_through_and_hashes(planned):
    for name, (scenario, result, _) in planned.items():
        assert mutable_parts(result, name) == [], name
        instances = list(dataclass_instances(result))
        assert len(instances) > 50  # scenario, layout, routes, missions and their items were all reached
        for obj in instances:
            hash(obj)  # value objects by value, result objects (eq=False) by identity
        assert hash(scenario) == hash(dataclasses.replace(scenario))
        with pytest.raises(TypeError):
            result.seconds["layout"] = 0.0  # type: ignore[index]
        with pytest.raises(ValueError):
            result.layout.points[0, 0] = 1e9
        with pytest.raises(ValueError):
            result.vehicles[0].route.path_xy[0, 0] = 1e9


def test_a_mission_built_from_lists_is_frozen_and_hashes_by_value():
    items = [MissionItem(command=16, x=1.0, y=2.0), MissionItem(command=20)]
    fence = [FencePolygon(True, [[1.0, 2.0], [1.5, 2.0], np.array([1.5, 2.5])])]
    a = Mission(items=items, home=[1.0, 2.0, 0.0], fence_polygons=fence,
                fence_circles=[FenceCircle(False, [1.2, 2.2], 50.0)], rally_points=[[1.0, 2.0, 0.0]])
    items.append(MissionItem(command=21))  # the caller's list changes; the mission does not
    assert len(a.items) == 2
    assert mutable_parts(a) == []
    b = Mission(items=tuple(items[:2]), home=(1.0, 2.0, 0.0),
                fence_polygons=(FencePolygon(True, ((1.0, 2.0), (1.5, 2.0), (1.5, 2.5))),),
                fence_circles=(FenceCircle(False, (1.2, 2.2), 50.0),), rally_points=((1.0, 2.0, 0.0),))
    assert a == b and hash(a) == hash(b)

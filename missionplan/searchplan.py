"""The search a plan sets out, as field operations need it: ``items.json`` in a plan folder.

A running fleet is followed item by item: a vehicle reports MISSION_ITEM_REACHED with a
sequence number, and only the plan knows which detection point that item stands for.
:class:`SearchPlan` keeps that mapping (per vehicle, mission item -> detection point) together
with everything a re-plan needs without the scenario file: the local frame, the sea area and
obstacles, the detection points (position, value class, radius), the vehicle classes and the
vehicles' starts.  ``missionplan plan`` writes it as ``items.json``::

    {"version": 1, "scenario": "irregular", "origin": {"lat": 19.5, "lon": 114.5},
     "area": [[x, y], ...], "obstacles": [{"name": ..., "polygon": [[x, y], ...]}],
     "safety_margin_nmi": 0.25, "end_action": "hold", "return_to_start": false,
     "classes": [{"name": "fine", "serves": "high", "detection_radius_nmi": 5.0, ...}],
     "points": [{"index": 0, "x": ..., "y": ..., "lat": ..., "lon": ..., "value_class": "high",
                 "radius_nmi": 5.0}, ...],
     "vehicles": [{"name": "uuv1", "class": "fine", "start": [x, y],
                   "item_points": [null, null, 17, 3, null, ...]}, ...]}

``item_points[i]`` is the detection point of the vehicle's mission item ``i`` (counted as in
the .plan file, without ArduPilot's home item), or null for items that are not one (the speed
change, the start, detours, the end action).  Coordinates ``x, y`` are local nautical miles.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon

from .errors import MissionFileError, read_user_text
from .frame import GeoPoint, LocalFrame
from .scenario import END_ACTIONS, VALUE_CLASSES, VehicleClass

ITEMS_FILE = "items.json"
FORMAT_VERSION = 1
# Classes' keys in the file: VehicleClass fields (count and names follow from the vehicles).
_CLASS_FIELDS = ("name", "serves", "detection_radius_nmi", "speed_kn", "depth_m", "altitude_m", "endurance_nmi",
                 "dwell_s", "firmware", "vehicle_type", "stands_in_for")


@dataclass(frozen=True, eq=False)
class SearchVehicle:
    """One vehicle of the plan: its class, its start and which mission item searches which point."""

    name: str
    vehicle_class: VehicleClass
    start: tuple[float, float]
    item_points: tuple[int | None, ...]  # mission item index (no home item) -> detection point, or None

    @property
    def idle(self) -> bool:
        """No mission: the plan left the vehicle at its start (no points assigned)."""
        return not self.item_points

    @property
    def points(self) -> tuple[int, ...]:
        """Its detection points in the order it visits them."""
        return tuple(p for p in self.item_points if p is not None)


@dataclass(frozen=True, eq=False)
class SearchPlan:
    """The detection points, who searches which, and the water and fleet a re-plan works with."""

    name: str
    origin: GeoPoint
    area: Polygon
    obstacles: tuple[Polygon, ...]
    points: np.ndarray  # (n, 2) local nmi, read-only
    value_class: tuple[str, ...]
    radius: np.ndarray  # (n,) nmi, read-only
    classes: tuple[VehicleClass, ...]
    vehicles: tuple[SearchVehicle, ...]
    end_action: str = "hold"
    return_to_start: bool = False
    safety_margin_nmi: float = 0.25

    def __post_init__(self) -> None:
        for name in ("points", "radius"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    # --- lookups ------------------------------------------------------------------------------
    @functools.cached_property
    def frame(self) -> LocalFrame:
        return LocalFrame(self.origin)

    @functools.cached_property
    def water(self):
        """Open water: the sea area minus the obstacles."""
        if not self.obstacles:
            return self.area
        return self.area.difference(shapely.union_all(list(self.obstacles)))

    @functools.cached_property
    def lonlat(self) -> np.ndarray:
        """(n, 2) lon, lat of every detection point."""
        return self.frame.xy_to_lonlat_array(self.points) if len(self.points) else np.zeros((0, 2))

    def vehicle(self, name: str) -> SearchVehicle:
        for v in self.vehicles:
            if v.name == name:
                return v
        raise KeyError(name)

    def vehicle_class(self, name: str) -> VehicleClass:
        for c in self.classes:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @functools.cached_property
    def _keep_out(self):
        """Obstacles grown by most of the safety margin, and the outside of the area (prepared)."""
        shapes = [o.buffer(0.9 * self.safety_margin_nmi) for o in self.obstacles]
        x0, y0, x1, y1 = self.area.bounds
        shapes.append(shapely.box(x0 - 1, y0 - 1, x1 + 1, y1 + 1).difference(self.area.buffer(1e-6)))
        out = shapely.union_all(shapes)
        shapely.prepare(out)
        return out

    def leg_clear(self, a, b) -> bool:
        """Whether the straight leg a -> b (local nmi) keeps its distance from every obstacle and
        stays in the area (most of the planner's safety margin: a vehicle on a detour corner is at
        the margin's edge)."""
        return not self._keep_out.intersects(shapely.LineString([tuple(a), tuple(b)]))

    # --- coverage -----------------------------------------------------------------------------
    def discs(self, indices) -> object:
        """The union of the detection discs of these points (a shapely geometry, local nmi)."""
        idx = [int(i) for i in indices]
        if not idx:
            return shapely.Polygon()
        circles = shapely.buffer(shapely.points(self.points[idx]), self.radius[idx], quad_segs=16)
        return shapely.union_all(circles)

    def covered_fraction(self, indices) -> float:
        """The share of open water inside the detection discs of these points."""
        water = self.water
        if water.area <= 0:
            return 1.0
        return float(water.intersection(self.discs(indices)).area / water.area)

    def water_only_in(self, indices, others) -> object:
        """Open water inside the discs of ``indices`` and outside those of ``others``."""
        idx = list(indices)
        if not idx:
            return shapely.Polygon()
        return self.water.intersection(self.discs(idx)).difference(self.discs(others))

    # --- building and files -------------------------------------------------------------------
    @classmethod
    def from_plan(cls, plan) -> "SearchPlan":
        """From a :class:`missionplan.pipeline.Plan`: the items of each mission mapped to its route's points."""
        sc = plan.scenario
        vehicles = []
        for vp in plan.vehicles:
            if vp.mission is None:  # idle: no mission, no items; its start and class stay for a re-plan
                vehicles.append(SearchVehicle(vp.name, vp.vehicle.vehicle_class, tuple(vp.vehicle.start), ()))
                continue
            item_points: list[int | None] = [None] * len(vp.mission.items)
            order = iter(vp.route.order)
            # item 0 is the speed change, then one waypoint per route vertex (see missions.build_mission)
            for j, kind in enumerate(vp.route.kinds, start=1):
                if kind == "detection":
                    item_points[j] = int(next(order))
            vehicles.append(SearchVehicle(vp.name, vp.vehicle.vehicle_class, tuple(vp.vehicle.start),
                                          tuple(item_points)))
        return cls(
            name=sc.name, origin=sc.origin, area=sc.area.polygon, obstacles=tuple(o.polygon for o in sc.obstacles),
            points=np.asarray(plan.layout.points, dtype=float).reshape(-1, 2),
            value_class=tuple(plan.layout.value_class), radius=np.asarray(plan.layout.radius, dtype=float),
            classes=tuple(sc.vehicle_classes), vehicles=tuple(vehicles), end_action=sc.end_action,
            return_to_start=sc.return_to_start, safety_margin_nmi=sc.planner.safety_margin_nmi)

    def to_dict(self) -> dict:
        lonlat = self.lonlat
        return {
            "version": FORMAT_VERSION,
            "scenario": self.name,
            "origin": {"lat": self.origin.lat, "lon": self.origin.lon},
            "area": _ring(self.area),
            "obstacles": [{"polygon": _ring(p)} for p in self.obstacles],
            "safety_margin_nmi": self.safety_margin_nmi,
            "end_action": self.end_action,
            "return_to_start": self.return_to_start,
            "classes": [{k: _json_value(getattr(c, k)) for k in _CLASS_FIELDS} for c in self.classes],
            "points": [{"index": i, "x": round(float(x), 9), "y": round(float(y), 9),
                        "lat": round(float(lonlat[i, 1]), 9), "lon": round(float(lonlat[i, 0]), 9),
                        "value_class": self.value_class[i], "radius_nmi": float(self.radius[i])}
                       for i, (x, y) in enumerate(self.points)],
            "vehicles": [{"name": v.name, "class": v.vehicle_class.name, "start": list(v.start),
                          "item_points": list(v.item_points), **({"idle": True} if v.idle else {})}
                         for v in self.vehicles],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1) + "\n"


def _ring(poly: Polygon) -> list[list[float]]:
    return [[round(float(x), 9), round(float(y), 9)] for x, y in np.asarray(poly.exterior.coords)[:-1]]


def _json_value(value):
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None  # unlimited endurance
    return value


# --- reading ----------------------------------------------------------------------------------
class _Fields:
    """Takes typed values out of one JSON object, naming the file and key of any mistake."""

    def __init__(self, data, file: Path, key: str):
        if not isinstance(data, dict):
            raise MissionFileError("expected an object", file=file, key=key or None)
        self.data, self.file, self.key = data, file, key

    def err(self, name: str, problem: str) -> MissionFileError:
        return MissionFileError(problem, file=self.file, key=f"{self.key}.{name}" if self.key else name)

    def get(self, name: str, kind, default=...):
        if name not in self.data:
            if default is ...:
                raise self.err(name, "missing key")
            return default
        value = self.data[name]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in kinds or not isinstance(value, kinds):
            raise self.err(name, f"expected {'/'.join(k.__name__ for k in kinds)}, got {type(value).__name__}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.err(name, "not a finite number")
        return value

    def ring(self, name: str) -> Polygon:
        raw = self.get(name, list)
        try:
            pts = [(float(x), float(y)) for x, y in raw]
        except (TypeError, ValueError):
            raise self.err(name, "expected [[x, y], ...]") from None
        poly = Polygon(pts) if len(pts) >= 3 else None
        if poly is None or not poly.is_valid or poly.area <= 0:
            raise self.err(name, "not a valid polygon")
        return poly


def load_search_plan(path: str | Path) -> SearchPlan:
    """Reads ``items.json`` (or the plan folder holding it).  Raises MissionFileError on any mistake."""
    path = Path(path)
    if path.is_dir():
        path = path / ITEMS_FILE
    text = read_user_text(path, MissionFileError, "items file")
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise MissionFileError(f"not valid JSON: {exc}", file=path) from None
    top = _Fields(data, path, "")
    version = top.get("version", int)
    if version != FORMAT_VERSION:
        raise top.err("version", f"version {version} is not supported (this release reads {FORMAT_VERSION})")
    origin = _Fields(top.get("origin", dict), path, "origin")
    classes = []
    for i, raw in enumerate(top.get("classes", list)):
        f = _Fields(raw, path, f"classes[{i}]")
        kw = {k: (math.inf if k == "endurance_nmi" and raw[k] is None else f.get(k, (str, float, list)))
              for k in _CLASS_FIELDS if k in raw}
        try:
            classes.append(VehicleClass(count=1, **kw))
        except (TypeError, ValueError) as exc:  # ScenarioError is a ValueError
            raise f.err("name", str(getattr(exc, "problem", exc))) from None
    by_class = {c.name: c for c in classes}
    pts, vcs, radius = [], [], []
    for i, raw in enumerate(top.get("points", list)):
        f = _Fields(raw, path, f"points[{i}]")
        if f.get("index", int) != i:
            raise f.err("index", f"points must be listed in index order (expected {i})")
        pts.append((f.get("x", float), f.get("y", float)))
        vc = f.get("value_class", str)
        if vc not in VALUE_CLASSES:
            raise f.err("value_class", f"must be one of {VALUE_CLASSES}")
        vcs.append(vc)
        r = f.get("radius_nmi", float)
        if r <= 0:
            raise f.err("radius_nmi", "must be > 0")
        radius.append(r)
    vehicles = []
    for i, raw in enumerate(top.get("vehicles", list)):
        f = _Fields(raw, path, f"vehicles[{i}]")
        name = f.get("name", str)
        cname = f.get("class", str)
        if cname not in by_class:
            raise f.err("class", f"no class named {cname!r} in classes")
        start = f.get("start", list)
        if len(start) != 2 or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in start):
            raise f.err("start", "expected [x, y]")
        item_points = f.get("item_points", list)
        for j, p in enumerate(item_points):
            if p is not None and (isinstance(p, bool) or not isinstance(p, int) or not 0 <= p < len(pts)):
                raise f.err(f"item_points[{j}]", f"expected null or a point index 0..{len(pts) - 1}")
        vehicles.append(SearchVehicle(name, by_class[cname], (float(start[0]), float(start[1])),
                                      tuple(item_points)))
    end_action = top.get("end_action", str, "hold")
    if end_action not in END_ACTIONS:
        raise top.err("end_action", f"must be one of {END_ACTIONS}")
    return SearchPlan(
        name=top.get("scenario", str), origin=GeoPoint(origin.get("lat", float), origin.get("lon", float)),
        area=top.ring("area"),
        obstacles=tuple(_Fields(o, path, f"obstacles[{i}]").ring("polygon")
                        for i, o in enumerate(top.get("obstacles", list))),
        points=np.array(pts, dtype=float).reshape(-1, 2), value_class=tuple(vcs), radius=np.array(radius),
        classes=tuple(classes), vehicles=tuple(vehicles), end_action=end_action,
        return_to_start=top.get("return_to_start", bool, False),
        safety_margin_nmi=top.get("safety_margin_nmi", float, 0.25))

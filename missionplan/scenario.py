"""The scenario: sea area, obstacles, search-value map, fleet and planner settings.

A scenario is a tree of frozen dataclasses.  :func:`load_scenario` reads one
from a TOML file and validates every key; a script can build the same objects
directly (every class validates itself in ``__post_init__``).

Local coordinates are nautical miles, x east and y north of ``origin``.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from .errors import ScenarioError
from .frame import GeoPoint, LocalFrame

SAFE_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
CIRCLE_SEGMENTS = 256

FIRMWARES = ("ardupilot", "px4")
VEHICLE_TYPES = {"submarine": 12, "surface_boat": 11, "ground_rover": 10, "generic": 0}
VALUE_CLASSES = ("high", "low", "all")
END_ACTIONS = ("hold", "return", "surface")
LAYOUT_METHODS = ("default", "paper", "baseline")
ROUTING_METHODS = ("default", "paper")
DECOMPOSITIONS = ("kmeans", "joint")
OBJECTIVES = ("time", "distance")


def check_name(name: object, key: str) -> str:
    """Names become file names: letters, digits, '-' and '_' only."""
    if not isinstance(name, str) or not SAFE_NAME.match(name):
        raise ScenarioError(
            f"{name!r} is not a safe name (use 1-64 letters, digits, '-' or '_')", key=key
        )
    return name


def _finite(value: float, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"expected a number, got {type(value).__name__}", key=key)
    if not math.isfinite(value):
        raise ScenarioError(f"{value!r} is not a finite number", key=key)
    return float(value)


def _positive(value: float, key: str) -> float:
    v = _finite(value, key)
    if v <= 0:
        raise ScenarioError(f"must be > 0, got {value!r}", key=key)
    return v


def _polygon(vertices: Iterable[Iterable[float]], key: str) -> Polygon:
    pts = [tuple(p) for p in vertices]
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts = pts[:-1]
    if len(pts) < 3:
        raise ScenarioError(f"a polygon needs at least 3 vertices, got {len(pts)}", key=key)
    for i, p in enumerate(pts):
        if len(p) != 2:
            raise ScenarioError(f"vertex {i} must be a pair of numbers", key=key)
        _finite(p[0], f"{key}[{i}][0]")
        _finite(p[1], f"{key}[{i}][1]")
    poly = Polygon(pts)
    if not poly.is_valid:
        raise ScenarioError(f"invalid polygon ({explain_validity(poly)})", key=key)
    if poly.area <= 1e-9:
        raise ScenarioError("degenerate polygon (zero area)", key=key)
    return shapely.normalize(poly)


@dataclass(frozen=True, slots=True)
class Circle:
    center: tuple[float, float]
    radius: float

    def __post_init__(self) -> None:
        _finite(self.center[0], "area.circle.center[0]")
        _finite(self.center[1], "area.circle.center[1]")
        _positive(self.radius, "area.circle.radius")

    def polygon(self) -> Polygon:
        """A polygon that contains the circle (vertices on the circumscribed radius)."""
        n = CIRCLE_SEGMENTS
        r = self.radius / math.cos(math.pi / n)
        t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        return shapely.normalize(
            Polygon(np.column_stack([self.center[0] + r * np.cos(t), self.center[1] + r * np.sin(t)]))
        )


@dataclass(frozen=True, slots=True)
class SeaArea:
    """The search area in local nmi; ``circle`` is kept when the area is a circle."""

    polygon: Polygon
    circle: Circle | None = None

    @staticmethod
    def from_vertices(vertices: Iterable[Iterable[float]], key: str = "area.polygon") -> "SeaArea":
        return SeaArea(_polygon(vertices, key))

    @staticmethod
    def from_circle(center: tuple[float, float], radius: float) -> "SeaArea":
        c = Circle((float(center[0]), float(center[1])), float(radius))
        return SeaArea(c.polygon(), c)


@dataclass(frozen=True, slots=True)
class Obstacle:
    name: str
    polygon: Polygon

    def __post_init__(self) -> None:
        check_name(self.name, "obstacles.name")


@dataclass(frozen=True, eq=False)
class ValueMap:
    """Search values in [0, 1] on a grid: ``values[row, col]``, row 0 at the south edge.

    Cell (row, col) covers x in [x0 + col*cell, x0 + (col+1)*cell) and
    y in [y0 + row*cell, y0 + (row+1)*cell).
    """

    values: np.ndarray
    cell_size: float
    x0: float
    y0: float

    def __post_init__(self) -> None:
        v = np.array(self.values, dtype=float)
        if v.ndim != 2 or v.shape[0] < 1 or v.shape[1] < 1:
            raise ScenarioError(f"the value map must be a 2-D grid, got shape {v.shape}", key="value_map")
        if not np.all(np.isfinite(v)):
            raise ScenarioError("the value map holds NaN or infinite values", key="value_map")
        if v.min() < 0 or v.max() > 1:
            raise ScenarioError(
                f"values must lie in [0, 1], found [{v.min():g}, {v.max():g}]", key="value_map"
            )
        v.setflags(write=False)
        object.__setattr__(self, "values", v)
        _positive(self.cell_size, "value_map.cell_size")
        _finite(self.x0, "value_map.origin[0]")
        _finite(self.y0, "value_map.origin[1]")

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape  # type: ignore[return-value]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        rows, cols = self.shape
        return (self.x0, self.y0, self.x0 + cols * self.cell_size, self.y0 + rows * self.cell_size)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = self.shape
        xs = self.x0 + (np.arange(cols) + 0.5) * self.cell_size
        ys = self.y0 + (np.arange(rows) + 0.5) * self.cell_size
        return np.meshgrid(xs, ys)

    def sample(self, x, y) -> np.ndarray:
        """Value at local points (nearest cell; points outside the grid take the nearest edge cell)."""
        rows, cols = self.shape
        col = np.clip(((np.asarray(x) - self.x0) // self.cell_size).astype(int), 0, cols - 1)
        row = np.clip(((np.asarray(y) - self.y0) // self.cell_size).astype(int), 0, rows - 1)
        return self.values[row, col]

    @staticmethod
    def uniform(bounds: tuple[float, float, float, float], value: float = 1.0, cell_size: float = 1.0) -> "ValueMap":
        x0, y0, x1, y1 = bounds
        cols = max(1, math.ceil((x1 - x0) / cell_size))
        rows = max(1, math.ceil((y1 - y0) / cell_size))
        return ValueMap(np.full((rows, cols), float(value)), cell_size, x0, y0)

    @staticmethod
    def gaussian_hotspots(
        bounds: tuple[float, float, float, float],
        cell_size: float,
        hotspots: Iterable[tuple[tuple[float, float], float, float]],
        background: float = 0.0,
        noise: float = 0.0,
        seed: int = 0,
    ) -> "ValueMap":
        """Sum of Gaussian bumps (centre, sigma, weight) over ``background``, clipped to [0, 1]."""
        x0, y0, x1, y1 = bounds
        cols = max(1, math.ceil((x1 - x0) / cell_size))
        rows = max(1, math.ceil((y1 - y0) / cell_size))
        xs = x0 + (np.arange(cols) + 0.5) * cell_size
        ys = y0 + (np.arange(rows) + 0.5) * cell_size
        gx, gy = np.meshgrid(xs, ys)
        v = np.full_like(gx, float(background))
        for (cx, cy), sigma, weight in hotspots:
            v += weight * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / (2.0 * sigma**2))
        if noise:
            v += np.random.default_rng(seed).uniform(-noise, noise, size=v.shape)
        return ValueMap(np.clip(v, 0.0, 1.0), cell_size, x0, y0)


@dataclass(frozen=True, slots=True)
class VehicleClass:
    """One kind of vehicle and the value class it serves."""

    name: str
    count: int
    detection_radius_nmi: float
    speed_kn: float = 3.0
    depth_m: float = 0.0  # below the surface (submarines); 0 for surface craft
    altitude_m: float = 0.0  # above the surface (boats: usually 0)
    endurance_nmi: float = math.inf
    dwell_s: float = 0.0
    firmware: str = "ardupilot"
    vehicle_type: str = "submarine"
    serves: str = "all"
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        key = f"vehicle_classes.{self.name}"
        check_name(self.name, "vehicle_classes.name")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise ScenarioError(f"count must be an integer >= 1, got {self.count!r}", key=f"{key}.count")
        _positive(self.detection_radius_nmi, f"{key}.detection_radius_nmi")
        _positive(self.speed_kn, f"{key}.speed_kn")
        if _finite(self.depth_m, f"{key}.depth_m") < 0:
            raise ScenarioError("depth_m must be >= 0 (metres below the surface)", key=f"{key}.depth_m")
        _finite(self.altitude_m, f"{key}.altitude_m")
        if self.depth_m and self.altitude_m:
            raise ScenarioError("give depth_m or altitude_m, not both", key=key)
        if not (isinstance(self.endurance_nmi, (int, float)) and not isinstance(self.endurance_nmi, bool)) or not (
            self.endurance_nmi > 0
        ):
            raise ScenarioError(f"endurance_nmi must be > 0, got {self.endurance_nmi!r}", key=f"{key}.endurance_nmi")
        if _finite(self.dwell_s, f"{key}.dwell_s") < 0:
            raise ScenarioError("dwell_s must be >= 0", key=f"{key}.dwell_s")
        if self.firmware not in FIRMWARES:
            raise ScenarioError(f"firmware must be one of {FIRMWARES}, got {self.firmware!r}", key=f"{key}.firmware")
        if self.vehicle_type not in VEHICLE_TYPES:
            raise ScenarioError(
                f"vehicle_type must be one of {tuple(VEHICLE_TYPES)}, got {self.vehicle_type!r}",
                key=f"{key}.vehicle_type",
            )
        if self.serves not in VALUE_CLASSES:
            raise ScenarioError(f"serves must be one of {VALUE_CLASSES}, got {self.serves!r}", key=f"{key}.serves")
        if self.names:
            if len(self.names) != self.count:
                raise ScenarioError(
                    f"names lists {len(self.names)} vehicles but count is {self.count}", key=f"{key}.names"
                )
            for n in self.names:
                check_name(n, f"{key}.names")

    def vehicle_names(self) -> tuple[str, ...]:
        return self.names or tuple(f"{self.name}{i + 1}" for i in range(self.count))

    @property
    def mav_type(self) -> int:
        return VEHICLE_TYPES[self.vehicle_type]


@dataclass(frozen=True, slots=True)
class Vehicle:
    """One vehicle of a class, with its start in local nmi."""

    name: str
    vehicle_class: VehicleClass
    start: tuple[float, float]

    @property
    def speed_kn(self) -> float:
        return self.vehicle_class.speed_kn


@dataclass(frozen=True, slots=True)
class PlannerParams:
    """Planner settings; defaults are the paper's Table 2 (irregular-area column)."""

    layout: str = "default"
    routing: str = "default"
    decomposition: str = "kmeans"
    objective: str = "time"  # minimise the longest mission time; "distance": the longest path
    poisson_candidates: int = 30  # Bridson's k
    poisson_grid_factor: float = 2.3  # Table 2
    voronoi_fill_max_iterations: int = 1000
    penalty_alpha: float = 5.0
    population: int = 120
    generations: int = 3000
    crossover_probability: float = 0.9
    mutation_probability: float = 0.2
    elite: int = 15
    local_search: bool = True
    layout_spacing: float = 1.0  # structured layout: 1 = fewest points; lower = more rows, shorter paths
    safety_margin_nmi: float = 0.25
    coverage_grid_nmi: float = 0.25
    min_coverage: float = 1.0
    time_limit_s: float | None = None

    def __post_init__(self) -> None:
        for name, allowed in (
            ("layout", LAYOUT_METHODS),
            ("routing", ROUTING_METHODS),
            ("decomposition", DECOMPOSITIONS),
            ("objective", OBJECTIVES),
        ):
            if getattr(self, name) not in allowed:
                raise ScenarioError(f"must be one of {allowed}, got {getattr(self, name)!r}", key=f"planner.{name}")
        for name in ("poisson_candidates", "voronoi_fill_max_iterations", "population", "generations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ScenarioError(f"must be an integer >= 1, got {v!r}", key=f"planner.{name}")
        if isinstance(self.elite, bool) or not isinstance(self.elite, int) or not (0 <= self.elite < self.population):
            raise ScenarioError(f"must be an integer in [0, population), got {self.elite!r}", key="planner.elite")
        for name in ("crossover_probability", "mutation_probability"):
            v = _finite(getattr(self, name), f"planner.{name}")
            if not 0 <= v <= 1:
                raise ScenarioError(f"must lie in [0, 1], got {v!r}", key=f"planner.{name}")
        if _finite(self.penalty_alpha, "planner.penalty_alpha") < 1:
            raise ScenarioError("must be >= 1", key="planner.penalty_alpha")
        _positive(self.poisson_grid_factor, "planner.poisson_grid_factor")
        v = _finite(self.layout_spacing, "planner.layout_spacing")
        if not 0 < v <= 1:
            raise ScenarioError(f"must lie in (0, 1], got {v!r}", key="planner.layout_spacing")
        if _finite(self.safety_margin_nmi, "planner.safety_margin_nmi") < 0:
            raise ScenarioError("must be >= 0", key="planner.safety_margin_nmi")
        v = _positive(self.coverage_grid_nmi, "planner.coverage_grid_nmi")
        if v > 0.25:
            raise ScenarioError("the coverage check grid must be at most 0.25 nmi", key="planner.coverage_grid_nmi")
        v = _finite(self.min_coverage, "planner.min_coverage")
        if not 0 < v <= 1:
            raise ScenarioError(f"must lie in (0, 1], got {v!r}", key="planner.min_coverage")
        if self.time_limit_s is not None:
            _positive(self.time_limit_s, "planner.time_limit_s")


@dataclass(frozen=True)
class Scenario:
    """A whole mission description.  Build it in Python or with :func:`load_scenario`."""

    name: str
    origin: GeoPoint
    area: SeaArea
    obstacles: tuple[Obstacle, ...]
    value_map: ValueMap
    vehicle_classes: tuple[VehicleClass, ...]
    starts: Mapping[str, tuple[float, float]] | tuple[float, float] = (0.0, 0.0)
    subregions: tuple[int, int] = (4, 4)
    return_to_start: bool = False
    end_action: str = "hold"
    planner: PlannerParams = field(default_factory=PlannerParams)
    seed: int = 0
    source: Path | None = None
    vehicles: tuple[Vehicle, ...] = field(init=False)

    def __post_init__(self) -> None:
        src = self.source
        try:
            self._validate()
        except ScenarioError as exc:
            if exc.file is None and src is not None:
                raise ScenarioError(exc.problem, file=src, key=exc.key) from None
            raise

    def _validate(self) -> None:
        check_name(self.name, "name")
        nx, ny = self.subregions
        for k, v in (("nx", nx), ("ny", ny)):
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 1000:
                raise ScenarioError(f"must be an integer in [1, 1000], got {v!r}", key=f"subregions.{k}")
        if self.end_action not in END_ACTIONS:
            raise ScenarioError(f"must be one of {END_ACTIONS}, got {self.end_action!r}", key="end_action")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ScenarioError(f"seed must be an integer >= 0, got {self.seed!r}", key="seed")
        area = self.area.polygon
        names = set()
        for i, obs in enumerate(self.obstacles):
            key = f"obstacles[{i}]"
            if obs.name in names:
                raise ScenarioError(f"two obstacles are named {obs.name!r}", key=key)
            names.add(obs.name)
            if not obs.polygon.intersects(area) or obs.polygon.intersection(area).area <= 1e-9:
                raise ScenarioError("the obstacle lies outside the sea area", key=key)
        water = self.water
        if water.is_empty or water.area <= 1e-6:
            raise ScenarioError("the obstacles cover the whole sea area: no open water is left", key="obstacles")
        if not self.vehicle_classes:
            raise ScenarioError("at least one vehicle class is needed", key="vehicle_classes")
        class_names = [c.name for c in self.vehicle_classes]
        if len(set(class_names)) != len(class_names):
            raise ScenarioError("two vehicle classes share a name", key="vehicle_classes")
        serves = [c.serves for c in self.vehicle_classes]
        if "all" in serves and len(serves) > 1:
            raise ScenarioError("a class that serves 'all' must be the only class", key="vehicle_classes")
        if len(serves) > 1 and sorted(set(serves)) != ["high", "low"]:
            raise ScenarioError(
                "with several classes, each value class (high, low) needs a class that serves it",
                key="vehicle_classes",
            )
        vehicles: list[Vehicle] = []
        seen: set[str] = set()
        for cls in self.vehicle_classes:
            for vname in cls.vehicle_names():
                if vname in seen:
                    raise ScenarioError(f"two vehicles are named {vname!r}", key=f"vehicle_classes.{cls.name}")
                seen.add(vname)
                vehicles.append(Vehicle(vname, cls, self._start_of(vname)))
        if isinstance(self.starts, Mapping):
            unknown = sorted(set(self.starts) - seen)
            if unknown:
                raise ScenarioError(f"no vehicle is named {unknown[0]!r}", key=f"start.vehicles.{unknown[0]}")
        for v in vehicles:
            p = shapely.Point(v.start)
            key = "start.position" if not isinstance(self.starts, Mapping) else f"start.vehicles.{v.name}"
            if not area.buffer(1e-9).covers(p):
                raise ScenarioError(f"the start {v.start} lies outside the sea area", key=key)
            for obs in self.obstacles:
                if obs.polygon.contains(p):
                    raise ScenarioError(f"the start {v.start} lies inside obstacle {obs.name!r}", key=key)
        object.__setattr__(self, "vehicles", tuple(vehicles))

    def _start_of(self, vehicle_name: str) -> tuple[float, float]:
        if isinstance(self.starts, Mapping):
            if vehicle_name not in self.starts:
                raise ScenarioError(f"no start is given for vehicle {vehicle_name!r}", key="start.vehicles")
            s = self.starts[vehicle_name]
        else:
            s = self.starts
        return (_finite(s[0], "start"), _finite(s[1], "start"))

    @property
    def frame(self) -> LocalFrame:
        return LocalFrame(self.origin)

    @property
    def water(self):
        """Open water: the sea area minus every obstacle (a shapely geometry)."""
        geom = self.area.polygon
        if self.obstacles:
            geom = geom.difference(shapely.union_all([o.polygon for o in self.obstacles]))
        return geom

    def vehicle(self, name: str) -> Vehicle:
        for v in self.vehicles:
            if v.name == name:
                return v
        raise KeyError(name)

    def with_fleet(self, vehicle_classes: Iterable[VehicleClass], starts=None) -> "Scenario":
        """A copy with another fleet (for re-planning after a vehicle drops out, say)."""
        classes = tuple(vehicle_classes)
        if starts is None and isinstance(self.starts, Mapping):
            names = {n for c in classes for n in c.vehicle_names()}
            starts = {k: v for k, v in self.starts.items() if k in names}
        return replace(self, vehicle_classes=classes, starts=self.starts if starts is None else starts)

    def summary(self) -> str:
        from .regions import classify_regions  # local import: regions depends on this module

        lines = [f"scenario {self.name}: origin {self.origin.lat:.6f}, {self.origin.lon:.6f}"]
        lines.append(
            f"  area {self.area.polygon.area:.1f} nmi^2 ({'circle' if self.area.circle else 'polygon'}), "
            f"open water {self.water.area:.1f} nmi^2, {len(self.obstacles)} obstacle(s)"
        )
        regions = classify_regions(self)
        for vc in ("high", "low"):
            geom = regions.water_of(vc)
            if not geom.is_empty:
                n = sum(1 for r in regions.cells if r.value_class == vc)
                lines.append(f"  {vc}-value water: {geom.area:.1f} nmi^2 in {n} sub-region(s)")
        for c in self.vehicle_classes:
            lines.append(
                f"  class {c.name}: {c.count} x r={c.detection_radius_nmi:g} nmi, {c.speed_kn:g} kn, "
                f"serves {c.serves}, {c.firmware}/{c.vehicle_type}: {', '.join(c.vehicle_names())}"
            )
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# TOML loading
# --------------------------------------------------------------------------------------------


class _Reader:
    """Takes keys out of one TOML table and complains about wrong, missing or unknown ones."""

    def __init__(self, table: Any, key: str, file: Path):
        if not isinstance(table, dict):
            raise ScenarioError(f"expected a table, got {type(table).__name__}", file=file, key=key or None)
        self.table = dict(table)
        self.key = key
        self.file = file

    def _k(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def err(self, name: str | None, problem: str) -> ScenarioError:
        return ScenarioError(problem, file=self.file, key=self._k(name) if name else (self.key or None))

    def has(self, name: str) -> bool:
        return name in self.table

    def take(self, name: str, kind, default: Any = ..., *, what: str | None = None):
        if name not in self.table:
            if default is ...:
                raise self.err(name, "missing key")
            return default
        value = self.table.pop(name)
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in kinds:
            raise self.err(name, f"expected {what or _kind_name(kinds)}, got a boolean")
        if not isinstance(value, kinds):
            raise self.err(name, f"expected {what or _kind_name(kinds)}, got {_type_name(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.err(name, f"{value!r} is not a finite number")
        return value

    def number(self, name: str, default: Any = ...) -> float:
        return self.take(name, float, default, what="a number")

    def point(self, name: str, default: Any = ...) -> tuple[float, float]:
        value = self.take(name, list, default, what="a pair of numbers [x, y]")
        if value is default:
            return value
        return _pair(value, self, name)

    def sub(self, name: str, default: Any = ...) -> "_Reader | None":
        value = self.take(name, dict, default, what="a table")
        if value is None:
            return None
        return _Reader(value, self._k(name), self.file)

    def done(self) -> None:
        if self.table:
            name = sorted(self.table)[0]
            raise self.err(name, "unknown key (a typo?)")


def _kind_name(kinds) -> str:
    names = {str: "a string", float: "a number", int: "an integer", bool: "true or false", list: "an array",
             dict: "a table"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _type_name(value: Any) -> str:
    return {str: "a string", int: "an integer", float: "a number", bool: "a boolean", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)


def _pair(value: Any, reader: _Reader, name: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise reader.err(name, "expected a pair of numbers [x, y]")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise reader.err(f"{name}[{i}]", f"expected a number, got {_type_name(v)}")
        if not math.isfinite(v):
            raise reader.err(f"{name}[{i}]", f"{v!r} is not a finite number")
        out.append(float(v))
    return (out[0], out[1])


def _vertices(value: Any, reader: _Reader, name: str) -> list[tuple[float, float]]:
    if not isinstance(value, list):
        raise reader.err(name, "expected an array of [x, y] pairs")
    return [_pair(v, reader, f"{name}[{i}]") for i, v in enumerate(value)]


def _latlon_to_local(pairs, frame: LocalFrame, reader: _Reader, name: str) -> list[tuple[float, float]]:
    for i, (lat, lon) in enumerate(pairs):
        if not -90 <= lat <= 90:
            raise reader.err(f"{name}[{i}][0]", f"latitude {lat!r} is outside [-90, 90]")
        if not -180 <= lon <= 180:
            raise reader.err(f"{name}[{i}][1]", f"longitude {lon!r} is outside [-180, 180]")
    lats = np.array([p[0] for p in pairs])
    lons = np.array([p[1] for p in pairs])
    x, y = frame.to_local(lons, lats)
    return list(zip(np.atleast_1d(x).tolist(), np.atleast_1d(y).tolist()))


def _shape(reader: _Reader, frame: LocalFrame, allow_circle: bool) -> tuple[list | None, Circle | None, str]:
    """Reads exactly one of polygon / polygon_latlon / circle from a table."""
    given = [k for k in ("polygon", "polygon_latlon", "circle") if reader.has(k)]
    if not allow_circle and "circle" in given:
        raise reader.err("circle", "obstacles must be polygons")
    if len(given) != 1:
        options = "polygon, polygon_latlon or circle" if allow_circle else "polygon or polygon_latlon"
        raise reader.err(None, f"give exactly one of {options}" + (f" (got {', '.join(given)})" if given else ""))
    kind = given[0]
    if kind == "circle":
        c = reader.sub("circle")
        center = c.point("center")
        radius = c.number("radius")
        c.done()
        if radius <= 0:
            raise c.err("radius", f"must be > 0, got {radius!r}")
        return None, Circle(center, radius), f"{reader._k('circle')}"
    raw = reader.take(kind, list, what="an array of pairs")
    pts = _vertices(raw, reader, kind)
    if kind == "polygon_latlon":
        pts = _latlon_to_local(pts, frame, reader, kind)
    return pts, None, reader._k(kind)


def _load_value_map(r: _Reader, area: SeaArea, base: Path, seed: int) -> ValueMap:
    bounds = tuple(area.polygon.bounds)
    cell = r.number("cell_size", None)
    origin = r.point("origin", None)
    given = [k for k in ("values", "file", "generator", "uniform") if r.has(k)]
    if len(given) != 1:
        raise r.err(None, "give exactly one of values, file, generator or uniform" + (f" (got {', '.join(given)})" if given else ""))
    kind = given[0]
    if kind != "generator" and cell is None:
        raise r.err("cell_size", "missing key")
    if cell is not None and cell <= 0:
        raise r.err("cell_size", f"must be > 0, got {cell!r}")
    x0, y0 = origin if origin is not None else (bounds[0], bounds[1])
    if kind == "uniform":
        value = r.number("uniform")
        if not 0 <= value <= 1:
            raise r.err("uniform", f"must lie in [0, 1], got {value!r}")
        vm = ValueMap.uniform((x0, y0, bounds[2], bounds[3]), value, cell)
    elif kind == "values":
        rows = r.take("values", list, what="an array of rows")
        if not rows or not all(isinstance(row, list) for row in rows):
            raise r.err("values", "expected a non-empty array of rows (row 0 at the south edge)")
        width = len(rows[0])
        for i, row in enumerate(rows):
            if len(row) != width:
                raise r.err(f"values[{i}]", f"row has {len(row)} values, row 0 has {width}")
            for j, v in enumerate(row):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise r.err(f"values[{i}][{j}]", f"expected a number, got {_type_name(v)}")
        arr = np.array(rows, dtype=float)
        vm = _value_map(arr, cell, x0, y0, r, "values")
    elif kind == "file":
        name = r.take("file", str)
        path = (base / name).resolve()
        if not path.is_file():
            raise r.err("file", f"value-map file {str(base / name)!r} does not exist")
        try:
            if path.suffix == ".npy":
                arr = np.load(path, allow_pickle=False)
            elif path.suffix == ".csv":
                arr = np.loadtxt(path, delimiter=",", ndmin=2)
            else:
                raise r.err("file", "the value-map file must be .npy or .csv")
        except ScenarioError:
            raise
        except Exception as exc:  # numpy's own parse errors: report them as the user's
            raise r.err("file", f"cannot read {str(base / name)!r}: {exc}") from None
        if arr.ndim != 2:
            raise r.err("file", f"the value map must be a 2-D grid, got shape {arr.shape}")
        vm = _value_map(np.asarray(arr, dtype=float), cell, x0, y0, r, "file")
    else:
        g = r.sub("generator")
        kind_name = g.take("kind", str)
        if kind_name != "gaussian":
            raise g.err("kind", f"unknown generator {kind_name!r} (known: 'gaussian')")
        gcell = cell if cell is not None else 1.0
        background = g.number("background", 0.0)
        noise = g.number("noise", 0.0)
        gseed = g.take("seed", int, seed)
        spots_raw = g.take("hotspots", list, what="an array of tables")
        spots = []
        for i, s in enumerate(spots_raw):
            sr = _Reader(s, f"{g._k('hotspots')}[{i}]", r.file)
            center = sr.point("center")
            sigma = sr.number("sigma")
            weight = sr.number("weight", 1.0)
            sr.done()
            if sigma <= 0:
                raise sr.err("sigma", f"must be > 0, got {sigma!r}")
            spots.append((center, sigma, weight))
        g.done()
        vm = ValueMap.gaussian_hotspots((x0, y0, bounds[2], bounds[3]), gcell, spots, background, noise, gseed)
    r.done()
    bx0, by0, bx1, by1 = vm.bounds
    tol = 1e-6
    if bx0 > bounds[0] + tol or by0 > bounds[1] + tol or bx1 < bounds[2] - tol or by1 < bounds[3] - tol:
        raise r.err(
            None,
            f"the value map (shape {vm.shape}, cell {vm.cell_size:g} nmi) spans x {bx0:g}..{bx1:g}, "
            f"y {by0:g}..{by1:g} but the area spans x {bounds[0]:g}..{bounds[2]:g}, y {bounds[1]:g}..{bounds[3]:g}",
        )
    return vm


def _value_map(arr: np.ndarray, cell: float, x0: float, y0: float, r: _Reader, key: str) -> ValueMap:
    if not np.all(np.isfinite(arr)):
        raise r.err(key, "the value map holds NaN or infinite values")
    if arr.size and (arr.min() < 0 or arr.max() > 1):
        raise r.err(key, f"values must lie in [0, 1], found [{arr.min():g}, {arr.max():g}]")
    return ValueMap(arr, cell, x0, y0)


_CLASS_KEYS = {
    "count": (int, ...),
    "detection_radius_nmi": (float, ...),
    "speed_kn": (float, 3.0),
    "depth_m": (float, 0.0),
    "altitude_m": (float, 0.0),
    "endurance_nmi": (float, math.inf),
    "dwell_s": (float, 0.0),
    "firmware": (str, "ardupilot"),
    "vehicle_type": (str, "submarine"),
    "serves": (str, "all"),
}


def _load_class(raw: Any, i: int, file: Path) -> VehicleClass:
    r = _Reader(raw, f"vehicle_classes[{i}]", file)
    name = r.take("name", str)
    try:
        check_name(name, "")
    except ScenarioError as exc:
        raise r.err("name", exc.problem) from None
    r.key = f"vehicle_classes.{name}"
    kw: dict[str, Any] = {}
    for k, (kind, default) in _CLASS_KEYS.items():
        kw[k] = r.take(k, kind, default)
    names = r.take("names", list, None, what="an array of names")
    if names is not None:
        for j, n in enumerate(names):
            if not isinstance(n, str):
                raise r.err(f"names[{j}]", f"expected a string, got {_type_name(n)}")
        kw["names"] = tuple(names)
    r.done()
    try:
        return VehicleClass(name=name, **kw)
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, file=file, key=exc.key) from None


_PLANNER_KINDS = {
    "layout": str, "routing": str, "decomposition": str, "objective": str,
    "poisson_candidates": int, "poisson_grid_factor": float, "voronoi_fill_max_iterations": int,
    "penalty_alpha": float, "population": int, "generations": int,
    "crossover_probability": float, "mutation_probability": float, "elite": int,
    "local_search": bool, "layout_spacing": float, "safety_margin_nmi": float,
    "coverage_grid_nmi": float, "min_coverage": float, "time_limit_s": float,
}


def _load_planner(r: _Reader | None, file: Path) -> PlannerParams:
    if r is None:
        return PlannerParams()
    kw = {}
    for k, kind in _PLANNER_KINDS.items():
        if r.has(k):
            kw[k] = r.take(k, kind)
    r.done()
    try:
        return PlannerParams(**kw)
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, file=file, key=exc.key) from None


def load_scenario(path: str | Path) -> Scenario:
    """Reads and validates a scenario TOML file.  Raises :class:`ScenarioError` on any mistake."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError("file not found", file=path) from None
    except IsADirectoryError:
        raise ScenarioError("is a directory, not a scenario file", file=path) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=path) from None
    except OSError as exc:
        raise ScenarioError(f"cannot read: {exc.strerror}", file=path) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"TOML syntax error: {exc}", file=path) from None
    return scenario_from_dict(data, path)


def scenario_from_dict(data: Mapping[str, Any], path: str | Path = "<scenario>") -> Scenario:
    """Builds a scenario from the parsed TOML tables (the same keys as the file)."""
    file = Path(path)
    r = _Reader(dict(data), "", file)
    name = r.take("name", str, file.stem if file.suffix else "scenario")
    try:
        check_name(name, "name")
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, file=file, key="name") from None
    seed = r.take("seed", int, 0)
    if seed < 0:
        raise r.err("seed", f"must be >= 0, got {seed}")
    o = r.sub("origin")
    lat = o.number("lat")
    lon = o.number("lon")
    o.done()
    if not -90 <= lat <= 90:
        raise o.err("lat", f"latitude {lat!r} is outside [-90, 90]")
    if not -180 <= lon <= 180:
        raise o.err("lon", f"longitude {lon!r} is outside [-180, 180]")
    origin = GeoPoint(lat, lon)
    frame = LocalFrame(origin)

    a = r.sub("area")
    pts, circle, akey = _shape(a, frame, allow_circle=True)
    a.done()
    try:
        area = SeaArea.from_circle(circle.center, circle.radius) if circle else SeaArea.from_vertices(pts, akey)
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, file=file, key=exc.key) from None

    obstacles = []
    for i, raw in enumerate(r.take("obstacles", list, [], what="an array of tables ([[obstacles]])")):
        orr = _Reader(raw, f"obstacles[{i}]", file)
        oname = orr.take("name", str, f"obstacle{i + 1}")
        opts, _, okey = _shape(orr, frame, allow_circle=False)
        orr.done()
        try:
            check_name(oname, "")
            obstacles.append(Obstacle(oname, _polygon(opts, okey)))
        except ScenarioError as exc:
            raise ScenarioError(exc.problem, file=file, key=exc.key or f"obstacles[{i}].name") from None

    vm_reader = r.sub("value_map", None)
    if vm_reader is None:
        value_map = ValueMap.uniform(tuple(area.polygon.bounds), 1.0, 1.0)
    else:
        value_map = _load_value_map(vm_reader, area, file.parent, seed)

    sub = r.sub("subregions", None)
    subregions = (4, 4)
    if sub is not None:
        subregions = (sub.take("nx", int), sub.take("ny", int))
        sub.done()

    classes_raw = r.take("vehicle_classes", list, what="an array of tables ([[vehicle_classes]])")
    classes = tuple(_load_class(c, i, file) for i, c in enumerate(classes_raw))

    st = r.sub("start", None)
    starts: Any = (0.0, 0.0)
    return_to_start = False
    end_action = "hold"
    if st is not None:
        return_to_start = st.take("return", bool, False)
        end_action = st.take("end_action", str, "return" if return_to_start else "hold")
        given = [k for k in ("position", "latlon", "vehicles") if st.has(k)]
        if len(given) != 1:
            raise st.err(None, "give exactly one of position, latlon or vehicles")
        if given[0] == "position":
            starts = st.point("position")
        elif given[0] == "latlon":
            ll = st.point("latlon")
            starts = tuple(_latlon_to_local([ll], frame, st, "latlon")[0])
        else:
            vr = st.sub("vehicles")
            starts = {}
            for vname in list(vr.table):
                starts[vname] = vr.point(vname)
            vr.done()
        st.done()

    planner = _load_planner(r.sub("planner", None), file)
    r.done()
    try:
        return Scenario(
            name=name,
            origin=origin,
            area=area,
            obstacles=tuple(obstacles),
            value_map=value_map,
            vehicle_classes=classes,
            starts=starts,
            subregions=subregions,
            return_to_start=return_to_start,
            end_action=end_action,
            planner=planner,
            seed=seed,
            source=file,
        )
    except ScenarioError as exc:
        if exc.file is None:
            raise ScenarioError(exc.problem, file=file, key=exc.key) from None
        raise

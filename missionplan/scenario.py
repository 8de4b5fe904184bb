"""The scenario: sea area, obstacles, search-value map, fleet and planner settings.

A scenario is a tree of frozen dataclasses.  :func:`load_scenario` reads one
from a TOML file and validates every key; a script can build the same objects
directly (every class validates itself in ``__post_init__``).

Local coordinates are nautical miles, x east and y north of ``origin``.

The file (every key is checked; unknown keys are refused as typos)::

    name = "irregular"            # optional (default: the file's stem); letters, digits, - and _
    seed = 1                      # optional, >= 0
    [origin]                      # lat, lon in degrees (WGS84)
    [area]                        # exactly one of: polygon = [[x, y], ...] | polygon_latlon = [[lat, lon], ...]
                                  #                 | circle = { center = [x, y], radius = r }
    [[obstacles]]                 # optional, repeated: name, and polygon or polygon_latlon
    [value_map]                   # optional (default: uniform 1.0 on 1-nmi cells); cell_size, origin = [x0, y0]
                                  # and one of: values = [[...], ...] (row 0 south) | file = "v.npy" or "v.csv"
                                  # | uniform = v | [value_map.generator] kind = "gaussian", background, noise,
                                  #   seed, [[value_map.generator.hotspots]] center, sigma, weight
    [subregions]                  # optional: nx, ny (default 4 x 4)
    [[vehicle_classes]]           # name, count, detection_radius_nmi; optional speed_kn, depth_m, altitude_m,
                                  # endurance_nmi, dwell_s, firmware, vehicle_type, serves, names = [...],
                                  # stands_in_for = [...] (classes whose water it may search once none of
                                  # their vehicles is left; its radius must be at least theirs),
                                  # max_mission_items, max_fence_vertices (what the vehicles hold, when
                                  # not the firmware's usual: missionplan/capacity.py; 0 fence: none)
    [start]                       # one of: position = [x, y] | latlon = [lat, lon] | vehicles = { name = [x, y] }
                                  # optional: return = bool, end_action = "hold" | "return" | "surface"
    [planner]                     # optional: PlannerParams fields (defaults: the paper's Table 2)

From charts (see :mod:`missionplan.charts.tables`; paths relative to this file)::

    [area] file = "area.gpkg"     # a polygon layer (layer = ..., where = {attr = value}) or a .plan geofence
    [land] file = "land.shp"      # land polygons: the land within the area becomes obstacles
    [[obstacles]] file = "x.kml"  # chart polygons as obstacles
    [value_map] file = "v.tif"    # also a georeferenced grid: .tif, .nc, or a .csv with lat, lon columns
    [bathymetry] file = "g.nc"    # water shallower than a class's depth_m + clearance_m is no-go for it

Limits: everything within 600 nmi of the origin, at most 4 000 000 value-map cells and 254
vehicles; one class serving "all", or classes serving "high" and "low"; speeds and radii as in
missionplan/limits.py, whose other limits (points, vertices, memory) missionplan.preflight checks.
"""

from __future__ import annotations

import functools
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

from .errors import InternalError, ScenarioError, missing_key, near_miss, read_user_text, spelling_hint, unknown_key
from .frame import GeoPoint, LocalFrame
from .frozen import FrozenMap
from .regions import classify_regions
from .limits import MAX_DETECTION_RADIUS_NMI, MAX_SPEED_KN, MIN_SPEED_KN

# Names become file names: a letter or digit first (so a name never reads as a command-line
# option), then letters, digits, '-' and '_'.  fullmatch: '$' alone would accept a trailing newline.
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
# Device names Windows will not create as files, whatever the extension.
RESERVED_NAMES = frozenset(
    ["con", "prn", "aux", "nul"] + [f"com{i}" for i in range(10)] + [f"lpt{i}" for i in range(10)]
)
CIRCLE_SEGMENTS = 256

# Everything must lie within this distance of the origin.  The azimuthal equidistant frame
# stretches distances across the frame by about rho^2 / (6 R^2): 0.5% at 600 nmi from the origin.
MAX_FRAME_RADIUS_NMI = 600.0
# A value map larger than this is a mistake (a cell size in metres, say), not a plan.
MAX_VALUE_CELLS = 4_000_000
# Files larger than these are refused before they are read: 4,000,000 values at 32 characters
# each, and a scenario with such a map inline (or polygons of the limits' vertices) at 16.
MAX_VALUE_FILE_BYTES = 32 * MAX_VALUE_CELLS
MAX_SCENARIO_FILE_BYTES = 16 * MAX_VALUE_CELLS
# Every vehicle needs its own MAVLink system id (1..254; 255 is the ground station's by convention).
MAX_VEHICLES = 254
MAX_DEPTH_M = 11_000.0  # deeper than any ocean
MAX_ALTITUDE_M = 10_000.0
MAX_DWELL_S = 86_400.0

FIRMWARES = ("ardupilot", "px4")
# MAV_TYPE names in lower case (MAV_TYPE_SURFACE_BOAT -> surface_boat), as sitl-mocks --mav-type spells them.
VEHICLE_TYPES = {"submarine": 12, "surface_boat": 11, "ground_rover": 10, "generic": 0}
VALUE_CLASSES = ("high", "low", "all")
END_ACTIONS = ("hold", "return", "surface")
LAYOUT_METHODS = ("default", "paper", "baseline")
ROUTING_METHODS = ("default", "paper")
DECOMPOSITIONS = ("auto", "kmeans", "joint")
OBJECTIVES = ("time", "distance")


def check_name(name: object, key: str) -> str:
    """Names become file names: letters, digits, '-' and '_' only (a letter or digit first)."""
    if not isinstance(name, str) or not SAFE_NAME.fullmatch(name):
        raise ScenarioError(
            f"{name!r} is not a safe name (use 1-64 letters, digits, '-' or '_', starting with a letter or digit)",
            key=key,
        )
    if name.lower() in RESERVED_NAMES:
        raise ScenarioError(f"{name!r} is a reserved device name on Windows; choose another", key=key)
    return name


def _finite(value: float, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"expected a number, got {type(value).__name__}", key=key)
    try:
        v = float(value)
    except OverflowError:  # a Python int beyond float range
        raise ScenarioError("the number is too large", key=key) from None
    if not math.isfinite(v):
        raise ScenarioError(f"{value!r} is not a finite number", key=key)
    return v


def _positive(value: float, key: str) -> float:
    v = _finite(value, key)
    if v <= 0:
        raise ScenarioError(f"must be > 0, got {value!r}", key=key)
    return v


def _in_range(value: float, key: str, low: float, high: float) -> float:
    v = _finite(value, key)
    if not low <= v <= high:
        raise ScenarioError(f"must lie in [{low:g}, {high:g}], got {value!r}", key=key)
    return v


_set = object.__setattr__  # normalises a field of a frozen dataclass in __post_init__


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _xy(value: object, key: str) -> tuple[float, float]:
    """A pair of finite numbers (from Python: a list, tuple or array of two)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ScenarioError(f"expected a pair of numbers (x, y), got {value!r}", key=key)
    return (_finite(value[0], f"{key}[0]"), _finite(value[1], f"{key}[1]"))


def latlon_to_local(origin: GeoPoint | LocalFrame, points: Iterable[Iterable[float]],
                    key: str) -> list[tuple[float, float]]:
    """(lat, lon) pairs in degrees -> local (x, y) nmi in the frame of ``origin``.

    A swapped pair is refused, not moved: a latitude beyond +-90 that would be a valid longitude,
    or points beyond the frame's reach that would lie near the origin the other way round, are
    reported as swapped.
    """
    frame = origin if isinstance(origin, LocalFrame) else LocalFrame(origin)
    try:
        raw = list(points)
    except TypeError:
        raise ScenarioError("expected a sequence of [lat, lon] pairs", key=key) from None
    pairs = []
    for i, p in enumerate(raw):
        if isinstance(p, np.ndarray):
            p = p.tolist()
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise ScenarioError(f"expected a pair of numbers [lat, lon], got {p!r}", key=f"{key}[{i}]")
        lat, lon = _finite(p[0], f"{key}[{i}][0]"), _finite(p[1], f"{key}[{i}][1]")
        swapped = " (lat and lon swapped? give [lat, lon] pairs)" if abs(lon) <= 90 and abs(lat) <= 180 else ""
        if not -90 <= lat <= 90:
            raise ScenarioError(f"latitude {p[0]!r} is outside [-90, 90]{swapped}", key=f"{key}[{i}][0]")
        if not -180 <= lon <= 180:
            raise ScenarioError(f"longitude {p[1]!r} is outside [-180, 180]", key=f"{key}[{i}][1]")
        pairs.append((lat, lon))
    if not pairs:
        return []
    lats = np.array([p[0] for p in pairs])
    lons = np.array([p[1] for p in pairs])
    x, y = (np.atleast_1d(c) for c in frame.to_local(lat=lats, lon=lons))
    if np.max(np.hypot(x, y)) > MAX_FRAME_RADIUS_NMI and np.all(np.abs(lons) <= 90):
        sx, sy = (np.atleast_1d(c) for c in frame.to_local(lat=lons, lon=lats))
        if np.max(np.hypot(sx, sy)) <= MAX_FRAME_RADIUS_NMI:
            o = frame.origin
            raise ScenarioError(
                f"these points lie {np.max(np.hypot(x, y)):.4g} nmi from the origin ({o.lat:g}, {o.lon:g}) but "
                "would lie near it with lat and lon swapped: give [lat, lon] pairs", key=key)
    return list(zip(x.tolist(), y.tolist()))


def _polygon(vertices: Iterable[Iterable[float]], key: str) -> Polygon:
    try:
        raw = list(vertices)
    except TypeError:
        raise ScenarioError("expected a sequence of (x, y) vertices", key=key) from None
    pts = [_xy(p, f"{key}[{i}]") for i, p in enumerate(raw)]
    if len(pts) >= 2 and pts[0] == pts[-1]:
        pts = pts[:-1]
    if len(pts) < 3:
        raise ScenarioError(f"a polygon needs at least 3 vertices, got {len(pts)}", key=key)
    far = max(math.hypot(x, y) for x, y in pts)
    if far > MAX_FRAME_RADIUS_NMI:
        raise ScenarioError(
            f"a vertex lies {far:.4g} nmi from the origin; keep everything within {MAX_FRAME_RADIUS_NMI:g} nmi "
            "(put the origin near the area)",
            key=key,
        )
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
        object.__setattr__(self, "center", _xy(self.center, "area.circle.center"))
        object.__setattr__(self, "radius", _positive(self.radius, "area.circle.radius"))
        far = math.hypot(*self.center) + self.radius
        if far > MAX_FRAME_RADIUS_NMI:
            raise ScenarioError(
                f"the circle reaches {far:.4g} nmi from the origin; keep everything within "
                f"{MAX_FRAME_RADIUS_NMI:g} nmi (put the origin near the area)",
                key="area.circle",
            )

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

    def __post_init__(self) -> None:
        if not isinstance(self.polygon, Polygon) or self.polygon.is_empty:
            raise ScenarioError("the sea area must be a non-empty shapely Polygon", key="area")
        if self.circle is not None and not isinstance(self.circle, Circle):
            raise ScenarioError("circle must be a Circle or None", key="area.circle")

    @staticmethod
    def from_vertices(vertices: Iterable[Iterable[float]], key: str = "area.polygon") -> "SeaArea":
        """The area from local (x, y) vertices in nmi (the TOML's ``polygon``)."""
        return SeaArea(_polygon(vertices, key))

    @staticmethod
    def from_latlon(origin: GeoPoint | LocalFrame, vertices: Iterable[Iterable[float]],
                    key: str = "area.polygon_latlon") -> "SeaArea":
        """The area from (lat, lon) vertices in degrees (the TOML's ``polygon_latlon``), placed in
        the local frame of ``origin``, which must be the scenario's origin."""
        return SeaArea(_polygon(latlon_to_local(origin, vertices, key), key))

    @staticmethod
    def from_circle(center: tuple[float, float], radius: float) -> "SeaArea":
        c = Circle(center, radius)
        return SeaArea(c.polygon(), c)


@dataclass(frozen=True, slots=True)
class Obstacle:
    name: str
    polygon: Polygon

    def __post_init__(self) -> None:
        check_name(self.name, "obstacles.name")
        if not isinstance(self.polygon, Polygon) or self.polygon.is_empty:
            raise ScenarioError("an obstacle must be a non-empty shapely Polygon", key=f"obstacles.{self.name}")

    @staticmethod
    def from_vertices(name: str, vertices: Iterable[Iterable[float]], key: str = "obstacles.polygon") -> "Obstacle":
        """The obstacle from local (x, y) vertices in nmi (the TOML's ``polygon``)."""
        return Obstacle(name, _polygon(vertices, key))

    @staticmethod
    def from_latlon(name: str, origin: GeoPoint | LocalFrame, vertices: Iterable[Iterable[float]],
                    key: str = "obstacles.polygon_latlon") -> "Obstacle":
        """The obstacle from (lat, lon) vertices in degrees (the TOML's ``polygon_latlon``), placed in
        the local frame of ``origin``, which must be the scenario's origin."""
        return Obstacle(name, _polygon(latlon_to_local(origin, vertices, key), key))


def _grid_shape(bounds: tuple[float, float, float, float], cell_size: float) -> tuple[int, int]:
    """(rows, cols) of a grid of ``cell_size`` cells from (x0, y0) that reaches (x1, y1)."""
    x0, y0, x1, y1 = (_finite(b, "value_map") for b in bounds)
    cell = _positive(cell_size, "value_map.cell_size")
    cols_f = max(1.0, (x1 - x0) / cell)  # floats first: the ratio can overflow to inf
    rows_f = max(1.0, (y1 - y0) / cell)
    if not rows_f * cols_f <= MAX_VALUE_CELLS * (1 + 1e-9):
        raise ScenarioError(
            f"a {cell:g}-nmi grid over this area has about {rows_f:.3g} x {cols_f:.3g} cells, more than "
            f"{MAX_VALUE_CELLS}; use a larger cell_size",
            key="value_map.cell_size",
        )
    return math.ceil(rows_f), math.ceil(cols_f)


@dataclass(frozen=True, eq=False)
class ValueMap:
    """Search values in [0, 1] on a grid: ``values[row, col]``, row 0 at the south edge.

    Cell (row, col) covers x in [x0 + col*cell, x0 + (col+1)*cell) and
    y in [y0 + row*cell, y0 + (row+1)*cell).  Two maps are equal when their grids and values are.
    """

    values: np.ndarray
    cell_size: float
    x0: float
    y0: float

    def __post_init__(self) -> None:
        try:
            v = np.array(self.values, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ScenarioError(f"the value map must be a 2-D grid of numbers ({exc})", key="value_map") from None
        if v.ndim != 2 or v.shape[0] < 1 or v.shape[1] < 1:
            raise ScenarioError(f"the value map must be a 2-D grid, got shape {v.shape}", key="value_map")
        if v.size > MAX_VALUE_CELLS:
            raise ScenarioError(f"the value map has {v.size} cells, more than {MAX_VALUE_CELLS}", key="value_map")
        if not np.all(np.isfinite(v)):
            raise ScenarioError("the value map holds NaN or infinite values", key="value_map")
        if v.min() < 0 or v.max() > 1:
            raise ScenarioError(
                f"values must lie in [0, 1], found [{v.min():g}, {v.max():g}]", key="value_map"
            )
        v.setflags(write=False)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "cell_size", _positive(self.cell_size, "value_map.cell_size"))
        object.__setattr__(self, "x0", _finite(self.x0, "value_map.origin[0]"))
        object.__setattr__(self, "y0", _finite(self.y0, "value_map.origin[1]"))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ValueMap):
            return NotImplemented
        return (self.cell_size, self.x0, self.y0) == (other.cell_size, other.x0, other.y0) and bool(
            np.array_equal(self.values, other.values)
        )

    def __hash__(self) -> int:
        return hash((self.shape, self.cell_size, self.x0, self.y0, self.values.tobytes()))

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
        rows, cols = _grid_shape(bounds, cell_size)
        return ValueMap(np.full((rows, cols), _in_range(value, "value_map.uniform", 0.0, 1.0)), cell_size,
                        bounds[0], bounds[1])

    @staticmethod
    def gaussian_hotspots(
        bounds: tuple[float, float, float, float],
        cell_size: float,
        hotspots: Iterable[tuple[tuple[float, float], float, float]],
        background: float = 0.0,
        noise: float = 0.0,
        seed: int = 0,
    ) -> "ValueMap":
        """Sum of Gaussian bumps (centre, sigma, weight) over ``background``, clipped to [0, 1].

        ``noise`` adds uniform noise in [-noise, noise] drawn from a generator seeded with ``seed``.
        """
        key = "value_map.generator"
        rows, cols = _grid_shape(bounds, cell_size)
        x0, y0 = float(bounds[0]), float(bounds[1])
        background = _finite(background, f"{key}.background")
        if _finite(noise, f"{key}.noise") < 0:
            raise ScenarioError(f"must be >= 0, got {noise!r}", key=f"{key}.noise")
        if not _is_int(seed) or seed < 0:
            raise ScenarioError(f"must be an integer >= 0, got {seed!r}", key=f"{key}.seed")
        xs = x0 + (np.arange(cols) + 0.5) * cell_size
        ys = y0 + (np.arange(rows) + 0.5) * cell_size
        gx, gy = np.meshgrid(xs, ys)
        v = np.full_like(gx, background)
        for i, spot in enumerate(hotspots):
            hkey = f"{key}.hotspots[{i}]"
            try:
                centre, sigma, weight = spot
            except (TypeError, ValueError):
                raise ScenarioError("expected (center, sigma, weight)", key=hkey) from None
            cx, cy = _xy(centre, f"{hkey}.center")
            sigma = _positive(sigma, f"{hkey}.sigma")
            weight = _finite(weight, f"{hkey}.weight")
            two_var = 2.0 * sigma * sigma  # float product: overflows to inf, never raises
            if two_var == 0.0:
                raise ScenarioError(f"sigma {sigma!r} is too small", key=f"{hkey}.sigma")
            with np.errstate(over="ignore", under="ignore"):
                v += weight * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / two_var)
        if noise:
            v += np.random.default_rng(seed).uniform(-noise, noise, size=v.shape)
        if not np.all(np.isfinite(v)):
            raise ScenarioError("the hotspots' weights overflow (use weights in [-1, 1])", key=key)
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
    stands_in_for: tuple[str, ...] = ()  # classes whose water this one may search when none of theirs is left
    # What the vehicles hold, when not the firmware's usual (missionplan.capacity): the largest
    # MISSION_COUNT they take (ArduPilot: home included) and fence items (0: plan no geofence).
    max_mission_items: int | None = None
    max_fence_vertices: int | None = None

    def __post_init__(self) -> None:
        check_name(self.name, "vehicle_classes.name")
        key = f"vehicle_classes.{self.name}"
        if not _is_int(self.count) or not 1 <= self.count <= MAX_VEHICLES:
            raise ScenarioError(
                f"count must be an integer in [1, {MAX_VEHICLES}], got {self.count!r}", key=f"{key}.count"
            )
        _set(self, "count", int(self.count))
        _set(self, "detection_radius_nmi", _positive(self.detection_radius_nmi, f"{key}.detection_radius_nmi"))
        if self.detection_radius_nmi > MAX_DETECTION_RADIUS_NMI:
            raise ScenarioError(
                f"{self.detection_radius_nmi:g} nmi is wider than anything the plan can hold (everything lies within "
                f"{MAX_FRAME_RADIUS_NMI:g} nmi of the origin); at most {MAX_DETECTION_RADIUS_NMI:g} (a unit mistake?)",
                key=f"{key}.detection_radius_nmi")
        _set(self, "speed_kn", _positive(self.speed_kn, f"{key}.speed_kn"))
        if not MIN_SPEED_KN <= self.speed_kn <= MAX_SPEED_KN:
            raise ScenarioError(f"{self.speed_kn:g} kn is outside [{MIN_SPEED_KN:g}, {MAX_SPEED_KN:g}] kn, the speeds "
                                "the planner's times hold for", key=f"{key}.speed_kn")
        _set(self, "depth_m", _in_range(self.depth_m, f"{key}.depth_m", 0.0, MAX_DEPTH_M))
        _set(self, "altitude_m", _in_range(self.altitude_m, f"{key}.altitude_m", -MAX_ALTITUDE_M, MAX_ALTITUDE_M))
        if self.depth_m and self.altitude_m:
            raise ScenarioError("give depth_m or altitude_m, not both", key=key)
        # Endurance may be infinite (no limit); NaN and values <= 0 are refused.
        if isinstance(self.endurance_nmi, bool) or not isinstance(self.endurance_nmi, (int, float, np.number)) or not (
            self.endurance_nmi > 0
        ):
            raise ScenarioError(f"endurance_nmi must be > 0, got {self.endurance_nmi!r}", key=f"{key}.endurance_nmi")
        _set(self, "endurance_nmi", float(self.endurance_nmi))
        _set(self, "dwell_s", _in_range(self.dwell_s, f"{key}.dwell_s", 0.0, MAX_DWELL_S))
        for name, allowed in (("firmware", FIRMWARES), ("vehicle_type", tuple(VEHICLE_TYPES)), ("serves", VALUE_CLASSES)):
            value = getattr(self, name)
            if not isinstance(value, str) or value not in allowed:
                raise ScenarioError(f"{name} must be one of {allowed}, got {value!r}{spelling_hint(value, allowed)}",
                                    key=f"{key}.{name}")
        if isinstance(self.names, str):
            raise ScenarioError("names must be a sequence of names, not one string", key=f"{key}.names")
        try:
            _set(self, "names", tuple(self.names))
        except TypeError:
            raise ScenarioError(f"names must be a sequence of names, got {self.names!r}", key=f"{key}.names") from None
        if self.names:
            if len(self.names) != self.count:
                raise ScenarioError(
                    f"names lists {len(self.names)} vehicles but count is {self.count}", key=f"{key}.names"
                )
            for n in self.names:
                check_name(n, f"{key}.names")
        if isinstance(self.stands_in_for, str):
            raise ScenarioError("stands_in_for must be a sequence of class names, not one string",
                                key=f"{key}.stands_in_for")
        try:
            _set(self, "stands_in_for", tuple(self.stands_in_for))
        except TypeError:
            raise ScenarioError(f"stands_in_for must be a sequence of class names, got {self.stands_in_for!r}",
                                key=f"{key}.stands_in_for") from None
        for n in self.stands_in_for:
            check_name(n, f"{key}.stands_in_for")
        for name, low in (("max_mission_items", 1), ("max_fence_vertices", 0)):
            v = getattr(self, name)
            if v is not None and (not _is_int(v) or not low <= v <= 65535):
                raise ScenarioError(f"must be an integer in [{low}, 65535] (MAVLink counts items with 16 bits), "
                                    f"got {v!r}", key=f"{key}.{name}")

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
    # auto: the paper's k-means clusters with routing="paper"; with the default routing the GA shares
    # each class's points among its vehicles itself ("joint"), which balances loads better.
    decomposition: str = "auto"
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
    layout_spacing: float = 1.0  # structured layout: 1 = fewest points; lower = fewer, wider rows: more points, shorter paths
    safety_margin_nmi: float = 0.25
    coverage_grid_nmi: float = 0.25
    min_coverage: float = 1.0
    time_limit_s: float | None = None
    # Independent starts of the router (seeds derived from the plan's seed); each sub-problem keeps
    # its best.  Several run on local processes, or on a Dask cluster (missionplan.executors).
    restarts: int = 1
    # The default method may leave a vehicle at its start, with no points, when that shortens the
    # longest mission (many vehicles, few points, own starts); true: every vehicle gets at least one.
    # The paper's method gives every vehicle a point, as published.
    use_every_vehicle: bool = False

    def __post_init__(self) -> None:
        for name, allowed in (
            ("layout", LAYOUT_METHODS),
            ("routing", ROUTING_METHODS),
            ("decomposition", DECOMPOSITIONS),
            ("objective", OBJECTIVES),
        ):
            if getattr(self, name) not in allowed:
                value = getattr(self, name)
                raise ScenarioError(f"must be one of {allowed}, got {value!r}{spelling_hint(value, allowed)}",
                                    key=f"planner.{name}")
        # Upper limits keep a typo (an extra zero or six) from exhausting memory later in the planner.
        for name, most in (("poisson_candidates", 1000), ("voronoi_fill_max_iterations", 10**7),
                           ("population", 100_000), ("generations", 10**7), ("restarts", 1000)):
            v = getattr(self, name)
            if not _is_int(v) or not 1 <= v <= most:
                raise ScenarioError(f"must be an integer in [1, {most}], got {v!r}", key=f"planner.{name}")
        if not _is_int(self.elite) or not (0 <= self.elite < self.population):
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
        for name in ("local_search", "use_every_vehicle"):
            if not isinstance(getattr(self, name), bool):
                raise ScenarioError(f"must be true or false, got {getattr(self, name)!r}", key=f"planner.{name}")


def with_restarts(params: PlannerParams, restarts: int, key: str = "--restarts") -> PlannerParams:
    """``params`` with ``restarts`` starts (a command-line override, refused under its own name)."""
    try:
        return replace(params, restarts=restarts)
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, key=key) from None


def _check_reach(geom, key: str) -> None:
    """Refuses geometry farther from the origin than the local frame is good for."""
    xy = shapely.get_coordinates(geom)
    far = float(np.max(np.hypot(xy[:, 0], xy[:, 1]))) if len(xy) else 0.0
    if not far <= MAX_FRAME_RADIUS_NMI * (1 + 1e-3):  # a little slack: a circle's polygon is circumscribed
        raise ScenarioError(
            f"reaches {far:.4g} nmi from the origin; keep everything within {MAX_FRAME_RADIUS_NMI:g} nmi "
            "(put the origin near the area)",
            key=key,
        )


@dataclass(frozen=True)
class Scenario:
    """A whole mission description.  Build it in Python or with :func:`load_scenario`.

    Frozen through and through: ``starts`` is a read-only :class:`~missionplan.frozen.FrozenMap`
    (or one (x, y) pair), and two scenarios with the same contents are equal and hash alike.
    """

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
    # per vehicle class name: polygons (local nmi) its vehicles keep out of, besides the obstacles
    # (water too shallow for the class, from [bathymetry])
    class_no_go: Mapping[str, tuple[Polygon, ...]] = field(default_factory=FrozenMap)
    # missionplan.charts.tables.ChartSource: what the chart tables read (a note, not content)
    charts: tuple = field(default=(), compare=False)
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
        for name, kind in (("origin", GeoPoint), ("area", SeaArea), ("value_map", ValueMap),
                           ("planner", PlannerParams)):
            if not isinstance(getattr(self, name), kind):
                raise ScenarioError(f"must be a {kind.__name__}, got {type(getattr(self, name)).__name__}", key=name)
        try:
            _set(self, "obstacles", tuple(self.obstacles))
            _set(self, "vehicle_classes", tuple(self.vehicle_classes))
            nx, ny = self.subregions
        except (TypeError, ValueError):
            raise ScenarioError("obstacles and vehicle_classes must be sequences, subregions a pair (nx, ny)") from None
        for k, v in (("nx", nx), ("ny", ny)):
            if not _is_int(v) or not 1 <= v <= 1000:
                raise ScenarioError(f"must be an integer in [1, 1000], got {v!r}", key=f"subregions.{k}")
        _set(self, "subregions", (int(nx), int(ny)))
        if not isinstance(self.return_to_start, bool):
            raise ScenarioError(f"must be true or false, got {self.return_to_start!r}", key="start.return")
        if not isinstance(self.end_action, str) or self.end_action not in END_ACTIONS:
            raise ScenarioError(f"must be one of {END_ACTIONS}, got {self.end_action!r}"
                                f"{spelling_hint(self.end_action, END_ACTIONS)}", key="start.end_action")
        if not _is_int(self.seed) or self.seed < 0:
            raise ScenarioError(f"seed must be an integer >= 0, got {self.seed!r}", key="seed")
        area = self.area.polygon
        _check_reach(area, "area")
        if area.area <= 1e-6:
            raise ScenarioError(f"the sea area is degenerate ({area.area:.3g} nmi^2)", key="area")
        names = set()
        for i, obs in enumerate(self.obstacles):
            key = f"obstacles[{i}]"
            if not isinstance(obs, Obstacle):
                raise ScenarioError(f"must be an Obstacle, got {type(obs).__name__}", key=key)
            if obs.name in names:
                raise ScenarioError(f"two obstacles are named {obs.name!r}", key=key)
            names.add(obs.name)
            _check_reach(obs.polygon, key)
            if not obs.polygon.intersects(area) or obs.polygon.intersection(area).area <= 1e-9:
                raise ScenarioError("the obstacle lies outside the sea area", key=key)
        water = self.water
        if water.is_empty or water.area <= 1e-6:
            raise ScenarioError("the obstacles cover the whole sea area: no open water is left", key="obstacles")
        self._check_value_map_covers(area)
        if not self.vehicle_classes:
            raise ScenarioError("at least one vehicle class is needed", key="vehicle_classes")
        for i, c in enumerate(self.vehicle_classes):
            if not isinstance(c, VehicleClass):
                raise ScenarioError(f"must be a VehicleClass, got {type(c).__name__}", key=f"vehicle_classes[{i}]")
        class_names = [c.name for c in self.vehicle_classes]
        if len(set(class_names)) != len(class_names):
            raise ScenarioError("two vehicle classes share a name", key="vehicle_classes")
        serves = [c.serves for c in self.vehicle_classes]
        if "all" in serves and len(serves) > 1:
            raise ScenarioError("a class that serves 'all' must be the only class", key="vehicle_classes")
        if "all" not in serves and sorted(set(serves)) != ["high", "low"]:
            missing = "low" if "high" in serves else "high"
            raise ScenarioError(
                f"no class serves the {missing}-value water: one class serving 'all' searches everything, "
                "or give classes that serve 'high' and 'low'",
                key="vehicle_classes",
            )
        by_name = {c.name: c for c in self.vehicle_classes}
        for c in self.vehicle_classes:
            for other in c.stands_in_for:
                key = f"vehicle_classes.{c.name}.stands_in_for"
                if other == c.name or other not in by_name:
                    raise ScenarioError(f"{other!r} is not another vehicle class of this scenario", key=key)
                if c.detection_radius_nmi < by_name[other].detection_radius_nmi:
                    raise ScenarioError(
                        f"class {c.name} (radius {c.detection_radius_nmi:g} nmi) cannot stand in for {other} "
                        f"(radius {by_name[other].detection_radius_nmi:g} nmi): its detection discs would leave "
                        "gaps between that class's points", key=key)
        total = sum(c.count for c in self.vehicle_classes)
        if total > MAX_VEHICLES:
            raise ScenarioError(f"{total} vehicles in all, more than {MAX_VEHICLES}", key="vehicle_classes")
        per_vehicle = isinstance(self.starts, Mapping)
        if not per_vehicle:
            _set(self, "starts", _xy(self.starts, "start.position"))
        vehicles: list[Vehicle] = []
        all_names = {n for cls in self.vehicle_classes for n in cls.vehicle_names()}
        typos = [str(k) for k in self.starts if k not in all_names] if per_vehicle else []
        seen: dict[str, str] = {}  # casefolded -> as written: names become file names, and some
        for cls in self.vehicle_classes:  # file systems (macOS, Windows) ignore case
            for vname in cls.vehicle_names():
                if vname.casefold() in seen:
                    other = seen[vname.casefold()]
                    same = f"{vname!r}" if other == vname else f"{other!r} and {vname!r} (file names ignore case)"
                    raise ScenarioError(f"two vehicles are named {same}", key=f"vehicle_classes.{cls.name}")
                seen[vname.casefold()] = vname
                vehicles.append(Vehicle(vname, cls, self._start_of(vname, typos)))
        if per_vehicle:
            unknown = sorted(set(map(str, self.starts)) - set(seen.values()))
            if unknown:
                raise ScenarioError(f"no vehicle is named {unknown[0]!r}", key=f"start.vehicles.{unknown[0]}")
            # Our own read-only copy, normalised: a frozen scenario must not change through its starts.
            _set(self, "starts", FrozenMap({v.name: v.start for v in vehicles}))
        obstacles = [o.polygon for o in self.obstacles]
        for v in vehicles:
            p = shapely.Point(v.start)
            at = f"({v.start[0]:.6g}, {v.start[1]:.6g}) nmi"
            key = "start.position" if not isinstance(self.starts, Mapping) else f"start.vehicles.{v.name}"
            if not area.buffer(1e-9).covers(p):
                raise ScenarioError(f"the start {at} lies outside the sea area", key=key)
            for obs, poly in zip(self.obstacles, obstacles):
                if poly.contains(p):
                    raise ScenarioError(f"the start {at} lies inside obstacle {obs.name!r}", key=key)
        _set(self, "vehicles", tuple(vehicles))
        self._check_class_no_go(vehicles)

    def _check_class_no_go(self, vehicles) -> None:
        if not isinstance(self.class_no_go, Mapping):
            raise ScenarioError("must map vehicle class names to polygons", key="class_no_go")
        classes = {c.name for c in self.vehicle_classes}
        no_go = {}
        for name, polys in self.class_no_go.items():
            if name not in classes:
                raise ScenarioError(f"no vehicle class is named {name!r}", key=f"class_no_go.{name}")
            polys = tuple(polys)
            if not all(isinstance(p, Polygon) and not p.is_empty for p in polys):
                raise ScenarioError("must be non-empty shapely Polygons", key=f"class_no_go.{name}")
            no_go[name] = polys
        _set(self, "class_no_go", FrozenMap(no_go))
        for v in vehicles:
            p = shapely.Point(v.start)
            if any(poly.contains(p) for poly in no_go.get(v.vehicle_class.name, ())):
                at = f"({v.start[0]:.6g}, {v.start[1]:.6g}) nmi"
                raise ScenarioError(f"the start of {v.name} {at} lies in water class {v.vehicle_class.name} must keep "
                                    "out of (too shallow for its depth plus the clearance)", key="bathymetry")

    def _check_value_map_covers(self, area: Polygon) -> None:
        ax0, ay0, ax1, ay1 = area.bounds
        vm = self.value_map
        bx0, by0, bx1, by1 = vm.bounds
        tol = 1e-6
        if bx0 > ax0 + tol or by0 > ay0 + tol or bx1 < ax1 - tol or by1 < ay1 - tol:
            raise ScenarioError(
                f"the value map (shape {vm.shape}, cell {vm.cell_size:g} nmi) spans x {bx0:g}..{bx1:g}, "
                f"y {by0:g}..{by1:g} but the area spans x {ax0:g}..{ax1:g}, y {ay0:g}..{ay1:g}",
                key="value_map",
            )

    def _start_of(self, vehicle_name: str, typos: list[str]) -> tuple[float, float]:
        if isinstance(self.starts, Mapping):
            if vehicle_name not in self.starts:
                typo = near_miss(vehicle_name, typos)
                raise ScenarioError(f"no start is given for vehicle {vehicle_name!r}"
                                    + (f" (found {typo}: a typo?)" if typo else ""), key="start.vehicles")
            return _xy(self.starts[vehicle_name], f"start.vehicles.{vehicle_name}")
        return self.starts  # type: ignore[return-value]

    @functools.cached_property
    def frame(self) -> LocalFrame:
        return LocalFrame(self.origin)

    @functools.cached_property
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
        names = {c.name for c in classes}
        no_go = {k: v for k, v in self.class_no_go.items() if k in names}
        return replace(self, vehicle_classes=classes, starts=self.starts if starts is None else starts,
                       class_no_go=no_go)

    def summary(self) -> str:
        """A few lines for ``missionplan validate``: area, obstacles, value classes, fleet, starts."""
        o = self.origin
        water = self.water
        vm = self.value_map
        lines = [f"scenario {self.name}: origin {o.lat:.6f}, {o.lon:.6f}"]
        land = self.area.polygon.area - water.area
        obstacles = f"{len(self.obstacles)} obstacle(s) covering {land:.1f} nmi^2" if self.obstacles else "no obstacles"
        lines.append(
            f"  area {self.area.polygon.area:.1f} nmi^2 ({'circle' if self.area.circle else 'polygon'}), "
            f"{obstacles}, open water {water.area:.1f} nmi^2"
        )
        lines.append(
            f"  value map {vm.shape[0]} x {vm.shape[1]} cells of {vm.cell_size:g} nmi, "
            f"values {vm.values.min():.3g}..{vm.values.max():.3g}"
        )
        serves = {c.serves: c.name for c in self.vehicle_classes}
        if "all" in serves:
            lines.append(f"  one value class: class {serves['all']} serves all {water.area:.1f} nmi^2 of open water")
        else:
            regions = classify_regions(self)
            nx, ny = self.subregions
            parts = []
            for vc in ("high", "low"):
                geom = regions.water_of(vc)
                n = sum(1 for r in regions.cells if r.value_class == vc)
                area = 0.0 if geom.is_empty else geom.area
                parts.append(f"{vc}-value {area:.1f} nmi^2 in {n} (class {serves[vc]})")
            lines.append(f"  sub-regions {nx} x {ny}, mean value {regions.global_mean:.3g}: " + ", ".join(parts))
            for vc in ("high", "low"):
                if regions.water_of(vc).is_empty:
                    lines.append(f"  note: no {vc}-value water, so class {serves[vc]} has nothing to search")
        for c in self.vehicle_classes:
            level = f"depth {c.depth_m:g} m" if c.depth_m else f"altitude {c.altitude_m:g} m"
            endurance = "unlimited" if math.isinf(c.endurance_nmi) else f"{c.endurance_nmi:g} nmi"
            lines.append(
                f"  class {c.name}: {c.count} x r={c.detection_radius_nmi:g} nmi, {c.speed_kn:g} kn, {level}, "
                f"endurance {endurance}, dwell {c.dwell_s:g} s, serves {c.serves}, "
                f"{c.firmware}/{c.vehicle_type}: {', '.join(c.vehicle_names())}"
            )
        lines.extend(c.line() for c in self.charts)
        ending = f"{'return to start' if self.return_to_start else 'open paths'}, then {self.end_action}"
        if isinstance(self.starts, Mapping):
            lines.append(f"  starts: one per vehicle; {ending}")
        else:
            lat, lon = self.frame.to_latlon(*self.starts)
            x, y = self.starts
            lines.append(f"  start: all at ({x:g}, {y:g}) nmi = {float(lat):.6f}, {float(lon):.6f}; {ending}")
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# TOML loading
# --------------------------------------------------------------------------------------------


# The keys of every table of a scenario file (a table's other keys are refused as typos).
_TOP_KEYS = ("name", "seed", "origin", "area", "obstacles", "value_map", "subregions", "vehicle_classes", "start",
             "planner", "land", "bathymetry")  # land, bathymetry and area/obstacle files: missionplan.charts.tables
_ORIGIN_KEYS = ("lat", "lon")
_AREA_KEYS = ("polygon", "polygon_latlon", "circle")
_CIRCLE_KEYS = ("center", "radius")
_OBSTACLE_KEYS = ("name", "polygon", "polygon_latlon")
_VALUE_MAP_KEYS = ("cell_size", "origin", "values", "file", "generator", "uniform", "variable", "value_range")
_GENERATOR_KEYS = ("kind", "background", "noise", "seed", "hotspots")
_HOTSPOT_KEYS = ("center", "sigma", "weight")
_SUBREGION_KEYS = ("nx", "ny")
_START_KEYS = ("position", "latlon", "vehicles", "return", "end_action")


class _Reader:
    """Takes keys out of one TOML table and complains about wrong, missing or unknown ones.

    ``keys`` are the table's keys (None: any, as the vehicle names of ``start.vehicles``).
    """

    def __init__(self, table: Any, key: str, file: Path, keys: Iterable[str] | None):
        if not isinstance(table, Mapping):
            raise ScenarioError(f"expected a table, got {_type_name(table)}", file=file, key=key or None)
        self.table = dict(table)
        self.key = key
        self.file = file
        self.keys = None if keys is None else tuple(keys)

    def _known(self, name: str) -> None:
        if self.keys is not None and name not in self.keys:  # the loader and the key lists disagree
            raise InternalError(f"the scenario loader reads {self._k(name)!r}, not among {self.keys}")

    def unknown(self) -> list[str]:
        """The table's keys that it does not have (typos), among those not taken yet."""
        return [k for k in self.table if self.keys is not None and k not in self.keys]

    def missing(self, name: str) -> ScenarioError:
        return self.err(None, missing_key(name, self.unknown()))

    def one_of(self, names: tuple[str, ...]) -> str:
        """The one of ``names`` the table holds; none or several is an error (naming a near miss)."""
        given = [k for k in names if self.has(k)]
        if len(given) == 1:
            return given[0]
        options = ", ".join(names[:-1]) + f" or {names[-1]}"
        if given:
            raise self.err(None, f"give exactly one of {options} (got {', '.join(given)})")
        typo = next((t for t in self.unknown() if near_miss(t, names)), None)
        raise self.err(None, f"give exactly one of {options}" + (f" (found {typo}: a typo?)" if typo else ""))

    def _k(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def err(self, name: str | None, problem: str) -> ScenarioError:
        return ScenarioError(problem, file=self.file, key=self._k(name) if name else (self.key or None))

    def has(self, name: str) -> bool:
        self._known(name)
        return name in self.table

    def take(self, name: str, kind, default: Any = ..., *, what: str | None = None):
        self._known(name)
        if name not in self.table:
            if default is ...:
                raise self.missing(name)
            return default
        value = self.table.pop(name)
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = _number(value, self, name)
        if list in kinds and isinstance(value, tuple):  # scenario_from_dict: Python sequences
            value = list(value)
        if dict in kinds and isinstance(value, Mapping):
            value = dict(value)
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
        value = self.take(name, list, default, what=f"a pair of numbers {_pair_form(name)}")
        if value is default:
            return value
        return _pair(value, self, name)

    def sub(self, name: str, keys: Iterable[str] | None, default: Any = ...) -> "_Reader | None":
        value = self.take(name, dict, default, what="a table")
        if value is None:
            return None
        return _Reader(value, self._k(name), self.file, keys)

    def done(self) -> None:
        if self.table:
            name = sorted(self.table)[0]
            raise self.err(name, unknown_key(name, self.keys))


def _kind_name(kinds) -> str:
    names = {str: "a string", float: "a number", int: "an integer", bool: "true or false", list: "an array",
             dict: "a table"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)


def _type_name(value: Any) -> str:
    return {str: "a string", int: "an integer", float: "a number", bool: "a boolean", list: "an array",
            tuple: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def _number(value: Any, reader: _Reader, name: str) -> float:
    """A finite float from a TOML number (TOML integers may be too large for a float)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise reader.err(name, f"expected a number, got {_type_name(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise reader.err(name, "the number is too large") from None
    if not math.isfinite(v):
        raise reader.err(name, f"{value!r} is not a finite number")
    return v


def _pair_form(name: str) -> str:
    """How a pair is written: [lat, lon] for the *latlon keys, [x, y] (local nmi) for the rest."""
    return "[lat, lon]" if "latlon" in name else "[x, y]"


def _pair(value: Any, reader: _Reader, name: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise reader.err(name, f"expected a pair of numbers {_pair_form(name)}")
    return (_number(value[0], reader, f"{name}[0]"), _number(value[1], reader, f"{name}[1]"))


def _vertices(value: Any, reader: _Reader, name: str) -> list[tuple[float, float]]:
    if not isinstance(value, (list, tuple)):
        raise reader.err(name, f"expected an array of {_pair_form(name)} pairs")
    return [_pair(v, reader, f"{name}[{i}]") for i, v in enumerate(value)]


def _latlon_to_local(pairs, frame: LocalFrame, reader: _Reader, name: str) -> list[tuple[float, float]]:
    try:
        return latlon_to_local(frame, pairs, reader._k(name))
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, file=reader.file, key=exc.key) from None


def _shape(reader: _Reader, frame: LocalFrame, allow_circle: bool) -> tuple[list | None, Circle | None, str]:
    """Reads exactly one of polygon / polygon_latlon / circle from a table."""
    if not allow_circle and "circle" in reader.table:
        raise reader.err("circle", "obstacles must be polygons")
    kind = reader.one_of(("polygon", "polygon_latlon", "circle") if allow_circle else ("polygon", "polygon_latlon"))
    if kind == "circle":
        c = reader.sub("circle", _CIRCLE_KEYS)
        center = c.point("center")
        radius = c.number("radius")
        c.done()
        if radius <= 0:
            raise c.err("radius", f"must be > 0, got {radius!r}")
        return None, Circle(center, radius), reader._k("circle")
    raw = reader.take(kind, list, what="an array of pairs")
    pts = _vertices(raw, reader, kind)
    if kind == "polygon_latlon":
        pts = _latlon_to_local(pts, frame, reader, kind)
    return pts, None, reader._k(kind)


def _load_value_map(r: _Reader, area: SeaArea, base: Path, seed: int, frame: LocalFrame | None = None,
                    charts: list | None = None) -> ValueMap:
    bounds = tuple(area.polygon.bounds)
    cell = r.number("cell_size", None)
    origin = r.point("origin", None)
    kind = r.one_of(("values", "file", "generator", "uniform"))
    if kind != "generator" and cell is None:
        raise r.missing("cell_size")
    if cell is not None and cell <= 0:
        raise r.err("cell_size", f"must be > 0, got {cell!r}")
    x0, y0 = origin if origin is not None else (bounds[0], bounds[1])
    # A grid that starts beyond the area's far corner could never cover it (and would have < 1 cell).
    span = (x0, y0, max(bounds[2], x0), max(bounds[3], y0))
    if kind == "uniform":
        value = r.number("uniform")
        if not 0 <= value <= 1:
            raise r.err("uniform", f"must lie in [0, 1], got {value!r}")
        vm = ValueMap.uniform(span, value, cell)
    elif kind == "values":
        rows = r.take("values", list, what="an array of rows")
        if not rows or not all(isinstance(row, (list, tuple)) for row in rows) or not rows[0]:
            raise r.err("values", "expected a non-empty array of non-empty rows (row 0 at the south edge)")
        width = len(rows[0])
        if len(rows) * width > MAX_VALUE_CELLS:
            raise r.err("values", f"more than {MAX_VALUE_CELLS} values")
        grid = np.empty((len(rows), width))
        for i, row in enumerate(rows):
            if len(row) != width:
                raise r.err(f"values[{i}]", f"row has {len(row)} values, row 0 has {width}")
            for j, v in enumerate(row):
                grid[i, j] = _number(v, r, f"values[{i}][{j}]")
        vm = _value_map(grid, cell, x0, y0, r, "values")
    elif kind == "file" and frame is not None and _is_grid_file(r.table["file"], base):
        from .charts.tables import value_map_from_grid

        name = r.take("file", str)
        variable = r.take("variable", str, None)
        value_range = r.point("value_range", None)
        if value_range is not None and not value_range[1] > value_range[0]:
            raise r.err("value_range", f"expected [low, high] with high > low, got {list(value_range)}")
        values, read = value_map_from_grid(r.file, name, variable, cell, x0, y0, _grid_shape(span, cell), area,
                                           frame, value_range)
        vm = ValueMap(values, cell, x0, y0)
        if charts is not None:
            charts.append(read)
    elif kind == "file":
        vm = _value_map(_read_value_file(r, base), cell, x0, y0, r, "file")
    else:
        g = r.sub("generator", _GENERATOR_KEYS)
        kind_name = g.take("kind", str)
        if kind_name != "gaussian":
            raise g.err("kind", f"unknown generator {kind_name!r} (known: 'gaussian')")
        gcell = cell if cell is not None else 1.0
        background = g.number("background", 0.0)
        noise = g.number("noise", 0.0)
        if noise < 0:
            raise g.err("noise", f"must be >= 0, got {noise!r}")
        gseed = g.take("seed", int, seed)
        if gseed < 0:
            raise g.err("seed", f"must be >= 0, got {gseed}")
        spots_raw = g.take("hotspots", list, what="an array of tables")
        spots = []
        for i, s in enumerate(spots_raw):
            sr = _Reader(s, f"{g._k('hotspots')}[{i}]", r.file, _HOTSPOT_KEYS)
            center = sr.point("center")
            sigma = sr.number("sigma")
            weight = sr.number("weight", 1.0)
            sr.done()
            if sigma <= 0:
                raise sr.err("sigma", f"must be > 0, got {sigma!r}")
            spots.append((center, sigma, weight))
        g.done()
        vm = ValueMap.gaussian_hotspots(span, gcell, spots, background, noise, gseed)
    r.done()
    return vm


def _is_grid_file(name: object, base: Path) -> bool:
    if not isinstance(name, str):
        return False
    from .charts.tables import is_grid_file

    return is_grid_file(name, base)


def _read_value_file(r: _Reader, base: Path) -> np.ndarray:
    """A value grid from a .npy or .csv file; the path is relative to the scenario's folder."""
    name = r.take("file", str)
    shown = repr(str(base / name))
    suffix = Path(name).suffix.lower()
    if suffix not in (".npy", ".csv"):
        raise r.err("file", f"the value-map file must be .npy or .csv, got {shown}")
    try:
        path = base / name
        if not path.is_file():
            raise r.err("file", f"value-map file {shown} does not exist")
        if suffix == ".npy":
            arr = np.load(path, allow_pickle=False, mmap_mode="r")  # the header first: refuse a huge grid unread
            if isinstance(arr, np.ndarray) and arr.size > MAX_VALUE_CELLS:
                raise r.err("file", f"{shown} holds {arr.size:,} values, more than {MAX_VALUE_CELLS:,}")
        elif path.stat().st_size > MAX_VALUE_FILE_BYTES:
            raise r.err("file", f"{shown} is {path.stat().st_size / 2**20:.0f} MiB; a CSV of {MAX_VALUE_CELLS:,} "
                                f"values takes at most {MAX_VALUE_FILE_BYTES // 2**20} MiB")
        elif not path.read_text(encoding="utf-8").strip():
            raise r.err("file", f"{shown} is empty")
        else:
            arr = np.loadtxt(path, delimiter=",", ndmin=2)
        if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "biuf":
            raise r.err("file", f"{shown} does not hold a grid of real numbers")
        return np.asarray(arr, dtype=float)
    except ScenarioError:
        raise
    except Exception as exc:  # numpy's parse errors, an unreadable file, a NUL in the name: the user's to fix
        raise r.err("file", f"cannot read {shown}: {exc}") from None


def _value_map(arr: np.ndarray, cell: float, x0: float, y0: float, r: _Reader, key: str) -> ValueMap:
    if arr.ndim != 2 or arr.size == 0:
        raise r.err(key, f"the value map must be a non-empty 2-D grid, got shape {arr.shape}")
    if arr.size > MAX_VALUE_CELLS:
        raise r.err(key, f"the value map has {arr.size} cells, more than {MAX_VALUE_CELLS}")
    if not np.all(np.isfinite(arr)):
        raise r.err(key, "the value map holds NaN or infinite values")
    if arr.min() < 0 or arr.max() > 1:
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
    "max_mission_items": (int, None),
    "max_fence_vertices": (int, None),
}


def _load_class(raw: Any, i: int, file: Path) -> VehicleClass:
    r = _Reader(raw, f"vehicle_classes[{i}]", file, ("name", "names", "stands_in_for", *_CLASS_KEYS))
    name = r.take("name", str)
    try:
        check_name(name, "")
    except ScenarioError as exc:
        raise r.err("name", exc.problem) from None
    r.key = f"vehicle_classes.{name}"
    kw: dict[str, Any] = {}
    for k, (kind, default) in _CLASS_KEYS.items():
        kw[k] = r.take(k, kind, default)
    for list_key in ("names", "stands_in_for"):
        names = r.take(list_key, list, None, what="an array of names")
        if names is not None:
            for j, n in enumerate(names):
                if not isinstance(n, str):
                    raise r.err(f"{list_key}[{j}]", f"expected a string, got {_type_name(n)}")
            kw[list_key] = tuple(names)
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
    "coverage_grid_nmi": float, "min_coverage": float, "time_limit_s": float, "restarts": int,
    "use_every_vehicle": bool,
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
    text = read_user_text(path, ScenarioError, "scenario file", max_bytes=MAX_SCENARIO_FILE_BYTES,
                          why=f"room for a value map of {MAX_VALUE_CELLS:,} cells written inline")
    try:
        data = tomllib.loads(text)
    except ValueError as exc:  # TOMLDecodeError, or an integer too long for int()
        # tomllib ends its messages with "(at line N, column M)": the line is the key.
        m = re.fullmatch(r"(.*) \(at line (\d+), column (\d+)\)", str(exc), flags=re.S)
        if m:
            raise ScenarioError(f"TOML syntax error: {m[1]} (column {m[3]})", file=path, key=f"line {m[2]}") from None
        raise ScenarioError(f"TOML syntax error: {exc}", file=path) from None
    except RecursionError:
        raise ScenarioError("TOML syntax error: arrays or tables nested too deeply", file=path) from None
    return scenario_from_dict(data, path)


def scenario_from_dict(data: Mapping[str, Any], path: str | Path = "<scenario>") -> Scenario:
    """Builds a scenario from the parsed TOML tables (the same keys as the file).

    ``path`` names the file in error messages; relative value-map files are read beside it.
    """
    file = Path(path)
    try:
        return _scenario_from_dict(data, file)
    except ScenarioError as exc:
        if exc.file is None:  # raised by a data class, which knows no file: name it
            raise ScenarioError(exc.problem, file=file, key=exc.key) from None
        raise


def _scenario_from_dict(data: Mapping[str, Any], file: Path) -> Scenario:
    r = _Reader(data, "", file, _TOP_KEYS)
    # Without a name the file's stem names the scenario, made safe ("my area.toml" -> "my_area").
    default_name = re.sub(r"[^A-Za-z0-9_-]", "_", file.stem if file.suffix else "")[:64]
    if not SAFE_NAME.fullmatch(default_name) or default_name.lower() in RESERVED_NAMES:
        default_name = "scenario"
    name = r.take("name", str, default_name)
    try:
        check_name(name, "name")
    except ScenarioError as exc:
        raise ScenarioError(exc.problem, file=file, key="name") from None
    seed = r.take("seed", int, 0)
    if seed < 0:
        raise r.err("seed", f"must be >= 0, got {seed}")
    o = r.sub("origin", _ORIGIN_KEYS)
    lat = o.number("lat")
    lon = o.number("lon")
    o.done()
    if not -90 <= lat <= 90:
        raise o.err("lat", f"latitude {lat!r} is outside [-90, 90]")
    if not -180 <= lon <= 180:
        raise o.err("lon", f"longitude {lon!r} is outside [-180, 180]")
    origin = GeoPoint(lat, lon)
    frame = LocalFrame(origin)

    charts: list = []  # what the chart tables read (missionplan.charts.tables)
    obstacles = []
    if isinstance(r.table.get("area"), Mapping) and "file" in r.table["area"]:
        from .charts.tables import area_from_table

        shape, chart_obstacles, read = area_from_table(r.take("area", dict), file, frame)
        area = SeaArea(shape) if isinstance(shape, Polygon) else SeaArea.from_circle(*shape)
        obstacles += [Obstacle(n, p) for n, p in chart_obstacles]
        charts += read
    else:
        a = r.sub("area", _AREA_KEYS)
        pts, circle, akey = _shape(a, frame, allow_circle=True)
        a.done()
        try:
            area = SeaArea.from_circle(circle.center, circle.radius) if circle else SeaArea.from_vertices(pts, akey)
        except ScenarioError as exc:
            raise ScenarioError(exc.problem, file=file, key=exc.key) from None
    if r.has("land"):
        from .charts.tables import land_from_table

        land, read = land_from_table(r.take("land", dict), file, frame, area)
        obstacles += [Obstacle(n, p) for n, p in land]
        charts += read

    for i, raw in enumerate(r.take("obstacles", list, [], what="an array of tables ([[obstacles]])")):
        if isinstance(raw, Mapping) and "file" in raw:
            from .charts.tables import obstacles_from_table

            found, read = obstacles_from_table(raw, i, file, frame, area)
            obstacles += [Obstacle(n, p) for n, p in found]
            charts += read
            continue
        orr = _Reader(raw, f"obstacles[{i}]", file, _OBSTACLE_KEYS)
        oname = orr.take("name", str, f"obstacle{i + 1}")
        opts, _, okey = _shape(orr, frame, allow_circle=False)
        orr.done()
        try:
            check_name(oname, "")
            obstacles.append(Obstacle(oname, _polygon(opts, okey)))
        except ScenarioError as exc:
            raise ScenarioError(exc.problem, file=file, key=exc.key or f"obstacles[{i}].name") from None

    vm_reader = r.sub("value_map", _VALUE_MAP_KEYS, None)
    if vm_reader is None:
        value_map = ValueMap.uniform(tuple(area.polygon.bounds), 1.0, 1.0)
    else:
        value_map = _load_value_map(vm_reader, area, file.parent, seed, frame, charts)

    sub = r.sub("subregions", _SUBREGION_KEYS, None)
    subregions = (4, 4)
    if sub is not None:
        subregions = (sub.take("nx", int), sub.take("ny", int))
        sub.done()

    classes_raw = r.take("vehicle_classes", list, what="an array of tables ([[vehicle_classes]])")
    classes = tuple(_load_class(c, i, file) for i, c in enumerate(classes_raw))

    st = r.sub("start", _START_KEYS, None)
    starts: Any = (0.0, 0.0)
    start_key = "start"  # where the user wrote a common start, for error messages
    return_to_start = False
    end_action = "hold"
    if st is not None:
        return_to_start = st.take("return", bool, False)
        end_action = st.take("end_action", str, "return" if return_to_start else "hold")
        kind = st.one_of(("position", "latlon", "vehicles"))
        start_key = f"start.{kind}"
        if kind == "position":
            starts = st.point("position")
        elif kind == "latlon":
            lat, lon = st.point("latlon")
            if not -90 <= lat <= 90:
                raise st.err("latlon[0]", f"latitude {lat!r} is outside [-90, 90]")
            if not -180 <= lon <= 180:
                raise st.err("latlon[1]", f"longitude {lon!r} is outside [-180, 180]")
            starts = tuple(_latlon_to_local([(lat, lon)], frame, st, "latlon")[0])
        else:
            vr = st.sub("vehicles", None)
            starts = {}
            for vname in list(vr.table):
                starts[vname] = vr.point(vname)
            vr.done()
        st.done()

    class_no_go: dict = {}
    if r.has("bathymetry"):
        from .charts.tables import bathymetry_from_table

        class_no_go, read = bathymetry_from_table(r.take("bathymetry", dict), file, frame, area, classes, obstacles)
        charts += read

    planner = _load_planner(r.sub("planner", tuple(_PLANNER_KINDS), None), file)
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
            class_no_go=class_no_go,
            charts=tuple(charts),
        )
    except ScenarioError as exc:
        if exc.key == "start.position" and start_key != "start.position":
            problem = exc.problem if st is not None else f"{exc.problem} (no [start] table: the default is (0, 0))"
            raise ScenarioError(problem, file=file, key=start_key) from None
        raise

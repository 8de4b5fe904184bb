"""Hand-off types of the router: the problem it is given and the routes it returns.

They hold numpy arrays, made read-only, and compare and hash by identity (``eq=False``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon

from ..errors import UserInputError
from ..frozen import readonly_array

COST_MODES = ("visibility", "penalty")
OBJECTIVES = ("time", "distance")
PATH_KINDS = ("start", "detection", "detour", "return")


@dataclass(frozen=True, eq=False)
class RouteVehicle:
    """One vehicle as the router sees it.

    ``allowed`` (point indices) restricts the vehicle to those points; None lets it visit any.
    ``lead_nmi``: travel the vehicle must still make before its route begins (a vehicle already
    under way, re-planned from the waypoint it is heading for); it counts into the route's
    time and length, and needs open routes.
    ``obstacles``: polygons this vehicle keeps clear of besides the problem's (water too shallow
    for it); vehicles that share allowed points must share these too.
    """

    name: str
    start: tuple[float, float]
    speed_kn: float = 4.0
    dwell_s: float = 0.0
    endurance_nmi: float = math.inf
    allowed: np.ndarray | None = None
    lead_nmi: float = 0.0
    obstacles: tuple = ()

    def __post_init__(self) -> None:
        key = f"vehicles.{self.name}"
        if not (math.isfinite(self.lead_nmi) and self.lead_nmi >= 0):
            raise UserInputError(f"lead_nmi must be >= 0, got {self.lead_nmi!r}", key=f"{key}.lead_nmi")
        s = tuple(float(c) for c in self.start)
        if len(s) != 2 or not all(math.isfinite(c) for c in s):
            raise UserInputError(f"start must be two finite numbers, got {self.start!r}", key=f"{key}.start")
        object.__setattr__(self, "start", s)
        if not (math.isfinite(self.speed_kn) and self.speed_kn > 0):
            raise UserInputError(f"speed_kn must be > 0, got {self.speed_kn!r}", key=f"{key}.speed_kn")
        if not (math.isfinite(self.dwell_s) and self.dwell_s >= 0):
            raise UserInputError(f"dwell_s must be >= 0, got {self.dwell_s!r}", key=f"{key}.dwell_s")
        if not self.endurance_nmi > 0:
            raise UserInputError(f"endurance_nmi must be > 0, got {self.endurance_nmi!r}", key=f"{key}.endurance_nmi")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.allowed is not None:
            a = np.unique(np.asarray(self.allowed, dtype=np.int64).ravel())
            a.setflags(write=False)
            object.__setattr__(self, "allowed", a)


@dataclass(frozen=True, eq=False)
class RoutingProblem:
    """Points to visit, obstacles to keep clear of, and the vehicles that visit them (local nmi)."""

    points: np.ndarray
    vehicles: tuple[RouteVehicle, ...]
    obstacles: tuple = ()
    closed: bool = False
    area: Polygon | None = None  # routes stay inside it (its outside counts as an obstacle)
    safety_margin_nmi: float = 0.25
    cost_mode: str = "visibility"
    penalty_alpha: float = 5.0
    objective: str = "time"

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise UserInputError(f"points must be an (n, 2) array, got shape {pts.shape}", key="points")
        if len(pts) == 0:
            raise UserInputError("there are no points to visit", key="points")
        if not np.all(np.isfinite(pts)):
            raise UserInputError("points hold NaN or infinite coordinates", key="points")
        pts = pts.copy()
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if not self.vehicles:
            raise UserInputError("at least one vehicle is needed", key="vehicles")
        names = [v.name for v in self.vehicles]
        if len(set(names)) != len(names):
            raise UserInputError("two vehicles share a name", key="vehicles")
        if self.cost_mode not in COST_MODES:
            raise UserInputError(f"must be one of {COST_MODES}, got {self.cost_mode!r}", key="cost_mode")
        if self.objective not in OBJECTIVES:
            raise UserInputError(f"must be one of {OBJECTIVES}, got {self.objective!r}", key="objective")
        if not (math.isfinite(self.safety_margin_nmi) and self.safety_margin_nmi >= 0):
            raise UserInputError("must be >= 0", key="safety_margin_nmi")
        if not (math.isfinite(self.penalty_alpha) and self.penalty_alpha >= 1):
            raise UserInputError("must be >= 1", key="penalty_alpha")
        if self.closed and any(v.lead_nmi for v in self.vehicles):
            raise UserInputError("a lead (lead_nmi) needs open routes: a closed route returns to its start",
                                 key="closed")
        n = len(pts)
        for v in self.vehicles:
            if v.allowed is not None and len(v.allowed) and (v.allowed[0] < 0 or v.allowed[-1] >= n):
                raise UserInputError(f"allowed holds point indices outside 0..{n - 1}", key=f"vehicles.{v.name}.allowed")

    @property
    def n_points(self) -> int:
        return len(self.points)


@dataclass(frozen=True, eq=False)
class VehicleRoute:
    """One vehicle's route.

    ``order``: point indices in visiting order.  ``path_xy``: every vertex the vehicle passes
    (start, detection points, detour vertices around obstacles, the start again if closed), with
    ``kinds`` naming each vertex.  ``length_nmi`` is the geometric length of ``path_xy``;
    ``cost`` is what the optimiser saw (equal to the length except in the paper's penalty mode),
    the vehicle's lead included; ``time_h`` includes the lead too.  An idle vehicle (the default
    method leaves one at its start where that shortens the longest route) has an empty ``order``,
    a path of its start alone, and no length, lead or time.
    """

    name: str
    order: tuple[int, ...]
    path_xy: np.ndarray
    kinds: tuple[str, ...]
    length_nmi: float
    time_h: float
    feasible: bool
    endurance_nmi: float = math.inf
    cost: float = 0.0
    lead_nmi: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "order", tuple(int(i) for i in self.order))
        object.__setattr__(self, "path_xy", readonly_array(self.path_xy, float))
        object.__setattr__(self, "kinds", tuple(self.kinds))

    @property
    def idle(self) -> bool:
        """No points assigned: the vehicle stays at its start."""
        return not self.order


@dataclass(frozen=True, eq=False)
class GAHistory:
    """Per-generation statistics of the objective (the longest path in nmi, or the longest time in h).

    When a run solves several sub-problems (one per cluster or per vehicle class), generation g's
    value is the largest over the sub-problems of each one's best/mean/worst at generation g,
    i.e. the longest route of the combined plan.  Sub-problems that stopped earlier keep their
    last value.  ``final_search``: the last generation's best also holds the local search run
    after the GA (the default method), so its drop there is that search's, not a generation's.
    """

    best: np.ndarray
    mean: np.ndarray
    worst: np.ndarray
    unit: str = "nmi"
    final_search: bool = False

    def __post_init__(self) -> None:
        for name in ("best", "mean", "worst"):
            object.__setattr__(self, name, readonly_array(getattr(self, name), float))

    @property
    def generations(self) -> int:
        return len(self.best)


@dataclass(frozen=True, eq=False)
class RoutingResult:
    routes: tuple[VehicleRoute, ...]
    history: GAHistory
    seconds: float
    objective: str = "distance"
    notes: tuple[str, ...] = field(default_factory=tuple)
    # why the search ended before its generations were done: "time limit", "interrupted", or "" (it ran to its end)
    stopped: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "routes", tuple(self.routes))
        object.__setattr__(self, "notes", tuple(self.notes))

    @property
    def longest_nmi(self) -> float:
        return max((r.length_nmi for r in self.routes), default=0.0)

    @property
    def total_nmi(self) -> float:
        return float(sum(r.length_nmi for r in self.routes))

    @property
    def longest_time_h(self) -> float:
        return max((r.time_h for r in self.routes), default=0.0)

    @property
    def feasible(self) -> bool:
        return all(r.feasible for r in self.routes)

    def route(self, name: str) -> VehicleRoute:
        for r in self.routes:
            if r.name == name:
                return r
        raise KeyError(name)

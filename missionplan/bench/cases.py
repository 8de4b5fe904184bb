"""One bench case: plan one instance in one mode with one seed, and what came out.

:func:`run_case` is the unit of work that an executor runs.  It takes a small
picklable :class:`BenchCase` (a scenario file path, not a scenario object) and
returns a :class:`CaseResult` of plain numbers, so that any executor — a local
process pool, Dask's ``client.get_executor()``, Ray's — can ship both ways.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .instances import BenchInputError

MODES = ("baseline", "paper", "hybrid", "default")
GROUPS = ("single", "four", "extended")


@dataclass(frozen=True)
class BenchCase:
    group: str  # "single" (Tables 3-5), "four" (Sections 4.1-4.3), "extended" (Table 6)
    instance: str  # "circular", "rectangular", "irregular", "C1".."I5"
    mode: str  # "baseline" | "paper" | "hybrid" (the paper's layout, this project's router) | "default"
    run: int
    seed: int
    scenario_path: str
    planner_overrides: tuple[tuple[str, Any], ...] = ()
    keep_plan: bool = False  # return the whole Plan (for the maps); heavier to ship back

    @property
    def key(self) -> str:
        return f"{self.group}/{self.instance}/{self.mode}/{self.run}"


@dataclass(frozen=True)
class VehicleOutcome:
    name: str
    vehicle_class: str
    serves: str  # the value class its class serves: "high", "low" or "all"
    points: int
    path_nmi: float
    time_h: float


@dataclass(frozen=True)
class CaseResult:
    case: BenchCase
    points: int
    points_by_class: dict[str, int]
    coverage: float
    coverage_verified: bool
    vehicles: tuple[VehicleOutcome, ...]
    history_best: tuple[float, ...]  # the GA's best objective per generation (convergence curves)
    seconds: dict[str, float] = field(default_factory=dict)
    plan: Any = None  # missionplan.pipeline.Plan when case.keep_plan (paper and default modes)

    @property
    def paths(self) -> list[float]:
        return [v.path_nmi for v in self.vehicles]

    @property
    def longest_nmi(self) -> float:
        return max(self.paths)

    @property
    def total_nmi(self) -> float:
        return float(sum(self.paths))

    @property
    def longest_time_h(self) -> float:
        return max(v.time_h for v in self.vehicles)

    @property
    def path_std_nmi(self) -> float:
        # Population standard deviation (ddof=0) of the vehicles' paths; of the two conventions
        # it is the closer to the paper's printed values (6.4 / 15.2 / 64.2 nmi).
        return float(np.std(self.paths))

    def without_plan(self) -> "CaseResult":
        return replace(self, plan=None)


def scenario_for(case: BenchCase):
    """The case's scenario with the mode's layout and routing and any planner overrides."""
    from ..scenario import load_scenario

    scenario = load_scenario(case.scenario_path)
    if case.mode not in MODES:
        raise BenchInputError(f"unknown bench mode {case.mode!r} (known: {', '.join(MODES)})", key="mode")
    # The baseline lays points out its own way and routes with the standard TSP GA
    # (see run_case); its planner keeps the paper's GA settings of Table 2.  The paper and the
    # baseline minimise the longest path (distance); the default keeps the scenario's objective.
    method = {
        "baseline": {"layout": "baseline", "routing": "paper", "objective": "distance"},
        "paper": {"layout": "paper", "routing": "paper", "objective": "distance"},
        # Separates the two halves of the paper's method: its points, routed by this project's solver.
        "hybrid": {"layout": "paper", "routing": "default", "objective": "distance"},
        "default": {"layout": "default", "routing": "default"},
    }
    settings = {**method[case.mode], **dict(case.planner_overrides)}
    planner = replace(scenario.planner, **settings)
    return replace(scenario, planner=planner)


def run_case(case: BenchCase) -> CaseResult:
    """Plans one case.  Runs in a worker process: everything it returns pickles."""
    scenario = scenario_for(case)
    t0 = time.perf_counter()
    if case.mode == "baseline":
        return _run_baseline(case, scenario, t0)

    from ..pipeline import plan

    result = plan(scenario, seed=case.seed, quiet=True)
    layout = result.layout
    vehicles = tuple(
        VehicleOutcome(v.name, v.vehicle.vehicle_class.name, v.vehicle.vehicle_class.serves, v.detection_points,
                       v.path_nmi, v.mission_time_h)
        for v in result.vehicles
    )
    seconds = {k: float(v) for k, v in result.seconds.items()}
    seconds["total"] = time.perf_counter() - t0
    return CaseResult(
        case=case,
        points=int(len(layout.points)),
        points_by_class=_count_classes(layout.value_class),
        coverage=float(layout.coverage.fraction),
        coverage_verified=bool(layout.coverage.verified),
        vehicles=vehicles,
        history_best=_history_best(result.routing),
        seconds=seconds,
        plan=result if case.keep_plan else None,
    )


def _run_baseline(case: BenchCase, scenario, t0: float) -> CaseResult:
    """The paper's baseline (Wang et al. [40]): random-sampling layout + a standard TSP GA, one vehicle."""
    from ..layout import make_layout
    from ..routing import solve_tsp_baseline

    if len(scenario.vehicles) != 1:
        raise BenchInputError(f"the baseline plans for one vehicle, the scenario has {len(scenario.vehicles)}",
                              file=case.scenario_path)
    vehicle = scenario.vehicles[0]
    layout = make_layout(scenario, "baseline", seed=case.seed)
    t_layout = time.perf_counter() - t0
    t1 = time.perf_counter()
    routed = solve_tsp_baseline(layout.points, vehicle.start, scenario.planner, case.seed)
    t_routing = time.perf_counter() - t1
    route = routed.routes[0] if hasattr(routed, "routes") else routed
    length = float(route.length_nmi)
    time_h = float(getattr(route, "time_h", length / vehicle.speed_kn))
    return CaseResult(
        case=case,
        points=int(len(layout.points)),
        points_by_class=_count_classes(layout.value_class),
        coverage=float(layout.coverage.fraction),
        coverage_verified=bool(layout.coverage.verified),
        vehicles=(VehicleOutcome(vehicle.name, vehicle.vehicle_class.name, vehicle.vehicle_class.serves,
                                 len(route.order), length, time_h),),
        history_best=_history_best(routed),
        seconds={"layout": t_layout, "routing": t_routing, "total": time.perf_counter() - t0},
        plan=None,
    )


def _count_classes(value_class) -> dict[str, int]:
    out: dict[str, int] = {}
    for c in value_class:
        out[str(c)] = out.get(str(c), 0) + 1
    return out


def _history_best(routed) -> tuple[float, ...]:
    history = getattr(routed, "history", None)
    best = getattr(history, "best", None)
    if best is None:
        return ()
    return tuple(float(x) for x in np.asarray(best, dtype=float).ravel())

"""Routing a scenario's detection-point layout: one route problem for the whole fleet."""

from __future__ import annotations


import numpy as np

from ..errors import ScenarioError
from ..scenario import Scenario
from .problem import RouteVehicle, RoutingProblem, RoutingResult
from .solve import Progress, solve_routes


def problem_for_scenario(scenario: Scenario, layout) -> RoutingProblem:
    """Vehicles of a class may visit only the points of the value class the class serves."""
    points = np.asarray(layout.points, dtype=float).reshape(-1, 2)
    value_class = tuple(layout.value_class)
    if len(value_class) != len(points):
        raise ScenarioError(f"the layout has {len(points)} points but {len(value_class)} value classes", key="layout")
    vc = np.array(value_class, dtype=object)
    vehicles = []
    for v in scenario.vehicles:
        cls = v.vehicle_class
        if cls.serves == "all":
            allowed = np.arange(len(points))
        else:
            allowed = np.flatnonzero((vc == cls.serves) | (vc == "all"))
        if len(allowed) == 0:
            raise ScenarioError(f"the layout has no {cls.serves}-value points for class {cls.name!r}",
                                key=f"vehicle_classes.{cls.name}")
        vehicles.append(RouteVehicle(v.name, v.start, speed_kn=cls.speed_kn, dwell_s=cls.dwell_s,
                                     endurance_nmi=cls.endurance_nmi, allowed=allowed,
                                     obstacles=scenario.class_no_go.get(cls.name, ())))
    planner = scenario.planner
    paper = planner.routing == "paper"
    return RoutingProblem(
        points=points,
        vehicles=tuple(vehicles),
        obstacles=tuple(o.polygon for o in scenario.obstacles),
        area=scenario.area.polygon,
        closed=scenario.return_to_start,
        safety_margin_nmi=planner.safety_margin_nmi,
        cost_mode="penalty" if paper else "visibility",
        penalty_alpha=planner.penalty_alpha,
        # the paper minimises the longest (penalised) path; the default honours the planner's objective
        objective="distance" if paper else planner.objective,
    )


def route_scenario(scenario: Scenario, layout, *, seed: int | None = None, progress: Progress = None,
                   executor=None) -> RoutingResult:
    """``executor``: where the starts of the sub-problems run (see :func:`solve_routes`)."""
    problem = problem_for_scenario(scenario, layout)
    return solve_routes(problem, scenario.planner, seed=scenario.seed if seed is None else seed, progress=progress,
                        executor=executor)

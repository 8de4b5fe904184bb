"""Routing: obstacle-aware travel costs, connectivity-constrained k-means and the
dual-chromosome GA for min-max routes of heterogeneous vehicles.

    problem = RoutingProblem(points, vehicles=(RouteVehicle("uuv1", start=(0, 0)), ...), obstacles=...)
    result = solve_routes(problem, params, seed=0)

Travel costs: missionplan.routing.costs; decomposition: .decompose; the GA and local search:
.solve over the compiled kernels in ._kernels (the GA) and ._search_kernels (the default
method's local search), compiled once after an install by .jit (``prepare_routing``); a
route's path with its detours: .paths; a scenario's layout: .scenario_routes; the
``missionplan route`` command: .standalone.
"""

import importlib

# Loaded when first used: the router's kernels import numba (a second or more), and the preflight
# (``missionplan validate``) needs only the costs module.
_EXPORTS = {
    "CostMatrix": ".costs", "build_cost_matrix": ".costs", "leg_is_clear": ".costs",
    "connected_kmeans": ".decompose", "kmeans": ".decompose",
    "path_through": ".paths",
    "GAHistory": ".problem", "RouteVehicle": ".problem", "RoutingProblem": ".problem", "RoutingResult": ".problem",
    "VehicleRoute": ".problem",
    "route_scenario": ".scenario_routes",
    "StopRule": ".solve", "prepare_routing": ".solve", "solve_routes": ".solve", "solve_tsp_baseline": ".solve",
    "read_points_csv": ".standalone", "route_points": ".standalone",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

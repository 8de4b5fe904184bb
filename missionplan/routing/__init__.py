"""Routing: obstacle-aware travel costs, connectivity-constrained k-means and the
dual-chromosome GA for min-max routes of heterogeneous vehicles.

    problem = RoutingProblem(points, vehicles=(RouteVehicle("uuv1", start=(0, 0)), ...), obstacles=...)
    result = solve_routes(problem, params, seed=0)
"""

from .costs import CostMatrix, build_cost_matrix, leg_is_clear
from .decompose import connected_kmeans, kmeans
from .problem import GAHistory, RouteVehicle, RoutingProblem, RoutingResult, VehicleRoute
from .scenario_routes import route_scenario
from .solve import solve_routes, solve_tsp_baseline

__all__ = [
    "CostMatrix", "GAHistory", "RouteVehicle", "RoutingProblem", "RoutingResult", "VehicleRoute",
    "build_cost_matrix", "connected_kmeans", "kmeans", "leg_is_clear", "route_scenario", "solve_routes",
    "solve_tsp_baseline",
]

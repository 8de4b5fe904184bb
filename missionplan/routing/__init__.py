"""Routing: obstacle-aware travel costs, connectivity-constrained k-means and the
dual-chromosome GA for min-max routes of heterogeneous vehicles.

    problem = RoutingProblem(points, vehicles=(RouteVehicle("uuv1", start=(0, 0)), ...), obstacles=...)
    result = solve_routes(problem, params, seed=0)

Travel costs: missionplan.routing.costs; decomposition: .decompose; the GA and local search:
.solve over the compiled kernels in ._kernels; a scenario's layout: .scenario_routes; the
``missionplan route`` command: .standalone.
"""

from .costs import CostMatrix, build_cost_matrix, leg_is_clear
from .decompose import connected_kmeans, kmeans
from .problem import GAHistory, RouteVehicle, RoutingProblem, RoutingResult, VehicleRoute
from .scenario_routes import route_scenario
from .solve import solve_routes, solve_tsp_baseline
from .standalone import read_points_csv, route_points

__all__ = [
    "CostMatrix", "GAHistory", "RouteVehicle", "RoutingProblem", "RoutingResult", "VehicleRoute",
    "build_cost_matrix", "connected_kmeans", "kmeans", "leg_is_clear", "read_points_csv", "route_points",
    "route_scenario", "solve_routes", "solve_tsp_baseline",
]

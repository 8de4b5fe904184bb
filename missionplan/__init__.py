"""missionplan: full-coverage search planning for heterogeneous UUV fleets.

Pipeline: scenario -> value regions -> detection-point layout -> routing -> missions -> files.
"""

from .errors import CoverageError, InfeasiblePlanError, MissionFileError, MissionPlanError, ScenarioError, UserInputError
from .frame import GeoPoint, LocalFrame
from .mission import Autopilot, FenceCircle, FencePolygon, MavCmd, MavFrame, MavType, Mission, MissionItem, MissionType
from .regions import ValueRegions, classify_regions
from .scenario import (
    Circle,
    Obstacle,
    PlannerParams,
    Scenario,
    SeaArea,
    ValueMap,
    Vehicle,
    VehicleClass,
    load_scenario,
    scenario_from_dict,
)

# The pipeline's names load on first use (PEP 562): ``import missionplan`` stays light for code that
# only reads scenarios or mission files, while the router's numba kernels load only when planning.
_LAZY = {
    "plan": ".pipeline", "Plan": ".pipeline", "VehiclePlan": ".pipeline", "exported_path_nmi": ".pipeline",
    "make_layout": ".layout", "Layout": ".layout", "check_coverage": ".layout",
    "route_scenario": ".routing", "solve_routes": ".routing", "RoutingResult": ".routing",
    "VehicleRoute": ".routing",
    "build_mission": ".missions",
    "read_mission": ".files", "write_mission": ".files", "read_plan": ".files", "write_plan": ".files",
    "read_wpl": ".files", "write_wpl": ".files",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "Layout", "Plan", "RoutingResult", "VehiclePlan", "VehicleRoute", "build_mission", "check_coverage",
    "exported_path_nmi", "make_layout", "plan", "read_mission", "read_plan", "read_wpl", "route_scenario",
    "solve_routes", "write_mission", "write_plan", "write_wpl",
    "Autopilot", "Circle", "CoverageError", "FenceCircle", "FencePolygon", "GeoPoint", "InfeasiblePlanError",
    "LocalFrame", "MavCmd", "MavFrame", "MavType", "Mission", "MissionFileError", "MissionItem", "MissionPlanError",
    "MissionType", "Obstacle", "PlannerParams", "Scenario", "ScenarioError", "SeaArea", "UserInputError", "ValueMap",
    "ValueRegions", "Vehicle", "VehicleClass", "classify_regions", "load_scenario", "scenario_from_dict",
]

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

__all__ = [
    "Autopilot", "Circle", "CoverageError", "FenceCircle", "FencePolygon", "GeoPoint", "InfeasiblePlanError",
    "LocalFrame", "MavCmd", "MavFrame", "MavType", "Mission", "MissionFileError", "MissionItem", "MissionPlanError",
    "MissionType", "Obstacle", "PlannerParams", "Scenario", "ScenarioError", "SeaArea", "UserInputError", "ValueMap",
    "ValueRegions", "Vehicle", "VehicleClass", "classify_regions", "load_scenario", "scenario_from_dict",
]

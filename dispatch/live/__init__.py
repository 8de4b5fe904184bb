"""Live fleet operations: start the mission, watch every vehicle, re-plan when one is lost.

    from dispatch.live import FleetOperation
    op = FleetOperation("out/plan", "fleet.toml", arm=True, log="run.jsonl")
    for event in op:                 # or: async for event in op.events()
        print(event.to_json())
    op.write_report("report.json")   # and report.png beside it

Re-planning is a callable ``policy(ReplanRequest) -> ReplanResult`` (default
:func:`missionplan.replan.replan_remaining`), so a fleet script can decide differently.
"""

from .engine import FleetOperation, FleetState, VehicleState
from .events import (FleetEvent, ItemReached, MissionSwitched, ReplanFinished, ReplanStarted, RunEnded, RunStarted,
                     SearchComplete, StartResult, StatusChanged, UploadFinished, UploadStarted)
from .log import RunLogError, read_log
from .report import OperationReport
from .settings import OperationSettings, load_operation_settings
from .view import LiveView

__all__ = [
    "FleetOperation", "FleetState", "VehicleState", "OperationReport", "OperationSettings",
    "load_operation_settings", "LiveView", "read_log", "RunLogError",
    "FleetEvent", "RunStarted", "UploadStarted", "UploadFinished", "StartResult", "ItemReached", "StatusChanged",
    "ReplanStarted", "ReplanFinished", "MissionSwitched", "SearchComplete", "RunEnded",
]

"""dispatch: upload every vehicle's mission over MAVLink at once, verified by read-back.

    from dispatch import load_fleet, upload_fleet
    report = upload_fleet("out/", load_fleet("examples/fleet.toml"))
    report.ok, [v.line() for v in report.vehicles]
"""

from .fleet import Fleet, FleetFileError, VehicleLink, load_fleet
from .report import FleetReport, PingReport, PingResult, VehicleReport
from .runner import clear_fleet, download_fleet, load_plan_dir, ping_fleet, upload_fleet

__all__ = [
    "Fleet", "FleetFileError", "VehicleLink", "load_fleet",
    "FleetReport", "VehicleReport", "PingReport", "PingResult",
    "upload_fleet", "download_fleet", "clear_fleet", "ping_fleet", "load_plan_dir",
]

"""What happened to each vehicle: frozen reports, printable and JSON-serialisable."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True, slots=True)
class VehicleReport:
    name: str
    sysid: int
    ok: bool
    reason: str  # "" when ok; otherwise why it failed, in words
    items: int  # mission items on the wire (with ArduPilot's home)
    retries: int
    bytes_sent: int
    bytes_received: int
    seconds: float
    verified: bool
    fence_items: int = 0
    rally_items: int = 0
    fence: str = "none"  # none | uploaded | verified | cleared | unsupported
    rally: str = "none"
    started: bool = False
    autopilot: int | None = None
    vehicle_type: int | None = None
    notes: tuple[str, ...] = ()

    def line(self) -> str:
        status = "ok" if self.ok else "FAILED"
        what = f"{self.items} items" + (", verified" if self.verified else "")
        if self.fence != "none":
            what += f", fence {self.fence}"
        if self.rally != "none":
            what += f", rally {self.rally}"
        if self.started:
            what += ", started"
        tail = f": {self.reason}" if self.reason else ""
        notes = "".join(f"; {n}" for n in self.notes)
        return (f"{self.name} (sysid {self.sysid}) {status} - {what}, {self.retries} retries, "
                f"{self.bytes_sent} B sent, {self.bytes_received} B received, {self.seconds:.2f} s{tail}{notes}")


@dataclass(frozen=True, slots=True)
class FleetReport:
    vehicles: tuple[VehicleReport, ...]
    seconds: float
    backend: str
    warnings: tuple[str, ...] = ()
    skipped: tuple[str, ...] = field(default=())  # plan vehicles without a fleet entry

    @property
    def ok(self) -> bool:
        return bool(self.vehicles) and all(v.ok for v in self.vehicles)

    def by_name(self) -> dict[str, VehicleReport]:
        return {v.name: v for v in self.vehicles}

    def failed(self) -> list[VehicleReport]:
        return [v for v in self.vehicles if not v.ok]

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "backend": self.backend,
            "seconds": round(self.seconds, 4),
            "warnings": list(self.warnings),
            "skipped": list(self.skipped),
            "vehicles": [dict(asdict(v), notes=list(v.notes), seconds=round(v.seconds, 4)) for v in self.vehicles],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"


@dataclass(frozen=True, slots=True)
class PingResult:
    name: str
    sysid: int
    answered: bool
    autopilot: int | None = None
    vehicle_type: int | None = None
    component_id: int | None = None
    reason: str = ""

    def line(self) -> str:
        if not self.answered:
            return f"{self.name} (sysid {self.sysid}): no heartbeat - {self.reason}"
        from pymavlink.dialects.v20 import common as mavlink2

        ap = mavlink2.enums["MAV_AUTOPILOT"].get(self.autopilot)
        vt = mavlink2.enums["MAV_TYPE"].get(self.vehicle_type)
        return (f"{self.name} (sysid {self.sysid}, compid {self.component_id}): "
                f"autopilot {ap.name if ap else self.autopilot}, type {vt.name if vt else self.vehicle_type}"
                + (f" - {self.reason}" if self.reason else ""))


@dataclass(frozen=True, slots=True)
class PingReport:
    vehicles: tuple[PingResult, ...]
    warnings: tuple[str, ...] = ()
    others: tuple[str, ...] = ()  # systems heard that the fleet file does not name

    @property
    def ok(self) -> bool:
        return all(v.answered for v in self.vehicles)

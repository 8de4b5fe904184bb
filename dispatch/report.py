"""What happened to each vehicle: frozen reports, printable and JSON-serialisable."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field


@dataclass(frozen=True, slots=True)
class VehicleReport:
    """One vehicle's upload.

    Item counts are those of the plan file: ``mission_items`` counts the mission as the .plan
    (and ``missionplan plan``'s summary.json, and ``dispatch download``) hold it, without the
    home.  ``wire_items`` is what the mission upload sent: ArduPilot's home at seq 0 on top.
    """

    name: str
    system_id: int
    ok: bool
    reason: str  # "" when ok; otherwise why it failed, in words
    mission_items: int  # the plan's mission items (no home item)
    wire_items: int  # MISSION_ITEM_INTs of the mission upload (ArduPilot: the home at seq 0 as well)
    retries: int
    bytes_sent: int
    bytes_received: int
    seconds: float
    mission: str = "not sent"  # not sent | failed | uploaded | verified
    fence_items: int = 0
    rally_items: int = 0
    fence: str = "none"  # none | uploaded | verified | cleared | unsupported
    rally: str = "none"
    started: bool = False
    autopilot: int | None = None
    vehicle_type: int | None = None
    notes: tuple[str, ...] = ()
    strangers: int = 0  # datagrams its udpout: link ignored, from addresses other than the vehicle's

    @property
    def verified(self) -> bool:
        """The vehicle holds the plan's mission: read back and compared item by item."""
        return self.mission == "verified"

    def line(self) -> str:
        status = "ok" if self.ok else "FAILED"
        home = self.wire_items - self.mission_items
        on_wire = f" (+ home at seq 0: {self.wire_items} on the wire)" if home == 1 else ""
        if self.mission in ("uploaded", "verified"):
            what = f"{self.mission_items} mission items {self.mission}{on_wire}"
        else:
            what = f"mission of {self.mission_items} items {self.mission}"
        if self.fence != "none":
            what += f", fence {self.fence}"
        if self.rally != "none":
            what += f", rally {self.rally}"
        if self.started:
            what += ", started"
        tail = f": {self.reason}" if self.reason else ""
        notes = "".join(f"; {n}" for n in self.notes) + strangers_note(self.strangers)
        return (f"{self.name} (system id {self.system_id}) {status} - {what}, {self.retries} retries, "
                f"{self.bytes_sent} B sent, {self.bytes_received} B received, {self.seconds:.2f} s{tail}{notes}")


def strangers_note(count: int) -> str:
    """What a result line says of the datagrams a vehicle's link ignored (nothing when there were none)."""
    return f"; {count} datagrams from other addresses ignored" if count else ""


@dataclass(frozen=True, slots=True)
class FleetReport:
    vehicles: tuple[VehicleReport, ...]
    seconds: float
    backend: str
    warnings: tuple[str, ...] = ()
    skipped: tuple[str, ...] = field(default=())  # plan vehicles without a fleet entry (not uploaded)
    notes: tuple[str, ...] = field(default=())  # e.g. fleet vehicles the plan leaves idle (nothing to upload)

    @property
    def ok(self) -> bool:
        """Every vehicle of the plan got its mission: none failed and none was skipped."""
        return bool(self.vehicles) and all(v.ok for v in self.vehicles) and not self.skipped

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
            "notes": list(self.notes),
            "vehicles": [dict(asdict(v), verified=v.verified, notes=list(v.notes), seconds=round(v.seconds, 4))
                         for v in self.vehicles],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"


@dataclass(frozen=True, slots=True)
class PingResult:
    name: str
    system_id: int
    answered: bool
    autopilot: int | None = None
    vehicle_type: int | None = None
    component_id: int | None = None
    reason: str = ""

    def line(self) -> str:
        if not self.answered:
            return f"{self.name} (system id {self.system_id}): no heartbeat - {self.reason}"
        from pymavlink.dialects.v20 import common as mavlink2

        ap = mavlink2.enums["MAV_AUTOPILOT"].get(self.autopilot)
        vt = mavlink2.enums["MAV_TYPE"].get(self.vehicle_type)
        return (f"{self.name} (system id {self.system_id}, component id {self.component_id}): "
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

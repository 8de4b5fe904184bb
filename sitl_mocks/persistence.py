"""What a mock vehicle holds, as JSON: the store_dir file (``vehicle-SYSID.json``) and :meth:`MockVehicle.snapshot`.

Written atomically (a temporary file renamed over the old one), so a reader never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from .flavours import FENCE, MISSION, RALLY


def _json_number(value: float) -> float | str:
    return value if math.isfinite(value) else str(value)  # JSON has no NaN


def plan_json(items: list[dict], opaque_id: int) -> dict:
    items = [{k: (_json_number(v) if isinstance(v, float) else v) for k, v in item.items()} for item in items]
    return {"count": len(items), "opaque_id": opaque_id, "items": items}


def snapshot(vehicle: Any) -> dict:
    """Everything :class:`~sitl_mocks.vehicle.MockVehicle` holds, from its public API (call under its lock)."""
    return {
        "system_id": vehicle.system_id,
        "component_id": vehicle.component_id,
        "flavour": vehicle.flavour.name,
        "autopilot": vehicle.flavour.autopilot,
        "mav_type": vehicle.mav_type,
        "port": vehicle.port,
        "uid": vehicle.uid,
        "home": list(vehicle.home),
        "mission": plan_json(vehicle.mission_items(MISSION), vehicle.opaque_id(MISSION)),
        "fence": plan_json(vehicle.mission_items(FENCE), vehicle.opaque_id(FENCE)),
        "rally": plan_json(vehicle.mission_items(RALLY), vehicle.opaque_id(RALLY)),
        "uploads": vehicle.upload_log,
        "stats": dict(vehicle.stats),
    }


def atomic_write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_snapshot(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")

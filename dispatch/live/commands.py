"""Jobs (see :mod:`dispatch.jobs`) that start, redirect and read back a running vehicle.

Starting a mission, as each firmware takes it:
- ArduPilot (ArduSub): set the first item current (MAV_CMD_DO_SET_MISSION_CURRENT), arm
  (MAV_CMD_COMPONENT_ARM_DISARM), then MAV_CMD_MISSION_START (params 0, 0: from the current item),
  which ArduSub accepts only when armed and which puts it in AUTO; if it is refused, DO_SET_MODE to
  AUTO (custom mode 3 on a sub, 10 on a boat or rover).
- PX4: the same three steps; PX4 takes MISSION_START (param1 the first item) as "switch to
  AUTO.MISSION" and sets off once armed; the fallback is DO_SET_MODE with main mode AUTO (4), sub
  mode MISSION (4).
A refusal is reported with the command's MAV_RESULT and the STATUSTEXT the vehicle sent with it
(ArduPilot explains a refused arming in "PreArm: ..." messages).
"""

from __future__ import annotations

import time

from ..protocol import TransferError, command_result_name
from .telemetry import MAV_AUTOPILOT_PX4, PX4_MISSION, VehicleTelemetry, auto_mode

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_MISSION_START = 300
MAV_CMD_DO_SET_MODE = 176
MAV_RESULT_ACCEPTED = 0
REASON_WAIT_S = 0.3  # how long to listen for the STATUSTEXT that explains a refusal


def _listen(seconds: float):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        yield end - time.monotonic()


def _explained(tel: VehicleTelemetry, since: float, what: str):
    """Job: ``what`` with the vehicle's STATUSTEXT since ``since`` appended."""
    yield from _listen(REASON_WAIT_S)
    texts = tel.texts_since(since)
    return what + (f" ({'; '.join(texts)})" if texts else "")


def _start_mission(vehicle, tel: VehicleTelemetry, first: int, last: int):
    """Job: MISSION_START, else DO_SET_MODE into the mission mode; returns the refusal or "".

    The current item is set beforehand.  ArduPilot takes no item range with MISSION_START, so it
    gets (0, 0), "from the current item"; PX4 takes the first item (param1) and no last one, so a
    mission extended later by a re-plan is flown to its new end."""
    since = time.monotonic()
    span = (float(first), 0.0) if tel.autopilot == MAV_AUTOPILOT_PX4 else (0.0, 0.0)
    result = yield from vehicle.client.command(MAV_CMD_MISSION_START, *span)
    if result == MAV_RESULT_ACCEPTED:
        return ""
    base, custom = auto_mode(tel.autopilot or 0, tel.mav_type)
    sub = float(PX4_MISSION) if tel.autopilot == MAV_AUTOPILOT_PX4 else 0.0
    mode = yield from vehicle.client.command(MAV_CMD_DO_SET_MODE, float(base), float(custom), sub)
    if mode == MAV_RESULT_ACCEPTED:
        return ""
    return (yield from _explained(tel, since, f"mission start refused: MISSION_START {command_result_name(result)}, "
                                              f"DO_SET_MODE {command_result_name(mode)}"))


def start_job(vehicle, tel: VehicleTelemetry, first: int, last: int):
    """Job: arm the vehicle and start its mission at item ``first``; returns ``(ok, reason)``."""
    try:
        yield from vehicle.set_current(first)
        since = time.monotonic()
        armed = yield from vehicle.client.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        if armed != MAV_RESULT_ACCEPTED:
            return False, (yield from _explained(tel, since, f"arming refused: {command_result_name(armed)}"))
        refused = yield from _start_mission(vehicle, tel, first, last)
        return (not refused), refused
    except TransferError as exc:
        return False, exc.reason


def switch_job(vehicle, tel: VehicleTelemetry, seq: int, last: int, restart: bool):
    """Job: go on with the mission from item ``seq`` (and start it again if it had ended); ``(ok, reason)``."""
    try:
        yield from vehicle.set_current(seq)
        if restart:
            refused = yield from _start_mission(vehicle, tel, seq, last)
            if refused:
                return False, refused
        return True, ""
    except TransferError as exc:
        return False, exc.reason


def download_job(vehicle, heartbeat_timeout: float):
    """Job: the wire items of the mission the vehicle holds; raises TransferError."""
    from missionplan.mission import MissionType

    if (yield from vehicle.wait_heartbeat(heartbeat_timeout)) is None:
        raise TransferError(f"no heartbeat within {heartbeat_timeout:g} s", "timeout")
    return (yield from vehicle.download(MissionType.MISSION))

"""Jobs (see :mod:`dispatch.jobs`) that start, redirect and read back a running vehicle.

Starting a mission, as each firmware takes it:
- ArduPilot (ArduSub): set the first item current (MAV_CMD_DO_SET_MISSION_CURRENT), arm
  (MAV_CMD_COMPONENT_ARM_DISARM) in the mode it is in, see a heartbeat that says it stayed armed
  (ArduSub disarms at once when its GCS-heartbeat failsafe has fired), then MAV_CMD_MISSION_START
  (params 0, 0: from the current item; ArduPilot denies any other), which ArduSub accepts only
  when armed and which puts it in AUTO.  Right after boot ArduSub refuses AUTO ("AUTO requires
  position") until its EKF has a position: MISSION_START is then retried every second for up to
  ``ready_wait`` seconds, saying why.  Never DO_SET_MODE AUTO while disarmed: ArduSub takes it
  and runs the mission's items through in place, reporting each one reached.
- PX4: the same steps; PX4 takes MISSION_START (param1 the first item) as "switch to
  AUTO.MISSION" and sets off once armed.
Only a vehicle that does not take MISSION_START (UNSUPPORTED) gets DO_SET_MODE into its mission
mode (custom mode 3 on a sub, 10 on a boat or rover; PX4 main mode AUTO (4), sub mode MISSION (4)).
A refusal is reported with the command's MAV_RESULT and the STATUSTEXT the vehicle sent with it
(ArduPilot explains a refused arming in "PreArm: ..." messages).
"""

from __future__ import annotations

import re
import time

from ..protocol import TransferError, command_result_name
from .telemetry import MAV_AUTOPILOT_PX4, PX4_MISSION, VehicleTelemetry, auto_mode

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_MISSION_START = 300
MAV_CMD_DO_SET_MODE = 176
MAV_RESULT_ACCEPTED, MAV_RESULT_UNSUPPORTED = 0, 3
REASON_WAIT_S = 0.3  # how long to listen for the STATUSTEXT that explains a refusal
START_RETRY_S = 1.0  # between MISSION_STARTs to a vehicle not ready for its mission yet
ARM_CONFIRM_S = 3.0  # how long to wait for a heartbeat that says whether it stayed armed
MAX_DISARMS = 2  # arming again after it disarmed at once, before giving up
_MYGCS = re.compile(r"MYGCS: (\d+), heartbeat lost")


def _listen(seconds: float):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        yield end - time.monotonic()


def _explained(tel: VehicleTelemetry, since: float, what: str):
    """Job: ``what`` with the vehicle's STATUSTEXT since ``since`` appended."""
    yield from _listen(REASON_WAIT_S)
    return _with_texts(what, tel.texts_since(since))


def _with_texts(what: str, texts: list[str]) -> str:
    return what + (f" ({'; '.join(texts)})" if texts else "")


def _stays_armed(tel: VehicleTelemetry, since: float):
    """Job: False when the first heartbeat after ``since`` says disarmed, True when it says armed or
    none comes within ``ARM_CONFIRM_S`` (the command was accepted; MISSION_START will tell)."""
    end = since + ARM_CONFIRM_S
    while time.monotonic() < end:
        if tel.heartbeat_at is not None and tel.heartbeat_at > since:
            return tel.armed
        yield 0.02
    return True


def disarmed_reason(texts: list[str], gcs_system_id: int) -> str:
    """Why a vehicle disarmed right after arming, from its STATUSTEXT."""
    heard = next((m for m in map(_MYGCS.search, texts) if m), None)
    if heard is None:
        return _with_texts("disarmed right after arming", texts)
    wanted = int(heard.group(1))
    if wanted != gcs_system_id:
        return (f"disarmed right after arming: its GCS failsafe listens for the heartbeat of system {wanted} "
                f"(MAV_GCS_SYSID), this ground station is system {gcs_system_id} (the fleet file's [gcs] system_id)")
    return (f"disarmed right after arming: it lost this ground station's heartbeat (GCS failsafe: "
            f"{'; '.join(texts)})")


def _set_mode(vehicle, tel: VehicleTelemetry):
    """Job: DO_SET_MODE into the mission mode; returns the MAV_RESULT."""
    base, custom = auto_mode(tel.autopilot or 0, tel.mav_type)
    sub = float(PX4_MISSION) if tel.autopilot == MAV_AUTOPILOT_PX4 else 0.0
    return (yield from vehicle.client.command(MAV_CMD_DO_SET_MODE, float(base), float(custom), sub))


def _start_mission(vehicle, tel: VehicleTelemetry, first: int):
    """Job: MISSION_START (DO_SET_MODE into the mission mode only where MISSION_START is not
    supported); returns ``(result, what)``, ``what`` saying what was refused.

    The current item is set beforehand.  ArduPilot takes no item range with MISSION_START (it
    denies one), so it gets (0, 0), "from the current item"; PX4 takes the first item (param1) and
    no last one, so a mission extended later by a re-plan is flown to its new end."""
    span = (float(first), 0.0) if tel.autopilot == MAV_AUTOPILOT_PX4 else (0.0, 0.0)
    result = yield from vehicle.client.command(MAV_CMD_MISSION_START, *span)
    if result != MAV_RESULT_UNSUPPORTED:
        return result, f"MISSION_START {command_result_name(result)}"
    mode = yield from _set_mode(vehicle, tel)
    return mode, f"MISSION_START {command_result_name(result)}, DO_SET_MODE {command_result_name(mode)}"


def start_job(vehicle, tel: VehicleTelemetry, first: int, last: int, ready_wait: float = 0.0, note=None):
    """Job: arm the vehicle and start its mission at item ``first``; returns ``(ok, reason)``.

    A vehicle that refuses MISSION_START while armed (ArduSub before its EKF has a position) is
    asked again every ``START_RETRY_S`` for up to ``ready_wait`` seconds; ``note(text)`` is told
    once that it is being waited for."""
    try:
        yield from vehicle.set_current(first)
        give_up = time.monotonic() + ready_wait
        gcs = vehicle.channel.link.hub.gcs_sysid
        disarms, told, arm = 0, False, True
        while True:
            since = time.monotonic()
            if arm:
                armed = yield from vehicle.client.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
                if armed != MAV_RESULT_ACCEPTED:
                    return False, (yield from _explained(tel, since, f"arming refused: {command_result_name(armed)}"))
                if not (yield from _stays_armed(tel, time.monotonic())):
                    disarms += 1
                    if disarms > MAX_DISARMS:
                        yield from _listen(REASON_WAIT_S)
                        return False, disarmed_reason(tel.texts_since(since), gcs)
                    continue
            result, what = yield from _start_mission(vehicle, tel, first)
            if result == MAV_RESULT_ACCEPTED:
                return True, ""
            yield from _listen(REASON_WAIT_S)
            texts = tel.texts_since(since)
            arm = not tel.armed  # disarmed meanwhile: arm again first
            if arm:
                disarms += 1
                if disarms > MAX_DISARMS:
                    return False, disarmed_reason(texts, gcs)
                continue
            if time.monotonic() + START_RETRY_S > give_up:
                waited = f" after trying for {ready_wait:g} s" if ready_wait > 0 else ""
                return False, _with_texts(f"mission start refused{waited}: {what}", texts)
            if not told and note is not None:
                told = True
                note(_with_texts(f"not ready to start: {what}", texts) + f"; trying again for up to {ready_wait:g} s")
            yield from _listen(START_RETRY_S)
    except TransferError as exc:
        return False, exc.reason


def switch_job(vehicle, tel: VehicleTelemetry, seq: int, last: int, restart: bool):
    """Job: go on with the mission from item ``seq`` (and start it again if it had ended); ``(ok, reason)``."""
    try:
        yield from vehicle.set_current(seq)
        if restart:
            since = time.monotonic()
            result, what = yield from _start_mission(vehicle, tel, seq)
            if result != MAV_RESULT_ACCEPTED:
                return False, (yield from _explained(tel, since, f"mission start refused: {what}"))
        return True, ""
    except TransferError as exc:
        return False, exc.reason


def download_job(vehicle, heartbeat_timeout: float):
    """Job: the wire items of the mission the vehicle holds; raises TransferError."""
    from missionplan.mission import MissionType

    if (yield from vehicle.wait_heartbeat(heartbeat_timeout)) is None:
        raise TransferError(f"no heartbeat within {heartbeat_timeout:g} s", "timeout")
    return (yield from vehicle.download(MissionType.MISSION))

"""The vehicle side of the MAVLink mission protocol (missions, fences, rally points), the parts both autopilots share.

:class:`MissionServer` keeps the stored plans and their opaque ids and does a transfer's bookkeeping (requests,
re-requests, timeouts, ACKs, the upload log).  How each message is answered differs between the autopilots:
see :mod:`sitl_mocks.ardupilot_server` and :mod:`sitl_mocks.px4_server`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any, Callable

from . import flavours as fl
from .flavours import ACCEPTED, FENCE, MISSION, NO_SPACE, RALLY, UNSUPPORTED, Flavour
from .link import Address, Link
from .loop import Timer
from .motion import NO_MISSION, MissionRunner

UINT16_MAX = 65535


@dataclass
class Upload:
    mission_type: int
    partner: tuple[int, int]
    addr: Address
    count: int
    started: float
    next_seq: int = 0
    last_seq: int | None = None  # MISSION_WRITE_PARTIAL_LIST: the last seq to take (else count - 1)
    received: int = 0
    buffer: list[dict] = field(default_factory=list)  # PX4, ArduPilot fence: the new plan until complete
    crc: int = 0  # PX4: CRC of the items so far, the opaque_id once complete
    current_seq: int = -1  # PX4: the item sent with current = 1
    last_recv: float = 0.0
    last_request: float = 0.0
    timer: Timer | None = None


def source(msg) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


def mission_type_of(msg) -> int:
    return int(getattr(msg, "mission_type", 0) or 0)


class MissionServer:
    """Plans held and transfers in progress; subclasses answer the messages as their autopilot does."""

    def __init__(self, link: Link, runner: MissionRunner, flavour: Flavour, *, home: tuple[float, float, float],
                 capacity: dict[int, int], rerequest_s: float, upload_timeout_s: float, supports_fence_rally: bool,
                 on_item_received: Callable[[int], None], persist: Callable[[], None],
                 stray_item_errors: bool = False) -> None:
        self.link = link
        self.stray_item_errors = stray_item_errors  # see MockVehicle
        self.stats = link.stats
        self.runner = runner
        self.flavour = flavour
        self.home = home
        self.capacity = capacity
        self.rerequest_s = rerequest_s
        self.upload_timeout_s = upload_timeout_s
        self.supports_fence_rally = supports_fence_rally
        self.plans: dict[int, list[dict]] = {MISSION: [], FENCE: [], RALLY: []}
        self.opaque: dict[int, int] = {MISSION: 0, FENCE: 0, RALLY: 0}
        self.uploads: dict[int, Upload] = {}
        self.upload_log: list[dict] = []
        self._on_item_received = on_item_received  # vehicle faults that strike mid-upload
        self._persist = persist

    def handlers(self) -> dict[str, Callable[[Any, Address], None]]:
        return {
            "MISSION_COUNT": self._on_mission_count,
            "MISSION_ITEM_INT": lambda msg, addr: self._on_mission_item(msg, addr, legacy=False),
            "MISSION_ITEM": lambda msg, addr: self._on_mission_item(msg, addr, legacy=True),
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": lambda msg, addr: self._on_request_item(msg, addr, legacy=False),
            "MISSION_REQUEST": lambda msg, addr: self._on_request_item(msg, addr, legacy=True),
            "MISSION_ACK": self._on_mission_ack,
            "MISSION_CLEAR_ALL": self._on_clear_all,
        }

    # -- what the autopilot does its own way (subclasses) ---------------------------------------------
    def _on_mission_count(self, msg, addr: Address) -> None:
        raise NotImplementedError

    def _on_mission_item(self, msg, addr: Address, legacy: bool) -> None:
        raise NotImplementedError

    def _request_list(self, addr: Address, src: tuple[int, int], mission_type: int) -> None:
        """MISSION_REQUEST_LIST, once counted."""
        raise NotImplementedError

    def _on_request_item(self, msg, addr: Address, legacy: bool) -> None:
        raise NotImplementedError

    def _mission_ack(self, msg) -> None:
        """A ground station's MISSION_ACK, once counted."""
        raise NotImplementedError

    def _may_clear(self, types: list[int], addr: Address, src: tuple[int, int], mission_type: int) -> bool:
        """Whether MISSION_CLEAR_ALL goes ahead; when not, the refusal has been sent."""
        raise NotImplementedError

    def _install(self, upload: Upload) -> int:
        """Keep a complete upload; returns the opaque id for the final ACK."""
        raise NotImplementedError

    def _announce_timeout(self, upload: Upload) -> None:
        """What the vehicle says when a ground station stopped answering mid-upload."""
        raise NotImplementedError

    def _asks_with_request_int(self) -> bool:
        raise NotImplementedError

    def current_flag(self, seq: int) -> int:
        """The ``current`` field of item ``seq`` in a download."""
        raise NotImplementedError

    def tick(self, now: float) -> None:
        """Called at 1 Hz."""

    def forget_transfers(self) -> None:
        """A reboot: every transfer in progress is cancelled."""
        for mission_type in list(self.uploads):
            upload = self.uploads[mission_type]
            self._log_upload(upload, mission_type, upload.count, fl.OPERATION_CANCELLED, upload.partner)
            self._drop_upload(mission_type)

    # -- what the vehicle holds ----------------------------------------------------------------------
    def mission_items(self, mission_type: int) -> list[dict]:
        items = [dict(item) for item in self.plans[mission_type]]
        for item in items:
            item["current"] = self.current_flag(item["seq"])
        return items

    def mission_total(self) -> int:
        count = len(self.plans[MISSION])
        if self.flavour.has_home:
            count -= 1  # MISSION_CURRENT.total excludes home
        return count if count > 0 else UINT16_MAX

    def mission_state(self) -> int:
        if self.mission_total() == UINT16_MAX:
            return NO_MISSION
        return self.runner.state

    def cancel_timers(self) -> None:
        for upload in self.uploads.values():
            if upload.timer is not None:
                upload.timer.cancel()

    # -- messages out --------------------------------------------------------------------------------
    def _send_ack(self, addr: Address, target: tuple[int, int], result: int, mission_type: int,
                  opaque_id: int = 0) -> None:
        msg = self.link.mav.mission_ack_encode(target[0], target[1], result, mission_type)
        payload = struct.pack("<BBBBI", target[0], target[1], result, mission_type, opaque_id)
        self.stats[f"acks_sent_{fl.RESULT_NAMES.get(result, result)}"] += 1
        self.link.reply(addr, msg, payload)

    def _send_count(self, addr: Address, target: tuple[int, int], count: int, mission_type: int,
                    opaque_id: int) -> None:
        msg = self.link.mav.mission_count_encode(target[0], target[1], count, mission_type)
        payload = struct.pack("<HBBBI", count, target[0], target[1], mission_type, opaque_id)
        self.link.reply(addr, msg, payload)

    def _send_request(self, upload: Upload) -> None:
        target = upload.partner
        mav = self.link.mav
        if self._asks_with_request_int():
            msg = mav.mission_request_int_encode(target[0], target[1], upload.next_seq, upload.mission_type)
        else:
            msg = mav.mission_request_encode(target[0], target[1], upload.next_seq, upload.mission_type)
        upload.last_request = self.link.now()
        self.stats["requests_sent"] += 1
        self.link.reply(upload.addr, msg)

    def _send_item(self, addr: Address, target: tuple[int, int], item: dict, *, legacy: bool) -> None:
        current = self.current_flag(item["seq"])
        mav = self.link.mav
        if legacy:
            frame = {fl.F_GLOBAL_INT: fl.F_GLOBAL, fl.F_REL_INT: fl.F_REL, fl.F_TERRAIN_INT: fl.F_TERRAIN}.get(
                item["frame"], item["frame"])
            if frame == fl.F_MISSION:
                x, y = float(item["x"]), float(item["y"])
            else:
                x, y = fl.f32(item["x"] * 1e-7), fl.f32(item["y"] * 1e-7)
            msg = mav.mission_item_encode(target[0], target[1], item["seq"], frame, item["command"], current,
                                          item["autocontinue"], item["param1"], item["param2"], item["param3"],
                                          item["param4"], x, y, item["z"], item["mission_type"])
        else:
            msg = mav.mission_item_int_encode(target[0], target[1], item["seq"], item["frame"], item["command"],
                                              current, item["autocontinue"], item["param1"], item["param2"],
                                              item["param3"], item["param4"], item["x"], item["y"], item["z"],
                                              item["mission_type"])
        self.stats["items_sent"] += 1
        self.link.reply(addr, msg)

    # -- transfer bookkeeping ------------------------------------------------------------------------
    def _log_upload(self, upload: Upload | None, mission_type: int, count: int, result: int, src) -> None:
        now = self.link.now()
        self.upload_log.append({
            "mission_type": mission_type, "count": count, "result": result,
            "result_name": fl.RESULT_NAMES.get(result, str(result)), "partner": list(src),
            "items_received": upload.received if upload else 0,
            "duration_s": round(now - upload.started, 4) if upload else 0.0,
            "t_s": round(now - self.link.boot, 4),
        })
        key = "uploads_accepted" if result == ACCEPTED else "uploads_failed"
        self.stats[key] += 1

    def _refused_at_count(self, addr: Address, src, mission_type: int) -> bool:
        faults = self.link.faults
        if faults.refuse is not None:
            self._send_ack(addr, src, int(faults.refuse), mission_type)
            self._log_upload(None, mission_type, 0, int(faults.refuse), src)
            return True
        if self.link.since_boot() < faults.boot_no_space_s:
            self._send_ack(addr, src, NO_SPACE, mission_type)  # storage not ready yet, as SITL after boot
            self._announce_boot_refusal()
            self._log_upload(None, mission_type, 0, NO_SPACE, src)
            return True
        return False

    def _announce_boot_refusal(self) -> None:
        """What the firmware says when it refuses an upload because it has only just booted."""

    def _new_upload(self, mission_type: int, src, addr: Address, count: int, **fields: Any) -> Upload:
        now = self.link.now()
        return Upload(mission_type, src, addr, count, started=now, last_recv=now, **fields)

    def _begin(self, upload: Upload) -> None:
        self.uploads[upload.mission_type] = upload
        self._send_request(upload)
        self._arm_upload_timer(upload)

    def _item_accepted(self, upload: Upload) -> None:
        upload.next_seq += 1
        upload.received += 1
        upload.last_recv = self.link.now()
        self.stats["items_received"] += 1
        self._on_item_received(upload.received)

    def _request_next_or_finish(self, upload: Upload, last: int) -> None:
        if upload.next_seq > last:
            self._finish_upload(upload)
        else:
            self._send_request(upload)
            self._arm_upload_timer(upload)

    def _finish_upload(self, upload: Upload) -> None:
        mission_type = upload.mission_type
        self.uploads.pop(mission_type, None)
        if upload.timer is not None:
            upload.timer.cancel()
        opaque = self._install(upload)
        # stored and written before the ACK goes out, so whoever sees the ACK sees the file
        self._log_upload(upload, mission_type, upload.count, ACCEPTED, upload.partner)
        self._persist()
        self._send_ack(upload.addr, upload.partner, ACCEPTED, mission_type, opaque)

    def _drop_upload(self, mission_type: int) -> None:
        upload = self.uploads.pop(mission_type, None)
        if upload is not None and upload.timer is not None:
            upload.timer.cancel()

    def _arm_upload_timer(self, upload: Upload) -> None:
        if upload.timer is not None:
            upload.timer.cancel()
        now = self.link.now()
        due = min(upload.last_request + self.rerequest_s, upload.last_recv + self.upload_timeout_s)
        upload.timer = self.link.call_later(max(0.0, due - now), self._upload_tick, upload)

    def _upload_tick(self, upload: Upload) -> None:
        with self.link.lock:
            if self.link.closed or self.uploads.get(upload.mission_type) is not upload:
                return
            now = self.link.now()
            if now - upload.last_recv >= self.upload_timeout_s:
                self._drop_upload(upload.mission_type)
                self._announce_timeout(upload)
                self._log_upload(upload, upload.mission_type, upload.count, fl.OPERATION_CANCELLED, upload.partner)
                self._persist()
                return
            if now - upload.last_request >= self.rerequest_s - 1e-6:
                self.stats["rerequests"] += 1
                self._send_request(upload)
            self._arm_upload_timer(upload)

    # -- handlers shared by both autopilots ----------------------------------------------------------
    def _on_request_list(self, msg, addr: Address) -> None:
        self.stats["downloads_started"] += 1
        self._request_list(addr, source(msg), mission_type_of(msg))

    def _on_mission_ack(self, msg, addr: Address) -> None:
        self.stats["acks_received"] += 1
        self._mission_ack(msg)

    def _on_clear_all(self, msg, addr: Address) -> None:
        mission_type = mission_type_of(msg)
        src = source(msg)
        types = [MISSION, FENCE, RALLY] if mission_type == fl.ALL_TYPES else [mission_type]
        if any(t not in (MISSION, FENCE, RALLY) for t in types):
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return
        if not self._may_clear(types, addr, src, mission_type):
            return
        for t in types:
            self.plans[t] = []
            self.opaque[t] = 0
        if MISSION in types:
            self.runner.reset()
        self.stats["clears"] += 1
        self._persist()
        self._send_ack(addr, src, ACCEPTED, mission_type)

"""The mission protocol as ArduPilot answers it (AP_Mission, MissionItemProtocol_*; observed on ArduSub SITL, docs/firmware-notes.md §6).

Home is item 0 of the mission; uploads are not atomic (the plan is cut to the new count at once, the fence is
kept apart until complete); items are asked for with the legacy MISSION_REQUEST; an item out of order gets
INVALID_SEQUENCE and one from another ground station DENIED; MISSION_WRITE_PARTIAL_LIST replaces a range.
"""

from __future__ import annotations

from . import flavours as fl
from .flavours import ACCEPTED, DENIED, ERROR, FENCE, INVALID_SEQUENCE, MISSION, NO_SPACE, RALLY, UNSUPPORTED
from .link import Address
from .mission_server import MissionServer, Upload, mission_type_of, source
from .motion import ACTIVE, COMPLETE, NOT_STARTED


class ArduPilotMissionServer(MissionServer):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.plans[MISSION] = [self._home_item()]

    def handlers(self):
        return super().handlers() | {"MISSION_WRITE_PARTIAL_LIST": self._on_write_partial_list}

    def _home_item(self) -> dict:
        lat, lon, alt = self.home
        return fl.make_item(0, fl.F_GLOBAL, 16, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)),
                            z=fl.ap_alt_cm(alt))

    def current_flag(self, seq: int) -> int:
        return 0  # ArduPilot sends current = 0 on download

    def _asks_with_request_int(self) -> bool:
        return False  # ArduPilot asks with the legacy MISSION_REQUEST (observed, firmware-notes §6)

    def _type_supported(self, mission_type: int, addr: Address, src) -> bool:
        """No fence/rally over MAVLink 1, none at all on a build without them."""
        if mission_type == MISSION:
            return True
        if mission_type not in (FENCE, RALLY) or not self.supports_fence_rally:
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return False
        if self.link.mavlink_version == 1:
            self.link.statustext(4, "Need mavlink2 for item transfer")
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return False
        return True

    # -- upload --------------------------------------------------------------------------------------
    def _on_mission_count(self, msg, addr: Address) -> None:
        mission_type = mission_type_of(msg)
        src = source(msg)
        count = int(msg.count)
        if not self._type_supported(mission_type, addr, src):
            return
        running = self.uploads.get(mission_type)
        if running is not None:
            if running.partner != src:
                self.stats["denied"] += 1
                self._send_ack(addr, src, DENIED, mission_type)
                return
            self._drop_upload(mission_type)  # the same ground station starts over
        self.stats["uploads_started"] += 1
        if self._refused_at_count(addr, src, mission_type):
            return
        if count > self.capacity[mission_type]:
            self._send_ack(addr, src, NO_SPACE, mission_type)
            self.link.statustext(4, f"Only {self.capacity[mission_type]} items are supported")
            self._log_upload(None, mission_type, count, NO_SPACE, src)
            return
        # mission and rally points are not atomic: the stored plan is cut to the new count straight away
        # (firmware-notes §6); the fence is collected apart and written when complete (MissionItemProtocol_Fence)
        if mission_type != FENCE:
            del self.plans[mission_type][count:]
        upload = self._new_upload(mission_type, src, addr, count)
        if count == 0:
            self._finish_upload(upload)
            return
        self._begin(upload)

    def _on_write_partial_list(self, msg, addr: Address) -> None:
        """Replace items start..end of the plan held (MAVProxy ``wp update``); PX4 has no such thing."""
        mission_type = mission_type_of(msg)
        src = source(msg)
        if not self._type_supported(mission_type, addr, src):
            return
        if mission_type in self.uploads:
            self._send_ack(addr, src, DENIED, mission_type)
            return
        count = len(self.plans[mission_type])
        start, end = int(msg.start_index), int(msg.end_index)
        if start < 0 or start > count or end > count or end < start:
            self.link.statustext(4, "Flight plan update rejected")
            self._send_ack(addr, src, ERROR, mission_type)
            return
        upload = self._new_upload(mission_type, src, addr, count, next_seq=start, last_seq=end)
        if mission_type == FENCE:
            upload.buffer = [dict(item) for item in self.plans[FENCE]]
        self._begin(upload)

    def _on_mission_item(self, msg, addr: Address, legacy: bool) -> None:
        mission_type = mission_type_of(msg)
        src = source(msg)
        upload = self.uploads.get(mission_type)
        if upload is None:
            # GCS_MAVLINK::handle_mission_item: an item when no upload runs (a ground station's
            # resend of the last one after the upload ended, or after a reboot) is answered with ERROR
            self.stats["items_without_transfer"] += 1
            if self.stray_item_errors and self._type_supported(mission_type, addr, src):
                self._send_ack(addr, src, ERROR, mission_type)
            return
        if msg.seq != upload.next_seq:
            self.stats["invalid_sequence"] += 1
            self._send_ack(addr, src, INVALID_SEQUENCE, mission_type)
            return
        if src != upload.partner:
            self.stats["denied"] += 1
            self._send_ack(addr, src, DENIED, mission_type)
            return
        if legacy:
            self.stats["legacy_items"] += 1
        item = fl.item_from_message(msg, legacy=legacy, flavour=self.flavour)
        result, stored = self.flavour.store(item, mission_type)
        if result == ACCEPTED and item["command"] == fl.DO_JUMP and mission_type == MISSION:
            target = int(stored["param1"])  # type: ignore[index]
            if target == 0 or (target >= len(self.plans[MISSION]) and target >= upload.count):
                result = ERROR  # DO_JUMP to home or past the end
        if result != ACCEPTED:
            self._send_ack(addr, src, result, mission_type)
            self._drop_upload(mission_type)
            self._log_upload(upload, mission_type, upload.count, result, src)
            self._persist()
            return
        assert stored is not None
        stored["mission_type"] = mission_type
        if mission_type == MISSION and item["seq"] == 0:
            stored = self._home_item()  # seq 0 is home, whatever was sent
        plan = upload.buffer if mission_type == FENCE else self.plans[mission_type]
        if item["seq"] < len(plan):
            plan[item["seq"]] = stored
        else:
            plan.append(stored)
        self._item_accepted(upload)
        if upload.mission_type not in self.uploads:
            return  # a fault ended the transfer
        last = upload.last_seq if upload.last_seq is not None else upload.count - 1
        if upload.next_seq > last:
            self.link.statustext(6, "Flight plan received")
        self._request_next_or_finish(upload, last)

    def _finish_upload(self, upload: Upload) -> None:
        # AC_PolyFence_loader::write_fence: the whole fence must fit the fence storage (8 bytes an item)
        if upload.mission_type == FENCE and fl.ap_fence_bytes(upload.buffer) > 8 * self.capacity[FENCE]:
            self._drop_upload(FENCE)
            self.link.statustext(4, "Fence exceeds storage size")
            self._log_upload(upload, FENCE, upload.count, ERROR, upload.partner)
            self._send_ack(upload.addr, upload.partner, ERROR, FENCE)
            return
        super()._finish_upload(upload)

    def _install(self, upload: Upload) -> int:
        if upload.mission_type == FENCE:
            self.plans[FENCE] = upload.buffer
        elif upload.mission_type == MISSION and self.runner.state in (COMPLETE, NOT_STARTED):
            self.runner.reset()
        return 0

    def _announce_boot_refusal(self) -> None:
        # the mission library is not ready yet: "0 items" tells a start-up refusal from a full vehicle
        self.link.statustext(4, "Only 0 items are supported")

    def _announce_timeout(self, upload: Upload) -> None:
        self.link.statustext(4, "Mission upload timeout")
        self._send_ack(upload.addr, upload.partner, fl.OPERATION_CANCELLED, upload.mission_type)

    # -- download ------------------------------------------------------------------------------------
    def _request_list(self, addr: Address, src, mission_type: int) -> None:
        if mission_type in (FENCE, RALLY) and not self.supports_fence_rally:
            self._send_count(addr, src, 0, mission_type, 0)  # observed on ArduSub: count 0, not an error
            return
        if not self._type_supported(mission_type, addr, src):
            return
        if mission_type in self.uploads:
            self._send_ack(addr, src, DENIED, mission_type)
            return
        self._send_count(addr, src, len(self.plans[mission_type]), mission_type, self.opaque[mission_type])

    def _on_request_item(self, msg, addr: Address, legacy: bool) -> None:
        mission_type = mission_type_of(msg)
        src = source(msg)
        if mission_type not in self.plans:
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return
        if mission_type in (FENCE, RALLY) and not self.supports_fence_rally:
            self._send_ack(addr, src, UNSUPPORTED, mission_type)
            return
        if not legacy and mission_type in self.uploads:
            self._send_ack(addr, src, DENIED, mission_type)
            return
        plan = self.plans[mission_type]
        seq = int(msg.seq)
        if mission_type == MISSION and seq == 0:
            self._send_item(addr, src, self._home_item(), legacy=legacy)  # home can always be read
            return
        if seq >= len(plan):
            # MissionItemProtocol: INVALID_SEQUENCE, after the count (to educate the ground
            # station) when asked with MISSION_REQUEST_INT (observed: §4 of the SITL notes)
            if not legacy:
                self._send_count(addr, src, len(plan), mission_type, self.opaque[mission_type])
            self._send_ack(addr, src, INVALID_SEQUENCE, mission_type)
            return
        self._send_item(addr, src, plan[seq], legacy=legacy)

    def _mission_ack(self, msg) -> None:
        if msg.type == ACCEPTED:
            self.stats["downloads_acked"] += 1

    def _may_clear(self, types: list[int], addr: Address, src, mission_type: int) -> bool:
        for t in types:
            upload = self.uploads.get(t)
            if upload is not None:
                if upload.partner != src:
                    self.stats["denied"] += 1
                    self._send_ack(addr, src, DENIED, mission_type)
                    self._send_ack(addr, src, ERROR, mission_type)
                    return False
                self._drop_upload(t)
        if MISSION in types and self.runner.state == ACTIVE:
            self._send_ack(addr, src, ERROR, mission_type)  # AP_Mission will not clear a running mission
            return False
        return True

"""The mission protocol as PX4 answers it (mavlink_mission.cpp).

One transfer at a time, of any type; an upload is collected apart and swapped in whole when complete, its
opaque_id the CRC of what was sent; items out of order are dropped silently; downloads go in order; the item
message (MISSION_ITEM_INT or the float MISSION_ITEM) follows what the ground station last used.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import flavours as fl
from .flavours import ACCEPTED, ERROR, FENCE, MISSION, NO_SPACE, RALLY, UNSUPPORTED
from .link import Address
from .mission_server import MissionServer, Upload, mission_type_of, source
from .motion import ACTIVE, PAUSED


@dataclass
class Download:
    mission_type: int
    partner: tuple[int, int]
    count: int
    next_seq: int = 0
    last_recv: float = 0.0


class PX4MissionServer(MissionServer):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.download: Download | None = None
        self.int_mode = True  # MISSION_ITEM_INT / MISSION_REQUEST_INT rather than the float messages
        self.last_type = MISSION
        self.transfer_seq = 0  # of the last upload: the seq after its last item, and its CRC
        self.transfer_crc = 0

    def current_flag(self, seq: int) -> int:
        return 1 if seq == self.runner.current else 0

    def _asks_with_request_int(self) -> bool:
        return self.int_mode

    def tick(self, now: float) -> None:
        self._expire_download(now)

    def forget_transfers(self) -> None:
        super().forget_transfers()
        self.download = None

    # -- upload --------------------------------------------------------------------------------------
    def _on_mission_count(self, msg, addr: Address) -> None:
        mission_type = mission_type_of(msg)
        src = source(msg)
        count = int(msg.count)
        running = next(iter(self.uploads.values()), None)
        if running is not None:
            running.last_recv = self.link.now()
            if running.next_seq == 0:
                self._send_request(running)  # "looks like our MISSION_REQUEST was lost"
            else:
                self.link.statustext(2, "WPM: REJ. CMD: Busy")
                self._send_ack(addr, src, ERROR, mission_type)
            return
        if self.download is not None:
            self.link.statustext(2, "WPM: IGN MISSION_COUNT: Busy")
            self._send_ack(addr, src, ERROR, mission_type)
            return
        self.stats["uploads_started"] += 1
        self.last_type = mission_type
        if mission_type not in (MISSION, FENCE, RALLY) or (mission_type != MISSION and not self.supports_fence_rally):
            self._send_ack(addr, src, fl.INVALID if mission_type not in (MISSION, FENCE, RALLY) else UNSUPPORTED,
                           mission_type)
            return
        if self._refused_at_count(addr, src, mission_type):
            return
        if count > self.capacity[mission_type]:
            self._send_ack(addr, src, NO_SPACE, mission_type)
            self._log_upload(None, mission_type, count, NO_SPACE, src)
            return
        upload = self._new_upload(mission_type, src, addr, count)
        if count == 0:
            self.plans[mission_type] = []
            self.opaque[mission_type] = 0
            if mission_type == MISSION:
                self.runner.reset()
            self._log_upload(upload, mission_type, 0, ACCEPTED, src)
            self._persist()
            self._send_ack(addr, src, ACCEPTED, mission_type, 0)
            return
        self.transfer_seq = 0
        self._begin(upload)

    def _on_mission_item(self, msg, addr: Address, legacy: bool) -> None:
        self.int_mode = not legacy
        mission_type = mission_type_of(msg)
        src = source(msg)
        upload = next(iter(self.uploads.values()), None)
        expected_type = upload.mission_type if upload is not None else self.last_type
        if mission_type != expected_type:
            self._send_ack(addr, src, ERROR, mission_type)
            return
        if upload is None:
            if self.download is None and self.transfer_seq == msg.seq + 1:
                # the ground station missed our final ACK and sent the last item again
                self._send_ack(addr, src, ACCEPTED, mission_type, self.transfer_crc)
            else:
                self.link.statustext(2, "IGN MISSION_ITEM: No transfer")
                self._send_ack(addr, src, ERROR, mission_type)
            return
        upload.last_recv = self.link.now()
        if msg.seq != upload.next_seq:
            self.stats["out_of_sequence_ignored"] += 1  # PX4 drops it silently and waits
            return
        if legacy:
            self.stats["legacy_items"] += 1
        item = fl.item_from_message(msg, legacy=legacy, flavour=self.flavour)
        result, stored = self.flavour.store(item, mission_type, int_mode=not legacy)  # type: ignore[call-arg]
        if result != ACCEPTED:
            self.link.statustext(2, "IGN MISSION_ITEM: Invalid item")
            self._send_ack(addr, src, result, mission_type)
            self._drop_upload(mission_type)
            self._log_upload(upload, mission_type, upload.count, result, src)
            return
        assert stored is not None
        upload.crc = fl.px4_crc32_update(upload.crc, msg, int_mode=not legacy)
        if item["current"]:
            upload.current_seq = item["seq"]
        stored["current"] = 0
        upload.buffer.append(stored)
        self.transfer_seq = msg.seq + 1
        self._item_accepted(upload)
        if upload.mission_type not in self.uploads:
            return  # a fault ended the transfer
        self._request_next_or_finish(upload, upload.count - 1)

    def _install(self, upload: Upload) -> int:
        mission_type = upload.mission_type
        if upload.crc != self.opaque[mission_type]:
            self.plans[mission_type] = upload.buffer  # atomic swap, only if the plan changed
            self.opaque[mission_type] = upload.crc
            if mission_type == MISSION:
                if self.runner.state in (ACTIVE, PAUSED):
                    # a new mission while flying one: PX4's navigator stays in mission mode and goes
                    # on from the item the upload flagged current (the first one if none)
                    self.runner.set_current(max(0, upload.current_seq))
                else:
                    self.runner.reset()
                    self.runner.current = max(0, upload.current_seq)
        self.transfer_crc = upload.crc
        return upload.crc

    def _announce_timeout(self, upload: Upload) -> None:
        self.link.statustext(2, "Operation timeout")

    # -- download ------------------------------------------------------------------------------------
    def _expire_download(self, now: float) -> None:
        d = self.download
        if d is not None and now - d.last_recv > self.upload_timeout_s:
            self.download = None  # "Operation timeout"

    def _request_list(self, addr: Address, src, mission_type: int) -> None:
        now = self.link.now()
        self._expire_download(now)
        d = self.download
        if d is not None and d.next_seq >= d.count:
            self.download = d = None  # all sent, final ACK missing: start again
        if self.uploads or (d is not None and d.mission_type != mission_type):
            self.link.statustext(6, "Mission download request ignored, already active")
            return
        if mission_type not in (MISSION, FENCE, RALLY):
            return
        count = len(self.plans[mission_type])
        self.last_type = mission_type
        self.download = Download(mission_type, src, count, 0, now)
        self._send_count(addr, src, count, mission_type, self.opaque[mission_type])

    def _on_request_item(self, msg, addr: Address, legacy: bool) -> None:
        mission_type = mission_type_of(msg)
        src = source(msg)
        self.int_mode = not legacy
        d = self.download
        if d is None:
            if self.uploads:
                self.link.statustext(2, "WPM: REJ. CMD: Busy")
            return  # PX4 silently ignores requests with no transfer
        if src != d.partner:
            self.link.statustext(2, "WPM: REJ. CMD: partner id mismatch")
            return
        if mission_type != d.mission_type:
            return
        d.last_recv = self.link.now()
        seq = int(msg.seq)
        if seq == d.next_seq and seq < d.count:
            d.next_seq += 1
        elif seq != d.next_seq - 1:
            self.download = None
            self._send_ack(addr, src, ERROR, mission_type)
            self.link.statustext(2, "WPM: REJ. CMD: Req. WP was unexpected")
            return
        plan = self.plans[mission_type]
        if seq < len(plan):
            self._send_item(addr, src, plan[seq], legacy=legacy)
        else:
            self.download = None
            self._send_ack(addr, src, ERROR, mission_type)

    def _mission_ack(self, msg) -> None:
        src = source(msg)
        mission_type = mission_type_of(msg)
        d = self.download
        if d is not None and src == d.partner and mission_type == d.mission_type:
            if msg.type == ACCEPTED:
                self.stats["downloads_acked"] += 1
            self.download = None
            return
        upload = self.uploads.get(mission_type)
        if upload is not None and src == upload.partner:
            if msg.type == fl.OPERATION_CANCELLED:
                self._drop_upload(mission_type)
                self._log_upload(upload, mission_type, upload.count, fl.OPERATION_CANCELLED, src)
            elif msg.type == UNSUPPORTED:  # the ground station wants the other item message
                self.int_mode = not self.int_mode
                self._send_request(upload)

    def _may_clear(self, types: list[int], addr: Address, src, mission_type: int) -> bool:
        if self.uploads or self.download is not None:
            self.link.statustext(2, "WPM: IGN CLEAR CMD: Busy")
            return False
        return True

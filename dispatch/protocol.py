"""The MAVLink mission protocol, ground-station side, for one vehicle over one :class:`Channel`.

Upload (devguide "Upload a Mission"): MISSION_COUNT, resent until the first
request arrives; every MISSION_REQUEST or MISSION_REQUEST_INT is answered with
MISSION_ITEM_INT (duplicates too); an ArduPilot INVALID_SEQUENCE ack is noise
from a duplicated request; any other error ack ends the upload with its
MAV_MISSION_RESULT name.  When the vehicle goes quiet mid-upload the item it
last asked for is resent together with the next ones (the vehicle's request
may be what was lost), up to ``retries`` times in a row.

Download: MISSION_REQUEST_LIST, then MISSION_REQUEST_INT one item at a time
(PX4) or with several requests in flight (ArduPilot, which answers in any
order), re-requested on timeout, then the final MISSION_ACK.

Timeouts: the wait for each answer follows measured round trips, up to the
configured timeout (QGroundControl's 1.5 s by default) or, adaptive, beyond it
for a slow radio (see :class:`RetryTimer`); a transfer gives up only after
``retries`` timeouts in a row and ``timeout`` x (``retries`` + 1) without
progress.  Besides, every transfer has an overall budget
(:func:`transfer_budget`), so that no vehicle can keep it going for ever.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink2

from missionplan.mission import MissionType, WireItem

from .transport import Channel

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_NO_SPACE = 4
MAV_MISSION_UNSUPPORTED = 3
MAV_MISSION_OPERATION_CANCELLED = 15
MAV_MISSION_DENIED = 14
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_MISSION_START = 300
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
MAV_RESULT_UNSUPPORTED = 3

ADAPTIVE_FLOOR_S = 0.01
# After a timeout mid-upload, at most this many items after the last one asked for go out with it
# (the vehicle's requests may be what was lost); more only load a slow link further.
SEND_AHEAD_MAX = 2
ADAPTIVE_CEILING_S = 30.0
# TIMESYNC probe batches (of three) sent while nothing is measured before a vehicle that answered none is
# measured by its mission requests instead (see MissionClient._request_rtt_is_clean).
PROBE_BATCHES = 3

ProgressFn = Callable[[str, int, int], None]  # (phase, done, total)


def transfer_budget(items: int, timeout: float, retries: int) -> float:
    """The longest a transfer of ``items`` items may take, whatever the vehicle does: ``timeout`` x
    (``retries`` + 1 + 3 x (``items`` + 1)).  That is one give-up's worth of patience, and three full
    timeouts for every message the transfer must exchange (each item, and the count that starts it).
    A working link needs a small part of it (benchmarks/upload_lossy.py: 577-item uploads at 20 %
    loss each way took under 30 s, against a budget of 2610 s with the defaults); a vehicle that keeps a transfer
    going without finishing it spends it and is told so.  (One that keeps asking for what it was
    sent fails sooner: that is no progress, see :meth:`RetryTimer.gives_up`.)"""
    return float(timeout) * (int(retries) + 1 + 3 * (int(items) + 1))


def mission_result_name(code: int) -> str:
    entry = mavlink2.enums["MAV_MISSION_RESULT"].get(int(code))
    return entry.name if entry is not None else f"MAV_MISSION_RESULT {code}"


def command_result_name(code: int) -> str:
    entry = mavlink2.enums["MAV_RESULT"].get(int(code))
    return entry.name if entry is not None else f"MAV_RESULT {code}"


def mission_type_name(mission_type: int) -> str:
    return {0: "mission", 1: "fence", 2: "rally"}.get(int(mission_type), f"type {mission_type}")


class TransferError(Exception):
    """A transfer failed; ``kind`` is one of timeout, budget (its overall time ran out), nack, no_space,
    unsupported, partial, protocol, mismatch (a read-back's count is not the plan's)."""

    def __init__(self, reason: str, kind: str, *, result: int | None = None, at_item: int | None = None):
        super().__init__(reason)
        self.reason = reason
        self.kind = kind
        self.result = result
        self.at_item = at_item


class RetryTimer:
    """How long to wait for the vehicle's next message.

    At the link's pace: four times the median of the last 16 round trips, and at least half again
    the slowest of them (never under ``ADAPTIVE_FLOOR_S``).  The median, not a mean: a round trip
    that includes a loss is not sampled (Karn), but the pace must not follow a few slow ones; the
    slowest sets a floor because a loaded ground station or vehicle answers late now and then, and
    resending into a queue that is only slow adds to its load.  Each timeout in a row grows the wait
    1.5 times, up to four times (a gentler back-off than TCP's doubling: here loss is noise on the
    link, not congestion); once ``retries`` timeouts in a row are spent it doubles at each further
    one (no storm of resends into a link that stopped answering).  The wait is never longer than
    ``timeout``, unless ``adaptive`` (a slow radio, where a round trip may take longer than the
    configured timeout) once three samples are in.  With no sample yet: ``timeout``.

    Retrying at the link's pace is what keeps a lossy link from idling: at 20 % loss each way a
    third of the round trips fail, and a fixed 1.5 s wait for each made a 576-item upload take
    minutes.  The pace sets only how soon to resend, never how soon to give up: see
    :meth:`timed_out`.
    """

    def __init__(self, timeout: float, adaptive: bool):
        self.base = float(timeout)
        self.adaptive = adaptive
        self.samples: deque[float] = deque(maxlen=16)
        self.factor = 1.0

    def sample(self, rtt: float) -> None:
        if rtt >= 0:
            self.samples.append(rtt)
            self.answered()

    def answered(self) -> None:
        """The vehicle answered (a round trip too ambiguous to sample): the link is alive, stop backing off."""
        self.factor = 1.0

    @property
    def srtt(self) -> float | None:
        return statistics.median(self.samples) if self.samples else None

    @property
    def value(self) -> float:
        if not self.samples:
            return self.base
        typical = max(ADAPTIVE_FLOOR_S, 4.0 * statistics.median(self.samples))
        paced = max(typical, 1.5 * max(self.samples))
        if not self.adaptive or len(self.samples) < 3:  # too few to trust above the configured timeout
            limit = self.base
        else:  # beyond the configured timeout only for a link that is slow, not one slow answer
            limit = max(self.base, 4.0 * typical)
        return min(ADAPTIVE_CEILING_S, limit, paced * self.factor)

    def timed_out(self, timeouts: int, limit: int, stalled_for: float, *, patient: bool = True) -> bool:
        """A wait ran out (the ``timeouts``-th in a row, ``stalled_for`` seconds since the transfer
        last made progress): backs off, and says whether to give up.

        After more than ``limit`` timeouts in a row and, when ``patient``, once the transfer has
        also stalled for ``timeout`` x (``limit`` + 1), as long as waits of ``timeout`` each would
        have taken.  On a quick link the waits are milliseconds, and a vehicle (or a loaded ground
        station running thirty-two transfers) that pauses for a fraction of a second must not fail
        an upload a fixed timer would have finished."""
        self.factor = min(self.factor * 2.0, 1e6) if timeouts > limit else min(self.factor * 1.5, 4.0)
        return self.gives_up(timeouts, limit, stalled_for, patient=patient)

    def gives_up(self, failures: int, limit: int, stalled_for: float, *, patient: bool = True) -> bool:
        """:meth:`timed_out`'s verdict without the back-off: after ``failures`` failed rounds in a row
        (timeouts, or the vehicle asking again for what it was sent)."""
        return failures > limit and (not patient or stalled_for >= self.base * (limit + 1))


@dataclass
class TransferStats:
    retries: int = 0
    duplicates: int = 0
    opaque_id: int | None = None


def _wire_from_msg(msg) -> WireItem:
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":  # legacy float item: degrees as float32
        x = int(round(msg.x * 1e7)) if msg.frame != 2 else int(round(msg.x))
        y = int(round(msg.y * 1e7)) if msg.frame != 2 else int(round(msg.y))
    return WireItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                    autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                    param4=msg.param4, x=int(x), y=int(y), z=msg.z,
                    mission_type=getattr(msg, "mission_type", 0))


def _f32(value: float) -> float:
    return value if math.isfinite(value) else float("nan")


class MissionClient:
    """Mission transfers with one vehicle.  Not thread-safe: one client per vehicle thread.

    A vehicle asking again for what it was sent (for item 0 for ever, or 0, 1, 2, 0, 1, 2, ...) makes
    no progress and is given up as a silent one is; besides, every transfer has an overall budget,
    ``deadline`` seconds when given, else :func:`transfer_budget` of its item count, which bounds a
    vehicle that keeps a transfer going any other way.
    """

    def __init__(self, channel: Channel, *, timeout: float = 1.5, retries: int = 5, adaptive: bool = False,
                 ack_retries: int | None = None, deadline: float | None = None):
        self.ch = channel
        # How often to nudge for a missing final MISSION_ACK; the runner lowers it when a read-back follows.
        self.ack_retries = retries if ack_retries is None else ack_retries
        self.sysid = channel.vehicle.system_id
        self.compid = channel.vehicle.component_id
        self.timer = RetryTimer(timeout, adaptive)
        self.retries = int(retries)
        self.deadline = deadline
        self.stats = TransferStats()
        self._probes: dict[int, float] = {}  # TIMESYNC ts1 -> when sent
        self._probe_batches = 0  # sent while nothing was measured
        # An upload whose final MISSION_ACK never came: the vehicle may still be waiting for its last
        # item (and deny a download meanwhile, as ArduPilot does) until it gets it.
        self._pending: WireItem | None = None

    # --- a first round trip -------------------------------------------------------------------
    def _probe_rtt(self, *, again: bool = False) -> None:
        """With no round trip measured yet: TIMESYNC requests alongside the first message, and
        (``again``) once more at each later round while none has been answered.

        ArduPilot and PX4 answer a TIMESYNC request (tc1 = 0) at once, echoing ts1, so its
        answer is a clean round trip.  Without one, a lost first MISSION_COUNT or REQUEST_LIST
        would cost the whole configured timeout; with it, the timer knows the link before then.
        Three requests, so that a lossy link still answers one; again when all three were lost
        (one time in eight at 30 % loss each way), for the configured timeout is then the wait,
        longer than ArduPilot's 1 s re-request, and the upload would go at the vehicle's pace."""
        if self.timer.samples or (self._probes and not again):
            return
        if len(self._probes) >= 3 * PROBE_BATCHES:
            self._probes.clear()  # bounded; a probe that old is no use
        self._probe_batches += 1
        stamp = time.monotonic_ns()
        for k in range(3):
            self._probes[stamp + k] = time.monotonic()
            self.ch.send(mavlink2.MAVLink_timesync_message(0, stamp + k))

    def _request_rtt_is_clean(self) -> bool:
        """Whether a vehicle's request can be sampled as the round trip of the item before it.

        Not while nothing is measured and the vehicle may still answer a probe: the wait is then
        the configured timeout, longer than the vehicle's own re-request (ArduPilot's 1 s), and a
        request that comes after that long may be its second, the first lost.  Taken as a round
        trip it would set the pace (the slowest sample sets a floor) to the vehicle's re-request,
        and every further lost request would keep it there.  A vehicle that ignores TIMESYNC
        (``PROBE_BATCHES`` unanswered) is measured by its requests after all."""
        return bool(self.timer.samples) or self._probe_batches >= PROBE_BATCHES

    def _timesync(self, msg) -> bool:
        """Takes a TIMESYNC answer to one of our probes as a round-trip sample; True if ``msg`` was TIMESYNC."""
        if msg.get_type() != "TIMESYNC":
            return False
        sent = self._probes.get(msg.ts1)
        if msg.tc1 != 0 and sent is not None:
            self.timer.sample(time.monotonic() - sent)
            self._probes.clear()
        return True

    # --- helpers -------------------------------------------------------------------------------
    def _is_from_vehicle(self, msg) -> bool:
        return self.compid == 0 or msg.get_srcComponent() == self.compid

    def _item_msg(self, item: WireItem):
        return mavlink2.MAVLink_mission_item_int_message(
            self.sysid, self.compid, item.seq, item.frame, item.command, item.current, item.autocontinue,
            _f32(item.param1), _f32(item.param2), _f32(item.param3), _f32(item.param4),
            int(item.x), int(item.y), _f32(item.z), int(item.mission_type))

    def _budget(self, items: int) -> float:
        return self.deadline if self.deadline is not None else transfer_budget(items, self.timer.base,
                                                                               self.retries)

    def _budget_note(self, items: int) -> str:
        if self.deadline is not None:
            return f"--deadline {self.deadline:g} s"
        return (f"{self._budget(items):g} s for {items} items: --timeout {self.timer.base:g} s x "
                f"(--retries {self.retries} + 1 + 3 x ({items} + 1)); --deadline S sets another")

    def _pending_for(self, mission_type: int) -> bool:
        return self._pending is not None and self._pending.mission_type == mission_type

    def _finish_pending(self, msg) -> bool:
        """A message about an upload whose final ACK we missed: the vehicle asking again for the last
        item (it never got it: send it) or the late ACK itself.  True when ``msg`` was one."""
        pending = self._pending
        if pending is None or getattr(msg, "mission_type", 0) != pending.mission_type:
            return False
        mtype = msg.get_type()
        if mtype in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and msg.seq == pending.seq:
            self._resend_pending(pending.mission_type)
            return True
        if mtype == "MISSION_ACK" and msg.type == MAV_MISSION_ACCEPTED:
            self._pending = None
            return True
        return False

    def _resend_pending(self, mission_type: int) -> None:
        if self._pending_for(mission_type):
            self.stats.retries += 1
            self.ch.send(self._item_msg(self._pending))

    # --- upload -------------------------------------------------------------------------------
    def upload(self, items: list[WireItem], mission_type: int = MissionType.MISSION,
               progress: ProgressFn | None = None):
        """Upload ``items``; returns their count once the vehicle accepted them.  Raises :class:`TransferError`.

        Like every transfer here it is a generator: it yields how long it will wait for the
        vehicle's next message and is sent that message (or None on timeout); see
        :mod:`dispatch.jobs` for the two ways of driving it.

        Success means every item went out and the vehicle then acknowledged ACCEPTED.  An
        ACCEPTED ack that comes before that raises kind ``partial``; no ack after the last item
        raises kind ``timeout`` with ``at_item == len(items)`` (only a read-back can tell then;
        until it does, the last item is kept to answer the vehicle with, see :meth:`download`).
        A spent budget raises kind ``budget``.
        """
        mission_type = int(mission_type)
        count = len(items)
        name = mission_type_name(mission_type)
        self.ch.drain()
        self._pending = None
        count_msg = mavlink2.MAVLink_mission_count_message(self.sysid, self.compid, count, mission_type)
        self._probe_rtt()
        self.ch.send(count_msg)
        started = time.monotonic()
        give_up_at = started + self._budget(count)
        sent_at: dict[int, float] = {-1: started}  # -1: the MISSION_COUNT
        resent: set[int] = set()  # seqs sent more than once: their round trips are ambiguous (Karn)
        asked: dict[int, int] = {}  # seq -> how often the vehicle asked for it
        highest_requested = -1  # highest seq the vehicle has asked for
        timeouts_in_row = 0
        progress_at = started  # when the vehicle last asked for a new item
        deadline = started + self.timer.value
        waiting_since = started  # when the wait that ends at ``deadline`` began
        while True:
            now = time.monotonic()
            if now >= give_up_at:
                raise self._upload_budget_spent(name, count, asked, highest_requested)
            msg = (yield min(deadline, give_up_at) - now)
            now = time.monotonic()
            if msg is None:
                if now >= give_up_at:
                    continue  # the budget ran out: said at the top
                timeouts_in_row += 1
                # Waiting for the final ACK with a read-back to follow: every item went out, and
                # the read-back settles it sooner, with its own patience.
                # (The vehicle asked for the last item: items sent ahead after a loss do not count.)
                ack_only = bool(count) and highest_requested == count - 1 and self.ack_retries < self.retries
                if self.timer.timed_out(timeouts_in_row, self.ack_retries if ack_only else self.retries,
                                        now - progress_at, patient=not ack_only):
                    kept_asking = self._rerequests(name, count, asked)
                    if kept_asking is not None:
                        raise kept_asking
                    if highest_requested < 0:
                        raise TransferError(f"{name} upload: no answer to MISSION_COUNT after "
                                            f"{timeouts_in_row} tries", "timeout", at_item=0)
                    if count and highest_requested == count - 1:
                        self._pending = items[count - 1]
                        raise TransferError(f"{name} upload: no MISSION_ACK after the last item "
                                            f"({count} items sent)", "timeout", at_item=count)
                    raise TransferError(f"{name} upload: timeout at item {highest_requested + 1} of {count} "
                                        f"(vehicle stopped requesting after {timeouts_in_row - 1} retries)",
                                        "timeout", at_item=highest_requested + 1)
                self.stats.retries += 1
                self._probe_rtt(again=True)
                if highest_requested < 0:
                    self.ch.send(count_msg)
                    resent.add(-1)
                else:
                    # Either our item or the vehicle's next request was lost, perhaps more than
                    # once: send the last requested item and, growing with each timeout in a row,
                    # the ones after it.  A vehicle takes the item it expects whether or not it
                    # asked for it and drops (or INVALID_SEQUENCE-acks) the others.  Never the last
                    # item unasked, though: a vehicle that took it would end the upload with an ACK
                    # that may be lost, and only its request for the last item tells that every
                    # item went out (its next re-request brings that request again).
                    end = highest_requested + min(timeouts_in_row, SEND_AHEAD_MAX) + 1
                    end = min(end, count - 1) if highest_requested < count - 1 else count
                    for seq in range(highest_requested, end):
                        self.ch.send(self._item_msg(items[seq]))
                        resent.add(seq)
                        sent_at.setdefault(seq, now)
                deadline = now + self.timer.value
                waiting_since = now
                continue
            if not self._is_from_vehicle(msg):
                continue
            if self._timesync(msg):
                # A probe's answer: wait as long as the link needs from when this wait began (the
                # configured timeout it replaces may be longer than the vehicle's re-request).
                deadline = max(waiting_since + self.timer.value, now)
                continue
            mtype = msg.get_type()
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            if mtype in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
                seq = msg.seq
                if not 0 <= seq < count:
                    raise TransferError(f"{name} upload: vehicle requested item {seq} of a {count}-item "
                                        f"upload", "protocol", at_item=seq)
                asked[seq] = asked.get(seq, 0) + 1
                if seq > highest_requested:
                    if seq == highest_requested + 1 and seq - 1 in sent_at and seq - 1 not in resent \
                            and self._request_rtt_is_clean():
                        self.timer.sample(now - sent_at[seq - 1])
                    else:
                        self.timer.answered()
                        self._probe_rtt(again=True)
                    highest_requested = seq
                    timeouts_in_row = 0
                    progress_at = now
                    if progress is not None:
                        progress(f"{name} upload", seq, count)
                else:
                    # Asked again for what it was sent: a failed round, like a timeout (ours or the
                    # vehicle's item was lost).  A vehicle that keeps doing it, or asks for items
                    # it already took, makes no progress and is given up as a silent one is.
                    self.stats.duplicates += 1
                    timeouts_in_row += 1
                    if self.timer.gives_up(timeouts_in_row, self.retries, now - progress_at):
                        raise self._rerequests(name, count, asked) or TransferError(
                            f"{name} upload: no progress at item {highest_requested} of {count}", "timeout",
                            at_item=highest_requested)
                self.ch.send(self._item_msg(items[seq]))
                if seq in sent_at:
                    resent.add(seq)
                sent_at[seq] = now
                # A repeated request restarts the wait too: answering it resent the item.  (Only
                # while the wait is at the link's pace, far below the vehicle's re-request, does
                # that leave the repairs to us; see _request_rtt_is_clean.)
                deadline = now + self.timer.value
                waiting_since = now
            elif mtype == "MISSION_ACK":
                result = msg.type
                if result == MAV_MISSION_ACCEPTED:
                    # Complete once the vehicle asked for the last item (and so took all before it).
                    if count == 0 or highest_requested == count - 1:
                        if progress is not None:
                            progress(f"{name} upload", count, count)
                        return count
                    if highest_requested < 0:
                        raise TransferError(f"{name} upload: vehicle acknowledged ACCEPTED without requesting "
                                            f"any of {count} items", "partial", result=result, at_item=0)
                    raise TransferError(f"{name} upload: vehicle acknowledged ACCEPTED after only "
                                        f"{highest_requested + 1} of {count} items", "partial",
                                        result=result, at_item=highest_requested + 1)
                if result == MAV_MISSION_INVALID_SEQUENCE:
                    continue  # ArduPilot's answer to a duplicate item; the upload goes on
                at = max(0, highest_requested)
                rname = mission_result_name(result)
                if result == MAV_MISSION_NO_SPACE and highest_requested < 0:
                    raise TransferError(f"{name} upload: vehicle refused MISSION_COUNT {count} with "
                                        "MAV_MISSION_NO_SPACE", "no_space", result=result, at_item=0)
                kind = "unsupported" if result == MAV_MISSION_UNSUPPORTED else "nack"
                raise TransferError(f"{name} upload: vehicle answered {rname} at item {at} of {count}", kind,
                                    result=result, at_item=at)

    def _rerequests(self, name: str, count: int, asked: dict[int, int], *,
                    spent: str | None = None) -> TransferError | None:
        """"vehicle kept re-requesting item k" when it asked for one item more than ``retries`` + 1 times,
        or for more than twice the upload: None for a vehicle that merely went quiet."""
        if not asked:
            return None
        seq, times = max(asked.items(), key=lambda kv: (kv[1], -kv[0]))
        total = sum(asked.values())
        if times <= 1 + self.retries and total <= 2 * count + self.retries:
            return None
        head = spent or f"{name} upload: no progress"
        return TransferError(f"{head}: vehicle kept re-requesting item {seq} ({times} requests for it, "
                             f"{total} for {count} items)", "budget" if spent else "timeout", at_item=seq)

    def _upload_budget_spent(self, name: str, count: int, asked: dict[int, int], highest: int) -> TransferError:
        spent = f"{name} upload: out of time ({self._budget_note(count)})"
        return self._rerequests(name, count, asked, spent=spent) or TransferError(
            f"{spent} at item {max(0, highest)} of {count}", "budget", at_item=max(0, highest))

    # --- download -----------------------------------------------------------------------------
    def download(self, mission_type: int = MissionType.MISSION,
                 progress: ProgressFn | None = None, window: int = 1, expected: int | None = None):
        """Everything the vehicle holds for ``mission_type``.  Raises :class:`TransferError`.

        ``window`` item requests are kept in flight.  Only ArduPilot answers requests in any
        order (MAVProxy keeps five in flight); PX4 wants them one by one, so 1 is the default.
        With ``expected`` (a read-back), a vehicle that says it holds another count raises kind
        ``mismatch`` at once rather than be asked for every one of its items.

        After an upload whose final ACK never came, the vehicle may still be waiting for the last
        item: ArduPilot then answers MISSION_REQUEST_LIST with DENIED, PX4 ignores it.  Either way
        that item is sent again (and again when the vehicle asks for it) until the vehicle lets the
        download start, within the transfer's budget.
        """
        mission_type = int(mission_type)
        name = mission_type_name(mission_type)
        self.ch.drain()
        list_msg = mavlink2.MAVLink_mission_request_list_message(self.sysid, self.compid, mission_type)
        started = time.monotonic()
        count = (yield from self._exchange(list_msg, lambda m: m.get_type() == "MISSION_COUNT", mission_type,
                                           f"{name} download: no MISSION_COUNT in answer to MISSION_REQUEST_LIST",
                                           give_up_at=started + self._budget(0))).count
        if self._pending_for(mission_type):
            self._pending = None  # it answers a download: it is no longer receiving
        if expected is not None and count != expected:
            self.ch.send(mavlink2.MAVLink_mission_ack_message(self.sysid, self.compid, MAV_MISSION_ACCEPTED,
                                                              mission_type))
            raise TransferError(f"vehicle holds {count} items, the plan has {expected}", "mismatch",
                                at_item=count)
        give_up_at = started + self._budget(count)
        out = yield from self._download_items(count, mission_type, max(1, window), progress, give_up_at)
        self.ch.send(mavlink2.MAVLink_mission_ack_message(self.sysid, self.compid, MAV_MISSION_ACCEPTED,
                                                          mission_type))
        return out

    def _download_items(self, count: int, mission_type: int, window: int, progress, give_up_at: float):
        """Items 0..count-1 with up to ``window`` requests in flight (1: one at a time); a timeout
        re-requests the oldest, and any other half a wait old."""
        name = mission_type_name(mission_type)
        got: dict[int, WireItem] = {}
        asked_at: dict[int, float] = {}  # in flight: seq -> when last requested
        resent: set[int] = set()
        next_seq = 0
        timeouts_in_row = 0
        progress_at = time.monotonic()  # when the last new item arrived

        def ask(seq: int, now: float) -> None:
            if seq in asked_at:
                resent.add(seq)
            asked_at[seq] = now
            self.ch.send(mavlink2.MAVLink_mission_request_int_message(self.sysid, self.compid, seq, mission_type))

        while len(got) < count:
            now = time.monotonic()
            if now >= give_up_at:
                first = min(asked_at) if asked_at else next_seq
                raise TransferError(f"{name} download: out of time ({self._budget_note(count)}) at item {first} "
                                    f"of {count} ({len(got)} received)", "budget", at_item=first)
            while len(asked_at) < window and next_seq < count:
                ask(next_seq, now)
                next_seq += 1
            deadline = min(asked_at.values()) + self.timer.value
            msg = (yield min(deadline, give_up_at) - time.monotonic())
            now = time.monotonic()
            if msg is None:
                if now >= give_up_at:
                    continue  # the budget ran out: said at the top
                timeouts_in_row += 1
                if self.timer.timed_out(timeouts_in_row, self.retries, now - progress_at):
                    first = min(asked_at)
                    raise TransferError(f"{name} download: timeout at item {first} of {count} "
                                        f"({timeouts_in_row} tries)", "timeout", at_item=first)
                self.stats.retries += 1
                # The wait was the oldest request's: ask for it again, and for any others that
                # are half a wait old (their answers are likely lost too).
                oldest = min(asked_at, key=asked_at.get)
                for seq in sorted(asked_at):
                    if seq == oldest or now - asked_at[seq] >= self.timer.value * 0.5:
                        ask(seq, now)
                continue
            if not self._is_from_vehicle(msg) or self._timesync(msg) or getattr(msg, "mission_type", 0) != mission_type:
                continue
            mtype = msg.get_type()
            if mtype in ("MISSION_ITEM_INT", "MISSION_ITEM") and msg.seq in asked_at:
                seq = msg.seq
                if seq not in resent:  # Karn: a reply to a resent request has no clear round trip
                    self.timer.sample(now - asked_at.pop(seq))
                else:
                    asked_at.pop(seq)
                    self.timer.answered()
                got[seq] = _wire_from_msg(msg)
                timeouts_in_row = 0
                progress_at = now
                if progress is not None:
                    progress(f"{name} verify", len(got), count)
            elif mtype == "MISSION_ACK" and msg.type not in (MAV_MISSION_ACCEPTED, MAV_MISSION_INVALID_SEQUENCE):
                kind = "unsupported" if msg.type == MAV_MISSION_UNSUPPORTED else "nack"
                at = min(asked_at) if asked_at else None
                raise TransferError(f"{name} download: vehicle answered {mission_result_name(msg.type)}", kind,
                                    result=msg.type, at_item=at)
        return [got[seq] for seq in range(count)]

    def _exchange(self, request, matches, mission_type: int, timeout_reason: str, at_item: int | None = None,
                  give_up_at: float | None = None):
        """Send ``request`` until a matching answer arrives (or an error ack, or too many tries, or the
        budget is spent).  DENIED while an upload of ``mission_type`` may be waiting for its last item
        means "busy": that item goes out again and the request is repeated."""
        self._probe_rtt()
        started = time.monotonic()
        if give_up_at is None:
            give_up_at = started + self._budget(0)
        what = timeout_reason.split(":")[0]
        attempt = 0
        denied = 0
        while True:
            if attempt:
                self.stats.retries += 1
                self._resend_pending(mission_type)
            sent = time.monotonic()
            self.ch.send(request)
            deadline = sent + self.timer.value
            freed = False
            while True:
                now = time.monotonic()
                if now >= give_up_at:
                    busy = (f" (the vehicle answered DENIED {denied} times: still receiving our upload)"
                            if denied else "")
                    raise TransferError(f"{what}: out of time ({self._budget_note(0)}){busy}", "budget",
                                        at_item=at_item)
                msg = (yield min(deadline, give_up_at) - now)
                if msg is None:
                    if time.monotonic() >= give_up_at:
                        continue  # the budget ran out: said at the top
                    attempt += 1
                    break
                if not self._is_from_vehicle(msg):
                    continue
                if self._timesync(msg):
                    deadline = max(sent + self.timer.value, time.monotonic())
                    continue
                if self._finish_pending(msg):
                    if self._pending is None:  # the late ACK: the vehicle is free, ask again at once
                        freed = True
                        attempt += 1
                        break
                    continue
                if getattr(msg, "mission_type", 0) != mission_type:
                    continue
                if matches(msg):
                    if attempt == 0:  # Karn: a reply to a resent request has no clear round trip
                        self.timer.sample(time.monotonic() - sent)
                    else:
                        self.timer.answered()
                    return msg
                if msg.get_type() == "MISSION_ACK" and msg.type not in (MAV_MISSION_ACCEPTED,
                                                                          MAV_MISSION_INVALID_SEQUENCE):
                    if msg.type == MAV_MISSION_DENIED and self._pending_for(mission_type):
                        denied += 1  # busy with our upload: send its last item, ask again after a wait
                        self._resend_pending(mission_type)
                        continue
                    kind = "unsupported" if msg.type == MAV_MISSION_UNSUPPORTED else "nack"
                    raise TransferError(f"{what}: vehicle answered {mission_result_name(msg.type)}", kind,
                                        result=msg.type, at_item=at_item)
            if freed:
                continue
            if self.timer.timed_out(attempt, self.retries, time.monotonic() - started):
                busy = f"; it answered DENIED {denied} times, still receiving our upload" if denied else ""
                raise TransferError(timeout_reason + f" ({attempt} tries{busy})", "timeout", at_item=at_item)

    # --- clear, set current, start ------------------------------------------------------------
    def clear(self, mission_type: int = MissionType.MISSION):
        mission_type = int(mission_type)
        self.ch.drain()
        msg = mavlink2.MAVLink_mission_clear_all_message(self.sysid, self.compid, mission_type)
        ack = yield from self._exchange(msg, lambda m: m.get_type() == "MISSION_ACK", mission_type,
                             f"{mission_type_name(mission_type)} clear: no MISSION_ACK")
        if ack.type == MAV_MISSION_ACCEPTED:
            return
        if ack.type == MAV_MISSION_UNSUPPORTED:
            raise TransferError(f"{mission_type_name(mission_type)} clear: vehicle answered "
                                f"{mission_result_name(ack.type)}", "unsupported", result=ack.type)
        # ArduPilot refuses CLEAR_ALL while a mission runs but takes an empty upload (MAVSDK clears so too).
        try:
            yield from self.upload([], mission_type)
        except TransferError as exc:
            raise TransferError(f"{mission_type_name(mission_type)} clear: vehicle answered "
                                f"{mission_result_name(ack.type)}, and an empty upload failed too "
                                f"({exc.reason})", "nack", result=ack.type) from None

    def command(self, command: int, *params: float):
        """COMMAND_LONG with retries (confirmation counts up); returns the MAV_RESULT."""
        p = list(params) + [0.0] * (7 - len(params))
        give_up_at = time.monotonic() + self._budget(0)
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
            msg = mavlink2.MAVLink_command_long_message(self.sysid, self.compid, command, min(attempt, 255), *p)
            sent = time.monotonic()
            self.ch.send(msg)
            deadline = sent + self.timer.value
            while True:
                if time.monotonic() >= give_up_at:  # e.g. IN_PROGRESS for ever
                    raise TransferError(f"command {command}: out of time ({self._budget_note(0)})", "budget")
                ack = (yield min(deadline, give_up_at) - time.monotonic())
                if ack is None:
                    if time.monotonic() >= give_up_at:
                        continue
                    break
                if ack.get_type() == "COMMAND_ACK" and ack.command == command and self._is_from_vehicle(ack):
                    if ack.result == MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + self.timer.value
                        continue
                    return ack.result
        raise TransferError(f"no COMMAND_ACK for command {command} after {self.retries + 1} tries", "timeout")

    def set_current(self, seq: int):
        result = yield from self.command(MAV_CMD_DO_SET_MISSION_CURRENT, float(seq), 0.0)
        if result == MAV_RESULT_ACCEPTED:
            return
        if result != MAV_RESULT_UNSUPPORTED:
            raise TransferError(f"set current item {seq}: vehicle answered {command_result_name(result)}", "nack",
                                result=result)
        # Older firmware: the MISSION_SET_CURRENT message, confirmed by a MISSION_CURRENT broadcast.
        msg = mavlink2.MAVLink_mission_set_current_message(self.sysid, self.compid, seq)
        yield from self._exchange(msg, lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == seq, 0,
                       f"set current item {seq}: no MISSION_CURRENT")

    def start(self, first: int, last: int):
        result = yield from self.command(MAV_CMD_MISSION_START, float(first), float(last))
        if result != MAV_RESULT_ACCEPTED:
            raise TransferError(f"mission start: vehicle answered {command_result_name(result)}", "nack",
                                result=result)

"""The ground-station protocol engine driven message by message, with a vehicle played by the test.

A transfer is a generator: it yields how long it will wait and is sent the vehicle's next
message (or None when that wait ran out).  Here the test is the vehicle, so what the engine
sends and how long it is prepared to wait can be checked at every step.  The engine's clock is
the test's too (``clock``): time passes only when the test says so, so a loaded machine changes
nothing.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from dispatch import protocol

from dispatch.fleet import VehicleLink
from dispatch.protocol import MissionClient
from missionplan.mission import WireItem

SYSID, COMPID = 4, 1


class FakeClock:
    """Stands in for the ``time`` module inside dispatch.protocol."""

    def __init__(self) -> None:
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now

    def monotonic_ns(self) -> int:
        return int(self.now * 1e9)

    def advance(self, seconds: float) -> None:
        self.now += max(0.0, seconds)


@pytest.fixture(autouse=True)
def clock(monkeypatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr(protocol, "time", fake)
    return fake


class FakeChannel:
    def __init__(self) -> None:
        self.vehicle = VehicleLink("v", "udpout:127.0.0.1:9", SYSID)
        self.sent: list = []

    def send(self, msg) -> bool:
        self.sent.append(msg)
        return True

    def drain(self) -> None:
        pass

    def types(self) -> list[str]:
        return [m.get_type() for m in self.sent]


def from_vehicle(msg):
    """``msg`` as it arrives from the vehicle: packed by it and parsed, so its header says who sent it."""
    return mavlink2.MAVLink(None, 0, 0).parse_buffer(msg.pack(mavlink2.MAVLink(None, SYSID, COMPID)))[0]


def items(n: int) -> list[WireItem]:
    return [WireItem(seq=k, frame=3, command=16, current=0, autocontinue=1, param1=0.0, param2=0.0, param3=0.0,
                     param4=0.0, x=200_000_000 + k, y=1_150_000_000, z=-5.0, mission_type=0) for k in range(n)]


def test_adaptive_upload_takes_its_first_round_trip_from_timesync(clock):
    """With a 5 s timeout and nothing measured, a lost first MISSION_COUNT would cost 5 s; the
    TIMESYNC answer that comes back first sets the wait to the link's real round trip."""
    ch = FakeChannel()
    client = MissionClient(ch, timeout=5.0, retries=3, adaptive=True)
    job = client.upload(items(2), 0)
    wait = next(job)
    assert ch.types() == ["TIMESYNC"] * 3 + ["MISSION_COUNT"] and wait > 4.0
    probes = [m for m in ch.sent if m.get_type() == "TIMESYNC"]
    assert all(p.tc1 == 0 for p in probes) and len({p.ts1 for p in probes}) == 3
    clock.advance(0.02)  # the link's round trip
    wait = job.send(from_vehicle(mavlink2.MAVLink_timesync_message(987654321, probes[1].ts1)))
    assert 0.0 < wait <= 4 * 0.02  # about four round trips (80 ms) after the probe, not the 5 s default
    clock.advance(wait)
    wait = job.send(None)  # the MISSION_COUNT (or its answer) was lost: sent again at once
    assert ch.types()[-1] == "MISSION_COUNT" and wait < 1.0
    for seq in range(2):
        job.send(from_vehicle(mavlink2.MAVLink_mission_request_message(255, 190, seq, 0)))
        assert ch.sent[-1].get_type() == "MISSION_ITEM_INT" and ch.sent[-1].seq == seq
    try:
        job.send(from_vehicle(mavlink2.MAVLink_mission_ack_message(255, 190, 0, 0)))
    except StopIteration as done:
        assert done.value == 2
    else:
        raise AssertionError("the upload did not end at the ACCEPTED ack")


def test_the_default_timer_probes_too_and_ignores_stray_timesync(clock):
    """Not adaptive, the timer still paces its retries from round trips (never waiting longer than
    --timeout), so it probes the link as well."""
    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.5, retries=3, adaptive=False)
    job = client.upload(items(1), 0)
    assert next(job) > 1.4 and ch.types() == ["TIMESYNC"] * 3 + ["MISSION_COUNT"]
    # a vehicle's own TIMESYNC request (tc1 = 0) is no answer to anything of ours
    assert job.send(from_vehicle(mavlink2.MAVLink_timesync_message(0, 5))) > 1.3
    assert ch.types() == ["TIMESYNC"] * 3 + ["MISSION_COUNT"]
    probes = [m for m in ch.sent if m.get_type() == "TIMESYNC"]
    clock.advance(0.02)
    wait = job.send(from_vehicle(mavlink2.MAVLink_timesync_message(987654321, probes[0].ts1)))
    assert wait < 0.5  # a measured 20 ms round trip: retry at that pace, not after 1.5 s


def test_windowed_download_keeps_five_requests_in_flight_and_re_requests_the_lost():
    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.0, retries=3, adaptive=False)
    client.timer.samples.extend([0.3] * 3)  # a link of 0.3 s round trips: the waits are the 1 s timeout
    job = client.download(0, window=5)
    next(job)
    job.send(from_vehicle(mavlink2.MAVLink_mission_count_message(255, 190, 8, 0)))
    requested = [m.seq for m in ch.sent if m.get_type() == "MISSION_REQUEST_INT"]
    assert requested == [0, 1, 2, 3, 4]
    held = items(8)

    def answer(seq):
        w = held[seq]
        return from_vehicle(mavlink2.MAVLink_mission_item_int_message(
            255, 190, seq, w.frame, w.command, 0, 1, 0, 0, 0, 0, w.x, w.y, w.z, 0))

    job.send(answer(1))  # 0 lost; 1 arrives: one more request goes out, the window stays at five
    assert [m.seq for m in ch.sent if m.get_type() == "MISSION_REQUEST_INT"][-1] == 5
    for seq in (2, 3, 4, 5):
        job.send(answer(seq))
    before = len(ch.sent)
    job.send(None)  # the wait (the oldest request's) ran out: 0 is asked for again; 6 and 7 are fresh
    assert [m.seq for m in ch.sent[before:]] == [0] and ch.sent[-1].get_type() == "MISSION_REQUEST_INT"
    for seq in (7, 0):
        job.send(answer(seq))
    try:
        job.send(answer(6))
    except StopIteration as done:
        got = done.value
    else:
        raise AssertionError("the download did not end with every item")
    assert [w.seq for w in got] == list(range(8)) and [w.x for w in got] == [w.x for w in held]
    assert ch.sent[-1].get_type() == "MISSION_ACK"


def test_the_timer_retries_sooner_but_gives_up_no_sooner_than_a_fixed_one(clock):
    """On loopback the paced wait is milliseconds, adaptive or not; a vehicle (or a loaded ground
    station) that stalls for a moment must not fail an upload a fixed 0.2 s x 3 tries would finish."""
    from dispatch.protocol import TransferError

    for adaptive in (True, False):
        ch = FakeChannel()
        client = MissionClient(ch, timeout=0.2, retries=2, adaptive=adaptive)
        job = client.upload(items(100), 0)
        next(job)
        for seq in range(5):  # five quick round trips (2 ms) teach the timer the link
            clock.advance(0.002)
            wait = job.send(from_vehicle(mavlink2.MAVLink_mission_request_int_message(255, 190, seq, 0)))
        assert wait < 0.05  # it learnt a fast link
        waits = []
        for _ in range(12):  # twelve timeouts in a row, with no time passing: far less than 0.2 s x 3 of stall
            waits.append(job.send(None))
        assert all(b > a - 1e-3 for a, b in zip(waits, waits[1:]))  # backing off ...
        assert waits[0] < 0.05 and 0.15 < waits[-1] <= 0.2 + 1e-9  # ... up to the configured timeout
        assert sum(w < 0.1 for w in waits) <= 6  # doubling once the retries are spent: few quick resends
        clock.advance(0.59)
        job.send(None)  # a stall of 0.59 s: still patient
        clock.advance(0.02)  # 0.61 s: as long as a fixed timer's three tries, so now it gives up
        try:
            job.send(None)
        except TransferError as e:
            assert e.kind == "timeout" and e.at_item == 5
        else:
            raise AssertionError("no give-up after a stall as long as the fixed timer's patience")


def test_a_lost_final_ack_is_left_to_the_read_back_at_once(clock):
    """Every item went out and a read-back follows (ack_retries < retries): the adaptive timer's
    patience would only delay the read-back that settles it, so the upload gives up after its
    ack retries however quick they were."""
    from dispatch.protocol import TransferError

    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.0, retries=5, adaptive=True, ack_retries=2)
    job = client.upload(items(4), 0)
    next(job)
    for seq in range(4):
        clock.advance(0.002)
        wait = job.send(from_vehicle(mavlink2.MAVLink_mission_request_int_message(255, 190, seq, 0)))
    started = clock.now
    for _ in range(2):
        clock.advance(wait)
        wait = job.send(None)
    clock.advance(wait)
    try:
        job.send(None)
    except TransferError as e:
        assert e.kind == "timeout" and e.at_item == 4 and "MISSION_ACK" in e.reason
    else:
        raise AssertionError("still waiting for the final ACK after its retries")
    assert clock.now - started < 1.0  # three quick waits, not the 1 s timeout (let alone 1 s x 6)


def test_the_last_item_goes_out_only_when_asked_for():
    """Sent ahead after a loss, a last item the vehicle took would end the upload with an ACK that may be
    lost, and nothing would tell that every item went out."""
    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.0, retries=5)
    job = client.upload(items(4), 0)
    next(job)
    job.send(from_vehicle(mavlink2.MAVLink_mission_request_message(255, 190, 1, 0)))
    for _ in range(4):  # timeouts in a row: items 1 and 2 go out again, never 3
        job.send(None)
    sent = [m.seq for m in ch.sent if m.get_type() == "MISSION_ITEM_INT"]
    assert 3 not in sent and set(sent) == {1, 2}


def test_a_read_back_denied_after_a_lost_final_ack_sends_the_last_item_and_asks_again():
    from dispatch.protocol import TransferError

    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.0, retries=5, ack_retries=1)
    up = client.upload(items(3), 0)
    next(up)
    for seq in range(3):
        up.send(from_vehicle(mavlink2.MAVLink_mission_request_message(255, 190, seq, 0)))
    try:
        up.send(None)
        up.send(None)
    except TransferError as e:
        assert e.kind == "timeout" and e.at_item == 3
    else:
        raise AssertionError("the upload did not leave the missing ACK to the read-back")
    down = client.download(0)
    next(down)
    before = len(ch.sent)
    down.send(from_vehicle(mavlink2.MAVLink_mission_ack_message(255, 190, 14, 0)))  # DENIED: still receiving
    assert [(m.get_type(), getattr(m, "seq", None)) for m in ch.sent[before:]] == [("MISSION_ITEM_INT", 2)]
    before = len(ch.sent)
    down.send(from_vehicle(mavlink2.MAVLink_mission_request_message(255, 190, 2, 0)))  # it asks for it itself
    assert [(m.get_type(), m.seq) for m in ch.sent[before:]] == [("MISSION_ITEM_INT", 2)]
    before = len(ch.sent)
    down.send(from_vehicle(mavlink2.MAVLink_mission_ack_message(255, 190, 0, 0)))  # the late ACK: ask at once
    assert [m.get_type() for m in ch.sent[before:]] == ["MISSION_REQUEST_LIST"]
    down.send(from_vehicle(mavlink2.MAVLink_mission_count_message(255, 190, 3, 0)))
    assert ch.sent[-1].get_type() == "MISSION_REQUEST_INT"


def test_a_vehicle_asking_again_for_what_it_was_sent_makes_no_progress(clock):
    from dispatch.protocol import TransferError

    ch = FakeChannel()
    client = MissionClient(ch, timeout=0.05, retries=2)
    job = client.upload(items(5), 0)
    next(job)
    job.send(from_vehicle(mavlink2.MAVLink_mission_request_message(255, 190, 0, 0)))
    clock.advance(0.2)  # longer than 0.05 s x (2 + 1) without progress
    asked = 1
    try:
        for _ in range(10):
            job.send(from_vehicle(mavlink2.MAVLink_mission_request_message(255, 190, 0, 0)))
            asked += 1
    except TransferError as e:
        assert "vehicle kept re-requesting item 0 (4 requests for it" in e.reason, e.reason
    assert asked == 3  # the third repeat in a row is the give-up: retries=2 spent


class ArduPilotPlayer:
    """The vehicle side of an upload as ArduPilot plays it, on the test's clock: it asks for the next
    item at once, asks again 1 s after its last request when nothing came, answers TIMESYNC, and
    ACKs ACCEPTED after the last item.  ``drop`` names the messages lost, as (direction, type, seq,
    copy): the ``copy``-th time that message crosses the link (direction "up" to the vehicle,
    "down" from it; seq -1 for messages without one).  Answers take ``rtt``."""

    rerequest_s = 1.0

    def __init__(self, clock, client, count: int, drop: set, *, rtt: float = 0.002, answers_timesync=True):
        self.clock, self.client, self.count, self.drop, self.rtt = clock, client, count, drop, rtt
        self.answers_timesync = answers_timesync
        self.expected = None  # the seq it asks for
        self.asked_at = 0.0
        self.rerequests = 0
        self.copies: dict = {}
        self.in_flight: list = []  # (arrival time, message to the ground station)
        self.done = False

    def _lost(self, direction: str, msg) -> bool:
        key = (direction, msg.get_type(), getattr(msg, "seq", -1))
        self.copies[key] = self.copies.get(key, 0) + 1
        return key + (self.copies[key],) in self.drop

    def _say(self, msg) -> None:
        if not self._lost("down", msg):
            self.in_flight.append((self.clock.now + self.rtt, from_vehicle(msg)))

    def _ask(self) -> None:
        self.asked_at = self.clock.now
        self._say(mavlink2.MAVLink_mission_request_message(255, 190, self.expected, 0))

    def hear(self, msg) -> None:
        if self._lost("up", msg):
            return
        kind = msg.get_type()
        if kind == "TIMESYNC" and self.answers_timesync:
            self._say(mavlink2.MAVLink_timesync_message(12345, msg.ts1))
        elif kind == "MISSION_COUNT":
            self.expected = 0
            self._ask()
        elif kind == "MISSION_ITEM_INT" and self.expected is not None and msg.seq == self.expected:
            self.expected += 1
            if self.expected == self.count:
                self.expected = None
                self._say(mavlink2.MAVLink_mission_ack_message(255, 190, 0, 0))
            else:
                self._ask()

    def run(self, job, limit: int = 10_000):
        """Plays the upload to its end; returns its result and how many waits of the client ran out."""
        seen, timeouts = 0, 0
        wait = next(job)
        for _ in range(limit):
            for msg in self.client.ch.sent[seen:]:
                self.hear(msg)
            seen = len(self.client.ch.sent)
            client_at = self.clock.now + wait
            answer_at = min((t for t, _ in self.in_flight), default=float("inf"))
            again_at = self.asked_at + self.rerequest_s if self.expected is not None else float("inf")
            at = min(client_at, answer_at, again_at)
            self.clock.advance(at - self.clock.now)
            try:
                if at == answer_at:
                    k = min(range(len(self.in_flight)), key=lambda i: self.in_flight[i][0])
                    wait = job.send(self.in_flight.pop(k)[1])
                elif at == again_at:
                    self.rerequests += 1
                    self._ask()
                    continue
                else:
                    timeouts += 1
                    wait = job.send(None)
            except StopIteration as stop:
                return stop.value, timeouts
        raise AssertionError("the upload did not end")


@pytest.mark.parametrize("adaptive", [False, True], ids=["default", "adaptive"])
def test_lost_messages_are_repaired_by_the_uploader_not_by_the_vehicles_re_requests(clock, adaptive):
    """The pattern of a slow run of test_a_third_of_everything_lost_each_way_still_verifies (35-41 s
    instead of 2.5 s): the TIMESYNC probes and the first MISSION_COUNT lost, so the wait is the 1.5 s
    timeout, longer than ArduPilot's 1 s re-request.  The vehicle's request for item 1 is lost, and
    its re-request came 1 s later: taken as a 1 s round trip it held the wait at 1.5 s (half again
    the slowest sample); every request, repeated ones too, restarts the wait, so with item after
    item lost the uploader never timed out and each loss waited for the vehicle's next re-request
    (8.5 s gaps, one a second), and each re-request after a lost request was one more 1 s sample.

    Now the probes are sent again until one is answered and no request is taken for a round trip
    before then: the wait is the link's, and every loss is repaired by the uploader."""
    n = 40
    drop = {("up", "TIMESYNC", -1, k) for k in (1, 2, 3)}  # the first three probes
    drop |= {("up", "MISSION_COUNT", -1, 1), ("down", "MISSION_REQUEST", 1, 1)}
    drop |= {("up", "MISSION_ITEM_INT", seq, 1) for seq in range(5, 35, 3)}  # ten items lost once each
    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.5, retries=10 if adaptive else 5, adaptive=adaptive)
    vehicle = ArduPilotPlayer(clock, client, n, drop)
    started = clock.now
    result, timeouts = vehicle.run(client.upload(items(n), 0))
    assert result == n
    # Counted: the vehicle had to ask again at most once (before the timer knew the link) ...
    assert vehicle.rerequests <= 1, vehicle.rerequests
    # ... and the ten lost items cost a timeout each at the link's pace, not the vehicle's 1 s: the
    # whole upload, on the test's clock, within the first 1.5 s wait and one second more.
    assert timeouts <= 1 + 10 + 3, timeouts
    assert clock.now - started < 1.5 + 1.0, clock.now - started


def test_a_vehicle_that_ignores_timesync_is_measured_by_its_requests(clock):
    """Without a TIMESYNC answer the requests are the only round trips: after three unanswered probe
    batches they are sampled after all, so the wait still comes down to the link's pace."""
    n = 30
    ch = FakeChannel()
    client = MissionClient(ch, timeout=1.5, retries=5, adaptive=False)
    vehicle = ArduPilotPlayer(clock, client, n, {("up", "MISSION_ITEM_INT", 20, 1)}, answers_timesync=False)
    result, timeouts = vehicle.run(client.upload(items(n), 0))
    assert result == n and vehicle.rerequests == 0 and timeouts == 1
    assert sum(m.get_type() == "TIMESYNC" for m in ch.sent) == 3 * protocol.PROBE_BATCHES
    assert client.timer.value < 0.1

"""An EventLoop on a clock the test moves: mock vehicles whose timers (heartbeats, re-requests,
upload timeouts, link delays) run in simulated time, so what the tests count does not depend on
how busy the machine is.

No thread: ``advance(seconds)`` moves the clock in small steps and, at each, runs the timers that
are due, the queued callbacks and the sockets that have data (without waiting).  A MockVehicle
built with ``loop=SteppedLoop()`` calls into it directly (the loop is never "running").
"""

from __future__ import annotations

import heapq

from sitl_mocks.loop import EventLoop


class SteppedLoop(EventLoop):
    def __init__(self, step: float = 0.005) -> None:
        super().__init__(name="stepped")
        self.now = 0.0
        self.step = step

    def time(self) -> float:  # the loop's (and so the vehicles') clock
        return self.now

    def start(self) -> None:
        pass  # no thread: the test drives the loop

    def run_due(self) -> None:
        """Everything that is due at ``now``: sockets with data, queued callbacks, timers."""
        for _ in range(1000):  # a bound: keep going while there is work at this instant
            busy = False
            for key, _ in self._selector.select(0):
                self._run_callback(key.data, ())
                busy = True
            while self._pending:
                callback, args = self._pending.popleft()
                self._run_callback(callback, args)
                busy = True
            while self._timers and self._timers[0][0] <= self.now:
                _, _, timer = heapq.heappop(self._timers)
                if not timer.cancelled:
                    self._run_callback(timer.callback, timer.args)
                    busy = True
            if not busy:
                return

    def advance(self, seconds: float) -> None:
        end = self.now + seconds
        self.run_due()
        while self.now < end:
            self.now = min(end, self.now + self.step)
            self.run_due()


def waiting(gcs, types=None) -> list:
    """The messages (of ``types``) already on a mock_gcs.Gcs socket, read without waiting: with a
    SteppedLoop, whatever the vehicle sent has arrived by the time ``advance`` returns."""
    if isinstance(types, str):
        types = {types}
    out = []
    gcs.sock.setblocking(False)
    try:
        while True:
            try:
                data, _ = gcs.sock.recvfrom(65535)
            except BlockingIOError:
                break
            for msg in gcs.mav.parse_buffer(data) or []:
                if msg.get_type() != "BAD_DATA" and (types is None or msg.get_type() in types):
                    out.append(msg)
    finally:
        gcs.sock.settimeout(0.05)
    return out

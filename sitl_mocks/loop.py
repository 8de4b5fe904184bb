"""One selector thread that runs any number of mock vehicles.

Sixteen vehicles each taking a 500-item upload is mostly waiting on sockets, so a
single thread with a selector and a timer heap serves them all; one thread per
vehicle would only add context switches on a two-core machine.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import selectors
import socket
import threading
import time
from collections import deque
from typing import Any, Callable

log = logging.getLogger(__name__)


class Timer:
    __slots__ = ("when", "callback", "args", "cancelled")

    def __init__(self, when: float, callback: Callable[..., Any], args: tuple) -> None:
        self.when = when
        self.callback = callback
        self.args = args
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True


class EventLoop:
    """A selector loop in a background thread. Everything but ``call_soon_threadsafe``,
    ``start`` and ``stop`` must be called from the loop thread."""

    def __init__(self, name: str = "sitl-mocks") -> None:
        self._name = name
        self._selector = selectors.DefaultSelector()
        self._timers: list[tuple[float, int, Timer]] = []
        self._counter = itertools.count()
        self._pending: deque[tuple[Callable[..., Any], tuple]] = deque()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._selector.register(self._wake_r, selectors.EVENT_READ, self._drain_wakeups)
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._closed = False

    @staticmethod
    def time() -> float:
        return time.monotonic()

    @property
    def in_loop_thread(self) -> bool:
        return self._thread is not None and threading.current_thread() is self._thread

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        if self._closed:
            return
        self._stopping.set()
        self._wake()
        if self._thread is not None and threading.current_thread() is not self._thread:
            self._thread.join(timeout)
        self._closed = True
        try:
            self._selector.unregister(self._wake_r)
        except (KeyError, ValueError):
            pass
        self._selector.close()
        self._wake_r.close()
        self._wake_w.close()

    # -- scheduling ------------------------------------------------------------------------------
    def call_later(self, delay: float, callback: Callable[..., Any], *args: Any) -> Timer:
        timer = Timer(self.time() + max(0.0, delay), callback, args)
        heapq.heappush(self._timers, (timer.when, next(self._counter), timer))
        return timer

    def call_soon_threadsafe(self, callback: Callable[..., Any], *args: Any) -> None:
        self._pending.append((callback, args))
        self._wake()

    def run_in_loop(self, callback: Callable[..., Any], *args: Any, timeout: float = 5.0) -> Any:
        """Run ``callback`` in the loop thread and return its result (from any thread)."""
        if self.in_loop_thread or not self.running:
            return callback(*args)
        done = threading.Event()
        box: dict[str, Any] = {}

        def call() -> None:
            try:
                box["value"] = callback(*args)
            except BaseException as exc:  # handed back to the caller
                box["error"] = exc
            finally:
                done.set()

        self.call_soon_threadsafe(call)
        if not done.wait(timeout):
            raise TimeoutError("mock vehicle loop did not answer")
        if "error" in box:
            raise box["error"]
        return box.get("value")

    def add_reader(self, sock: socket.socket, callback: Callable[[], Any]) -> None:
        self._selector.register(sock, selectors.EVENT_READ, callback)

    def remove_reader(self, sock: socket.socket) -> None:
        try:
            self._selector.unregister(sock)
        except (KeyError, ValueError):
            pass

    # -- internals -------------------------------------------------------------------------------
    def _wake(self) -> None:
        try:
            self._wake_w.send(b"\0")
        except (BlockingIOError, OSError):
            pass  # a wake-up is already pending, or we are closing

    def _drain_wakeups(self) -> None:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def _run_callback(self, callback: Callable[..., Any], args: tuple) -> None:
        try:
            callback(*args)
        except Exception:  # one broken handler must not stop the other vehicles
            log.exception("mock vehicle callback %r failed", callback)

    def _run(self) -> None:
        while not self._stopping.is_set():
            now = self.time()
            while self._timers and self._timers[0][0] <= now:
                _, _, timer = heapq.heappop(self._timers)
                if not timer.cancelled:
                    self._run_callback(timer.callback, timer.args)
            while self._pending:
                callback, args = self._pending.popleft()
                self._run_callback(callback, args)
            if self._stopping.is_set():
                break
            timeout = 0.5
            if self._timers:
                timeout = min(timeout, max(0.0, self._timers[0][0] - self.time()))
            for key, _ in self._selector.select(timeout):
                self._run_callback(key.data, ())
        # run what was queued for shutdown (vehicles closing their sockets)
        while self._pending:
            callback, args = self._pending.popleft()
            self._run_callback(callback, args)

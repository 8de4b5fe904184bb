"""Progress lines on stderr for long work, silenced by ``--quiet``."""

from __future__ import annotations

import sys
import threading
import time
from typing import Callable

# Long work with nothing to say speaks up after this many silent seconds (the first run's compile,
# a slow layout): see Heartbeat.
HEARTBEAT_S = 3.0


class Progress:
    """Prints ``label: done/total (pct) elapsed`` at most every ``interval`` seconds."""

    def __init__(self, label: str, total: int, *, quiet: bool = False, interval: float = 0.5, stream=None):
        self.label = label
        self.total = max(1, int(total))
        self.quiet = quiet
        self.interval = interval
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.perf_counter()
        self._last = -1e9
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def update(self, done: int, note: str = "") -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if now - self._last < self.interval and done < self.total:
            return
        self._last = now
        pct = 100.0 * done / self.total
        width = 24
        filled = int(width * done / self.total)
        bar = "#" * filled + "-" * (width - filled)
        line = f"{self.label} [{bar}] {done}/{self.total} ({pct:4.0f}%) {now - self.start:5.1f}s {note}"
        if self._tty:
            self.stream.write("\r" + line.ljust(100))
            if done >= self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
        _wrote()

    def done(self, note: str = "") -> None:
        self.update(self.total, note)


def note(message: str, *, quiet: bool = False) -> None:
    if not quiet:
        # one write per line: background work (the kernels' compile) prints beside the main thread
        sys.stderr.write(message + "\n")
        sys.stderr.flush()
        _wrote()


_last_output = [time.monotonic()]  # when progress was last written (note, Progress)


def _wrote(now: float | None = None) -> None:
    _last_output[0] = time.monotonic() if now is None else now


class Heartbeat:
    """While the ``with`` block runs, a background thread calls ``beat(elapsed_s)`` whenever no
    progress has been written for ``interval`` seconds, so long work is never silent for more
    than about 1.5 x ``interval`` (it looks twice per interval), and two heartbeats at once
    (the kernels' compile beside the layout) do not both speak.  ``beat`` is not called once
    the block has ended."""

    def __init__(self, beat: Callable[[float], None], interval: float = HEARTBEAT_S, *, clock=time.monotonic):
        self.beat = beat
        self.interval = interval
        self.clock = clock
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.start = clock()

    def tick(self, now: float) -> bool:
        """One look at the clock (the thread's, or a test's): beats if progress has been silent
        for ``interval`` seconds.  Returns whether it beat."""
        if now - _last_output[0] < self.interval:
            return False
        self.beat(now - self.start)
        _wrote(now)
        return True

    def _run(self) -> None:
        while not self._stop.wait(self.interval / 2):
            with self._lock:
                if not self._stop.is_set():
                    self.tick(self.clock())

    def __enter__(self) -> "Heartbeat":
        self.start = self.clock()
        self._thread = threading.Thread(target=self._run, name="heartbeat", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        with self._lock:  # a beat under way finishes first; none starts after this
            self._stop.set()
        self._thread.join()

"""Progress lines on stderr for long work, silenced by ``--quiet``."""

from __future__ import annotations

import sys
import time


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

    def done(self, note: str = "") -> None:
        self.update(self.total, note)


def note(message: str, *, quiet: bool = False) -> None:
    if not quiet:
        print(message, file=sys.stderr, flush=True)

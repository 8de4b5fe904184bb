"""The live view on the terminal: a header and one line per vehicle, redrawn in place.

    coverage 41/96 points (42.7%) · re-plans 1 · 0:03:12
    uuv1   running  items 12/40  points 10 done, 13 ahead  left 62.1 nmi 17.0 h  eta 0:00:09  heard 0.1 s  19.5123, 114.5321
    uuv2   lost     silent for 2.1 s (silence_s 2)
    uuv5   waiting  items 0/9  points 0 done, 4 ahead  left 21.3 nmi 6.2 h  eta -  heard 0.2 s  stand-in (re-plan 1)
    uuv6   idle     idle in the plan: stands by to take over a lost vehicle's points  heard 0.3 s

On a terminal the block is rewritten in place (at most twice a second); anywhere else (a log
file, a pipe) it is printed whole every ``plain_every_s`` and whenever a vehicle's status changes.
"""

from __future__ import annotations

import shutil
import sys
import time


def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


def render(state) -> list[str]:
    lines = [f"coverage {state.searched}/{state.points} points ({100 * state.fraction:.1f}%) · "
             f"re-plans {state.replans}{' (re-planning)' if state.replanning else ''} · {_clock(state.elapsed_s)}"]
    width = max((len(v.name) for v in state.vehicles), default=4)
    for v in state.vehicles:
        head = f"{v.name:<{width}}  {v.status:<8}"
        if v.status == "lost":
            lines.append(f"{head} {v.reason}")
            continue
        where = f"  {v.lat:.5f}, {v.lon:.5f}" if v.lat is not None else ""
        heard = f"  heard {v.heard_s:.1f} s" if v.heard_s is not None else "  not heard yet"
        if v.status == "idle":  # a stand-in not called in (yet): whether it could be
            lines.append(f"{head} {v.reason}{heard}")
            continue
        where += f"  stand-in (re-plan {v.stand_in})" if v.stand_in is not None else ""
        battery = f"  battery {v.battery_percent}%" if v.battery_percent is not None else ""
        lines.append(f"{head} items {v.items_reached}/{v.items_total}  points {v.points_searched} done, "
                     f"{v.points_ahead} ahead  left {v.left_nmi:.1f} nmi {v.left_h:.1f} h  eta {_clock(v.eta_s)}"
                     f"{heard}{battery}{where}")
    return lines


class LiveView:
    def __init__(self, stream=None, *, interval_s: float = 0.5, plain_every_s: float = 10.0,
                 clock=time.monotonic):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s if self.tty else plain_every_s
        self.clock = clock
        self._drawn = 0
        self._last = -1e9

    def due(self) -> bool:
        """Whether :meth:`update` would redraw now unforced (else the caller need not build a state)."""
        return self.clock() - self._last >= self.interval_s

    def update(self, state, force: bool = False) -> None:
        if not force and not self.due():
            return
        self._last = self.clock()
        lines = render(state)
        if self.tty:
            width = shutil.get_terminal_size().columns - 1  # a wrapped line would spoil the redraw
            up = f"\x1b[{self._drawn}F" if self._drawn else ""
            self.stream.write(up + "".join(f"{line[:width]}\x1b[K\n" for line in lines))
            self._drawn = len(lines)
        else:
            self.stream.write("\n".join(lines) + "\n")
        self.stream.flush()

    def close(self, state) -> None:
        self.update(state, force=True)

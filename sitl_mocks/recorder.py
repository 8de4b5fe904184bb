"""``--record DIR``: what a vehicle actually flew, as JSON lines, written as it flies.

``DIR/vehicle-SYSID.jsonl``, one object a line, ``t`` in mission time (simulated seconds since
the mission first started):

- ``{"kind": "track", "t", "lat", "lon", "depth"}``: where it is, every simulation step (10 a second);
- ``{"kind": "reached", "t", "seq", "lat", "lon", "depth", "armed"}``: a mission item reached, where it
  was then, and whether it was armed (ArduSub runs its mission through in place in AUTO while disarmed);
- ``{"kind": "mission", "t", "count", "items": [[seq, command, lat_e7, lon_e7], ...]}``: a mission it accepted;
- ``{"kind": "event", "t", "what"}``: lost, back, stalled, failed, armed, disarmed, started.

The positions are the vehicle's own, without the noise added to its GLOBAL_POSITION_INT, so a test
can judge what was searched from what was flown.  Depth is metres below the surface (home altitude).
"""

from __future__ import annotations

import json
import os
from pathlib import Path


class Recorder:
    def __init__(self, folder: str | os.PathLike, system_id: int) -> None:
        path = Path(folder)
        path.mkdir(parents=True, exist_ok=True)
        self.path = path / f"vehicle-{system_id}.jsonl"
        self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed by close()
        self._lines: list[str] = []

    def write(self, kind: str, t: float, **fields) -> None:
        self._lines.append(json.dumps({"kind": kind, "t": round(t, 3), **fields}))

    def position(self, kind: str, t: float, lat: float, lon: float, rel_alt: float, **fields) -> None:
        self.write(kind, t, lat=round(lat, 9), lon=round(lon, 9), depth=round(-rel_alt, 3), **fields)

    def flush(self) -> None:
        if self._lines and not self._file.closed:
            self._file.write("\n".join(self._lines) + "\n")
            self._file.flush()
        self._lines.clear()

    def close(self) -> None:
        self.flush()
        self._file.close()


def read_record(path: str | os.PathLike) -> list[dict]:
    """The lines of a record file (a last line cut short by a crash is skipped)."""
    out = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out

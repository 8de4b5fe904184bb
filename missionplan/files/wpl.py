"""QGC WPL 110 text missions (``.waypoints`` / ``.txt``).

Format: docs/firmware-notes.md §2.  Header ``QGC WPL 110``,
then one line per item with 12 tab-separated columns
``seq current frame command p1 p2 p3 p4 lat lon alt autocontinue``.

Line 0 is the home position (frame 0, absolute altitude, current = 1), the
ArduPilot and Mission Planner convention that QGC also expects of a 110 file.
A PX4 mission has no home item on the vehicle, but its file still gets the
planned home as line 0, as Mission Planner writes it; the uploader leaves it
out for PX4.  A WPL file cannot say which firmware it is for, nor hold the
fence, rally points or speeds: :func:`read_wpl` returns an ArduPilot mission of
a generic vehicle with none of those.

Numbers are written exactly: the shortest text that reads back as the same
double, with at least 8 decimals for latitude/longitude (pymavlink's ``%f``
keeps 6, about 0.11 m) and 6 for the rest.  NaN is written ``nan`` (what
pymavlink writes too).  No comment lines are written: QGC's reader treats any
line that is not 12 tab-separated fields as a corrupt file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic
from ..errors import MissionFileError
from ..mission import Autopilot, MavCmd, MavFrame, MavType, Mission, MissionItem, max_mission_items, unset_coordinate
from .plan import check_sendable, fallback_home, item_position_problem, latlon_problem, read_text

HEADER = "QGC WPL 110"
COLUMNS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
           "latitude", "longitude", "altitude", "autocontinue")
# A WPL file is an ArduPilot mission: home on line 0, then at most 65534 items (MAVLink's uint16
# count, home included).  A line as written here takes about 95 bytes; at 256 bytes a line, the
# largest mission fits in 16 MiB, and a larger file is refused before it is read.
MAX_WPL_ITEMS = max_mission_items(Autopilot.ARDUPILOT)
MAX_WPL_FILE_BYTES = 16 * 2**20


def _number(value: float, min_decimals: int) -> str:
    return np.format_float_positional(float(value), unique=True, trim="k", min_digits=min_decimals)


def _line(seq: int, current: int, item: MissionItem) -> str:
    fields = [str(seq), str(current), str(int(item.frame)), str(int(item.command))]
    fields += [_number(p, 6) for p in (item.param1, item.param2, item.param3, item.param4)]
    fields += [_number(item.x, 8), _number(item.y, 8), _number(item.z, 6), "1" if item.autocontinue else "0"]
    return "\t".join(fields)


def wpl_text(mission: Mission) -> str:
    lat, lon, alt = mission.home if mission.home is not None else fallback_home(mission)
    home = MissionItem(command=MavCmd.NAV_WAYPOINT, frame=MavFrame.GLOBAL, x=lat, y=lon, z=alt)
    lines = [HEADER, _line(0, 1, home)]
    lines += [_line(i, 0, item) for i, item in enumerate(mission.items, start=1)]
    return "\n".join(lines) + "\n"


def write_wpl(mission: Mission, path: str | Path) -> None:
    """Writes ``mission`` as a QGC WPL 110 file, home on line 0 (atomically, LF line ends)."""
    check_sendable(mission, path)
    if len(mission.items) > MAX_WPL_ITEMS:  # a PX4 mission may hold one more, but not beside a home line
        raise MissionFileError(f"cannot write {len(mission.items)} mission items: a WPL file holds home and "
                               f"at most {MAX_WPL_ITEMS} items", file=path)
    write_text_atomic(path, wpl_text(mission), newline="\n")


def read_wpl(path: str | Path) -> Mission:
    """Reads a QGC WPL 110 file (LF or CRLF; ``#`` comments and blank lines skipped).

    Line 0 becomes ``Mission.home``; the rest are the items.
    """
    path = Path(path)
    lines = read_text(path, MAX_WPL_FILE_BYTES, f"home and {MAX_WPL_ITEMS} items, the most MAVLink can send, "
                      "fit at 256 bytes a line").splitlines()
    if not lines or lines[0].strip() != HEADER:
        found = lines[0].strip()[:40] if lines else ""
        raise MissionFileError(f"expected the header {HEADER!r}, got {found!r}", file=path, key="line 1")
    home = None
    items: list[MissionItem] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        seq, current, item = _parse_line(text, path, lineno)
        if home is None:
            bad = unset_coordinate(item.x, item.y, item.z)
            problem = f"home {bad}: the home line needs numbers" if bad else latlon_problem(item.x, item.y)
            if problem:
                raise MissionFileError(problem, file=path, key=f"line {lineno}")
            home = (item.x, item.y, item.z)
            continue
        problem = item_position_problem(item)
        if problem:
            raise MissionFileError(problem, file=path, key=f"line {lineno}")
        if len(items) == MAX_WPL_ITEMS:
            raise MissionFileError(f"more than {MAX_WPL_ITEMS} mission items after home, the most MAVLink can "
                                   "send a vehicle", file=path, key=f"line {lineno}")
        items.append(item)
    return Mission(items=tuple(items), home=home, autopilot=Autopilot.ARDUPILOT, vehicle_type=MavType.GENERIC)


def _parse_line(text: str, path: Path, lineno: int) -> tuple[int, int, MissionItem]:
    fields = text.split()  # tabs as written; spaces as pymavlink also accepts
    if len(fields) != len(COLUMNS):
        raise MissionFileError(f"expected {len(COLUMNS)} tab-separated fields, got {len(fields)}",
                               file=path, key=f"line {lineno}")

    def integer(i: int, low: int, high: int) -> int:
        try:
            value = int(fields[i])
        except ValueError:
            raise MissionFileError(f"{COLUMNS[i]} {fields[i][:30]!r} is not an integer", file=path,
                                   key=f"line {lineno}") from None
        if not low <= value <= high:
            raise MissionFileError(f"{COLUMNS[i]} {value} is outside [{low}, {high}]", file=path,
                                   key=f"line {lineno}")
        return value

    def number(i: int) -> float:
        try:
            return float(fields[i])
        except ValueError:
            raise MissionFileError(f"{COLUMNS[i]} {fields[i][:30]!r} is not a number", file=path,
                                   key=f"line {lineno}") from None

    seq = integer(0, 0, MAX_WPL_ITEMS)
    current = integer(1, 0, 1)
    frame = integer(2, 0, 255)
    command = integer(3, 0, 65535)
    p = [number(i) for i in range(4, 11)]
    autocontinue = integer(11, 0, 1)
    item = MissionItem(command=command, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                       x=p[4], y=p[5], z=p[6], autocontinue=bool(autocontinue))
    return seq, current, item


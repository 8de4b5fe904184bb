"""Errors raised by missionplan (and by dispatch, which uses this module).

Every error the project raises derives from :class:`MissionPlanError`:

- :class:`UserInputError` and its subclasses (:class:`ScenarioError`,
  :class:`MissionFileError`, ``dispatch.fleet.FleetFileError``,
  ``missionplan.bench.instances.BenchInputError``): the user's mistake, in a
  file, an option or an argument of the Python API.  The CLIs print its one
  line and exit with status 2.
- :class:`CoverageError`, :class:`InfeasiblePlanError`: valid input that no
  plan satisfies.  Exit status 1.
- :class:`ClusterError`: the Dask scheduler named by ``--scheduler`` cannot be reached, or
  the cluster was lost during the work (a network failure, as a vehicle link's is).  Exit status 1.
- :class:`InternalError`: a stage was handed what the stage before it must
  never produce, or a library the project drives failed.  Exit status 1.

The only other exceptions are those of Python's own protocols: ``KeyError``
from a lookup by name (``Scenario.vehicle``, ``Plan.vehicle``,
``RoutingResult.route``), ``TypeError`` for an argument of the wrong type and
``AttributeError`` for a missing attribute.  tests/test_errors.py holds the
code to this.
"""

from __future__ import annotations

import difflib
from typing import Iterable


class MissionPlanError(Exception):
    """Base class of every error raised by missionplan."""


class UserInputError(MissionPlanError, ValueError):
    """Bad input from the user: the message names the file, the key and the problem.

    ``file`` is the path of the offending file (or None for objects built in
    Python), ``key`` the dotted key or ``line N`` inside it.
    """

    def __init__(self, problem: str, *, file: object = None, key: str | None = None):
        self.problem = problem
        self.file = None if file is None else str(file)
        self.key = key
        super().__init__(self._format())

    def _format(self) -> str:
        where = ": ".join(p for p in (self.file, self.key) if p)
        return _one_line(f"{where}: {self.problem}" if where else self.problem)


def _one_line(text: str) -> str:
    """Escapes control characters (a key or file name may hold a newline): the CLI prints one line."""
    return "".join(
        ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii") for ch in text
    )


class ScenarioError(UserInputError):
    """A scenario file or a scenario built in Python is invalid."""


class MissionFileError(UserInputError):
    """A .plan, .waypoints or .geojson file cannot be read."""


class CoverageError(MissionPlanError):
    """A layout does not cover all open water (and the user did not accept less)."""


class InfeasiblePlanError(MissionPlanError):
    """No plan satisfies the constraints (for example a vehicle's endurance)."""


class ClusterError(MissionPlanError):
    """The Dask scheduler cannot be reached, or the cluster went away during the work."""


class InternalError(MissionPlanError):
    """A stage got what the stage before it must never hand over, or a library we drive failed.

    Not the user's doing: a bug to report, with the message.
    """


def spelling_hint(value: object, allowed: Iterable[str]) -> str:
    """`` (use 'surface_boat')`` when ``value`` is another spelling of an allowed name (other case,
    '-' or ' ' for '_'), `` (did you mean 'px4'?)`` for a near miss, else ''."""
    if not isinstance(value, str):
        return ""
    allowed = [a for a in allowed if isinstance(a, str)]
    normal = value.strip().lower().replace("-", "_").replace(" ", "_")
    if normal in allowed:
        return f" (use {normal!r})"
    close = near_miss(normal, allowed)
    return f" (did you mean {close!r}?)" if close else ""


def missing_key(name: str, found: Iterable[str] = ()) -> str:
    """``missing key NAME``, naming a key of ``found`` (the table's unknown keys) that looks like a typo of it."""
    typo = near_miss(name, found)
    return f"missing key {name}" + (f" (found {typo}: a typo?)" if typo else "")


def unknown_key(name: str, allowed: Iterable[str] | None) -> str:
    """``unknown key (allowed: a, b)``, with the allowed key it looks like a typo of."""
    if allowed is None:
        return "unknown key (a typo?)"
    allowed = sorted(allowed)
    typo = near_miss(name, allowed)
    return f"unknown key ({f'did you mean {typo}? ' if typo else ''}allowed: {', '.join(allowed)})"


def near_miss(name: str, candidates: Iterable[str]) -> str | None:
    """The one of ``candidates`` that ``name`` looks like a typo or a short form of, if any."""
    candidates = [c for c in candidates if isinstance(c, str)]
    part_of = [c for c in candidates if name in c.split("_")]  # rover -> ground_rover
    if len(part_of) == 1:
        return part_of[0]
    short_of = [c for c in candidates if len(name) >= 4 and c[:1] == name[:1] and _subsequence(name, c)]
    if len(short_of) == 1:  # sysid -> system_id, compid -> component_id
        return short_of[0]
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.75)
    return close[0] if close else None


def _subsequence(short: str, long: str) -> bool:
    rest = iter(long)
    return all(ch in rest for ch in short)


def read_user_text(path, error: type[UserInputError] = UserInputError, what: str = "file", *,
                   max_bytes: int | None = None, why: str = "") -> str:
    """The UTF-8 text of a user's file (a BOM is dropped); any failure is one ``error`` naming the file.

    A file larger than ``max_bytes`` is refused before it is read (``why`` says where the limit
    comes from), and so is anything but a regular file: a FIFO or a device could block or never end.
    """
    import os
    import stat
    from pathlib import Path

    path = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO that no one writes to returns at once instead of waiting forever
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        with os.fdopen(fd, "rb") as f:
            st = os.fstat(f.fileno())
            if stat.S_ISDIR(st.st_mode):
                raise error(f"is a directory, not a {what}", file=path)
            if not stat.S_ISREG(st.st_mode):
                raise error(f"is not a regular file (a device, pipe or socket), not a {what}", file=path)
            if max_bytes is not None and st.st_size > max_bytes:
                raise error(_too_big(st.st_size, max_bytes, what, why), file=path)
            data = f.read() if max_bytes is None else f.read(max_bytes + 1)
        if max_bytes is not None and len(data) > max_bytes:  # it grew while we read it
            raise error(_too_big(len(data), max_bytes, what, why), file=path)
        return data.decode("utf-8-sig")
    except UserInputError:
        raise
    except FileNotFoundError:
        raise error("file not found", file=path) from None
    except IsADirectoryError:
        raise error(f"is a directory, not a {what}", file=path) from None
    except UnicodeDecodeError as exc:
        raise error(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=path) from None
    except OSError as exc:
        raise error(f"cannot read: {exc.strerror}", file=path) from None
    except ValueError as exc:  # a NUL in the path
        raise error(f"cannot read: {exc}", file=path) from None


def _too_big(size: int, limit: int, what: str, why: str) -> str:
    return f"{_mib(size)} is too large for a {what}: at most {_mib(limit)}" + (f" ({why})" if why else "")


def _mib(n: int) -> str:
    return f"{n / 2**20:.1f} MiB" if n < 2**30 else f"{n / 2**30:.1f} GiB"


class ChartError(UserInputError):
    """A chart or grid file (GeoJSON, KML, Shapefile, GeoPackage, .plan fence, GeoTIFF, NetCDF,
    CSV) cannot be read or used."""

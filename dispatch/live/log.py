"""The run log: one event a line (JSON), appended and flushed as it happens, read back by ``--resume``."""

from __future__ import annotations

import json
import os
from pathlib import Path

from missionplan.errors import UserInputError, read_user_text

from .events import FleetEvent, RunStarted, event_from_dict


class RunLogError(UserInputError):
    """A run log that cannot be resumed from."""


class RunLog:
    """Appends events to a JSONL file; every line is flushed to the OS at once (a crash loses none)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            raise RunLogError(f"cannot write the run log: {exc.strerror or exc}", file=self.path) from None

    def write(self, event: FleetEvent) -> None:
        self._file.write(event.to_json() + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_log(path: str | os.PathLike) -> list[FleetEvent]:
    """Every event of a run log.  A last line cut short (the ground station died mid-write) is
    dropped; any other line that is not an event is an error naming the line."""
    path = Path(path)
    text = read_user_text(path, RunLogError, "run log")
    lines = text.splitlines()
    events = []
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            events.append(event_from_dict(json.loads(line)))
        except (ValueError, TypeError) as exc:
            if n == len(lines) and not text.endswith("\n"):
                break  # the write that the crash interrupted
            raise RunLogError(f"not a run-log event: {exc}", file=path, key=f"line {n}") from None
    if not events or not isinstance(events[0], RunStarted):
        raise RunLogError("does not start with a run_started event: not a dispatch run log", file=path)
    return events

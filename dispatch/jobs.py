"""Driving per-vehicle transfers: all on one thread (the default), or one thread each.

A job is a generator that yields how many seconds it is prepared to wait for
its vehicle's next message and is sent that message, or None when the wait
ran out.  Written this way a transfer reads like blocking code but costs no
thread: :func:`run_jobs` runs every vehicle's job on the selector loop that
reads the sockets, so a 16-vehicle upload never hands a message from one
thread to another (on CPython that hand-off, and the GIL it contends for,
cost more than parsing the message).  :func:`run_threaded` drives the same
generator from a thread with a blocking queue, for the mavsdk backend whose
calls block.
"""

from __future__ import annotations

import time
from typing import Any, Generator

from .transport import Channel, Hub

Job = Generator[float, Any, Any]


class JobFailed(Exception):
    """A job raised; ``error`` is the exception."""

    def __init__(self, error: BaseException):
        super().__init__(str(error))
        self.error = error


class _Running:
    __slots__ = ("gen", "channel", "deadline", "done", "result")

    def __init__(self, gen: Job, channel: Channel):
        self.gen = gen
        self.channel = channel
        self.deadline = 0.0
        self.done = False
        self.result: Any = None

    def resume(self, value) -> None:
        try:
            wait = self.gen.send(value)
        except StopIteration as stop:
            self.finish(stop.value)
            return
        except Exception as exc:  # noqa: BLE001 - reported per vehicle, never fatal to the fleet
            self.finish(JobFailed(exc))
            return
        self.deadline = time.monotonic() + max(0.0, float(wait))

    def finish(self, result) -> None:
        self.done = True
        self.result = result
        self.channel.job = None

    def push(self, msg) -> None:
        if not self.done:
            self.resume(msg)


def run_jobs(hub: Hub, jobs: list[tuple[Channel, Job]]) -> list[Any]:
    """Runs every job to completion on the calling thread; returns their results in order."""
    running = [_Running(gen, ch) for ch, gen in jobs]
    for r in running:
        r.channel.job = r
    for r in running:
        r.resume(None)
    while True:
        active = [r for r in running if not r.done]
        if not active:
            break
        now = time.monotonic()
        wait = min(r.deadline for r in active) - now
        hub.poll(min(0.05, max(0.0, wait)))
        now = time.monotonic()
        for r in active:
            if not r.done and now >= r.deadline:
                r.resume(None)
    return [r.result for r in running]


def run_threaded(channel: Channel, gen: Job) -> Any:
    """Runs one job on this thread, its messages coming through the channel's queue (hub thread running)."""
    try:
        wait = gen.send(None)
        while True:
            wait = gen.send(channel.recv(wait))
    except StopIteration as stop:
        return stop.value
    except Exception as exc:  # noqa: BLE001
        return JobFailed(exc)

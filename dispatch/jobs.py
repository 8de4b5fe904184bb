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

from missionplan.errors import InternalError

from .transport import Channel, Hub

Job = Generator[float, Any, Any]


class JobFailed(Exception):
    """A job raised; ``error`` is the exception."""

    def __init__(self, error: BaseException):
        super().__init__(str(error))
        self.error = error


class _Running:
    __slots__ = ("gen", "channel", "deadline", "done", "result", "on_done")

    def __init__(self, gen: Job, channel: Channel, on_done=None):
        self.gen = gen
        self.channel = channel
        self.deadline = 0.0
        self.done = False
        self.result: Any = None
        self.on_done = on_done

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
        if self.channel.job is self:
            self.channel.job = None

    def push(self, msg) -> None:
        if not self.done:
            self.resume(msg)


class JobPool:
    """Jobs run a turn at a time on the caller's thread, started whenever the caller likes.

    :func:`run_jobs` drives a fixed set of jobs to completion; a live operation
    (:mod:`dispatch.live`) keeps one pool for the whole run and calls :meth:`step` from its own
    loop.  One job per vehicle channel at a time.
    """

    def __init__(self, hub: Hub):
        self.hub = hub
        self._running: list[_Running] = []

    def add(self, channel: Channel, gen: Job, on_done=None) -> _Running:
        """Starts ``gen`` on ``channel``; ``on_done(result)`` is called when it ends (JobFailed if it raised)."""
        if channel.job is not None:
            raise InternalError(f"vehicle {channel.vehicle.name} already runs a job")
        r = _Running(gen, channel, on_done)
        channel.job = r
        self._running.append(r)
        r.resume(None)
        return r

    def cancel(self, channel: Channel) -> None:
        """Ends the channel's job where it is (its ``on_done`` is not called)."""
        r = channel.job
        if r is not None:
            r.on_done = None
            r.gen.close()
            r.finish(None)

    @property
    def active(self) -> bool:
        return any(not r.done for r in self._running)

    def step(self, timeout: float) -> None:
        """Reads the links for up to ``timeout`` seconds (less when a job's wait runs out first),
        resumes the jobs whose wait ran out, and reports the ones that ended."""
        active = [r for r in self._running if not r.done]
        wait = timeout
        if active:
            wait = min(wait, min(r.deadline for r in active) - time.monotonic())
        self.hub.poll(min(timeout, max(0.0, wait)))
        now = time.monotonic()
        for r in active:
            if not r.done and now >= r.deadline:
                r.resume(None)
        ended = [r for r in self._running if r.done]
        self._running = [r for r in self._running if not r.done]
        for r in ended:
            if r.on_done is not None:
                r.on_done(r.result)


def run_jobs(hub: Hub, jobs: list[tuple[Channel, Job]]) -> list[Any]:
    """Runs every job to completion on the calling thread; returns their results in order."""
    pool = JobPool(hub)
    running = [pool.add(ch, gen) for ch, gen in jobs]
    while pool.active:
        pool.step(0.05)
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

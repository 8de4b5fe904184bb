"""Where independent work runs: in this process, on local processes, or on a Dask cluster.

The router's starts of its sub-problems (:mod:`missionplan.routing.parallel`) and the bench's
cases (:mod:`missionplan.bench.runner`) are plain functions of picklable inputs, handed to an
executor: any object whose ``submit(fn, *args)`` returns a future with ``.result()``
(``concurrent.futures`` executors, Dask's ``Client.get_executor()``).

``--scheduler ADDRESS`` (``missionplan plan/route/bench``) connects to a running Dask scheduler
with :func:`scheduler_executor`; it needs the ``distributed`` package (``pip install
'uuv-missionplan[cluster]'``).  A missing package or a malformed address is the user's mistake
(exit 2); a scheduler that does not answer, or a cluster lost during the work, is a network
failure (:class:`~missionplan.errors.ClusterError`, exit 1), as a vehicle link's is.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import re
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterator, Sequence

from .errors import ClusterError, MissionPlanError, UserInputError

# How long --scheduler waits for the scheduler to answer before giving up (seconds).
CONNECT_TIMEOUT_S = 20.0
# tcp://host:port, tls://host:port, inproc://..., or host:port (Dask's own spellings)
_ADDRESS = re.compile(r"(?:(tcp|tls|ucx|ws|wss)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})|inproc://\S+")


def local_process_pool(tasks: int, jobs: int | None = None) -> cf.ProcessPoolExecutor:
    """A pool of ``min(jobs or cores, tasks)`` fresh interpreters ("spawn": no forked copies of
    numba's or BLAS's threads).  The caller shuts it down."""
    workers = max(1, min(jobs or os.cpu_count() or 1, tasks))
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def check_scheduler_address(address: str, key: str = "--scheduler") -> str:
    """The address as Dask spells it; a malformed one is refused (exit 2) before any connection."""
    text = address.strip()
    m = _ADDRESS.fullmatch(text)
    if m is None or (m.group(3) is not None and not 0 < int(m.group(3)) < 65536):
        raise UserInputError(f"{address!r} is not a scheduler address: give tcp://HOST:PORT (a Dask scheduler, "
                             "for example tcp://127.0.0.1:8786)", key=key)
    return text


@contextlib.contextmanager
def scheduler_executor(address: str, *, timeout_s: float | None = None, key: str = "--scheduler") -> Iterator[Any]:
    """A ``concurrent.futures``-like executor on the Dask scheduler at ``address``, closed on exit."""
    address = check_scheduler_address(address, key)
    try:
        import distributed
    except ImportError:
        raise UserInputError("needs the distributed package (Dask): pip install 'uuv-missionplan[cluster]'",
                             key=key) from None
    timeout = CONNECT_TIMEOUT_S if timeout_s is None else timeout_s
    try:
        client = distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, cf.TimeoutError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s "
                           f"({type(exc).__name__}: {_first_line(exc)})") from None
    try:
        yield client.get_executor()
    finally:
        with contextlib.suppress(Exception):  # a scheduler gone mid-run must not hide the error it caused
            client.close(timeout=timeout)


def results_in_order(executor: Any, fn: Callable[[Any], Any], items: Sequence[Any],
                     on_done: Callable[[int, Any], None] | None = None) -> list[Any]:
    """``[fn(item) for item in items]`` computed on ``executor``; ``on_done(i, result)`` as each ends.

    A project error raised by ``fn`` (a UserInputError, say) comes back as itself; a failure of the
    executor or its transport (a lost worker or scheduler) becomes a :class:`ClusterError`."""
    futures = [executor.submit(fn, item) for item in items]
    index = {id(f): i for i, f in enumerate(futures)}
    pending = cf.as_completed(futures) if all(isinstance(f, cf.Future) for f in futures) else iter(futures)
    results: list[Any] = [None] * len(items)
    try:
        for fut in pending:
            i = index[id(fut)]
            try:
                results[i] = fut.result()
            except MissionPlanError:
                raise
            except (OSError, TimeoutError, cf.CancelledError, cf.TimeoutError, BrokenProcessPool) as exc:
                raise ClusterError(f"the work was lost ({type(exc).__name__}: {_first_line(exc)})") from None
            except Exception as exc:
                if type(exc).__module__.split(".")[0] == "distributed":  # KilledWorker and its kind
                    raise ClusterError(f"the cluster lost the work ({type(exc).__name__}: {_first_line(exc)})") from None
                raise
            if on_done is not None:
                on_done(i, results[i])
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    return results


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else "no detail"


def add_scheduler_argument(parser, what: str) -> None:
    """``--scheduler ADDRESS`` on a subcommand whose independent work is ``what``."""
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help=f"run {what} on the Dask scheduler at ADDRESS (tcp://HOST:PORT; needs the "
                             "[cluster] extra) instead of local processes")


def executor_for(address: str | None) -> contextlib.AbstractContextManager:
    """The executor ``--scheduler`` names (None: local), as a context manager."""
    return contextlib.nullcontext() if address is None else scheduler_executor(address)

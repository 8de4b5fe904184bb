"""Compiling the routing kernels with numba: once after an install, with progress, only what a run uses.

Every kernel declares the one signature it is compiled for (without one, numba compiles a
variant for each mix of argument types it meets: int32 against int64, each literal constant).
The kernels of a module form a :class:`KernelSet`.  :func:`prepare_kernels` compiles (or loads)
whole sets in the order their kernels are defined, a kernel after the ones it calls, with
progress; from then on a kernel refuses other argument types (numba's "No matching definition"
TypeError) rather than compile a variant.  :class:`KernelPreparation` does the same in a
background thread, so that the compile overlaps other work (the layout).

A kernel that only other kernels call is declared ``inner=True``: numba then makes it no
wrapper for calls from Python (unboxing every argument: about a fifth of the compile for
helpers with many array arguments), and a call from Python raises a TypeError.

numba keeps the machine code in its cache.  An install fills one on the installing machine
(``setup.py`` runs :mod:`.prebuild` into ``missionplan/_kernel_cache``); while that folder
exists and is writable, :class:`InstalledKernelCache` points numba there for the kernel modules
(:data:`KERNEL_SOURCES`).  Otherwise numba's own search order: ``NUMBA_CACHE_DIR`` when that is
set, else the ``__pycache__`` beside the module when it is writable, else the user's cache folder
(``~/.cache/numba``).  An entry is keyed on numba's version, the CPU and a hash of the source
(for the installed cache: of all the kernel modules together, since a kernel's machine code holds
the kernels it calls from other modules), so an edit, a numba upgrade or another machine
compiles afresh (and writes the cache again).  ``MISSIONPLAN_KERNEL_CACHE=off`` ignores the
installed cache.  Where no folder is writable at all the kernels are compiled without a cache,
in every run, and the report says so.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from numba import njit
from numba.core import caching, event
from numba.core.dispatcher import Dispatcher

from ..progress import HEARTBEAT_S, Heartbeat

Report = Callable[[str], None] | None

# One set at a time: a background preparation and the router's own call never compile side by side.
_COMPILE_LOCK = threading.RLock()

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # missionplan/
INSTALLED_CACHE_DIR = PACKAGE_DIR / "_kernel_cache"  # filled at install time by .prebuild
# The modules whose kernels the installed cache holds (paths inside the package).
KERNEL_SOURCES = ("routing/jit.py", "routing/_kernels.py", "routing/_search_kernels.py", "routing/_visibility.py",
                  "layout/_cells.py")


class InstalledKernelCache(caching._CacheLocator):
    """numba cache locator: the kernel modules' entries in ``missionplan/_kernel_cache``, stamped with
    a hash of all of :data:`KERNEL_SOURCES` (not a file's time: an install copies the files)."""

    _stamps: dict[tuple, str] = {}

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno

    def get_cache_path(self) -> str:
        return str(INSTALLED_CACHE_DIR)

    def get_source_stamp(self) -> str:
        files = [PACKAGE_DIR / name for name in KERNEL_SOURCES]
        key = tuple((f.stat().st_mtime_ns, f.stat().st_size) for f in files)  # hash again after an edit
        if key not in self._stamps:
            digest = hashlib.sha256()
            for f in files:
                digest.update(f.read_bytes())
            self._stamps[key] = digest.hexdigest()
        return self._stamps[key]

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.environ.get("MISSIONPLAN_KERNEL_CACHE", "").lower() in ("off", "0", "no"):
            return None
        if not INSTALLED_CACHE_DIR.is_dir() or not any(Path(py_file).resolve() == PACKAGE_DIR / name
                                                       for name in KERNEL_SOURCES):
            return None  # numba's own locators
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()  # writable: an entry that does not match is compiled and written again
        except OSError:
            return None
        return self


if InstalledKernelCache not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, InstalledKernelCache)


class KernelSet:
    """The kernels of one module, each with its one signature.

    ``about_s``: the CPU seconds the set takes to compile, as ``benchmarks/first_run.py``
    measured them for the README, for the first-run message.
    """

    def __init__(self, name: str, about_s: float, needs: Sequence[KernelSet] = ()):
        self.name = name
        self.about_s = about_s
        # the sets whose kernels this one's call: prepared (and closed to other signatures) first,
        # else compiling a call with a constant argument would add a literal variant to them
        self.needs = tuple(needs)
        self.kernels: list[tuple[object, object]] = []  # (numba dispatcher, signature), in definition order
        self.cached = True  # False when numba found no writable cache folder
        self.ready = False

    def kernel(self, signature, *, inner: bool = False, **options):
        """Decorator: ``@KERNELS.kernel(f8(I1, i8))`` makes a numba kernel compiled for that signature
        only; ``inner=True`` for one that only other kernels call (no wrapper for Python);
        ``options`` go to numba's njit (``inline="always"`` for a small helper)."""
        if inner:
            options = dict(options, no_cpython_wrapper=True, no_cfunc_wrapper=True)

        def decorate(py_func):
            try:
                dispatcher = njit(cache=True, **options)(py_func)
            except RuntimeError:  # numba: "cannot cache function ...: no locator available"
                self.cached = False
                dispatcher = njit(**options)(py_func)
            if inner and isinstance(dispatcher, Dispatcher):  # not under NUMBA_DISABLE_JIT
                dispatcher.__class__ = _InnerKernel
            self.kernels.append((dispatcher, signature))
            return dispatcher

        return decorate

    def __repr__(self) -> str:
        return f"KernelSet({self.name!r}, {len(self.kernels)} kernels, ready={self.ready})"


class _InnerKernel(Dispatcher):
    """A kernel compiled without numba's wrapper for Python: a call from Python would jump to a
    wrapper that is not there, so it raises instead (calls from other kernels never come here)."""

    def __call__(self, *args, **kwargs):
        raise TypeError(f"{self.py_func.__qualname__} is an inner kernel: only other kernels call it")


@dataclass(frozen=True)
class CompileStats:
    """What :func:`prepare_kernels` did."""

    kernels: int  # kernels made ready (compiled, or loaded from numba's cache)
    compiled: int  # of which numba compiled (they were not in its cache)
    seconds: float
    cache_dir: str | None  # where numba keeps them (None: no cache)


def _cache_dir(sets: Sequence[KernelSet]) -> str | None:
    for s in sets:
        for dispatcher, _sig in s.kernels:
            path = getattr(getattr(dispatcher, "stats", None), "cache_path", None)  # none under NUMBA_DISABLE_JIT
            if path:
                return str(path)
    return None


def prepare_kernels(sets: Sequence[KernelSet], report: Report = None, *, heartbeat_s: float = HEARTBEAT_S,
                    after_kernel: Callable[[int, int], None] | None = None) -> CompileStats:
    """Compiles (or loads from numba's cache) every kernel of ``sets`` not ready yet, in order.

    ``report(line)`` receives the progress: a line as soon as numba starts compiling (a kernel
    is not in its cache) with the time to expect, a line whenever progress has been silent for
    ``heartbeat_s`` seconds (:class:`~missionplan.progress.Heartbeat`), even while one long
    kernel compiles, and a last line with the time taken and where the cache is.  When every
    kernel comes from the cache there is nothing to say unless loading takes that long.
    ``after_kernel(done, total)`` is called after each kernel.
    """
    t0 = time.perf_counter()
    with _COMPILE_LOCK:
        todo = [s for s in _with_needs(sets) if not s.ready]
        total = sum(len(s.kernels) for s in todo)
        if total == 0:
            return CompileStats(0, 0, 0.0, _cache_dir(sets))
        progress = _CompileProgress(todo, total, report)
        with contextlib.ExitStack() as stack:
            stack.enter_context(event.install_listener("numba:compile", progress))
            if report is not None:
                stack.enter_context(Heartbeat(progress.beat, heartbeat_s))
            for s in todo:
                for dispatcher, signature in s.kernels:
                    if not hasattr(dispatcher, "compile"):  # NUMBA_DISABLE_JIT: plain Python functions
                        progress.done += 1
                        continue
                    misses = sum(dispatcher.stats.cache_misses.values())
                    dispatcher.compile(signature)
                    dispatcher.disable_compile()  # no variant for whatever types a call brings
                    progress.compiled += sum(dispatcher.stats.cache_misses.values()) > misses
                    progress.done += 1
                    if after_kernel is not None:
                        after_kernel(progress.done, total)
                s.ready = True
        stats = CompileStats(total, progress.compiled, time.perf_counter() - t0, _cache_dir(todo))
    if report is not None and stats.compiled:
        if all(s.cached for s in todo):
            where = f"numba keeps them in {stats.cache_dir}"
        else:
            where = ("numba found no writable cache folder: they are compiled again in every run "
                     "(set NUMBA_CACHE_DIR to a writable folder)")
        report(f"routing kernels compiled in {stats.seconds:.1f} s; {where}")
    return stats


def _with_needs(sets: Sequence[KernelSet]) -> list[KernelSet]:
    """``sets`` with the sets each needs before it, each once, in an order that prepares a set's needs first."""
    out: list[KernelSet] = []

    def add(s: KernelSet) -> None:
        if s not in out:
            for need in s.needs:
                add(need)
            out.append(s)

    for s in sets:
        add(s)
    return out


class _CompileProgress(event.Listener):
    """Counts the kernels done and says when numba starts compiling (its ``numba:compile`` event)."""

    def __init__(self, sets: Sequence[KernelSet], total: int, report: Report):
        self.sets, self.total, self.report = sets, total, report
        self.done = 0
        self.compiled = 0
        self.compiling = False

    def on_start(self, ev) -> None:
        if not self.compiling:
            self.compiling = True
            if self.report is not None:
                about = sum(s.about_s for s in self.sets)
                self.report(f"compiling the routing kernels ({', '.join(s.name for s in self.sets)}): "
                            f"once on this machine (not in the installed cache), about {about:.0f} s of CPU")

    def on_end(self, ev) -> None:
        pass

    def beat(self, elapsed: float) -> None:
        verb = "compiling" if self.compiling else "loading"
        self.report(f"{verb} the routing kernels: {self.done}/{self.total}, {elapsed:.0f} s")


class KernelPreparation:
    """:func:`prepare_kernels` in a background thread; :meth:`wait` returns its stats or raises its error."""

    def __init__(self, sets: Sequence[KernelSet], report: Report = None, *, heartbeat_s: float = HEARTBEAT_S):
        self._result: CompileStats | None = None
        self._error: BaseException | None = None

        def run() -> None:
            try:
                self._result = prepare_kernels(sets, report, heartbeat_s=heartbeat_s)
            except BaseException as exc:  # handed to wait()
                self._error = exc

        self._thread = threading.Thread(target=run, name="routing-kernels", daemon=True)
        self._thread.start()

    def wait(self) -> CompileStats:
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._result

"""Fills the installed kernel cache (``missionplan/_kernel_cache``): every kernel set compiled once,
on the installing machine, so that the first run after an install loads instead of compiling.

    python -m missionplan.routing.prebuild          # into the imported package
    python PACKAGE_ROOT/missionplan/routing/prebuild.py PACKAGE_ROOT   # what setup.py runs at build time

At build time only numba and numpy are there (the build's own environment): the kernel modules
are imported without the packages' ``__init__`` (which need shapely and the rest), under their
real names, so that numba's cache entries are the ones the installed package looks up.  Progress
goes to stderr; the exit status is non-zero when a set failed (the install then goes on without:
those kernels compile on first use, as with no installed cache)."""

from __future__ import annotations

import importlib
import shutil
import sys
import time
import types
from pathlib import Path

# The kernel modules, in an order where each comes after what it imports.
MODULES = ("missionplan.routing._kernels", "missionplan.routing._search_kernels", "missionplan.routing._visibility",
           "missionplan.layout._cells")


def _bare_packages(root: Path) -> None:
    """Makes ``missionplan``, ``missionplan.routing`` and ``missionplan.layout`` importable from
    ``root`` without running their ``__init__``."""
    for name in ("missionplan", "missionplan.routing", "missionplan.layout"):
        pkg = types.ModuleType(name)
        pkg.__path__ = [str(root.joinpath(*name.split(".")))]
        sys.modules[name] = pkg


def prebuild(report=None) -> tuple[float, str | None, Path]:
    """Compiles every kernel set into the installed cache; returns the seconds taken, where numba
    put them, and where they belong."""
    t0 = time.perf_counter()
    jit = importlib.import_module("missionplan.routing.jit")
    shutil.rmtree(jit.INSTALLED_CACHE_DIR, ignore_errors=True)  # filled afresh: no stale entries
    jit.INSTALLED_CACHE_DIR.mkdir()  # before the kernels are declared: numba picks its folder then
    sets = [importlib.import_module(name).KERNELS for name in MODULES]
    stats = jit.prepare_kernels(sets, report)
    return time.perf_counter() - t0, stats.cache_dir, jit.INSTALLED_CACHE_DIR


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv:
        _bare_packages(Path(argv[0]).resolve())
    try:
        took, cache_dir, wanted = prebuild(lambda line: print(line, file=sys.stderr, flush=True))
    except Exception as exc:  # the install goes on: the kernels then compile on first use
        print(f"missionplan: the kernels were not compiled at install time ({type(exc).__name__}: {exc}); "
              "they compile on first use", file=sys.stderr)
        return 1
    if cache_dir is None or Path(cache_dir).resolve() != wanted:
        print(f"missionplan: numba cached the kernels in {cache_dir}, not in {wanted}; they compile on first use",
              file=sys.stderr)
        return 1
    print(f"missionplan: kernels compiled into the installed cache in {took:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Float32 travel costs for large problems, with kernels compiled only when one is routed.

A cost matrix over more than ``FLOAT32_NODES`` nodes stores its costs as float32: 4 bytes a node
pair instead of 8, so that, with the ``straight`` flags and the detours' last corners, a whole
matrix takes less than the n² doubles of a float64 table.  Rounding a cost to float32 moves it
by up to 6e-8 of itself (6e-6 nmi on a 100-nmi leg): the search compares costs that close as
equal, and the lengths a plan reports are measured again in float64 from the coordinates
(:meth:`CostMatrix.exact_cost`, :func:`.solve._assemble`).  The examples stay far below the
threshold (the largest has about 1,250 points), so their plans are the float64 ones, bit for bit.

The kernels declare one float64 signature each (:mod:`.jit`).  :func:`prepare_float32` adds to
every kernel of a set that reads costs a second one, with float32 for its cost arguments (named
``D`` or ``cost``; ``Ds``, the starts' few rows, stays float64), in definition order so a kernel's
callees have theirs first.  A normal run never compiles them; numba caches them beside the others
the first time a problem this large is routed.
"""

from __future__ import annotations

import inspect
import time
from typing import Sequence

import numpy as np
from numba import float32, float64

from ..progress import HEARTBEAT_S, Heartbeat
from .jit import _COMPILE_LOCK, KernelSet, Report

FLOAT32_NODES = 3000  # more nodes than this: float32 costs (the examples have at most about 1,300)
COST_ARGS = ("D", "cost")
_F2, _F2_32 = float64[:, ::1], float32[:, ::1]
_ready: set[str] = set()  # names of the sets whose float32 variants are compiled (or loaded)


def cost_dtype(nodes: int) -> type:
    """The dtype of a cost matrix over ``nodes`` nodes."""
    return np.float32 if nodes > FLOAT32_NODES else np.float64


def _variant(dispatcher, signature):
    """``signature`` with float32 for its cost arguments, or None when the kernel reads no costs."""
    names = list(inspect.signature(dispatcher.py_func).parameters)
    args = list(signature.args)
    hit = False
    for k, (name, arg) in enumerate(zip(names, args)):
        if name in COST_ARGS and arg == _F2:
            args[k] = _F2_32
            hit = True
    return signature.return_type(*args) if hit else None


def prepare_float32(sets: Sequence[KernelSet], report: Report = None, *, heartbeat_s: float = HEARTBEAT_S) -> int:
    """Compiles (or loads from numba's cache) the float32-cost variants of ``sets``' kernels;
    returns how many kernels got one.  The float64 kernels must be ready (prepare_kernels)."""
    todo = [s for s in sets if s.name not in _ready]
    if not todo:
        return 0
    t0 = time.perf_counter()
    done = [0]

    def beat(elapsed: float) -> None:
        if report is not None:
            report(f"routing kernels for float32 costs: {done[0]} ready, {elapsed:.0f} s")

    if report is not None:
        report(f"preparing the routing kernels for float32 costs ({', '.join(s.name for s in todo)}): "
               "compiled once, the first time a problem this large is routed")
    with _COMPILE_LOCK, Heartbeat(beat, heartbeat_s):
        for s in todo:
            for dispatcher, signature in s.kernels:
                if not hasattr(dispatcher, "compile"):  # NUMBA_DISABLE_JIT: plain Python takes any dtype
                    continue
                sig = _variant(dispatcher, signature)
                if sig is None:
                    continue
                dispatcher.disable_compile(False)
                try:
                    dispatcher.compile(sig)
                finally:
                    dispatcher.disable_compile()
                done[0] += 1
            _ready.add(s.name)
    if report is not None:
        report(f"routing kernels for float32 costs ready in {time.perf_counter() - t0:.1f} s")
    return done[0]

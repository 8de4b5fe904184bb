"""The first run after an install: the routing kernels compile once each, only the ones a run
uses, with progress that never leaves stderr silent for long.  Counted events and injected
clocks only: nothing here depends on how fast the machine is."""

from __future__ import annotations

import threading

import numba
import numpy as np
import pytest
import shapely
from numba.core import caching
from numba.misc.quicksort import make_py_quicksort
from numba.np.numpy_support import lt_floats

from missionplan import progress
from missionplan.progress import HEARTBEAT_S, Heartbeat
from missionplan.routing import RouteVehicle, RoutingProblem, solve_routes, solve_tsp_baseline
from missionplan.routing import _kernels as K
from missionplan.routing import _search_kernels as S
from missionplan.routing import _visibility as V
from missionplan.routing.jit import KernelSet, prepare_kernels
from missionplan.routing.solve import kernel_sets
from missionplan.scenario import PlannerParams

BOUND_S = 5.0  # the bound: nothing silent for longer


# Three tiny kernels, the last calling the first two, for KernelSets made inside the tests (each
# with its own numba cache folder, so "cold" really compiles).
def _add_one(x):
    return x + 1


def _twice(x):
    return 2 * x


def _both(a):
    s = 0
    for t in range(a.shape[0]):
        s += _twice_k(_add_one_k(a[t]))
    return s


_add_one_k = _twice_k = None  # bound by _tiny_set: _both calls whatever these name when it compiles


def _tiny_set(cache_dir, monkeypatch) -> KernelSet:
    global _add_one_k, _twice_k
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(cache_dir))  # read when a kernel is declared
    ks = KernelSet("tiny", about_s=1)
    i8 = numba.int64
    _add_one_k = ks.kernel(i8(i8), inner=True)(_add_one)  # only _both calls it: no wrapper for Python
    _twice_k = ks.kernel(i8(i8))(_twice)
    both = ks.kernel(i8(i8[::1]))(_both)
    return ks, both


def test_a_cold_set_says_it_compiles_then_compiles_each_kernel_once_and_a_warm_one_is_silent(tmp_path, monkeypatch):
    ks, both = _tiny_set(tmp_path, monkeypatch)
    lines, after = [], []
    stats = prepare_kernels([ks], lines.append, after_kernel=lambda done, total: after.append((done, total)))
    assert after == [(1, 3), (2, 3), (3, 3)]
    assert stats.kernels == 3 and stats.compiled == 3 and ks.ready
    assert lines[0].startswith("compiling the routing kernels (tiny): once on this machine (not in the installed cache), about 1 s")
    assert lines[-1].startswith("routing kernels compiled in") and str(tmp_path) in lines[-1]
    for dispatcher, signature in ks.kernels:  # the declared signature and no other
        assert dispatcher.signatures == [signature.args]
    assert both(np.arange(4, dtype=np.int64)) == 2 * (1 + 2 + 3 + 4)
    with pytest.raises(TypeError):  # no variant for other types: it says so instead
        both(np.arange(4, dtype=np.int32))
    assert _twice_k(3) == 6
    with pytest.raises(TypeError, match="inner kernel"):  # it has no wrapper to jump to: it says so
        _add_one_k(3)
    assert prepare_kernels([ks], lines.append).kernels == 0  # ready: nothing to do

    warm, _ = _tiny_set(tmp_path, monkeypatch)  # a new process would declare them again
    lines2 = []
    stats2 = prepare_kernels([warm], lines2.append)
    assert stats2.kernels == 3 and stats2.compiled == 0 and lines2 == []


def test_without_a_writable_cache_folder_the_kernels_still_compile_and_the_report_says_how_to_fix_it(
        tmp_path, monkeypatch):
    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])  # numba finds nowhere to cache
    ks, both = _tiny_set(tmp_path, monkeypatch)
    assert not ks.cached
    lines = []
    assert prepare_kernels([ks], lines.append).compiled == 3
    assert "NUMBA_CACHE_DIR" in lines[-1]
    assert both(np.arange(3, dtype=np.int64)) == 12


def test_the_heartbeat_reports_while_one_long_kernel_is_still_compiling(tmp_path, monkeypatch):
    ks, _ = _tiny_set(tmp_path, monkeypatch)
    seen = threading.Event()
    lines = []

    def report(line):
        lines.append(line)
        if line.startswith("compiling the routing kernels: 1/3"):
            seen.set()

    def after_kernel(done, total):  # the first kernel "takes long": until the heartbeat has spoken
        if done == 1:
            assert seen.wait(60), "no progress line while the compile was busy"

    prepare_kernels([ks], report, heartbeat_s=0.01, after_kernel=after_kernel)
    assert any(line.startswith("compiling the routing kernels: 1/3") for line in lines)


def test_heartbeat_beats_while_its_block_runs_and_never_after():
    beats = []
    three = threading.Event()

    def beat(elapsed):
        beats.append(elapsed)
        if len(beats) >= 3:
            three.set()

    with Heartbeat(beat, interval=0.001):
        assert three.wait(60)
    n = len(beats)
    assert all(b2 >= b1 for b1, b2 in zip(beats, beats[1:]))
    threading.Event().wait(0.05)
    assert len(beats) == n


def test_heartbeat_bounds_the_silence_and_keeps_quiet_while_others_speak():
    # An injected clock: a job of 60 s with nothing to say, looked at as the thread does (every
    # interval/2); then 20 s in which other progress is written every second.
    times = []
    progress._wrote(0.0)
    hb = Heartbeat(lambda elapsed: times.append(elapsed), clock=lambda: 0.0)
    hb.start = 0.0
    step = HEARTBEAT_S / 2
    now = 0.0
    while now < 60:
        now += step
        hb.tick(now)
    outputs = [0.0, *times]
    assert max(b - a for a, b in zip(outputs, outputs[1:])) <= 1.5 * HEARTBEAT_S < BOUND_S
    assert len(times) >= 60 / (1.5 * HEARTBEAT_S) - 1
    before = len(times)
    for t in np.arange(now, now + 20, step):
        progress._wrote(float(np.floor(t)))  # someone else speaks every second
        hb.tick(float(t))
    assert len(times) == before


def test_argsort_orders_like_numbas_np_argsort_ties_and_nans_included():
    # numba's np.argsort runs this very algorithm (its pure-Python twin): the GA's elite, ties
    # among equal objectives included, must come out in the same order as before.
    reference = make_py_quicksort(lt=lt_floats, is_argsort=True, is_np_array=True).run_quicksort
    prepare_kernels((K.KERNELS,))
    rng = np.random.default_rng(5)
    for n in [0, 1, 2, 3, 14, 15, 16, 17, 40, 120, 333]:
        for values in (rng.integers(0, 4, n), rng.integers(0, 50, n), np.sort(rng.random(n)), -np.arange(n)):
            a = np.asarray(values, dtype=float)
            if n > 5:
                a[rng.integers(0, n, 2)] = np.nan
            got = K.argsort(a)
            assert got.tolist() == list(reference(a))
            assert sorted(got.tolist()) == list(range(n))


def test_a_run_compiles_only_its_methods_kernels_each_for_its_one_signature():
    assert kernel_sets(PlannerParams(routing="paper"), obstacles=False) == (K.KERNELS,)
    assert kernel_sets(PlannerParams(local_search=False), obstacles=False) == (K.KERNELS,)
    assert kernel_sets(PlannerParams(), obstacles=False) == (K.KERNELS, S.KERNELS)
    assert kernel_sets(PlannerParams()) == (V.KERNELS, K.KERNELS, S.KERNELS)
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 20, (30, 2))
    fast = dict(population=12, generations=20, elite=2)
    vehicles = (RouteVehicle("a", (0.0, 0.0)), RouteVehicle("b", (20.0, 20.0)))
    for routing in ("default", "paper"):
        for closed in (False, True):
            solve_routes(RoutingProblem(pts, vehicles, closed=closed), PlannerParams(routing=routing, **fast), seed=1)
    solve_tsp_baseline(pts, (0.0, 0.0), PlannerParams(routing="paper", **fast), seed=1)
    islands = (shapely.box(5, 5, 8, 8), shapely.Point(14, 12).buffer(2.0))  # the visibility graph's kernels too
    free = pts[~shapely.intersects_xy(shapely.union_all([o.buffer(0.3) for o in islands]), pts[:, 0], pts[:, 1])]
    solve_routes(RoutingProblem(free, vehicles, obstacles=islands), PlannerParams(**fast), seed=1)
    kernels = K.KERNELS.kernels + S.KERNELS.kernels + V.KERNELS.kernels
    assert len(kernels) >= 43
    for dispatcher, signature in kernels:  # after every kind of run, still one compiled variant each
        assert dispatcher.signatures == [signature.args], dispatcher.__name__


def test_a_set_that_calls_another_sets_kernels_prepares_that_set_first(tmp_path, monkeypatch):
    # the calling set alone is asked for; its kernel calls the other set's with a constant argument,
    # which numba would type as a literal and compile a variant for, had the other set not been
    # compiled and closed to other signatures first
    global _add_one_k
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    base = KernelSet("base", about_s=1)
    _add_one_k = base.kernel(numba.int64(numba.int64))(_add_one)
    caller = KernelSet("caller", about_s=1, needs=(base,))

    def _literal_call(a):
        return _add_one_k(12) + a

    literal = caller.kernel(numba.int64(numba.int64))(_literal_call)
    stats = prepare_kernels([caller])
    assert base.ready and caller.ready and stats.kernels == 2
    assert literal(1) == 14  # by hand: (12 + 1) + 1
    for dispatcher, signature in base.kernels + caller.kernels:
        assert dispatcher.signatures == [signature.args], dispatcher.__name__

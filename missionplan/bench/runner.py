"""Runs the bench's cases on an executor and collects their results.

``run_bench`` hands every case to ``executor.submit(run_case, case)``.  Without an
executor it uses a local process pool of ``jobs`` workers (or runs in-process when
``jobs`` is 1).  Any ``concurrent.futures.Executor`` works — a cluster user can
pass Dask's ``distributed.Client(...).get_executor()``, or any object whose
``submit(fn, *args)`` returns a future with ``.result()``.  The executor is the
caller's: run_bench never shuts it down.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

from ..executors import local_process_pool
from .cases import BenchCase, CaseResult, run_case
from .instances import BenchInputError, BenchInstance, bench_instances


@dataclass(frozen=True)
class CaseFailure:
    case: BenchCase
    error: str  # "<ExceptionType>: message"


@dataclass(frozen=True)
class BenchResults:
    instances: tuple[BenchInstance, ...]
    results: tuple[CaseResult, ...]
    failures: tuple[CaseFailure, ...]
    runs: int
    seed: int
    planner_overrides: dict[str, Any]
    seconds: float
    workers: str  # what ran the cases, for the record
    meta: dict = field(default_factory=dict)

    def of(self, group: str, instance: str, mode: str) -> list[CaseResult]:
        """The results of one instance and mode, in run order."""
        out = [r for r in self.results if (r.case.group, r.case.instance, r.case.mode) == (group, instance, mode)]
        return sorted(out, key=lambda r: r.case.run)


def make_cases(instances: Iterable[BenchInstance], runs: int, seed: int,
               planner_overrides: Mapping[str, Any] | None = None) -> list[BenchCase]:
    """Every (instance, mode, run) case; run i of every instance and mode uses seed ``seed + i``."""
    overrides = tuple(sorted((planner_overrides or {}).items()))
    cases = []
    for inst in instances:
        for mode in inst.modes:
            for run in range(runs):
                cases.append(BenchCase(
                    group=inst.group, instance=inst.name, mode=mode, run=run, seed=seed + run,
                    scenario_path=inst.scenario_path, planner_overrides=overrides,
                    # The maps of Figures 3-11 are drawn for the one- and four-vehicle runs only.
                    keep_plan=inst.group in ("single", "four") and mode in ("paper", "default"),
                ))
    return cases


def run_bench(
    instances: str | Iterable[BenchInstance] = "all",
    runs: int = 5,
    executor: cf.Executor | Any | None = None,
    *,
    jobs: int | None = None,
    seed: int = 1,
    planner_overrides: Mapping[str, Any] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    examples_dir: str | None = None,
) -> BenchResults:
    """Plans every case of ``instances`` ``runs`` times and returns the collected results.

    ``instances``: "paper", "extended", "all" or a sequence of :class:`BenchInstance`.
    ``planner_overrides``: PlannerParams fields set on every case (e.g. a small population
    and few generations for a quick look).  A case that fails is recorded, not raised.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise BenchInputError(f"--runs must be an integer >= 1, got {runs!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise BenchInputError(f"--jobs must be an integer >= 1, got {jobs!r}")
    chosen = bench_instances(instances, examples_dir) if isinstance(instances, str) else tuple(instances)
    size = _check_scenarios(chosen, planner_overrides)
    cases = make_cases(chosen, runs, seed, planner_overrides)
    # Biggest first, so that no worker starts a big case last while the others idle.
    cases.sort(key=lambda c: size[(c.group, c.instance)] * MODE_WEIGHT.get(c.mode, 1.0), reverse=True)

    t0 = time.perf_counter()
    done: list[CaseResult] = []
    failed: list[CaseFailure] = []
    total = len(cases)

    def record(case: BenchCase, fetch: Callable[[], CaseResult]) -> None:
        try:
            done.append(fetch())
        except Exception as exc:  # one failed case must not lose the others' results
            failed.append(CaseFailure(case, f"{type(exc).__name__}: {exc}"))
        if progress is not None:
            progress(len(done) + len(failed), total, case.key)

    own_pool = None
    if executor is None and (jobs or os.cpu_count() or 1) > 1 and total > 1:
        own_pool = executor = local_process_pool(total, jobs)
        described = f"ProcessPoolExecutor({own_pool._max_workers})"
    elif executor is None:
        described = "in-process"
    else:
        described = type(executor).__name__

    try:
        if executor is None:
            for case in cases:
                record(case, lambda case=case: run_case(case))
        else:
            futures = {executor.submit(run_case, case): case for case in cases}
            if all(isinstance(f, cf.Future) for f in futures):
                pending = cf.as_completed(futures)
            else:  # futures of another kind: wait for them in submission order
                pending = iter(futures)
            for fut in pending:
                record(futures[fut], fut.result)
    finally:
        if own_pool is not None:
            own_pool.shutdown(wait=True, cancel_futures=True)

    order = {c.key: i for i, c in enumerate(make_cases(chosen, runs, seed, planner_overrides))}
    done.sort(key=lambda r: order[r.case.key])
    failed.sort(key=lambda f: order[f.case.key])
    return BenchResults(
        instances=chosen, results=tuple(done), failures=tuple(failed), runs=runs, seed=seed,
        planner_overrides=dict(planner_overrides or {}), seconds=time.perf_counter() - t0, workers=described,
    )


def _check_scenarios(instances: Iterable[BenchInstance], planner_overrides) -> dict[tuple[str, str], float]:
    """Loads every scenario once here, so that a bad file or override fails before any work starts.

    Returns a rough size of each instance (open water over the squared smallest radius, about
    its number of detection points), to start the biggest cases first."""
    from dataclasses import replace

    from ..scenario import load_scenario

    size = {}
    for inst in instances:
        scenario = load_scenario(inst.scenario_path)
        if planner_overrides:
            try:
                replace(scenario.planner, **dict(planner_overrides))
            except TypeError as exc:
                raise BenchInputError(f"planner override: {exc}") from None
        radius = min(c.detection_radius_nmi for c in scenario.vehicle_classes)
        size[(inst.group, inst.name)] = scenario.water.area / radius**2 * (1 + len(scenario.obstacles))
    return size


# The default router's local search makes its cases the slowest per point.
MODE_WEIGHT = {"baseline": 1.0, "paper": 1.0, "hybrid": 2.0, "default": 2.0}

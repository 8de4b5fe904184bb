"""``missionplan bench``: the paper's experiments (Tables 3-6, the four-vehicle runs) in one call.

    from missionplan.bench import run_bench, write_results
    results = run_bench("paper", runs=5, jobs=2)                  # or executor=<any concurrent.futures.Executor>
    write_results(results, "out/bench")                         # results.json, results.md, figures/

A cluster user hands a Dask or Ray executor to the same function: ``run_bench(..., executor=ex)``
submits :func:`run_case` with a picklable :class:`BenchCase` per (instance, mode, run).
"""

from .cases import BenchCase, CaseResult, VehicleOutcome, run_case
from .instances import BenchInputError, BenchInstance, bench_instances
from .report import render_markdown, summarise, write_results
from .runner import BenchResults, CaseFailure, make_cases, run_bench

__all__ = [
    "BenchCase", "BenchInputError", "BenchInstance", "BenchResults", "CaseFailure", "CaseResult", "VehicleOutcome",
    "bench_instances", "make_cases", "render_markdown", "run_bench", "run_case", "summarise", "write_results",
]

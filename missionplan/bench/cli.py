"""The ``missionplan bench`` subcommand (registered by missionplan.cli)."""

from __future__ import annotations

import argparse
import os

from ..executors import add_scheduler_argument, executor_for
from .instances import SELECTIONS, BenchInputError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "bench",
        help="reproduce the paper's experiments (Tables 3-6, four-vehicle runs) and compare the default",
        description="Plans the paper's instances in the baseline, paper and default modes and writes "
                    "DIR/results.json, DIR/results.md and DIR/figures/ (the folder is replaced atomically).",
    )
    p.add_argument("--instances", choices=SELECTIONS, default="all",
                   help="paper: Tables 3-5 and the four-vehicle runs; extended: Table 6; all: both (default)")
    p.add_argument("--runs", type=int, default=5, help="runs per instance and mode, seeds SEED..SEED+RUNS-1 (default 5)")
    p.add_argument("--jobs", type=int, default=None,
                   help=f"worker processes (default: the number of cores, {os.cpu_count()})")
    p.add_argument("--seed", type=int, default=1, help="seed of the first run (default 1)")
    p.add_argument("--only", default=None, metavar="NAMES",
                   help="comma-separated instance names to run, e.g. circular,C1")
    p.add_argument("--examples", default=None, metavar="DIR",
                   help="a folder laid out like the repository's examples/ (default: the copies shipped with the package)")
    p.add_argument("--population", type=int, default=None, help="override the GA population (quick looks only)")
    p.add_argument("--generations", type=int, default=None, help="override the GA generations (quick looks only)")
    p.add_argument("--no-figures", action="store_true", help="skip the maps and convergence curves")
    add_scheduler_argument(p, "the cases")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    from ..progress import Progress, note
    from .instances import bench_instances
    from .report import check_bench_output, write_results
    from .runner import make_cases, run_bench

    check_bench_output(args.output)  # before the long run, not after it
    if args.seed < 0:
        raise BenchInputError(f"--seed must be >= 0, got {args.seed}")
    overrides = {}
    for name in ("population", "generations"):
        value = getattr(args, name)
        if value is not None:
            if value < 1:
                raise BenchInputError(f"--{name} must be >= 1, got {value}")
            overrides[name] = value
    if "population" in overrides:
        # Table 2's elite sizes (5..15) must stay below a small population.
        overrides["elite"] = min(2, overrides["population"] - 1)
    only = args.only.split(",") if args.only is not None else None
    instances = bench_instances(args.instances, args.examples, only)
    if args.runs < 1:
        raise BenchInputError(f"--runs must be an integer >= 1, got {args.runs}")
    total = len(make_cases(instances, args.runs, args.seed, overrides))
    # Compiled here once (the first run after an install), the kernels load from numba's cache in every worker.
    from ..routing import prepare_routing

    prepare_routing(report=None if args.quiet else note)
    bar = Progress("bench", total, quiet=args.quiet, interval=0.0)
    with executor_for(args.scheduler) as executor:  # None: local processes (--jobs)
        results = run_bench(instances, args.runs, executor, jobs=args.jobs, seed=args.seed,
                            planner_overrides=overrides, progress=lambda done, n, text: bar.update(done, text))
    out = write_results(results, args.output, figures=not args.no_figures)
    for f in results.failures:
        note(f"bench: {f.case.key} failed: {f.error}")
    # The outcome is a result, on stdout: --quiet silences the progress only.
    print(f"bench: {len(results.results)} case(s) in {results.seconds:.0f}s, {len(results.failures)} failed; "
          f"wrote {out}/results.md")
    return 1 if results.failures else 0

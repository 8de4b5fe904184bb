"""The router's independent work: every start (``planner.restarts``) of every sub-problem.

Sub-problems share no points and no vehicles, and the starts of one sub-problem share nothing
but their inputs, so each (start, sub-problem) pair is one :class:`SubTask`, plain arrays and
settings, solved by :func:`missionplan.routing.solve.run_sub_task` wherever an executor runs it (this process, local
processes, a Dask cluster: :mod:`missionplan.executors`).  Each task draws from its own seed,
derived from the plan's seed, its start and its sub-problem (:func:`task_seed`), so the result
does not depend on where or in what order the tasks ran.  Each sub-problem keeps its best start
(:func:`best_per_sub`): the lowest objective, ties to the lowest start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario import PlannerParams


@dataclass(frozen=True, eq=False)
class SubTask:
    """One start of one sub-problem, in the sub-problem's local indices."""

    restart: int
    sub: int
    D: np.ndarray  # (n, n) travel costs among the sub-problem's points, or (n, N): a cost matrix's first rows
    Ds: np.ndarray  # (m, n) from each vehicle's start (its lead included)
    inv_speed: np.ndarray
    dwell: np.ndarray
    endurance: np.ndarray
    closed: bool
    params: PlannerParams
    style: int
    seed: int | tuple[int, int, int]
    budget_s: float | None  # this task's share of planner.time_limit_s
    share: float  # the sub-problem's part of the plan's points


@dataclass(frozen=True, eq=False)
class SubOutcome:
    restart: int
    sub: int
    seq: np.ndarray  # local point indices in visiting order
    splits: np.ndarray
    best: np.ndarray  # per-generation history
    mean: np.ndarray
    worst: np.ndarray
    objective: float  # the longest route's cost (time or distance) of seq/splits


def task_seed(seed: int, restart: int, sub: int) -> int | tuple[int, int, int]:
    """The first start of the first sub-problem draws from the plan's seed itself (one start of one
    sub-problem gives what it gave before starts existed); every other from (seed, start, sub)."""
    return int(seed) if restart == 0 and sub == 0 else (int(seed), int(restart), int(sub))


def best_per_sub(outcomes: list[SubOutcome]) -> dict[int, SubOutcome]:
    """Each sub-problem's best start: the lowest objective, ties broken by the lowest start."""
    best: dict[int, SubOutcome] = {}
    for o in sorted(outcomes, key=lambda o: (o.sub, o.objective, o.restart)):
        best.setdefault(o.sub, o)
    return best

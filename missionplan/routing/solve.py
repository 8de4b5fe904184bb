"""The router: cost matrix, decomposition, GA (with local search in the default method), routes.

``routing="paper"`` runs the paper's dual-chromosome GA as published (roulette selection on
fitness 1/(max C_k + 1e-8), neighbourhood-constrained crossover on the sequence, the child's
split points inherited from its first parent, inversion as the sequence mutation, the
split-point perturbation mutation, elitism), with no local search.  The paper prints the
split mutation's sign so that it moves load towards the heavier vehicle; this implements the
balancing direction (the boundary moves away from the heavier vehicle).  The paper names no
selection scheme; roulette follows from its fitness definition.
``routing="default"`` adds this project's improvements: binary tournaments, a split descent
that re-balances every child's split points, local search (2-opt, or-opt, relocations, swaps
and tail exchanges between vehicles) on the seeds and on the incumbent during the run, and an
iterated local search on the best individual at the end.
"""

from __future__ import annotations

import math
import time
import os
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import UserInputError
from ..scenario import PlannerParams
from . import _kernels as K
from . import _search_kernels as S
from . import _visibility as V
from .costs import BLOCK_PAIRS, CostMatrix, build_cost_matrix
from .decompose import connected_kmeans
from .float32 import prepare_float32
from ..executors import local_process_pool, results_in_order
from .jit import CompileStats, KernelPreparation, KernelSet, Report, prepare_kernels
from .parallel import SubOutcome, SubTask, best_per_sub, task_seed
from .paths import path_through
from .problem import GAHistory, RouteVehicle, RoutingProblem, RoutingResult, VehicleRoute

Progress = Callable[[int, int, str], None] | None

STYLE_PAPER, STYLE_DEFAULT, STYLE_BASELINE = 0, 1, 2
CHUNK_GENERATIONS = 50
SEEDS_POLISHED = 4  # default method: seeds improved by local search before the GA
# Default method: the iterated local search at the end makes two kicks per generation of the
# GA at most (shared among sub-problems by their points), and stops after a third of that many
# kicks without improvement.
FINAL_ILS_PER_GENERATION = 2.0
FINAL_ILS_STALL_SHARE = 1 / 3
ILS_DEVIATION = 0.01  # the walk may wander this far (relative) above the best solution found
ILS_WALKS = 3  # independent walks, from the best distinct individuals of the GA, share the kicks
GA_KICKS = 60  # default method: kicks on the GA's incumbent during the run
LS_MAX_PASSES = 1000
NEIGHBOURS = 12  # granular local search: moves make a point adjacent to one of its 12 nearest
RUIN_SIZE = NEIGHBOURS + 1  # half the kicks take a point and all its 12 nearest out and put them back greedily
# Default method with a time limit to spend (StopRule.use_all_time): the GA may use this share of a
# sub-problem's time and the final search, one walk, gets the rest.  At 1000-2000 points and 16-50
# vehicles the final search gains far more per second than the GA (benchmarks/routing_scale.py).
# A GA whose generations (at the pace measured) all fit into GA_FULL_SHARE of the time runs them
# all: at 50-200 points its generations are quick and find what the walk alone misses.
GA_TIME_SHARE = 0.05
GA_FULL_SHARE = 0.5
# Spending a time limit on a small problem (at most SMALL_POINTS points, or at most FEW_POINTS
# points and FEW_VEHICLES vehicles): the walks' double bridge kicks a random route half the time instead of always the
# worst one (with 2 vehicles the other route's tour was never kicked, and a shorter other route is
# what lets points move off the worst one), and with few vehicles the GA runs all its generations
# only if they fit into GA_FULL_SHARE_FEW of the time: the walks gain more from it
# (benchmarks/routing_scale.py --ours-only, 50-200 points; at 200 points x 16 vehicles neither
# made a clear difference, so larger problems keep the kick and the share above).
SMALL_POINTS = 100
FEW_POINTS = 500
FEW_VEHICLES = 4
GA_FULL_SHARE_FEW = 0.2
SPEND_WALKS = 1
# CHAIN_ROUTES: at most SMALL_POINTS points and more than FEW_VEHICLES vehicles, routes hold a few points
# each, and the timed walk follows each kick's local search with ejection chains out of the worst
# route (S._try_chain): a point moved to a route that gives another away, through up to four routes.
# (benchmarks/routing_scale.py at 10 s, 50 x 16 open with own starts: seed 0 38.33 -> 37.68, PyVRP
# 38.08; seeds 1-7 and every other 50-point cell the same as without; CHAIN_MOVES 4 gave no more.)
# At the regime's edge, 100 points, --ours-only at 10 s, seeds 0-3, chains on / off (load 1.4-2.0):
# 100 x 8 106.08/105.94, 95.61/96.64, 149.51/150.13, 124.01/124.53 (open common, open own, closed
# common, closed own: chains shorter in 3 of 4); 100 x 5 (20 points a route, where a chain's search
# grows with the route's length: a kick 4-6 times slower) 160.92/160.79, 154.00/153.06,
# 191.69/191.77, 186.35/186.10 (longer in 3 of 4, by at most 0.6%): a candidate for leaving long routes out.
# There (chains, and routes not long: see LONG_ROUTES) the timed walk accepts within CHAIN_DEVIATION of
# the best instead of ILS_DEVIATION: at 50 x 16 open with own starts, seed 6, walks reach a longest
# route of 36.706 within a few hundred kicks and seldom leave it within 1% (a walk of 2000 kicks found
# 36.482, PyVRP's, in about 1 of 6); at 5 s of CPU, solver seeds 1-35, within 5% found it in 22 of 34
# runs, within 1% in 13 of 40, within 3% in 10 of 16, within 8% in 4 of 8.  At 10 s (routing_scale.py's
# seed 6, side by side, load 1.1-1.6) 5 of 6 runs against 1 of 6; seeds 0-5 and 7 the same routes, and
# every 50-point cell of --ours-only --seeds 0 1 the same means.
CHAIN_DEVIATION = 0.05
# Spending a time limit, the final walk runs in one kernel (S.walk) a chunk of kicks at a time,
# each chunk about this long at the pace measured, the clock read between chunks.
WALK_CHUNK_S = 0.02
WALK_CHUNK_MAX = 100_000
# Where routes are long (LONG_ROUTES points a vehicle on average or more), the timed walk accepts
# within SPEND_DEVIATION of the best and centres RUIN_FOCUS of its ruins on the longest route: a
# ruin around a random point then seldom touches it (at 1000-2000 points x 16-50 vehicles both
# gave shorter routes at 10 s; at 200 x 16 the walk as before, ILS_DEVIATION and no focus, did better).
LONG_ROUTES = 20
SPEND_DEVIATION = 0.005
RUIN_FOCUS = 0.5
# There (long routes, not a small problem) the walk also goes on to the deadline, back to its best
# after `patience` kicks without a new one, instead of leaving the rest of the time to fresh starts
# (at 2000 x 16 given 135 s, fresh starts after the first minute never beat the walk's best), and
# its threshold holds for the first half of the walk's time, then falls linearly to 0: a descent at
# the end.  It starts at SPEND_DEVIATION, or up to twice that where the walk has time (at the pace
# so far) for more than WIDE_KICKS kicks a point (twice from 2 * WIDE_KICKS on): at 2000 x 16 from
# 1% did better than from 0.5% given 135 s (10-18 kicks a point), not given 10 s (1.4-4); the half
# at a fixed threshold did better given 10 s than a fall over the whole time, and as well given 135 s
# (benchmarks/routing_scale.py --curve and --ours-only, old and new code side by side).
WIDE_KICKS = 5
MAX_KICKS = 10**9
MAX_ROUNDS = 10**6  # fresh starts within one time limit; the bound only keeps the loop finite
STOPPED_TIME_LIMIT, STOPPED_INTERRUPTED = "time limit", "interrupted"


class StopRule:
    """When a search ends before its generations are done: a deadline on a clock (``clock``, a
    function returning seconds; ``time.perf_counter`` unless a test injects one) and a request
    from outside (:meth:`request`, e.g. from a Ctrl-C handler; it only sets a flag, so it is safe
    in a signal handler).  The solver looks at it between chunks of generations and between the
    kicks of the final search, and returns the best routes found so far; ``reached`` then says
    why ("time limit" or "interrupted"), and stays "" when the search ran to its end.

    ``use_all_time``: with a time limit, the default method's final search goes on until the
    limit instead of ending after its share of kicks or a run of kicks without improvement
    (``missionplan route --time-limit``: a budget to spend, not only a cap)."""

    def __init__(self, clock: Callable[[], float] | None = None, *, use_all_time: bool = False) -> None:
        self._clock = clock
        self.use_all_time = use_all_time
        self.deadline: float | None = None
        self.requested = False
        self.reached = ""

    def now(self) -> float:
        return self._clock() if self._clock is not None else time.perf_counter()

    def start(self, time_limit_s: float | None) -> float:
        """Arms the time limit from now; returns now."""
        t0 = self.now()
        if time_limit_s is not None:
            end = t0 + time_limit_s
            self.deadline = end if self.deadline is None else min(self.deadline, end)
        return t0

    def request(self) -> None:
        self.requested = True

    def due(self, limit: float | None, now: float | None = None) -> bool:
        """True when the search must stop now: a request, or ``limit`` (a deadline on this clock,
        None for none) has passed; ``now``: a reading of the clock just taken (else it is read)."""
        if self.requested:
            self.reached = STOPPED_INTERRUPTED
            return True
        if limit is not None and (self.now() if now is None else now) > limit:
            self.reached = self.reached or STOPPED_TIME_LIMIT
            return True
        return False


@dataclass(frozen=True)
class SubProblem:
    """Points (global indices) shared by some vehicles (indices into problem.vehicles)."""

    points: np.ndarray
    vehicles: tuple[int, ...]


@dataclass
class _SubResult:
    seq: np.ndarray  # global point indices
    splits: np.ndarray
    best: np.ndarray
    mean: np.ndarray
    worst: np.ndarray


def kernel_sets(params: PlannerParams, *, obstacles: bool = True) -> tuple[KernelSet, ...]:
    """The compiled kernels a run with ``params`` uses: the visibility graph's when there are
    ``obstacles`` to route around, the GA's always, the local search's only for the default method
    with local search (the paper's method and the baseline never compile them)."""
    sets = (V.KERNELS,) if obstacles else ()
    if params.routing == "default" and params.local_search:
        return sets + (K.KERNELS, S.KERNELS)
    return sets + (K.KERNELS,)


def prepare_routing(params: PlannerParams | None = None, report: Report = None, *,
                    background: bool = False, obstacles: bool = True) -> CompileStats | KernelPreparation:
    """Compiles (once after an install; numba caches them) or loads the kernels a run with
    ``params`` uses (``obstacles``: the run routes around some).  ``report(line)`` receives the
    progress lines.  ``background=True`` returns at once a :class:`KernelPreparation` whose
    ``wait()`` the caller calls before routing, so the compile overlaps other work.  The router
    calls this itself (silently) when nobody did."""
    sets = kernel_sets(params or PlannerParams(), obstacles=obstacles)
    if background:
        return KernelPreparation(sets, report)
    return prepare_kernels(sets, report)


def empty_routes_allowed(params: PlannerParams, style: int = STYLE_DEFAULT) -> bool:
    """Whether the router may leave a vehicle with an empty route (at its start, idle): the default
    method does where that lowers the objective, unless ``planner.use_every_vehicle``; the paper's
    method keeps its m-1 split points strictly increasing (every vehicle visits a point), as published."""
    return style == STYLE_DEFAULT and params.routing == "default" and not params.use_every_vehicle


def decomposition_of(params: PlannerParams) -> str:
    """``planner.decomposition`` with "auto" resolved: the paper's k-means in paper mode, else joint."""
    if params.decomposition == "auto":
        return "kmeans" if params.routing == "paper" else "joint"
    return params.decomposition


def every_vehicle_needs_a_point(params: PlannerParams, style: int = STYLE_DEFAULT) -> bool:
    """Whether a group of vehicles needs at least as many points as vehicles: where no route may be
    empty, and with k-means, which makes one cluster per vehicle."""
    return not empty_routes_allowed(params, style) or decomposition_of(params) == "kmeans"


def _vehicle_arrays(problem: RoutingProblem, vids, objective: str, use_endurance: bool):
    vs = [problem.vehicles[i] for i in vids]
    if objective == "time":
        inv = np.array([1.0 / v.speed_kn for v in vs])
        dwell = np.array([v.dwell_s / 3600.0 for v in vs])
    else:
        inv = np.ones(len(vs))
        dwell = np.zeros(len(vs))
    endur = np.array([v.endurance_nmi if use_endurance else math.inf for v in vs], dtype=float)
    endur[~np.isfinite(endur)] = 1e300
    return inv, dwell, endur


def neighbour_lists(D: np.ndarray, k: int) -> np.ndarray:
    """(n, k) the k nearest other points of each point by travel cost, nearest first.  ``D`` is
    (n, n) or wider (columns from n on are ignored); it goes a block of rows at a time, so the
    copies and the partition's indices stay small beside it."""
    n = D.shape[0]
    k = max(0, min(k, n - 1))
    if k == 0:
        return np.zeros((n, 0), dtype=np.int64)
    out = np.empty((n, k), dtype=np.int64)
    rows = max(1, BLOCK_PAIRS // n)
    for a in range(0, n, rows):
        b = min(n, a + rows)
        d = D[a:b, :n].copy()
        d[np.arange(b - a), np.arange(a, b)] = np.inf
        part = np.argpartition(d, k - 1, axis=1)[:, :k]
        order = np.argsort(np.take_along_axis(d, part, axis=1), axis=1, kind="stable")
        out[a:b] = np.take_along_axis(part, order, axis=1)
    return out


def _polish(seq, spl, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, stop=None, deadline=None,
            active=None) -> float:
    """Local search from every point (or the points flagged in ``active``), in place; returns the
    objective.  With a ``deadline`` (on ``stop``'s clock) it runs one pass at a time and stops
    after the pass that ends past it (a first search from a greedy tour at 2000 points and
    50 vehicles takes tens of seconds); passes are the kernel's own, so the result is the same as
    one call's when the deadline does not cut it.  ``active`` then holds the points still to look at."""
    if active is None:
        active = np.ones(len(seq), dtype=np.bool_)
    if deadline is None or stop is None:
        return float(S.local_search(seq, spl, D, Ds, nbr, inv, dwell, endur, closed, LS_MAX_PASSES, active, empty_ok))
    val = math.inf
    for _ in range(LS_MAX_PASSES):
        before_seq, before_spl = seq.copy(), spl.copy()
        val = float(S.local_search(seq, spl, D, Ds, nbr, inv, dwell, endur, closed, 1, active, empty_ok))
        # a pass that changed nothing is the kernel's last one; an improving pass is always a change
        if np.array_equal(seq, before_seq) and np.array_equal(spl, before_spl):
            active[:] = False
            break
        if stop.due(deadline):
            break
    return val


def _few(n: int, m: int) -> bool:
    """A small problem, where a time limit's walks kick every route (see SMALL_POINTS)."""
    return n <= SMALL_POINTS or (n <= FEW_POINTS and m <= FEW_VEHICLES)


def _chains(n: int, m: int) -> bool:
    """A small problem with many vehicles, where the timed walk follows each kick's local search
    with ejection chains (see CHAIN_ROUTES)."""
    return n <= SMALL_POINTS and m > FEW_VEHICLES


def _kick(seq, spl, strength, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, state):
    """One iterated-local-search step on a copy: a kick (ruin-and-recreate or a double bridge with
    moves), then local search around the changes.  (Spending a time limit, the final walk makes
    its kicks in the compiled walk instead, where a small problem's double bridges may go to a
    random route: see :func:`_walk_until`.)"""
    s2, p2 = seq.copy(), spl.copy()
    active = np.zeros(len(seq), dtype=np.bool_)
    if len(seq) > RUIN_SIZE and K.rand_int(state, 2) == 0:  # half the kicks
        S.ruin_recreate(s2, p2, D, Ds, nbr, inv, dwell, endur, closed, RUIN_SIZE, state, active, empty_ok)
    else:
        S.perturb(s2, p2, D, Ds, nbr, inv, dwell, endur, closed, strength, -1, state, active, empty_ok)
    val = float(S.local_search(s2, p2, D, Ds, nbr, inv, dwell, endur, closed, LS_MAX_PASSES, active, empty_ok))
    return s2, p2, val


def _iterated_local_search(seq, spl, best, G, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, rng, state, stop,
                           deadline, on_kick=None):
    """Record-to-record travel over kicks: the walk accepts a kicked-and-repaired solution
    within ILS_DEVIATION of the best one found; stops after a share of the kicks without a new best.
    Spending a time limit (``stop.use_all_time`` and a deadline) the walk runs in the compiled
    kernel instead (:func:`_walk_until`), until the deadline or that many kicks without a new best.
    ``on_kick(k, kicks)`` is called before kick k (progress; there, before each chunk of kicks)."""
    cur_seq, cur_spl = seq, spl
    stall = 0
    kicks = int(FINAL_ILS_PER_GENERATION * G)
    patience = max(20, int(FINAL_ILS_STALL_SHARE * kicks))
    if stop.use_all_time and deadline is not None:
        # until the deadline or a stall (then the caller starts afresh)
        return _walk_until(seq, spl, best, patience, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, state, stop,
                           deadline, on_kick)
    for k in range(kicks):
        if on_kick is not None:
            on_kick(k, kicks)
        if stall >= patience or stop.due(deadline):
            break
        s2, p2, val = _kick(cur_seq, cur_spl, 1 + int(rng.integers(3)), D, Ds, nbr, inv, dwell, endur, closed,
                            empty_ok, state)
        if val < best - 1e-9:
            seq, spl, best, stall = s2, p2, val, 0
        else:
            stall += 1
        if val <= best * (1 + ILS_DEVIATION) + 1e-9:
            cur_seq, cur_spl = s2, p2
    return seq, spl, best


def _walk_until(seq, spl, best, patience, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, state, stop, deadline,
                on_kick=None):
    """The walk of :func:`_iterated_local_search` until ``deadline`` or ``patience`` kicks without
    a new best, in the compiled walk (:func:`S.walk`): chunks of kicks sized to take about
    WALK_CHUNK_S each at the pace measured, with the clock read between chunks.  On a small
    problem (see SMALL_POINTS) half the double bridges kick a random route, and with many vehicles
    ejection chains follow each kick's local search (see CHAIN_ROUTES) and, routes not long, the walk
    accepts within CHAIN_DEVIATION (see there).  Where routes are long
    (see WIDE_KICKS) it goes on to the deadline, its threshold falling in the second half of the time."""
    spread = _few(D.shape[0], Ds.shape[0])
    chain = _chains(D.shape[0], Ds.shape[0])
    cur_seq, cur_spl = seq.copy(), spl.copy()
    best_seq, best_spl = seq.copy(), spl.copy()
    counters = np.zeros(2, dtype=np.int64)
    long_routes = D.shape[0] >= LONG_ROUTES * Ds.shape[0]
    if long_routes:
        deviation, focus = SPEND_DEVIATION, RUIN_FOCUS
    else:  # see CHAIN_DEVIATION
        deviation, focus = (CHAIN_DEVIATION if chain else ILS_DEVIATION), 0.0
    to_end = long_routes and not spread and deadline is not None  # see WIDE_KICKS
    chunk, done = 4, 0
    last = stop.now()
    t0 = last
    span = max(1e-9, deadline - t0) if to_end else 1.0
    while not stop.due(deadline, last):
        if on_kick is not None:
            on_kick(done, MAX_KICKS)
        if to_end:  # see WIDE_KICKS
            per_point = done / max(last - t0, 1e-9) * span / D.shape[0]
            wide = min(2.0, max(1.0, per_point / WIDE_KICKS))
            deviation = SPEND_DEVIATION * wide * min(1.0, 2.0 * max(0.0, deadline - last) / span)
        best = float(S.walk(cur_seq, cur_spl, best_seq, best_spl, best, D, Ds, nbr, inv, dwell, endur, closed,
                            empty_ok, chunk, patience, RUIN_SIZE, deviation, focus, spread, chain, state, counters))
        done += int(counters[1])
        if counters[0] >= patience:
            if not to_end:
                break
            counters[0] = 0
            cur_seq[:], cur_spl[:] = best_seq, best_spl
        now = stop.now()
        per_kick = max(now - last, 1e-9) / max(1, int(counters[1]))
        left = max(0.0, (deadline - now) if deadline is not None else WALK_CHUNK_S)
        chunk = int(max(1, min(WALK_CHUNK_MAX, 4 * chunk, min(WALK_CHUNK_S, left) / per_kick)))
        last = now
    return best_seq, best_spl, best


def _initial_population(P, n, m, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, style, rng, state, local_search,
                        stop=None, deadline=None, seeds=None):
    """P random individuals (default method: the first ones greedy tours from the starts, their
    splits descended, a few polished).  ``seeds``: a dict kept across the rounds of one time limit,
    which holds the greedy tours as polished so far (and the points their polish has still to look
    at): a later round takes them from there instead of building and polishing the same tours again."""
    pop_seq = np.empty((P, n), dtype=np.int64)
    pop_split = np.empty((P, max(m - 1, 0)), dtype=np.int64)
    even = np.round(np.linspace(0, n, m + 1)[1:-1]).astype(np.int64)
    if not empty_ok:
        even = np.maximum(even, np.arange(1, m))  # strictly increasing, at least one point each
        even = np.minimum(even, n - m + np.arange(1, m))
    for i in range(P):
        pop_seq[i] = rng.permutation(n)
        pop_split[i] = even
    pref = np.empty(n)
    fk = np.empty(m)
    if style == STYLE_DEFAULT:
        cached = seeds.get("tours") if seeds is not None else None
        if cached is None:
            firsts = np.arange(m)
            if stop is not None and stop.use_all_time and deadline is not None:
                # spending a time limit: one greedy tour from each distinct start (vehicles that share
                # a start would give copies, each polished at length)
                firsts = np.sort(np.unique(Ds, axis=0, return_index=True)[1])
            tours = []
            for k in firsts:
                if tours and stop is not None and stop.due(deadline):
                    break  # out of time: the tours made so far will do
                tours.append(K.nearest_neighbour_tour(D, Ds, int(k)))
            count = min(len(tours), P)
            for i, t in enumerate(tours[:count]):
                pop_seq[i] = t
            for i in range(P):
                K.split_descent(pop_seq[i], pop_split[i], D, Ds, inv, dwell, endur, closed, pref, empty_ok)
            polish = min(P, max(SEEDS_POLISHED, count)) if local_search else 0
            todo = [np.ones(n, dtype=np.bool_) for _ in range(polish)]
        else:
            polish = len(cached)
            for i, (t, sp, _left) in enumerate(cached):
                pop_seq[i], pop_split[i] = t, sp
            for i in range(polish, P):
                K.split_descent(pop_seq[i], pop_split[i], D, Ds, inv, dwell, endur, closed, pref, empty_ok)
            todo = [left.copy() for _t, _sp, left in cached]
        for i in range(polish):
            if i >= 1 and stop is not None and stop.due(deadline):
                break  # out of time: the seeds polished so far will do (a later round goes on with them)
            if todo[i].any():
                _polish(pop_seq[i], pop_split[i], D, Ds, nbr, inv, dwell, endur, closed, empty_ok, stop, deadline,
                        todo[i])
        if seeds is not None and polish:
            seeds["tours"] = [(pop_seq[i].copy(), pop_split[i].copy(), todo[i]) for i in range(polish)]
    pop_obj = np.array([K.evaluate(pop_seq[i], pop_split[i], D, Ds, inv, dwell, endur, closed, fk) for i in range(P)])
    return pop_seq, pop_split, pop_obj


def _solve_sub(D, Ds, inv, dwell, endur, closed, params: PlannerParams, style: int, rng, stop: StopRule,
               deadline: float | None, progress_cb=None, share: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """GA on one sub-problem (local indices).  Returns seq, splits and the per-generation history.
    ``share``: this sub-problem's part of the run's points, and so of the final search's kicks.
    ``progress_cb(fraction, phase)``: how far it is, in [0, 1]; with local search the final
    search counts as the second half (it takes about as long as the GA).
    ``deadline`` (on ``stop``'s clock, or None): when this sub-problem must be done.
    With ``stop.use_all_time`` and a deadline, a search that has ended (its generations done, its
    final walks stalled) before the deadline starts afresh from a new population, as often as
    the time allows, and the best of these rounds is returned (the history is the first round's)."""
    state = np.array([rng.integers(1, 2**63 - 1)], dtype=np.uint64)
    nbr = neighbour_lists(D, NEIGHBOURS)
    seeds: dict = {}  # the greedy tours as polished so far, shared by the rounds
    seq, spl, best, hb, hm, hw = _search_round(D, Ds, nbr, inv, dwell, endur, closed, params, style, rng, state, stop,
                                               deadline, progress_cb, share, seeds)
    if stop.use_all_time and deadline is not None and style == STYLE_DEFAULT:
        for r in range(2, MAX_ROUNDS + 1):
            if stop.due(deadline):
                break
            cb = None if progress_cb is None else (lambda f, phase="", _r=r: progress_cb(f, f"round {_r}, {phase}"))
            s2, p2, v2, *_ = _search_round(D, Ds, nbr, inv, dwell, endur, closed, params, style, rng, state, stop,
                                           deadline, cb, share, seeds)
            if v2 < best - 1e-9:
                seq, spl, best = s2, p2, v2
        if len(hb):
            hb[-1] = min(hb[-1], best)
    return seq, spl, hb, hm, hw


def _search_round(D, Ds, nbr, inv, dwell, endur, closed, params: PlannerParams, style: int, rng, state,
                  stop: StopRule, deadline, progress_cb, share, seeds=None):
    """One search from a fresh population: the GA, then (default method) the final walks.
    Returns seq, splits, the best objective and the history."""
    n = D.shape[0]
    m = Ds.shape[0]
    G = params.generations
    P = params.population
    elite = min(params.elite, P - 1)
    local_search = params.local_search and style == STYLE_DEFAULT
    empty_ok = empty_routes_allowed(params, style)
    ga_share = 0.5 if local_search else 1.0
    ga_deadline = deadline
    spend = local_search and deadline is not None and stop.use_all_time
    if spend:
        now = stop.now()
        ga_deadline = now + GA_TIME_SHARE * max(0.0, deadline - now)
        full_share = GA_FULL_SHARE_FEW if m <= FEW_VEHICLES else GA_FULL_SHARE  # it only matters where the GA is quick
        ga_short, ga_full = ga_deadline, now + full_share * max(0.0, deadline - now)
    if progress_cb is not None:
        progress_cb(0.0, "initial population")
    pop_seq, pop_split, pop_obj = _initial_population(P, n, m, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, style,
                                                      rng, state, local_search, stop, ga_deadline, seeds)
    hb, hm, hw = np.empty(G), np.empty(G), np.empty(G)
    # In the default method the incumbent gets an iterated-local-search step every so often.
    ls_every = max(1, G // GA_KICKS)
    done = 0
    per_generation = None  # seconds, measured under a deadline so that a chunk does not overrun it
    now = None if ga_deadline is None else stop.now()  # one reading of the clock a chunk (two after a kick)
    while done < G:
        step = min(CHUNK_GENERATIONS, G - done)
        if local_search:
            step = min(step, ls_every - done % ls_every)
        if ga_deadline is not None:  # chunks only split the same sequence of generations: same results
            left = ga_deadline - now
            step = 1 if per_generation is None else max(1, min(step, int(left / max(per_generation, 1e-9))))
            t_chunk = now
        K.ga_generations(pop_seq, pop_split, pop_obj, D, Ds, inv, dwell, endur, closed, step, elite,
                         params.crossover_probability, params.mutation_probability, style, state, hb, hm, hw, done,
                         empty_ok)
        done += step
        if ga_deadline is not None:
            now = stop.now()
            per_generation = max(0.0, now - t_chunk) / step
            if spend:  # all the generations if they fit into the larger share, else the small one
                ga_deadline = ga_full if now + (G - done) * per_generation <= ga_full else ga_short
        if local_search and done % ls_every == 0:
            b = int(np.argmin(pop_obj))
            seq, spl, val = _kick(pop_seq[b], pop_split[b], 2, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, state)
            w = int(np.argmax(pop_obj))
            if val <= pop_obj[b] + 1e-9:
                pop_seq[w], pop_split[w], pop_obj[w] = seq, spl, val
            # the incumbent itself, polished in place
            pop_obj[b] = _polish(pop_seq[b], pop_split[b], D, Ds, nbr, inv, dwell, endur, closed, empty_ok, stop,
                                 ga_deadline)
            hb[done - 1] = pop_obj.min()
            if ga_deadline is not None:
                now = stop.now()
        if progress_cb is not None:
            progress_cb(ga_share * done / G)
        if stop.due(ga_deadline, now):
            break
    hb, hm, hw = hb[:done], hm[:done], hw[:done]
    b = int(np.argmin(pop_obj))
    seq, spl, best = pop_seq[b].copy(), pop_split[b].copy(), float(pop_obj[b])
    if local_search:
        # independent walks from the best few distinct individuals share the kicks
        order = np.argsort(pop_obj, kind="stable")
        starts, seen = [], set()
        for i in order:
            key = pop_seq[i].tobytes() + pop_split[i].tobytes()
            if key not in seen:
                seen.add(key)
                starts.append(int(i))
            if len(starts) == (SPEND_WALKS if spend else ILS_WALKS):
                break
        best = math.inf
        for w, i in enumerate(starts):
            def on_kick(k, kicks, _w=w):
                progress_cb(ga_share + (1 - ga_share) * (_w + k / max(1, kicks)) / len(starts),
                            f"final search {_w + 1}/{len(starts)}")

            walk_deadline = deadline
            if spend:  # the walks left share the time left
                now = stop.now()
                walk_deadline = now + max(0.0, deadline - now) / (len(starts) - w)
            s0, p0 = pop_seq[i].copy(), pop_split[i].copy()
            v0 = _polish(s0, p0, D, Ds, nbr, inv, dwell, endur, closed, empty_ok, stop, walk_deadline)
            s0, p0, v0 = _iterated_local_search(s0, p0, v0, share * G / len(starts), D, Ds, nbr, inv, dwell,
                                                endur, closed, empty_ok, rng, state, stop, walk_deadline,
                                                on_kick if progress_cb is not None else None)
            if v0 < best - 1e-9:
                seq, spl, best = s0, p0, v0
        if len(hb):
            hb[-1] = min(hb[-1], best)
    return seq, spl, best, hb, hm, hw


def _sub_problems(problem: RoutingProblem, every_vehicle: bool = True) -> list[SubProblem]:
    """Vehicles with the same allowed points share them; the point sets must not overlap.
    ``every_vehicle``: each vehicle needs at least one point (else a group may have fewer points than vehicles)."""
    n = problem.n_points
    groups: dict[object, list[int]] = {}
    for i, v in enumerate(problem.vehicles):
        key = None if v.allowed is None else v.allowed.tobytes()
        groups.setdefault(key, []).append(i)
    if None in groups and len(groups) > 1:
        raise UserInputError("some vehicles may visit every point and others only some: give every vehicle "
                             "its allowed points, or none", key="vehicles")
    owner = np.full(n, -1)
    subs = []
    for gi, (key, vids) in enumerate(groups.items()):
        pts = np.arange(n) if key is None else problem.vehicles[vids[0]].allowed
        clash = pts[owner[pts] >= 0]
        if len(clash):
            raise UserInputError(f"point {int(clash[0])} is allowed to vehicles of two different groups "
                                 f"({problem.vehicles[vids[0]].name} and another); allowed sets must be equal or disjoint",
                                 key="vehicles")
        owner[pts] = gi
        if len(pts) == 0:
            raise UserInputError(f"vehicle {problem.vehicles[vids[0]].name} is allowed no points", key="vehicles")
        if every_vehicle and len(pts) < len(vids):
            names = ", ".join(problem.vehicles[i].name for i in vids)
            raise UserInputError(f"{len(vids)} vehicles ({names}) share only {len(pts)} point(s): every vehicle "
                                 "needs at least one point (the paper's method, k-means clusters or "
                                 "planner.use_every_vehicle); use fewer vehicles", key="vehicles")
        subs.append(SubProblem(np.asarray(pts, dtype=np.int64), tuple(vids)))
    orphan = np.flatnonzero(owner < 0)
    if len(orphan):
        raise UserInputError(f"point {int(orphan[0])} ({len(orphan)} in all) is allowed to no vehicle", key="vehicles")
    return subs


@dataclass(frozen=True, eq=False)
class _Costs:
    """A cost matrix over some of the nodes, read by global node ids (points, then starts)."""

    cm: CostMatrix
    local: np.ndarray  # global node id -> row of cm, -1 where absent

    def rows(self, nodes) -> np.ndarray:
        return self.local[np.asarray(nodes, dtype=np.int64)]

    def cost(self, a, b) -> np.ndarray:
        return self.cm.cost[np.ix_(self.rows(a), self.rows(b))]

    def block(self, pts) -> np.ndarray:
        """The costs among ``pts``, C-contiguous, column j < n for pts[j]: when ``pts`` are the
        matrix's first n nodes in order (as :func:`_cost_matrices` puts a sub-problem's), its first
        n rows themselves, (n, N) and no copy; else an (n, n) copy."""
        r = self.rows(pts)
        if np.array_equal(r, np.arange(len(r))):
            return self.cm.cost[:len(r)]
        return np.ascontiguousarray(self.cm.cost[np.ix_(r, r)])

    def straight(self, a, b) -> np.ndarray:
        return self.cm.straight[np.ix_(self.rows(a), self.rows(b))]

    def xy(self, nodes) -> np.ndarray:
        return self.cm.xy[self.rows(nodes)]

    def pair(self, i: int, j: int) -> float:
        return self.cm.exact_cost(int(self.local[i]), int(self.local[j]))

    def leg(self, i: int, j: int) -> np.ndarray:
        return self.cm.leg(int(self.local[i]), int(self.local[j]))


def _cost_matrices(problem: RoutingProblem, xy: np.ndarray, start_node: np.ndarray,
                   subs: list[SubProblem]) -> list[_Costs]:
    """One cost matrix per vehicle (shared): one per sub-problem and set of own obstacles, over
    the sub-problem's points, in its order, then its vehicles' starts.  No pair of points that no
    vehicle flies between is computed, and a sub-problem's costs are its matrix's first rows."""
    sub_of = {vid: k for k, s in enumerate(subs) for vid in s.vehicles}
    groups: dict[tuple, list[int]] = {}
    for i, v in enumerate(problem.vehicles):
        groups.setdefault((sub_of[i], tuple(id(o) for o in v.obstacles)), []).append(i)
    out: list[_Costs | None] = [None] * len(problem.vehicles)
    for (k, _own), vids in groups.items():
        extra = problem.vehicles[vids[0]].obstacles
        pts = subs[k].points
        nodes = np.concatenate([pts, sorted({int(start_node[i]) for i in vids})]).astype(np.int64)
        n_pts = len(pts)
        cm = build_cost_matrix(xy[nodes], tuple(problem.obstacles) + tuple(extra), area=problem.area,
                               margin_nmi=problem.safety_margin_nmi, mode=problem.cost_mode,
                               alpha=problem.penalty_alpha, n_points=n_pts)
        local = np.full(len(xy), -1, dtype=np.int64)
        local[nodes] = np.arange(len(nodes))
        costs = _Costs(cm, local)
        for i in vids:
            out[i] = costs
    return out  # type: ignore[return-value]


def _decompose(sub: SubProblem, costs: _Costs, start_node: np.ndarray, lead: np.ndarray, rng) -> list[SubProblem]:
    """Connectivity-constrained k-means: one cluster per vehicle, clusters matched to vehicles
    by the travel cost from each vehicle's start to the cluster's nearest point."""
    m = len(sub.vehicles)
    if m == 1:
        return [sub]
    pts = sub.points
    labels = connected_kmeans(costs.xy(pts), m, costs.straight(pts, pts), costs.cost(pts, pts), rng)
    cost = np.empty((m, m))
    for a, vid in enumerate(sub.vehicles):
        for c in range(m):
            cost[a, c] = costs.cost([start_node[vid]], pts[labels == c]).min() + lead[vid]
    rows, cols = linear_sum_assignment(cost)
    return [SubProblem(pts[labels == cols[a]], (sub.vehicles[a],)) for a in rows]


def _unreachable_check(sub: SubProblem, costs: list[_Costs], start_node, problem: RoutingProblem) -> None:
    for vid in sub.vehicles:
        bad = ~np.isfinite(costs[vid].cost([start_node[vid]], sub.points)[0])
        if bad.any():
            raise UserInputError(
                f"point {int(sub.points[bad][0])} cannot be reached from the start of {problem.vehicles[vid].name} "
                "without crossing an obstacle", key="points")


def _assemble(problem: RoutingProblem, cm: _Costs, start_node, vid: int, order: np.ndarray) -> VehicleRoute:
    """A vehicle's route through ``order``; with no points it is idle: it stays at its start
    (a path of the start alone, no lead, no time)."""
    v = problem.vehicles[vid]
    s = int(start_node[vid])
    idle = len(order) == 0
    nodes = [s] + [int(p) for p in order] + ([s] if problem.closed and not idle else [])
    lead = 0.0 if idle else float(v.lead_nmi)
    cost = lead
    for a, b in zip(nodes[:-1], nodes[1:]):
        cost += cm.pair(a, b)
    path, kinds = path_through(nodes, cm.xy(nodes), cm.leg)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
    travel = length + lead
    time_h = travel / v.speed_kn + v.dwell_s * len(order) / 3600.0
    return VehicleRoute(
        name=v.name, order=tuple(int(p) for p in order), path_xy=path, kinds=tuple(kinds), length_nmi=length,
        time_h=time_h, feasible=bool(travel <= v.endurance_nmi * (1 + 1e-12)), endurance_nmi=v.endurance_nmi,
        cost=cost, lead_nmi=lead,
    )


def _combine_histories(hists: list[tuple[np.ndarray, np.ndarray, np.ndarray]], unit: str,
                       final_search: bool = False) -> GAHistory:
    hists = [h for h in hists if len(h[0])]
    if not hists:
        z = np.zeros(0)
        return GAHistory(z, z, z, unit)
    G = max(len(h[0]) for h in hists)

    def pad(a):
        return np.concatenate([a, np.full(G - len(a), a[-1])]) if len(a) < G else a

    out = [np.max(np.vstack([pad(h[i]) for h in hists]), axis=0) for i in range(3)]
    return GAHistory(out[0], out[1], out[2], unit, final_search)


def run_sub_task(task: SubTask, progress_cb: Callable[..., None] | None = None,
                 stop: StopRule | None = None) -> SubOutcome:
    """Solves one task; a fresh worker process loads the compiled kernels first.  ``stop``: the
    caller's, when the task runs in its process (a worker has its own, with the budget only)."""
    prepare_routing(task.params, obstacles=False)  # the travel costs come computed
    if task.D.dtype == np.float32:
        prepare_float32(kernel_sets(task.params, obstacles=False))
    rng = np.random.default_rng(task.seed)
    stop = stop if stop is not None else StopRule()
    deadline = None if task.budget_s is None else stop.now() + task.budget_s
    seq, spl, hb, hm, hw = _solve_sub(task.D, task.Ds, task.inv_speed, task.dwell, task.endurance, task.closed,
                                      task.params, task.style, rng, stop, deadline, progress_cb, share=task.share)
    fk = np.empty(task.Ds.shape[0])
    objective = float(K.evaluate(seq, spl, task.D, task.Ds, task.inv_speed, task.dwell, task.endurance,
                                 task.closed, fk))
    return SubOutcome(task.restart, task.sub, seq, spl, hb, hm, hw, objective)


def _run_tasks(tasks: list[SubTask], subs: list[SubProblem], total: int, executor, deadline,
               progress: Progress, stop: StopRule) -> list[SubOutcome]:
    """Runs every task: here, one after another, for one start (or one task) without an executor,
    with the progress of each generation and the time left shared out as it goes; else on
    ``executor`` or, without one, on local processes, with progress as each task ends."""
    def text(i, phase=""):
        s = subs[tasks[i].sub]
        return f"routing {len(s.points)} points, {len(s.vehicles)} vehicle(s)" + (f", {phase}" if phase else "")

    if executor is None and (len(tasks) == 1 or tasks[0].params.restarts == 1 or (os.cpu_count() or 1) == 1):
        outcomes, done_pts, limit = [], 0, tasks[0].params.time_limit_s
        for i, task in enumerate(tasks):
            n = task.D.shape[0]

            def cb(fraction, phase="", _base=done_pts, _n=n, _i=i):
                if progress is not None:
                    progress(_base + int(_n * fraction), total * task.params.restarts, text(_i, phase))

            if limit is not None:  # each start has the limit; its sub-problems share it by points as they go
                if task.sub == 0:
                    start_deadline = deadline if task.restart == 0 else stop.now() + limit
                    start_done = 0
                remaining = max(0.0, start_deadline - stop.now())
                task = replace(task, budget_s=remaining * n / max(1, total - start_done))
                start_done += n
            outcomes.append(run_sub_task(task, cb, stop))
            done_pts += n
        return outcomes
    weight = [t.D.shape[0] for t in tasks]
    all_pts = sum(weight)
    done = [0]

    def on_done(i, _outcome):
        done[0] += weight[i]
        if progress is not None:
            progress(done[0], all_pts, text(i, f"start {tasks[i].restart + 1}/{tasks[i].params.restarts} done"))

    if progress is not None:
        progress(0, all_pts, f"routing: {len(tasks)} starts of {len(subs)} sub-problem(s) on "
                             f"{'local processes' if executor is None else type(executor).__name__}")
    if executor is not None:
        return results_in_order(executor, run_sub_task, tasks, on_done)
    with local_process_pool(len(tasks)) as pool:
        return results_in_order(pool, run_sub_task, tasks, on_done)


def solve_routes(problem: RoutingProblem, params: PlannerParams | None = None, *, seed: int = 0,
                 progress: Progress = None, executor=None, stop: StopRule | None = None) -> RoutingResult:
    """Plans one route per vehicle that together visit every point once, minimising the longest
    route (mission time or path length, per ``problem.objective``).

    ``params.restarts`` independent starts of every sub-problem run on ``executor`` (any
    ``concurrent.futures``-like executor, Dask's ``Client.get_executor()`` too) or, without one,
    on local processes (one start: in this process); each sub-problem keeps its best start.  The
    same seed gives the same routes wherever the starts ran.

    Anytime: ``params.time_limit_s`` (from the call, on ``stop``'s clock) and ``stop.request()``
    end the search early with the best routes found so far; ``result.stopped`` says which did.
    ``stop`` reaches the starts that run in this process (one start, or no executor on one core);
    starts on other processes have the time limit only."""
    params = params or PlannerParams()
    prepare_routing(params, obstacles=problem.area is not None or bool(problem.obstacles)
                    or any(v.obstacles for v in problem.vehicles))
    stop = stop if stop is not None else StopRule()
    t0 = stop.start(params.time_limit_s)
    deadline = stop.deadline
    rng = np.random.default_rng(seed)
    style = STYLE_PAPER if params.routing == "paper" else STYLE_DEFAULT
    n = problem.n_points
    starts = []
    start_node = np.empty(len(problem.vehicles), dtype=np.int64)
    for i, v in enumerate(problem.vehicles):
        if v.start not in starts:
            starts.append(v.start)
        start_node[i] = n + starts.index(v.start)
    xy = np.vstack([problem.points, np.array(starts, dtype=float)])
    if progress is not None:
        progress(0, n, "travel costs around the obstacles")
    decomposition = decomposition_of(params)
    subs = _sub_problems(problem, every_vehicle_needs_a_point(params, style))
    costs = _cost_matrices(problem, xy, start_node, subs)
    if any(c.cm.cost.dtype == np.float32 for c in costs):
        prepare_float32(kernel_sets(params, obstacles=False),
                        None if progress is None else (lambda line: progress(0, n, line)))
    for s in subs:
        _unreachable_check(s, costs, start_node, problem)
    if decomposition == "kmeans":
        lead = np.array([v.lead_nmi for v in problem.vehicles])
        subs = [c for s in subs for c in _decompose(s, costs[s.vehicles[0]], start_node, lead, rng)]
    total = sum(len(s.points) for s in subs)
    arrays = []  # one copy of each sub-problem's arrays, shared by its starts
    for s in subs:
        pts = s.points
        cm = costs[s.vehicles[0]]
        D = cm.block(pts)  # no copy for a sub-problem of its own matrix (not one of k-means' clusters)
        # a vehicle's lead is a constant on its first leg, whichever point that leg goes to
        lead = np.array([problem.vehicles[v].lead_nmi for v in s.vehicles])
        Ds = np.ascontiguousarray(cm.cost(start_node[list(s.vehicles)], pts) + lead[:, None])
        arrays.append((D, Ds, *_vehicle_arrays(problem, s.vehicles, problem.objective, style == STYLE_DEFAULT)))
    tasks = [SubTask(r, i, *arrays[i], bool(problem.closed), params, style, task_seed(seed, r, i),
                     None if params.time_limit_s is None else params.time_limit_s * len(s.points) / total,
                     len(s.points) / total)
             for r in range(params.restarts) for i, s in enumerate(subs)]
    outcomes = _run_tasks(tasks, subs, total, executor, deadline, progress, stop)
    orders: dict[int, np.ndarray] = {}
    hists = []
    for i, o in sorted(best_per_sub(outcomes).items()):
        s = subs[i]
        hists.append((o.best, o.mean, o.worst))
        bounds = [0, *[int(x) for x in o.splits], len(s.points)]
        for k, vid in enumerate(s.vehicles):
            orders[vid] = s.points[o.seq[bounds[k]:bounds[k + 1]]]
    routes = tuple(_assemble(problem, costs[i], start_node, i, orders[i]) for i in range(len(problem.vehicles)))
    notes = tuple(f"{r.name}: route of {r.length_nmi + r.lead_nmi:.1f} nmi exceeds its endurance of {r.endurance_nmi:g} nmi"
                  for r in routes if not r.feasible)
    if progress is not None:
        progress(total, total, "routing done")
    unit = "h" if problem.objective == "time" else "nmi"
    final_search = bool(params.local_search and style == STYLE_DEFAULT)
    return RoutingResult(routes, _combine_histories(hists, unit, final_search), stop.now() - t0,
                         problem.objective, notes, stop.reached)


def solve_tsp_baseline(points, start, params: PlannerParams | None = None, seed: int = 0) -> RoutingResult:
    """The paper's baseline (Wang et al. [40]): a standard GA for one vehicle's open TSP from
    ``start`` over Euclidean distances: binary tournaments, order crossover (OX1), swap or
    inversion mutation, elitism; no local search."""
    params = params or PlannerParams()
    prepare_kernels((K.KERNELS,))
    pts = np.asarray(points, dtype=float)
    problem = RoutingProblem(pts, (RouteVehicle("baseline", tuple(start)),), (), objective="distance")
    stop = StopRule()
    t0 = stop.start(params.time_limit_s)
    rng = np.random.default_rng(seed)
    xy = np.vstack([pts, np.asarray(start, dtype=float).reshape(1, 2)])
    cm = build_cost_matrix(xy, (), n_points=len(pts))
    if cm.cost.dtype == np.float32:
        prepare_float32((K.KERNELS,))
    n = len(pts)
    D = np.ascontiguousarray(cm.cost[:n, :n])
    Ds = np.ascontiguousarray(cm.cost[n:, :n])
    inv, dwell, endur = np.ones(1), np.zeros(1), np.full(1, 1e300)
    seq, _spl, hb, hm, hw = _solve_sub(D, Ds, inv, dwell, endur, False, params, STYLE_BASELINE, rng, stop,
                                       stop.deadline)
    route = _assemble(problem, _Costs(cm, np.arange(n + 1)), np.array([n]), 0, seq.astype(np.int64))
    return RoutingResult((route,), GAHistory(hb, hm, hw, "nmi"), stop.now() - t0, "distance", (), stop.reached)

"""The router on its own: a CSV of points in, routes as JSON out (``missionplan route``).

The CSV has the header ``x,y`` and one point a row; distances are plain Euclidean.  The JSON
holds ``routes`` (per vehicle, 0-based row numbers in visiting order), ``lengths`` and
``longest`` (in the CSV's units), with the settings used (``start``, or ``starts`` when each
vehicle has its own) and ``stopped``: "time limit" or "interrupted" (Ctrl-C) when the search
ended there with the best routes found so far, null when it ran to its end.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import signal
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..atomic import check_output_file, write_text_atomic
from ..errors import UserInputError, read_user_text
from ..executors import add_scheduler_argument
from ..limits import MAX_DETECTION_POINTS, MAX_ROUTING_BYTES
from ..preflight import routing_bytes
from ..scenario import PlannerParams
from .problem import RouteVehicle, RoutingProblem, RoutingResult
from .solve import (STOPPED_INTERRUPTED, STOPPED_TIME_LIMIT, Progress, StopRule, every_vehicle_needs_a_point,
                    prepare_routing, solve_routes)


MAX_CSV_BYTES = 64 * MAX_DETECTION_POINTS + 1024
# Coordinates beyond this make squared distances overflow float64 (about 1e308) in the cost matrix.
MAX_COORDINATE = 1e150


def read_points_csv(path: str | Path) -> np.ndarray:
    """Reads an ``x,y`` CSV.  Raises UserInputError naming the file and line of any mistake."""
    path = Path(path)
    text = read_user_text(path, UserInputError, "CSV file", max_bytes=MAX_CSV_BYTES,
                          why=f"{MAX_DETECTION_POINTS:,} points, the most the router takes, at 64 bytes a row")
    rows = list(csv.reader(text.splitlines()))
    if not rows or not any(c.strip() for c in rows[0]):
        raise UserInputError("empty file: expected the header 'x,y' and one point a row", file=path, key="line 1")
    header = [c.strip().lower() for c in rows[0]]
    if header != ["x", "y"]:
        raise UserInputError(f"the first line must be the header 'x,y', got {','.join(rows[0])!r}", file=path,
                             key="line 1")
    pts = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue  # blank lines are allowed
        if len(row) != 2:
            raise UserInputError(f"expected 2 values (x,y), got {len(row)}", file=path, key=f"line {lineno}")
        vals = []
        for name, cell in zip(("x", "y"), row):
            try:
                v = float(cell)
            except ValueError:
                raise UserInputError(f"{name} {cell.strip()!r} is not a number", file=path, key=f"line {lineno}") from None
            if not math.isfinite(v):
                raise UserInputError(f"{name} is {cell.strip()!r}, not a finite number", file=path, key=f"line {lineno}")
            if abs(v) > MAX_COORDINATE:
                raise UserInputError(f"{name} {v:g} is too large: squared distances would overflow (at most "
                                     f"{MAX_COORDINATE:g})", file=path, key=f"line {lineno}")
            vals.append(v)
        pts.append(vals)
        if len(pts) > MAX_DETECTION_POINTS:
            raise UserInputError(f"more than {MAX_DETECTION_POINTS:,} points; the router takes at most "
                                 f"{MAX_DETECTION_POINTS:,} (missionplan.limits)", file=path, key=f"line {lineno}")
    if not pts:
        raise UserInputError("no points: the file holds only the header", file=path, key="line 2")
    return np.array(pts, dtype=float)


def route_points(points, vehicles: int, *, start=(0.0, 0.0), starts=None, closed: bool = False, seed: int = 0,
                 params: PlannerParams | None = None, progress: Progress = None, executor=None,
                 stop: StopRule | None = None) -> RoutingResult:
    """Min-max routes for ``vehicles`` identical vehicles over Euclidean distances, from one
    common ``start`` or, with ``starts`` (one (x, y) per vehicle), each from its own; closed
    routes return to their vehicle's start.  ``executor`` runs the starts (``params.restarts``),
    as in :func:`solve_routes`.  ``stop`` ends the search early (a deadline on an injected clock,
    or a request such as Ctrl-C) with the best routes found so far; without it
    ``params.time_limit_s`` is the only limit."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if isinstance(vehicles, bool) or not isinstance(vehicles, (int, np.integer)) or vehicles < 1:
        raise UserInputError(f"the number of vehicles must be an integer >= 1, got {vehicles!r}", key="vehicles")
    if starts is None:
        starts = [tuple(start)] * int(vehicles)
    starts = [tuple(float(c) for c in s) for s in starts]
    if len(starts) != vehicles:
        raise UserInputError(f"{len(starts)} start(s) for {vehicles} vehicles: give one start for all of them or "
                             "one per vehicle", key="--start")
    params = params or replace(PlannerParams(), decomposition="joint")
    if vehicles > len(pts) and every_vehicle_needs_a_point(params):
        raise UserInputError(f"{vehicles} vehicles but only {len(pts)} point(s): every vehicle needs a point "
                             "(the paper's method, k-means clusters or use_every_vehicle)", key="vehicles")
    need = routing_bytes(len(pts) + 1, 0, 0, params.population, len(pts))
    if need > MAX_ROUTING_BYTES:
        raise UserInputError(f"routing {len(pts):,} points with a population of {params.population:,} needs about "
                             f"{need / 2**30:.1f} GiB; at most {MAX_ROUTING_BYTES / 2**30:.0f} GiB", key="points")
    fleet = tuple(RouteVehicle(f"v{i + 1}", starts[i]) for i in range(int(vehicles)))
    problem = RoutingProblem(pts, fleet, (), closed=closed, objective="distance")
    return solve_routes(problem, params, seed=seed, progress=progress, executor=executor, stop=stop)


def result_json(result: RoutingResult, *, start, closed: bool, seed: int, starts=None) -> str:
    """``start``: the common start; ``starts`` (one per vehicle) replaces it when the vehicles
    start apart.  ``stopped`` says why the search ended early ("time limit", "interrupted"), or is
    null when it ran to its end."""
    doc = {
        "routes": [list(r.order) for r in result.routes],  # an idle vehicle's is [] (it stays at its start)
        "lengths": [round(r.length_nmi, 9) for r in result.routes],
        "idle": [i for i, r in enumerate(result.routes) if r.idle],
        "longest": round(result.longest_nmi, 9),
        "total": round(result.total_nmi, 9),
        **({"starts": [list(s) for s in starts]} if starts is not None else {"start": list(start)}),
        "closed": closed,
        "seed": seed,
        "seconds": round(result.seconds, 3),
        "stopped": result.stopped or None,
    }
    # one line per route keeps the file readable at hundreds of points
    lines = [f'  "{k}": {json.dumps(v)}' for k, v in doc.items() if k != "routes"]
    routes = ",\n".join("    " + json.dumps(r) for r in doc["routes"])
    return "{\n  \"routes\": [\n" + routes + "\n  ],\n" + ",\n".join(lines) + "\n}\n"


def read_starts(args, vehicles: int) -> tuple[tuple[float, float], list | None]:
    """(common start, per-vehicle starts or None) from ``--start`` (once, or once per vehicle)
    or ``--starts FILE`` (a CSV x,y with one row per vehicle)."""
    given = args.start or []
    if args.starts and given:
        raise UserInputError("give --start or --starts, not both", key="--starts")
    if args.starts:
        rows = read_points_csv(args.starts)
        if len(rows) != vehicles:
            raise UserInputError(f"{len(rows)} start(s) for {vehicles} vehicle(s): one row per vehicle",
                                 file=args.starts, key="rows")
        starts = [(float(x), float(y)) for x, y in rows]
        return starts[0], starts
    if len(given) <= 1:
        return (parse_start(given[0]) if given else (0.0, 0.0)), None
    if len(given) != vehicles:
        raise UserInputError(f"--start given {len(given)} times for {vehicles} vehicles: once for a common start, "
                             "or once per vehicle", key="--start")
    starts = [parse_start(t) for t in given]
    return starts[0], starts


def parse_start(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise UserInputError(f"--start must be X,Y (two numbers), got {text!r}", key="--start") from None
    if not (math.isfinite(x) and math.isfinite(y)) or max(abs(x), abs(y)) > MAX_COORDINATE:
        raise UserInputError(f"--start must be finite and within {MAX_COORDINATE:g}, got {text!r}", key="--start")
    return (x, y)


def cmd_route(args) -> int:
    from ..executors import executor_for
    from ..progress import Progress as Bar
    from ..progress import note

    check_output_file(args.output)  # before the routing, not after it
    pts = read_points_csv(args.points)
    start, starts = read_starts(args, args.vehicles)
    kw = {"decomposition": args.decomposition, "use_every_vehicle": args.use_every_vehicle}
    if args.generations is not None:
        kw["generations"] = args.generations
    if args.population is not None:
        kw["population"] = args.population
        kw["elite"] = min(PlannerParams().elite, args.population - 1)
    if args.time_limit is not None:
        kw["time_limit_s"] = args.time_limit
    if args.restarts is not None:
        kw["restarts"] = args.restarts
    try:
        params = replace(PlannerParams(), **kw)
    except UserInputError as exc:
        raise UserInputError(exc.problem, key=(exc.key or "").replace("planner.", "--")) from None
    prepare_routing(params, report=None if args.quiet else note)  # the first run after an install compiles
    bar = Bar("route", 1, quiet=args.quiet)

    def progress(done, total, note=""):
        if args.time_limit is not None:  # the search spends the limit: show the time spent
            total, done = 1000, min(1000, int(1000 * (time.perf_counter() - bar.start) / args.time_limit))
        bar.total = max(1, total)
        bar.update(done, note)

    # A time limit is a budget to spend; Ctrl-C ends the search early with the best routes so far
    # (a second Ctrl-C aborts at once, writing nothing).
    stop = StopRule(use_all_time=args.time_limit is not None)
    with executor_for(args.scheduler) as executor, _ctrl_c_requests(stop):
        result = route_points(pts, args.vehicles, start=start, starts=starts, closed=args.closed, seed=args.seed,
                              params=params, progress=progress, executor=executor, stop=stop)
    write_text_atomic(args.output, result_json(result, start=start, closed=args.closed, seed=args.seed,
                                               starts=starts))
    why = ""
    if result.stopped == STOPPED_TIME_LIMIT:
        why = f"; stopped at the time limit ({args.time_limit:g} s): the best routes found"
    elif result.stopped == STOPPED_INTERRUPTED:
        why = "; interrupted (Ctrl-C): the best routes found so far"
    idle = sum(1 for r in result.routes if r.idle)
    idle_text = f" ({idle} idle: no points assigned, they stay at their start)" if idle else ""
    print(f"{len(pts)} points, {args.vehicles} vehicle(s){idle_text}: longest {result.longest_nmi:.3f}, "
          f"total {result.total_nmi:.3f} in {result.seconds:.1f}s{why} -> {args.output}")  # a result: not for --quiet
    return 0


@contextlib.contextmanager
def _ctrl_c_requests(stop: StopRule):
    """While inside, the first SIGINT asks ``stop`` to end the search; the handler then restores
    the previous one, so a second SIGINT interrupts as usual.  Outside the main thread (where
    Python takes no signal handlers) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_sigint(signum, frame):
        signal.signal(signal.SIGINT, previous)
        stop.request()
        print("missionplan route: interrupted: finishing with the best routes found so far (Ctrl-C again to abort)",
              file=sys.stderr, flush=True)

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def add_route_parser(sub) -> None:
    p = sub.add_parser("route", help="min-max routes for M vehicles through the points of a CSV (x,y)")
    p.add_argument("points", help="CSV file with the header x,y and one point a row")
    p.add_argument("--vehicles", "-m", type=int, required=True, help="number of vehicles")
    p.add_argument("--closed", action="store_true", help="routes return to the start")
    p.add_argument("--start", action="append", metavar="X,Y",
                   help="common start X,Y (default 0,0); given once per vehicle, each vehicle's own start")
    p.add_argument("--starts", metavar="CSV", help="one start per vehicle: a CSV with the header x,y and one row a vehicle")
    p.add_argument("--seed", type=int, default=0, help="random seed of the GA (default 0); one seed, one result")
    p.add_argument("--generations", type=int, help="GA generations (default 3000)")
    p.add_argument("--population", type=int, help="GA population (default 120)")
    p.add_argument("--decomposition", choices=("joint", "kmeans"), default="joint",
                   help="joint: the GA shares the points out (default); kmeans: one cluster per vehicle")
    p.add_argument("--time-limit", type=float, metavar="S",
                   help="search for S seconds and write the best routes found (results then depend on speed); "
                        "Ctrl-C also ends the search early with the best routes so far")
    p.add_argument("--restarts", type=int, help="independent starts (seeds from --seed), the best kept (default 1)")
    add_scheduler_argument(p, "the starts")
    p.add_argument("--use-every-vehicle", action="store_true",
                   help="give every vehicle at least one point (else a vehicle may stay at its start, idle, "
                        "where that shortens the longest route)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress on stderr")
    p.add_argument("-o", "--output", required=True, help="output JSON file")
    p.set_defaults(func=cmd_route)

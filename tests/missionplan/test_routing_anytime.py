"""The router as an anytime search: a time limit on an injected clock, a stop request (what
Ctrl-C sends), and ``missionplan route`` ending on SIGINT or at its limit with the best routes
so far; closed routes and one start per vehicle from the command line."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from missionplan.cli import main
from missionplan.routing import RouteVehicle, RoutingProblem, StopRule, solve_routes
from missionplan.scenario import PlannerParams

ROOT = Path(__file__).resolve().parents[2]
SMALL = replace(PlannerParams(), population=30, generations=60, elite=3, decomposition="joint")


class CountedClock:
    """A clock that advances ``step`` seconds each time it is read; ``at_look`` (look number,
    action) runs an action when the clock is read that many times (a Ctrl-C mid-search)."""

    def __init__(self, step: float, at_look=None):
        self.now, self.step, self.looks, self.at_look = 0.0, step, 0, at_look

    def __call__(self) -> float:
        self.looks += 1
        self.now += self.step
        if self.at_look is not None and self.looks == self.at_look[0]:
            self.at_look[1]()
        return self.now


def lengths_from(pts, starts, routes, closed):
    out = []
    for s, r in zip(starts, routes):
        path = np.vstack([s, pts[list(r)]] + ([np.asarray(s)[None, :]] if closed else []))
        out.append(float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()))
    return out


def assert_complete(pts, starts, res, closed):
    """Every point once, one route per vehicle, lengths recomputed from the coordinates."""
    routes = [list(r.order) for r in res.routes]
    assert sorted(p for r in routes for p in r) == list(range(len(pts)))
    assert len(routes) == len(starts) and all(routes)
    assert [r.length_nmi for r in res.routes] == pytest.approx(lengths_from(pts, starts, routes, closed), rel=1e-12)


def problem(n=120, m=3, seed=4, closed=False):
    pts = np.random.default_rng(seed).uniform(0, 50, (n, 2))
    starts = [(0.0, 0.0), (50.0, 0.0), (25.0, 50.0)][:m]
    return pts, starts, RoutingProblem(pts, tuple(RouteVehicle(f"v{i}", s) for i, s in enumerate(starts)),
                                       closed=closed, objective="distance")


def test_a_time_limit_to_spend_runs_to_the_limit_on_the_injected_clock():
    """With use_all_time the final search goes on until the limit, far past the GA's generations;
    the clock is the test's (each look is 10 ms), so this does not depend on the machine's load."""
    pts, starts, prob = problem(closed=True)
    clock = CountedClock(1e-2)
    stop = StopRule(clock, use_all_time=True)
    res = solve_routes(prob, replace(SMALL, time_limit_s=2.0), seed=1, stop=stop)
    assert res.stopped == "time limit"
    assert clock.now >= 2.0 and res.seconds >= 2.0  # it spent the budget ...
    assert clock.looks <= 2.0 / 1e-2 + 20  # ... and stopped within a few looks of the limit
    assert_complete(pts, starts, res, closed=True)
    # without use_all_time the limit is only a cap: the same search ends by itself, long before it
    clock2 = CountedClock(1e-2)
    res2 = solve_routes(prob, replace(SMALL, time_limit_s=1000.0), seed=1, stop=StopRule(clock2))
    assert res2.stopped == "" and clock2.now < 1000.0


def test_a_stop_request_ends_the_search_with_complete_routes_at_once():
    """A request (what the Ctrl-C handler sends) at the clock's 40th look: the search returns
    the best routes so far within a few more looks, although its generations would take far longer."""
    pts, starts, prob = problem()
    holder = {}
    clock = CountedClock(1e-3, at_look=(40, lambda: holder["stop"].request()))
    holder["stop"] = stop = StopRule(clock)
    res = solve_routes(prob, replace(SMALL, generations=10**6, time_limit_s=10**6), seed=2, stop=stop)
    assert res.stopped == "interrupted"
    assert clock.looks <= 40 + 10
    assert res.history.generations < 10**6
    assert_complete(pts, starts, res, closed=False)


def test_the_paper_method_under_a_stop_rule_gives_the_same_routes_as_without_one():
    """The paper's GA has no final search: a stop rule that never fires leaves it unchanged."""
    pts, starts, prob = problem(n=60)
    params = replace(SMALL, routing="paper", decomposition="kmeans")
    a = solve_routes(prob, params, seed=3)
    b = solve_routes(prob, replace(params, time_limit_s=10**6), seed=3, stop=StopRule(CountedClock(1e-6)))
    assert [r.order for r in a.routes] == [r.order for r in b.routes]
    assert a.history.best.tolist() == b.history.best.tolist()


def write_csv(path, pts):
    path.write_text("x,y\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in pts))
    return path


def test_route_command_one_start_per_vehicle_and_closed(tmp_path, capsys):
    pts = np.random.default_rng(5).uniform(0, 40, (40, 2))
    src = write_csv(tmp_path / "pts.csv", pts)
    starts = [(0.0, 0.0), (40.0, 40.0), (0.0, 40.0)]
    out = tmp_path / "out.json"
    rc = main(["route", str(src), "-m", "3", *sum((["--start", f"{x:g},{y:g}"] for x, y in starts), []),
               "--closed", "--generations", "60", "--population", "30", "-q", "-o", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["starts"] == [list(s) for s in starts] and doc["closed"] is True and doc["stopped"] is None
    assert sorted(p for r in doc["routes"] for p in r) == list(range(40))
    assert doc["lengths"] == pytest.approx(lengths_from(pts, starts, doc["routes"], True), abs=1e-6)
    # the same starts from a CSV give the same routes (one seed, one result)
    sfile = write_csv(tmp_path / "starts.csv", starts)
    out2 = tmp_path / "out2.json"
    assert main(["route", str(src), "-m", "3", "--starts", str(sfile), "--closed", "--generations", "60",
                 "--population", "30", "-q", "-o", str(out2)]) == 0
    assert json.loads(out2.read_text())["routes"] == doc["routes"]
    capsys.readouterr()


@pytest.mark.parametrize("args, key", [
    (["--start", "1,1", "--start", "2,2"], "--start"),  # 2 starts for 3 vehicles
    (["--start", "1,1", "--starts", "STARTS"], "--starts"),
    (["--starts", "STARTS2"], "rows"),  # a CSV of 2 starts for 3 vehicles
])
def test_route_command_wrong_starts_fail_in_one_line(tmp_path, capsys, args, key):
    src = write_csv(tmp_path / "pts.csv", np.random.default_rng(1).uniform(0, 9, (10, 2)))
    write_csv(tmp_path / "s.csv", [(0, 0), (1, 1), (2, 2)])
    write_csv(tmp_path / "s2.csv", [(0, 0), (1, 1)])
    args = [str(tmp_path / "s.csv") if a == "STARTS" else str(tmp_path / "s2.csv") if a == "STARTS2" else a
            for a in args]
    out = tmp_path / "out.json"
    rc = main(["route", str(src), "-m", "3", *args, "-q", "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and key in err and "Traceback" not in err
    assert not out.exists()


def test_route_command_time_limit_says_it_stopped_there(tmp_path, capsys):
    pts = np.random.default_rng(6).uniform(0, 30, (30, 2))
    src = write_csv(tmp_path / "pts.csv", pts)
    out = tmp_path / "out.json"
    assert main(["route", str(src), "-m", "2", "--time-limit", "0.3", "--population", "20", "-q", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["stopped"] == "time limit"
    assert "stopped at the time limit (0.3 s): the best routes found" in capsys.readouterr().out
    assert sorted(p for r in doc["routes"] for p in r) == list(range(30))
    assert doc["lengths"] == pytest.approx(lengths_from(pts, [(0, 0)] * 2, doc["routes"], False), abs=1e-6)


def test_ctrl_c_writes_the_best_routes_so_far(tmp_path):
    """SIGINT to a real ``missionplan route`` process searching for a million generations: it
    ends the search, writes complete routes and says it was interrupted, exit status 0."""
    pts = np.random.default_rng(7).uniform(0, 60, (150, 2))
    src = write_csv(tmp_path / "pts.csv", pts)
    out = tmp_path / "out.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "missionplan.cli", "route", str(src), "-m", "3",
                             "--generations", "1000000", "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stderr], daemon=True).start()
    try:
        # the handler is in place once the search reports progress; the first run may compile the kernels
        for _ in range(10_000):
            line = lines.get(timeout=600)
            if "routing 150 points" in line:
                break
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert "interrupted (Ctrl-C): the best routes found so far" in stdout
    doc = json.loads(out.read_text())
    assert doc["stopped"] == "interrupted"
    assert sorted(p for r in doc["routes"] for p in r) == list(range(150))
    assert doc["lengths"] == pytest.approx(lengths_from(pts, [(0, 0)] * 3, doc["routes"], False), abs=1e-6)

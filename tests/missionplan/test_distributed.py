"""The router's starts (planner.restarts) of its sub-problems on any executor: in this process, on
local processes, on a real Dask distributed.LocalCluster of two worker processes (conftest's
``dask_client``), with the same routes for the same seed; and ``--scheduler`` on the commands."""

from __future__ import annotations

import concurrent.futures as cf
import json
import socket
from dataclasses import replace

import numpy as np
import pytest

from missionplan import executors
from missionplan.cli import main
from missionplan.errors import ClusterError, UserInputError
from missionplan.routing import RouteVehicle, RoutingProblem, solve_routes
from missionplan.scenario import PlannerParams

SMALL = replace(PlannerParams(), generations=40, population=16, elite=2, decomposition="joint", restarts=3)


def two_group_problem() -> RoutingProblem:
    """70 points; v1, v2 share the western ones, v3, v4 the eastern ones: two sub-problems."""
    pts = np.random.default_rng(11).uniform(0, 100, (70, 2))
    west, east = np.flatnonzero(pts[:, 0] < 50), np.flatnonzero(pts[:, 0] >= 50)
    fleet = (RouteVehicle("v1", (0, 0), allowed=west), RouteVehicle("v2", (0, 100), allowed=west),
             RouteVehicle("v3", (100, 0), allowed=east), RouteVehicle("v4", (100, 100), allowed=east))
    return RoutingProblem(pts, fleet, objective="distance")


class RecordingExecutor:
    """Runs each task at once in this process and keeps what it returned."""

    def __init__(self):
        self.outcomes = []

    def submit(self, fn, *args):
        fut = cf.Future()
        fut.set_result(fn(*args))
        self.outcomes.append(fut.result())
        return fut


def orders(result):
    return [r.order for r in result.routes]


def route_length(start, xy) -> float:
    return float(np.linalg.norm(np.diff(np.vstack([start, xy]), axis=0), axis=1).sum())


def test_each_sub_problem_keeps_its_best_start():
    """Six tasks (3 starts x 2 sub-problems), each from its own seed; each sub-problem's routes are
    those of its start with the shortest longest route, recomputed here from the points."""
    problem = two_group_problem()
    rec = RecordingExecutor()
    params = replace(SMALL, routing="paper")  # no local search: short runs from other seeds end apart
    result = solve_routes(problem, params, seed=4, executor=rec)
    assert sorted((o.restart, o.sub) for o in rec.outcomes) == [(r, s) for r in range(3) for s in range(2)]
    pts = problem.points
    groups = {0: (0, 1), 1: (2, 3)}
    for sub, vids in groups.items():
        allowed = problem.vehicles[vids[0]].allowed
        longest = {}
        for o in (o for o in rec.outcomes if o.sub == sub):
            bounds = [0, *o.splits.tolist(), len(o.seq)]
            longest[o.restart] = max(route_length(problem.vehicles[v].start, pts[allowed[o.seq[bounds[k]:bounds[k + 1]]]])
                                     for k, v in enumerate(vids))
        assert len({round(v, 9) for v in longest.values()}) > 1  # the starts drew from different seeds
        best = min(longest.values())
        kept = max(route_length(problem.vehicles[v].start, pts[list(result.routes[v].order)]) for v in vids)
        assert kept == pytest.approx(best, abs=1e-9)
    one = solve_routes(problem, replace(params, restarts=1), seed=4)
    assert result.longest_nmi <= one.longest_nmi + 1e-9  # start 0 is the one-start run


def test_a_dask_cluster_gives_the_routes_of_this_process(dask_client):
    import distributed

    problem = two_group_problem()
    here = solve_routes(problem, SMALL, seed=4, executor=RecordingExecutor())
    workers = set(dask_client.scheduler_info()["workers"])
    with distributed.get_task_stream(dask_client) as stream:
        there = solve_routes(problem, SMALL, seed=4, executor=dask_client.get_executor())
    tasks = [t for t in stream.data if "run_sub_task" in str(t["key"])]
    assert len(tasks) == 6 and {t["worker"] for t in tasks} <= workers and len(workers) == 2
    assert orders(there) == orders(here)
    assert [r.length_nmi for r in there.routes] == [r.length_nmi for r in here.routes]


def write_csv(path, pts):
    path.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in pts))
    return path


def test_route_and_plan_commands_on_a_scheduler_match_local_processes(dask_client, tmp_path, capsys):
    """`missionplan route --restarts 2` on local processes (the default) and with --scheduler;
    `missionplan plan --scheduler` beside `missionplan plan`: the same files."""
    src = write_csv(tmp_path / "pts.csv", np.random.default_rng(2).uniform(0, 50, (60, 2)).tolist())
    common = ["route", str(src), "-m", "3", "--restarts", "2", "--seed", "5", "--generations", "30",
              "--population", "16", "--decomposition", "kmeans", "--quiet"]
    assert main([*common, "-o", str(tmp_path / "local.json")]) == 0
    assert main([*common, "--scheduler", dask_client.scheduler.address, "-o", str(tmp_path / "dask.json")]) == 0
    local, dask = (json.loads((tmp_path / f).read_text()) for f in ("local.json", "dask.json"))
    assert local["routes"] == dask["routes"] and sorted(i for r in local["routes"] for i in r) == list(range(60))

    from pipeline_cases import EXAMPLES

    text = (EXAMPLES / "circular.toml").read_text().replace("generations = 2500", "generations = 30") \
        .replace("population = 80", "population = 16")
    assert "generations = 30" in text
    scenario = tmp_path / "circular.toml"
    scenario.write_text(text)
    for name, extra in (("here", []), ("dask", ["--scheduler", dask_client.scheduler.address])):
        assert main(["plan", str(scenario), "-o", str(tmp_path / name), "--no-plots", "--quiet", *extra]) == 0
    capsys.readouterr()
    files = sorted(p.name for p in (tmp_path / "here").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "dask").iterdir())
    for f in files:
        if f.endswith((".plan", ".waypoints")):
            assert (tmp_path / "here" / f).read_bytes() == (tmp_path / "dask" / f).read_bytes(), f


def closed_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nobody listens there once closed


@pytest.mark.parametrize("command", ["route", "plan", "bench"])
def test_an_unreachable_scheduler_is_one_line_and_exit_1(command, tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT_S", 2.0)
    address = f"tcp://127.0.0.1:{closed_port()}"
    src = write_csv(tmp_path / "pts.csv", [[0.0, 1.0], [2.0, 3.0]])
    from pipeline_cases import EXAMPLES

    argv = {"route": ["route", str(src), "-m", "1", "-o", str(tmp_path / "out.json")],
            "plan": ["plan", str(EXAMPLES / "circular.toml"), "-o", str(tmp_path / "out")],
            "bench": ["bench", "--instances", "extended", "--only", "C1", "--runs", "1", "--generations", "2",
                      "--population", "4", "-o", str(tmp_path / "out")]}[command]
    assert main([*argv, "--quiet", "--scheduler", address]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"missionplan: cannot reach the Dask scheduler at {address} within 2 s (")
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "out.json").exists() and not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["nonsense", "tcp://127.0.0.1", "127.0.0.1:70000", "tcp://:8786"])
def test_a_malformed_scheduler_address_is_the_users_mistake(address, tmp_path, capsys):
    src = write_csv(tmp_path / "pts.csv", [[0.0, 1.0]])
    assert main(["route", str(src), "-m", "1", "-o", str(tmp_path / "o.json"), "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err == f"missionplan: error: --scheduler: {address!r} is not a scheduler address: give tcp://HOST:PORT " \
                  "(a Dask scheduler, for example tcp://127.0.0.1:8786)\n"


def test_without_distributed_the_scheduler_option_says_which_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "distributed", None)  # import distributed fails
    src = write_csv(tmp_path / "pts.csv", [[0.0, 1.0]])
    assert main(["route", str(src), "-m", "1", "-o", str(tmp_path / "o.json"),
                 "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert capsys.readouterr().err == ("missionplan: error: --scheduler: needs the distributed package (Dask): "
                                       "pip install 'uuv-missionplan[cluster]'\n")


def test_restarts_out_of_range_are_refused_by_name(tmp_path, capsys):
    src = write_csv(tmp_path / "pts.csv", [[0.0, 1.0]])
    assert main(["route", str(src), "-m", "1", "-o", str(tmp_path / "o.json"), "--restarts", "0"]) == 2
    assert capsys.readouterr().err == "missionplan: error: --restarts: must be an integer in [1, 1000], got 0\n"
    with pytest.raises(UserInputError, match=r"planner\.restarts: must be an integer in \[1, 1000\], got 2\.5"):
        PlannerParams(restarts=2.5)


class _LostFuture:
    def __init__(self, exc):
        self.exc = exc

    def result(self):
        raise self.exc

    def cancel(self):
        return False


class _LostExecutor:
    def __init__(self, exc):
        self.exc = exc

    def submit(self, fn, *args):
        return _LostFuture(self.exc)


def test_work_lost_on_the_way_is_a_cluster_error_and_the_users_mistake_stays_one():
    for exc in (OSError("connection closed"), cf.CancelledError()):
        with pytest.raises(ClusterError, match="the work was lost"):
            executors.results_in_order(_LostExecutor(exc), len, [[1]])
    with pytest.raises(UserInputError, match="bad point"):
        executors.results_in_order(_LostExecutor(UserInputError("bad point")), len, [[1]])

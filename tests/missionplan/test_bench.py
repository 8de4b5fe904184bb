"""The bench: a tiny real run, whose every reported figure is recomputed independently.

The tiny bench plans shrunken copies of the paper's circular area (R = 12 nmi) with a small
GA (a test override), so that it takes seconds; everything else is the real pipeline.
"""

from __future__ import annotations

import json
import math
import re
import statistics
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import shapely

from missionplan.bench import BenchInstance, bench_instances, run_bench, summarise, write_results
from missionplan.bench.cases import BenchCase
from missionplan.cli import main

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"
# The tests' own copy of the paper's figures: the bench's (package data) must agree with it.
REFERENCE = json.loads((REPO / "tests" / "data" / "paper" / "reference.json").read_text())
TINY = {"population": 12, "generations": 15, "elite": 2}


def _shrunk_examples(tmp: Path) -> Path:
    """examples/ with the circular area shrunk to R = 12 nmi (start 11 nmi south), other files untouched."""
    root = tmp / "examples"
    (root / "paper").mkdir(parents=True)
    for src, dst in ((EXAMPLES / "paper" / "circular-r5.toml", root / "paper" / "circular-r5.toml"),
                     (EXAMPLES / "circular.toml", root / "circular.toml")):
        text = src.read_text()
        assert "radius = 30.0" in text and "position = [0.0, -29.0]" in text
        text = text.replace("radius = 30.0", "radius = 12.0").replace("position = [0.0, -29.0]", "position = [0.0, -11.0]")
        text = text.replace("center = [-12.0, 10.0]", "center = [-5.0, 4.0]").replace("center = [14.0, -8.0]", "center = [6.0, -3.0]")
        dst.write_text(text)
    return root


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    examples = _shrunk_examples(tmp)
    instances = bench_instances("paper", examples, only=["circular"])
    results = run_bench(instances, runs=2, jobs=1, seed=3, planner_overrides=TINY)
    out = write_results(results, tmp / "out")
    return results, out, json.loads((out / "results.json").read_text()), (out / "results.md").read_text()


def test_tiny_bench_writes_the_files_and_tables(tiny):
    results, out, data, md = tiny
    assert not results.failures, results.failures
    assert (out / "results.json").is_file() and (out / "results.md").is_file()
    for name in ("fig03_circular_one_vehicle_paper.png", "fig04_circular_four_vehicles_default.png",
                 "fig05_circular_convergence_paper.png"):
        png = out / "figures" / name
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "### Table 3:" in md and "## Sections 4.1–4.3" in md and "## Why figures differ" in md
    assert "| Method | Detection points | Paper | Δ |" in md
    assert md.count("| Paper (published) | 87 | 111.9 / 108.7 / 96.1 / 109.7 |") == 1
    assert "Planner overrides" in md  # a run with test settings says so
    assert set(data["single"]["circular"]["modes"]) == {"baseline", "paper", "hybrid", "default"}
    assert set(data["four"]["circular"]["modes"]) == {"paper", "hybrid", "default"}


def test_per_run_figures_recomputed_from_the_listed_paths(tiny):
    _, _, data, _ = tiny
    for group in ("single", "four"):
        for mode, m in data[group]["circular"]["modes"].items():
            assert len(m["runs"]) == 2
            for run in m["runs"]:
                paths = np.array([v["path_nmi"] for v in run["vehicles"]])
                assert len(paths) == (1 if group == "single" else 4)
                assert run["total_nmi"] == pytest.approx(paths.sum(), abs=1e-3)
                assert run["longest_nmi"] == pytest.approx(paths.max(), abs=1e-3)
                mean = paths.mean()
                assert run["path_std_nmi"] == pytest.approx(math.sqrt(((paths - mean) ** 2).mean()), abs=1e-3)
                assert sum(v["points"] for v in run["vehicles"]) == run["points"]
                assert run["longest_time_h"] == pytest.approx(max(v["time_h"] for v in run["vehicles"]), abs=1e-4)
                assert sum(run["points_by_class"].values()) == run["points"]
                assert run["coverage"] == 1.0 and run["coverage_verified"]
            # mean ± sample std over the runs
            longest = [r["longest_nmi"] for r in m["runs"]]
            assert m["longest"][0] == pytest.approx(np.mean(longest), abs=1e-3)
            assert m["longest"][1] == pytest.approx(np.std(longest, ddof=1), abs=1e-3)
            pts = [r["points"] for r in m["runs"]]
            assert m["points"][1] == pytest.approx(statistics.stdev(pts), abs=1e-3)
            # the median run of two is the shorter one
            shorter = min(m["runs"], key=lambda r: (r["longest_nmi"], r["run"]))
            assert m["median_run"] == shorter["run"] and m["median"] == shorter


def test_time_saving_recomputed_from_longest_and_single_path(tiny):
    _, _, data, md = tiny
    for mode in ("paper", "hybrid", "default"):
        four = data["four"]["circular"]["modes"][mode]
        one = data["single"]["circular"]["modes"][mode]
        single_path = min(r["longest_nmi"] for r in one["runs"])  # the median of two runs: the shorter
        assert four["single_path_nmi"] == pytest.approx(single_path, abs=1e-3)
        longest = min(r["longest_nmi"] for r in four["runs"])
        assert four["time_saving"] == pytest.approx(1 - longest / single_path, abs=1e-4)
        assert f"{100 * (1 - longest / single_path):.1f}%" in md


def test_relative_differences_in_markdown_match_json_and_paper(tiny):
    _, _, data, md = tiny
    med = data["single"]["circular"]["modes"]["baseline"]["median"]
    paper = REFERENCE["results_single_vehicle"]["circular"]["baseline"]
    row = next(line for line in md.splitlines() if line.startswith("| Baseline"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1].startswith(f"{med['points']} (")
    assert cells[3].rstrip(" †") == f"{100 * (med['points'] - paper['points']) / paper['points']:+.1f}%"
    assert cells[7].rstrip(" †") == f"{100 * (med['longest_nmi'] - paper['path']) / paper['path']:+.1f}%"


def test_reported_paths_and_coverage_match_the_plans(tiny):
    """The JSON lengths are the plans' own geometry, and the detection discs cover the water."""
    results, _, data, _ = tiny
    checked = 0
    for r in results.results:
        if r.plan is None:
            continue
        plan = r.plan
        listed = {v["name"]: v for v in data[r.case.group]["circular"]["modes"][r.case.mode]["runs"][r.case.run]["vehicles"]}
        visited = []
        for v in plan.vehicles:
            xy = np.asarray(v.route.path_xy, dtype=float)
            assert listed[v.name]["path_nmi"] == pytest.approx(np.hypot(*np.diff(xy, axis=0).T).sum(), rel=1e-6, abs=1e-3)
            visited += list(v.route.order)
            cls = v.vehicle.vehicle_class  # mission time = path / speed + dwell per detection point
            expected_h = listed[v.name]["path_nmi"] / cls.speed_kn + cls.dwell_s * len(v.route.order) / 3600
            assert listed[v.name]["time_h"] == pytest.approx(expected_h, rel=1e-4)
            assert listed[v.name]["serves"] == cls.serves
        assert sorted(visited) == list(range(len(plan.layout.points)))  # every point exactly once
        # Independent coverage check: discs buffered with shapely cover the water (0.05 nmi tolerance).
        discs = shapely.union_all([shapely.Point(p).buffer(rad, 64) for p, rad in zip(plan.layout.points, plan.layout.radius)])
        assert plan.scenario.water.buffer(-0.05).difference(discs).area < 1e-6
        checked += 1
    assert checked == 8  # (paper, default) x 2 runs x (one vehicle, four vehicles)


class _InlineFuture:
    def __init__(self, fn, args):
        self._fn, self._args = fn, args

    def result(self):
        return self._fn(*self._args)


class _CountingExecutor:
    """Not a concurrent.futures.Executor: only submit() and futures with result(), like some cluster APIs."""

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, *args):
        self.submitted += 1
        return _InlineFuture(fn, args)


def _one_case_instances():
    inst = bench_instances("extended", EXAMPLES, only=["C1"])[0]
    return (BenchInstance(inst.group, inst.name, inst.scenario_path, ("paper",), inst.paper),)


@pytest.fixture(scope="module")
def inline():
    """The one case of _one_case_instances, 2 runs, seed 5, in this process: what every executor must match
    (run once here for the executor tests below)."""
    return run_bench(_one_case_instances(), runs=2, jobs=1, seed=5, planner_overrides=TINY)


def test_any_executor_gives_the_same_results(inline):
    instances = _one_case_instances()
    counting = _CountingExecutor()
    custom = run_bench(instances, runs=2, executor=counting, seed=5, planner_overrides=TINY)
    with ThreadPoolExecutor(2) as pool:
        threaded = run_bench(instances, runs=2, executor=pool, seed=5, planner_overrides=TINY)
    assert counting.submitted == 2
    for other in (custom, threaded):
        assert [r.paths for r in other.results] == [r.paths for r in inline.results]
        assert [r.points for r in other.results] == [r.points for r in inline.results]
    assert [r.case.seed for r in inline.results] == [5, 6]
    ex = summarise(inline)["extended"]["C1"]
    assert ex["paper"] == REFERENCE["table6_mean_std"]["C1"]
    pstd = [r["path_std_nmi"] for r in ex["modes"]["paper"]["runs"]]
    assert ex["modes"]["paper"]["path_std"][0] == pytest.approx(np.mean(pstd), abs=1e-3)


def test_a_dask_cluster_runs_the_bench_as_the_readme_says(dask_client, inline):
    """`run_bench(..., executor=client.get_executor())` on a real distributed.LocalCluster (two
    worker processes): the same cases, the same results as the local run for the same seeds."""
    import distributed

    instances = _one_case_instances()
    workers = set(dask_client.scheduler_info()["workers"])
    with distributed.get_task_stream(dask_client) as stream:
        dask = run_bench(instances, runs=2, executor=dask_client.get_executor(), seed=5, planner_overrides=TINY)
    tasks = [t for t in stream.data if "run_case" in str(t["key"])]
    assert len(workers) == 2 and len(tasks) == 2 and {t["worker"] for t in tasks} <= workers  # ran on the cluster
    assert dask.workers == "ClientExecutor" and not dask.failures and len(dask.results) == 2
    assert [r.case for r in dask.results] == [r.case for r in inline.results]
    assert [r.paths for r in dask.results] == [r.paths for r in inline.results]
    assert [r.points for r in dask.results] == [r.points for r in inline.results]


def test_process_pool_runs_cases_in_parallel(inline):
    res = run_bench(_one_case_instances(), runs=2, jobs=2, seed=5, planner_overrides=TINY)
    assert res.workers.startswith("ProcessPoolExecutor") and not res.failures
    assert [r.paths for r in res.results] == [r.paths for r in inline.results]


class _FailingFuture:
    def result(self):
        raise RuntimeError("worker lost")


class _FailingExecutor:
    def submit(self, fn, *args):
        return _FailingFuture()


def test_a_failed_case_is_recorded_not_raised(tmp_path):
    res = run_bench(_one_case_instances(), runs=1, executor=_FailingExecutor(), planner_overrides=TINY)
    assert not res.results and len(res.failures) == 1
    assert res.failures[0].error == "RuntimeError: worker lost"
    out = write_results(res, tmp_path / "out")
    md = (out / "results.md").read_text()
    assert "## Failed cases" in md and "extended/C1/paper/0" in md
    assert json.loads((out / "results.json").read_text())["failures"][0]["case"] == "extended/C1/paper/0"


@pytest.mark.parametrize("argv, needle", [
    (["--runs", "0"], "--runs"),
    (["--only", "atlantis"], "atlantis"),
    (["--examples", "/nonexistent/examples"], "not found"),
    (["--population", "0"], "--population"),
])
def test_cli_user_mistakes_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    out = tmp_path / "out"
    assert main(["bench", "--quiet", "-o", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("missionplan: error:") and needle in err and "\n" not in err
    assert not out.exists()


def test_cli_runs_a_quick_bench(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["bench", "--instances", "extended", "--only", "C1", "--runs", "1", "--jobs", "1",
                 "--population", "10", "--generations", "10", "--no-figures", "-o", str(out)])
    assert code == 0
    captured = capsys.readouterr()
    assert "bench [" in captured.err  # progress on stderr, the outcome (a result) on stdout
    assert re.fullmatch(rf"bench: 2 case\(s\) in \d+s, 0 failed; wrote {re.escape(str(out))}/results.md\n",
                        captured.out), captured.out
    data = json.loads((out / "results.json").read_text())
    assert set(data["extended"]["C1"]["modes"]) == {"paper", "default"}
    assert data["meta"]["planner_overrides"]["population"] == 10
    assert "## Table 6" in (out / "results.md").read_text()


def test_extended_instances_follow_the_paper():
    """The 15 files have the paper's radii, rectangle sizes and obstacle counts (reference.json)."""
    from missionplan.scenario import load_scenario

    ref = REFERENCE
    radii = ref["extended_instances"]["circular_radii"]
    sizes = ref["extended_instances"]["rectangular_sizes"]
    assert len(radii) == len(sizes) == 5
    for i, radius in enumerate(radii, 1):
        s = load_scenario(EXAMPLES / "extended" / f"C{i}.toml")
        assert s.area.circle is not None and s.area.circle.radius == radius
        assert s.water.area == pytest.approx(math.pi * radius**2, rel=1e-3)
    for i, (length, width) in enumerate(sizes, 1):
        s = load_scenario(EXAMPLES / "extended" / f"R{i}.toml")
        x0, y0, x1, y1 = s.area.polygon.bounds
        assert (x1 - x0, y1 - y0) == (length, width) and s.water.area == pytest.approx(5400, rel=0.01)
    paper_obstacles = [shapely.Polygon(p) for p in ref["scenarios"]["irregular"]["obstacles"]]
    assert len(paper_obstacles) == 3
    for k in range(1, 6):
        s = load_scenario(EXAMPLES / "extended" / f"I{k}.toml")
        assert len(s.obstacles) == k
        assert s.area.polygon.equals(shapely.box(0, 0, 120, 120))
        for obs, paper in zip(s.obstacles[:3], paper_obstacles):
            assert obs.polygon.equals(paper)
        for v in s.vehicles:
            assert not any(o.polygon.covers(shapely.Point(v.start)) for o in s.obstacles)
    for area in ("circular", "rectangular", "irregular"):
        # C3, R3 and I3 are the base examples' areas.
        base = load_scenario(EXAMPLES / f"{area}.toml")
        mid = load_scenario(EXAMPLES / "extended" / f"{area[0].upper()}3.toml")
        assert base.water.equals(mid.water)
        assert np.array_equal(base.value_map.values, mid.value_map.values)
    assert re.search(r"I4 adds", (EXAMPLES / "extended" / "README.md").read_text())


def test_every_instance_carries_the_papers_figures():
    """What the bench compares with (the package's data file) is the paper's, as in the tests' own copy."""
    instances = bench_instances("all", EXAMPLES)
    section = {"single": "results_single_vehicle", "four": "results_four_vehicles", "extended": "table6_mean_std"}
    assert sorted({i.group for i in instances}) == sorted(section)
    for inst in instances:
        assert inst.paper == REFERENCE[section[inst.group]][inst.name], inst.key
    assert len([i for i in instances if i.group == "extended"]) == len(REFERENCE["table6_mean_std"]) == 15
    # the whole shipped file, scenario geometry and Table 2 included
    from missionplan.bench.paper import load_paper_figures

    assert load_paper_figures() == REFERENCE


def test_cases_are_seeded_and_picklable():
    import pickle

    from missionplan.bench import make_cases

    cases = make_cases(bench_instances("all", EXAMPLES), runs=3, seed=7)
    assert len(cases) == 3 * (3 * 4 + 3 * 3 + 15 * 2)
    assert {c.seed for c in cases} == {7, 8, 9}
    assert pickle.loads(pickle.dumps(cases)) == cases
    assert all(isinstance(c, BenchCase) for c in cases)


def test_refuses_to_replace_a_folder_that_is_not_a_bench_output(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    assert main(["bench", "--quiet", "--only", "C1", "--instances", "extended", "-o", str(mine)]) == 2
    err = capsys.readouterr().err
    assert "thesis.tex" in err and "not a bench output folder" in err
    assert (mine / "thesis.tex").read_text() == "precious"
    res = run_bench(_one_case_instances(), runs=1, executor=_FailingExecutor(), planner_overrides=TINY)
    with pytest.raises(Exception, match="not a bench output folder"):
        write_results(res, mine)
    assert (mine / "thesis.tex").read_text() == "precious"
    # A previous bench output is replaced whole.
    out = write_results(res, tmp_path / "out")
    (out / "results.md").write_text("old")
    write_results(res, out)
    assert (out / "results.md").read_text() != "old"

"""`missionplan plan` end to end: summary.json, progress, seeds, atomic output, refusals, bad input.

The exported files themselves are checked against third-party readers and independent
recomputations in test_exported_files.py; both use the session fixture ``planned``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pipeline_cases import EXAMPLES, QUICK

import missionplan
import missionplan.files
from missionplan.cli import main

STAGES = ("layout", "routing", "missions", "write")


def quick_toml(tmp_path: Path, name: str = "irregular", edits: dict[str, str] | None = None) -> Path:
    """examples/<name>.toml with pipeline_cases.QUICK's GA settings (and any other text edits)."""
    text = (EXAMPLES / f"{name}.toml").read_text()
    edits = {"generations = 3000": f"generations = {QUICK['generations']}",
             "population = 120": f"population = {QUICK['population']}",
             "elite = 15": f"elite = {QUICK['elite']}", **(edits or {})}
    for old, new in edits.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def digests(folder: Path, suffixes=(".plan", ".waypoints")) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())
            if p.suffix in suffixes}


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def leftovers(parent: Path, name: str) -> list[str]:
    """Temporary siblings the atomic writer may have left (.NAME.*.tmp / .old)."""
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}."))


# --------------------------------------------------------------------------------- summary.json


@pytest.mark.parametrize("case", ["irregular", "mixed"])
def test_summary_json_describes_every_vehicle_and_the_plan(planned, case):
    scenario, result, folder = planned[case]
    s = json.loads((folder / "summary.json").read_text())
    assert s["seed"] == scenario.seed
    assert [v["name"] for v in s["vehicles"]] == [v.name for v in scenario.vehicles]
    for v, vehicle in zip(s["vehicles"], scenario.vehicles):
        cls = vehicle.vehicle_class
        assert (v["class"], v["detection_radius_nmi"], v["firmware"]) == (cls.name, cls.detection_radius_nmi,
                                                                          cls.firmware)
        assert v["files"] == {"plan": f"{vehicle.name}.plan", "waypoints": f"{vehicle.name}.waypoints"}
        assert all((folder / f).is_file() for f in v["files"].values())
        assert isinstance(v["detection_points"], int) and v["detection_points"] > 0
        assert v["path_nmi"] > 0 and v["mission_time_h"] > v["path_nmi"] / cls.speed_kn
    # Every detection point is visited by exactly one vehicle, of the class that serves its water.
    assert s["detection_points"] == sum(v["detection_points"] for v in s["vehicles"]) == len(result.layout.points)
    visits = [i for v in result.vehicles for i in v.route.order]
    assert sorted(visits) == list(range(len(result.layout.points)))
    for v in result.vehicles:
        assert {result.layout.value_class[i] for i in v.route.order} == {v.vehicle.vehicle_class.serves}
    paths = [v["path_nmi"] for v in s["vehicles"]]
    assert s["longest_path_nmi"] == pytest.approx(max(paths), abs=1e-3)
    assert s["total_path_nmi"] == pytest.approx(sum(paths), abs=5e-3)
    mean = sum(paths) / len(paths)
    assert s["path_std_nmi"] == pytest.approx(math.sqrt(sum((p - mean) ** 2 for p in paths) / len(paths)), abs=2e-3)
    assert s["coverage"]["fraction"] == 1.0 and s["coverage"]["verified"] is True
    assert set(STAGES) <= set(s["seconds"]) and all(s["seconds"][k] >= 0 for k in STAGES)
    assert {p.name for p in folder.iterdir()} == {"summary.json", "plan.geojson", "items.json", "plan.png", "plan.html",
                                                  "convergence.png"} | {
        f for v in s["vehicles"] for f in v["files"].values()}
    assert (folder / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_public_api_names_are_exported():
    """Each name of missionplan.__all__ is the object its own module defines, lazily loaded or not."""
    import importlib

    home = {"plan": "pipeline", "Plan": "pipeline", "VehiclePlan": "pipeline", "make_layout": "layout",
            "route_scenario": "routing", "build_mission": "missions", "read_mission": "files",
            "write_mission": "files", "load_scenario": "scenario", "Scenario": "scenario", "VehicleClass": "scenario"}
    for name, module in home.items():
        assert name in missionplan.__all__
        assert getattr(missionplan, name) is getattr(importlib.import_module(f"missionplan.{module}"), name)
    for name in missionplan.__all__:
        value = getattr(missionplan, name)
        assert value.__module__.startswith("missionplan.") and value.__name__ == name, name
    from missionplan.pipeline import Plan, plan

    assert (missionplan.plan, missionplan.Plan) == (plan, Plan)
    with pytest.raises(AttributeError):
        missionplan.no_such_name  # noqa: B018


# --------------------------------------------------------------------------------- CLI, progress, seeds


def test_cli_plan_is_quiet_with_quiet_and_gives_the_same_files_for_the_same_seed(planned, tmp_path, capsys):
    """The CLI on the TOML equals the API on the scenario loaded and reduced in Python, byte for byte.

    --quiet silences the progress on stderr, not the results table on stdout."""
    _, _, api_folder = planned["irregular"]
    out = tmp_path / "out"
    np_state, py_state = np.random.get_state(), random.getstate()
    assert main(["plan", str(quick_toml(tmp_path)), "-o", str(out), "--quiet", "--no-plots", "--seed", "1"]) == 0
    # no global random state is used (or disturbed): the seed travels as numpy Generators
    after = np.random.get_state()
    assert random.getstate() == py_state and all(np.array_equal(a, b) for a, b in zip(np_state, after))
    captured = capsys.readouterr()
    assert captured.err == ""
    summary = json.loads((out / "summary.json").read_text())
    rows = {line.split()[0]: line.split() for line in captured.out.splitlines()[1:-1]}
    assert sorted(rows) == sorted(v["name"] for v in summary["vehicles"])
    for v in summary["vehicles"]:
        assert float(rows[v["name"]][3]) == pytest.approx(v["path_nmi"], abs=0.05)
        assert rows[v["name"]][-1] == str(out / v["files"]["plan"])
    assert captured.out.splitlines()[-1].startswith(f"longest path {summary['longest_path_nmi']:.1f} nmi")
    assert digests(out) == digests(api_folder) and len(digests(out)) == 8
    assert not (out / "plan.png").exists() and not (out / "plan.html").exists()


def test_two_processes_with_one_seed_write_byte_identical_mission_files(tmp_path):
    """The README's promise, across processes: `missionplan plan` run twice at once, in two
    interpreters with different hash seeds, writes the same .plan, .waypoints and GeoJSON bytes."""
    text = (EXAMPLES / "circular.toml").read_text()
    for old, new in (("population = 80", "population = 30"), ("generations = 2500", "generations = 40")):
        assert old in text
        text = text.replace(old, new)
    scenario = tmp_path / "circular.toml"
    scenario.write_text(text)
    procs = []
    for k in (1, 2):
        env = {**os.environ, "PYTHONHASHSEED": str(k)}
        procs.append(subprocess.Popen([sys.executable, "-m", "missionplan", "plan", str(scenario), "-o",
                                       str(tmp_path / f"out{k}"), "--seed", "5", "--quiet", "--no-plots"],
                                      env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-2000:]
    first, second = (digests(tmp_path / f"out{k}", (".plan", ".waypoints", ".geojson")) for k in (1, 2))
    assert first == second and len(first) == 9  # 4 vehicles x 2 files + plan.geojson
    summaries = [json.loads((tmp_path / f"out{k}" / "summary.json").read_text()) for k in (1, 2)]
    for s in summaries:
        s.pop("seconds")  # how long each stage took is the one thing that may differ
    assert summaries[0] == summaries[1] and summaries[0]["seed"] == 5


def test_cli_plan_shows_progress_on_stderr_and_a_table_on_stdout(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", str(quick_toml(tmp_path)), "-o", str(out), "--no-plots", "--seed", "2"]) == 0
    captured = capsys.readouterr()
    assert "layout:" in captured.err and "routing [" not in captured.out
    progress = [line for line in captured.err.splitlines() if line.startswith("routing [")]
    assert len(progress) >= 2 and "100%)" in progress[-1] and "100%)" not in progress[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 2
    for v in summary["vehicles"]:
        assert any(line.startswith(v["name"]) and f"{v['path_nmi']:.1f}" in line for line in captured.out.splitlines())


# --------------------------------------------------------------------------------- atomic output


class FailingWriter:
    """Stands in for missionplan.files.write_wpl; fails on its ``fail_on``-th call."""

    def __init__(self, real, fail_on: int, exc: BaseException):
        self.real, self.fail_on, self.exc, self.calls = real, fail_on, exc, 0

    def __call__(self, mission, path):
        self.calls += 1
        if self.calls == self.fail_on:
            raise self.exc
        return self.real(mission, path)


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()], ids=["oserror", "ctrl-c"])
def test_a_write_that_fails_midway_leaves_the_old_output_intact_and_no_temporary_folders(planned, tmp_path,
                                                                                         monkeypatch, exc):
    _, result, _ = planned["irregular"]
    out = tmp_path / "out"
    result.write(out, plots=False)
    before = snapshot(out)
    writer = FailingWriter(missionplan.files.write_wpl, 3, exc)
    monkeypatch.setattr(missionplan.files, "write_wpl", writer)
    with pytest.raises(type(exc)):
        result.write(out, plots=False)
    assert writer.calls == 3  # two vehicles' files were already written when it failed
    assert snapshot(out) == before
    assert leftovers(tmp_path, "out") == []


def test_a_first_write_that_fails_leaves_nothing(planned, tmp_path, monkeypatch):
    _, result, _ = planned["mixed"]
    monkeypatch.setattr(missionplan.files, "write_wpl", FailingWriter(missionplan.files.write_wpl, 4, OSError(5, "I/O")))
    with pytest.raises(OSError):
        result.write(tmp_path / "out", plots=False)
    assert list(tmp_path.iterdir()) == []


def test_a_new_plan_replaces_an_old_output_whole(planned, tmp_path):
    (_, irregular, _), (_, mixed, _) = planned["irregular"], planned["mixed"]
    out = tmp_path / "out"
    irregular.write(out, plots=False)
    mixed.write(out, plots=False)  # another fleet: uuv1..uuv4's files must not linger
    names = {p.name for p in out.iterdir()}
    assert names == {"summary.json", "plan.geojson", "items.json"} | {f"{v.name}{s}" for v in mixed.vehicles
                                                        for s in (".plan", ".waypoints")}
    assert leftovers(tmp_path, "out") == []


def test_plan_refuses_to_replace_a_file_or_a_folder_that_is_not_a_plan_output(planned, tmp_path, capsys):
    _, result, _ = planned["mixed"]
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "notes.txt").write_text("mine")
    (precious / "mine.plan").write_text("{}")
    with pytest.raises(missionplan.UserInputError, match="not a plan output folder"):
        result.write(precious, plots=False)
    assert snapshot(precious) == {"mine.plan": b"{}", "notes.txt": b"mine"}
    (precious / "notes.txt").unlink()  # a folder of .plan files without summary.json is still not ours
    with pytest.raises(missionplan.UserInputError, match="no summary.json"):
        result.write(precious, plots=False)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    # The CLI refuses before planning: one line, exit 2, nothing touched.
    assert main(["plan", str(EXAMPLES / "irregular.toml"), "-o", str(a_file), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(a_file) in err and "not a folder" in err and a_file.read_text() == "x"
    empty = tmp_path / "empty"
    empty.mkdir()
    result.write(empty, plots=False)  # an empty folder is fine
    assert (empty / "summary.json").is_file()


# --------------------------------------------------------------------------------- bad input


def test_a_bad_scenario_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    bad = quick_toml(tmp_path, edits={"detection_radius_nmi = 5.0": "detection_radius_nmi = -5.0"})
    out = tmp_path / "out"
    assert main(["plan", str(bad), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1
    assert str(bad) in captured.err and "vehicle_classes.fine.detection_radius_nmi" in captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["irregular.toml"]


def test_a_fleet_the_layout_cannot_share_out_exits_2_after_planning_started_and_writes_nothing(tmp_path, capsys):
    # 150 vehicles for the ~140 high-value points, each to be used: the router refuses (every vehicle
    # needs a point).  Without use_every_vehicle the router would leave some of them idle.
    bad = quick_toml(tmp_path, edits={'count = 2\nnames = ["uuv1", "uuv2"]': "count = 150",
                                      "penalty_alpha = 5.0": "penalty_alpha = 5.0\nuse_every_vehicle = true"})
    out = tmp_path / "out"
    assert main(["plan", str(bad), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "150 vehicles" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["irregular.toml"]


def test_the_real_command_reports_a_bad_scenario_in_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "irregular.toml").read_text().replace("[origin]\nlat = 19.5", "[origin]\nlat = 95.5"))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "missionplan", "plan", str(bad), "-o", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "origin.lat" in proc.stderr and str(bad) in proc.stderr
    assert not out.exists() and leftovers(tmp_path, "out") == []

"""`dispatch demo`: plan, mock fleet, upload and verify, end to end (the README's first command)."""

from __future__ import annotations

import json
from pathlib import Path

from pymavlink import mavwp

from dispatch.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def quick_scenario(tmp_path: Path) -> Path:
    text = (EXAMPLES / "circular.toml").read_text()
    text = text.replace("generations = 2500", "generations = 40").replace("population = 80", "population = 30")
    path = tmp_path / "circular.toml"
    path.write_text(text)
    return path


def test_demo_uploads_every_planned_vehicle_and_verifies(tmp_path, capsys):
    """Every vehicle of the plan gets a row saying verified, and the plan folder holds its files."""
    out = tmp_path / "out"
    assert main(["demo", str(quick_scenario(tmp_path)), "-o", str(out), "--quiet"]) == 0
    table = capsys.readouterr().out
    summary = json.loads((out / "plan" / "summary.json").read_text())
    names = [v["name"] for v in summary["vehicles"]]
    rows = [line for line in table.splitlines() if line.split() and line.split()[0] in names]
    assert len(rows) == len(names) == 4
    for row, vehicle in zip(rows, summary["vehicles"]):
        assert row.endswith("yes"), row
        # "mission items" = the mission's WPL lines without the home line 0 = summary.json's count
        loader = mavwp.MAVWPLoader()
        loader.load(str(out / "plan" / vehicle["files"]["waypoints"]))
        assert int(row.split()[4]) == loader.count() - 1 == vehicle["mission_items"]
    assert "all vehicles verified" in table
    fleet = (out / "fleet.toml").read_text()
    assert all(f"[vehicles.{n}]" in fleet for n in names)
    report = json.loads((out / "upload-report.json").read_text())
    assert sorted(v["name"] for v in report["vehicles"]) == sorted(names)
    assert all(v["verified"] for v in report["vehicles"])
    by_name = {v["name"]: v for v in report["vehicles"]}  # the upload report counts as summary.json does
    assert all(by_name[v["name"]]["mission_items"] == v["mission_items"] == by_name[v["name"]]["wire_items"] - 1
               for v in summary["vehicles"])
    # a second run replaces the demo's own output; a folder with anything else is refused
    assert main(["demo", str(quick_scenario(tmp_path)), "-o", str(out), "--quiet"]) == 0
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["demo", str(quick_scenario(tmp_path)), "-o", str(out), "--quiet"]) == 2
    assert "notes.txt" in capsys.readouterr().err and (out / "notes.txt").exists()


def test_demo_bad_scenario_exits_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[origin]\nlat = 91\nlon = 0\n")
    out = tmp_path / "out"
    assert main(["demo", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.toml" in err[0] and "lat" in err[0]
    assert not out.exists()


def test_demo_fly_runs_the_live_operation_and_a_bad_flight_is_refused_first(tmp_path, capsys):
    """`dispatch demo --fly`: the mocks fly, dispatch run follows them to the end, and what they
    flew (their own record) reaches every detection point."""
    import numpy as np

    from missionplan.searchplan import load_search_plan
    from sitl_mocks.recorder import read_record

    scenario = quick_scenario(tmp_path)
    assert main(["demo", str(scenario), "-o", str(tmp_path / "bad"), "--fly", "--lose", "uuv9@50%"]) == 2
    err = capsys.readouterr().err
    assert "--lose: 'uuv9@50%': expected NAME@WHEN" in err and not (tmp_path / "bad").exists()
    out = tmp_path / "out"
    assert main(["demo", str(scenario), "-o", str(out), "--fly", "--time-scale", "40000", "--quiet"]) == 0
    assert "detection points searched" in capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == {"plan", "fleet.toml", "run.jsonl", "report.json", "report.png",
                                             "report.html", "record"}
    assert "[operations]" in (out / "fleet.toml").read_text()
    sp = load_search_plan(out / "plan")
    reached = [(r["lon"], r["lat"]) for f in (out / "record").glob("*.jsonl") for r in read_record(f)
               if r["kind"] == "reached"]
    xy = sp.frame.lonlat_to_xy_array(np.array(reached))
    nearest = np.min(np.hypot(xy[:, None, 0] - sp.points[None, :, 0], xy[:, None, 1] - sp.points[None, :, 1]), axis=0)
    assert np.all(nearest < 1e-3)  # every detection point was flown to
    report = json.loads((out / "report.json").read_text())
    assert report["complete"]
    # the log and the report name the plan folder where it is now, not the run's temporary folder
    started = json.loads((out / "run.jsonl").read_text().splitlines()[0])
    assert Path(report["plan_dir"]) == Path(started["plan_dir"]) == out / "plan", (report["plan_dir"], started)

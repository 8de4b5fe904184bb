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

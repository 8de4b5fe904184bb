"""What dispatch reports agrees with the plan files: item counts, and which vehicles were uploaded.

- Mission items are counted as the .plan file (and summary.json, and ``dispatch download``)
  holds them; the ArduPilot home at seq 0 is said separately, as what went on the wire.
- A failed upload says its mission failed or was not sent; it claims no items.
- A plan only partly covered by the fleet file is exit 1, unless ``--only`` names the part.
"""

from __future__ import annotations

import json

import numpy as np
from dispatch_helpers import holds_plan, make_mission
from test_dispatch_cli import write_fleet, write_plan_dir

from dispatch import upload_fleet
from dispatch.cli import main
from missionplan.files import read_mission
from sitl_mocks import Faults, MockFleet


def test_upload_download_and_plan_file_count_alike(tmp_path, capsys):
    rng = np.random.default_rng(21)
    names = ["uuv1", "uuv2"]
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {n: make_mission(69, rng) for n in names})
    in_file = {n: len(read_mission(plan_dir / f"{n}.plan").items) for n in names}
    assert set(in_file.values()) == {69}
    with MockFleet(n=2, seed=5) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, names)
        report = tmp_path / "report.json"
        assert main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--report", str(report)]) == 0
        out = capsys.readouterr().out
        for n, mock in zip(names, mocks.vehicles):
            assert len(mock.mission_items(0)) == 70  # what the vehicle holds: home at seq 0 and the 69
            line = next(x for x in out.splitlines() if x.startswith(f"{n} "))
            assert f"ok - 69 mission items verified (+ home at seq 0: 70 on the wire)," in line
        for v in json.loads(report.read_text())["vehicles"]:
            assert (v["mission_items"], v["wire_items"], v["mission"], v["verified"]) == (69, 70, "verified", True)
        assert main(["download", "--fleet", str(fleet), "-o", str(tmp_path / "dl")]) == 0
        lines = capsys.readouterr().out.splitlines()
        assert [x.split(",")[0] for x in lines] == [f"{n}: 69 mission items" for n in names]


def test_a_failed_upload_claims_no_items(tmp_path, capsys):
    rng = np.random.default_rng(22)
    names = ["uuv1", "uuv2", "uuv3"]
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {n: make_mission(30, rng) for n in names})
    faults = {1: Faults(refuse=1), 2: Faults(silent=True)}  # MAV_MISSION_ERROR; no heartbeat at all
    with MockFleet(n=3, seed=6, per_vehicle_faults=faults) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, names)
        report = tmp_path / "report.json"
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--timeout", "0.5",
                   "--heartbeat-timeout", "1", "--report", str(report)])
        out = capsys.readouterr().out
        assert rc == 1
        lines = {x.split()[0]: x for x in out.splitlines()}
        assert "ok - 30 mission items verified" in lines["uuv1"]
        assert "FAILED - mission of 30 items failed," in lines["uuv2"]
        assert "FAILED - mission of 30 items not sent," in lines["uuv3"] and "no heartbeat" in lines["uuv3"]
        data = {v["name"]: v for v in json.loads(report.read_text())["vehicles"]}
        assert [(data[n]["mission"], data[n]["verified"]) for n in names] == [
            ("verified", True), ("failed", False), ("not sent", False)]


def test_a_partial_fleet_fails_unless_only_names_the_part(tmp_path, capsys):
    rng = np.random.default_rng(23)
    plan = {n: make_mission(20, rng) for n in ("uuv1", "uuv2", "uuv3")}
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, plan)
    with MockFleet(n=2, seed=7) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, ["uuv1", "uuv2"])  # uuv3 of the plan has no entry
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet"])
        out, err = capsys.readouterr()
        assert rc == 1 and "all 2 vehicles verified" not in out
        assert err == (f"dispatch: 1 of 3 vehicles of the plan not verified: uuv3 is in the plan but not in {fleet}: "
                       "not uploaded (to upload part of the plan, name it: --only uuv1,uuv2)\n")
        assert all(holds_plan(m, plan[n]) for n, m in zip(("uuv1", "uuv2"), mocks.vehicles))  # the rest went up
        assert main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--only", "uuv1,uuv2"]) == 0
        assert "all 2 vehicles verified" in capsys.readouterr().out
        assert main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--only", "uuv1"]) == 0
        assert "all 1 vehicles verified" in capsys.readouterr().out
        report = upload_fleet(plan_dir, fleet, timeout=0.5)  # the Python API says the same
        assert report.skipped == ("uuv3",) and not report.ok and not report.failed()

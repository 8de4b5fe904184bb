"""The dispatch command end to end: plan folder -> upload -> report -> download -> clear -> ping."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from dispatch.cli import main
from dispatch_helpers import holds_plan, make_mission
from missionplan.files import read_mission, write_plan, write_wpl
from sitl_mocks import Faults, MockFleet


def write_plan_dir(path, missions):
    path.mkdir()
    vehicles = []
    for name, m in missions.items():
        write_plan(m, path / f"{name}.plan")
        write_wpl(m, path / f"{name}.waypoints")
        vehicles.append({"name": name, "files": {"plan": f"{name}.plan", "waypoints": f"{name}.waypoints"}})
    (path / "summary.json").write_text(json.dumps({"vehicles": vehicles}))


def write_fleet(path, mocks, names):
    lines = ["[gcs]", "system_id = 250"]
    for name, v in zip(names, mocks.vehicles):
        lines += [f"[vehicles.{name}]", f'connection = "{v.connection}"', f"system_id = {v.system_id}"]
    path.write_text("\n".join(lines) + "\n")


def test_upload_download_clear_ping(tmp_path, capsys):
    rng = np.random.default_rng(12)
    names = ["uuv1", "uuv2", "uuv3"]
    missions = {n: make_mission(80, rng, fence=n == "uuv1", rally=1 if n == "uuv2" else 0) for n in names}
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, missions)
    with MockFleet(n=3, seed=9) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, names)
        report = tmp_path / "report.json"
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--report", str(report), "--adaptive"])
        out, err = capsys.readouterr()
        assert rc == 0, out + err
        assert "all 3 vehicles verified" in out and "uuv1: mission upload" in err  # progress per vehicle
        data = json.loads(report.read_text())
        assert data["ok"] and [v["name"] for v in data["vehicles"]] == names
        for v, mock in zip(data["vehicles"], mocks.vehicles):
            assert v["verified"] and (v["mission_items"], v["wire_items"]) == (80, 81) and v["bytes_sent"] > 0 and v["seconds"] > 0
            assert isinstance(v["retries"], int)
            # the file round trip (.plan) and the upload agree with the mock's own store
            assert holds_plan(mock, read_mission(plan_dir / f"{v['name']}.plan"))

        dl = tmp_path / "dl"
        assert main(["download", "--fleet", str(fleet), "-o", str(dl), "--quiet"]) == 0
        for name in names:
            back = read_mission(dl / f"{name}.plan")
            sent = missions[name]
            assert len(back.items) == len(sent.items)
            for a, b in zip(back.items, sent.items):
                assert a.command == b.command
                if int(b.frame) != 2:
                    assert round(a.x * 1e7) == round(b.x * 1e7) and round(a.y * 1e7) == round(b.y * 1e7)
                    assert abs(a.z - b.z) <= 0.011
            assert [p.vertices for p in back.fence_polygons] == [
                tuple((round(la, 7), round(lo, 7)) for la, lo in p.vertices) for p in sent.fence_polygons]
            assert len(back.rally_points) == len(sent.rally_points)
            wpl = read_mission(dl / f"{name}.waypoints")
            assert len(wpl.items) == len(sent.items)
        capsys.readouterr()

        assert main(["clear", "--fleet", str(fleet)]) == 0
        assert "cleared" in capsys.readouterr().out
        for mock in mocks.vehicles:
            assert len(mock.mission_items(0)) <= 1  # ArduPilot keeps only home
            assert mock.mission_items(1) == []

        assert main(["ping", "--fleet", str(fleet), "--wait", "1"]) == 0
        out = capsys.readouterr().out
        assert out.count("MAV_AUTOPILOT_ARDUPILOTMEGA") == 3 and "MAV_TYPE_SUBMARINE" in out


def test_failures_exit_1_and_name_each_vehicle(tmp_path, capsys):
    rng = np.random.default_rng(13)
    names = ["uuv1", "uuv2"]
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {n: make_mission(30, rng) for n in names})
    with MockFleet(n=2, seed=2, per_vehicle_faults={1: Faults(refuse=1)}) as mocks:
        fleet = tmp_path / "fleet.toml"
        write_fleet(fleet, mocks, names)
        rc = main(["upload", str(plan_dir), "--fleet", str(fleet), "--quiet", "--timeout", "0.5"])
        out, err = capsys.readouterr()
        assert rc == 1
        assert "uuv1 (system id 1) ok" in out
        assert "1 of 2 vehicles of the plan not verified: uuv2: mission upload: vehicle answered MAV_MISSION_ERROR" in err


def test_user_mistakes_exit_2(tmp_path, capsys):
    rng = np.random.default_rng(14)
    plan_dir = tmp_path / "out"
    write_plan_dir(plan_dir, {"uuv1": make_mission(10, rng)})
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv7]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 7\n')
    report = tmp_path / "r.json"
    assert main(["upload", str(plan_dir), "--fleet", str(fleet), "--report", str(report)]) == 2
    err = capsys.readouterr().err
    assert "vehicles.uuv7" in err and "no vehicle uuv7" in err and err.count("\n") == 1
    assert not report.exists()  # nothing half-written
    fleet.write_text('[vehicles.uuv1]\nconnection = "udp:127.0.0.1:9"\nsystem_id = 1\n')
    assert main(["upload", str(plan_dir), "--fleet", str(fleet)]) == 2
    assert main(["upload", str(tmp_path / "missing"), "--fleet", str(fleet)]) == 2


def test_python_dash_m_entry_point():
    proc = subprocess.run([sys.executable, "-m", "dispatch", "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "upload" in proc.stdout and "ping" in proc.stdout

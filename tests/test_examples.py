"""Every examples/*.py runs (as a user would run it, in its own process) and does what its docstring says.

Scripts that plan honour MISSIONPLAN_QUICK=1 (fewer GA generations).  They run side by side, in a
scratch working folder, each writing into its own output folder; a script this file does not know
yet is still run, without arguments, and must exit 0 and print something.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))
TIMEOUT_S = 180


def start(script: str, args: list[str], cwd: Path) -> subprocess.Popen:
    # PYTHONPATH: the checkout under test, as for the rest of the suite (a script's own folder comes
    # first on its path, not the checkout); so the scripts also share the numba kernels the suite has
    # compiled instead of compiling them four times at once for an installed copy.
    path = os.pathsep.join(p for p in (str(EXAMPLES.parent), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "MISSIONPLAN_QUICK": "1", "MPLBACKEND": "Agg", "PYTHONPATH": path}
    return subprocess.Popen([sys.executable, str(EXAMPLES / script), *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def finish(proc: subprocess.Popen, script: str) -> str:
    try:
        out, err = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"{script} did not finish within {TIMEOUT_S} s")
    assert proc.returncode == 0, f"{script} exited {proc.returncode}:\n{err[-3000:]}"
    assert "Traceback" not in err
    return out


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """script -> (stdout, its output folder); the planning scripts run in parallel, then the reader."""
    work = tmp_path_factory.mktemp("examples")
    args = {
        "plan_and_inspect.py": [str(EXAMPLES / "rectangular.toml"), str(work / "rectangular")],
        "replan_after_dropout.py": [str(work / "dropout")],
        "fleet_in_python.py": [str(work / "gulf")],
        "mock_fleet.py": ["--vehicles", "3", "--items", "40"],
    }
    later = {"read_exported_files.py": [str(work / "gulf")]}
    procs = {s: start(s, args.get(s, []), work) for s in SCRIPTS if s not in later}
    try:
        out = {s: (finish(p, s), Path(args[s][-1]) if s in args else None) for s, p in procs.items()}
        for s, a in later.items():
            if s in SCRIPTS:
                procs[s] = start(s, a, work)
                out[s] = (finish(procs[s], s), Path(a[-1]))
    finally:  # one script failing must not leave the others running
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
    return out


# what each example's test below checks it does (a new example needs a test here before it passes)
CHECKED = {
    "plan_and_inspect.py": "test_plan_and_inspect_prints_what_it_wrote",
    "replan_after_dropout.py": "test_replan_after_dropout_plans_without_the_lost_vehicle",
    "fleet_in_python.py": "test_fleet_in_python_writes_ardusub_and_px4_missions",
    "read_exported_files.py": "test_read_exported_files_reads_every_vehicle_and_writes_geojson",
    "mock_fleet.py": "test_mock_fleet_uploads_and_every_mock_holds_every_item",
}


@pytest.mark.parametrize("script", SCRIPTS)
def test_example_runs_has_a_docstring_and_a_test_of_what_it_shows(runs, script):
    text = (EXAMPLES / script).read_text()
    assert re.match(r'^"""\S', text), f"{script} starts without a docstring saying what it shows"
    assert script in runs  # it ran and exited 0 (see finish)
    assert script in CHECKED and callable(globals().get(CHECKED[script])), \
        f"{script} has no test in this file of what its docstring says it does"


def test_plan_and_inspect_prints_what_it_wrote(runs):
    stdout, folder = runs["plan_and_inspect.py"]
    s = summary(folder)
    assert [v["name"] for v in s["vehicles"]] == ["uuv1", "uuv2", "uuv3", "uuv4"]
    for v in s["vehicles"]:
        (line,) = [ln for ln in stdout.splitlines() if ln.startswith(v["name"] + " ")]
        assert f"{v['path_nmi']:.1f} nmi" in line and f"{v['mission_time_h']:.2f} h" in line
        assert f"{v['detection_points']} points" in line
    assert (folder / "plan.png").is_file() and (folder / "convergence.png").is_file()
    assert "verified complete" in stdout


def test_replan_after_dropout_plans_without_the_lost_vehicle(runs):
    stdout, folder = runs["replan_after_dropout.py"]
    lost = re.search(r"^(\S+) \((\S+)\) drops out", stdout, re.M)
    assert lost, stdout
    names = [v["name"] for v in summary(folder)["vehicles"]]
    assert len(names) == 3 and lost[1] not in names and not (folder / f"{lost[1]}.plan").exists()
    assert "before 4 vehicles" in stdout and "after  3 vehicles" in stdout
    # the class that lost a vehicle still serves all of its water: same points, fewer vehicles
    points = int(re.search(r"now visits? the (\d+) points", stdout)[1])
    assert points == sum(v["detection_points"] for v in summary(folder)["vehicles"] if v["class"] == lost[2])


def test_fleet_in_python_writes_ardusub_and_px4_missions(runs):
    _, folder = runs["fleet_in_python.py"]
    s = summary(folder)
    firmware = {v["name"]: v["firmware"] for v in s["vehicles"]}
    assert firmware == {"sub1": "ardupilot", "sub2": "ardupilot", "boat1": "px4", "boat2": "px4"}
    for name, fw in firmware.items():
        mission = json.loads((folder / f"{name}.plan").read_text())["mission"]
        assert mission["firmwareType"] == {"ardupilot": 3, "px4": 12}[fw]
        assert mission["items"][-1]["command"] == 20  # closed routes end with return-to-launch


def test_read_exported_files_reads_every_vehicle_and_writes_geojson(runs):
    """The printed length is the geodesic length of the .waypoints (recomputed here with pymavlink and
    pyproj), close to summary.json's; the GeoJSON copy holds that track, the fence and the rally point."""
    from pymavlink import mavwp
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    stdout, folder = runs["read_exported_files.py"]
    s = summary(folder)
    for v in s["vehicles"]:
        (line,) = [ln for ln in stdout.splitlines() if ln.startswith(v["name"] + ":")]
        length = float(re.search(r"([\d.]+) nmi of waypoints", line)[1])
        loader = mavwp.MAVWPLoader()
        loader.load(str(folder / v["files"]["waypoints"]))
        wps = [loader.wp(i) for i in range(loader.count())]
        track = [(wps[0].y, wps[0].x)] + [(w.y, w.x) for w in wps[1:] if w.frame != 2 and (w.x or w.y)]
        lon, lat = zip(*track)
        geodesic = geod.line_length(lon, lat) / 1852.0
        assert abs(length - geodesic) <= 0.05 + 1e-9  # printed to 0.1 nmi
        # the gulf lies within 55 nmi of its origin, where the local frame stretches by < (55/3420)^2/6
        assert geodesic - 5e-4 <= v["path_nmi"] <= geodesic * (1 + 5e-5) + 5e-4
        seq0 = "NAV_WAYPOINT" if v["firmware"] == "ardupilot" else "DO_CHANGE_SPEED"
        assert line.endswith(f"seq 0 is {seq0}")
        doc = json.loads((folder.with_name(folder.name + "-geojson") / f"{v['name']}.geojson").read_text())
        kinds = [f["properties"]["kind"] for f in doc["features"]]
        (route,) = [f for f in doc["features"] if f["properties"]["kind"] == "route"]
        assert np.allclose(route["geometry"]["coordinates"], track, rtol=0, atol=1e-7)
        plan = json.loads((folder / v["files"]["plan"]).read_text())
        fence = plan["geoFence"]
        assert kinds.count("fence") == len(fence["polygons"]) + len(fence["circles"]) > 0
        rally = [f["geometry"]["coordinates"] for f in doc["features"] if f["properties"]["kind"] == "rally"]
        assert len(rally) == len(plan["rallyPoints"]["points"]) > 0
        assert np.allclose(rally, [[p[1], p[0]] for p in plan["rallyPoints"]["points"]], rtol=0, atol=1e-9)
    written = {f for v in s["vehicles"] for f in v["files"].values()}
    assert {p.name for p in folder.iterdir()} == {"summary.json", "plan.geojson", "items.json", "plan.png", "plan.html",
                                                  "convergence.png"} | written


def test_mock_fleet_uploads_and_every_mock_holds_every_item(runs):
    """3 vehicles x 40 items: what the mocks themselves counted and hold, as the script prints it."""
    stdout, _ = runs["mock_fleet.py"]
    received = int(re.search(r"items received (\d+)", stdout)[1])
    m = re.search(r"3 vehicles x 40 items \((\w+), loss 0\.0\): (\d+)/3 accepted .* fewest items held (\d+)", stdout)
    assert m, stdout
    assert int(m[2]) == 3 and int(m[3]) == 40  # every vehicle acknowledged and holds all 40
    assert received >= 3 * 40

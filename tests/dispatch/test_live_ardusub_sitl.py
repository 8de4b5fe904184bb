"""Optional: ``dispatch run --arm`` from the command line against two real ArduSub SITL instances.

Skipped unless ``ARDUSUB_SITL`` names an ``ardusub`` binary built for ArduPilot's ``sitl`` board
(its ``sub.parm`` is found in the binary's tree, or named by ``ARDUPILOT_DEFAULTS``); CI has none.
The instances run at ``--speedup 10`` (about two minutes of wall time here), every process is
stopped on the way out and the run is bounded by ``--max-time`` and a subprocess timeout.

What is checked comes from the vehicles themselves, heard on their second link by a listener of
our own (not dispatch's): each vehicle's GLOBAL_POSITION_INT track passing within 5 m of every
detection point of its plan, the items it reported reached (while armed) where they should be,
the vehicles never disarmed by ArduSub's GCS failsafe during the run, and the run's own word
(exit status 0, a complete report) agreeing with that.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from dispatch import Fleet, VehicleLink
from dispatch.demo import fleet_toml
from missionplan import plan
from missionplan.searchplan import load_search_plan

from ardusub_sitl import GS_SYSTEM_ID, Listener, SitlFleet, judge, scenario_for, sitl_paths, track_visits

PATHS = sitl_paths()
pytestmark = pytest.mark.skipif(PATHS is None, reason="no ArduSub SITL: set ARDUSUB_SITL to build/sitl/bin/ardusub")

SPEEDUP = 10.0
MAX_TIME_S = 300  # the run's own bound (wall seconds); the subprocess is killed a minute later
# thresholds in wall seconds for vehicles at about ten times real time
OPERATIONS = "silence_s = 5.0\nstall_s = 60.0\nstall_distance_m = 5.0\nmode_s = 5.0\n"


def test_dispatch_run_arm_against_two_ardusub_sitl_instances(tmp_path):
    plan_dir = tmp_path / "plan"
    plan(scenario_for(2, size_nmi=0.25, radius_nmi=0.08), seed=1).write(plan_dir, plots=False)
    search = load_search_plan(plan_dir)
    start = search.frame.to_latlon(*search.vehicles[0].start)
    with SitlFleet(*PATHS, 2, speedup=SPEEDUP, home=start, folder=tmp_path / "sitl") as sitl:
        fleet = Fleet(tuple(VehicleLink(v.name, sitl.connection(i), i + 1) for i, v in enumerate(search.vehicles)),
                      gcs_system_id=GS_SYSTEM_ID)
        fleet_file = tmp_path / "fleet.toml"
        fleet_file.write_text(fleet_toml(fleet) + "\n[operations]\n" + OPERATIONS)
        conns = {i + 1: f"udpin:127.0.0.1:{port}" for i, port in enumerate(sitl.listen_ports)}
        with Listener(conns) as listener:
            done = subprocess.run(
                [sys.executable, "-m", "dispatch.cli", "run", str(plan_dir), "--fleet", str(fleet_file), "--arm",
                 "--log", str(tmp_path / "run.jsonl"), "--report", str(tmp_path / "report.json"),
                 "--max-time", str(MAX_TIME_S), "--boot-wait", "120", "--adaptive", "--quiet"],
                capture_output=True, text=True, timeout=MAX_TIME_S + 60)
            wall_minus_monotonic = time.time() - time.monotonic()
        died = sitl.exited()
    assert not died, f"SITL instance(s) ended by themselves: {died}"
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith(f"{search.n_points} of {search.n_points} detection points searched")
    report = json.loads((tmp_path / "report.json").read_text())
    events = [json.loads(line) for line in (tmp_path / "run.jsonl").read_text().splitlines()]
    assert events[-1]["event"] == "run_ended" and events[-1]["complete"]
    # our heartbeat stops with the run (the report is drawn after it): the vehicles say so, later
    ended = events[-1]["t"] - wall_minus_monotonic
    assert report["complete"] and all(v["status"] != "lost" for v in report["vehicles"])

    # what the vehicles said, on their own link: where they went (a disarmed sub does not move) ...
    visits = track_visits(search, listener.heard)
    for vehicle, sid in zip(search.vehicles, sorted(listener.heard)):
        assert all(sid in visits.get(p, ()) for p in vehicle.points), (vehicle.name, visits)
    assert set(visits) == set(range(search.n_points))
    # ... and what they reported reached (ArduSub at --speedup 10 was seen to leave out a
    # MISSION_ITEM_REACHED on both links: dispatch then goes by MISSION_CURRENT)
    coverage, twice, never = judge(search, listener.heard)
    assert twice == [] and len(never) <= 1 and coverage > 0.8, (coverage, twice, never)
    for sid, heard in sorted(listener.heard.items()):
        during = [(round(t - ended, 1), text) for t, text in heard.texts if t < ended]
        (tmp_path / f"statustext-{sid}.txt").write_text("".join(f"{t:8.1f}  {text}\n" for t, text in during))
        # our heartbeat kept up with its clock: no GCS failsafe, no disarming while the run lasted
        bad = [(t, text) for t, text in during if "heartbeat lost" in text or "Disarming" in text]
        assert not bad, (sid, bad)

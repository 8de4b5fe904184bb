"""Time to plan 100 vehicles and upload their missions concurrently to 100 mock vehicles.

    python benchmarks/fleet100.py                       # examples/fleet100.toml
    python benchmarks/fleet100.py --scenario S.toml --repeat 3

Plans the scenario (as ``missionplan plan`` does; the stages' seconds from the plan itself), then
serves one mock vehicle per planned vehicle in this process, all on one event loop on 127.0.0.1
(flavour from the vehicle's class, home at its start: ``dispatch.demo.demo_fleet``), and runs
``dispatch upload PLAN --fleet FLEET`` as a child process, the command a user runs, which
uploads every mission, geofence and rally set concurrently and verifies each by read-back.
After each upload it compares what every mock holds with the plan, item for item, outside
dispatch's own verification.  Prints the load average: the cores are shared with other work.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default=str(ROOT / "examples" / "fleet100.toml"))
    ap.add_argument("--repeat", type=int, default=3, help="uploads of the same plan (default 3; the median is shown)")
    args = ap.parse_args()

    from dispatch.demo import _held_matches_plan, demo_fleet, fleet_toml
    from missionplan import load_scenario, plan
    from missionplan.routing import prepare_routing

    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    scenario = load_scenario(args.scenario)
    prepare_routing(scenario.planner)  # the first run after an install compiles: not part of the figure
    t = time.perf_counter()
    result = plan(scenario)
    plan_s = time.perf_counter() - t
    classes = {}
    for vp in result.vehicles:
        classes[vp.vehicle.vehicle_class.name] = classes.get(vp.vehicle.vehicle_class.name, 0) + 1
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        t = time.perf_counter()
        with demo_fleet(result, out) as (folder, mocks, fleet):
            write_s = time.perf_counter() - t
            (folder / "fleet.toml").write_text(fleet_toml(fleet))
            missions = {vp.name: vp.mission for vp in result.vehicles}
            runs = []
            for k in range(args.repeat):
                report = folder / f"report-{k}.json"
                t = time.perf_counter()
                proc = subprocess.run([sys.executable, "-m", "dispatch", "upload", str(folder / "plan"), "--fleet",
                                       str(folder / "fleet.toml"), "--report", str(report)],
                                      capture_output=True, text=True, timeout=600)
                wall = time.perf_counter() - t
                doc = json.loads(report.read_text()) if report.exists() else {"vehicles": []}
                held = sum(_held_matches_plan(mocks[name], missions[name]) for name in missions)
                verified = sum(1 for v in doc["vehicles"] if v.get("verified"))
                retries = sum(v.get("retries", 0) for v in doc["vehicles"])
                runs.append((wall, doc.get("seconds", float("nan")), verified, held, retries, proc.returncode))
                print(f"  upload {k + 1}: exit {proc.returncode}, {verified} verified, {held} mocks hold the plan, "
                      f"{wall:.1f} s", file=sys.stderr)
    items = sum(len(vp.mission.items) for vp in result.vehicles)
    s = result.seconds
    print(f"\n{len(result.vehicles)} vehicles ({', '.join(f'{n} {c}' for c, n in classes.items())}), "
          f"{len(result.layout.points)} detection points, {items} mission items in all")
    print("| step | seconds |")
    print("|---|---|")
    print(f"| plan (layout {s['layout']:.1f}, routing {s['routing']:.1f}, missions {s['missions']:.1f}) | "
          f"{plan_s:.1f} |")
    print(f"| write the files and start the {len(mocks)} mocks | {write_s:.1f} |")
    walls = [r[0] for r in runs]
    inner = [r[1] for r in runs]
    print(f"| `dispatch upload` of {len(result.vehicles)} vehicles, verified (median of {len(runs)}; command's own "
          f"figure {statistics.median(inner):.1f}) | {statistics.median(walls):.1f} |")
    ok = all(r[2] == r[3] == len(result.vehicles) and r[5] == 0 for r in runs)
    print(f"\nevery upload: all {len(result.vehicles)} verified and held: {'yes' if ok else 'NO'}; "
          f"retries {', '.join(str(r[4]) for r in runs)}; load average {os.getloadavg()[0]:.1f} at the end")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

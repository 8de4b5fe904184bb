"""summary.json's path lengths against the geodesic length of the exported waypoints, per vehicle.

    python benchmarks/path_vs_geodesic.py [--generations 60] [examples/irregular.toml ...]

Plans each example (with a short GA unless ``--generations 0`` keeps the file's setting: the
lengths' agreement does not depend on how good the routes are), writes the files, and reads each
vehicle's .waypoints back with pymavlink.  The geodesic length (pyproj, WGS84) runs from home
through every positioned waypoint, and back home after an RTL.  ``path_nmi`` is measured in the
scenario's local frame (azimuthal equidistant around its origin), which stretches lengths across
the frame by c / sin(c) - 1, about (d / R)^2 / 6 at distance d from the origin: "bound" is that
stretch at the vehicle's farthest waypoint.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from pymavlink import mavwp
from pyproj import Geod

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from missionplan import load_scenario, plan  # noqa: E402

EXAMPLES = [ROOT / "examples" / f"{name}.toml" for name in ("circular", "rectangular", "irregular")]
GEOD = Geod(ellps="WGS84")
NMI = 1852.0
R_MIN_M = 6335439.0  # the least radius of curvature on WGS84


def track(path: Path) -> np.ndarray:
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    wps = [loader.wp(i) for i in range(loader.count())]
    pts = [(wps[0].y, wps[0].x)] + [(w.y, w.x) for w in wps[1:] if w.frame != 2 and (w.x or w.y)]
    if wps[-1].command == 20:  # RETURN_TO_LAUNCH
        pts.append(pts[0])
    return np.array(pts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path, default=EXAMPLES)
    ap.add_argument("--generations", type=int, default=60, help="GA generations (0: the scenario's own)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print(f"{'example':<12} {'vehicle':<8} {'path_nmi':>10} {'geodesic':>10} {'difference':>11} "
          f"{'farthest':>9} {'bound':>8}")
    worst = 0.0
    for scenario_path in args.scenarios:
        scenario = load_scenario(scenario_path)
        if args.generations:
            scenario = replace(scenario, planner=replace(scenario.planner, generations=args.generations))
        with tempfile.TemporaryDirectory(prefix="path_vs_geodesic.") as tmp:
            folder = plan(scenario, seed=args.seed).write(Path(tmp) / scenario.name, plots=False)
            summary = json.loads((folder / "summary.json").read_text())
            for v in summary["vehicles"]:
                pts = track(folder / v["files"]["waypoints"])
                geo = GEOD.line_length(pts[:, 0], pts[:, 1]) / NMI
                o = scenario.origin
                _, _, far_m = GEOD.inv(np.full(len(pts), o.lon), np.full(len(pts), o.lat), pts[:, 0], pts[:, 1])
                c = far_m.max() / R_MIN_M
                bound = c / math.sin(c) - 1.0 if c > 0 else 0.0
                diff = (v["path_nmi"] - geo) / geo
                worst = max(worst, diff)
                print(f"{scenario.name:<12} {v['name']:<8} {v['path_nmi']:>10.3f} {geo:>10.3f} {100 * diff:>+10.4f}% "
                      f"{far_m.max() / NMI:>6.0f} nmi {100 * bound:>7.4f}%")
    print(f"largest difference: {100 * worst:+.4f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

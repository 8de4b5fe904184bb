"""A vehicle lost at 25%, 50% and 75% of the mission: the longest remaining mission time when the
remaining search is re-planned, when the whole search is re-planned from scratch, and when nothing
is done, side by side on the three examples; then the time a 300-point re-plan takes.

    python benchmarks/replan_after_loss.py [--examples circular,rectangular,irregular] [--repeat 3]

The fleet flies its plan (every vehicle at its speed, holding the dwell at each detection point);
at the loss, the vehicle with the longest planned mission stops.  Each survivor is taken from
where it is: its new route begins at the waypoint it is heading for, after the travel (and hold)
that leaves, with the endurance it has left -- as ``dispatch run`` does.
- re-plan: the points not yet searched (the lost vehicle's and every survivor's) shared among the
  survivors, :func:`missionplan.replan.replan_remaining` (the default policy of ``dispatch run``);
- from scratch: the same router and settings given every detection point again, as a ground
  station that does not know what has been searched would (the whole search re-planned);
- nothing: the survivors fly on with their own plans; the lost vehicle's points stay unsearched.
Times are mission hours from the loss on.  "h" columns are the longest remaining mission.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from missionplan import load_scenario, plan  # noqa: E402
from missionplan.replan import ReplanRequest, Survivor, replan_remaining  # noqa: E402
from missionplan.searchplan import SearchPlan  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FRACTIONS = (0.25, 0.50, 0.75)


def flown(vp, t_h: float):
    """Where vehicle ``vp`` is ``t_h`` hours into its plan: (points reached, next vertex, position,
    distance travelled, whether the next vertex is a point it has reached and holds at)."""
    cls = vp.vehicle.vehicle_class
    path, kinds = np.asarray(vp.route.path_xy), vp.route.kinds
    order = iter(vp.route.order)
    clock, travelled, reached = 0.0, 0.0, []
    for j in range(1, len(path)):
        leg = float(np.linalg.norm(path[j] - path[j - 1]))
        dt = leg / cls.speed_kn
        if clock + dt > t_h:
            frac = (t_h - clock) / dt if dt > 0 else 0.0
            here = path[j - 1] + frac * (path[j] - path[j - 1])
            return reached, j, here, travelled + frac * leg, False
        clock += dt
        travelled += leg
        if kinds[j] == "detection":
            reached.append(int(next(order)))
            clock += cls.dwell_s / 3600.0
            if clock > t_h:
                return reached, j, path[j], travelled, True
    return reached, len(path) - 1, path[-1], travelled, True


def situation(result, sp: SearchPlan, lost: str, t_h: float):
    """The survivors and the searched points at the loss."""
    searched, survivors, committed, nothing = set(), [], set(), 0.0
    for vp in result.vehicles:
        reached, nxt, here, travelled, holding = flown(vp, t_h)
        searched |= set(reached)
        if vp.name == lost:
            continue
        cls = vp.vehicle.vehicle_class
        nothing = max(nothing, max(0.0, vp.route.time_h - t_h))
        start = tuple(float(c) for c in vp.route.path_xy[nxt])
        lead = 0.0 if holding else math.dist(here, start)
        if not holding and vp.route.kinds[nxt] == "detection":
            lead += cls.dwell_s / 3600.0 * cls.speed_kn
            committed.add(int(vp.route.order[sum(1 for k in vp.route.kinds[:nxt] if k == "detection")]))
        survivors.append(Survivor(vp.name, cls.name, start, lead, max(0.0, cls.endurance_nmi - travelled - lead)))
    return searched, committed, survivors, nothing


def timed(request, repeat):
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = replan_remaining(request)
        runs.append(time.perf_counter() - t0)
    return res, statistics.median(runs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", default="circular,rectangular,irregular")
    ap.add_argument("--repeat", type=int, default=1, help="re-plans timed per case (median)")
    args = ap.parse_args(argv)
    print("| example | loss at | points left | re-plan: h | (s) | from scratch: h | nothing: h | nothing leaves |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.examples.split(","):
        scenario = load_scenario(EXAMPLES / f"{name}.toml")
        result = plan(scenario)
        sp = SearchPlan.from_plan(result)
        lost = max(result.vehicles, key=lambda v: v.mission_time_h).name
        longest = result.longest_mission_time_h
        for f in FRACTIONS:
            t_h = f * longest
            searched, committed, survivors, nothing = situation(result, sp, lost, t_h)
            left = tuple(p for p in range(sp.n_points) if p not in searched)
            pool = tuple(p for p in left if p not in committed)
            lost_left = sorted(set(sp.vehicle(lost).points) - searched)
            re, seconds = timed(ReplanRequest(sp, tuple(survivors), pool, seed=1), args.repeat)
            everything = tuple(p for p in range(sp.n_points) if p not in committed)
            scratch = replan_remaining(ReplanRequest(sp, tuple(survivors), everything, seed=1))
            assert sorted(p for r in re.routes for p in r.points) == sorted(pool) and not re.unassigned
            water = 1.0 - sp.covered_fraction([p for p in range(sp.n_points) if p not in lost_left])
            print(f"| {name} ({lost} lost of {len(result.vehicles)}) | {f:.0%} ({t_h:.1f} h) | {len(left)} "
                  f"| **{re.longest_h:.1f}** | {seconds:.2f} | {scratch.longest_h:.1f} | {nothing:.1f} "
                  f"| {len(lost_left)} points, {water:.1%} of the water |", flush=True)

    # the size the issue names: 300 points left for 3 survivors
    scenario = load_scenario(EXAMPLES / "irregular.toml")
    scenario = replace(scenario, planner=replace(scenario.planner, layout="paper"))
    result = plan(scenario)
    sp = SearchPlan.from_plan(result)
    lost = result.vehicles[0].name
    t_h = 0.0
    while True:  # the earliest loss that leaves exactly 300 (or fewer) points
        searched, committed, survivors, _ = situation(result, sp, lost, t_h)
        pool = tuple(p for p in range(sp.n_points) if p not in searched and p not in committed)
        if len(pool) <= 300:
            break
        t_h += 0.25
    pool = pool[:300]
    res, seconds = timed(ReplanRequest(sp, tuple(survivors), pool, seed=1), max(3, args.repeat))
    print(f"\nre-planning {len(pool)} points over {len(survivors)} survivors (irregular, paper layout of "
          f"{sp.n_points} points, loss at {t_h:.2f} h): {seconds:.2f} s (median of {max(3, args.repeat)}), "
          f"longest remaining {res.longest_h:.1f} h")
    return 0


if __name__ == "__main__":
    sys.exit(main())

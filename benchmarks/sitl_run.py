"""``dispatch run --arm`` against real ArduSub SITL instances, one vehicle lost mid-mission, and the
same run against the ArduPilot mocks, side by side.

    ARDUSUB_SITL=/path/to/ardupilot/build/sitl/bin/ardusub \\
        python benchmarks/sitl_run.py [--vehicles 3] [--speedup 10] [--no-mocks] [--keep DIR]

The SITL is not part of this project: build ArduPilot's ``ardusub`` for the ``sitl`` board yourself
(``./waf configure --board sitl && ./waf sub``) and point ``ARDUSUB_SITL`` at
``build/sitl/bin/ardusub`` (or pass ``--sitl``); its defaults file is that tree's
``Tools/autotest/default_params/sub.parm`` unless ``ARDUPILOT_DEFAULTS`` (``--defaults``) names
another.  Nothing is downloaded or built here.

What it does:
- plans a small scenario (0.6 x 0.6 nmi of open water at sea level, three or four submarines,
  detection radius 0.1 nmi, 1 m/s: ArduSub's default WPNAV_SPEED) whose origin is the SITL's home;
- starts one ``ardusub`` per vehicle (``--speedup``, wiped eeprom, home at the scenario's start,
  SERIAL0 to the ground station on a ``udpin`` port, SERIAL1 to an independent listener), each in
  its own temporary folder; every instance is stopped on the way out, whatever happens;
- runs :class:`dispatch.live.FleetOperation` with ``arm=True`` (what ``dispatch run --arm`` runs):
  upload and verify by read-back, arm, MISSION_START, follow;
- stops the SITL process of the vehicle with the most points once it has reached half of them:
  the run must notice the silence, re-plan its unsearched points among the survivors, upload the
  continuations while they run and send them on (DO_SET_MISSION_CURRENT);
- once the continuations are verified, restarts the ground station (``--resume`` from its log) with
  a gap of ``--gs-down`` seconds, shorter than ArduSub's GCS failsafe (5 s of the vehicle's time);
- judges the coverage from what the vehicles themselves reported on their second link
  (GLOBAL_POSITION_INT where each MISSION_ITEM_REACHED came, while armed): the share of a dense
  grid over the water within the detection radius of such a position, and the detection points
  reached by more than one vehicle;
- then the same against ArduPilot mock vehicles (``sitl_mocks``, submarines with arming required,
  AUTO refused for 45 simulated seconds after boot, the 5 s GCS failsafe and a simulated clock, at
  the same time scale, the same vehicle lost at the same share of its points), and prints both
  side by side with what differed.

Times are wall-clock seconds on this machine.  The SITL's battery is given 100 Ah (BATT_CAPACITY):
the default 3.3 Ah empties in about a quarter of an hour of simulated driving, and a ground station
that believes the battery gives such a vehicle no endurance for a re-plan.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "dispatch"))  # the SITL processes and the listener, shared with its test

from ardusub_sitl import GS_SYSTEM_ID, Listener, SitlFleet, judge, scenario_for, sitl_paths  # noqa: E402
from dispatch import Fleet, VehicleLink  # noqa: E402
from dispatch.live import FleetOperation, LiveView, OperationSettings  # noqa: E402
from dispatch.live.events import (MissionSwitched, ReplanFinished, ReplanStarted, StartResult,  # noqa: E402
                                  StatusChanged, UploadFinished, UploadStarted)
from missionplan import plan  # noqa: E402
from missionplan.searchplan import load_search_plan  # noqa: E402

RUN_LIMIT_S = 1500.0  # wall seconds: a run that has not ended by then is stopped


# --- one run ---------------------------------------------------------------------------------------

@dataclass
class Figures:
    label: str
    complete: bool = False
    end_reason: str = ""
    upload_s: list = field(default_factory=list)  # first upload and read-back, per vehicle
    upload_retries: int = 0
    started_after_s: float | None = None  # from the run's start until every vehicle was started
    not_ready: list = field(default_factory=list)  # "not ready to start" notes
    starts_refused: list = field(default_factory=list)
    lost: list = field(default_factory=list)  # (vehicle, reason)
    detect_s: float | None = None  # from stopping the vehicle to its being declared lost
    replan_s: list = field(default_factory=list)  # (points, seconds)
    continuation_s: list = field(default_factory=list)  # continuation uploads (read-back included)
    switch_after_s: float | None = None  # from the re-plan's result until every survivor was sent on
    failsafes: int = 0  # "heartbeat lost" (ArduSub's GCS failsafe) while the run lasted, all vehicles
    run_s: float = 0.0
    believed: float = 0.0  # the ground station's share of points searched
    coverage: float = 0.0  # judged from the vehicles' own reports
    twice: list = field(default_factory=list)
    never: list = field(default_factory=list)
    speedup: float | None = None
    first_current: dict = field(default_factory=dict)
    texts: dict = field(default_factory=dict)  # STATUSTEXT -> times seen (all vehicles)
    battery_end: dict = field(default_factory=dict)


def _events(op: FleetOperation, fig: Figures, state: dict, on_event) -> None:
    for e in op:
        on_event(e)
        state["events"].append(e)


def fly(label: str, plan_dir: Path, fleet: Fleet, listener: Listener, lose, *, settings: OperationSettings,
        gs_down_s: float, log: Path, quiet: bool, policy=None) -> Figures:
    """One lose-one-vehicle run: ``lose(name)`` stops that vehicle (its SITL process, or a mock going silent)."""
    search = load_search_plan(plan_dir)
    fig = Figures(label)
    victim = max(search.vehicles, key=lambda v: (len(v.points), v.name)).name
    half = math.ceil(len(search.vehicle(victim).points) / 2)
    t0 = time.monotonic()
    st = dict(reached=0, killed=None, replan_done=None, pending=set(), restart=False, started=set(),
              resumed_at=None, replan_versions=set())
    names = [v.name for v in search.vehicles]

    def on_event(e) -> None:
        now = time.monotonic()
        if isinstance(e, UploadStarted) and e.replan is not None:
            st["replan_versions"].add((e.vehicle, e.version))
            st["pending"].add(e.vehicle)
        elif isinstance(e, UploadFinished):
            if (e.vehicle, e.version) in st["replan_versions"]:
                if e.ok:
                    fig.continuation_s.append(e.seconds)
            elif e.version == 1 and e.reason == "" and st["resumed_at"] is None:
                fig.upload_s.append(e.seconds)
                fig.upload_retries += e.retries
        elif isinstance(e, StartResult):
            if e.ok:
                st["started"].add(e.vehicle)
                if len(st["started"]) == len(names):
                    fig.started_after_s = now - t0
            else:
                fig.starts_refused.append((e.vehicle, e.reason))
        elif isinstance(e, StatusChanged):
            if e.reason.startswith("not ready to start"):
                fig.not_ready.append((e.vehicle, e.reason))
            if e.status == "lost":
                fig.lost.append((e.vehicle, e.reason))
                if e.vehicle == victim and st["killed"] is not None and fig.detect_s is None:
                    fig.detect_s = now - st["killed"]
        elif isinstance(e, ReplanStarted):
            st["replan_points"] = e.remaining
        elif isinstance(e, ReplanFinished) and e.ok:
            fig.replan_s.append((st.get("replan_points", 0), e.seconds))
            st["replan_done"] = now
        elif isinstance(e, MissionSwitched) and st["replan_done"] is not None and fig.switch_after_s is None:
            st["pending"].discard(e.vehicle)
            if not st["pending"]:
                fig.switch_after_s = now - st["replan_done"]
                st["restart"] = True
        if getattr(e, "kind", "") == "reached" and e.vehicle == victim and e.point is not None:
            st["reached"] += 1
            if st["reached"] >= half and st["killed"] is None:
                st["killed"] = time.monotonic()
                lose(victim)

    view = None if quiet else LiveView(sys.stderr)
    kw = dict(settings=settings, policy=policy, timeout=1.5, retries=5, adaptive=True, boot_wait=120.0,
              max_seconds=RUN_LIMIT_S, seed=1)
    op = FleetOperation(plan_dir, fleet, arm=True, log=log, view=view, **kw)
    op.open()
    ended = None
    try:
        while op.ended is None:
            for e in op.poll(0.05):
                on_event(e)
            if st["restart"] and gs_down_s >= 0:
                # the ground station restarts: the next one is made ready first, so the vehicles go
                # without our heartbeat only for gs_down_s (ArduSub disarms after 5 s of its time)
                st["restart"] = False
                nxt = FleetOperation(plan_dir, fleet, arm=True, resume=log, view=view, **kw)
                op.stop("ground station restart (benchmark)")
                for e in op.poll(0.0):
                    on_event(e)
                op.close()
                time.sleep(gs_down_s)
                st["resumed_at"] = time.monotonic()
                op = nxt
                op.open()
        ended = op.ended
        report = op.report()
    finally:
        op.close()
    ended_at = time.monotonic()
    fig.run_s = ended_at - t0
    fig.complete = bool(ended and ended.complete)
    fig.end_reason = ended.reason if ended else "not ended"
    fig.believed = report.searched / report.points if report.points else 1.0
    fig.coverage, fig.twice, fig.never = judge(search, listener.heard)
    fig.speedup = listener.effective_speedup()
    for sid, h in listener.heard.items():
        fig.first_current[sid] = h.first_current
        fig.battery_end[sid] = h.battery
        for t, text in h.texts:
            fig.texts[text] = fig.texts.get(text, 0) + 1
            fig.failsafes += t < ended_at and "heartbeat lost" in text
    return fig


def sitl_run(binary, defaults, n: int, speedup: float, folder: Path, *, gs_down_s: float, quiet: bool,
             plan_dir: Path, settings: OperationSettings) -> Figures:
    search = load_search_plan(plan_dir)
    start = search.frame.to_latlon(*search.vehicles[0].start)
    with SitlFleet(binary, defaults, n, speedup=speedup, home=start, folder=folder / "sitl") as sitl:
        fleet = Fleet(tuple(VehicleLink(v.name, sitl.connection(i), i + 1) for i, v in enumerate(search.vehicles)),
                      gcs_system_id=GS_SYSTEM_ID)
        index = {v.name: i for i, v in enumerate(search.vehicles)}
        conns = {i + 1: f"udpin:127.0.0.1:{sitl.listen_ports[i]}" for i in range(n)}
        with Listener(conns) as listener:
            fig = fly("ArduSub SITL", plan_dir, fleet, listener, lambda name: sitl.kill(index[name]),
                      settings=settings, gs_down_s=gs_down_s, log=folder / "sitl-run.jsonl", quiet=quiet)
        died = sitl.exited()
        if died:
            fig.end_reason += "; SITL instance(s) ended by themselves: " + ", ".join(f"{i} ({rc})" for i, rc in died)
    return fig


def mock_run(n: int, scale: float, folder: Path, *, gs_down_s: float, quiet: bool, plan_dir: Path,
             settings: OperationSettings) -> Figures:
    from missionplan.units import knots_to_mps
    from sitl_mocks import MockVehicle
    from sitl_mocks.loop import EventLoop

    search = load_search_plan(plan_dir)
    loop = EventLoop("sitl-bench-mocks")
    loop.start()
    mocks = []
    try:
        for i, v in enumerate(search.vehicles):
            lat, lon = search.frame.to_latlon(*v.start)
            mocks.append(MockVehicle(system_id=i + 1, port=0, home=(float(lat), float(lon), 0.0), time_scale=scale,
                                     loop=loop, arming_required=True, seed=i, stray_item_errors=True,
                                     heartbeat_period_s=1.0 / scale,
                                     cruise_speed_mps=knots_to_mps(v.vehicle_class.speed_kn),
                                     gcs_failsafe_s=5.0, sim_clock=True).start())
        fleet = Fleet(tuple(VehicleLink(v.name, m.connection, m.system_id) for v, m in zip(search.vehicles, mocks)),
                      gcs_system_id=GS_SYSTEM_ID)
        index = {v.name: i for i, v in enumerate(search.vehicles)}
        with Listener({m.system_id: m.connection for m in mocks}) as listener:
            fig = fly("mocks", plan_dir, fleet, listener, lambda name: mocks[index[name]].flight_event("lose"),
                      settings=settings, gs_down_s=gs_down_s, log=folder / "mock-run.jsonl", quiet=quiet)
    finally:
        for m in mocks:
            m.stop()
        loop.stop()
    return fig


# --- the table -------------------------------------------------------------------------------------

def _s(x, fmt="{:.2f}") -> str:
    return "-" if x is None else fmt.format(x)


def rows(figs: list[Figures]) -> list[tuple[str, list[str]]]:
    def col(f):
        return {
            "run ended": ("complete" if f.complete else "incomplete") + f" ({f.end_reason})",
            "upload + read-back per vehicle, s (max)": _s(max(f.upload_s) if f.upload_s else None),
            "upload retries": str(f.upload_retries),
            "every vehicle started after, s": _s(f.started_after_s, "{:.1f}"),
            "'not ready to start' notes": str(len(f.not_ready)),
            "vehicles lost": ", ".join(v for v, _ in f.lost) or "-",
            "loss detected after, s": _s(f.detect_s),
            "re-plan (points: s)": ", ".join(f"{p}: {s:.2f}" for p, s in f.replan_s) or "-",
            "continuation upload + read-back, s (max)": _s(max(f.continuation_s) if f.continuation_s else None),
            "survivors sent on after the re-plan, s": _s(f.switch_after_s),
            "GCS failsafes while it ran": str(f.failsafes),
            "run, s": _s(f.run_s, "{:.0f}"),
            "vehicle clock / wall clock": _s(f.speedup, "{:.1f}"),
            "points searched (ground station)": f"{100 * f.believed:.1f}%",
            "water covered (vehicles' reports)": f"{100 * f.coverage:.1f}%",
            "points reached by two vehicles": str(len(f.twice)),
            "points never reached": str(len(f.never)),
            "first MISSION_CURRENT seq running": ", ".join(str(v) for v in f.first_current.values()),
            "battery at the end, %": ", ".join("-" if v is None else str(v) for v in f.battery_end.values()),
        }
    cols = [col(f) for f in figs]
    return [(k, [c[k] for c in cols]) for k in cols[0]]


def print_table(figs: list[Figures]) -> None:
    table = rows(figs)
    w0 = max(len(k) for k, _ in table)
    widths = [max(len(f.label), *(len(v[i]) for _, v in table)) for i, f in enumerate(figs)]
    print(f"{'':<{w0}}  " + "  ".join(f"{f.label:<{w}}" for f, w in zip(figs, widths)))
    for k, vals in table:
        print(f"{k:<{w0}}  " + "  ".join(f"{v:<{w}}" for v, w in zip(vals, widths)))


def print_differences(sitl: Figures, mocks: Figures | None) -> None:
    """STATUSTEXT only one side sent, and the figures that disagree."""
    print("\nSTATUSTEXT from the SITL vehicles (times seen, all vehicles):")
    for text, count in sorted(sitl.texts.items(), key=lambda kv: -kv[1])[:25]:
        print(f"  {count:4d}  {text}")
    if mocks is None:
        return
    only = sorted(set(sitl.texts) - set(mocks.texts))
    print(f"\n{len(only)} texts the SITL sent and the mocks did not; the mocks sent "
          f"{len(set(mocks.texts) - set(sitl.texts))} the SITL did not: "
          + "; ".join(sorted(set(mocks.texts) - set(sitl.texts))[:10]))
    for k, (a, b) in ((k, v) for k, v in rows([sitl, mocks])):
        if a != b and not k.endswith(", s") and "s (max)" not in k and k not in ("run, s",):
            print(f"  differs: {k}: SITL {a}; mocks {b}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sitl", help="the ardusub SITL binary (default $ARDUSUB_SITL)")
    ap.add_argument("--defaults", help="its defaults file, sub.parm (default $ARDUPILOT_DEFAULTS, else the one "
                                        "of the binary's ArduPilot tree)")
    ap.add_argument("--vehicles", type=int, default=3, help="SITL instances / vehicles (2-6, default 3)")
    ap.add_argument("--speedup", type=float, default=10.0, help="SITL --speedup, and the mocks' time scale (default 10)")
    ap.add_argument("--gs-down", type=float, default=0.2,
                    help="seconds between the ground station's stop and its --resume (default 0.2; -1: no restart)")
    ap.add_argument("--no-mocks", action="store_true", help="the SITL run only")
    ap.add_argument("--keep", metavar="DIR", help="keep the plan, logs and SITL folders here")
    ap.add_argument("--quiet", action="store_true", help="no live view on stderr")
    args = ap.parse_args(argv)
    paths = sitl_paths(args.sitl, args.defaults)
    if paths is None:
        print("sitl_run: no ardusub SITL: set ARDUSUB_SITL (or --sitl) to ArduPilot's build/sitl/bin/ardusub, and "
              "ARDUPILOT_DEFAULTS (or --defaults) to Tools/autotest/default_params/sub.parm if it is not in that tree",
              file=sys.stderr)
        return 2
    if not 2 <= args.vehicles <= 6 or not 1 <= args.speedup <= 50:
        print("sitl_run: --vehicles must be 2..6 and --speedup 1..50", file=sys.stderr)
        return 2
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="sitl-run-"))
    folder.mkdir(parents=True, exist_ok=True)
    # thresholds in wall seconds, for vehicles at about --speedup times real time
    settings = OperationSettings(silence_s=3.0, stall_s=max(10.0, 600.0 / args.speedup), stall_distance_m=5.0,
                                 mode_s=max(2.0, 30.0 / args.speedup))
    try:
        t = time.perf_counter()
        plan_dir = folder / "plan"
        plan(scenario_for(args.vehicles), seed=1).write(plan_dir, plots=False)
        search = load_search_plan(plan_dir)
        print(f"planned {search.n_points} detection points for {args.vehicles} vehicles in "
              f"{time.perf_counter() - t:.1f} s ({plan_dir})", file=sys.stderr)
        figs = [sitl_run(*paths, args.vehicles, args.speedup, folder, gs_down_s=args.gs_down,
                         quiet=args.quiet, plan_dir=plan_dir, settings=settings)]
        if not args.no_mocks:
            figs.append(mock_run(args.vehicles, args.speedup, folder, gs_down_s=args.gs_down, quiet=args.quiet,
                                 plan_dir=plan_dir, settings=settings))
        print(f"\nlose-one-vehicle run, {args.vehicles} vehicles, {search.n_points} detection points, "
              f"speedup {args.speedup:g}, ground station down {args.gs_down:g} s at its restart")
        print_table(figs)
        print_differences(figs[0], figs[1] if len(figs) > 1 else None)
        return 0 if all(f.complete for f in figs) else 1
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())

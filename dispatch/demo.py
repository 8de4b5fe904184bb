"""The whole main job for a user with no vehicles: plan, write files, upload to a mock fleet, verify.

``dispatch demo SCENARIO -o OUT`` plans the scenario (as ``missionplan plan``
does) into OUT/plan, starts one mock vehicle per planned vehicle on loopback
(flavour and MAV_TYPE from the vehicle's class, home at its start), uploads
every mission, fence and rally set concurrently, verifies each by read-back,
and prints a table.  OUT also gets fleet.toml (the fleet file that reached the
mocks) and upload-report.json (as ``dispatch upload --report`` writes it);
the whole folder appears at once when the demo ends.  The mocks come from :mod:`sitl_mocks`, an implementation
of the vehicle side independent of this package; after the upload the demo
also compares what each mock holds with the plan, outside dispatch's own
verification.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from missionplan.atomic import atomic_output_dir, check_replaceable_dir
from missionplan.mission import MissionType, wire_items
from missionplan.pipeline import is_plan_output_file, plan
from missionplan.scenario import load_scenario
from missionplan.units import knots_to_mps

from .fleet import Fleet, VehicleLink
from .runner import _stderr_progress, upload_fleet

FLAVOURS = {"ardupilot": "ardupilot", "px4": "px4"}
PLAN_DIR, FLEET_FILE, REPORT_FILE = "plan", "fleet.toml", "upload-report.json"


def _is_demo_output_file(rel: str) -> bool:
    if rel in (FLEET_FILE, REPORT_FILE):
        return True
    head, _, tail = rel.partition("/")
    return head == PLAN_DIR and is_plan_output_file(tail)


def fleet_toml(fleet: Fleet) -> str:
    """The fleet file that reaches these vehicles (written beside the plan, for reference)."""
    lines = ["# Written by `dispatch demo`: the mock vehicles it started (gone when it ended).",
             "[gcs]", f"system_id = {fleet.gcs_system_id}", ""]
    for link in fleet.vehicles:
        lines += [f"[vehicles.{link.name}]", f'connection = "{link.connection}"', f"system_id = {link.system_id}", ""]
    return "\n".join(lines)


def _held_matches_plan(mock, mission) -> bool:
    """What the mock holds has the plan's commands and coordinates, item for item (home at seq 0 aside)."""
    sent = wire_items(mission, MissionType.MISSION)
    held = mock.mission_items(MissionType.MISSION)
    if len(held) != len(sent):
        return False
    first = 1 if mission.has_home_item else 0
    return all(
        h["command"] == s.command and abs(h["x"] - s.x) <= 1 and abs(h["y"] - s.y) <= 1
        for h, s in zip(held[first:], sent[first:])
    )


@contextlib.contextmanager
def demo_fleet(result, out: Path, *, loss: float = 0.0, record: str | None = None, quiet: bool = True, **options):
    """The demo's output folder, built beside ``out`` and swapped in at the end, with the plan
    written to it, and one mock vehicle per planned vehicle (system ids 1, 2, ... in plan order;
    flavour and MAV_TYPE from its class, home at its start; ``options`` go to each) on one loop,
    recording what they fly in the folder's ``record`` subfolder if one is named.  Unless
    ``quiet``, writing the plan says so on stderr.
    Yields ``(folder, {name: MockVehicle}, Fleet)``."""
    from sitl_mocks import Faults, MockVehicle
    from sitl_mocks.loop import EventLoop

    faults = Faults(loss_up=loss, loss_down=loss) if loss else None
    loop = EventLoop(name="demo-fleet")
    loop.start()
    with contextlib.ExitStack() as stack:
        stack.callback(loop.stop)
        tmp = stack.enter_context(atomic_output_dir(out))
        result.write(tmp / PLAN_DIR, quiet=quiet)
        mocks = {}
        for i, vp in enumerate(result.vehicles):
            cls = vp.vehicle.vehicle_class
            if vp.mission is None:  # idle in the plan: it waits at its start
                lon, lat = result.scenario.frame.xy_to_lonlat_array(vp.route.path_xy[:1])[0]
            else:
                lat, lon = vp.mission.home[:2] if vp.mission.home else (0.0, 0.0)
            # its own cruise speed is the class's: ArduSub drives at WPNAV_SPEED, not at a mission's DO_CHANGE_SPEED
            mock = MockVehicle(system_id=i + 1, port=0, flavour=FLAVOURS[cls.firmware], mav_type=cls.mav_type,
                               faults=faults, seed=result.seed + i, home=(lat, lon, 0.0), loop=loop,
                               record_dir=tmp / record if record else None,
                               cruise_speed_mps=knots_to_mps(cls.speed_kn), **options)
            stack.enter_context(mock)
            mocks[vp.name] = mock
        yield tmp, mocks, Fleet(tuple(VehicleLink(name, m.connection, m.system_id) for name, m in mocks.items()))


def run_demo(scenario_path: str | Path, out_dir: str | Path, *, seed: int | None = None, quiet: bool = False,
             backend: str = "pymavlink", loss: float = 0.0, timeout: float = 1.5, retries: int = 10,
             adaptive: bool = True) -> int:
    """Returns the exit status: 0 when every vehicle is verified.

    The links are adaptive (timeouts from measured round trips) with 10 retries, as the README
    advises for lossy links; ``dispatch upload`` keeps QGroundControl's fixed 1.5 s and 5 retries.
    """
    scenario = load_scenario(scenario_path)
    out = Path(out_dir)
    check_replaceable_dir(out, what="a demo output", allowed=_is_demo_output_file)
    result = plan(scenario, seed=seed, quiet=quiet)
    with demo_fleet(result, out, loss=loss, quiet=quiet) as (tmp, mocks, fleet):
        (tmp / FLEET_FILE).write_text(fleet_toml(fleet))
        missions = {vp.name: vp.mission for vp in result.vehicles}
        report = upload_fleet(missions, fleet, backend=backend, timeout=timeout, retries=retries,
                              adaptive=adaptive and backend == "pymavlink", progress=_stderr_progress(quiet))
        held_ok = {name: _held_matches_plan(mocks[name], missions[name]) for name in missions}
        (tmp / REPORT_FILE).write_text(report.to_json())

    by_name = report.by_name()
    print(f"\nplan written to {out / PLAN_DIR} ({len(result.layout.points)} detection points, longest path "
          f"{result.longest_path_nmi:.1f} nmi); uploaded to {len(mocks)} mock vehicles on 127.0.0.1:")
    # "mission items" as the .plan files and summary.json count them (ArduPilot gets its home on top)
    header = f"{'vehicle':<10} {'system id':>9} {'firmware':<9} {'points':>6} {'mission items':>13} {'fence':>6} " \
             f"{'rally':>6} {'retries':>7} {'seconds':>8}  verified"
    print(header)
    print("-" * len(header))
    for vp in result.vehicles:
        r = by_name[vp.name]
        verdict = "yes" if (r.ok and r.verified and held_ok[vp.name]) else f"NO: {r.reason or 'mock holds other items'}"
        print(f"{vp.name:<10} {r.system_id:>9} {vp.vehicle.vehicle_class.firmware:<9} {vp.detection_points:>6} "
              f"{r.mission_items:>13} {r.fence_items:>6} {r.rally_items:>6} {r.retries:>7} {r.seconds:>8.2f}  "
              f"{verdict}")
    ok = report.ok and all(held_ok.values())
    print(f"{'all vehicles verified' if ok else 'SOME VEHICLES FAILED'} in {report.seconds:.2f} s "
          f"(backend {report.backend}{f', {loss:.0%} loss each way' if loss else ''})")
    return 0 if ok else 1

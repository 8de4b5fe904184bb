"""``dispatch demo SCENARIO -o OUT --fly [--lose uuv2@50%] ...``: the live operation against a mock fleet.

Plans the scenario (OUT/plan), starts one mock vehicle per planned vehicle on loopback (its firmware,
home at its start, arming required, flying in scaled time, recording what it flies in OUT/record),
and runs ``dispatch run --arm`` against them (OUT/fleet.toml, with the [operations] table used; the
log OUT/run.jsonl; the report OUT/report.json and its maps OUT/report.png and OUT/report.html).  ``--lose``,
``--stall``, ``--fail`` and ``--return`` take ``NAME@WHEN``, WHEN a share of that vehicle's planned
mission (``50%``) or a mission time (``40h``, ``90m``, ``3600``).  By default time runs so that the
longest mission takes about 20 seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

from missionplan.atomic import check_replaceable_dir
from missionplan.errors import UserInputError
from missionplan.pipeline import is_plan_output_file, plan
from missionplan.scenario import load_scenario

from ..demo import FLEET_FILE, PLAN_DIR, demo_fleet, fleet_toml
from .engine import FleetOperation
from .settings import OperationSettings
from .view import LiveView

RECORD_DIR, LOG_FILE, REPORT_FILE = "record", "run.jsonl", "report.json"
DEMO_SECONDS = 20.0  # how long the longest mission takes by default
# Thresholds for a demo at thousands of times real time (the fleet-file defaults are for real time).
DEMO_SETTINGS = OperationSettings(silence_s=3.0, stall_s=5.0, mode_s=3.0)


def _is_output_file(rel: str) -> bool:
    if rel in (FLEET_FILE, LOG_FILE, REPORT_FILE, "report.png", "report.html"):
        return True
    head, _, tail = rel.partition("/")
    if head == RECORD_DIR:
        return "/" not in tail and tail.startswith("vehicle-") and tail.endswith(".jsonl")
    return head == PLAN_DIR and is_plan_output_file(tail)


def parse_flight(kind: str, text: str, mission_s: dict[str, float]) -> tuple[str, str, float]:
    """``NAME@WHEN`` -> (kind, name, mission seconds)."""
    name, sep, when = text.partition("@")
    key = f"--{kind}"
    if not sep or name not in mission_s:
        known = ", ".join(mission_s)
        raise UserInputError(f"{text!r}: expected NAME@WHEN with NAME one of {known}", key=key)
    from sitl_mocks.schedule import parse_seconds  # the mocks' own reading of a time (40h, 90m, 3600)

    when = when.strip().lower()
    try:
        at = float(when[:-1]) / 100.0 * mission_s[name] if when.endswith("%") else parse_seconds(when)
    except ValueError:
        raise UserInputError(f"{text!r}: WHEN must be a share of the mission (50%) or a time (40h, 90m, 3600)",
                             key=key) from None
    if not at >= 0:
        raise UserInputError(f"{text!r}: WHEN must not be negative", key=key)
    return kind, name, at


def run_flying_demo(scenario_path: str | Path, out_dir: str | Path, *, flights=(), seed: int | None = None,
                    quiet: bool = False, loss: float = 0.0, time_scale: float | None = None,
                    noise_m: float = 0.0, stand_ins: bool = True) -> int:
    """``flights``: (kind, "NAME@WHEN") pairs; ``stand_ins``: as FleetOperation's.  Returns the exit
    status (0: every point searched)."""
    from sitl_mocks.schedule import FlightEvent

    scenario = load_scenario(scenario_path)
    out = Path(out_dir)
    check_replaceable_dir(out, what="a demo output", allowed=_is_output_file)
    for kind, text in flights:  # a mistake is told before the planning, not after
        parse_flight(kind, text, {v.name: 1.0 for v in scenario.vehicles})
    result = plan(scenario, seed=seed, quiet=quiet)
    mission_s = {vp.name: vp.mission_time_h * 3600.0 for vp in result.vehicles}
    system_id = {vp.name: i + 1 for i, vp in enumerate(result.vehicles)}
    events = [parse_flight(kind, text, mission_s) for kind, text in flights]
    schedule = [FlightEvent(kind, system_id[name], at) for kind, name, at in events]
    scale = time_scale or max(1.0, max(mission_s.values()) / DEMO_SECONDS)
    with demo_fleet(result, out, loss=loss, quiet=quiet, time_scale=scale, arming_required=True, schedule=schedule,
                    position_noise_m=noise_m, record=RECORD_DIR) as (tmp, mocks, fleet):
        s = DEMO_SETTINGS
        (tmp / FLEET_FILE).write_text(fleet_toml(fleet) + "\n[operations]  # for a mock fleet at "
                                      f"{scale:.0f} times real time\nsilence_s = {s.silence_s:g}\n"
                                      f"stall_s = {s.stall_s:g}\nmode_s = {s.mode_s:g}\n")
        if not quiet:
            plans = ", ".join(f"{kind} {name} at {at / 3600:.1f} h" for kind, name, at in events) or "no faults"
            print(f"flying {len(mocks)} mock vehicles at {scale:.0f} times real time ({plans})", file=sys.stderr)
        op = FleetOperation(tmp / PLAN_DIR, fleet, settings=DEMO_SETTINGS, arm=True, log=tmp / LOG_FILE,
                            timeout=1.5, retries=10, adaptive=True, seed=result.seed,
                            view=None if quiet else LiveView(sys.stderr), plan_label=out / PLAN_DIR,
                            stand_ins=stand_ins)
        report = op.run()
        op.write_report(tmp / REPORT_FILE)
    for line in report.lines():
        print(line)
    print(f"log {out / LOG_FILE}, report {out / REPORT_FILE}, maps {out / 'report.png'} and {out / 'report.html'}, "
          f"what the mocks flew in {out / RECORD_DIR}")
    return 0 if report.complete else 1

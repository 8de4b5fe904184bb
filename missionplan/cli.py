"""The ``missionplan`` command: a thin layer over the Python API.

Each subcommand is a function ``cmd_<name>(args) -> int`` registered in
:func:`build_parser`.  A user's mistake (:class:`UserInputError`) prints one
line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import sys
from dataclasses import replace

from .errors import MissionPlanError, UserInputError


def cmd_validate(args: argparse.Namespace) -> int:
    from .preflight import preflight
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    pre = preflight(scenario)  # every refusal plan would meet before routing, met here
    print(pre.scenario.summary())
    print("\n".join(pre.lines()))
    from .reach import check_reach, reach_summary

    # the free water's pieces and pockets; water no vehicle can search is an error here unless
    # planner.min_coverage allows leaving it out
    for line in reach_summary(pre.scenario, check_reach(pre.scenario, pre.regions)):
        print(line)
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from .executors import executor_for
    from .pipeline import IDLE_NOTE, check_output_dir, plan
    from .scenario import load_scenario, with_restarts

    scenario = load_scenario(args.scenario)
    if args.restarts is not None:
        scenario = replace(scenario, planner=with_restarts(scenario.planner, args.restarts))
    check_output_dir(args.output)  # before the planning, not after it
    with executor_for(args.scheduler) as executor:  # an unreachable scheduler fails here, before the work
        result = plan(scenario, seed=args.seed, quiet=args.quiet, executor=executor)
    out = result.write(args.output, plots=not args.no_plots, quiet=args.quiet)
    # The results go to stdout with or without --quiet, which silences the progress on stderr only.
    print(f"{'vehicle':<12} {'class':<10} {'points':>6} {'path nmi':>9} {'time h':>7}  files")
    for v in result.vehicles:
        print(f"{v.name:<12} {v.vehicle.vehicle_class.name:<10} {v.detection_points:>6} {v.path_nmi:>9.1f} "
              f"{v.mission_time_h:>7.2f}  {IDLE_NOTE if v.idle else out / (v.name + '.plan')}")
    print(f"longest path {result.longest_path_nmi:.1f} nmi, total {result.total_path_nmi:.1f} nmi; "
          f"wrote {out}")
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    from .atomic import check_output_file
    from .files import convert_mission, read_mission, write_mission
    from .mission import Autopilot

    check_output_file(args.output)
    mission = read_mission(args.input)
    firmware = None if args.firmware is None else Autopilot[args.firmware.upper()]
    mission, notes = convert_mission(mission, args.input, args.output, firmware=firmware,
                                     vehicle_type=args.vehicle_type, cruise_speed_mps=args.cruise_speed)
    write_mission(mission, args.output)  # atomic: a failure leaves no file behind
    for line in notes:  # what the target format cannot hold, or what was assumed for it
        print(f"missionplan: note: {line}", file=sys.stderr)
    print(f"{args.input} -> {args.output}: {len(mission.items)} mission items")
    return 0


def _vehicle_type(text: str) -> int:
    """--vehicle-type: a scenario's vehicle_type name or a MAV_TYPE number."""
    from .errors import spelling_hint
    from .scenario import VEHICLE_TYPES

    if text.isdigit() and int(text) <= 255:
        return int(text)
    if text in VEHICLE_TYPES:
        return VEHICLE_TYPES[text]
    raise argparse.ArgumentTypeError(f"unknown vehicle type {text!r}{spelling_hint(text, VEHICLE_TYPES)}: a MAV_TYPE "
                                     f"number or one of {', '.join(VEHICLE_TYPES)}")


def _speed(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a speed > 0 in m/s, got {text!r}")
    return value


def cmd_layout(args: argparse.Namespace) -> int:
    from .atomic import atomic_output_dir, check_replaceable_dir
    from .layout import make_layout
    from .layout.export import write_layout_files
    from .preflight import preflight
    from .progress import note
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    check_replaceable_dir(args.output, what="a layout output", marker="layout.geojson",
                          allowed=lambda rel: rel in ("layout.geojson", "layout.png", "layout.html"))
    pre = preflight(scenario, routing=False)
    scenario = pre.scenario
    for text in pre.notes:
        note(f"note: {text}", quiet=False)
    note(f"laying out detection points for {scenario.name} ...", quiet=args.quiet)
    layout = make_layout(scenario, args.method, seed=args.seed, spacing=args.spacing, regions=pre.regions)
    with atomic_output_dir(args.output) as tmp:
        write_layout_files(tmp, scenario, layout)
    for vc, n in layout.counts().items():
        radius = float(layout.radius[layout.indices_of(vc)[0]])
        print(f"{vc:<5} {n:>5} points  r = {radius:g} nmi  coverage {100 * layout.coverage.per_class[vc]:.2f}%")
    print(f"total {len(layout)} points ({layout.method}, {layout.seconds:.2f} s); {layout.coverage}; wrote {args.output}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="missionplan",
        description="Plan full-coverage search missions for heterogeneous UUV fleets.",
    )
    from .executors import add_scheduler_argument

    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check a scenario file and summarise it")
    p.add_argument("scenario", help="scenario TOML file")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("plan", help="plan a scenario and write mission files for every vehicle")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("-o", "--output", required=True, help="output folder (replaced atomically)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--no-plots", action="store_true", help="skip the maps (plan.png, plan.html, convergence.png)")
    p.add_argument("--restarts", type=int, default=None, metavar="N",
                   help="independent starts of the router, the best kept (default: the scenario's planner.restarts, 1)")
    add_scheduler_argument(p, "the router's starts")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("layout", help="lay out detection points, prove coverage, write layout.geojson/.png/.html")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("-o", "--output", required=True, help="output folder (replaced atomically)")
    p.add_argument("--method", choices=("default", "paper", "baseline"), default=None,
                   help="layout method (default: the scenario's planner.layout)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--spacing", type=float, default=None,
                   help="structured layout spacing in (0, 1]: 1 = fewest points, lower = fewer rows, shorter path")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_layout)

    p = sub.add_parser("convert", help="convert a mission file between .plan, .waypoints/.txt and .geojson")
    p.add_argument("input", help="mission file to read (.plan, .waypoints or .txt)")
    p.add_argument("output", help="file to write (.plan, .waypoints, .txt or .geojson), by extension")
    p.add_argument("--firmware", choices=("ardupilot", "px4"), default=None,
                   help="the firmware the mission is for (.plan firmwareType; a WPL file says none: ardupilot)")
    p.add_argument("--vehicle-type", type=_vehicle_type, default=None, metavar="TYPE",
                   help="submarine, surface_boat, ground_rover, generic or a MAV_TYPE number (.plan vehicleType; "
                        "a WPL file says none: generic)")
    p.add_argument("--cruise-speed", type=_speed, default=None, metavar="M/S",
                   help=".plan cruiseSpeed and hoverSpeed in m/s (a WPL file says none: its first "
                        "DO_CHANGE_SPEED, else QGroundControl's 15)")
    p.set_defaults(func=cmd_convert)

    from .bench.cli import add_parser as add_bench_parser  # the bench's options live with the bench

    add_bench_parser(sub)

    from .routing.standalone import add_route_parser  # the router on its own: CSV in, JSON out

    add_route_parser(sub)

    return parser


# Exit status when stdout's reader has gone (``missionplan validate x | head -1``): what a shell
# reports for a process ended by SIGPIPE, as ``yes | head -1`` does.
EXIT_STDOUT_CLOSED = 128 + 13


def stdout_closed() -> int:
    """Quiet exit after a BrokenPipeError on stdout: no traceback, and no second one at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush of stdout must not fail again
        os.close(devnull)
    except (OSError, ValueError, io.UnsupportedOperation):  # stdout is no file (a test's capture)
        pass
    return EXIT_STDOUT_CLOSED


def run_command(prog: str, parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    """Parses ``argv`` and runs the chosen ``func``; a user's mistake is one line and exit 2.

    Shared by the ``missionplan`` and ``dispatch`` commands.
    """
    try:
        try:
            args = parser.parse_args(argv)  # inside: --help into a closed pipe fails the same way
            return int(args.func(args) or 0)
        finally:
            sys.stdout.flush()  # here, not at exit (after --help too): a reader that has gone shows below
    except BrokenPipeError:
        return stdout_closed()
    except UserInputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except MissionPlanError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def main(argv: list[str] | None = None) -> int:
    return run_command("missionplan", build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

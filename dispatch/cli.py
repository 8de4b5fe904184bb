"""The ``dispatch`` command: upload, download, clear and ping a fleet over MAVLink.

Exit status: 0 when every vehicle did what was asked, 1 when any vehicle
failed (each one named, with its reason), 2 for a user's mistake (one line).
"""

from __future__ import annotations

import argparse
import math
import sys
from functools import partial

from missionplan.atomic import check_output_file, write_text_atomic
from missionplan.errors import UserInputError


def _names(text: str | None) -> list[str] | None:
    if not text:
        return None
    return [n.strip() for n in text.split(",") if n.strip()]


def cmd_upload(args: argparse.Namespace) -> int:
    from .fleet import load_fleet
    from .runner import _stderr_progress, upload_fleet

    fleet = load_fleet(args.fleet)
    if args.report:
        check_output_file(args.report, error=partial(UserInputError, key="--report"))  # before any vehicle is touched
    report = upload_fleet(args.plan_dir, fleet, timeout=args.timeout, retries=args.retries, adaptive=args.adaptive,
                          verify=not args.no_verify, start=args.start, backend=args.backend,
                          progress=_stderr_progress(args.quiet), only=_names(args.only),
                          heartbeat_timeout=args.heartbeat_timeout, boot_wait=args.boot_wait,
                          deadline=args.deadline)
    status = _print_upload(args, report)
    if args.report:  # after the results are out: a failure here cannot hide them
        try:
            write_text_atomic(args.report, report.to_json())
        except OSError as exc:
            print(f"dispatch: error: {args.report}: --report: cannot write: {exc.strerror or exc}", file=sys.stderr)
            return 2
    return status


def _print_upload(args: argparse.Namespace, report) -> int:
    for w in report.warnings:
        print(f"dispatch: warning: {w}", file=sys.stderr)
    for n in report.notes:
        print(f"dispatch: note: {n}", file=sys.stderr)
    for v in report.vehicles:
        print(v.line())
    done = "verified" if not args.no_verify else "uploaded"
    if report.ok:
        print(f"all {len(report.vehicles)} vehicles {done} in {report.seconds:.2f} s")
        return 0
    # A plan only partly uploaded is a failure too, unless --only said which part (then nothing is skipped).
    problems = [f"{v.name}: {v.reason}" for v in report.failed()]
    if report.skipped:
        names = ", ".join(report.skipped)
        problems.append(f"{names} {'is' if len(report.skipped) == 1 else 'are'} in the plan but not in {args.fleet}: "
                        f"not uploaded (to upload part of the plan, name it: --only "
                        f"{','.join(v.name for v in report.vehicles)})")
    total = len(report.vehicles) + len(report.skipped)
    print(f"dispatch: {len(report.failed()) + len(report.skipped)} of {total} vehicles of the plan not {done}: "
          + "; ".join(problems), file=sys.stderr)
    return 1


def cmd_download(args: argparse.Namespace) -> int:
    from .runner import _stderr_progress, download_fleet

    missions, failures = download_fleet(args.fleet, args.output, timeout=args.timeout, retries=args.retries,
                                        adaptive=args.adaptive, backend=args.backend, only=_names(args.only),
                                        heartbeat_timeout=args.heartbeat_timeout,
                                        progress=_stderr_progress(args.quiet), deadline=args.deadline)
    for name, m in missions.items():
        print(f"{name}: {len(m.items)} mission items, {sum(len(p.vertices) for p in m.fence_polygons)} fence vertices, "
              f"{len(m.rally_points)} rally points -> {args.output}/{name}.plan, {name}.waypoints")
    for name, reason in failures.items():
        print(f"dispatch: {name}: {reason}", file=sys.stderr)
    return 1 if failures else 0


def cmd_clear(args: argparse.Namespace) -> int:
    from .runner import clear_fleet

    results = clear_fleet(args.fleet, timeout=args.timeout, retries=args.retries, backend=args.backend,
                          only=_names(args.only), heartbeat_timeout=args.heartbeat_timeout, deadline=args.deadline)
    for name, reason in results.items():
        print(f"{name}: {'cleared' if not reason else 'FAILED: ' + reason}")
    return 1 if any(results.values()) else 0


def cmd_ping(args: argparse.Namespace) -> int:
    from .runner import ping_fleet

    report = ping_fleet(args.fleet, wait=args.wait, only=_names(args.only))
    for v in report.vehicles:
        print(v.line())
    for o in report.others:
        print(f"also heard: {o}")
    for w in report.warnings:
        print(f"dispatch: warning: {w}", file=sys.stderr)
    return 0 if report.ok else 1


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    flights = [(kind, text) for kind in ("lose", "stall", "fail", "return") for text in getattr(args, f"fly_{kind}")]
    if args.fly:
        from .live.demo import run_flying_demo

        return run_flying_demo(args.scenario, args.output, flights=flights, seed=args.seed, quiet=args.quiet,
                               loss=args.loss, time_scale=args.time_scale, noise_m=args.noise_m,
                               stand_ins=not args.no_stand_ins)
    if flights or args.time_scale or args.noise_m or args.no_stand_ins:
        from missionplan.errors import UserInputError

        raise UserInputError("--lose, --stall, --fail, --return, --time-scale, --noise-m and --no-stand-ins need --fly",
                             key="--fly")
    return run_demo(args.scenario, args.output, seed=args.seed, quiet=args.quiet, backend=args.backend,
                    loss=args.loss)


def _number(kind: type, check=lambda v: True, rule: str = ""):
    """The one number parser of dispatch's command line: an argparse type reading ``kind`` (float
    or int), finite, that passes ``check``, else "``rule``" in the error."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {'an integer' if kind is int else 'a number'}: {text!r}") from None
        if not math.isfinite(value):  # NaN passes no comparison's refusal, and an infinite wait never ends
            raise argparse.ArgumentTypeError(f"must be a finite number: {text!r}")
        if not check(value):
            raise argparse.ArgumentTypeError(f"{rule}: {text!r}")
        return value
    return parse


_positive = _number(float, lambda v: v > 0, "must be positive")
_loss = _number(float, lambda v: 0 <= v < 1, "must lie in [0, 1)")
_count = _number(int, lambda v: v >= 0, "must be 0 or more")
_integer = _number(int)


def _common(p: argparse.ArgumentParser, *, transfers: bool = True, progress: bool = False) -> None:
    p.add_argument("--fleet", required=True, help="fleet TOML file (vehicle name -> connection, system id)")
    p.add_argument("--only", metavar="NAME[,NAME...]",
                   help="only these vehicles of the fleet file (upload: the part of the plan to upload)")
    p.add_argument("--heartbeat-timeout", type=_positive, default=5.0, metavar="S",
                   help="how long to wait for each vehicle's heartbeat (default 5)")
    if transfers:
        p.add_argument("--timeout", type=_positive, default=1.5, metavar="S",
                       help="longest wait for each answer in seconds (default 1.5, as QGroundControl); "
                            "sooner at the link's measured pace")
        p.add_argument("--retries", type=_count, default=5, metavar="N",
                       help="timeouts in a row before a transfer fails (default 5)")
        p.add_argument("--adaptive", action="store_true",
                       help="let the wait grow beyond --timeout with measured round trips (slow radios)")
        p.add_argument("--deadline", type=_positive, default=None, metavar="S",
                       help="most seconds any one transfer may take (default: --timeout x (retries + 1 + 3 x (items + 1)))")
        p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                       help="protocol implementation (default pymavlink)")
    if progress:
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dispatch", description="Upload a fleet's missions over MAVLink, verified.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("upload", help="upload every vehicle's mission, fence and rally points, then verify")
    p.add_argument("plan_dir", metavar="OUT", help="plan folder written by `missionplan plan -o OUT`")
    _common(p, progress=True)
    p.add_argument("--no-verify", action="store_true", help="skip the read-back comparison")
    p.add_argument("--start", action="store_true", help="set the first item current and send MISSION_START")
    p.add_argument("--report", metavar="REPORT.json", help="write a JSON report")
    p.add_argument("--boot-wait", type=_count, default=0, metavar="S",
                   help="retry this many seconds while a just-booted vehicle answers NO_SPACE (default 0)")
    p.set_defaults(func=cmd_upload)

    p = sub.add_parser("download", help="save each vehicle's current mission as .plan and .waypoints")
    _common(p, progress=True)
    p.add_argument("-o", "--output", required=True, help="output folder (replaced atomically)")
    p.set_defaults(func=cmd_download)

    p = sub.add_parser("clear", help="clear mission, fence and rally points on every vehicle")
    _common(p)
    p.set_defaults(func=cmd_clear)

    p = sub.add_parser("ping", help="which vehicles answer (system id, autopilot, vehicle type)")
    _common(p, transfers=False)
    p.add_argument("--wait", type=_positive, default=3.0, metavar="S", help="listen this long (default 3)")
    p.set_defaults(func=cmd_ping)

    p = sub.add_parser("demo", help="plan a scenario, start a mock fleet on loopback, upload to it and verify")
    p.add_argument("scenario", help="scenario TOML file (for instance examples/irregular.toml)")
    p.add_argument("-o", "--output", required=True, help="plan output folder (replaced atomically)")
    p.add_argument("--seed", type=_integer, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--loss", type=_loss, default=0.0, help="packet loss each way on the mock links (default 0)")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                   help="protocol implementation for the uploads (default pymavlink)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    fly = p.add_argument_group("flying (dispatch run against the mocks: arm, follow, re-plan)")
    fly.add_argument("--fly", action="store_true", help="start the missions and follow them with `dispatch run`")
    for kind, what in (("lose", "goes silent and stops"), ("stall", "stops moving"), ("fail", "reports an emergency"),
                       ("return", "comes back after --lose")):
        fly.add_argument(f"--{kind}", dest=f"fly_{kind}", action="append", default=[], metavar="NAME@WHEN",
                         help=f"that vehicle {what} at WHEN: a share of its mission (50%%) or a time (40h)")
    fly.add_argument("--time-scale", type=_positive, metavar="S",
                     help="simulated seconds per second (default: the longest mission in about 20 s)")
    fly.add_argument("--noise-m", type=_number(float, lambda v: v >= 0, "must be 0 or more"), default=0.0, metavar="M",
                     help="noise on the reported positions, in metres (default 0)")
    fly.add_argument("--no-stand-ins", action="store_true",
                     help="as `dispatch run --no-stand-ins`: vehicles the plan leaves idle are not called in")
    p.set_defaults(func=cmd_demo)

    from .live.cli import add_run_parser

    add_run_parser(sub, _positive, _count, _integer)
    return parser


def main(argv: list[str] | None = None) -> int:
    from missionplan.cli import run_command

    return run_command("dispatch", build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

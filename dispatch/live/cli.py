"""``dispatch run OUT --fleet FLEET.toml [--arm] [--log RUN.jsonl] [--resume RUN.jsonl] [--report REPORT.json]
[--no-stand-ins]``.

Exit status: 0 when every detection point was searched, 1 when the run ended without (vehicles
lost, water no vehicle may search, a link or upload failure), 2 for a user's mistake, 130 when
stopped with Ctrl-C (the vehicles go on with the missions they hold).
"""

from __future__ import annotations

import argparse
import sys


def cmd_run(args: argparse.Namespace) -> int:
    from .engine import FleetOperation
    from .view import LiveView

    op = FleetOperation(args.plan_dir, args.fleet, arm=args.arm, log=args.log, resume=args.resume,
                        timeout=args.timeout, retries=args.retries, adaptive=args.adaptive,
                        heartbeat_timeout=args.heartbeat_timeout, boot_wait=args.boot_wait,
                        max_seconds=args.max_time, seed=args.seed, stand_ins=not args.no_stand_ins,
                        view=None if args.quiet else LiveView(sys.stderr))
    for note in op.notes:
        print(f"dispatch: note: {note}", file=sys.stderr)
    if not args.arm and not args.resume and not args.quiet:
        print("dispatch: without --arm the vehicles are not started: start them by hand; this run follows them",
              file=sys.stderr)
    report = op.run()
    if args.report:
        op.write_report(args.report)
    for line in report.lines():
        print(line)
    if op.ended is not None and op.ended.reason.startswith("stopped by the user"):
        where = f" (carry on with --resume {args.log or args.resume})" if (args.log or args.resume) else ""
        print(f"dispatch: stopped following the fleet; the vehicles go on with the missions they hold{where}",
              file=sys.stderr)
        return 130
    return 0 if report.complete else 1


def add_run_parser(sub, positive, count, integer) -> None:
    """The ``run`` subcommand; ``positive``, ``count`` and ``integer`` are dispatch's argparse types for
    seconds, counts and seeds (:func:`dispatch.cli._number`: one number parser for the whole command line)."""
    p = sub.add_parser("run", help="upload, start and follow the fleet; re-plan the search when a vehicle is lost")
    p.add_argument("plan_dir", metavar="OUT", help="plan folder written by `missionplan plan -o OUT`")
    p.add_argument("--fleet", required=True, help="fleet TOML file; its [operations] table sets the loss thresholds")
    p.add_argument("--arm", action="store_true",
                   help="arm every vehicle and start its mission (without it, start them by hand)")
    p.add_argument("--log", metavar="RUN.jsonl", help="append every event to this JSON-lines log")
    p.add_argument("--resume", metavar="RUN.jsonl",
                   help="carry on a run from its log after a ground-station restart (logging on to it)")
    p.add_argument("--report", metavar="REPORT.json", help="write the final report here, and its maps as REPORT.png and REPORT.html")
    p.add_argument("--max-time", type=positive, metavar="S", help="stop following after this many seconds")
    p.add_argument("--seed", type=integer, default=0, help="seed of the re-plans (default 0)")
    p.add_argument("--heartbeat-timeout", type=positive, default=5.0, metavar="S",
                   help="how long to wait for each vehicle's heartbeat before an upload (default 5)")
    p.add_argument("--boot-wait", type=count, default=60, metavar="S",
                   help="how long to retry a just-booted vehicle that is not ready: NO_SPACE at upload, "
                        "MISSION_START refused while armed (ArduSub: 'AUTO requires position') (default 60)")
    p.add_argument("--timeout", type=positive, default=1.5, metavar="S", help="per-item timeout (default 1.5)")
    p.add_argument("--retries", type=count, default=5, metavar="N", help="retries per item (default 5)")
    p.add_argument("--adaptive", action="store_true", help="derive the timeout from measured round trips")
    p.add_argument("--no-stand-ins", action="store_true",
                   help="leave the vehicles the plan leaves idle out of the run (by default they are followed, "
                        "and a re-plan after a loss may call them in with a mission of their own)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_run)

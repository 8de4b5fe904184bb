"""The ``missionplan`` command: a thin layer over the Python API.

Each subcommand is a function ``cmd_<name>(args) -> int`` registered in
:func:`build_parser`.  A user's mistake (:class:`UserInputError`) prints one
line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys

from .errors import MissionPlanError, UserInputError


def cmd_validate(args: argparse.Namespace) -> int:
    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    print(scenario.summary())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="missionplan",
        description="Plan full-coverage search missions for heterogeneous UUV fleets.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check a scenario file and summarise it")
    p.add_argument("scenario", help="scenario TOML file")
    p.set_defaults(func=cmd_validate)

    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserInputError as exc:
        print(f"missionplan: error: {exc}", file=sys.stderr)
        return 2
    except MissionPlanError as exc:
        print(f"missionplan: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("missionplan: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

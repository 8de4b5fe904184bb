"""``sitl-mocks serve``: run a fleet of mock vehicles until interrupted or for a duration."""

from __future__ import annotations

import argparse
import difflib
import errno
import io
import math
import os
import signal
import sys
import threading
from pathlib import Path

from .faults import Faults
from .fleet import MockFleet
from .schedule import FlightEvent

# MAV_TYPE names in lower case (MAV_TYPE_SURFACE_BOAT -> surface_boat), the spelling of a scenario's vehicle_type.
MAV_TYPES = {"submarine": 12, "surface_boat": 11, "ground_rover": 10, "quadrotor": 2, "fixed_wing": 1, "generic": 0}


# Options spelled one way across the project (the fleet file's system_id): the old forms name the new.
RENAMED_OPTIONS = {"--sysid-base": "--system-id-base"}


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        for old, new in RENAMED_OPTIONS.items():
            if message.startswith("unrecognized arguments:") and old in message.split():
                message = f"{old} is spelled {new}"
        self.exit(2, f"sitl-mocks: {message}\n")


def _number(kind: type, check=lambda v: True, rule: str = ""):
    """The one number parser of this command line (sitl_mocks stands alone: it shares none with
    dispatch): an argparse type reading ``kind`` (float or int), finite, that passes ``check``,
    else "``rule``" in the error."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {'an integer' if kind is int else 'a number'}: {text!r}") from None
        if not math.isfinite(value):  # NaN passes "< 0"; an endless duration is leaving --duration out
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        if not check(value):
            raise argparse.ArgumentTypeError(f"{rule}, got {text}")
        return value
    return parse


_probability = _number(float, lambda v: 0.0 <= v <= 1.0, "must be between 0 and 1")
_non_negative = _number(float, lambda v: v >= 0, "must be >= 0")
_integer = _number(int)


def _signing_key(text: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise argparse.ArgumentTypeError("--signing-key must be 64 hex digits (32 bytes)") from None
    if len(key) != 32:
        raise argparse.ArgumentTypeError(f"--signing-key must be 64 hex digits (32 bytes), got {len(text)} digits")
    return key


def _mav_type(text: str) -> int:
    if text.isdigit():
        return _integer(text)
    if text in MAV_TYPES:
        return MAV_TYPES[text]
    # Another spelling of a known name is refused, naming the one spelling (as a scenario's vehicle_type).
    normal = text.strip().lower().replace("-", "_").replace(" ", "_")
    part_of = [name for name in MAV_TYPES if normal in name.split("_")]  # rover -> ground_rover
    close = part_of if len(part_of) == 1 else difflib.get_close_matches(normal, MAV_TYPES, n=1, cutoff=0.75)
    hint = f"use {normal}" if normal in MAV_TYPES else f"did you mean {close[0]}?" if close else ""
    raise argparse.ArgumentTypeError(f"unknown MAV_TYPE {text!r}" + (f" ({hint})" if hint else "")
                                     + f": a number or one of {', '.join(MAV_TYPES)}")


def _host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"--gcs-address must be HOST:PORT, got {text!r}")
    return host, int(port)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="sitl-mocks", description="MAVLink mock vehicles on 127.0.0.1")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    serve = sub.add_parser("serve", help="run N mock vehicles on ports P, P+1, ...")
    serve.add_argument("--vehicles", type=_integer, required=True, help="number of vehicles")
    serve.add_argument("--base-port", type=_integer, default=14560,
                       help="port of the first vehicle (0: any free ports)")
    serve.add_argument("--system-id-base", type=_integer, default=1, help="system id of the first vehicle (default 1)")
    serve.add_argument("--flavour", choices=("ardupilot", "px4"), default="ardupilot",
                       help="whose mission protocol the vehicles speak (default ardupilot)")
    serve.add_argument("--mav-type", type=_mav_type, default=12, help="MAV_TYPE number or name (default submarine)")
    serve.add_argument("--loss", type=_probability, default=0.0, help="packet loss in each direction")
    serve.add_argument("--seed", type=_integer, default=1,
                       help="seed of the injected faults (default 1): one seed, the same losses")
    serve.add_argument("--store", metavar="DIR",
                       help="write what each vehicle accepted to DIR/vehicle-SYSTEM_ID.json")
    serve.add_argument("--signing-key", type=_signing_key, help="MAVLink 2 signing secret, 64 hex digits")
    serve.add_argument("--duration", type=_non_negative, help="stop after this many seconds")
    serve.add_argument("--time-scale", type=_non_negative, default=1.0, help="simulated seconds per wall second")
    serve.add_argument("--mavlink1", action="store_true", help="speak MAVLink 1 only")
    serve.add_argument("--gcs-address", type=_host_port, metavar="HOST:PORT",
                       help="also send to this ground station from the start (as SITL --out does)")
    flight = serve.add_argument_group("flight (mission time: simulated seconds since the mission started; "
                                      "a suffix m or h gives minutes or hours)")
    flight.add_argument("--home", type=_latlon, metavar="LAT,LON", help="every vehicle's home (default CMAC)")
    flight.add_argument("--arming", action="store_true",
                        help="vehicles move only when armed and refuse a start as their firmware does")
    for kind, what in (("lose", "goes silent and stops"), ("stall", "stops moving, keeps talking"),
                       ("fail", "stops and reports an emergency (failsafe)"), ("return", "comes back after --lose")):
        flight.add_argument(f"--{kind}", action="append", default=[], metavar="SYSID@SECONDS",
                            dest="returns" if kind == "return" else kind,
                            type=_flight_event(kind), help=f"that vehicle {what} at that mission time (repeatable)")
    flight.add_argument("--noise-m", type=_non_negative, default=0.0, metavar="M",
                        help="noise on reported positions, standard deviation in metres (default 0)")
    flight.add_argument("--record", metavar="DIR",
                        help="write each vehicle's flown track and reached items to DIR/vehicle-SYSID.jsonl")
    flight.add_argument("--gcs-failsafe", type=_non_negative, metavar="S",
                        help="ArduSub's GCS failsafe: disarm after S simulated seconds without the heartbeat of "
                             "system 255 (ArduSub: 5; default off)")
    flight.add_argument("--sim-clock", action="store_true",
                        help="time_boot_ms runs at --time-scale, as a SITL's at --speedup does")
    return parser


def _latlon(text: str) -> tuple[float, float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--home must be LAT,LON in degrees, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"--home {text!r} is not a position on Earth")
    return (lat, lon, 0.0)


def _flight_event(kind: str):
    def parse(text: str) -> FlightEvent:
        try:
            return FlightEvent.parse(kind, text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"--{kind}: {exc}") from None
    return parse


def _serve(args: argparse.Namespace) -> int:
    if args.vehicles < 1:
        print("sitl-mocks: --vehicles must be at least 1", file=sys.stderr)
        return 2
    if not 0 <= args.base_port <= 65535 - args.vehicles + 1:
        print(f"sitl-mocks: --base-port {args.base_port} leaves no room for {args.vehicles} ports", file=sys.stderr)
        return 2
    if not 1 <= args.system_id_base <= 256 - args.vehicles:
        print(f"sitl-mocks: --system-id-base {args.system_id_base} leaves no room for {args.vehicles} system ids "
              "(1..255)",
              file=sys.stderr)
        return 2
    if args.mavlink1 and args.signing_key is not None:
        print("sitl-mocks: --signing-key needs MAVLink 2, drop --mavlink1", file=sys.stderr)
        return 2
    faults = Faults(loss_up=args.loss, loss_down=args.loss)
    schedule = args.lose + args.stall + args.fail + args.returns
    system_ids = range(args.system_id_base, args.system_id_base + args.vehicles)
    stray = [e for e in schedule if e.system_id not in system_ids]
    if stray:
        print(f"sitl-mocks: --{stray[0].kind} {stray[0].system_id}@...: no vehicle has system id "
              f"{stray[0].system_id} (they have {system_ids.start}..{system_ids.stop - 1})", file=sys.stderr)
        return 2
    flight = {"home": args.home} if args.home else {}
    if args.record:
        try:
            Path(args.record).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"sitl-mocks: cannot write to --record {args.record}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    try:
        fleet = MockFleet(n=args.vehicles, base_port=args.base_port, system_id_base=args.system_id_base,
                          flavour=args.flavour, mav_type=args.mav_type, faults=faults, seed=args.seed,
                          store_dir=args.store, signing_key=args.signing_key, time_scale=args.time_scale,
                          mavlink_version=1 if args.mavlink1 else 2, gcs_address=args.gcs_address,
                          arming_required=args.arming, schedule=schedule, position_noise_m=args.noise_m,
                          record_dir=args.record, gcs_failsafe_s=args.gcs_failsafe, sim_clock=args.sim_clock,
                          **flight)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            print(f"sitl-mocks: a port in {args.base_port}..{args.base_port + args.vehicles - 1} is already in use",
                  file=sys.stderr)
        else:
            print(f"sitl-mocks: cannot open the vehicles' sockets: {exc.strerror or exc}", file=sys.stderr)
        return 2
    if args.store:
        try:
            for vehicle in fleet.vehicles:
                vehicle.write_json()
        except OSError as exc:
            fleet.stop()
            print(f"sitl-mocks: cannot write to --store {args.store}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    done = threading.Event()

    def on_signal(signum, frame) -> None:  # noqa: ARG001
        done.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    try:
        with fleet:
            for vehicle in fleet.vehicles:
                print(f"system id {vehicle.system_id} {args.flavour} {vehicle.connection}", flush=True)
            try:
                done.wait(args.duration)
            except KeyboardInterrupt:
                pass
    finally:
        signal.signal(signal.SIGTERM, previous)
    for vehicle in fleet.vehicles:
        stats = vehicle.stats
        print(f"system id {vehicle.system_id}: {stats['uploads_accepted']} uploads accepted, "
              f"{stats['uploads_failed']} failed, {stats['items_received']} items received", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        try:
            args = build_parser().parse_args(argv)
            return _serve(args) if args.command == "serve" else 2
        finally:
            sys.stdout.flush()  # here, not at exit (after --help too)
    except BrokenPipeError:  # stdout's reader has gone (``sitl-mocks serve ... | head -1``): stop quietly,
        # as missionplan.cli.stdout_closed does (sitl_mocks imports nothing from missionplan)
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush must not fail again
            os.close(devnull)
        except (OSError, ValueError, io.UnsupportedOperation):
            pass
        return 128 + 13  # as a shell reports a process ended by SIGPIPE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

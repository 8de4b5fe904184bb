"""Conventions all three commands (missionplan, dispatch, sitl-mocks) keep.

- every option and argument of every subcommand has a help text;
- a reader that goes away (``missionplan validate x | head -1``) ends the command quietly:
  no traceback, exit status 141 as for a process ended by SIGPIPE.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import dispatch.cli
import missionplan.cli
import sitl_mocks.cli

ROOT = Path(__file__).resolve().parents[1]
PARSERS = {"missionplan": missionplan.cli.build_parser, "dispatch": dispatch.cli.build_parser,
           "sitl-mocks": sitl_mocks.cli.build_parser}


def walk(parser: argparse.ArgumentParser, path: str):
    """(command path, action) for every action of ``parser`` and its subcommands."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from walk(sub, f"{path} {name}")
        elif not isinstance(action, argparse._HelpAction):
            yield path, action


def test_the_walk_reaches_every_subcommand():
    commands = {path for prog, build in PARSERS.items() for path, _ in walk(build(), prog)}
    assert {"missionplan route", "missionplan bench", "missionplan convert", "dispatch demo", "dispatch upload",
            "sitl-mocks serve"} <= commands


@pytest.mark.parametrize("prog", sorted(PARSERS))
def test_every_option_has_a_help_text(prog):
    missing = [f"{path} {'/'.join(a.option_strings) or a.dest}" for path, a in walk(PARSERS[prog](), prog)
               if not (a.help and a.help.strip()) or a.help == argparse.SUPPRESS]
    assert missing == []


def run_into_closed_pipe(args: list[str]) -> subprocess.CompletedProcess:
    """Runs a command whose stdout is a pipe nobody reads any more (the reader closed it first)."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        return subprocess.run([sys.executable, "-m", *args], stdout=write_end, stderr=subprocess.PIPE, text=True,
                              timeout=120, cwd=ROOT)
    finally:
        os.close(write_end)


@pytest.mark.parametrize("args", [
    ["missionplan", "validate", "examples/irregular.toml"],
    ["dispatch", "ping", "--fleet", "FLEET", "--wait", "0.1"],
    ["sitl_mocks", "serve", "--vehicles", "1", "--base-port", "0", "--duration", "0"],
], ids=["missionplan", "dispatch", "sitl-mocks"])
def test_a_closed_stdout_ends_the_command_quietly(args, tmp_path):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n')
    proc = run_into_closed_pipe([str(fleet) if a == "FLEET" else a for a in args])
    assert proc.stderr == "" and proc.returncode == 141, proc.stderr


@pytest.mark.parametrize("prog", sorted(PARSERS))
def test_quiet_means_no_progress_and_nothing_else(prog):
    """--quiet silences progress on stderr only; results stay on stdout (tested per command where
    the command is tested).  Commands without progress have no --quiet."""
    quiet = {path: a.help for path, a in walk(PARSERS[prog](), prog) if "--quiet" in a.option_strings}
    assert all(h == "no progress on stderr" for h in quiet.values()), quiet
    assert not any(path.endswith((" convert", " validate", " ping", " clear")) for path in quiet)


# --------------------------------------------------------------------------- one spelling of each thing


def test_vehicle_type_names_are_the_mav_type_names_everywhere():
    from missionplan.mission import MavType
    from missionplan.scenario import VEHICLE_TYPES

    for name, value in sitl_mocks.cli.MAV_TYPES.items():
        assert MavType[name.upper()] == value  # MAV_TYPE_SURFACE_BOAT -> surface_boat
    for name, value in VEHICLE_TYPES.items():
        assert sitl_mocks.cli.MAV_TYPES[name] == value


@pytest.mark.parametrize("given,hint", [("surface-boat", "(use surface_boat)"), ("Submarine", "(use submarine)"),
                                        ("rover", "(did you mean ground_rover?)"), ("fixed-wing", "(use fixed_wing)")])
def test_sitl_mocks_refuses_other_spellings_of_a_vehicle_type(given, hint, capsys):
    with pytest.raises(SystemExit) as exit_:
        sitl_mocks.cli.main(["serve", "--vehicles", "1", "--base-port", "0", "--duration", "0", "--mav-type", given])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1
    assert f"unknown MAV_TYPE {given!r} {hint}" in err


def test_a_scenario_refuses_other_spellings_of_a_vehicle_type(tmp_path, capsys):
    text = (ROOT / "tests" / "missionplan" / "data" / "irregular.toml").read_text()
    assert 'vehicle_type = "submarine"' in text
    path = tmp_path / "s.toml"
    path.write_text(text.replace('vehicle_type = "submarine"', 'vehicle_type = "surface-boat"', 1))
    assert missionplan.cli.main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.endswith(": vehicle_classes.fine.vehicle_type: vehicle_type must be one of ('submarine', "
                        "'surface_boat', 'ground_rover', 'generic'), got 'surface-boat' (use 'surface_boat')\n")


def test_system_id_is_spelled_one_way(tmp_path, capsys):
    """The fleet file says system_id; so do the mocks, their CLI, their store and dispatch's reports."""
    from sitl_mocks import MockFleet, MockVehicle

    with pytest.raises(TypeError, match="it is spelled system_id="):
        MockVehicle(sysid=3)
    with pytest.raises(TypeError, match="it is spelled system_id_base="):
        MockFleet(n=1, sysid_base=3)
    with MockVehicle(system_id=3, store_dir=tmp_path) as vehicle:
        assert vehicle.system_id == 3 and vehicle.component_id == 1
        with pytest.raises(AttributeError, match="it is spelled system_id"):
            vehicle.sysid  # noqa: B018
        vehicle.write_json()
    stored = json.loads((tmp_path / "vehicle-3.json").read_text())
    assert (stored["system_id"], stored["component_id"]) == (3, 1) and "sysid" not in stored
    with pytest.raises(SystemExit):
        sitl_mocks.cli.main(["serve", "--vehicles", "1", "--base-port", "0", "--duration", "0", "--sysid-base", "3"])
    assert capsys.readouterr().err == "sitl-mocks: --sysid-base is spelled --system-id-base\n"
    from dispatch.report import PingResult, VehicleReport

    fields = {f for cls in (VehicleReport, PingResult) for f in cls.__dataclass_fields__}
    assert "system_id" in fields and not any("sysid" in f for f in fields)


@pytest.mark.parametrize("prog, argv", [
    ("dispatch", ["upload", "out", "--fleet", "f.toml", "--timeout", "nan"]),
    ("dispatch", ["upload", "out", "--fleet", "f.toml", "--timeout", "inf"]),
    ("dispatch", ["upload", "out", "--fleet", "f.toml", "--deadline", "inf"]),
    ("dispatch", ["demo", "s.toml", "-o", "out", "--loss", "nan"]),
    ("sitl-mocks", ["serve", "--time-scale", "nan"]),
    ("sitl-mocks", ["serve", "--duration", "inf"]),
    ("sitl-mocks", ["serve", "--loss", "nan"]),
])
def test_numbers_that_are_not_finite_are_refused_at_the_command_line(prog, argv, capsys):
    """NaN passes every "must be positive" comparison's refusal unless asked for, and an infinite timeout
    or duration never ends: both are one line and exit 2."""
    with pytest.raises(SystemExit) as stop:
        PARSERS[prog]().parse_args(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.strip().splitlines()[-1].count(":") >= 1, err
    assert any(word in err for word in ("finite", "between 0 and 1", "[0, 1)")), err

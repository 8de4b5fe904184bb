"""Fleet file: what is accepted, and that every mistake names file, key and problem."""

from __future__ import annotations

import pytest

from dispatch import Fleet, FleetFileError, VehicleLink, load_fleet
from dispatch.cli import main
from dispatch.fleet import check_fleet_matches_plan, parse_connection


def write(tmp_path, text):
    p = tmp_path / "fleet.toml"
    p.write_text(text)
    return p


def test_example_fleet_matches_example_scenarios():
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    fleet = load_fleet(root / "examples" / "fleet.toml")
    assert fleet.gcs_system_id == 255
    assert [(v.name, v.system_id, v.endpoint.port) for v in fleet.vehicles] == [
        (f"uuv{i}", i, 14559 + i) for i in range(1, 5)]
    # the names are the vehicle names of the example scenarios
    for scenario in ("rectangular", "circular", "irregular"):
        data = tomllib.loads((root / "examples" / f"{scenario}.toml").read_text())
        names = [n for c in data["vehicle_classes"] for n in c.get("names", [])]
        check_fleet_matches_plan(fleet, names)


def test_full_fleet_file(tmp_path):
    key = "ab" * 32
    p = write(tmp_path, f"""
[gcs]
system_id = 250
[vehicles.a]
connection = "udpin:0.0.0.0:14550"
system_id = 1
[vehicles.b]
connection = "udpin:0.0.0.0:14550"
system_id = 2
component_id = 1
[vehicles.c]
connection = "tcp:127.0.0.1:5760"
system_id = 3
signing_key = "{key}"
""")
    fleet = load_fleet(p)
    assert fleet.gcs_system_id == 250
    assert fleet.by_name()["c"].signing_key == bytes.fromhex(key)
    assert fleet.by_name()["a"].endpoint == fleet.by_name()["b"].endpoint  # one shared listening port
    assert fleet.only(["b"]).names() == ["b"]


@pytest.mark.parametrize("body, key, words", [
    ('[vehicles.a]\nconnection = "udp:127.0.0.1:14550"\nsystem_id = 1\n', "vehicles.a.connection", "ambiguous"),
    ('[vehicles.a]\nconnection = "serial:/dev/ttyUSB0"\nsystem_id = 1\n', "vehicles.a.connection", "unknown"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1"\nsystem_id = 1\n', "vehicles.a.connection", "HOST:PORT"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:99999"\nsystem_id = 1\n', "vehicles.a.connection", "port"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\nsystem_id = 1\nbaud = 57600\n', "vehicles.a.baud",
     "unknown key"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\n', "vehicles.a: ", "missing key system_id"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\nsytem_id = 1\n', "vehicles.a: ",
     "missing key system_id (found sytem_id: a typo?)"),
    ('[vehicles.a]\nconection = "udpout:127.0.0.1:14550"\nsystem_id = 1\n', "vehicles.a: ",
     "missing key connection (found conection: a typo?)"),
    ('[vehicle.a]\nconnection = "udpout:127.0.0.1:14550"\nsystem_id = 1\n', ".toml: ",
     "missing key vehicles (found vehicle: a typo?)"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\nsystem_id = 0\n', "vehicles.a.system_id", "1..255"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\nsystem_id = 255\n', "vehicles.a.system_id",
     "ground station"),
    ('[gcs]\nsysid = 1\n[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\nsystem_id = 1\n', "gcs.sysid",
     "unknown key (did you mean system_id? allowed: system_id)"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:14550"\nsystem_id = 1\ncompid = 1\n', "vehicles.a.compid",
     "unknown key (did you mean component_id? allowed: component_id, connection, max_fence_vertices, "
     "max_mission_items, max_rally_points, signing_key, system_id)"),
    ('[vehicles.a]\nconnection = "udpout:127.0.0.1:1"\nsystem_id = 1\nsigning_key = "abc"\n',
     "vehicles.a.signing_key", "hex"),
    ('[vehicles.a]\nconnection = "udpin:0.0.0.0:14550"\nsystem_id = 1\n'
     '[vehicles.b]\nconnection = "udpin:0.0.0.0:14550"\nsystem_id = 1\n', "vehicles.b.system_id", "distinct"),
    ('colour = "red"\n', "colour", "unknown key"),
    ('[gcs]\nsystem_id = 255\n', "vehicles", "no vehicles"),
])
def test_mistakes_name_file_key_and_problem(tmp_path, body, key, words):
    p = write(tmp_path, body)
    with pytest.raises(FleetFileError) as info:
        load_fleet(p)
    msg = str(info.value)
    assert str(p) in msg and key in msg and words in msg


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(FleetFileError, match="not valid TOML"):
        load_fleet(write(tmp_path, "[vehicles.a\n"))
    with pytest.raises(FleetFileError, match="not found"):
        load_fleet(tmp_path / "nope.toml")


def test_vehicle_not_in_plan_is_rejected(tmp_path):
    fleet = Fleet((VehicleLink("uuv9", "udpout:127.0.0.1:14560", 9),))
    with pytest.raises(FleetFileError, match="no vehicle uuv9"):
        check_fleet_matches_plan(fleet, ["uuv1", "uuv2"])
    with pytest.raises(FleetFileError, match="no vehicle named"):
        fleet.only(["uuv1"])


def test_cli_exits_2_with_one_line(tmp_path, capsys):
    p = write(tmp_path, '[vehicles.a]\nconnection = "udp:127.0.0.1:14550"\nsystem_id = 1\n')
    assert main(["ping", "--fleet", str(p), "--wait", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "udp:" in err and "Traceback" not in err


def test_parse_connection_schemes():
    assert parse_connection("udpin:0.0.0.0:14550").listens
    assert not parse_connection("udpout:127.0.0.1:14550").listens
    assert parse_connection("tcpin:0.0.0.0:5760").listens
    assert str(parse_connection("tcp:localhost:5760")) == "tcp:localhost:5760"


def test_fleet_of_a_mapping():
    fleet = Fleet.of({"a": ("udpout:127.0.0.1:14560", 1), "b": ("udpout:127.0.0.1:14561", 2)}, gcs_system_id=250)
    assert fleet.names() == ["a", "b"] and fleet.gcs_system_id == 250
    with pytest.raises(FleetFileError, match="distinct system ids"):
        Fleet.of({"a": ("udpin:0.0.0.0:14550", 1), "b": ("udpin:0.0.0.0:14550", 1)})


BAD_FLEET_FILES = {
    # a Latin-1 "é" in a comment: valid TOML, not UTF-8
    "latin-1": (lambda p: p.write_bytes(b'[vehicles.a]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n'
                                        b'# caf\xe9\n'), "not UTF-8 text"),
    "binary": (lambda p: p.write_bytes(bytes(range(256)) * 4), "not UTF-8 text"),
    "directory": (lambda p: p.mkdir(), "is a directory"),
    "missing": (lambda p: None, "file not found"),
}
FLEET_COMMANDS = {
    "upload": ["upload", "PLAN"],
    "download": ["download", "-o", "DOWNLOADED"],
    "clear": ["clear"],
    "ping": ["ping", "--wait", "0.1"],
}


@pytest.mark.parametrize("kind", BAD_FLEET_FILES)
@pytest.mark.parametrize("command", FLEET_COMMANDS)
def test_an_unreadable_fleet_file_is_one_line_exit_2(tmp_path, capsys, command, kind):
    make, words = BAD_FLEET_FILES[kind]
    fleet = tmp_path / "fleet.toml"
    make(fleet)
    args = [str(tmp_path / a) if a.isupper() else a for a in FLEET_COMMANDS[command]]
    assert main([*args, "--fleet", str(fleet)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"dispatch: error: {fleet}: ") and err.count("\n") == 1
    assert words in err and "Traceback" not in err
    assert not (tmp_path / "DOWNLOADED").exists()

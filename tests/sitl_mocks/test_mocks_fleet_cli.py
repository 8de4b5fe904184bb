"""Fleet layout, clean shutdown, the SITL-style outbound mode, and ``sitl-mocks serve``."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import threading
import time

import pytest
from mock_gcs import Gcs, waypoints

from sitl_mocks import Faults, MockFleet, MockVehicle


def test_fleet_ports_sysids_and_connections():
    with MockFleet(n=5, system_id_base=20, flavour="px4") as fleet:
        ports = [v.port for v in fleet]
        assert ports == list(range(ports[0], ports[0] + 5))
        assert [v.system_id for v in fleet] == [20, 21, 22, 23, 24]
        assert fleet.connections == [f"udpout:127.0.0.1:{p}" for p in ports]
        for v in fleet:
            with Gcs(v.port) as g:
                hb = g.wait_heartbeat()
                assert hb.get_srcSystem() == v.system_id and hb.autopilot == 12


def test_per_vehicle_faults_override():
    with MockFleet(n=3, faults=Faults(), per_vehicle_faults={2: Faults(silent=True)}) as fleet:
        with Gcs(fleet[0].port) as ok, Gcs(fleet[2].port) as mute:
            assert ok.wait_heartbeat() is not None
            assert mute.wait_heartbeat(0.6) is None


def test_per_vehicle_faults_index_is_checked():
    with pytest.raises(ValueError):
        MockFleet(n=2, per_vehicle_faults={5: Faults()})


def test_shutdown_leaves_no_threads_or_sockets():
    before = threading.active_count()
    fleet = MockFleet(n=6)
    with fleet:
        with Gcs(fleet[0].port) as g:
            g.wait_heartbeat()
    assert all(v._link.sock.fileno() == -1 for v in fleet)
    deadline = time.monotonic() + 2
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.02)
    assert threading.active_count() <= before
    with MockVehicle(system_id=1) as v:
        pass
    assert v._link.sock.fileno() == -1


def test_fixed_port_in_use_raises():
    with MockVehicle(system_id=1) as v:
        with pytest.raises(OSError):
            MockVehicle(system_id=2, port=v.port)


def test_vehicle_can_send_to_a_ground_station_address_first():
    gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs_sock.bind(("127.0.0.1", 0))
    gcs_sock.settimeout(2.0)
    try:
        with MockVehicle(system_id=33, gcs_address=gcs_sock.getsockname()):
            data, addr = gcs_sock.recvfrom(4096)  # nobody spoke to it; it speaks first, as SITL --out does
            from pymavlink.dialects.v20 import common

            msg = common.MAVLink(None).parse_buffer(data)[0]
            assert msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 33
    finally:
        gcs_sock.close()


def test_fleet_with_pymavlink_ground_stations_in_parallel():
    """16 x 500 items at once through the small pymavlink ground station, ArduPilot flavour."""
    with MockFleet(n=16, flavour="ardupilot", seed=4) as fleet:
        sent = [dict(waypoints(1)[0], seq=0, current=0)] + waypoints(499, seq0=1)
        results = {}

        def run(v):
            with Gcs(v.port) as g:
                g.wait_heartbeat()
                results[v.system_id] = g.upload(sent, v.system_id, timeout=30)[0]

        threads = [threading.Thread(target=run, args=(v,)) for v in fleet]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not any(t.is_alive() for t in threads)
        assert all(results[v.system_id] is not None and results[v.system_id].type == 0 for v in fleet)
        assert all(len(v.mission_items()) == 500 for v in fleet)
        assert all(v.stats["uploads_accepted"] == 1 and v.stats["items_received"] >= 500 for v in fleet)


def run_cli(*args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl_mocks", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("args,needle", [
    (["serve", "--vehicles", "0"], "--vehicles"),
    (["serve", "--vehicles", "2", "--loss", "1.5"], "--loss"),
    (["serve", "--vehicles", "2", "--signing-key", "12ab"], "--signing-key"),
    (["serve", "--vehicles", "300", "--base-port", "0"], "system ids"),
    (["serve"], "--vehicles"),
])
def test_cli_user_mistakes_are_one_line_exit_2(args, needle, capsys):
    from sitl_mocks.cli import main

    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err


def test_cli_module_entry_point_reports_errors_without_traceback():
    proc = run_cli("serve", "--vehicles", "2", "--flavour", "inav")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_cli_port_in_use_is_one_line_exit_2(capsys):
    from sitl_mocks.cli import main

    with MockVehicle(system_id=1) as v:
        code = main(["serve", "--vehicles", "1", "--base-port", str(v.port), "--duration", "0.1"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "in use" in err


def test_cli_serve_runs_a_fleet_that_takes_uploads(tmp_path):
    store = tmp_path / "store"
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mocks", "serve", "--vehicles", "3", "--base-port", "0",
                             "--system-id-base", "40", "--flavour", "px4", "--store", str(store), "--duration", "2.5"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = [proc.stdout.readline() for _ in range(3)]
        found = [re.search(r"system id (\d+) px4 udpout:127\.0\.0\.1:(\d+)", ln) for ln in lines]
        assert all(found), lines
        sysids = [int(m.group(1)) for m in found]
        ports = [int(m.group(2)) for m in found]
        assert sysids == [40, 41, 42] and ports == list(range(ports[0], ports[0] + 3))
        with Gcs(ports[1]) as g:
            assert g.wait_heartbeat() is not None
            ack, _ = g.upload(waypoints(25), 41)
            assert ack.type == 0
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0
    data = json.loads((store / "vehicle-41.json").read_text())
    assert data["mission"]["count"] == 25 and data["flavour"] == "px4"
    assert json.loads((store / "vehicle-40.json").read_text())["mission"]["count"] == 0

"""Third-party ground stations against the mocks: MAVSDK (native), pymavlink's mavutil, MAVProxy."""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mock_gcs import waypoints

from sitl_mocks import MockFleet, MockVehicle

# a real ArduSub autotest mission (tests/data/fixtures/waypoints/ORIGIN.md)
FIXTURE_WPL = (Path(__file__).resolve().parents[1] / "data" / "fixtures" / "waypoints"
               / "ArduPilot__Tools_autotest_ArduSub_Tests_DiveMission_sub_mission.txt")

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import MissionItem, MissionRaw, MissionRawError  # noqa: E402

ITEM_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y",
               "z", "mission_type")
# what each autopilot gives back for the frame it was sent (docs/firmware-notes.md §6; PX4 format_mavlink_mission_item)
STORED_FRAME = {"ardupilot": {0: 0, 3: 3, 5: 0, 6: 3, 10: 10, 11: 10}, "px4": {0: 5, 3: 6, 5: 5, 6: 6}}


def to_mavsdk(items: list[dict], mission_type: int = 0) -> list[MissionItem]:
    return [MissionItem(**{**{k: it[k] for k in ITEM_FIELDS}, "mission_type": mission_type}) for it in items]


def comparable(item, flavour: str) -> tuple:
    get = item.__getitem__ if isinstance(item, dict) else lambda k: getattr(item, k)
    frame = get("frame")
    return (get("seq"), frame, get("command"), get("x"), get("y"), round(get("z"), 2), get("param1"))


def mavsdk_system(vehicle: MockVehicle):
    config = Configuration.create_manual(246, 190, True)
    instance = Mavsdk(config)
    instance.add_any_connection(vehicle.mavsdk_connection)
    system = instance.first_autopilot(5.0)
    assert system is not None, "MAVSDK did not see the mock vehicle"
    return instance, system


def mission_for(flavour: str, n: int) -> list[dict]:
    items = waypoints(n, frame=6, depth=-4.0)
    for it in items:
        it["z"] = round(it["z"], 2)
    if flavour == "ardupilot":
        home = dict(items[0], seq=0, current=0, frame=0, z=0.0)
        items = [home] + [dict(it, seq=it["seq"] + 1) for it in items]
    return items


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_mavsdk_mission_raw_upload_download(flavour):
    with MockVehicle(system_id=7, flavour=flavour) as v:
        instance, system = mavsdk_system(v)
        try:
            raw = MissionRaw(system)
            sent = mission_for(flavour, 200)
            raw.upload_mission(to_mavsdk(sent))
            got = raw.download_mission()
            assert len(got) == len(sent)
            frames = STORED_FRAME[flavour]
            start = 1 if flavour == "ardupilot" else 0  # ArduPilot's seq 0 is its home, not what was sent
            for s, g in zip(sent[start:], got[start:]):
                assert comparable(g, flavour) == comparable(dict(s, frame=frames[s["frame"]]), flavour)
            # and the vehicle's own record agrees with what MAVSDK downloaded
            held = v.mission_items()
            assert [(h["x"], h["y"], h["frame"]) for h in held] == [(g.x, g.y, g.frame) for g in got]
        finally:
            instance.destroy()


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_mavsdk_geofence_and_rally_round_trip(flavour):
    poly = [(-35.36, 149.16), (-35.36, 149.17), (-35.37, 149.17), (-35.37, 149.16)]
    fence = [{"seq": i, "frame": 0, "command": 5001, "current": 0, "autocontinue": 0, "param1": 4.0, "param2": 0.0,
              "param3": 0.0, "param4": 0.0, "x": int(lat * 1e7), "y": int(lon * 1e7), "z": 0.0, "mission_type": 1}
             for i, (lat, lon) in enumerate(poly)]
    rally = [{"seq": i, "frame": 3, "command": 5100, "current": 0, "autocontinue": 0, "param1": 0.0, "param2": 0.0,
              "param3": 0.0, "param4": 0.0, "x": -353650000 + 1000 * i, "y": 1491650000, "z": 0.0, "mission_type": 2}
             for i in range(3)]
    with MockVehicle(system_id=8, flavour=flavour) as v:
        instance, system = mavsdk_system(v)
        try:
            raw = MissionRaw(system)
            raw.upload_geofence(to_mavsdk(fence, 1))
            raw.upload_rally_points(to_mavsdk(rally, 2))
            got_fence = raw.download_geofence()
            got_rally = raw.download_rallypoints()
            assert [(g.x, g.y, g.command, g.param1) for g in got_fence] == [(f["x"], f["y"], 5001, 4.0) for f in fence]
            assert [(g.x, g.y, g.command) for g in got_rally] == [(r["x"], r["y"], 5100) for r in rally]
            assert len(v.mission_items(1)) == 4 and len(v.mission_items(2)) == 3
        finally:
            instance.destroy()


def test_mavsdk_sees_no_space_as_too_many_items():
    with MockVehicle(system_id=7, flavour="ardupilot") as v:
        instance, system = mavsdk_system(v)
        try:
            with pytest.raises(MissionRawError) as err:
                MissionRaw(system).upload_mission(to_mavsdk(mission_for("ardupilot", 700)))
            assert err.value.result.name == "TOO_MANY_MISSION_ITEMS"
        finally:
            instance.destroy()


def test_mavsdk_clear_and_set_current():
    with MockVehicle(system_id=7, flavour="px4") as v:
        instance, system = mavsdk_system(v)
        try:
            raw = MissionRaw(system)
            raw.upload_mission(to_mavsdk(mission_for("px4", 10)))
            raw.set_current_mission_item(4)
            assert v.wait_for(lambda veh: veh.runner.current == 4, timeout=3.0)
            raw.clear_mission()
            assert v.mission_items() == []
        finally:
            instance.destroy()


def test_fleet_of_16_takes_500_items_each_concurrently():
    """16 vehicles x 500 items at once, each from its own MAVSDK ground station, on one loop thread."""
    import threading

    with MockFleet(n=16, flavour="px4", seed=2) as fleet:
        sent = mission_for("px4", 500)
        errors: list[str] = []

        def upload(vehicle):
            instance, system = mavsdk_system(vehicle)
            try:
                MissionRaw(system).upload_mission(to_mavsdk(sent))
            except Exception as exc:  # reported below
                errors.append(f"{vehicle.system_id}: {exc!r}"[:200])
            finally:
                instance.destroy()

        threads = [threading.Thread(target=upload, args=(v,)) for v in fleet]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not any(t.is_alive() for t in threads) and not errors, errors
        for v in fleet:
            assert [it["x"] for it in v.mission_items()] == [s["x"] for s in sent]
            assert v.stats["uploads_accepted"] == 1  # one transfer each, none restarted


def test_pymavlink_mavutil_and_wploader_upload_a_wpl_file():
    mavutil = pytest.importorskip("pymavlink.mavutil")
    from pymavlink import mavwp

    with MockVehicle(system_id=11, flavour="ardupilot") as v:
        conn = mavutil.mavlink_connection(v.connection, source_system=250, source_component=190, dialect="ardupilotmega")
        try:
            conn.mav.heartbeat_send(6, 8, 0, 0, 4)
            assert conn.wait_heartbeat(timeout=3) is not None
            loader = mavwp.MAVWPLoader(target_system=11, target_component=1)
            loader.load(str(FIXTURE_WPL))
            conn.mav.mission_count_send(11, 1, loader.count(), 0)
            deadline = time.monotonic() + 10
            ack = None
            while time.monotonic() < deadline:
                msg = conn.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True,
                                      timeout=1)
                if msg is None:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    ack = msg
                    break
                item = loader.wp(msg.seq)
                item.target_system, item.target_component = 11, 1
                conn.mav.send(item)
            assert ack is not None and ack.type == 0
            held = v.mission_items()
            lines = [ln.split("\t") for ln in FIXTURE_WPL.read_text().splitlines()[1:] if ln.strip()]
            assert len(held) == len(lines)
            for line, item in zip(lines[1:], held[1:]):
                assert item["command"] == int(line[3])
                assert abs(item["x"] / 1e7 - float(line[8])) < 2e-6  # float32 MISSION_ITEM degrees
                assert abs(item["y"] / 1e7 - float(line[9])) < 2e-5
                assert item["z"] == pytest.approx(float(line[10]), abs=0.01)
        finally:
            conn.close()


MAVPROXY = shutil.which("mavproxy.py")


class MavproxyConsole:
    """mavproxy.py as a person runs it: commands typed on its console (stdin), its output read back."""

    def __init__(self, vehicle: MockVehicle, cwd: Path):
        cmd = [sys.executable, MAVPROXY, f"--master={vehicle.connection}", "--no-state",
               f"--target-system={vehicle.system_id}", "--target-component=1"]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, cwd=cwd)
        self.lines: list[str] = []
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True)
        self.reader.start()

    def type(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait_for(self, text: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.proc.poll() is None:
            if any(text in ln for ln in list(self.lines)):
                return True
            time.sleep(0.05)
        return any(text in ln for ln in list(self.lines))

    def output(self) -> str:
        return "".join(self.lines)[-2000:]

    def close(self) -> None:
        # MAVProxy's exit status is always 1 and `exit` wants confirmation: stop it (firmware-notes §7)
        self.proc.kill()
        self.proc.wait(timeout=10)
        self.reader.join(5)


@pytest.mark.skipif(MAVPROXY is None, reason="mavproxy.py not installed (pip install '.[mavproxy]' to run this test)")
def test_mavproxy_uploads_a_wpl_file_and_reads_back_what_it_uploaded(tmp_path):
    """`wp load` a real ArduSub mission, then `wp save` (a download) it back: the file MAVProxy writes
    holds what the vehicle holds, and that is the file as ArduPilot keeps it."""
    from pymavlink import mavwp

    with MockVehicle(system_id=12, flavour="ardupilot") as v:
        console = MavproxyConsole(v, tmp_path)
        try:
            assert console.wait_for("Detected vehicle 12:1", 30), console.output()
            console.type(f"wp load {FIXTURE_WPL}")
            assert console.wait_for("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 40), console.output()
            console.type("wp save back.txt")
            assert console.wait_for("Saved 6 waypoints to back.txt", 30), console.output()
        finally:
            console.close()
        assert v.stats["uploads_accepted"] == 1 and v.stats["downloads_started"] >= 1
        held = v.mission_items()
    sent, back = mavwp.MAVWPLoader(), mavwp.MAVWPLoader()
    sent.load(str(FIXTURE_WPL))
    back.load(str(tmp_path / "back.txt"))
    assert sent.count() == back.count() == len(held) == 6
    # what MAVProxy read back is what the vehicle holds (the file prints 6 decimals)
    for k, item in enumerate(held):
        b = back.wp(k)
        assert (b.seq, b.command, b.frame, b.autocontinue) == (k, item["command"], item["frame"], 1)
        assert [b.param1, b.param2, b.param3, b.param4] == [item[f"param{i}"] for i in range(1, 5)]
        assert abs(b.x - item["x"] / 1e7) < 6e-7 and abs(b.y - item["y"] / 1e7) < 6e-7
        assert b.z == pytest.approx(item["z"], abs=6e-7)
    # what the vehicle holds is the file as ArduPilot keeps it: its own home at seq 0, and NAV_LAND's
    # param4 as a yaw direction (+1 or -1, AP_Mission); everything else as written
    assert (held[0]["x"], held[0]["y"]) == (round(v.home[0] * 1e7), round(v.home[1] * 1e7))
    for k in range(1, 6):
        s, item = sent.wp(k), held[k]
        params = [s.param1, s.param2, s.param3, s.param4]
        if s.command == 21:
            params[3] = -1.0 if params[3] < 0 else 1.0
        assert (item["command"], item["frame"], item["autocontinue"]) == (s.command, s.frame, 1)
        assert [item[f"param{i}"] for i in range(1, 5)] == params
        # MAVProxy converts with int(deg * 1e7): truncated, so at most one unit short
        assert abs(item["x"] - s.x * 1e7) <= 1 and abs(item["y"] - s.y * 1e7) <= 1
        assert item["z"] == s.z


def test_mavsdk_start_mission_runs_it_on_px4():
    sent = mission_for("px4", 6)
    home = (sent[0]["x"] / 1e7, sent[0]["y"] / 1e7, 0.0)
    with MockVehicle(system_id=7, flavour="px4", home=home, time_scale=50.0) as v:
        instance, system = mavsdk_system(v)
        try:
            raw = MissionRaw(system)
            raw.upload_mission(to_mavsdk(sent))
            raw.start_mission()  # DO_SET_MODE to AUTO.MISSION
            assert v.wait_for(lambda veh: veh.reached == list(range(6)), timeout=5.0), v.reached
            assert v.wait_for(lambda veh: veh.mission_state == 5, timeout=2.0)
        finally:
            instance.destroy()

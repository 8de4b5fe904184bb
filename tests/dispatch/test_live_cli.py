"""`dispatch run` from the command line, its mistakes, and the Python side: the async iterator,
a fleet started by hand, and a policy of one's own."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import sys
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from dispatch.cli import main
from dispatch.demo import fleet_toml
from dispatch.live import FleetOperation, read_log
from dispatch.live.events import ReplanFinished, StatusChanged
from missionplan.replan import PlannedRoute, ReplanResult
from missionplan.searchplan import load_search_plan
from sitl_mocks.schedule import FlightEvent

from test_dispatch_fleet import BAD_FLEET_FILES
from live_helpers import FAST, LINK, SCALE, flying_fleet, plan_small, quick_policy, read_flights, small_scenario, visits, \
    water_covered


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    return plan_small(tmp_path_factory.mktemp("live-cli"))


def write_fleet(path, fleet, operations="silence_s = 1.0\nstall_s = 1.0\nmode_s = 0.8\n"):
    path.write_text(fleet_toml(fleet) + "\n[operations]\n" + operations)
    return path


def test_dispatch_run_against_a_mock_fleet(plan_dir, tmp_path, capsys):
    rec = tmp_path / "record"
    with flying_fleet(plan_dir, rec, schedule=[FlightEvent("lose", 3, 7 * 3600)]) as (mocks, fleet):
        fleet_file = write_fleet(tmp_path / "fleet.toml", fleet)
        code = main(["run", str(plan_dir), "--fleet", str(fleet_file), "--arm", "--log", str(tmp_path / "run.jsonl"),
                     "--report", str(tmp_path / "report.json"), "--max-time", "60", "--timeout", "0.3",
                     "--adaptive", "--quiet"])
    out = capsys.readouterr()
    assert code == 0, out.err
    sp = load_search_plan(plan_dir)
    assert out.out.startswith(f"{sp.n_points} of {sp.n_points} detection points searched")
    assert out.err == ""  # --quiet: no live view
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["complete"] and report["searched"] == sp.n_points and report["water_fraction"] > 0.999
    assert {v["name"]: v["status"] for v in report["vehicles"]}["uuv3"] == "lost"
    assert report["replans"] and report["replans"][0]["ok"]
    assert (tmp_path / "report.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "what was searched" in (tmp_path / "report.html").read_text()
    events = read_log(tmp_path / "run.jsonl")
    assert events[0].kind == "run_started" and events[-1].kind == "run_ended" and events[-1].complete
    flights = read_flights(rec, sp.frame)
    assert set(visits(sp.points, flights)) == set(range(sp.n_points))
    assert water_covered(small_scenario(), flights) == 1.0


@pytest.mark.parametrize("operations, key", [
    ("silence = 3\n", "operations.silence"),
    ("silence_s = -1\n", "operations.silence_s"),
    ('failure_states = ["BROKEN"]\n', "operations.failure_states"),
])
def test_a_bad_operations_table_is_one_line(plan_dir, tmp_path, capsys, operations, key):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n[operations]\n' + operations)
    assert main(["run", str(plan_dir), "--fleet", str(fleet), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(fleet) in err and key in err


@pytest.mark.parametrize("kind", BAD_FLEET_FILES)
def test_an_unreadable_fleet_file_is_one_line_exit_2(plan_dir, tmp_path, capsys, kind):
    make, words = BAD_FLEET_FILES[kind]
    fleet = tmp_path / "fleet.toml"
    make(fleet)
    assert main(["run", str(plan_dir), "--fleet", str(fleet), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"dispatch: error: {fleet}: ") and err.count("\n") == 1 and words in err


_opened: list[str] | None = None  # while a test counts them, the files Python opens


def _count_opens(event, args):
    if event == "open" and _opened is not None and isinstance(args[0], (str, bytes, os.PathLike)):
        _opened.append(os.fsdecode(args[0]))


def test_the_fleet_file_is_read_once_for_its_vehicles_and_operations(plan_dir, tmp_path):
    global _opened
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n'
                     '[operations]\nsilence_s = 7\n')
    sys.addaudithook(_count_opens)  # audit hooks cannot be removed: this one counts only while _opened is a list
    _opened = []
    try:
        op = FleetOperation(plan_dir, str(fleet))
    finally:
        opened, _opened = _opened, None
    assert op.settings.silence_s == 7.0 and op.fleet.names() == ["uuv1"]
    assert opened.count(str(fleet)) == 1


def test_the_fleet_state_is_built_only_when_the_view_draws(plan_dir, tmp_path, udp_port):
    """dispatch run turns every 50 ms; the view (not a terminal: every 10 s, or on a status change)
    must not cost a state of the fleet each turn.  The view's clock stands still."""
    import io

    from dispatch.live.view import LiveView

    fleet = tmp_path / "fleet.toml"
    fleet.write_text("".join(f'[vehicles.{n}]\nconnection = "udpout:127.0.0.1:{udp_port}"\nsystem_id = {i}\n'
                             for i, n in enumerate((v.name for v in load_search_plan(plan_dir).vehicles), 1)))
    out = io.StringIO()
    log = tmp_path / "run.jsonl"
    op = FleetOperation(plan_dir, fleet, heartbeat_timeout=60, log=log, view=LiveView(out, clock=lambda: 100.0))
    built = []
    state = op.state
    op.state = lambda: built.append(1) or state()
    with op:
        turns = [op.poll(0.0) for _ in range(30)]
        built_in_turns = len(built)
    events = [e.kind for turn in turns for e in turn]
    forced = sum(1 for turn in turns if any(isinstance(e, (StatusChanged, ReplanFinished)) for e in turn))
    assert built_in_turns == 1 + forced < 30  # the first drawing, then only the forced ones
    assert out.getvalue().count("coverage") == built_in_turns + 1  # and each state built was drawn (+ close)
    logged = [e.kind for e in read_log(log)]
    assert events[0] == "run_started" and logged[:-1] == events and logged[-1] == "run_ended"  # every event kept


def test_resume_needs_a_run_log(plan_dir, tmp_path, capsys):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n')
    assert main(["run", str(plan_dir), "--fleet", str(fleet), "--resume", str(tmp_path / "none.jsonl")]) == 2
    assert "none.jsonl: file not found" in capsys.readouterr().err
    log = tmp_path / "bad.jsonl"
    log.write_text('{"event": "run_started", "t": 1, "vehicles": ["uuv1"]}\n{"event": "nonsense", "t": 2}\n')
    assert main(["run", str(plan_dir), "--fleet", str(fleet), "--resume", str(log)]) == 2
    err = capsys.readouterr().err
    assert "bad.jsonl: line 2: not a run-log event" in err and err.count("\n") == 1
    empty = tmp_path / "old-plan"
    empty.mkdir()
    (empty / "summary.json").write_text(json.dumps({"vehicles": []}))
    assert main(["run", str(empty), "--fleet", str(fleet)]) == 2
    assert "items.json: file not found" in capsys.readouterr().err


def _start_by_hand(port: int, system_id: int) -> None:
    """Another ground station arms the vehicle and starts its mission."""
    import socket

    mav = mavlink2.MAVLink(None, 250, 190)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for command, p in ((224, (1.0, 0.0)), (400, (1.0, 0.0)), (300, (0.0, 0.0))):
            msg = mav.command_long_encode(system_id, 1, command, 0, *p, 0, 0, 0, 0, 0)
            sock.sendto(msg.pack(mav), ("127.0.0.1", port))
            time.sleep(0.05)
    finally:
        sock.close()


def test_without_arm_it_waits_for_a_start_by_hand_async(plan_dir, tmp_path):
    async def follow(op, mocks):
        seen, started = [], False
        async for event in op.events():
            seen.append(event)
            if not started and sum(e.kind == "upload_finished" for e in seen) == 4:
                started = True
                assert all(op.ledger.books[n].status == "waiting" for n in op.ledger.books)
                for m in mocks:
                    threading.Thread(target=_start_by_hand, args=(m.port, m.system_id)).start()
        return seen

    with flying_fleet(plan_dir, tmp_path / "record") as (mocks, fleet):
        op = FleetOperation(plan_dir, fleet, settings=FAST, policy=quick_policy, max_seconds=30, **LINK)
        events = asyncio.run(follow(op, mocks))
    assert not any(e.kind == "start" for e in events)  # it never armed anything itself
    assert {e.vehicle for e in events if isinstance(e, StatusChanged) and e.status == "running"} == {
        "uuv1", "uuv2", "uuv3", "uuv4"}
    assert op.ended.complete


def test_a_policy_of_ones_own_decides_the_replan(plan_dir, tmp_path):
    """A script's policy: everything the lost vehicle leaves goes to uuv4, in the order given."""
    asked = []

    def to_uuv4(request):
        asked.append(request)
        mine = tuple(p for p in request.remaining if request.owner.get(p) in (None, "uuv4"))
        routes = [PlannedRoute(s.name, tuple(p for p in request.remaining if request.owner.get(p) == s.name))
                  for s in request.survivors if s.name != "uuv4"]
        return ReplanResult(tuple(routes) + (PlannedRoute("uuv4", mine),))

    with flying_fleet(plan_dir, tmp_path / "record", schedule=[FlightEvent("lose", 3, 6 * 3600)]) as (mocks, fleet):
        op = FleetOperation(plan_dir, fleet, settings=FAST, policy=to_uuv4, arm=True, max_seconds=30, **LINK)
        events = list(op)
    assert op.ended.complete, op.ended.reason
    assert asked and {s.name for s in asked[0].survivors} == {"uuv1", "uuv2", "uuv4"}
    first = next(e for e in events if isinstance(e, ReplanFinished))
    lost_left = set(asked[0].remaining) - set(asked[0].owner)
    assert lost_left and lost_left <= set(dict(first.routes)["uuv4"])
    sp = load_search_plan(plan_dir)
    by = visits(sp.points, read_flights(tmp_path / "record", sp.frame))
    assert all(by[p][0] == 4 for p in lost_left)


def test_ctrl_c_stops_following_and_leaves_the_vehicles_flying(plan_dir, tmp_path, capsys):
    """Ctrl-C (a KeyboardInterrupt in the main thread, as the terminal's SIGINT gives) once the vehicles fly:
    exit 130, the line that says so, the log ends with the stop, and every vehicle goes on with its mission."""
    import _thread

    log = tmp_path / "run.jsonl"
    # an eighth of the usual pace (a 25-hour mission in about 9 s): at the usual 1.1 s a loaded machine
    # (CI at load 5) let the whole search end before the Ctrl-C landed, and the run exited 0
    with flying_fleet(plan_dir, tmp_path / "record", scale=SCALE / 8) as (mocks, fleet):
        fleet_file = write_fleet(tmp_path / "fleet.toml", fleet)
        interrupted = threading.Event()

        def press_ctrl_c():
            # once every vehicle is armed and has reached an item; bounded, so the test ends either way
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline and not all(m.armed and m.reached for m in mocks):
                time.sleep(0.02)
            pressed_at.append(time.monotonic())
            interrupted.set()
            _thread.interrupt_main()

        pressed_at: list[float] = []
        presser = threading.Thread(target=press_ctrl_c, daemon=True)
        presser.start()
        code = main(["run", str(plan_dir), "--fleet", str(fleet_file), "--arm", "--log", str(log),
                     "--max-time", "60", "--timeout", "0.3", "--adaptive", "--quiet"])
        returned_at = time.monotonic()
        presser.join(5.0)
        assert interrupted.is_set()
        reached_at_stop = [len(m.reached) for m in mocks]
        armed_at_stop = [m.armed for m in mocks]
        # the vehicles were left as they were: armed, and still flying their missions
        moved = all(m.wait_for(lambda m=m, n=n: len(m.reached) > n, timeout=20.0)
                    for m, n in zip(mocks, reached_at_stop) if m.mission_state != 5)  # 5: MISSION_STATE_COMPLETE
    out = capsys.readouterr()
    # what to look at when it fails: when the Ctrl-C came against the run's return, and the run's last events
    story = (f"pressed {returned_at - pressed_at[0]:.2f} s before the run returned; "
             f"the log ends {[(e.kind, getattr(e, 'reason', '')) for e in read_log(log)[-4:]]}; stderr {out.err!r}")
    assert code == 130, story
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the run put Python's own handler back
    assert out.err.strip().splitlines()[-1] == (
        "dispatch: stopped following the fleet; the vehicles go on with the missions they hold "
        f"(carry on with --resume {log})"), out.err
    assert all(armed_at_stop) and moved
    events = read_log(log)
    assert events[-1].kind == "run_ended" and events[-1].reason.startswith("stopped by the user")
    assert not events[-1].complete

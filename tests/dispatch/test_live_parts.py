"""The pieces of dispatch.live on their own: events and the log, the [operations] table, the view."""

from __future__ import annotations

import io
import json
import math

import pytest

from dispatch.fleet import FleetFileError, load_fleet
from dispatch.live.engine import FleetState, VehicleState
from dispatch.live.events import (ItemReached, ReplanFinished, RunStarted, UploadStarted, event_from_dict,
                                  item_from_row, item_row)
from dispatch.live.log import RunLog, RunLogError, read_log
from dispatch.live.settings import OperationSettings, load_operation_settings
from dispatch.live.view import LiveView, render
from missionplan.mission import MavCmd, MavFrame, MissionItem


def test_events_survive_the_log(tmp_path):
    item = MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT, param1=120.0, param4=math.nan,
                       x=19.5123456789, y=114.5, z=-30.0)
    events = [RunStarted(1.0, "out", "s", ("uuv1",), 3),
              UploadStarted(2.0, "uuv1", 1, (item_row(item),), (None, 2), 0, 0, None),
              ItemReached(3.0, "uuv1", 1, 2, 2, 19.5, 114.5),
              ReplanFinished(4.0, 1, True, "", 0.5, (("uuv1", (0, 1)),), (("uuv1", 3.25),), (2,), 1.5, ("a",))]
    log = RunLog(tmp_path / "run.jsonl")
    for e in events:
        log.write(e)
    log.close()
    with open(tmp_path / "run.jsonl", "a") as f:
        f.write('{"event": "reached", "t": 5.0, "vehi')  # the write a crash cut short
    back = read_log(tmp_path / "run.jsonl")
    assert back[0] == events[0] and back[2] == events[2] and back[3] == events[3]
    assert back[3].longest_h == 3.25
    got = item_from_row(back[1].items[0])
    assert math.isnan(got.param4) and (got.x, got.y, got.z, got.param1) == (item.x, item.y, item.z, item.param1)
    for line in (tmp_path / "run.jsonl").read_text().splitlines()[:-1]:
        json.loads(line)  # strict JSON: no NaN
    with pytest.raises(ValueError):
        event_from_dict({"event": "reached"})


def test_a_log_that_is_not_a_run_log(tmp_path):
    path = tmp_path / "x.jsonl"
    path.write_text('{"event": "reached", "t": 1}\n')
    with pytest.raises(RunLogError, match="does not start with a run_started event"):
        read_log(path)


def test_the_operations_table_and_its_defaults(tmp_path):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n')
    assert load_operation_settings(fleet) == OperationSettings()
    assert (OperationSettings().silence_s, OperationSettings().stall_s) == (30.0, 600.0)
    fleet.write_text(fleet.read_text() + '[operations]\nsilence_s = 5\nfailure_states = ["EMERGENCY"]\n'
                                         'replan = false\n')
    s = load_operation_settings(fleet)
    assert (s.silence_s, s.failure_codes, s.replan) == (5.0, frozenset({6}), False)
    assert load_fleet(fleet).names() == ["uuv1"]  # dispatch upload takes the same file


def test_the_view_draws_one_line_a_vehicle_in_place_on_a_terminal():
    v = VehicleState("uuv1", "running", "", 1, 3, 12, 2, 5, 21.5, 6.2, 75.0, 0.4, 19.5, 114.5, 30.0, 80)
    lost = VehicleState("uuv2", "lost", "silent for 31.0 s (silence_s 30)", 1, 2, 12, 1, 0, 0, 0, None, 31.0,
                        None, None, None, None)
    state = FleetState(0.0, 65.0, 40, 3, (v, lost), 1, True)
    lines = render(state)
    assert lines[0] == "coverage 3/40 points (7.5%) · re-plans 1 (re-planning) · 0:01:05"
    assert lines[1].startswith("uuv1  running  items 3/12  points 2 done, 5 ahead  left 21.5 nmi 6.2 h  eta 0:01:15")
    assert "battery 80%" in lines[1] and lines[2] == "uuv2  lost     silent for 31.0 s (silence_s 30)"

    class Tty(io.StringIO):
        def isatty(self):
            return True

    out = Tty()
    view = LiveView(out)
    view.update(state, force=True)
    view.update(state, force=True)
    text = out.getvalue()
    assert text.count("\x1b[3F") == 1 and text.count("coverage") == 2  # the second drawing over the first


def test_the_view_shows_idle_vehicles_and_the_stand_ins_called_in():
    idle = VehicleState("uuv5", "idle", "unreachable: not heard for 30 s (silence_s); it cannot stand in", None, 0,
                        0, 0, 0, 0.0, 0.0, None, None, None, None, None, None)
    called = VehicleState("uuv6", "running", "", 1, 1, 9, 0, 4, 12.0, 3.5, None, 0.2, 19.5, 114.5, 30.0, None,
                          stand_in=2)
    lines = render(FleetState(0.0, 5.0, 40, 3, (idle, called), 2, False))
    assert lines[1] == "uuv5  idle     unreachable: not heard for 30 s (silence_s); it cannot stand in  not heard yet"
    assert lines[2].startswith("uuv6  running  items 1/9") and lines[2].endswith("  stand-in (re-plan 2)")


@pytest.mark.parametrize("when, seconds", [("40h", 40 * 3600.0), ("90m", 5400.0), ("30s", 30.0), ("3600", 3600.0),
                                           (" 1.5H ", 5400.0), ("25%", 1800.0)])
def test_the_demo_reads_a_time_as_the_mocks_do(when, seconds):
    from dispatch.live.demo import parse_flight
    from sitl_mocks.schedule import FlightEvent

    assert parse_flight("lose", f"uuv1@{when}", {"uuv1": 7200.0}) == ("lose", "uuv1", seconds)
    if not when.endswith("%"):
        assert FlightEvent.parse("lose", f"2@{when}").at_s == seconds


@pytest.mark.parametrize("when", ["-1h", "soon", "h", ""])
def test_the_demo_refuses_a_time_it_cannot_read(when):
    from dispatch.live.demo import parse_flight
    from missionplan.errors import UserInputError

    with pytest.raises(UserInputError, match="--lose"):
        parse_flight("lose", f"uuv1@{when}", {"uuv1": 7200.0})


def test_a_misspelled_operations_key_is_named_as_the_fleet_files_are(tmp_path):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text('[vehicles.uuv1]\nconnection = "udpout:127.0.0.1:9"\nsystem_id = 1\n[operations]\nsilence = 3\n')
    with pytest.raises(FleetFileError) as info:
        load_operation_settings(fleet)
    assert str(info.value) == (f"{fleet}: operations.silence: unknown key (did you mean silence_s? allowed: "
                               "failure_states, mode_s, replan, silence_s, stall_distance_m, stall_s)")


def test_the_run_report_says_how_many_datagrams_a_link_ignored():
    from dispatch.live.report import OperationReport, VehicleOutcome

    def outcome(name, strangers):
        return VehicleOutcome(name, "complete", "", (1, 2), 4, 10.0, 1, None, strangers)

    report = OperationReport("s", "out", 0.0, 1.0, True, "done", 2, 2, 1.0, (), 0.0,
                             (outcome("uuv1", 7), outcome("uuv2", 0)), ())
    lines = report.lines()
    assert lines[1].endswith("1 mission(s); 7 datagrams from other addresses ignored")
    assert lines[2].endswith("1 mission(s)")
    assert [v["strangers"] for v in report.to_dict()["vehicles"]] == [7, 0]

"""``missionplan route``: CSV in, JSON out; bad CSVs fail in one line with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from missionplan.cli import main
from missionplan.routing.standalone import read_points_csv, route_points


def write_csv(path, pts, header="x,y"):
    path.write_text(header + "\n" + "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in pts))
    return path


def test_route_command_writes_complete_routes(tmp_path, capsys):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-30, 30, (45, 2))
    src = write_csv(tmp_path / "pts.csv", pts)
    out = tmp_path / "out.json"
    rc = main(["route", str(src), "--vehicles", "3", "--start", "5,-5", "--seed", "2", "--generations", "60",
               "--population", "30", "--quiet", "-o", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    captured = capsys.readouterr()  # --quiet: no progress, but the result line still
    assert captured.err == ""
    assert captured.out.startswith(f"45 points, 3 vehicle(s): longest {doc['longest']:.3f}, total {doc['total']:.3f}")
    assert sorted(i for r in doc["routes"] for i in r) == list(range(45))
    assert all(len(r) >= 1 for r in doc["routes"]) and len(doc["routes"]) == 3
    start = np.array([5.0, -5.0])
    lengths = [float(np.linalg.norm(np.diff(np.vstack([start, pts[r]]), axis=0), axis=1).sum()) for r in doc["routes"]]
    assert doc["lengths"] == pytest.approx(lengths, abs=1e-6)
    assert doc["longest"] == pytest.approx(max(lengths), abs=1e-6)


def test_closed_routes_from_python(tmp_path):
    pts = np.array([[1.0, 0.0], [2.0, 0.0], [0.0, 3.0], [0.0, 4.0]])
    from dataclasses import replace

    from missionplan.scenario import PlannerParams

    res = route_points(pts, 2, closed=True, params=replace(PlannerParams(), population=20, generations=40, elite=2,
                                                           decomposition="joint"))
    # the optimum: one vehicle out and back along each axis: 4 and 8
    assert sorted(round(r.length_nmi, 9) for r in res.routes) == [4.0, 8.0]


@pytest.mark.parametrize(
    "text, where",
    [
        ("", "line 1"),
        ("1,2\n3,4\n", "line 1"),  # no header
        ("x,y\n", "line 2"),  # header only
        ("x,y\n1,2\n3,abc\n", "line 3"),
        ("x,y\n1,2\nnan,4\n", "line 3"),
        ("x,y\n1,2\n3,inf\n", "line 3"),
        ("x,y\n1,2,3\n", "line 2"),
    ],
)
def test_bad_csv_fails_in_one_line_naming_file_and_line(tmp_path, capsys, text, where):
    src = tmp_path / "bad.csv"
    src.write_text(text)
    out = tmp_path / "out.json"
    rc = main(["route", str(src), "--vehicles", "2", "-o", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert str(src) in err[0] and where in err[0]
    assert not out.exists()


def test_missing_file_and_bad_start(tmp_path, capsys):
    assert main(["route", str(tmp_path / "none.csv"), "-m", "2", "-o", str(tmp_path / "o.json")]) == 2
    src = write_csv(tmp_path / "p.csv", [(1, 2), (3, 4)])
    assert main(["route", str(src), "-m", "2", "--start", "1;2", "-o", str(tmp_path / "o.json")]) == 2
    assert main(["route", str(src), "-m", "3", "--use-every-vehicle", "-o", str(tmp_path / "o.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("missionplan: error:") for e in err)
    assert not (tmp_path / "o.json").exists()


def test_read_points_csv_skips_blank_lines(tmp_path):
    src = tmp_path / "p.csv"
    src.write_text("x, y\n1,2\n\n 3 , 4 \n")
    assert read_points_csv(src).tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_more_vehicles_than_points_leave_the_others_idle_and_the_output_says_so(tmp_path, capsys):
    src = write_csv(tmp_path / "p.csv", [(1, 2), (3, 4)])
    out = tmp_path / "o.json"
    assert main(["route", str(src), "-m", "3", "-o", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    # each point to a vehicle of its own (the longest route is then the farther point alone)
    assert sorted(len(r) for r in doc["routes"]) == [0, 1, 1]
    assert doc["idle"] == [i for i, r in enumerate(doc["routes"]) if not r]
    assert doc["lengths"][doc["idle"][0]] == 0.0
    assert "1 idle" in capsys.readouterr().out

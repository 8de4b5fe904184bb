"""The error policy of missionplan/errors.py, held to the code.

Every error the project raises derives from MissionPlanError: a user's mistake is a
UserInputError (exit 2), anything else a MissionPlanError (exit 1).  The only built-in
exceptions raised are those of Python's protocols: KeyError (a lookup by name), TypeError (an
argument of the wrong type) and AttributeError (no such attribute).
"""

from __future__ import annotations

import argparse
import ast
import builtins
from pathlib import Path

import numpy as np
import pytest

from dispatch.fleet import FleetFileError
from missionplan import errors
from missionplan.bench.instances import BenchInputError
from missionplan.cli import main, run_command

ROOT = Path(__file__).resolve().parents[1]
BUILTIN_EXCEPTIONS = {name for name, value in vars(builtins).items()
                      if isinstance(value, type) and issubclass(value, BaseException)}
ALLOWED_BUILTINS = {"AttributeError", "KeyError", "TypeError"}  # Python's own protocols


def raised_builtins(package: str) -> list[str]:
    out = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(exc, ast.Name) and exc.id in BUILTIN_EXCEPTIONS - ALLOWED_BUILTINS:
                    out.append(f"{path.relative_to(ROOT)}:{node.lineno}: raise {exc.id}")
    return out


@pytest.mark.parametrize("package", ["missionplan", "dispatch"])
def test_only_project_errors_are_raised(package):
    assert raised_builtins(package) == []


def test_every_missionplan_exception_class_derives_from_missionplanerror():
    found = []
    for path in sorted((ROOT / "missionplan").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and any(
                    isinstance(b, ast.Name) and b.id in BUILTIN_EXCEPTIONS for b in node.bases):
                found.append(f"{path.relative_to(ROOT)}: {node.name}")
    # errors.py's MissionPlanError(Exception) and UserInputError(MissionPlanError, ValueError) only
    assert found == ["missionplan/errors.py: MissionPlanError", "missionplan/errors.py: UserInputError"]


USER = [errors.UserInputError, errors.ScenarioError, errors.MissionFileError, FleetFileError, BenchInputError]
OTHER = [errors.MissionPlanError, errors.CoverageError, errors.InfeasiblePlanError, errors.InternalError]


def _raising_parser(exc: Exception) -> argparse.ArgumentParser:
    def boom(args):
        raise exc

    parser = argparse.ArgumentParser(prog="x")
    parser.set_defaults(func=boom)
    return parser


@pytest.mark.parametrize("prog", ["missionplan", "dispatch"])
@pytest.mark.parametrize("cls", USER + OTHER, ids=lambda c: c.__name__)
def test_the_clis_map_each_error_to_its_exit_status(cls, prog, capsys):
    exc = cls("something is wrong", file="f.toml", key="k") if cls in USER else cls("something failed")
    rc = run_command(prog, _raising_parser(exc), [])
    err = capsys.readouterr().err
    if cls in USER:
        assert rc == 2 and err == f"{prog}: error: f.toml: k: something is wrong\n"
    else:
        assert rc == 1 and err == f"{prog}: something failed\n"


def test_a_broken_route_is_an_internal_error_exit_1(monkeypatch, tmp_path, capsys):
    """missions.py refuses a route that does not start at the vehicle's start: the router's fault,
    so the plan command says so with exit 1 (it was a ValueError and a traceback)."""
    import missionplan.routing as routing

    real = routing.route_scenario

    def shifted(scenario, layout, **kw):
        result = real(scenario, layout, **kw)
        first = result.routes[0]
        moved = routing.VehicleRoute(first.name, first.order, np.asarray(first.path_xy) + 1.0, first.kinds,
                                     first.length_nmi, first.time_h, first.feasible)
        return routing.RoutingResult((moved,) + result.routes[1:], result.history, result.seconds)

    monkeypatch.setattr(routing, "route_scenario", shifted)
    scenario = tmp_path / "s.toml"
    text = (ROOT / "examples" / "circular.toml").read_text()
    assert "generations = 2500" in text
    scenario.write_text(text.replace("generations = 2500", "generations = 5"))
    rc = main(["plan", str(scenario), "-o", str(tmp_path / "out"), "--quiet", "--no-plots"])
    captured = capsys.readouterr()
    assert rc == 1, captured.err
    assert captured.err.startswith("missionplan: the route starts at ") and captured.err.count("\n") == 1
    assert not (tmp_path / "out").exists()

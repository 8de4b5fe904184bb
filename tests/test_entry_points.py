"""The commands exist: ``python -m missionplan``, and the console scripts declared in pyproject.toml."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {"missionplan": "missionplan.cli:main", "dispatch": "dispatch.cli:main", "sitl-mocks": "sitl_mocks.cli:main"}


def run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True, timeout=60, cwd=ROOT)


def test_python_m_missionplan_help():
    proc = run(sys.executable, "-m", "missionplan", "--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: missionplan")
    assert "validate" in proc.stdout
    assert "Traceback" not in proc.stderr


def test_python_m_missionplan_without_a_command_is_a_usage_error():
    proc = run(sys.executable, "-m", "missionplan")
    assert proc.returncode == 2
    assert "usage: missionplan" in proc.stderr and "Traceback" not in proc.stderr


def test_console_scripts_are_declared_in_pyproject():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    for name, target in SCRIPTS.items():
        assert declared.get(name) == target, (name, declared)


def _script_path(name: str) -> Path:
    return Path(sysconfig.get_path("scripts")) / (name + (".exe" if os.name == "nt" else ""))


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_console_script_runs(name):
    module, func = SCRIPTS[name].split(":")
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} does not exist yet (another engineer's package)")
    eps = importlib.metadata.entry_points(group="console_scripts", name=name)
    assert eps, f"{name} is not installed as a console script (reinstall: pip install -e .)"
    (ep,) = tuple(eps)
    assert ep.value == SCRIPTS[name]
    assert callable(ep.load())
    script = _script_path(name)
    assert script.exists(), script
    proc = run(str(script), "--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: {name}"), proc.stdout[:200]
    assert "Traceback" not in proc.stderr

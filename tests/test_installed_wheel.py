"""The package as `pip install .` installs it: a wheel built from this checkout, unpacked into a
folder of its own, run with the checkout out of sys.path.

The tests elsewhere import the checkout itself (pytest runs from it), so they cannot tell whether
the wheel holds the files the commands read at run time; these can.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = json.loads((ROOT / "tests" / "data" / "paper" / "reference.json").read_text())
JUNK = shutil.ignore_patterns(".*", "__pycache__", "*.egg-info", "build", "dist", "out")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The wheel's contents unpacked, as pip lays out a pure-Python wheel in site-packages."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=JUNK, symlinks=True)  # a clone's files; the build writes here, not in ROOT
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(src)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("uuv_missionplan-*.whl")
    target = tmp / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(target)
    return target


def run_installed(site: Path, cwd: Path, *argv: str, **env: str) -> subprocess.CompletedProcess:
    environ = {**os.environ, "PYTHONPATH": str(site), **env}
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=300, cwd=cwd, env=environ)


def test_the_wheel_ships_the_bench_scenarios_and_the_papers_figures(site):
    shipped = site / "missionplan" / "bench" / "scenarios"
    for rel in ["circular.toml", "rectangular.toml", "irregular.toml",
                *(f"paper/{a}-r5.toml" for a in ("circular", "rectangular", "irregular")),
                *(f"extended/{k}{i}.toml" for k in "CRI" for i in range(1, 6))]:
        assert not (shipped / rel).is_symlink()
        assert (shipped / rel).read_bytes() == (ROOT / "examples" / rel).read_bytes(), rel
    assert not list(shipped.rglob("*.py"))  # the example scripts are not package modules
    assert json.loads((site / "missionplan" / "data" / "paper_reference.json").read_text()) == REFERENCE


def test_missionplan_bench_runs_from_the_installed_package(site, tmp_path):
    """One tiny real case end to end. NUMBA_DISABLE_JIT: the fresh copy would otherwise compile the
    GA kernels (numba caches by source path), which is not what this test is about."""
    probe = run_installed(site, tmp_path, "-c", "import missionplan, sys; print(missionplan.__file__)")
    assert probe.returncode == 0 and Path(probe.stdout.strip()).is_relative_to(site), probe.stdout + probe.stderr
    proc = run_installed(site, tmp_path, "-m", "missionplan", "bench", "--instances", "extended", "--only", "C1",
                         "--runs", "1", "--population", "4", "--generations", "2", "--no-figures", "--quiet",
                         "-o", "out", NUMBA_DISABLE_JIT="1")
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads((tmp_path / "out" / "results.json").read_text())
    c1 = data["extended"]["C1"]
    assert Path(c1["scenario"]).is_relative_to(site)  # read from the installed copy, not from a checkout
    assert c1["paper"] == REFERENCE["table6_mean_std"]["C1"]
    assert set(c1["modes"]) == {"paper", "default"}
    for mode in c1["modes"].values():
        (run,) = mode["runs"]
        assert run["coverage_verified"] and run["points"] > 0


def test_every_bench_instance_loads_from_the_installed_package(site, tmp_path):
    code = ("from pathlib import Path; from missionplan.bench import bench_instances; "
            "from missionplan.scenario import load_scenario\n"
            "for inst in bench_instances('all'):\n"
            "    s = load_scenario(inst.scenario_path)\n"
            "    print(inst.key, inst.scenario_path, len(s.vehicles))\n")
    proc = run_installed(site, tmp_path, "-c", code)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [line.split() for line in proc.stdout.splitlines()]
    assert len(rows) == 3 + 3 + 15
    assert all(Path(path).is_relative_to(site) for _, path, _ in rows)
    assert {key for key, _, _ in rows if key.startswith("four/")} == {"four/circular", "four/rectangular",
                                                                     "four/irregular"}

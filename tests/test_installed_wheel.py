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


KERNEL_MODULES = ("routing/_kernels.py", "routing/_search_kernels.py", "routing/_visibility.py", "layout/_cells.py")
PREPARE_ALL = ("import json, sys\n"
               "from missionplan.routing.jit import prepare_kernels\n"
               "from missionplan.routing import _kernels, _search_kernels, _visibility\n"
               "from missionplan.layout import _cells\n"
               "sets = [m.KERNELS for m in (_kernels, _search_kernels, _visibility, _cells) if m.__name__.endswith(sys.argv[1])]\n"
               "s = prepare_kernels(sets)\n"
               "print(json.dumps({'kernels': s.kernels, 'compiled': s.compiled, 'cache_dir': s.cache_dir}))\n")


def _declared_kernels(package: Path, modules=KERNEL_MODULES) -> int:
    """Kernels declared in the sources, counted from the text (one decorator each)."""
    return sum((package / m).read_text().count("@KERNELS.kernel(") for m in modules)


def test_the_wheel_holds_numbas_cache_of_every_kernel_and_the_first_run_compiles_none(site, tmp_path):
    """The install-time compile (setup.py, missionplan/routing/prebuild.py): the first run of a fresh
    install, with an empty NUMBA_CACHE_DIR, loads every kernel from the installed cache."""
    cache = site / "missionplan" / "_kernel_cache"
    declared = _declared_kernels(site / "missionplan")
    assert declared >= 43
    assert len(list(cache.glob("*.nbi"))) == declared and len(list(cache.glob("*.nbc"))) == declared
    (tmp_path / "numba").mkdir()
    proc = run_installed(site, tmp_path, "-c", PREPARE_ALL, "", NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    stats = json.loads(proc.stdout)
    assert stats == {"kernels": declared, "compiled": 0, "cache_dir": str(cache)}
    assert not list((tmp_path / "numba").rglob("*.nbi"))  # nothing written where numba would cache otherwise


def test_an_edited_kernel_module_is_compiled_again_into_the_installed_cache(site, tmp_path):
    """The installed cache's stamp is the kernel modules' content: after an edit the entries no longer
    match, numba compiles and writes them again; the next run loads them."""
    copy = tmp_path / "site"
    shutil.copytree(site, copy)
    cells = copy / "missionplan" / "layout" / "_cells.py"
    cells.write_text(cells.read_text() + "\n# edited after the install\n")
    declared = _declared_kernels(copy / "missionplan", ("layout/_cells.py",))
    for compiled in (declared, 0):
        proc = run_installed(copy, tmp_path, "-c", PREPARE_ALL, "_cells", NUMBA_CACHE_DIR=str(tmp_path / "numba"))
        assert proc.returncode == 0, proc.stderr[-3000:]
        stats = json.loads(proc.stdout)
        assert stats == {"kernels": declared, "compiled": compiled, "cache_dir": str(copy / "missionplan" / "_kernel_cache")}

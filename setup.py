"""The build hook that compiles the numba kernels at install time, on the installing machine.

Everything else about the package is in pyproject.toml.  After the usual ``build_py`` (for
``pip install -e .``: in the source tree) it runs ``missionplan/routing/prebuild.py``, which fills
``missionplan/_kernel_cache`` with numba's cache of every kernel set (see missionplan.routing.jit).
A failure there never fails the install: the kernels then compile on first use, as before.
``MISSIONPLAN_PREBUILD=0`` skips it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


class build_py_and_kernels(build_py):
    def run(self):
        super().run()
        root = HERE if getattr(self, "editable_mode", False) else Path(self.build_lib).resolve()
        if os.environ.get("MISSIONPLAN_PREBUILD", "1").lower() in ("0", "off", "no"):
            shutil.rmtree(root / "missionplan" / "_kernel_cache", ignore_errors=True)  # none left from a build before
            return
        script = root / "missionplan" / "routing" / "prebuild.py"
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # numba must not write elsewhere
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(script), str(root)], env=env, cwd=str(root))
        took = time.perf_counter() - t0
        if rc == 0:
            print(f"missionplan: numba kernels compiled at install time in {took:.0f} s", file=sys.stderr)
        else:
            print("missionplan: the numba kernels were not compiled at install time; they compile on first use",
                  file=sys.stderr)


setup(cmdclass={"build_py": build_py_and_kernels})

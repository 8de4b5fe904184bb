"""The first run after install against a warm one: numba compile time, and the longest silence.

    python benchmarks/first_run.py [SCENARIO] [--only plan|demo] [--warm-repeat 1] [--install] [--json OUT]

``--install``: first installs this checkout as a user does (``pip install --no-deps --target``, in
pip's isolated build environment), once without and once with the install-time compile
(``MISSIONPLAN_PREBUILD=0`` / default), prints the wall and CPU time of both, and then runs the
commands from that install (outside the checkout) instead.  Without it the runs use the checkout
with the installed kernel cache switched off (``MISSIONPLAN_KERNEL_CACHE=off``): a cold run then
compiles every kernel at run time, which is what this script measured before kernels were
compiled at install time, and what a failed install-time compile falls back to.

Runs, each in a fresh process, ``missionplan plan SCENARIO -o TMP`` and then
``dispatch demo SCENARIO -o TMP``, first with an empty numba cache (``NUMBA_CACHE_DIR`` set to
a new temporary folder: what a user meets right after ``pip install``), then again with the
cache that run left ("warm").  Progress stays on, as a user sees it.  For each run it prints
the wall and CPU time of the process, the wall and CPU seconds numba spent compiling (from
numba's own ``numba:compile`` events, recorded inside the child process), and the longest time
with no new line on stderr (process start to the first line and the last line to the exit
included).  For the cold runs it breaks the compile time down by kernel module (a module's
kernels with the numba helpers compiled for them) and lists the functions that took longest
("self": without the functions compiled inside them; a function compiled for several argument
types counts each).  CPU seconds are the steadier figure on a shared machine."""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIO = ROOT / "examples" / "irregular.toml"

# Runs inside the child: records numba's compile events, then runs the real command-line entry point.
CHILD = r"""
import atexit, json, os, sys, threading, time
from numba.core import event

records, stacks = [], {}

class _Recorder(event.Listener):
    def on_start(self, ev):
        stacks.setdefault(threading.get_ident(), []).append([time.perf_counter(), time.thread_time(), 0.0, 0.0])

    def on_end(self, ev):
        stack = stacks[threading.get_ident()]
        t0, c0, nested, nested_cpu = stack.pop()
        took, cpu = time.perf_counter() - t0, time.thread_time() - c0
        if stack:
            stack[-1][2] += took
            stack[-1][3] += cpu
        f = ev.data["dispatcher"].py_func
        records.append({"kernel": f.__name__, "module": f.__module__, "args": str(ev.data["args"]),
                        "seconds": took, "self": took - nested, "cpu": cpu, "self_cpu": cpu - nested_cpu,
                        "top": not stack})

event.register("numba:compile", _Recorder())
atexit.register(lambda: open(os.environ["FIRST_RUN_EVENTS"], "w").write(json.dumps(records)))
prog, entry = sys.argv[1], sys.argv[2]
sys.argv = [prog] + sys.argv[3:]
module, func = entry.split(":")
sys.exit(getattr(__import__(module, fromlist=[func]), func)())
"""

ENTRY = {"missionplan": "missionplan.cli:main", "dispatch": "dispatch.cli:main"}


def install(target: Path, prebuild: bool) -> dict:
    """``pip install --no-deps --target TARGET`` of this checkout; returns its wall and CPU seconds."""
    env = dict(os.environ, MISSIONPLAN_PREBUILD="1" if prebuild else "0")
    env.pop("NUMBA_CACHE_DIR", None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(ROOT)],
                   env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cached = len(list((target / "missionplan" / "_kernel_cache").glob("*.nbc")))
    return {"wall": wall, "cpu": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
            "cached_kernels": cached}


def run(argv: list[str], cache_dir: Path, site: Path | None = None) -> dict:
    """Runs one command in a fresh process (from the install in ``site``, else from the checkout
    without the installed kernel cache); returns wall time, compile records and stderr timing."""
    with tempfile.TemporaryDirectory(prefix="first_run.events.") as tmp:
        events = Path(tmp) / "events.json"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), FIRST_RUN_EVENTS=str(events))
        if site is None:
            env["MISSIONPLAN_KERNEL_CACHE"] = "off"
            cwd = ROOT
        else:
            env["PYTHONPATH"] = str(site)  # the install (the dependencies come from this interpreter's)
            cwd = site.parent  # not the checkout: its missionplan/ would come first
        cmd = [sys.executable, "-c", CHILD, argv[0], ENTRY[argv[0]], *argv[1:]]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=cwd)
        stamps: list[tuple[float, str]] = []
        out: list[str] = []
        reader = threading.Thread(target=lambda: out.extend(proc.stdout), daemon=True)
        reader.start()
        for line in proc.stderr:
            stamps.append((time.perf_counter() - t0, line.rstrip("\n")))
        rc = proc.wait()
        reader.join()
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if rc != 0:
            tail = "\n".join(s for _, s in stamps[-5:])
            raise SystemExit(f"{' '.join(argv)} failed ({rc}):\n{tail}")
        records = json.loads(events.read_text()) if events.exists() else []
    times = [0.0] + [t for t, _ in stamps] + [wall]
    gaps = [(b - a, i) for i, (a, b) in enumerate(zip(times[:-1], times[1:]))]
    gap, where = max(gaps)
    before = stamps[where - 1][1] if where >= 1 else "(process start)"
    return {"wall": wall, "cpu": cpu, "records": records, "silence": gap, "silence_after": before.strip()[:70],
            "lines": len(stamps), "compile": sum(r["seconds"] for r in records if r["top"]),
            "compile_cpu": sum(r["cpu"] for r in records if r["top"])}


def print_run(name: str, r: dict) -> None:
    print(f"{name:<12}{r['wall']:>9.1f}{r['cpu']:>8.1f}{r['compile']:>11.1f}{r['compile_cpu']:>8.1f}"
          f"{len(r['records']):>10}{r['silence']:>10.1f}"
          f"{r['lines']:>7}   {r['silence_after']}")


def print_breakdown(name: str, r: dict, top: int) -> None:
    if not r["records"]:
        print(f"\n{name}: nothing compiled")
        return
    by_module: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for rec in r["records"]:
        if rec["top"]:  # numba's own helpers compiled for a kernel count with the kernel
            by_module[rec["module"]][0] += rec["seconds"]
            by_module[rec["module"]][1] += rec["cpu"]
            by_module[rec["module"]][2] += 1
    print(f"\n{name}: compile seconds by kernel module (wall, CPU, kernels compiled)")
    for mod, (sec, cpu, count) in sorted(by_module.items(), key=lambda kv: -kv[1][1]):
        print(f"  {mod:<44}{sec:>8.1f}{cpu:>8.1f}{count:>6}")
    per_kernel: dict[str, list] = defaultdict(lambda: [0.0, 0])
    for rec in r["records"]:
        per_kernel[rec["kernel"]][0] += rec["self_cpu"]
        per_kernel[rec["kernel"]][1] += 1
    print(f"{name}: the {top} functions that took longest to compile (CPU seconds without the functions "
          "compiled inside them, type specialisations)")
    for k, (cpu, count) in sorted(per_kernel.items(), key=lambda kv: -kv[1][0])[:top]:
        print(f"  {k:<44}{cpu:>8.1f}{count:>6}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", type=Path, default=DEFAULT_SCENARIO)
    ap.add_argument("--only", choices=("plan", "demo"), default=None, help="time only this command")
    ap.add_argument("--warm-repeat", type=int, default=1, help="warm runs per command; the fastest is shown")
    ap.add_argument("--top", type=int, default=8, help="kernels listed per cold run (default 8)")
    ap.add_argument("--install", action="store_true",
                    help="install this checkout first (without, then with the install-time compile) and run from it")
    ap.add_argument("--json", type=Path, default=None, help="also write every run's figures and compile records here")
    args = ap.parse_args(argv)
    scenario = str(args.scenario.resolve())

    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="first_run.") as tmp:
        tmp = Path(tmp)
        site = None
        if args.install:
            for prebuild in (False, True):
                site = tmp / ("site" if prebuild else "site-plain")
                results[f"install{'' if prebuild else ' without compile'}"] = r = install(site, prebuild)
                print(f"pip install --target, {'with' if prebuild else 'without'} the install-time compile: "
                      f"{r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU, {r['cached_kernels']} kernels in its cache")
        commands = {
            "plan": ["missionplan", "plan", scenario, "-o", str(tmp / "plan")],
            "demo": ["dispatch", "demo", scenario, "-o", str(tmp / "demo")],
        }
        print(f"{'run':<12}{'wall s':>9}{'cpu s':>8}{'compile s':>11}{'cpu s':>8}{'compiled':>10}{'silence s':>10}"
              f"{'lines':>7}   longest silence after")
        for name, argv_ in commands.items():
            if args.only and name != args.only:
                continue
            cache = tmp / f"numba-cache-{name}"
            cache.mkdir()
            results[f"{name} cold"] = cold = run(argv_, cache, site)
            print_run(f"{name} cold", cold)
            warm = min((run(argv_, cache, site) for _ in range(max(1, args.warm_repeat))), key=lambda r: r["wall"])
            results[f"{name} warm"] = warm
            print_run(f"{name} warm", warm)
            print(f"{'':<12}cold / warm = {cold['wall'] / warm['wall']:.2f} (wall), {cold['cpu'] / warm['cpu']:.2f} (CPU)")
    print("wall = the whole process, cpu = its user + system CPU seconds; compile = wall and CPU seconds inside "
          "numba compilations (nested ones counted once), compiled = functions numba compiled (its own helpers "
          "included); silence = longest time with no new stderr line")
    for name, r in results.items():
        if name.endswith("cold"):
            print_breakdown(name, r, args.top)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

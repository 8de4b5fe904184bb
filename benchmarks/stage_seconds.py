"""Seconds per stage of ``missionplan plan`` on each example (target: irregular under 10 s in all).

    python benchmarks/stage_seconds.py [--repeat 1] [--seed S] [examples/circular.toml ...]

Runs the real command (``python -m missionplan plan SCENARIO -o TMP --quiet``) in a fresh
process per example and reads the stage times the command itself records in summary.json
(layout, routing, missions, write).  "process" is the wall time of the whole process,
interpreter start, imports and any numba JIT (cached after the first run) included.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = [ROOT / "examples" / f"{name}.toml" for name in ("circular", "rectangular", "irregular")]
STAGES = ("layout", "routing", "missions", "write")
TARGET_S = {"irregular": 10.0}


def time_plan(scenario: Path, seed: int | None) -> dict:
    with tempfile.TemporaryDirectory(prefix="stage_seconds.") as tmp:
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-m", "missionplan", "plan", str(scenario), "-o", str(out), "--quiet"]
        if seed is not None:
            cmd += ["--seed", str(seed)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"{scenario}: missionplan plan failed ({proc.returncode}): {proc.stderr.strip()}")
        summary = json.loads((out / "summary.json").read_text())
    seconds = summary["seconds"]
    row = {stage: float(seconds.get(stage, float("nan"))) for stage in STAGES}
    row["stages"] = sum(row[s] for s in STAGES)
    row["process"] = wall
    row["points"] = summary["detection_points"]
    row["longest_nmi"] = summary["longest_path_nmi"]
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path, default=EXAMPLES)
    ap.add_argument("--repeat", type=int, default=1, help="runs per example; the fastest is shown")
    ap.add_argument("--seed", type=int, default=None)
    args = ap.parse_args(argv)

    header = f"{'example':<14}" + "".join(f"{s:>10}" for s in (*STAGES, "stages", "process")) + f"{'points':>8}{'longest':>9}"
    print(header)
    print("-" * len(header))
    missed = []
    for scenario in args.scenarios:
        rows = [time_plan(scenario, args.seed) for _ in range(max(1, args.repeat))]
        best = min(rows, key=lambda r: r["stages"])
        name = scenario.stem
        print(f"{name:<14}" + "".join(f"{best[s]:>10.2f}" for s in (*STAGES, "stages", "process"))
              + f"{best['points']:>8}{best['longest_nmi']:>9.1f}")
        target = TARGET_S.get(name)
        if target is not None and best["stages"] > target:
            missed.append(f"{name}: {best['stages']:.2f} s > {target:g} s")
    print("seconds; 'stages' = layout + routing + missions + write as recorded by the command, "
          "'process' = the whole command's wall time")
    for m in missed:
        print(f"target missed: {m}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())

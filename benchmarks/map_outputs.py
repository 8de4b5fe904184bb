"""What the maps cost: ``Plan.write`` with and without its maps, each map's seconds and bytes, and the
interactive map's drawing time in a headless Chromium (when one is installed).

    python benchmarks/map_outputs.py [--repeat 3] [--quick] [examples/irregular.toml ...]

Each example is planned once in this process (``--quick``: 100 GA generations, which changes
the routes, not the maps' cost); then the plan is written ``--repeat`` times with maps and
without (``--no-plots``), alternating, and the fastest of each is shown: their difference is
what the maps add to the "write" stage of ``benchmarks/stage_seconds.py``.  The last row is the
synthetic archipelago of the tests (82 islands, about 2000 points, 16 vehicles, made-up
routes; see tests/missionplan/archipelago.py).  The browser time is what the page itself
measures from parsing its data to the first complete drawing (``render_ms`` in
``#render-report``), read with ``chromium --headless --dump-dom``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = [ROOT / "examples" / f"{name}.toml" for name in ("circular", "rectangular", "irregular")]
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1400,900")


def _timed(fn) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def browser_ms(html: Path, chromium: str | None) -> float | None:
    if chromium is None:
        return None
    with tempfile.TemporaryDirectory(prefix="map_outputs.chromium.") as profile:
        proc = subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--dump-dom",
                               html.as_uri()], capture_output=True, text=True, timeout=120)
    m = re.search(r'<pre id="render-report"[^>]*>(.*?)</pre>', proc.stdout, re.S)
    if not m:
        return None
    return float(json.loads(m[1].replace("&quot;", '"').replace("&amp;", "&"))["render_ms"])


def measure(name: str, plan, repeat: int, chromium: str | None) -> dict:
    from missionplan.maps import scene_from_plan
    from missionplan.maps.convergence import plot_convergence
    from missionplan.maps.html import save_html
    from missionplan.maps.png import save_png

    with tempfile.TemporaryDirectory(prefix="map_outputs.") as tmp:
        tmp = Path(tmp)
        with_maps, without = [], []
        for k in range(repeat):
            with_maps.append(_timed(lambda: plan.write(tmp / f"with{k}")))
            without.append(_timed(lambda: plan.write(tmp / f"without{k}", plots=False)))
        parts = {}
        for key, fn in (("scene", lambda: scene_from_plan(plan)),):
            parts[key] = min(_timed(fn) for _ in range(repeat))
        scene = scene_from_plan(plan)
        for key, fn in (("png", lambda: save_png(scene, tmp / "plan.png")),
                        ("html", lambda: save_html(scene, tmp / "plan.html")),
                        ("convergence", lambda: plot_convergence(plan.routing.history, tmp / "convergence.png"))):
            parts[key] = min(_timed(fn) for _ in range(repeat))
        sizes = {k: (tmp / f).stat().st_size for k, f in (("png", "plan.png"), ("html", "plan.html"),
                                                           ("convergence", "convergence.png"))}
        ms = browser_ms(tmp / "plan.html", chromium)
    return {"name": name, "points": len(plan.layout.points), "vehicles": len(plan.vehicles),
            "islands": len(plan.scenario.obstacles), "write": min(with_maps), "write_no_maps": min(without),
            "parts": parts, "sizes": sizes, "browser_ms": ms}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", type=Path, default=EXAMPLES)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="100 GA generations instead of the scenario's")
    ap.add_argument("--no-archipelago", action="store_true")
    args = ap.parse_args(argv)

    import shutil

    from missionplan import load_scenario, plan

    chromium = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
    rows = []
    for path in args.scenarios:
        scenario = load_scenario(path)
        if args.quick:
            scenario = replace(scenario, planner=replace(scenario.planner, generations=100))
        print(f"planning {path.stem} ...", file=sys.stderr)
        rows.append(measure(path.stem, plan(scenario, quiet=True), max(1, args.repeat), chromium))
    if not args.no_archipelago:
        sys.path.insert(0, str(ROOT / "tests" / "missionplan"))
        from archipelago import archipelago_plan

        print("building the synthetic archipelago ...", file=sys.stderr)
        rows.append(measure("archipelago*", archipelago_plan(radius=0.7), max(1, args.repeat), chromium))

    head = (f"{'plan':<14}{'points':>7}{'veh':>5}{'isl':>5} | {'write':>6}{'no maps':>8}{'maps':>6}{'(cpu)':>7} | "
            f"{'png':>5}{'html':>6}{'conv':>6} s cpu | {'png':>6}{'html':>7}{'conv':>6} kB | {'browser':>8}")
    print(head)
    print("-" * len(head))
    for r in rows:
        w, n = r["write"][0], r["write_no_maps"][0]
        cpu = r["write"][1] - r["write_no_maps"][1]
        p = r["parts"]
        s = {k: v / 1e3 for k, v in r["sizes"].items()}
        ms = "-" if r["browser_ms"] is None else f"{r['browser_ms']:.0f} ms"
        print(f"{r['name']:<14}{r['points']:>7}{r['vehicles']:>5}{r['islands']:>5} | {w:>6.2f}{n:>8.2f}{w - n:>6.2f}{cpu:>7.2f} | "
              f"{p['png'][1]:>5.2f}{p['html'][1]:>6.2f}{p['convergence'][1]:>6.2f}       | "
              f"{s['png']:>6.0f}{s['html']:>7.0f}{s['convergence']:>6.0f}    | {ms:>8}")
    print("write / no maps / maps: wall seconds of Plan.write with its maps, without, and the difference "
          "(fastest of --repeat), then the difference in CPU seconds; png/html/conv: CPU seconds of each map "
          "alone; browser: the page's own "
          "drawing time in headless Chromium.  * synthetic layout and routes (tests/missionplan/archipelago.py)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

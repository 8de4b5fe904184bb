"""Turns bench results into results.json, results.md and the figures.

Every statistic is computed here from the per-run numbers that results.json lists,
so a reader can recompute any figure of results.md from results.json alone:
- the "median run" is the run whose path (one vehicle) or longest path (four) is the
  median of the runs (the lower middle one for an even count), as the paper reports its
  single-scenario figures;
- "mean ± std" is over the runs, std with ddof=1 (the sample standard deviation);
- a run's path std is the population std (ddof=0) of its vehicles' paths;
- time saved = 1 - longest four-vehicle path / one-vehicle path (medians, same mode), the
  paper's "completion time reduced by" at a common speed;
- relative difference = (this project - paper) / paper.
"""

from __future__ import annotations

import json
import math
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_output_dir, check_replaceable_dir
from .cases import CaseResult
from .figures import draw_figures
from .paper import SOURCE
from .runner import BenchResults

FAITHFUL_BAND = 0.10  # the paper's mode should land within about 10% of the paper's figures
AREA_TABLE = {"circular": 3, "rectangular": 4, "irregular": 5}
AREA_TITLE = {
    "circular": "circular area, R = 30 nmi",
    "rectangular": "rectangular area, 90 x 60 nmi",
    "irregular": "irregular area, 120 x 120 nmi with three obstacles",
}
MODE_TITLE = {
    "baseline": "Baseline (random sampling + standard TSP GA)",
    "paper": "The paper's method (Poisson-Voronoi + dual-chromosome GA)",
    "hybrid": "The paper's layout + this project's router",
    "default": "This project's default",
}


# --------------------------------------------------------------------------------------------
# Statistics
# --------------------------------------------------------------------------------------------


def run_record(r: CaseResult) -> dict:
    return {
        "run": r.case.run,
        "seed": r.case.seed,
        "points": r.points,
        "points_by_class": dict(r.points_by_class),
        "coverage": r.coverage,
        "coverage_verified": r.coverage_verified,
        "vehicles": [
            {"name": v.name, "class": v.vehicle_class, "serves": v.serves, "points": v.points,
             "path_nmi": round(v.path_nmi, 4), "time_h": round(v.time_h, 5)}
            for v in r.vehicles
        ],
        "longest_nmi": round(r.longest_nmi, 4),
        "total_nmi": round(r.total_nmi, 4),
        "path_std_nmi": round(r.path_std_nmi, 4),
        "longest_time_h": round(r.longest_time_h, 5),
        "seconds": {k: round(v, 3) for k, v in r.seconds.items()},
    }


def median_index(values: list[float]) -> int:
    """Index of the median value (the lower middle one for an even count)."""
    order = sorted(range(len(values)), key=lambda i: (values[i], i))
    return order[(len(values) - 1) // 2]


def mean_std(values: list[float]) -> list[float]:
    if not values:
        return [math.nan, math.nan]
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return [round(mean, 4), round(std, 4)]


def rel(ours: float | None, paper: float | None) -> float | None:
    if ours is None or paper is None or not math.isfinite(ours) or paper == 0:
        return None
    return round((ours - paper) / paper, 5)


def summarise(res: BenchResults) -> dict:
    """The whole of results.json."""
    out: dict[str, Any] = {
        "meta": {
            "paper": SOURCE,
            "runs": res.runs,
            "seeds": [res.seed + i for i in range(res.runs)],
            "planner_overrides": res.planner_overrides,
            "executor": res.workers,
            "seconds": round(res.seconds, 2),
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "python": platform.python_version(),
            "machine": platform.machine(),
            "conventions": {
                "median_run": "the run with the median path (one vehicle) or longest path (four vehicles); "
                              "lower middle for an even count",
                "mean_std": "mean and sample std (ddof=1) over the runs",
                "path_std_nmi": "population std (ddof=0) of one run's vehicle paths",
                "time_saving": "1 - longest four-vehicle path of the median run / path of the median "
                               "one-vehicle run of the same mode",
                "relative_difference": "(this project - paper) / paper",
            },
        },
        "single": {},
        "four": {},
        "extended": {},
        "failures": [{"case": f.case.key, "error": f.error} for f in res.failures],
    }
    for inst in res.instances:
        entry: dict[str, Any] = {"scenario": inst.scenario_path, "paper": inst.paper, "modes": {}}
        for mode in inst.modes:
            runs = res.of(inst.group, inst.name, mode)
            if not runs:
                continue
            records = [run_record(r) for r in runs]
            m: dict[str, Any] = {"runs": records}
            if inst.group in ("single", "four"):
                key = [r.longest_nmi for r in runs]
                mi = median_index(key)
                m["median_run"] = records[mi]["run"]
                m["median"] = records[mi]
            for stat, values in (
                ("points", [r.points for r in runs]),
                ("longest", [r.longest_nmi for r in runs]),
                ("total", [r.total_nmi for r in runs]),
                ("path_std", [r.path_std_nmi for r in runs]),
                ("coverage", [r.coverage for r in runs]),
            ):
                m[stat] = mean_std([float(v) for v in values])
            entry["modes"][mode] = m
        out[inst.group][inst.name] = entry

    # Time saved by four vehicles against one, per mode, as the paper computes it.
    for area, entry in out["four"].items():
        single = out["single"].get(area)
        for mode, m in entry["modes"].items():
            one = single["modes"].get(mode) if single else None
            if one is None:
                m["single_path_nmi"] = None
                m["time_saving"] = None
                continue
            one_path = one["median"]["longest_nmi"]
            m["single_path_nmi"] = one_path
            m["time_saving"] = round(1.0 - m["median"]["longest_nmi"] / one_path, 5)
    return out


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------


def _pct(x: float | None, signed: bool = True) -> str:
    if x is None:
        return "—"
    return f"{100 * x:+.1f}%" if signed else f"{100 * x:.1f}%"


def _ms(pair, digits: int = 1) -> str:
    return f"{pair[0]:.{digits}f} ± {pair[1]:.{digits}f}"


def _flag(d: float | None) -> str:
    return " †" if d is not None and abs(d) > FAITHFUL_BAND else ""


def render_markdown(summary: dict) -> str:
    meta = summary["meta"]
    lines = [
        "# Reproducing the paper's experiments",
        "",
        f"Paper: {meta['paper']}.  Runs per instance and mode: {meta['runs']} (seeds {meta['seeds']}); "
        f"executor {meta['executor']}; {meta['seconds']:.0f} s in all.",
    ]
    if meta["planner_overrides"]:
        lines.append(f"**Planner overrides (not the paper's settings):** `{meta['planner_overrides']}`.")
    lines += [
        "",
        "Conventions: figures in the tables are the median run's (as the paper reports them), with the mean ± "
        "std over the runs in brackets; Δ = (this project − paper) / paper; † marks a figure of the paper's "
        f"mode more than {100 * FAITHFUL_BAND:.0f}% from the paper's (see *Why figures differ*).  "
        "Lengths in nautical miles.  Every figure can be recomputed from results.json.",
        "",
    ]
    flagged: list[str] = []
    lines += _single_tables(summary, flagged)
    lines += _four_tables(summary, flagged)
    lines += _table6(summary, flagged)
    lines += _better(summary)
    lines += _why(summary, flagged)
    if summary["failures"]:
        lines += ["", "## Failed cases", ""]
        lines += [f"- `{f['case']}`: {f['error']}" for f in summary["failures"]]
    return "\n".join(lines).rstrip() + "\n"


def _single_tables(summary: dict, flagged: list[str]) -> list[str]:
    if not summary["single"]:
        return []
    lines = ["## Tables 3–5: one vehicle, detection radius 5 nmi everywhere", ""]
    for area, entry in summary["single"].items():
        paper = entry["paper"]
        lines += [
            f"### Table {AREA_TABLE[area]}: {AREA_TITLE[area]}",
            "",
            "| Method | Detection points | Paper | Δ | Coverage | Path length (nmi) | Paper | Δ |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for mode, m in entry["modes"].items():
            med = m["median"]
            ref = paper["baseline"] if mode == "baseline" else paper["proposed"]
            dp, dl = rel(med["points"], ref["points"]), rel(med["longest_nmi"], ref["path"])
            faithful = mode in ("baseline", "paper")
            if faithful:
                for what, d in (("points", dp), ("path", dl)):
                    if d is not None and abs(d) > FAITHFUL_BAND:
                        flagged.append(f"Table {AREA_TABLE[area]}, {mode}: {what} {_pct(d)}")
            ref_note = "" if faithful else " (paper's method)"
            lines.append(
                f"| {MODE_TITLE[mode]} | {med['points']} ({_ms(m['points'])}) | {ref['points']}{ref_note} | "
                f"{_pct(dp)}{_flag(dp) if faithful else ''} | {100 * med['coverage']:.2f}% | "
                f"{med['longest_nmi']:.1f} ({_ms(m['longest'])}) | {ref['path']:g}{ref_note} | "
                f"{_pct(dl)}{_flag(dl) if faithful else ''} |"
            )
        if "baseline" in entry["modes"] and "paper" in entry["modes"]:
            b, p = entry["modes"]["baseline"]["median"], entry["modes"]["paper"]["median"]
            pb, pp = paper["baseline"], paper["proposed"]
            lines += [
                "",
                f"The paper's method against the baseline: points {_pct(rel(p['points'], b['points']))}, path "
                f"{_pct(rel(p['longest_nmi'], b['longest_nmi']))} here; in the paper "
                f"{_pct(rel(pp['points'], pb['points']))} and {_pct(rel(pp['path'], pb['path']))}.",
            ]
        lines.append("")
    return lines


def _by_class(run: dict) -> str:
    counts = run["points_by_class"]
    return " / ".join(str(counts.get(vc, 0)) for vc in ("high", "low"))


def _four_tables(summary: dict, flagged: list[str]) -> list[str]:
    if not summary["four"]:
        return []
    lines = [
        "## Sections 4.1–4.3: four vehicles (two of r = 5 nmi for high-value water, two of r = 7 nmi for low)",
        "",
    ]
    for area, entry in summary["four"].items():
        paper = entry["paper"]
        lines += [
            f"### {AREA_TITLE[area].capitalize()}",
            "",
            "| Run | Points (high / low value) | UUV paths (nmi) | Total | Std of paths | Longest "
            "| Time saved vs one vehicle | Longest mission time (h) |",
            "|---|---|---|---|---|---|---|---|",
            f"| Paper (published) | {paper['points']} | {' / '.join(f'{p:.1f}' for p in paper['paths'])} | "
            f"{paper['total']:.1f} | {paper['std']:.1f} | {max(paper['paths']):.1f} | "
            f"{_pct(paper['time_saving_vs_single'], False)} | — |",
        ]
        for mode, m in entry["modes"].items():
            med = m["median"]
            paths = [v["path_nmi"] for v in med["vehicles"]]
            lines.append(
                f"| {MODE_TITLE[mode]} (median run) | {med['points']} ({_by_class(med)}) | "
                f"{' / '.join(f'{p:.1f}' for p in paths)} | "
                f"{med['total_nmi']:.1f} | {med['path_std_nmi']:.1f} | {med['longest_nmi']:.1f} | "
                f"{_pct(m['time_saving'], False)} | {med['longest_time_h']:.2f} |"
            )
            d = {
                "points": rel(med["points"], paper["points"]),
                "total": rel(med["total_nmi"], paper["total"]),
                "std": rel(med["path_std_nmi"], paper["std"]),
                "longest": rel(med["longest_nmi"], max(paper["paths"])),
            }
            ts = None if m["time_saving"] is None else m["time_saving"] - paper["time_saving_vs_single"]
            if mode == "paper":
                for what in ("points", "total", "longest"):
                    if d[what] is not None and abs(d[what]) > FAITHFUL_BAND:
                        flagged.append(f"four vehicles, {area}: {what} {_pct(d[what])}")
            lines.append(
                f"| Δ {mode} vs published | {_pct(d['points'])} | | {_pct(d['total'])} | {_pct(d['std'])} | "
                f"{_pct(d['longest'])} | {'—' if ts is None else f'{100 * ts:+.1f} points'} | |"
            )
        for mode, m in entry["modes"].items():
            lines.append(
                f"\n{MODE_TITLE[mode]}, over {len(m['runs'])} runs: points {_ms(m['points'])}, longest "
                f"{_ms(m['longest'])}, total {_ms(m['total'])}, std of paths {_ms(m['path_std'])}; "
                f"one-vehicle path used for the time saving: "
                f"{'—' if m['single_path_nmi'] is None else format(m['single_path_nmi'], '.1f')} nmi."
            )
        lines.append("")
    return lines


def _table6(summary: dict, flagged: list[str]) -> list[str]:
    if not summary["extended"]:
        return []
    lines = [
        "## Table 6: the 15 extended instances (four vehicles, mean ± std over the runs)",
        "",
        "Instances: examples/extended/ (C1–C5 radius 20–40 nmi, R1–R5 about 5400 nmi² at five aspect ratios, "
        "I1–I5 one to five obstacles; I4 and I5 use two obstacles of this project's choosing, "
        "see examples/extended/README.md).",
        "",
    ]
    modes = []
    for entry in summary["extended"].values():
        for mode in entry["modes"]:
            if mode not in modes:
                modes.append(mode)
    for mode in modes:
        lines += [
            f"### {MODE_TITLE[mode]}",
            "",
            "| Instance | Parameters | Points | Paper | Δ | Longest path | Paper | Δ | Total path | Paper | Δ "
            "| Std of UUV paths | Paper | Δ |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for name, entry in summary["extended"].items():
            m = entry["modes"].get(mode)
            if m is None:
                continue
            p = entry["paper"]
            param = (f"R = {p['R']}" if "R" in p else f"L×W = {p['LW'][0]:g}×{p['LW'][1]:g}" if "LW" in p
                     else f"obstacles = {p['obstacles']}")
            row = [f"| {name} | {param} "]
            for stat in ("points", "longest", "total", "path_std"):
                d = rel(m[stat][0], p[stat][0])
                if mode == "paper" and stat != "path_std" and d is not None and abs(d) > FAITHFUL_BAND:
                    flagged.append(f"Table 6 {name}: {stat} {_pct(d)}")
                flag = _flag(d) if mode == "paper" and stat != "path_std" else ""
                row.append(f"| {_ms(m[stat])} | {_ms(p[stat])} | {_pct(d)}{flag} ")
            lines.append("".join(row) + "|")
        lines.append("")
    return lines


def _better(summary: dict) -> list[str]:
    """How much better the default does than the paper (published) and the paper's mode (here)."""
    rows = []  # (instance, [(figure, default, published, paper's mode here)])
    for area, entry in summary["single"].items():
        modes = entry["modes"]
        if "default" in modes:
            d, pub, here = modes["default"]["median"], entry["paper"]["proposed"], modes.get("paper", {}).get("median")
            rows.append((f"Table {AREA_TABLE[area]}: {area}, one vehicle (median run)", [
                ("points", d["points"], pub["points"], here and here["points"]),
                ("path", d["longest_nmi"], pub["path"], here and here["longest_nmi"]),
                ("total", d["total_nmi"], pub["path"], here and here["total_nmi"]),
            ]))
    for area, entry in summary["four"].items():
        modes = entry["modes"]
        if "default" in modes:
            d, pub, here = modes["default"]["median"], entry["paper"], modes.get("paper", {}).get("median")
            rows.append((f"{area}, four vehicles (median run)", [
                ("points", d["points"], pub["points"], here and here["points"]),
                ("path", d["longest_nmi"], max(pub["paths"]), here and here["longest_nmi"]),
                ("total", d["total_nmi"], pub["total"], here and here["total_nmi"]),
            ]))
    for name, entry in summary["extended"].items():
        modes = entry["modes"]
        if "default" in modes:
            d, pub, here = modes["default"], entry["paper"], modes.get("paper")
            rows.append((f"Table 6 {name} (mean)", [
                ("points", d["points"][0], pub["points"][0], here and here["points"][0]),
                ("path", d["longest"][0], pub["longest"][0], here and here["longest"][0]),
                ("total", d["total"][0], pub["total"][0], here and here["total"][0]),
            ]))
    if not rows:
        return []
    lines = [
        "## How the default compares",
        "",
        "The default against the paper's published figures and against the paper's mode run here on the same "
        "scenarios.  \"Path\" is the longest vehicle path (the mission time at a common speed), \"total\" the sum "
        "of the vehicles' paths.  Negative Δ = the default needs fewer points or shorter paths.",
        "",
        "| Instance | Points: default | Δ vs published | Δ vs paper's mode | Path: default | Δ vs published "
        "| Δ vs paper's mode | Total: default | Δ vs published | Δ vs paper's mode |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for inst, figures in rows:
        cells = [f"| {inst} "]
        for _, ours, pub, here in figures:
            cells.append(f"| {ours:.1f} | {_pct(rel(ours, pub))} | {_pct(rel(ours, here))} ")
        lines.append("".join(cells) + "|")
    lines.append("")
    return lines


def _why(summary: dict, flagged: list[str]) -> list[str]:
    lines = [
        "## Why figures differ",
        "",
        "Inputs the paper does not publish, which this project had to state (each scenario file says what it uses):",
        "",
        "- **Search-value maps.** The four-vehicle runs and Table 6 split the water into high-value (r = 5 nmi) and "
        "low-value (r = 7 nmi) sub-regions by a value map the paper does not give; the examples use stated Gaussian "
        "hotspots.  How much water falls to each class drives the number of points and the path lengths.  Tables 3–5 "
        "use one radius everywhere, so no value map plays a part there.",
        "- **Start points.** The paper gives none; the examples start every vehicle at one stated point.",
        "- **Table 6's obstacle sets.** I1–I3 use the paper's first one to three obstacles; I4 and I5 add two "
        "obstacles of this project's choosing (the paper lists none), so I4 and I5 are not the paper's instances.",
        "- **The baseline's settings.** The paper says only that they follow Wang et al. [40]; here the baseline's GA "
        "uses Table 2's population, generations and probabilities, over straight-line distances (its legs may cross "
        "the irregular area's islands, as in a baseline that knows no obstacles).",
        "- **Load split between the classes.** With two vehicles per class, each class's pair carries its own "
        "class's points; the longest path follows the class with more work (points per class are shown above), "
        "and that split comes from the value map.  The paper's four nearly equal paths imply that its value maps "
        "gave the two classes about equal work." + _class_split(summary),
        "- **Objectives.** The paper's and the hybrid mode minimise the longest path; the default minimises the "
        "longest mission time (path / speed + 120 s dwell per detection point in the examples), so its longest "
        "*path* is not what it optimises.",
        "- **Randomness.** The paper reports one run (the median of several) per area; here the median of the runs "
        "above.  With five runs, run-to-run spread is itself several per cent (see the ± figures).",
        "",
    ]
    lines += _ga_share(summary)
    if flagged:
        lines.append(f"Figures of the paper's mode more than {100 * FAITHFUL_BAND:.0f}% from the paper's:")
        lines.append("")
        lines += [f"- {f}" for f in flagged]
    else:
        lines.append(f"Every point count and path length of the paper's mode lies within "
                     f"{100 * FAITHFUL_BAND:.0f}% of the paper's.")
    lines.append("")
    return lines


def _class_split(summary: dict) -> str:
    """Mean path of each class's vehicles in the median four-vehicle runs, as one sentence."""
    parts = []
    for area, entry in summary["four"].items():
        for mode in ("paper", "default"):
            m = entry["modes"].get(mode)
            if m is None:
                continue
            by: dict[str, list[float]] = {}
            for v in m["median"]["vehicles"]:
                by.setdefault(v["serves"], []).append(v["path_nmi"])
            if "high" in by and "low" in by:
                parts.append(f"{area} ({mode}) {statistics.fmean(by['high']):.0f} / {statistics.fmean(by['low']):.0f}")
    if not parts:
        return ""
    return "  Mean path of the high-value pair / the low-value pair (nmi, median runs): " + "; ".join(parts) + "."


def _ga_share(summary: dict) -> list[str]:
    """Tells the layout's share of a path difference from the GA's, with the hybrid runs."""
    rows, gap_is_routing = [], []
    for area, entry in summary["single"].items():
        modes, ref = entry["modes"], entry["paper"]["proposed"]
        if "paper" in modes and "hybrid" in modes:
            dp = rel(modes["paper"]["median"]["longest_nmi"], ref["path"])
            dh = rel(modes["hybrid"]["median"]["longest_nmi"], ref["path"])
            rows.append(f"Table {AREA_TABLE[area]} ({area}): the paper's mode {_pct(dp)}, the same kind of points "
                        f"routed by this project's solver {_pct(dh)}")
            gap_is_routing.append(dp is not None and dh is not None and dp > FAITHFUL_BAND and abs(dh) < dp / 2)
    for area, entry in summary["four"].items():
        modes, ref = entry["modes"], max(entry["paper"]["paths"])
        if "paper" in modes and "hybrid" in modes:
            dp = rel(modes["paper"]["median"]["longest_nmi"], ref)
            dh = rel(modes["hybrid"]["median"]["longest_nmi"], ref)
            rows.append(f"four vehicles ({area}), longest path: the paper's mode {_pct(dp)}, hybrid {_pct(dh)}")
    if not rows:
        return []
    lines = ["- **The GA's share.** Path length against the paper's, for the paper's layout routed two ways "
             "(the paper's GA; this project's router, the \"hybrid\" rows):", ""]
    lines += [f"  - {r}" for r in rows]
    if gap_is_routing and all(gap_is_routing):
        lines += ["", "  In Tables 3–5 the paper's mode runs the GA with the operators the paper describes and nothing "
                  "else (no local search).  Its paths are far longer than the paper's, while the same kind of points "
                  "routed by a strong solver come much closer: the published lengths are those of near-optimal "
                  "tours, which the described GA at Table 2's population and generations does not reach here.  "
                  "The paper describes no further improvement step."]
    if summary["four"]:
        lines += ["", "  The time saved by four vehicles divides by the same mode's one-vehicle path, so in the paper's "
                  "mode a long one-vehicle GA route inflates it; the hybrid and default rows use strong routes for "
                  "both."]
    bounds = []
    for area, entry in summary["single"].items():
        ref = entry["paper"]["proposed"]
        bounds.append(f"{area} {(ref['points'] - 1) * 5:g} nmi for {ref['points']} points against the published "
                      f"{ref['path']:g} nmi")
    if bounds:
        lines += ["", "  For scale: a path through n points that lie at least 5 nmi apart (the Poisson-disk rule at "
                  "r = 5 nmi) is at least (n − 1) · 5 nmi long: " + "; ".join(bounds) + "."]
    lines.append("")
    return lines


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _json_safe(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return _json_safe(x.item())
    return x


BENCH_FILES = ("results.json", "results.md")


def check_bench_output(out_dir: str | Path) -> None:
    """Refuses an output path that is neither missing, empty, nor an earlier bench output
    (results.json, results.md and figures/*.png)."""
    from .instances import BenchInputError

    check_replaceable_dir(out_dir, what="a bench output", marker="results.json", error=BenchInputError,
                          allowed=lambda rel: rel in BENCH_FILES or (rel.startswith("figures/") and rel.endswith(".png")))


def write_results(res: BenchResults, out_dir: str | Path, *, figures: bool = True) -> Path:
    """Writes results.json, results.md and figures/ into ``out_dir`` (atomically; replaces it whole).

    Refuses (BenchInputError) to replace a folder that is neither empty nor a bench output."""
    check_bench_output(out_dir)
    summary = summarise(res)
    with atomic_output_dir(out_dir) as tmp:
        drawn = draw_figures(res, summary, tmp / "figures") if figures else []
        summary["figures"] = [str(p.relative_to(tmp)) for p in drawn]
        (tmp / "results.json").write_text(json.dumps(_json_safe(summary), indent=1, allow_nan=False) + "\n")
        md = render_markdown(summary)
        if drawn:
            md += "\n## Figures (median runs, numbered as the paper's)\n\n"
            md += "\n".join(f"- [{p.name}]({p.relative_to(tmp)})" for p in sorted(drawn)) + "\n"
        (tmp / "results.md").write_text(md)
    return Path(out_dir)

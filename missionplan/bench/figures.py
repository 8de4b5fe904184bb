"""The bench's figures, drawn like the paper's Figures 3-11 for the median runs.

Per area: the one-vehicle scheme (Figures 3, 6, 9), the four-vehicle scheme (4, 7, 10) and
the four-vehicle GA's convergence (5, 8, 11), for the paper's mode and for the default.
Maps and convergence curves come from missionplan.maps, the same drawing as ``missionplan plan``.
"""

from __future__ import annotations

from pathlib import Path

from .runner import BenchResults

# The paper's figure numbers per area: one-vehicle scheme, four-vehicle scheme, convergence.
AREA_FIGURES = {"circular": (3, 4, 5), "rectangular": (6, 7, 8), "irregular": (9, 10, 11)}


def draw_figures(res: BenchResults, summary: dict, folder: Path) -> list[Path]:
    from ..maps import scene_from_plan
    from ..maps.convergence import plot_convergence
    from ..maps.png import save_png

    folder.mkdir(parents=True, exist_ok=True)
    drawn: list[Path] = []
    for group, offset, what in (("single", 0, "one_vehicle"), ("four", 1, "four_vehicles")):
        for area, entry in summary[group].items():
            for mode, m in entry["modes"].items():
                if mode not in ("paper", "default"):  # the paper's figures, and the default's counterparts
                    continue
                result = _run(res, group, area, mode, m["median_run"])
                if result is None or result.plan is None:
                    continue
                plan = result.plan
                number = AREA_FIGURES[area][offset]
                path = folder / f"fig{number:02d}_{area}_{what}_{mode}.png"
                title = f"Fig. {number} ({mode} mode): {area}, {len(plan.vehicles)} vehicle(s), seed {result.case.seed}"
                save_png(scene_from_plan(plan, title=title), path)
                drawn.append(path)
                if group == "four":
                    number = AREA_FIGURES[area][2]
                    path = folder / f"fig{number:02d}_{area}_convergence_{mode}.png"
                    title = f"Fig. {number} ({mode} mode): {area}, four vehicles, seed {result.case.seed}"
                    plot_convergence(plan.routing.history, path, title=title)
                    drawn.append(path)
    return drawn


def _run(res: BenchResults, group: str, instance: str, mode: str, run: int):
    for r in res.of(group, instance, mode):
        if r.case.run == run:
            return r
    return None

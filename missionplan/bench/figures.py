"""The bench's figures, drawn like the paper's Figures 3-11 for the median runs.

Per area: the one-vehicle scheme (Figures 3, 6, 9), the four-vehicle scheme (4, 7, 10) and
the four-vehicle GA's convergence (5, 8, 11), for the paper's mode and for the default.
Maps come from missionplan.plotting (the same drawing as ``missionplan plan``); so do the
convergence curves when plotting offers ``plot_convergence``, else a small curve drawn here.
"""

from __future__ import annotations

from pathlib import Path

from .report import AREA_FIGURES
from .runner import BenchResults


def draw_figures(res: BenchResults, summary: dict, folder: Path) -> list[Path]:
    from .. import plotting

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
                title = (f"Fig. {number} ({mode} mode): {area}, {len(plan.vehicles)} vehicle(s), seed {result.case.seed}\n"
                         f"{len(plan.layout.points)} points, longest path {plan.longest_path_nmi:.1f} nmi, "
                         f"total {plan.total_path_nmi:.1f} nmi")
                plotting.save_map(path, plan.scenario, layout=plan.layout,
                                  routes={v.name: v.route.path_xy for v in plan.vehicles},
                                  starts={v.name: v.vehicle.start for v in plan.vehicles}, title=title)
                drawn.append(path)
                if group == "four":
                    number = AREA_FIGURES[area][2]
                    path = folder / f"fig{number:02d}_{area}_convergence_{mode}.png"
                    title = f"Fig. {number} ({mode} mode): {area}, four vehicles, GA convergence (seed {result.case.seed})"
                    history = plan.routing.history
                    if hasattr(plotting, "plot_convergence"):
                        plotting.plot_convergence(history, path, title=title)
                    else:
                        _plot_convergence(history, path, title)
                    drawn.append(path)
    return drawn


def _plot_convergence(history, path: Path, title: str) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..atomic import write_bytes_atomic

    unit = getattr(history, "unit", "nmi")
    label = "longest path (nmi)" if unit == "nmi" else "longest mission time (h)"
    fig, ax = plt.subplots(figsize=(7, 4), dpi=120)
    try:
        for name, colour in (("worst", "#bbbbbb"), ("mean", "#1f77b4"), ("best", "#d62728")):
            values = np.asarray(getattr(history, name, ()), dtype=float)
            if values.size:
                ax.plot(np.arange(1, values.size + 1), values, color=colour, linewidth=1.0, label=name)
        ax.set_xlabel("generation")
        ax.set_ylabel(label)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def _run(res: BenchResults, group: str, instance: str, mode: str, run: int):
    for r in res.of(group, instance, mode):
        if r.case.run == run:
            return r
    return None

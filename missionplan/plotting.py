"""Map drawing shared by the layout and planning commands (matplotlib, Agg backend).

``draw_map`` draws, in local nautical miles: the sea area, the obstacles, the value
regions, detection points with their discs (like the paper's Figure 1), routes and
start points.  Every layer is optional; ``save_map`` writes a PNG atomically.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from .atomic import write_bytes_atomic  # noqa: E402
from .geometry import polygon_parts  # noqa: E402

CLASS_COLOURS = {"high": "#d62728", "low": "#1f77b4", "all": "#2ca02c"}
REGION_FILL = {"high": "#f7c6c5", "low": "#cfe2f3", "all": "#e6f2e6"}
ROUTE_COLOURS = ("#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2", "#bcbd22", "#7f7f7f", "#1f77b4")


def _patch(geom, **kw) -> PathPatch | None:
    """A patch for a polygon or multipolygon, holes included."""
    verts, codes = [], []
    for poly in polygon_parts(geom):
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)
            verts.append(xy)
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY]
    if not verts:
        return None
    return PathPatch(MplPath(np.concatenate(verts), codes), **kw)


def draw_map(ax, scenario, *, regions=None, layout=None, routes: Mapping[str, np.ndarray] | None = None,
             starts: Mapping[str, Sequence[float]] | None = None, discs: bool = True,
             highlight: Iterable[int] | None = None, title: str | None = None) -> None:
    """Draws a scenario and whatever of its planning is given onto ``ax``.

    ``layout`` is a :class:`missionplan.layout.Layout` (its regions are used when
    ``regions`` is None); ``routes`` maps a vehicle name to an (m, 2) polyline;
    ``highlight`` marks some detection points (e.g. those the Voronoi filling added).
    """
    if regions is None and layout is not None:
        regions = layout.regions
    area = scenario.area.polygon
    p = _patch(area, facecolor="white", edgecolor="black", linewidth=1.2, zorder=0)
    ax.add_patch(p)
    if regions is not None:
        served = set(layout.value_class) if layout is not None else {"high", "low"}
        for vc in ("high", "low"):
            if "all" in served:
                break
            patch = _patch(regions.water_of(vc), facecolor=REGION_FILL[vc], edgecolor="none", alpha=0.8, zorder=1)
            if patch is not None:
                ax.add_patch(patch)
    for obs in scenario.obstacles:
        patch = _patch(obs.polygon, facecolor="#8c7853", edgecolor="#4d3f2a", linewidth=0.8, zorder=2)
        ax.add_patch(patch)
    if layout is not None and len(layout.points):
        pts = np.asarray(layout.points)
        classes = np.asarray(layout.value_class, dtype=object)
        marked = np.zeros(len(pts), dtype=bool)
        if highlight is not None:
            marked[list(highlight)] = True
        for vc in dict.fromkeys(layout.value_class):
            sel = classes == vc
            colour = CLASS_COLOURS.get(vc, "#2ca02c")
            if discs:
                circles = [CirclePatch(tuple(xy), r) for xy, r in zip(pts[sel], np.asarray(layout.radius)[sel])]
                ax.add_collection(PatchCollection(circles, facecolor=colour, edgecolor=colour, alpha=0.12,
                                                  linewidth=0.5, zorder=3))
            ax.scatter(pts[sel & ~marked, 0], pts[sel & ~marked, 1], s=8, color=colour, zorder=5,
                       label=f"{vc}: {int(sel.sum())} points")
            if (sel & marked).any():
                ax.scatter(pts[sel & marked, 0], pts[sel & marked, 1], s=10, color="black", marker="x", zorder=6)
    for i, (name, line) in enumerate((routes or {}).items()):
        line = np.asarray(line, dtype=float).reshape(-1, 2)
        ax.plot(line[:, 0], line[:, 1], color=ROUTE_COLOURS[i % len(ROUTE_COLOURS)], linewidth=1.0, zorder=4,
                label=name)
    for name, (x, y) in (starts or {}).items():
        ax.scatter([x], [y], marker="*", s=120, color="gold", edgecolor="black", zorder=7)
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, zorder=7)
    x0, y0, x1, y1 = area.bounds
    pad = 0.03 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (nmi)")
    ax.set_ylabel("y north (nmi)")
    if title:
        ax.set_title(title, fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)


def render_map(scenario, *, size: tuple[float, float] = (8.0, 8.0), dpi: int = 120, **kw) -> bytes:
    """The map as PNG bytes."""
    fig, ax = plt.subplots(figsize=size, dpi=dpi)
    try:
        draw_map(ax, scenario, **kw)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        return buf.getvalue()
    finally:
        plt.close(fig)


def save_map(path: str | Path, scenario, **kw) -> None:
    write_bytes_atomic(path, render_map(scenario, **kw))


def plot_plan(plan, path: str | Path) -> None:
    """The whole plan like the paper's Figures 4/7/10: area, obstacles, discs, each vehicle's route, the start."""
    routes = {v.name: v.route.path_xy for v in plan.vehicles}
    starts = {}
    for v in plan.vehicles:  # one label per distinct start
        key = tuple(np.round(v.vehicle.start, 6))
        starts.setdefault(key, []).append(v.name)
    start_labels = {"/".join(names) if len(names) < 3 else "start": key for key, names in starts.items()}
    title = (f"{plan.scenario.name}: {len(plan.layout.points)} detection points, longest path "
             f"{plan.longest_path_nmi:.1f} nmi, total {plan.total_path_nmi:.1f} nmi")
    save_map(path, plan.scenario, layout=plan.layout, routes=routes, starts=start_labels, title=title)


def plot_convergence(history, path: str | Path, *, title: str | None = None) -> None:
    """Best, mean and worst objective per generation (the paper's Figures 5, 8, 11)."""
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=120)
    try:
        gens = np.arange(1, len(history.best) + 1)
        ax.plot(gens, history.worst, color="#bbbbbb", linewidth=0.8, label="worst")
        ax.plot(gens, history.mean, color="#1f77b4", linewidth=0.8, label="mean")
        ax.plot(gens, history.best, color="#d62728", linewidth=1.4, label="best")
        unit = getattr(history, "unit", "nmi")
        ax.set_xlabel("generation")
        ax.set_ylabel(f"longest {'path (nmi)' if unit == 'nmi' else 'mission time (' + unit + ')'}")
        if len(gens) and np.nanmax(history.worst) > 5 * np.nanmin(history.best):
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        if title:
            ax.set_title(f"{title}: convergence", fontsize=10)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
    finally:
        plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())

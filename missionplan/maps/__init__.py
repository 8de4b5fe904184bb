"""Maps and figures of a plan or a layout: PNG charts, the interactive HTML map, GA convergence.

The stages of drawing:

* :mod:`.scene` gathers what a map shows, in WGS84 longitude/latitude, from a
  :class:`~missionplan.pipeline.Plan` (routes and waypoints as exported in the mission
  files, fences, islands, value classes, detection points) or from a layout;
* :mod:`.chart` turns longitude/latitude into chart coordinates (nautical miles, north
  up), picks the graticule and the scale bar, and writes degree-minute labels;
* :mod:`.png` draws a chart with matplotlib (``plan.png``, ``layout.png``);
* :mod:`.html` writes a self-contained interactive map (``plan.html``, ``layout.html``);
* :mod:`.convergence` draws the GA's convergence (``convergence.png``).
"""

from __future__ import annotations

from .scene import MapScene, scene_from_layout, scene_from_plan

__all__ = ["MapScene", "scene_from_layout", "scene_from_plan", "write_layout_maps", "write_plan_maps"]


def write_plan_maps(plan, folder) -> list:
    """Writes plan.png, plan.html and convergence.png of ``plan`` into ``folder``; returns their paths."""
    from pathlib import Path

    from . import convergence, html, png

    folder = Path(folder)
    scene = scene_from_plan(plan)
    out = [folder / "plan.png", folder / "plan.html", folder / "convergence.png"]
    png.save_png(scene, out[0])
    html.save_html(scene, out[1])
    convergence.plot_convergence(plan.routing.history, out[2], title=plan.scenario.name)
    return out


def write_layout_maps(scenario, layout, folder) -> list:
    """Writes layout.png and layout.html of a layout into ``folder``; returns their paths."""
    from pathlib import Path

    from . import html, png

    folder = Path(folder)
    scene = scene_from_layout(scenario, layout)
    out = [folder / "layout.png", folder / "layout.html"]
    png.save_png(scene, out[0])
    html.save_html(scene, out[1])
    return out

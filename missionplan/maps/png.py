"""A scene as a static chart (matplotlib, Agg): ``plan.png`` and ``layout.png``.

North up in chart nautical miles (see :mod:`.chart`), with a graticule labelled in degrees
and minutes, value-class shading, islands, detection discs and points, each vehicle's
route with its start and end marked.  Legends, the scale bar and the north arrow sit in a
column right of the map, so that nothing covers a route.  The figure is laid out by hand
(no tight_layout): its size follows the area's shape and the number of vehicles.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import FancyArrow, Patch, PathPatch, Rectangle  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from ..atomic import write_bytes_atomic  # noqa: E402
from ..geometry import polygon_parts  # noqa: E402
from . import chart as C  # noqa: E402

DPI = 110
MAP_HEIGHT_IN = 7.0
MAP_WIDTH_MAX_IN = 9.5
MAP_WIDTH_MIN_IN = 4.5
MAP_HEIGHT_MAX_IN = 9.0
LEFT_IN, BOTTOM_IN, TOP_IN, GAP_IN = 0.95, 0.55, 0.8, 0.3
SIDE_IN, SIDE_COLUMN_IN, RIGHT_IN = 3.1, 2.5, 0.15
PAD_SHARE = 0.03  # room around the sea area
VEHICLE_ROW_IN = 0.165  # one legend line at the vehicle legend's font size
DISC_VERTICES = 40
SCALE_BAR_SPACE_IN = 0.95
ZONE_HATCHES = ("////", "\\\\\\\\", "xxx", "...")


@dataclass(frozen=True, eq=False)
class ChartFigure:
    """A drawn chart: the figure and the parts tests and callers look at."""

    figure: Figure
    map_axes: object
    legends: tuple  # matplotlib Legend objects, all outside the map
    scale_bar: tuple[float, float, float]  # (x start, x end, y) in figure coordinates (0..1)
    scale_nmi: float
    chart: C.Chart
    start_markers: object  # PathCollection of the start markers (chart coordinates)
    end_markers: object


def _rings_path(geom) -> MplPath | None:
    """One compound path for every polygon of a geometry (chart coordinates), holes included."""
    verts, codes = [], []
    for poly in polygon_parts(geom):
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)
            if len(xy) < 4:
                continue
            verts.append(xy)
            codes.append(np.full(len(xy), MplPath.LINETO, dtype=np.uint8))
            codes[-1][0], codes[-1][-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
    if not verts:
        return None
    return MplPath(np.concatenate(verts), np.concatenate(codes))


def _discs_path(centres: np.ndarray, rx: np.ndarray, ry: np.ndarray) -> MplPath | None:
    """All discs as one path of polygons wound alike: filled, overlaps count once (non-zero rule)."""
    if not len(centres):
        return None
    t = np.linspace(0.0, 2 * math.pi, DISC_VERTICES + 1)
    xs = centres[:, :1] + rx[:, None] * np.cos(t)[None, :]
    ys = centres[:, 1:] + ry[:, None] * np.sin(t)[None, :]
    verts = np.stack([xs, ys], axis=-1).reshape(-1, 2)
    one = np.full(DISC_VERTICES + 1, MplPath.LINETO, dtype=np.uint8)
    one[0], one[-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
    return MplPath(verts, np.tile(one, len(centres)))


def _layout(chart_bounds, n_vehicles: int) -> dict:
    """Figure and box sizes (inches) for a map of these chart bounds and this many vehicles."""
    x0, y0, x1, y1 = chart_bounds
    aspect = max(1e-6, (x1 - x0)) / max(1e-6, (y1 - y0))
    h = MAP_HEIGHT_IN
    w = h * aspect
    if w > MAP_WIDTH_MAX_IN:
        w, h = MAP_WIDTH_MAX_IN, MAP_WIDTH_MAX_IN / aspect
    if w < MAP_WIDTH_MIN_IN:
        w, h = MAP_WIDTH_MIN_IN, min(MAP_HEIGHT_MAX_IN, MAP_WIDTH_MIN_IN / aspect)
    h = max(h, 4.0)  # room for the legends; the data limits widen to keep the aspect
    rows_free = max(6, int((h - 3.2) / VEHICLE_ROW_IN))
    columns = max(1, math.ceil(n_vehicles / rows_free)) if n_vehicles else 1
    side = SIDE_IN + SIDE_COLUMN_IN * (columns - 1)
    fig_w = LEFT_IN + w + GAP_IN + side + RIGHT_IN
    fig_h = BOTTOM_IN + h + TOP_IN
    return dict(map_w=w, map_h=h, fig_w=fig_w, fig_h=fig_h, side=side, columns=columns)


def _graticule(ax, chart: C.Chart, map_w: float, map_h: float) -> None:
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    if not chart.geographic:
        ax.set_xlabel("x east of the origin (nmi)")
        ax.set_ylabel("y north of the origin (nmi)")
        ax.grid(color="#8a8a8a", linewidth=0.4, alpha=0.5)
        return
    lon0, lon1 = float(chart.lon_of(x0)), float(chart.lon_of(x1))
    lat0, lat1 = float(chart.lat_of(y0)), float(chart.lat_of(y1))
    lon_step = C.graticule_step(lon1 - lon0, max(2, int(map_w / 1.05)))
    lat_step = C.graticule_step(lat1 - lat0, max(2, int(map_h / 0.7)))
    lons = C.graticule_ticks(lon0, lon1, lon_step)
    lats = C.graticule_ticks(lat0, lat1, lat_step)
    ax.set_xticks((lons - chart.lon_c) * chart.kx, [C.dm_label(v, "lon", lon_step) for v in lons])
    ax.set_yticks((lats - chart.lat_c) * chart.ky, [C.dm_label(v, "lat", lat_step) for v in lats])
    ax.tick_params(labelsize=8, length=3, top=True, right=True)
    ax.grid(color="#7d8a96", linewidth=0.45, alpha=0.55)


def _marker_size(n_points: int, map_w_in: float) -> float:
    """Marker diameter (points) that keeps dots apart at this density."""
    if n_points <= 0:
        return 4.0
    return float(np.clip(0.11 * map_w_in * 72.0 / math.sqrt(n_points), 1.4, 4.5))


def draw_chart(scene, *, discs: bool = True, dpi: int = DPI) -> ChartFigure:
    """The chart of a scene as a matplotlib Figure (not saved; see :func:`render_png`)."""
    chart = C.chart_for(scene)
    area = chart.geometry(scene.area)
    bx0, by0, bx1, by1 = area.bounds
    pad = PAD_SHARE * max(bx1 - bx0, by1 - by0)
    bounds = (bx0 - pad, by0 - pad, bx1 + pad, by1 + pad)
    tracks = scene.tracks
    lay = _layout(bounds, len(tracks))
    fig = Figure(figsize=(lay["fig_w"], lay["fig_h"]), dpi=dpi)
    FigureCanvasAgg(fig)
    fw, fh = lay["fig_w"], lay["fig_h"]
    ax = fig.add_axes((LEFT_IN / fw, BOTTOM_IN / fh, lay["map_w"] / fw, lay["map_h"] / fh))
    ax.set_xlim(bounds[0], bounds[2])
    ax.set_ylim(bounds[1], bounds[3])
    ax.set_aspect("equal", adjustable="datalim")
    ax.apply_aspect()
    ax.set_facecolor("#eef1f4")
    ax.set_axisbelow("line")

    map_handles: list = []
    sea = PathPatch(_rings_path(area), facecolor=C.SEA_FILL, edgecolor="#202020", linewidth=1.1, zorder=0.1)
    ax.add_artist(sea)
    map_handles.append(Patch(facecolor=C.SEA_FILL, edgecolor="#202020", label="sea area"))
    for vc, water in scene.regions.items():
        p = _rings_path(chart.geometry(water))
        if p is not None:
            ax.add_artist(PathPatch(p, facecolor=C.REGION_FILL[vc], edgecolor="none", zorder=0.2))
            map_handles.append(Patch(facecolor=C.REGION_FILL[vc], edgecolor="none", label=C.CLASS_LABELS[vc]))

    n = len(scene.points)
    pts = chart.xy(scene.points) if n else np.empty((0, 2))
    classes = np.asarray(scene.value_class, dtype=object)
    if discs and n:
        rx, ry = chart.disc_semi_axes(scene.points, scene.radius_nmi)
        for vc in dict.fromkeys(scene.value_class):
            sel = classes == vc
            colour = C.CLASS_COLOURS.get(vc, C.CLASS_COLOURS["all"])
            p = _discs_path(pts[sel], rx[sel], ry[sel])
            patch = PathPatch(p, facecolor="none", edgecolor=colour, alpha=0.3 if n > 400 else 0.45,
                              linewidth=0.35 if n > 400 else 0.5, zorder=0.35)
            ax.add_artist(patch)
            patch.set_clip_path(sea)  # the discs' parts beyond the sea area say nothing
            radius = float(np.median(scene.radius_nmi[sel]))
            map_handles.append(Line2D([], [], linestyle="none", marker="o", markersize=9, markerfacecolor="none",
                                      markeredgecolor=colour, label=f"detection disc, r {radius:g} nmi ({vc})"))

    if scene.obstacles:
        import shapely

        land = shapely.GeometryCollection([chart.geometry(g) for _, g in scene.obstacles])
        p = _rings_path(land)
        if p is not None:
            ax.add_artist(PathPatch(p, facecolor=C.LAND_FILL, edgecolor=C.LAND_EDGE, linewidth=0.6, zorder=0.5))
        k = len(scene.obstacles)
        map_handles.append(Patch(facecolor=C.LAND_FILL, edgecolor=C.LAND_EDGE,
                                 label=f"island / obstacle ({k})" if k == 1 else f"islands / obstacles ({k})"))

    for k, zone in enumerate(scene.zones):
        p = _rings_path(chart.geometry(zone.geometry))
        if p is None:
            continue
        fill, edge = C.ZONE_STYLE[zone.kind]
        hatch = ZONE_HATCHES[k % len(ZONE_HATCHES)]  # each class's no-go its own hatch where they overlap
        ax.add_artist(PathPatch(p, facecolor=fill, alpha=0.2, edgecolor="none", zorder=0.45))
        ax.add_artist(PathPatch(p, facecolor="none", edgecolor=edge, hatch=hatch, linewidth=0.6, zorder=0.46))
        map_handles.append(Patch(facecolor=fill, alpha=0.4, edgecolor=edge, hatch=hatch, label=zone.label))

    dot = _marker_size(n, lay["map_w"])
    if not tracks and n:
        for vc in dict.fromkeys(scene.value_class):
            sel = classes == vc
            colour = C.CLASS_COLOURS.get(vc, C.CLASS_COLOURS["all"])
            ax.scatter(pts[sel, 0], pts[sel, 1], s=dot ** 2, color=colour, linewidths=0, zorder=3)
            map_handles.append(Line2D([], [], linestyle="none", marker="o", markersize=4, color=colour,
                                      label=f"detection point ({vc}): {int(sel.sum())}"))

    vehicle_handles = []
    line_w = 1.3 if n <= 600 else 0.9
    ends_xy, colours = [], []
    for k, t in enumerate(tracks):
        colour, dash = C.route_style(k)
        xy = chart.xy(t.path)
        ax.plot(xy[:, 0], xy[:, 1], color=colour, linestyle=dash, linewidth=line_w, zorder=2.0 + k * 1e-3,
                solid_joinstyle="round")
        sel = scene.owner == k
        if sel.any():
            ax.scatter(pts[sel, 0], pts[sel, 1], s=dot ** 2, color=colour, linewidths=0, zorder=3)
        if len(xy):
            ends_xy.append(xy[-1])
            colours.append(colour)
        vehicle_handles.append(Line2D([], [], color=colour, linestyle=dash, linewidth=1.6, marker="o", markersize=3,
                                      label=f"{t.name} ({t.vehicle_class}): {t.detection_points} pts, "
                                            f"{t.path_nmi:.1f} nmi, {t.time_h:.1f} h"
                                            f"{', back to start' if t.returns_home else ''}"))
    marker_size = 70 if len(tracks) <= 8 else 45
    start_markers = end_markers = None
    if tracks:
        e = np.array(ends_xy).reshape(-1, 2)
        end_markers = ax.scatter(e[:, 0], e[:, 1], marker="s", s=marker_size * 0.7, c=colours, edgecolors="black",
                                 linewidths=0.8, zorder=4)
        map_handles.append(Line2D([], [], linestyle="none", marker="o", markersize=4, color="#555555",
                                  label="detection point (its vehicle's colour)"))
    if scene.starts:
        # A start shared by several vehicles is white; a vehicle's own start takes its colour.
        colour_of = {t.name: C.route_style(k)[0] for k, t in enumerate(tracks)}
        s = chart.xy(np.array([p for _, p in scene.starts]))
        face = [colour_of[names[0]] if len(names) == 1 and names[0] in colour_of else "white"
                for names, _ in scene.starts]
        start_markers = ax.scatter(s[:, 0], s[:, 1], marker="^", s=marker_size * 1.2, c=face, edgecolors="black",
                                   linewidths=0.9, zorder=4.1)
        shared = sum(1 for names, _ in scene.starts if len(names) > 1)
        text = "route start" if tracks else "vehicle start"
        if tracks and shared:
            text += " (white: shared)"
        map_handles.append(Line2D([], [], linestyle="none", marker="^", markersize=8, markerfacecolor="white",
                                  markeredgecolor="black", label=text))
    if tracks:
        map_handles.append(Line2D([], [], linestyle="none", marker="s", markersize=7, markerfacecolor="white",
                                  markeredgecolor="black", label="route end (vehicle's colour)"))

    _graticule(ax, chart, lay["map_w"], lay["map_h"])
    fig.text(LEFT_IN / fw, 1 - 0.22 / fh, scene.title, fontsize=11.5, fontweight="bold", va="top")
    fig.text(LEFT_IN / fw, 1 - 0.50 / fh, scene.subtitle, fontsize=8.5, va="top", color="#333333")

    side_x = (LEFT_IN + lay["map_w"] + GAP_IN) / fw
    top_y = (BOTTOM_IN + lay["map_h"]) / fh
    legends = []
    leg = fig.legend(handles=map_handles, loc="upper left", bbox_to_anchor=(side_x, top_y), fontsize=7.5,
                     title="map", title_fontsize=8, alignment="left", frameon=False, borderaxespad=0.0,
                     handlelength=1.8)
    legends.append(leg)
    if vehicle_handles:
        renderer = fig.canvas.get_renderer()
        bb = leg.get_window_extent(renderer)
        below = bb.y0 / (fh * dpi) - 0.12 / fh
        leg2 = fig.legend(handles=vehicle_handles, loc="upper left", bbox_to_anchor=(side_x, below),
                          fontsize=7 if len(tracks) <= 40 else 6, title="vehicles: points, path, mission time",
                          title_fontsize=8, alignment="left", frameon=False, borderaxespad=0.0,
                          ncols=lay["columns"], handlelength=2.2, columnspacing=1.0)
        legends.append(leg2)
    scale_nmi, bar = _scale_bar(fig, ax, chart, side_x, lay, fw, fh)
    return ChartFigure(fig, ax, tuple(legends), bar, scale_nmi, chart, start_markers, end_markers)


def _scale_bar(fig, ax, chart: C.Chart, side_x: float, lay: dict, fw: float, fh: float):
    """A scale bar and a north arrow at the foot of the side column, at the map's own scale."""
    x0, x1 = ax.get_xlim()
    width_nmi = x1 - x0
    length = C.scale_length(width_nmi, 0.2)
    in_per_nmi = ax.get_position().width * fw / width_nmi
    bar_in = length * in_per_nmi
    if bar_in > lay["side"] - 0.9:  # a map this wide: a shorter bar fits the column
        length = C.scale_length((lay["side"] - 0.9) / in_per_nmi, 1.0)
        bar_in = length * in_per_nmi
    y = (BOTTOM_IN + 0.25) / fh
    xa = side_x
    xb = side_x + bar_in / fw
    thick = 0.07 / fh
    for a, b, face in ((xa, (xa + xb) / 2, "black"), ((xa + xb) / 2, xb, "white")):
        fig.add_artist(Rectangle((a, y - thick / 2), b - a, thick, transform=fig.transFigure, facecolor=face,
                                 edgecolor="black", linewidth=0.8))
    fig.text(xa, y + 0.08 / fh, "0", fontsize=7.5, ha="center", va="bottom")
    fig.text(xb, y + 0.08 / fh, C.fmt_nmi(length), fontsize=7.5, ha="center", va="bottom")
    where = f" at {C.dm_label(chart.lat_c, 'lat', 0.1)}" if chart.geographic else ""
    fig.text(xa, y - 0.10 / fh, f"scale true{where}", fontsize=6.5, va="top", color="#444444")
    nx = xb + 0.55 / fw
    fig.add_artist(FancyArrow(nx, y - 0.05 / fh, 0, 0.42 / fh, width=0.05 / fw, head_width=0.16 / fw,
                              head_length=0.14 / fh, color="black", transform=fig.transFigure,
                              length_includes_head=True))
    fig.text(nx, y + 0.42 / fh, "N", fontsize=9, fontweight="bold", ha="center", va="bottom")
    return length, (xa, xb, y)


def render_png(scene, **kw) -> bytes:
    drawn = draw_chart(scene, **kw)
    buf = io.BytesIO()
    drawn.figure.savefig(buf, format="png", dpi=drawn.figure.dpi)
    return buf.getvalue()


def save_png(scene, path: str | Path, **kw) -> None:
    write_bytes_atomic(path, render_png(scene, **kw))

"""A scene as one self-contained interactive HTML map (``plan.html``, ``layout.html``).

The page needs no network: the scene is inlined as JSON, and so are the project's own
viewer script and style (``viewer.js``, ``viewer.css`` beside this module, read at write
time).  The viewer draws SVG: pan (drag), zoom (wheel, buttons), vehicles on and off,
a waypoint's vehicle, seq, position and hold on hover, detection discs, fences, islands,
a graticule in degrees and minutes and a scale bar in nmi, both redrawn as you zoom.

Coordinates go in as chart nautical miles (see :mod:`.chart`) rounded to 0.1 m, and
waypoint positions also as the integer degE7 a vehicle receives, so a tooltip shows what
was uploaded.  After drawing, the page writes what it drew into ``#render-report`` (JSON),
which the browser tests read.
"""

from __future__ import annotations

import html as htmllib
import json
import math
from importlib import resources
from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic
from ..geometry import polygon_parts
from . import chart as C

DECIMALS = 4  # chart nmi: 0.0001 nmi = 0.19 m


def _flat(xy: np.ndarray) -> list[float]:
    return np.round(np.asarray(xy, dtype=float).reshape(-1), DECIMALS).tolist()


def _rings(geom, chart: C.Chart) -> list[list[float]]:
    """Every ring of a (lon, lat) geometry as a flat [x0, y0, x1, y1, ...] list of chart nmi (not closed)."""
    out = []
    for poly in polygon_parts(geom):
        for ring in (poly.exterior, *poly.interiors):
            xy = chart.xy(np.asarray(ring.coords)[:-1])
            if len(xy) >= 3:
                out.append(_flat(xy))
    return out


def _hold(value: float):
    if math.isnan(value):
        return None
    return "inf" if math.isinf(value) else round(float(value), 3)


def scene_payload(scene) -> dict:
    """The JSON the viewer draws: a scene in chart coordinates."""
    chart = C.chart_for(scene)
    area = chart.geometry(scene.area)
    x0, y0, x1, y1 = area.bounds
    pad = 0.03 * max(x1 - x0, y1 - y0)
    n = len(scene.points)
    pts = chart.xy(scene.points) if n else np.empty((0, 2))
    rx, ry = chart.disc_semi_axes(scene.points, scene.radius_nmi) if n else (np.empty(0), np.empty(0))
    class_names = list(dict.fromkeys(scene.value_class))
    class_index = {vc: i for i, vc in enumerate(class_names)}
    vehicles = []
    for k, t in enumerate(scene.tracks):
        colour, dash = C.route_style(k)
        wp = t.waypoints
        latlon_e7 = np.round(wp.lonlat[:, ::-1] * 1e7).astype(np.int64)
        vehicles.append({
            "name": t.name, "class": t.vehicle_class, "serves": t.serves, "firmware": t.firmware,
            "colour": colour, "dash": dash != "solid",
            "path": _flat(chart.xy(t.path)), "returns": t.returns_home,
            "wp": {"xy": _flat(chart.xy(wp.lonlat)), "latlon": latlon_e7.reshape(-1).tolist(),
                   "seq": wp.seq.tolist(), "cmd": list(wp.command), "kind": list(wp.kind),
                   "hold": [_hold(h) for h in wp.hold_s], "z": np.round(wp.altitude_m, 2).tolist()},
            "points": t.detection_points, "path_nmi": round(t.path_nmi, 3), "time_h": round(t.time_h, 3),
            "feasible": t.feasible,
        })
    return {
        "name": scene.name, "title": scene.title, "subtitle": scene.subtitle,
        "chart": {"geographic": chart.geographic, "lat_c": chart.lat_c, "lon_c": chart.lon_c,
                  "kx": chart.kx, "ky": chart.ky},
        "bounds": [round(v, DECIMALS) for v in (x0 - pad, y0 - pad, x1 + pad, y1 + pad)],
        "area": _rings(scene.area, chart),
        "regions": {vc: _rings(geom, chart) for vc, geom in scene.regions.items()},
        "obstacles": {"names": [name for name, _ in scene.obstacles],
                      "rings": [_rings(geom, chart) for _, geom in scene.obstacles]},
        "fences": [{"inclusion": f.inclusion, "ring": _flat(chart.xy(f.ring)), "radius_m": f.radius_m,
                    "items": f.vertices} for f in scene.fences],
        "zones": [{"kind": z.kind, "label": z.label, "rings": _rings(z.geometry, chart),
                   "fill": C.ZONE_STYLE[z.kind][0], "stroke": C.ZONE_STYLE[z.kind][1]} for z in scene.zones],
        "classes": [{"name": vc, "label": C.CLASS_LABELS.get(vc, vc), "colour": C.CLASS_COLOURS.get(vc, "#2e8b57"),
                     "fill": C.REGION_FILL.get(vc)} for vc in class_names],
        "points": {"xy": _flat(pts), "rx": np.round(rx, DECIMALS).tolist(), "ry": np.round(ry, DECIMALS).tolist(),
                   "cls": [class_index[vc] for vc in scene.value_class], "owner": scene.owner.tolist()},
        "starts": [{"vehicles": list(names), "xy": _flat(chart.xy(p))} for names, p in scene.starts],
        "vehicles": vehicles,
        "style": {"land": C.LAND_FILL, "land_edge": C.LAND_EDGE, "sea": C.SEA_FILL,
                  "fence_in": C.FENCE_COLOURS[True], "fence_out": C.FENCE_COLOURS[False]},
    }


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _script_json(data: dict) -> str:
    """JSON safe inside a <script> element: no "</script>", no "<!--"."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render_html(scene) -> str:
    title = htmllib.escape(scene.title)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{title}</title>\n<style>\n{_asset('viewer.css')}</style>\n</head>\n<body>\n"
        "<div id=\"app\"><aside id=\"side\"></aside><main id=\"map\"></main></div>\n"
        "<pre id=\"render-report\" hidden></pre>\n"
        f"<script type=\"application/json\" id=\"scene-data\">{_script_json(scene_payload(scene))}</script>\n"
        f"<script>\n{_asset('viewer.js')}</script>\n</body>\n</html>\n"
    )


def save_html(scene, path: str | Path) -> None:
    write_text_atomic(path, render_html(scene))

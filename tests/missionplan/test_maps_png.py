"""plan.png, layout.png and convergence.png: what the drawn figures say, checked from their matplotlib objects.

Positions are read back through the tick labels alone: the degree-minute labels are parsed,
a line is fitted through (tick position, labelled degrees), and the start and end markers
must then sit at the lat/lon of the ``.plan`` files' home and last waypoint.  The scale
bar's length, measured through the same labels, must be the nmi it claims along the
WGS84 parallel it names (pyproj's geodesics).  Legends must lie outside the map.
"""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyproj import Geod

from missionplan.maps import scene_from_layout, scene_from_plan
from missionplan.maps.chart import dm_label, parse_dm
from missionplan.maps.convergence import CONVERGED_WITHIN, convergence_facts, draw_convergence
from missionplan.maps.png import draw_chart
from missionplan.routing.problem import GAHistory

GEOD = Geod(ellps="WGS84")
DM = re.compile(r"\d+°(\d\d(\.\d+)?′)?[NSEW]?")


def tick_fit(ax, axis: str) -> tuple[float, float]:
    """(degrees per data unit, degrees at data 0) from the parsed tick labels of the x or y axis."""
    get = ax.get_xticks if axis == "x" else ax.get_yticks
    labels = ax.get_xticklabels() if axis == "x" else ax.get_yticklabels()
    texts = [t.get_text() for t in labels]
    assert len(texts) >= 2 and all(DM.fullmatch(t) for t in texts), texts
    assert all(t[-1] in ("EW" if axis == "x" else "NS") for t in texts if t[-2] != "0")
    pos, deg = np.asarray(get(), dtype=float), np.array([parse_dm(t) for t in texts])
    slope, intercept = np.polyfit(pos, deg, 1)
    assert np.abs(slope * pos + intercept - deg).max() < 1e-9  # the labels are one linear scale
    return slope, intercept


def to_lonlat(ax, xy) -> np.ndarray:
    (sx, ix), (sy, iy) = tick_fit(ax, "x"), tick_fit(ax, "y")
    xy = np.atleast_2d(xy)
    return np.column_stack([sx * xy[:, 0] + ix, sy * xy[:, 1] + iy])


def plan_files(folder, names):
    return {n: json.loads((folder / f"{n}.plan").read_text())["mission"] for n in names}


def last_position(mission) -> tuple[float, float]:
    """(lon, lat) where the vehicle ends: home after RETURN_TO_LAUNCH, else the last positioned item."""
    if mission["items"][-1]["command"] == 20:
        return mission["plannedHomePosition"][1], mission["plannedHomePosition"][0]
    item = [i for i in mission["items"] if i["frame"] != 2 and i["command"] < 100][-1]
    return item["params"][5], item["params"][4]


@pytest.mark.parametrize("case", ["mixed", "irregular"])
def test_plan_png_is_a_lat_lon_chart_with_starts_and_ends_where_the_files_put_them(planned, case):
    scenario, result, folder = planned[case]
    drawn = draw_chart(scene_from_plan(result))
    ax = drawn.map_axes
    missions = plan_files(folder, [v.name for v in scenario.vehicles])
    homes = {(round(m["plannedHomePosition"][1], 9), round(m["plannedHomePosition"][0], 9)) for m in missions.values()}
    starts = to_lonlat(ax, drawn.start_markers.get_offsets())
    assert len(starts) == len(homes)  # one marker per distinct start
    for lon, lat in starts:
        assert min(abs(lon - a) + abs(lat - b) for a, b in homes) < 2e-6
    ends = to_lonlat(ax, drawn.end_markers.get_offsets())
    expected = np.array([last_position(m) for m in missions.values()])
    assert np.abs(ends - expected).max() < 2e-6
    # North up, east right, true shape at the chart's centre latitude
    (sx, _), (sy, _) = tick_fit(ax, "x"), tick_fit(ax, "y")
    lat_c = float(np.mean(to_lonlat(ax, [(0, ax.get_ylim()[0]), (0, ax.get_ylim()[1])])[:, 1]))
    lon = scenario.origin.lon
    m_lon = GEOD.inv(lon, lat_c, lon + 0.01, lat_c)[2] / 0.01
    m_lat = GEOD.inv(lon, lat_c - 0.005, lon, lat_c + 0.005)[2] / 0.01
    assert sx > 0 and sy > 0
    assert (1 / sx) / (1 / sy) == pytest.approx(m_lon / m_lat, rel=2e-3)  # data units per degree, lon vs lat
    assert ax.get_aspect() == 1.0


def _no_overlap(a, b) -> bool:
    return a.x1 <= b.x0 or b.x1 <= a.x0 or a.y1 <= b.y0 or b.y1 <= a.y0


def _check_outside(drawn):
    fig, ax = drawn.figure, drawn.map_axes
    renderer = fig.canvas.get_renderer()
    box = ax.get_window_extent(renderer)
    whole = fig.bbox
    boxes = [leg.get_window_extent(renderer) for leg in drawn.legends]
    for b in boxes:
        assert _no_overlap(b, box), (b, box)
        assert whole.x0 <= b.x0 and b.x1 <= whole.x1 + 1 and whole.y0 <= b.y0 and b.y1 <= whole.y1 + 1
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert _no_overlap(boxes[i], boxes[j])
    return [t.get_text() for leg in drawn.legends for t in leg.get_texts()]


def test_legends_sit_outside_the_map_and_name_shading_islands_and_every_vehicle(planned):
    scenario, result, _ = planned["irregular"]
    drawn = draw_chart(scene_from_plan(result))
    texts = _check_outside(drawn)
    assert {"high-value water", "low-value water", "islands / obstacles (3)"} <= set(texts)
    for v in scenario.vehicles:
        (line,) = [t for t in texts if t.startswith(v.name + " ")]
        assert f"{v.vehicle_class.name}" in line and f"{result.vehicle(v.name).path_nmi:.1f} nmi" in line


def test_the_scale_bar_is_as_long_as_it_says_along_the_parallel_it_names(planned):
    _, result, _ = planned["irregular"]
    drawn = draw_chart(scene_from_plan(result))
    fig, ax = drawn.figure, drawn.map_axes
    texts = [t.get_text() for t in fig.texts]
    (label,) = [t for t in texts if re.fullmatch(r"[\d.]+ nmi", t)]
    (where,) = [t for t in texts if t.startswith("scale true at ")]
    nmi = float(label.split()[0])
    lat = parse_dm(where.removeprefix("scale true at "))
    xa, xb, _ = drawn.scale_bar
    px = np.array([[xa * fig.bbox.width, 0.0], [xb * fig.bbox.width, 0.0]])
    data = ax.transData.inverted().transform(px)  # linear: the bar is outside the axes, the scale is the same
    lon_a, lon_b = to_lonlat(ax, data)[:, 0]
    metres = GEOD.inv(lon_a, lat, lon_b, lat)[2]
    assert metres / 1852.0 == pytest.approx(nmi, rel=3e-3)


def test_a_chart_of_82_islands_2000_points_and_16_vehicles_keeps_its_legend_clear(archipelago):
    plan = archipelago
    drawn = draw_chart(scene_from_plan(plan))
    texts = _check_outside(drawn)
    assert "islands / obstacles (82)" in texts
    assert sum(1 for t in texts for v in plan.vehicles if t.startswith(v.name + " ")) == 16
    buf = io.BytesIO()
    drawn.figure.savefig(buf, format="png")
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n" and len(buf.getvalue()) < 1_500_000


def test_layout_png_colours_points_by_value_class_and_marks_the_start(planned):
    scenario, result, _ = planned["irregular"]
    drawn = draw_chart(scene_from_layout(scenario, result.layout))
    texts = _check_outside(drawn)
    counts = result.layout.counts()
    assert {f"detection point ({vc}): {n}" for vc, n in counts.items()} <= set(texts)
    (start,) = to_lonlat(drawn.map_axes, drawn.start_markers.get_offsets())
    lat, lon = scenario.frame.to_latlon(*scenario.vehicles[0].start)
    assert tuple(start) == pytest.approx((lon, lat), abs=2e-6)


@settings(max_examples=200, deadline=None)
@given(st.floats(-89.99, 89.99), st.sampled_from([0.01, 0.1, 0.25, 0.5, 1, 5, 15, 60, 120]))
def test_degree_minute_labels_round_to_their_step(deg, step):
    for axis in ("lat", "lon"):
        label = dm_label(deg, axis, step)
        assert DM.fullmatch(label), label
        assert abs(parse_dm(label) - deg) <= (0.5 * min(step, 1) / 60 if step < 60 else 0.5 / 60) + 1e-9


# ---------------------------------------------------------------------------------------------- convergence


def test_convergence_facts_of_a_known_history():
    best = np.array([100, 60, 30, 10.2, 10.05, 10.0, 10.0, 10.0])
    facts = convergence_facts(best, best * 2)
    # within 0.1% of 10.0 (<= 10.01) from generation 6 on; within 5% (<= 10.5) from generation 4
    assert (facts.final, facts.converged_at, facts.tail_from, facts.final_search) == (10.0, 6, 4, False)
    polished = convergence_facts(np.append(best, 9.5), np.append(best, 9.5) * 2, final_search=True)
    assert (polished.final, polished.ga_final, polished.converged_at) == (9.5, 10.0, 6)
    assert convergence_facts(np.array([]), np.array([])) is None


def test_convergence_png_shows_the_converged_value_on_linear_axes(planned):
    _, result, _ = planned["irregular"]
    h = result.routing.history
    fig, facts = draw_convergence(h, title="irregular")
    left, right = fig.axes
    assert left.get_yscale() == right.get_yscale() == "linear"
    best, worst = np.asarray(h.best), np.asarray(h.worst)
    lo, hi = left.get_ylim()
    assert lo <= best.min() and best[-1] <= hi
    if worst.max() > 3 * best[-1]:  # the first generations' spike is clipped, not squashing the rest
        assert hi < worst.max() and hi < 3 * best[-1]
    r_lo, r_hi = right.get_ylim()
    assert r_lo < best[-1] < r_hi and (r_hi - r_lo) < 0.2 * best[-1]
    # the generation of convergence, recomputed here from the history
    ga = best[:-1] if h.final_search else best
    inside = ga <= ga[-1] * (1 + CONVERGED_WITHIN)
    g = next(k for k in range(len(ga)) if inside[k:].all()) + 1
    texts = " ".join(t.get_text() for t in right.texts)
    assert f"final best {best[-1]:.6g} h" in texts and f"from generation {g:,} of {len(best):,}" in texts


def test_convergence_of_no_generations_says_so():
    empty = GAHistory(np.zeros(0), np.zeros(0), np.zeros(0), "nmi")
    fig, facts = draw_convergence(empty, title="x")
    assert facts is None and "no generations were run" in fig.texts[0].get_text()


@pytest.mark.parametrize("origin", [(-36.0, 179.9), (89.8, 10.0)], ids=["antimeridian", "pole"])
def test_charts_across_the_antimeridian_and_near_a_pole(origin):
    from dataclasses import replace

    from pipeline_cases import mixed_fleet

    from missionplan import GeoPoint, make_layout

    scenario = replace(mixed_fleet(), origin=GeoPoint(*origin))
    drawn = draw_chart(scene_from_layout(scenario, make_layout(scenario)))
    ax = drawn.map_axes
    _check_outside(drawn)
    if origin[0] > 80:  # no lat/lon chart this close to the pole: the planner's frame, in nmi
        assert not drawn.chart.geographic and ax.get_xlabel() == "x east of the origin (nmi)"
        starts = np.asarray(drawn.start_markers.get_offsets())
        assert starts == pytest.approx(np.array([v.start for v in scenario.vehicles]), abs=1e-6)
        return
    texts = [t.get_text() for t in ax.get_xticklabels()]
    assert any(t.endswith("E") for t in texts) and any(t.endswith("W") for t in texts)
    lons = np.array([parse_dm(t) for t in texts])
    unwrapped = np.where(lons < 0, lons + 360.0, lons)
    steps = np.diff(unwrapped)
    assert np.all(steps > 0) and np.allclose(steps, steps[0])  # one even scale across 180°

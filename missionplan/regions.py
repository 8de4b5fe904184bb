"""Value classes: split open water into high- and low-value sub-regions (paper §3.1.1).

The area's bounding box is cut into N_X x N_Y sub-regions, each clipped to open
water.  A sub-region whose mean search value is at least the global mean is
high-value (ties go to high), otherwise low-value.  Means are taken over the
value-map cells whose centres fall in the sub-region's water; a sub-region too
small to hold a cell centre takes the value at its representative point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

if TYPE_CHECKING:  # for the annotation only: scenario.py imports this module (Scenario.summary)
    from .scenario import Scenario


@dataclass(frozen=True, slots=True)
class SubRegion:
    ix: int
    iy: int
    water: BaseGeometry  # the sub-region's open water
    mean_value: float
    value_class: str  # "high" or "low"


@dataclass(frozen=True, slots=True)
class ValueRegions:
    cells: tuple[SubRegion, ...]
    global_mean: float
    high: BaseGeometry  # union of high-value water
    low: BaseGeometry

    def water_of(self, value_class: str):
        if value_class == "all":
            return shapely.union_all([self.high, self.low])
        return self.high if value_class == "high" else self.low


def _polygonal(geom):
    """The polygons of a geometry: clipping can leave stray lines or points where boundaries touch."""
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    parts = [g for g in getattr(geom, "geoms", ()) if isinstance(g, (Polygon, MultiPolygon)) and not g.is_empty]
    return shapely.union_all(parts) if parts else Polygon()


def classify_regions(scenario: Scenario) -> ValueRegions:
    water = scenario.water
    vm = scenario.value_map
    gx, gy = vm.cell_centres()
    inside = shapely.contains_xy(water, gx, gy)
    vals = vm.values
    # The global mean over the open water (the paper's mean over the whole value matrix P;
    # restricting it to water keeps land out of the baseline).
    global_mean = float(vals[inside].mean()) if inside.any() else float(vals.mean())
    nx, ny = scenario.subregions
    x0, y0, x1, y1 = scenario.area.polygon.bounds
    xs = np.linspace(x0, x1, nx + 1)
    ys = np.linspace(y0, y1, ny + 1)
    cells: list[SubRegion] = []
    for iy in range(ny):
        for ix in range(nx):
            box = shapely.box(xs[ix], ys[iy], xs[ix + 1], ys[iy + 1])
            w = _polygonal(water.intersection(box))
            if w.is_empty or w.area <= 1e-9:
                continue
            # Boxes are half-open [x0, x1) x [y0, y1); the last column and row also take their far edge,
            # so every cell centre falls in exactly one box.
            in_x = (gx >= xs[ix]) & ((gx < xs[ix + 1]) | ((ix == nx - 1) & (gx <= xs[-1])))
            in_y = (gy >= ys[iy]) & ((gy < ys[iy + 1]) | ((iy == ny - 1) & (gy <= ys[-1])))
            mask = inside & in_x & in_y
            if mask.any():
                mean = float(vals[mask].mean())
            else:
                p = w.representative_point()
                mean = float(vm.sample(p.x, p.y))
            cells.append(SubRegion(ix, iy, w, mean, "high" if mean >= global_mean - 1e-12 else "low"))
    high = _polygonal(shapely.union_all([c.water for c in cells if c.value_class == "high"]))
    low = _polygonal(shapely.union_all([c.water for c in cells if c.value_class == "low"]))
    return ValueRegions(tuple(cells), global_mean, high, low)

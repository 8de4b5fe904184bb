"""A layout as GeoJSON (WGS84 lon/lat) and as a map, for ``missionplan layout``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely

from ..atomic import write_text_atomic
from ..files.geojson import feature, feature_collection


def _to_lonlat(geom, frame):
    return shapely.transform(geom, frame.xy_to_lonlat_array)


def layout_geojson(scenario, layout) -> dict:
    """Features tagged ``kind``: area, obstacle, region (value_class), detection (class, radius_nmi)."""
    frame = scenario.frame
    feats = [feature(_to_lonlat(scenario.area.polygon, frame), kind="area", name=scenario.name,
                     area_nmi2=round(scenario.area.polygon.area, 3))]
    for obs in scenario.obstacles:
        feats.append(feature(_to_lonlat(obs.polygon, frame), kind="obstacle", name=obs.name))
    for vc in ("high", "low"):
        water = layout.regions.water_of(vc)
        if not water.is_empty and water.area > 1e-6:
            feats.append(feature(_to_lonlat(water, frame), kind="region", value_class=vc,
                                 area_nmi2=round(water.area, 3)))
    lonlat = frame.xy_to_lonlat_array(np.asarray(layout.points)) if len(layout.points) else np.empty((0, 2))
    for i, ((lon, lat), (x, y), vc, r) in enumerate(zip(lonlat, layout.points, layout.value_class, layout.radius)):
        feats.append(feature({"type": "Point", "coordinates": [float(lon), float(lat)]}, kind="detection",
                             index=i, **{"class": vc}, radius_nmi=float(r), x_nmi=round(float(x), 4),
                             y_nmi=round(float(y), 4)))
    cov = layout.coverage
    return feature_collection(
        feats, scenario=scenario.name, method=layout.method, seed=layout.seed, spacing=layout.spacing,
        points=len(layout), coverage=cov.fraction, coverage_verified=cov.verified,
        coverage_per_class=dict(cov.per_class), coverage_samples=cov.samples,
    )


def write_layout_files(folder: str | Path, scenario, layout, *, plot: bool = True) -> list[Path]:
    folder = Path(folder)
    out = [folder / "layout.geojson"]
    write_text_atomic(out[0], json.dumps(layout_geojson(scenario, layout), indent=1, allow_nan=False) + "\n")
    if plot:
        from ..maps import write_layout_maps

        out += write_layout_maps(scenario, layout, folder)
    return out

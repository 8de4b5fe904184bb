"""Small shapely helpers shared by the stages."""

from __future__ import annotations


def polygon_parts(geom) -> list:
    """The non-empty polygons of a geometry (a Polygon, a MultiPolygon or a collection).

    Clipping and union can leave stray lines and points where boundaries touch; they are dropped.
    """
    if geom is None or geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    return [g for g in getattr(geom, "geoms", ()) if g.geom_type == "Polygon" and not g.is_empty]

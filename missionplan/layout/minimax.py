"""Fewer points by moving them all at once: a minimax Lloyd iteration.

Every point of water is nearest to one detection point: the one whose Voronoi cell
holds it.  So the points cover the water exactly when every cell, clipped to the
water, lies within the radius of its own point -- and the farthest point of a
polygon from any point is one of its vertices, so that is a finite check.

A point is moved to the centre of the smallest circle enclosing its clipped cell
(snapped into the placement water when that centre is on land): that is where its
cell needs the least radius.  Repeated over all points, the cells even out: the
hexagonal lattice of the interior is a fixed point, and near coasts and obstacles
the points shift, as a whole neighbourhood at a time, until the gaps that a clipped
lattice leaves there close.  That is what greedy repair (one point per gap) and
local moves (one point at a time) cannot do.

:func:`tighten` runs the iteration until every cell is within the radius;
:func:`compact` then drops one point at a time (the one with the least water of its
own) while :func:`tighten` still succeeds.  No randomness: one input, one result.
"""

from __future__ import annotations

import numpy as np
import shapely

from .common import snap_into
from ._cells import clipped_cell_vertices, enclosing_circles, water_rings
from .coverage import cell_radii, clipped_cells, unique_points, vertex_radii  # noqa: F401  (cell_radii: re-exported)

TIGHTEN_ITERATIONS = 200  # a clipped lattice's edge gaps close in about 40; a point fewer can take 180
OVER_RELAXATION = 1.8  # each point moves this many times the way to its cell's centre
PACE_WINDOW = 10  # rounds over which the worst excess's pace is measured
COMPACT_REMOVALS = 12  # at most this many points dropped (each costs a full tighten)
# Point-rounds (points x rounds) one piece may spend: the irregular area at r = 5 uses
# about 110 000; a much larger layout gets fewer rounds and keeps its repaired lattice.
WORK_POINT_ROUNDS = 200_000


class Work:
    """A budget of point-rounds shared by one piece's :func:`tighten` calls.  Rounds are
    counted, not timed, so one input still gives one result on any machine."""

    def __init__(self, point_rounds: int = WORK_POINT_ROUNDS):
        self.left = int(point_rounds)

    def rounds(self, n: int) -> int:
        return self.left // max(1, n)


def _unique(points: np.ndarray) -> np.ndarray:
    # Voronoi cells of coincident points are undefined (two points snapped onto one coast point)
    return unique_points(points)


def cell_vertices(points: np.ndarray, water, rings) -> tuple[np.ndarray, np.ndarray]:
    """The vertices of each point's Voronoi cell clipped to the water, and their point:
    computed (:func:`._cells.clipped_cell_vertices`), or taken from the drawn cells when that fails."""
    got = clipped_cell_vertices(points, water, rings)
    if got is None:
        got = shapely.get_coordinates(clipped_cells(points, water), return_index=True)
    return got


def tighten(points: np.ndarray, water, place, radius: float,
            iterations: int = TIGHTEN_ITERATIONS, work: Work | None = None) -> np.ndarray | None:
    """Moves the points until every clipped Voronoi cell lies within ``radius`` of its point.

    Points whose cell holds no water are dropped.  Returns the points, or None if
    ``iterations`` rounds (or the ``work`` budget) do not get there; given up early
    when the worst cell's excess, shrinking at its pace of the last rounds, could not
    reach zero in the rounds left.
    """
    pts = _unique(np.asarray(points, dtype=float).reshape(-1, 2))
    work = work or Work(len(pts) * iterations)
    rings = water_rings(water)
    excess = []
    for it in range(iterations):
        left = min(iterations - it, work.rounds(len(pts)))
        if len(pts) < 2 or left < 1:
            return None
        work.left -= len(pts)
        xy, index = cell_vertices(pts, water, rings)
        empty = np.bincount(index, minlength=len(pts)) == 0
        if empty.any():
            pts = pts[~empty]
            continue
        excess.append(vertex_radii(pts, xy, index).max() - radius)
        if excess[-1] <= 0.0:
            return pts
        if len(excess) > PACE_WINDOW:
            pace = (excess[-1 - PACE_WINDOW] - excess[-1]) / PACE_WINDOW
            if pace <= 0.0 or excess[-1] / pace > left:
                return None
        centres = enclosing_circles(xy, index, len(pts))[:, :2]
        # Over-relaxed: past the centre, which the neighbours' moves would otherwise make it chase
        pts = _unique(snap_into(place, pts + OVER_RELAXATION * (centres - pts)))
    return None


def compact(points: np.ndarray, water, place, radius: float,
            max_removals: int = COMPACT_REMOVALS, work: Work | None = None) -> np.ndarray:
    """Drops points one at a time -- the one whose clipped cell has the least water --
    while :func:`tighten` can still bring every cell within ``radius``.  ``points``
    must already satisfy that; the last set that does is returned."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    for _ in range(max_removals):
        if len(pts) < 3:
            break
        area = shapely.area(clipped_cells(pts, water))
        trial = tighten(np.delete(pts, int(np.argmin(area)), axis=0), water, place, radius, work=work)
        if trial is None:
            break
        pts = trial
    return pts

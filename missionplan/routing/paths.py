"""The path a route flies: its nodes in order with the detour corners between them.

One walk for the router's routes (:func:`missionplan.routing.solve`'s assembly) and for a re-plan
policy's routes that come without a path (:func:`missionplan.replan.route_path`).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


def path_through(nodes: Sequence[int], node_xy: np.ndarray,
                 leg: Callable[[int, int], np.ndarray]) -> tuple[np.ndarray, tuple[str, ...]]:
    """The vertices flown through ``nodes`` (the first is the start; ``node_xy[k]`` is where
    ``nodes[k]`` is) with the corners ``leg(a, b)`` between each two, and each vertex's kind:
    "start", "detour", "detection", or "return" for the start again at the end of a closed route."""
    xy, kinds = [node_xy[0]], ["start"]
    for k in range(1, len(nodes)):
        for corner in leg(nodes[k - 1], nodes[k]):
            xy.append(corner)
            kinds.append("detour")
        xy.append(node_xy[k])
        kinds.append("return" if nodes[k] == nodes[0] else "detection")  # a start node is never a point
    return np.array(xy, dtype=float), tuple(kinds)

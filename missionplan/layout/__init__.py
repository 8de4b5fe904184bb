"""Detection-point layout: where the vehicles must pass so that their sensors cover
every point of open water.

``make_layout(scenario)`` classifies the water into value classes
(:func:`missionplan.regions.classify_regions`), lays out points per value class at
the detection radius of the vehicle class that serves it, and proves the coverage
(:func:`check_coverage`).  Methods:

* ``"default"`` -- rows fitted to the water, rings on round water (:mod:`.structured`);
* ``"paper"`` -- the paper's Poisson-disk sampling + Voronoi gap filling (:mod:`.paper`);
* ``"baseline"`` -- random sampling refined until covered, the paper's baseline (:mod:`.baseline`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import CoverageError, ScenarioError
from ..frozen import FrozenMap, freeze_mapping, readonly_array
from ..reach import Reach, check_reach
from ..regions import ValueRegions, classify_regions
from ..scenario import LAYOUT_METHODS, Scenario
from .baseline import baseline_class_layout
from .common import ClassDomain, class_domains
from .coverage import CoverageReport, check_coverage
from .paper import paper_class_layout
from .structured import structured_class_layout

__all__ = ["CoverageReport", "Layout", "check_coverage", "make_layout"]


@dataclass(frozen=True, eq=False)
class Layout:
    """Detection points in local nmi, each with the value class it serves and its radius."""

    points: np.ndarray  # (n, 2), read-only
    value_class: tuple[str, ...]
    radius: np.ndarray  # (n,), read-only
    regions: ValueRegions
    coverage: CoverageReport
    method: str
    seconds: float
    seed: int
    spacing: float
    stats: Mapping[str, Any] = field(default_factory=FrozenMap)  # per value class: what each stage added
    reach: Reach | None = None  # where points may stand, and the water left out

    def __post_init__(self) -> None:
        # Frozen through and through (see missionplan.frozen); compared and hashed by identity.
        object.__setattr__(self, "points", readonly_array(self.points, float))
        object.__setattr__(self, "radius", readonly_array(self.radius, float))
        object.__setattr__(self, "value_class", tuple(self.value_class))
        object.__setattr__(self, "stats", freeze_mapping(self.stats))

    def __len__(self) -> int:
        return len(self.points)

    def indices_of(self, value_class: str) -> np.ndarray:
        return np.flatnonzero(np.asarray(self.value_class, dtype=object) == value_class)

    def counts(self) -> dict[str, int]:
        return {vc: int(len(self.indices_of(vc))) for vc in dict.fromkeys(self.value_class)}

    def summary(self) -> str:
        parts = ", ".join(f"{vc} {n}" for vc, n in self.counts().items())
        return f"{self.method} layout: {len(self)} points ({parts}) in {self.seconds:.2f} s; {self.coverage}"


def _class_layout(method: str, domain: ClassDomain, scenario: Scenario, rng, spacing: float):
    planner = scenario.planner
    grid = planner.coverage_grid_nmi
    if method == "paper":
        return paper_class_layout(domain, planner, rng, grid)
    if method == "baseline":
        return baseline_class_layout(domain, planner, rng, grid)
    return structured_class_layout(domain, spacing, grid)


def make_layout(scenario: Scenario, method: str | None = None, *, seed: int | None = None,
                spacing: float | None = None, regions=None) -> Layout:
    """Lays out detection points that cover all open water; raises CoverageError if they do not
    reach ``planner.min_coverage`` (1.0: every point of water, proven)."""
    t0 = time.perf_counter()
    planner = scenario.planner
    method = planner.layout if method is None else method
    if method not in LAYOUT_METHODS:
        raise ScenarioError(f"the layout method must be one of {LAYOUT_METHODS}, got {method!r}", key="planner.layout")
    seed = scenario.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ScenarioError(f"the seed must be an integer >= 0, got {seed!r}", key="seed")
    spacing = planner.layout_spacing if spacing is None else spacing
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float)) or not 0 < spacing <= 1:
        raise ScenarioError(f"the layout spacing must lie in (0, 1], got {spacing!r}", key="planner.layout_spacing")
    regions = classify_regions(scenario) if regions is None else regions  # the preflight's, when given
    # Water no vehicle can search: refused unless planner.min_coverage allows leaving it out.
    reach = check_reach(scenario, regions)
    domains = class_domains(scenario, regions, reach)
    # One child generator per value class: a class's points do not depend on the other's.
    rngs = np.random.default_rng(int(seed)).spawn(len(domains))
    pts, classes, radii, stats = [], [], [], {}
    for domain, rng in zip(domains, rngs):
        p, st = _class_layout(method, domain, scenario, rng, float(spacing))
        pts.append(p)
        classes += [domain.value_class] * len(p)
        radii.append(np.full(len(p), domain.radius))
        stats[domain.value_class] = st
    points = np.concatenate(pts) if pts else np.empty((0, 2))
    radius = np.concatenate(radii) if radii else np.empty(0)
    left_out = {c.value_class: c.left_out for c in reach.classes}
    report = check_coverage(regions, points, classes, radius, grid_nmi=planner.coverage_grid_nmi, left_out=left_out)
    need = planner.min_coverage
    if (need >= 1.0 and not report.verified) or report.fraction < need:
        raise CoverageError(
            f"the {method} layout of {scenario.name} does not cover the water: {report} "
            f"(planner.min_coverage = {need:g}; lower it to accept less)"
        )
    points.setflags(write=False)
    radius.setflags(write=False)
    return Layout(points, tuple(classes), radius, regions, report, method, time.perf_counter() - t0,
                  int(seed), float(spacing), stats, reach)

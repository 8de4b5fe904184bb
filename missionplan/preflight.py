"""Before the work: what a plan will need, estimated from the scenario alone.

:func:`preflight` runs in ``missionplan validate`` and at the start of ``plan()``, so that
``validate`` meets every refusal ``plan`` would meet before routing, and ``plan`` meets it in a
second instead of after minutes of work or an allocation of gigabytes.  It

1. simplifies polygons whose vertices lie closer together than a tolerance far below the
   detection radius (and says so);
2. classifies the value regions and refuses a class that has no water to search;
3. estimates the detection points (water area over the hexagonal cell a point covers, plus a
   term for the coasts), the coverage samples and the router's memory and work, and refuses
   one beyond its limit in :mod:`missionplan.limits` with the estimate and the limit;
4. fits each firmware's geofence (:mod:`missionplan.fence`) and refuses a class whose missions
   cannot fit its vehicles (:mod:`missionplan.capacity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import shapely

from . import limits
from .capacity import capacity_of, mission_overhead
from .errors import ScenarioError
from .geometry import polygon_parts
from .scenario import Obstacle, Scenario, SeaArea

HEX_CELL = 1.5 * math.sqrt(3.0)  # a hexagonal cover gives each point 1.5 * sqrt(3) * r^2 of water
# Extra points along the coasts, per radius of coast: 0.1-0.2 in the examples' default layouts,
# 0.5 at radius 0.5 nmi over 60 x 60 nmi (5,804 points against 5,543 for the water alone).
COAST_POINTS_PER_RADIUS = 0.25
# The paper's layout and the baseline place more points than the default: 1.6-1.7 and 2.0-2.1
# times as many on the paper's three areas (the README's layout table).
METHOD_POINT_FACTOR = {"default": 1.0, "paper": 1.75, "baseline": 2.1}
MIN_WATER_AREA = 1e-6  # nmi^2, as the layout's (missionplan.layout.common)


@dataclass(frozen=True)
class ClassEstimate:
    value_class: str
    class_name: str
    radius_nmi: float
    water_nmi2: float
    points: int  # estimated detection points
    at_least: int  # a lower bound: no disc covers more than pi r^2
    samples: int  # coverage samples


@dataclass(frozen=True)
class Preflight:
    """A scenario checked and sized before planning; ``scenario`` is the one to plan (simplified)."""

    scenario: Scenario
    regions: object  # missionplan.regions.ValueRegions
    classes: tuple[ClassEstimate, ...]
    route_nodes: int = 0
    corners: int = 0
    obstacle_shapes: int = 0
    routing_bytes: float = 0.0
    visibility_tests: float = 0.0
    ga_seconds: float = 0.0
    fences: tuple = ()  # (vehicle names, missionplan.fence.FittedFence) per capacity
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def points(self) -> int:
        return sum(c.points for c in self.classes)

    def lines(self) -> list[str]:
        """What ``missionplan validate`` prints about the plan's size."""
        per = ", ".join(f"{c.value_class} {c.points:,}" for c in self.classes)
        out = [f"  estimate: about {self.points:,} detection points ({per}; at most {limits.MAX_DETECTION_POINTS:,}), "
               f"{sum(c.samples for c in self.classes):,} coverage samples"]
        if self.route_nodes:
            out.append(f"  routing: about {_size(self.routing_bytes)} for the cost matrix "
                       f"({self.corners:,} corners of {self.obstacle_shapes} obstacle shapes; at most "
                       f"{_size(limits.MAX_ROUTING_BYTES)}), GA about {_duration(self.ga_seconds)}")
        notes = list(self.notes)
        for c in self.classes:
            n_vehicles = sum(vc.count for vc in self.scenario.vehicle_classes if vc.serves == c.value_class)
            if c.points < n_vehicles:
                notes.append(f"{c.value_class}-value water: about {c.points} detection point(s) for {n_vehicles} "
                             "vehicles; the plan is refused if a vehicle is left with none")
        for names, fence in self.fences:
            cap = fence.capacity
            if fence.note():
                notes.append(f"{', '.join(names)}: {fence.note()}")
            if cap.fence_items == 0:
                continue
            size = f", {fence.size} of {cap.fence_bytes} bytes" if fence.size is not None else ""
            out.append(f"  geofence for {', '.join(names)} ({cap.source}): {fence.items} of {cap.fence_items} items{size}")
        out += [f"  note: {n}" for n in notes]
        return out


def _size(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h" if s < 172800 else f"{s / 86400:.0f} days"


def _count(n: float) -> str:
    """4.2 million, 12,000."""
    if n >= 1e6:
        return f"{n / 1e6:.3g} million" if n < 1e12 else f"{n:.3g}"
    return f"{int(round(n)):,}"


def preflight(scenario: Scenario, *, routing: bool = True) -> Preflight:
    """Checks and sizes ``scenario`` (see the module); ``routing=False`` stops after the layout's checks."""
    from .regions import classify_regions

    err = _errors(scenario)
    nx, ny = scenario.subregions
    if nx * ny > limits.MAX_SUBREGIONS:
        raise err(f"{nx} x {ny} = {nx * ny:,} sub-regions; at most {limits.MAX_SUBREGIONS:,}", "subregions")
    scenario, notes = simplified(scenario)
    _check_vertices(scenario, err)
    regions = classify_regions(scenario)
    classes = _class_estimates(scenario, regions, err)
    total = sum(c.points for c in classes)
    if total > limits.MAX_DETECTION_POINTS:
        worst = max(classes, key=lambda c: c.points)
        water = "water" if worst.value_class == "all" else f"{worst.value_class}-value water"
        raise err(f"about {_count(total)} detection points; at most {limits.MAX_DETECTION_POINTS:,} (radius "
                  f"{worst.radius_nmi:g} nmi over {worst.water_nmi2:,.0f} nmi^2 of {water} needs about "
                  f"{_count(worst.points)}): use a larger detection radius or a smaller area",
                  f"vehicle_classes.{worst.class_name}.detection_radius_nmi")
    if scenario.planner.layout == "paper":
        factor = scenario.planner.poisson_grid_factor
        cells = sum(_ratio(_box_area(scenario, regions, c), factor * c.radius_nmi ** 2) for c in classes)
        if not cells <= limits.MAX_POISSON_CELLS:
            raise err(f"the paper layout's Poisson grid would have about {_count(cells)} cells (factor {factor:g}); "
                      f"at most {_count(limits.MAX_POISSON_CELLS)}: use a factor nearer Table 2's 2.3",
                      "planner.poisson_grid_factor")
    samples = sum(c.samples for c in classes)
    if samples > limits.MAX_COVERAGE_SAMPLES:
        g = scenario.planner.coverage_grid_nmi
        raise err(f"the coverage proof needs about {_count(samples)} samples (a {g:g}-nmi grid over "
                  f"{sum(c.water_nmi2 for c in classes):,.0f} nmi^2); at most {_count(limits.MAX_COVERAGE_SAMPLES)}: "
                  "use a coarser planner.coverage_grid_nmi or a smaller area", "planner.coverage_grid_nmi")
    pre = Preflight(scenario, regions, tuple(classes), notes=tuple(notes))
    if not routing:
        return pre
    pre = _routing_estimate(pre, err)
    _check_mission_sizes(pre, err)
    fences, _ = fit_fences(scenario, None)
    return replace(pre, fences=fences)


def _errors(scenario: Scenario):
    def err(problem: str, key: str) -> ScenarioError:
        return ScenarioError(problem, file=scenario.source, key=key)
    return err


# ------------------------------------------------------------------------------------ polygons


def simplify_tolerance(scenario: Scenario) -> float:
    """Detail finer than this (nmi) is simplified away: far below every detection radius and the margin."""
    tol = limits.SIMPLIFY_TOLERANCE_OF_RADIUS * min(c.detection_radius_nmi for c in scenario.vehicle_classes)
    margin = scenario.planner.safety_margin_nmi
    return min(tol, margin / 10.0) if margin > 0 else tol


def _closest_vertices(poly) -> float:
    xy = np.asarray(poly.exterior.coords)
    return float(np.min(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else math.inf


def simplified(scenario: Scenario) -> tuple[Scenario, list[str]]:
    """The scenario with every polygon whose vertices lie closer than the tolerance simplified
    (Douglas-Peucker at that tolerance), and a note for each.  A circle area is left alone."""
    tol = simplify_tolerance(scenario)
    notes: list[str] = []

    def simpler(poly, what: str):
        if _closest_vertices(poly) >= tol:
            return poly
        new = shapely.simplify(poly, tol, preserve_topology=True)
        parts = polygon_parts(new)
        if len(parts) != 1 or not parts[0].is_valid or len(parts[0].exterior.coords) < 4:
            return poly
        new = shapely.normalize(parts[0])
        n0, n1 = len(poly.exterior.coords) - 1, len(new.exterior.coords) - 1
        if n1 >= n0:
            return poly
        notes.append(f"{what}: {n0:,} vertices, some closer than {tol:.3g} nmi, simplified to {n1:,} "
                     f"(every edge within {tol:.3g} nmi of the original)")
        return new

    area = scenario.area
    new_area = area if area.circle is not None else SeaArea(simpler(area.polygon, "the area"))
    obstacles = tuple(o if (p := simpler(o.polygon, f"obstacle {o.name}")) is o.polygon else Obstacle(o.name, p)
                      for o in scenario.obstacles)
    if not notes:
        return scenario, notes
    return replace(scenario, area=new_area, obstacles=obstacles), notes


def _vertex_count(poly) -> int:
    return len(poly.exterior.coords) - 1 + sum(len(r.coords) - 1 for r in poly.interiors)


def _check_vertices(scenario: Scenario, err) -> None:
    counts = [("the area", _vertex_count(scenario.area.polygon), "area")]
    counts += [(f"obstacle {o.name}", _vertex_count(o.polygon), f"obstacles.{o.name}") for o in scenario.obstacles]
    total = sum(n for _, n, _ in counts)
    if total > limits.MAX_POLYGON_VERTICES:
        what, n, key = max(counts, key=lambda c: c[1])
        raise err(f"the area and obstacles have {total:,} vertices ({what}: {n:,}); at most "
                  f"{limits.MAX_POLYGON_VERTICES:,} (vertices closer than {simplify_tolerance(scenario):.3g} nmi are "
                  "merged already): draw the coast with fewer", key)


# ------------------------------------------------------------------------------------ layout


def _class_estimates(scenario: Scenario, regions, err) -> list[ClassEstimate]:
    grid = scenario.planner.coverage_grid_nmi
    out = []
    serving = {c.serves: c for c in scenario.vehicle_classes}
    for vc, cls in serving.items():
        water = scenario.water if vc == "all" else regions.water_of(vc)
        area = 0.0 if water.is_empty else float(water.area)
        if area <= MIN_WATER_AREA:
            raise err(_no_water(vc, cls.name, regions), f"vehicle_classes.{cls.name}")
        r = cls.detection_radius_nmi
        parts = [p for p in polygon_parts(water) if p.area > MIN_WATER_AREA]
        coast = float(water.length)
        cell = HEX_CELL * r * r  # 0.0 when r*r underflows: the estimate is then infinite
        points = METHOD_POINT_FACTOR[scenario.planner.layout] * (
            _ratio(area, cell) + COAST_POINTS_PER_RADIUS * coast / r + len(parts))
        at_least = sum(max(1.0, math.ceil(min(_ratio(p.area, math.pi * r * r), 1e30))) for p in parts)
        samples = area / (grid * grid) + coast / (grid / 2.0)
        out.append(ClassEstimate(vc, cls.name, r, area, _whole(points), _whole(at_least), _whole(samples)))
    return out


def _box_area(scenario: Scenario, regions, c: ClassEstimate) -> float:
    water = scenario.water if c.value_class == "all" else regions.water_of(c.value_class)
    x0, y0, x1, y1 = water.bounds
    return (x1 - x0) * (y1 - y0)


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.inf


def _whole(x: float) -> int:
    """A count for an estimate, capped so that an absurd one stays a printable number."""
    return int(min(x, 1e30))


def _no_water(vc: str, name: str, regions) -> str:
    side = "at least" if vc == "low" else "below"
    return (f"no {vc}-value water for class {name!r} to search: every sub-region's mean value is {side} the "
            f"global mean {regions.global_mean:.3g} (a uniform or saturated value map?); use one class serving "
            "\"all\", or a value map whose sub-regions differ")


# ------------------------------------------------------------------------------------ routing


def _routing_estimate(pre: Preflight, err) -> Preflight:
    """The cost matrix's memory and segment tests, and the GA's time, from the estimated points."""
    from .routing.costs import prepare_obstacles, with_area_outside

    scenario = pre.scenario
    planner = scenario.planner
    starts = {v.start for v in scenario.vehicles}
    n = pre.points + len(starts)
    margin = planner.safety_margin_nmi
    obs = prepare_obstacles(with_area_outside([o.polygon for o in scenario.obstacles], scenario.area.polygon, margin),
                            margin)
    k = len(obs.shapes)
    v = len(obs.corners) if planner.routing != "paper" else 0  # the paper's penalty costs turn at no corners
    edges = sum(len(e) for e in obs.edges)
    need = routing_bytes(n, v, k, planner.population, max(c.points for c in pre.classes))
    tests = segment_tests(obs, scenario.water, pre.points, v)
    ga_seconds = planner.generations * planner.population * pre.points \
        / limits.GA_GENE_STEPS_PER_SECOND * planner.restarts  # CPU of every start, wherever they run
    pre = replace(pre, route_nodes=n, corners=v, obstacle_shapes=k, routing_bytes=need, visibility_tests=tests,
                  ga_seconds=ga_seconds)
    what = (f"{n:,} route nodes and {v:,} corners of {k} inflated obstacle shapes" if v else f"{n:,} route nodes")
    if need > limits.MAX_ROUTING_BYTES:
        raise err(f"routing needs about {_size(need)} ({what}); at most {_size(limits.MAX_ROUTING_BYTES)}: use fewer "
                  "or simpler obstacles, or fewer detection points", "obstacles" if scenario.obstacles else "vehicle_classes")
    if tests > limits.MAX_VISIBILITY_TESTS:
        raise err(f"the obstacle-avoiding cost matrix needs about {tests:.2g} segment tests ({what}; "
                  f"{edges:,} edges), about {_duration(tests / limits.VISIBILITY_TESTS_PER_SECOND)} here; at most {limits.MAX_VISIBILITY_TESTS:.2g}: "
                  "use fewer or simpler obstacles", "obstacles" if scenario.obstacles else "area")
    if planner.time_limit_s is None and ga_seconds > limits.MAX_GA_SECONDS:
        raise err(f"the GA would take about {_duration(ga_seconds)} here ({planner.population} x "
                  f"{planner.generations} x {pre.points:,} points"
                  f"{f' x {planner.restarts} starts' if planner.restarts > 1 else ''}); at most {_duration(limits.MAX_GA_SECONDS)}: "
                  "set planner.time_limit_s, or fewer generations or a smaller population", "planner.generations")
    return pre


SAMPLED_PAIRS = 4000  # pairs sampled to estimate how many meet each obstacle's bounding box


def segment_tests(obs, water, points: int, corners: int) -> float:
    """The cost matrix's (segment, obstacle edge) tests: every node-node, corner-corner and
    node-corner pair is tested against the edges of each inflated obstacle whose bounding box its
    own meets (missionplan.routing._visibility.segment_blocked).  How many pairs meet each box is
    measured on sampled pairs (nodes drawn uniformly over the water, as a layout spreads them);
    each pair also costs a box test per obstacle."""
    if obs.empty:
        return 0.0
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = water.bounds
    nodes = np.empty((0, 2))
    for _ in range(20):  # bounded: a sliver of water among its bounds may yield few points
        cand = rng.uniform((x0, y0), (x1, y1), size=(4 * SAMPLED_PAIRS, 2))
        nodes = np.vstack([nodes, cand[shapely.contains_xy(water, cand[:, 0], cand[:, 1])]])
        if len(nodes) >= SAMPLED_PAIRS:
            break
    if len(nodes) == 0:
        return 0.0
    ends = {"n": nodes, "c": obs.corners if len(obs.corners) else nodes}
    edge_counts = np.array([len(e) for e in obs.edges], dtype=float)
    total = 0.0
    for (a, b), count in ((("n", "n"), points * (points - 1) / 2), (("c", "c"), corners * (corners - 1) / 2),
                          (("n", "c"), points * corners)):
        if count <= 0:
            continue
        p = ends[a][rng.integers(0, len(ends[a]), SAMPLED_PAIRS)]
        q = ends[b][rng.integers(0, len(ends[b]), SAMPLED_PAIRS)]
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        bx = obs.bounds
        meets = ((hi[:, None, 0] >= bx[None, :, 0]) & (lo[:, None, 0] <= bx[None, :, 2])
                 & (hi[:, None, 1] >= bx[None, :, 1]) & (lo[:, None, 1] <= bx[None, :, 3]))
        total += count * (float(meets.mean(axis=0) @ edge_counts) + len(edge_counts))
    return total


def routing_bytes(nodes: int, corners: int, shapes: int, population: int, biggest_group: int) -> float:
    """Memory the cost matrix and the GA take (an estimate that measured 1.2-1.3 times the RSS).

    Per pair of nodes or corners: index and coordinate arrays (about 96 bytes) and an inside-flag
    per obstacle shape for both ends; then the corner matrices, the node matrices (cost, length,
    straight, last corner, the GA's copy) and the GA's chromosomes.
    """
    n, v = float(nodes), float(corners)
    pairs = n * (n - 1) / 2 + v * (v - 1) / 2 + n * v
    g = float(biggest_group)
    return pairs * (96 + 2 * shapes) + 20.0 * v * v + 48.0 * n * n + population * g * 32 + g * g * 8


# ------------------------------------------------------------------------------------ capacity


def _check_mission_sizes(pre: Preflight, err) -> None:
    """Refuses a class whose busiest vehicle cannot hold its share of the points, whatever the routes."""
    for est in pre.classes:
        serving = [c for c in pre.scenario.vehicle_classes if c.serves == est.value_class]
        count = sum(c.count for c in serving)
        share = math.ceil(est.at_least / count)
        for cls in serving:
            cap = capacity_of(cls)
            least = share + mission_overhead(cls)
            if least > cap.mission_items:
                who = "its vehicle" if count == 1 else f"one of its {count} vehicles"
                raise err(f"class {cls.name}: its {est.water_nmi2:,.0f} nmi^2 need at least {est.at_least:,} "
                          f"detection points (about {est.points:,}), so {who} gets a mission of at least {least:,} "
                          f"items (home included), but {cap.source} holds {cap.mission_items}: give the class more "
                          "vehicles or a larger detection radius (or set max_mission_items if the vehicles hold more)",
                          f"vehicle_classes.{cls.name}")


def fit_fences(scenario: Scenario, routes) -> tuple[tuple, list[str]]:
    """One fitted geofence per distinct capacity: ((vehicle names, FittedFence), ...) and notes.

    ``routes`` maps vehicle names to their local paths (after routing); without them the starts
    are what must stay inside the fence.
    """
    from .fence import fit_fence, keep_geometry

    groups: dict = {}
    for v in scenario.vehicles:
        cls = v.vehicle_class
        own = cls.name if scenario.class_no_go.get(cls.name) else None  # its shallow water is fenced too
        groups.setdefault((capacity_of(cls), own), []).append(v)
    out, notes = [], []
    for (cap, own), vehicles in groups.items():
        names = tuple(v.name for v in vehicles)
        keep = keep_geometry([routes[v.name] if routes else np.asarray(v.start) for v in vehicles])
        cls = vehicles[0].vehicle_class
        shallow = scenario.class_no_go.get(own, ()) if own else ()
        extra = [(f"shallow{k + 1:03d}", poly) for k, poly in enumerate(shallow)]
        fence = fit_fence(scenario, cap, keep, who=", ".join(names), key=f"vehicle_classes.{cls.name}",
                          extra_exclusions=extra)
        out.append((names, fence))
        note = fence.note()
        if note:
            notes.append(f"{', '.join(names)}: {note}")
    return tuple(out), notes
